"""The ensemble-size benchmark (``benchmarks/bench_members.py``) as a table: one row per
subset of an ensemble's first k members, its skill against persistence, CRPS, calibration,
cost and glider score. Records from before ``--bundle`` (a trained pilot: no persistence ratio,
no per-video seconds, no bundle) show "–" for what they lack."""

from __future__ import annotations

from oceanlab.reporting import markdown as md
from oceanlab.reporting.pilot import span

DASH = "–"


def lead_columns(leads: int) -> list[int]:
    """The leads shown: 1, 5 (the middle lead when there are fewer than 10) and the last."""
    middle = 5 if leads >= 10 else (leads + 1) // 2
    return sorted({1, middle, leads})


def at(values: list | None, lead: int) -> object:
    """Lead ``lead``'s value of per-lead ``values`` (None when there are none)."""
    return values[lead - 1] if values and len(values) >= lead else None


def picp_range(values: list | None) -> str:
    return span(values) if values else DASH


def members_row(k: str, entry: dict, leads: list[int]) -> list[str]:
    """One subset: its calibrated RMSE over persistence's at ``leads``, CRPS at the first and
    last lead, the calibrated and raw 68% coverage over leads, the worst calibrated coverage
    deviation, the forecast's cost and the glider's pooled score / perfect knowledge."""
    cal, raw = entry.get("calibrated", {}), entry.get("raw", {})
    ratio, crps = cal.get("ratio_to_persistence"), cal.get("crps")
    per_init = entry.get("forecast_s_per_init")
    return [k, *(md.number(at(ratio, lead)) for lead in leads),
            md.number(at(crps, 1)), md.number(at(crps, leads[-1])),
            picp_range(cal.get("picp")), picp_range(raw.get("picp")),
            md.number(cal.get("worst_coverage_deviation"), 2),
            md.number(None if per_init is None else 1000 * per_init),
            md.number(entry.get("s_per_video")),
            md.number((entry.get("mission") or {}).get("pooled_ratio"))]


def scored_ensemble(result: dict) -> str:
    """Which ensemble the record's subsets come from, in a few words."""
    members = result.get("members", "?")
    bundle = result.get("bundle")
    if isinstance(bundle, dict):
        seconds = (result.get("training_seconds") or {}).get("members")
        trained = "" if seconds is None else f", members trained {md.number(seconds / 60)} min"
        return (f"the {result.get('family', '?')} ensemble of "
                f"{md.code(bundle.get('folder', '?'))} ({members} members{trained})")
    epochs = result.get("epochs")
    return (f"a pilot ensemble of {members} members trained "
            f"{'?' if epochs is None else epochs} epochs")


def members_tables(result: dict) -> list[str]:
    """The benchmark's table (one row per subset size, smallest first) and what it shows, as
    Markdown lines."""
    subsets = sorted(result.get("subsets", {}).items(), key=lambda kv: int(kv[0]))
    n_leads = max((len(entry.get("calibrated", {}).get("rmse", []))
                   for _, entry in subsets), default=1) or 1
    leads = lead_columns(n_leads)
    header = ["members", *(f"lead {lead}" for lead in leads), "CRPS lead 1",
              f"CRPS lead {leads[-1]}", "cal 68%", "raw 68%", "cal err", "ms/init", "s/video",
              "glider"]
    rows = [members_row(k, entry, leads) for k, entry in subsets]
    videos, inits = result.get("videos", "?"), result.get("inits_per_video", "?")
    return [f"The first k members of {scored_ensemble(result)}, each subset calibrated on the "
            f"validation split as `oceanlab train` does, scored on every init of {videos} test "
            f"videos ({inits} inits each). Lead columns: the calibrated subset's RMSE over "
            "persistence's on the same inits; CRPS in °C; 68% columns: the band's coverage "
            "over leads, calibrated and raw; cal err: the worst calibrated coverage deviation "
            "over levels 5-95% and leads; ms/init: a 32-init batch's forecast per init; "
            "s/video: one call forecasting a whole video's inits; glider: the MCTS glider's "
            "pooled score / perfect knowledge on the calibrated subset (the same missions for "
            f"every subset). {DASH}: not in this record.", "",
            md.table(header, rows), ""]
