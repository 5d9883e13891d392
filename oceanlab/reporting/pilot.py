"""The member-family pilot (``benchmarks/bench_pilot.py``) as tables: one row per run (family
or lever variant at a training budget) and the shipped bundle, its skill, calibration and
cost, and the run that scores best on each budget."""

from __future__ import annotations

from oceanlab.reporting import markdown as md

HEADER = ["run", "member min", "epochs", "lead 1", "lead 5", "lead 10", "CRPS", "raw 68%",
          "cal 68%", "cal err", "params", "GFLOPs", "ms/init", "s/video"]


def span(values: list[float]) -> str:
    """``0.66-0.71``: the least and the most of per-lead values, 2 decimals."""
    return f"{min(values):.2f}-{max(values):.2f}"


def pilot_row(name: str, run: dict, minutes: float, epochs) -> list[str]:
    """One table row: the calibrated ensemble's RMSE over persistence at leads 1, 5 and 10
    (or the last), its mean CRPS (degC), the 68% band's coverage range over leads raw and
    calibrated, the worst calibrated coverage error, and the cost of one init's forecast."""
    cal, raw = run["ensemble"], run["ensemble-raw"]
    ratio = cal["ratio_to_persistence"]
    at = [ratio[min(i, len(ratio)) - 1] for i in (1, 5, 10)]
    return [name, md.plain(round(minutes, 1)), md.plain(epochs), *(md.number(r) for r in at),
            md.number(cal["mean_crps"]), span(raw["picp"]), span(cal["picp"]),
            md.number(cal["worst_coverage_error"], 2),
            md.plain(run["parameters"]["members"] + run["parameters"]["residual"]),
            md.number(run["cost"]["gflops_per_init"]), md.number(run["cost"]["ms_per_init"]),
            md.number(run["cost"].get("s_per_video"))]


def reference_name(reference: dict) -> str:
    """The reference row's name: its folder as shipped then, and its family when recorded."""
    family = f", {reference['family']}" if reference.get("family") else ""
    return f"reference ({reference['bundle']['folder']} as shipped then{family})"


def pilot_runs(result: dict) -> list[tuple[str, dict, float, object]]:
    """(name, run, member minutes, member epochs) of every run by budget, then the reference
    bundle, the one shipped when the pilot ran (its minutes from its training seconds, epochs
    '–')."""
    runs = sorted(result["runs"].items(), key=lambda kv: (kv[1]["budget_minutes"], kv[0]))
    reference = result["reference"]
    return ([(name, run, run["budget_minutes"], run["training_epochs"]["members"])
             for name, run in runs]
            + [(reference_name(reference), reference,
                reference["training_seconds"]["members"] / 60, "–")])


def pilot_tables(result: dict) -> list[str]:
    """The pilot's table (runs by budget, then the reference bundle) and the best run of each
    budget by lead-10 skill, as Markdown lines."""
    runs = sorted(result["runs"].items(), key=lambda kv: (kv[1]["budget_minutes"], kv[0]))
    rows = [pilot_row(*row) for row in pilot_runs(result)]
    out = [f"Every run scored on every {result['init_stride']}th init of test videos "
           f"{result['videos']} of {result['data']}; lead columns are the calibrated "
           "ensemble's RMSE over persistence, CRPS its mean over leads (°C), 68% columns the "
           "band's coverage over leads, cal err the worst calibrated coverage error over "
           "levels and leads, params the members' and the residual net's, cost per init of "
           "the whole forecaster.", "",
           md.table(HEADER, rows), ""]
    for minutes in sorted({run["budget_minutes"] for _, run in runs}):
        on_budget = [(name, run) for name, run in runs if run["budget_minutes"] == minutes]
        name, run = min(on_budget, key=lambda kv: kv[1]["ensemble"]["ratio_to_persistence"][-1])
        out.append(f"- Best at {md.plain(minutes)} member minutes by the last lead's skill: "
                   f"{md.code(name)} ({md.number(run['ensemble']['ratio_to_persistence'][-1])}x "
                   "persistence).")
    return out + [""]
