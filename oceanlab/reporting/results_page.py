"""``docs/results.md``: the bundle, the skill per lead of every model, calibration, the glider
missions and, where stored, the Nino-3.4 plume's skill, from the stored test results,
verification, mission and plume files; then the same for every other shipped bundle with
stored results, one section each."""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from oceanlab import paths
from oceanlab.data.sources import NAMED_SOURCES, source_name
from oceanlab.metrics import COVERAGE_LEVELS
from oceanlab.models.calibrated import CALIBRATED_BASELINES
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.registry import read_manifest
from oceanlab.reporting import markdown as md
from oceanlab.reporting.generated import generated_note, shown
from oceanlab.reporting.stored import (
    PLUME,
    RESULTS_DIR,
    SOURCES,
    TEST_RESULTS,
    TEST_VERIFICATION,
    load_missions,
    load_sources,
    read_json,
)

PER_LEAD = (  # (key in the results, heading)
    ("rmse", "RMSE (°C)"),
    ("mae", "MAE (°C)"),
    ("picp", "PICP of each forecast's 68% band (mean ± 1 std for a Gaussian forecast)"),
    ("mpiw", "MPIW (°C)"),
    ("nmpiw", "NMPIW (normalised units)"),
    ("cwc", "CWC (smaller is better)"),
    ("crps", "CRPS of each forecast's own distribution (°C)"),
    ("spread", "Spread: the predicted RMS error (°C)"),
    ("brier", "Brier score of the band event (smaller is better)"),
)
CONTENTS = ("Contents: [the bundle](#the-bundle) · [skill on the test split]"
            "(#skill-on-the-test-split) · [calibration](#calibration) · [the ensemble in the "
            "manifest](#the-ensemble-in-the-manifest) · [glider missions](#glider-missions)")
CALIBRATED = {"ensemble": "ensemble-raw", **CALIBRATED_BASELINES}  # calibrated -> raw model
TARGET_TOLERANCE = 0.02  # coverage within this of nominal at every level 5-95% and lead
BAND_RANGE = (0.68, 0.72)  # the 68% band's PICP on the test split, at every lead
MISSION_COLUMNS = ("model", "planner", "ratio (mean ± SEM)", "max of runs", "pooled (± SEM)",
                   "vs exhaustive (mean ± SEM)", "vs whole mission: pooled (± SEM)",
                   "vs whole mission: max of runs", "no-band missions", "videos scored")
WHOLE = "_whole"  # the summaries against the whole mission planned on the truth
U_FILES = {"forecast": "missions_u_forecast.json", "normal": "missions_u_normal.json"}
SYNTHETIC_STEP = "6 hours"  # one frame of the synthetic ocean
PLUME_HEADING = "Nino-3.4 plume"
PLUME_RIVALS = ("persistence", "damped-persistence")  # the ensemble's RMSE is set against
HEADING = re.compile(r"^#+ (.+)$", re.MULTILINE)
LOCAL_LINK = re.compile(r"\]\(#([\w-]+)\)")


def data_text(data: dict) -> str:
    """The manifest's ``data`` in words, never a machine's path."""
    if data.get("source") == "synthetic":
        return f"synthetic ocean (seed {data.get('seed')})"
    return data.get("description") or md.code(Path(str(data.get("path"))).name)


def frame_step(manifest: dict) -> str | None:
    """How long one frame of the bundle's data is ('6 hours'); None where the manifest does
    not tell (a file that is not a named source)."""
    data = manifest.get("data", {})
    if data.get("source") == "synthetic":
        return SYNTHETIC_STEP
    named = source_name(data.get("path"))
    return NAMED_SOURCES[named].step if named else None


def data_origin(manifest: dict) -> str:
    """What the bundle was trained and scored on, in words."""
    data = manifest.get("data", {})
    if data.get("source") == "synthetic":
        return f"the embedded synthetic ocean (seed {data.get('seed')})"
    named = source_name(data.get("path"))
    if named is None:
        return data_text(data)
    return f"{NAMED_SOURCES[named].title}; `--data {named}`, see docs/data.md"


def data_warning(manifest: dict) -> str:
    """What the page's figures are figures of: the synthetic ocean, a named real source or a
    file."""
    data, origin = manifest.get("data", {}), data_origin(manifest)
    if data.get("source") == "synthetic":
        return (f"> **Synthetic data.** The bundle was trained and scored on {origin}, not on "
                "real observations: these figures compare the methods on that ocean only.")
    if source_name(data.get("path")):
        return f"> **Real data.** The bundle was trained and scored on {origin}."
    return f"> The bundle was trained and scored on {origin}."


def per_lead_table(results: dict, key: str, transform=None) -> str:
    """Rows: models; columns: leads 1..L of ``results[model][key]``."""
    models = [m for m in results if key in results[m]]
    leads = len(results[models[0]][key])
    rows = []
    for model in models:
        values = results[model][key] if transform is None else transform(model)
        rows.append([md.code(model), *(md.number(v) for v in values)])
    return md.table(["model", *map(str, range(1, leads + 1))], rows)


def coverage_table(results: dict, level: float) -> str:
    def values(model):
        coverage = results[model]["coverage"]
        return coverage[next(k for k in coverage if float(k) == level)]
    models = [m for m in results if "coverage" in results[m]]
    leads = len(values(models[0]))
    rows = [[md.code(m), *(md.number(v) for v in values(m))] for m in models]
    return md.table(["model", *map(str, range(1, leads + 1))], rows)


def ratio_to_persistence(results: dict):
    reference = results["persistence"]["rmse"]
    return lambda model: [a / b for a, b in zip(results[model]["rmse"], reference, strict=True)]


def bundle_section(manifest: dict, bundle: str) -> list[str]:
    data, split = manifest.get("data", {}), manifest.get("split", {})
    shape = data.get("shape", {})
    videos = split.get("videos", {})
    cut = split.get("config", {})
    rows = [
        ["folder", md.code(bundle)],
        ["command", md.code(manifest.get("command", "–"))],
        ["created", manifest.get("created", "–")],
        ["data", f"{data_text(data)}: {shape.get('region')} "
                 f"region{'' if shape.get('region') == 1 else 's'} x {shape.get('time')} "
                 f"frames x {shape.get('y')} x {shape.get('x')} cells"],
        ["split", ", ".join(f"{k} {v}" for k, v in videos.items())
         + f" videos of {cut.get('length')} frames, overlap {cut.get('overlap')}, "
           f"{cut.get('blocks')} blocks {md.cell(','.join(cut.get('pattern', [])))}"],
        ["normaliser", f"{md.number(manifest['normaliser']['lo'])} .. "
                       f"{md.number(manifest['normaliser']['hi'])} °C"
         if "normaliser" in manifest else "–"],
        ["torch, device, precision", ", ".join(str(manifest.get(k, "–"))
                                               for k in ("torch", "device", "precision"))],
    ]
    if "recalibrated" in manifest:
        recal = manifest["recalibrated"]
        rows.append(["recalibrated", f"{md.code(recal.get('command', '–'))} "
                                     f"({recal.get('created', '–')}, {recal.get('seconds')} s)"])
    out = ["## The bundle", "", md.table(["field", "value"], rows, numeric=False), ""]
    if "config" in manifest:
        config = [[md.code(k), md.plain(v)] for k, v in manifest["config"].items()]
        out += ["Training configuration (`config`):", "",
                md.table(["field", "value"], config, numeric=False), ""]
    if "training_seconds" in manifest:
        seconds = manifest["training_seconds"]
        out += ["Training time per stage (`training_seconds`):", "",
                md.table(["stage", "seconds"],
                         [[k, md.plain(v)] for k, v in seconds.items()]
                         + [["total", md.plain(round(sum(seconds.values()), 1))]]), ""]
    if "selection" in manifest:
        sel = manifest["selection"]
        rows = [[str(b), str(e + 1), md.number(s)]
                for b, (e, s) in enumerate(zip(sel["epoch"], sel["rollout_mse"], strict=True))]
        out += [f"Member selection (`selection`): every {sel.get('every')} epochs, on "
                f"{len(sel.get('videos', []))} validation videos; each member keeps its best "
                "check.",
                "", md.table(["member", "epoch kept (1-based)", "rollout MSE (normalised)"],
                             rows), ""]
    return out


def skill_section(results: dict, manifest: dict, sources: dict, results_file: str) -> list[str]:
    info = manifest.get("test_results_info", {})
    source = sources.get(TEST_RESULTS, {})
    same = manifest.get("test_results") == results
    step = frame_step(manifest)
    out = ["## Skill on the test split", ""]
    if source.get("command"):
        out += [f"Made by {md.code(source['command'])}. {source.get('note', '')}".strip(), ""]
    out += [
        f"{md.code(results_file)}: {info.get('n_videos', '?')} {info.get('split', 'test')} "
        f"videos, {info.get('n_inits', '?')} inits from frame {info.get('first_init', '?')}, on "
        f"{info.get('data', '?')}; "
        + ("the same figures as the manifest's `test_results`." if same else
           "**not** the figures of the manifest's `test_results`."),
        "Bands are each forecast's own (mean ± 1 std for a Gaussian forecast, see "
        f"[calibration](#calibration)); NMPIW divides MPIW by the "
        f"normaliser range ({md.number(info.get('scale'), 4)} °C); CWC uses eta = "
        f"{md.number(info.get('cwc_eta', 50.0))} and mu = {md.number(info.get('cwc_mu', 0.68))}"
        " (definitions in [design.md](design.md#metrics)). A lead is one frame"
        + (f" ({step})." if step else "."), ""]
    for key, heading in PER_LEAD[:1]:
        out += [f"### {heading}", "", per_lead_table(results, key), ""]
    if "persistence" in results:
        out += ["### RMSE / persistence RMSE", "",
                per_lead_table(results, "rmse", ratio_to_persistence(results)), ""]
    for key, heading in PER_LEAD[1:]:
        if any(key in v for v in results.values()):
            out += [f"### {heading}", "", per_lead_table(results, key), ""]
    if any("coverage" in v for v in results.values()):
        out += ["Coverage at a nominal level is that of each forecast's own central interval: "
                "the exact normal quantile for a Gaussian forecast (68%: z = 0.994, so it "
                "differs a little from its PICP, z = 1, the 68.27% band), the calibrated "
                "distribution's quantiles for a calibrated one (whose band has its own level, "
                "see [calibration](#calibration)).", ""]
        for level in COVERAGE_LEVELS:
            out += [f"### Coverage of the central {level:.0%} interval", "",
                    coverage_table(results, level), ""]
    return out


def lowest_models(results: dict, key: str) -> list[str]:
    """Per lead, the model with the lowest ``results[model][key]``."""
    models = [m for m in results if key in results[m]]
    leads = len(results[models[0]][key])
    return [min(models, key=lambda m: (results[m][key][k] is None, results[m][key][k] or 0.0))
            for k in range(leads)]


def worst_deviation(coverage: dict, levels=None) -> list[float]:
    """Per lead, the largest |coverage - nominal| over the nominal levels 5-95%."""
    keys = [k for k in coverage if 0.05 - 1e-9 <= float(k) <= 0.95 + 1e-9]
    leads = len(coverage[keys[0]])
    return [max(abs(coverage[k][i] - float(k)) for k in keys) for i in range(leads)]


def targets_table(results: dict) -> str:
    """The calibration targets on the test split, measured (ensemble: the calibrated one)."""
    ens = results["ensemble"]
    deviation = worst_deviation(ens["coverage"])
    picp = ens["picp"]
    rows = [["coverage within ± 0.02 of nominal, levels 5-95%, every lead",
             f"worst {md.number(max(deviation))} (lead {deviation.index(max(deviation)) + 1})",
             md.plain(max(deviation) <= TARGET_TOLERANCE)],
            ["68% band PICP in [0.68, 0.72] at every lead",
             f"{md.number(min(picp))} - {md.number(max(picp))}",
             md.plain(all(BAND_RANGE[0] <= v <= BAND_RANGE[1] for v in picp))]]
    for key, label in (("cwc", "CWC"), ("crps", "CRPS"), ("brier", "band-event Brier score")):
        if all(key in r for r in results.values()):
            lowest = lowest_models(results, key)
            others = sorted({m for m in lowest if m != "ensemble"})
            rows.append([f"the calibrated ensemble has the lowest {label} at every lead",
                         "lowest: " + ", ".join(f"{md.code(m)} at {lowest.count(m)} leads"
                                                for m in dict.fromkeys(lowest)),
                         md.plain(not others)])
    return md.table(["target", "measured", "met"], rows, numeric=False)


def calibration_section(results: dict, manifest: dict, verification: dict | None,
                        missions: dict[str, dict] | None = None) -> list[str]:
    """The calibrated distributions: how they were fitted, their band levels, what the band
    costs in width, how much of the ensemble's lead is calibration, and the verification."""
    validation = manifest.get("validation", {})
    ensemble_map = manifest.get("components", {}).get("ensemble", {}).get("config", {}).get(
        "errors", {})
    sizes = {k: ensemble_map[k] for k in ("samples", "clusters") if k in ensemble_map}
    fitted = {"ensemble": {**validation.get("ensemble", {}), **sizes},
              **validation.get("calibration", {})}
    if "band_level" not in fitted["ensemble"]:
        return []
    ens = fitted["ensemble"]
    out = ["## Calibration", "",
           "Each calibrated model (`ensemble`, `gp-cal`, `persistence-cal`) keeps its mean and "
           "std and forecasts `T = mean + std * U`, where the standardised error `U` has, per "
           "lead, the empirical distribution of `(truth - mean) / std` on the calibration cells "
           f"({len(ens.get('videos', []))} validation videos x {len(ens.get('inits', []))} "
           "inits): split-conformal quantiles with the finite-sample correction at 405 knots, "
           "linear in between (`oceanlab.distribution.QuantileMap`). Its band, used by PICP, "
           "MPIW and CWC, is the central interval of level 0.68 plus a margin: 1.645 x the "
           "spread of the band's coverage over the calibration videos x sqrt(1 / calibration "
           "videos + 1 / test videos), the largest over leads, so that the band's coverage on "
           f"{manifest.get('split', {}).get('videos', {}).get('test', '?')} unseen videos "
           "stays at or above 0.68 with 95% confidence. Cells of one video are not "
           "independent, so the videos are the sample size. `python "
           "benchmarks/bench_calibration.py` measures the choice against a Student-t fit and "
           "the Gaussian on held-out validation videos.", ""]
    rows = []
    for name, entry in fitted.items():
        if "band_level" in entry:
            rows.append([md.code(name), md.code(CALIBRATED.get(name, "–")),
                         md.number(entry["band_level"], 4), md.number(entry["band_margin"], 3),
                         md.plain(entry.get("samples", "–")),
                         md.plain(entry.get("clusters", len(ens.get("videos", []))))])
    out += [md.table(["model", "raw model", "band level", "margin", "errors per lead",
                      "videos"], rows), ""]
    if "ensemble" in results and "coverage" in results["ensemble"]:
        out += ["### Targets on the test split", "", targets_table(results), ""]
        rows = [[md.code(m), *(md.number(v) for v in worst_deviation(r["coverage"]))]
                for m, r in results.items() if "coverage" in r]
        leads = len(next(iter(results.values()))["rmse"])
        out += ["### Worst |coverage - nominal| over levels 5-95%", "",
                md.table(["model", *map(str, range(1, leads + 1))], rows), ""]
    if verification:
        out += width_section(results, verification)
    out += decomposition_section(results)
    if verification:
        out += rank_section(verification)
    return out + u_section(missions or {})


def u_section(missions: dict[str, dict]) -> list[str]:
    """The glider score with the planner's U from the forecast's cdf beside the normal U, on
    the same videos, runs and starts (``missions_u_forecast.json``, ``missions_u_normal.json``)."""
    if not all(name in missions for name in U_FILES.values()):
        return []
    rows = []
    for u_from, name in U_FILES.items():
        for model, planners in missions[name]["summary"].items():
            for planner, summary in planners.items():
                rows.append([md.code(model), md.code(planner),
                             "the forecast's cdf" if u_from == "forecast" else "N(mean, std)",
                             mean_sem_text(summary, "ratio"),
                             ratio_text(summary, "pooled_ratio"), md.code(name)])
    return ["### The glider with the calibrated U", "",
            "Score / perfect knowledge (mean ± SEM over videos; pooled) with the planner's "
            "band probability U from the calibrated distribution and from the normal cdf of "
            "the same mean and std, on the same videos, runs and starts (the commands are "
            "under [glider missions](#glider-missions)).", "",
            md.table(["model", "planner", "U from", "ratio", "pooled", "file"], rows,
                     numeric=False), ""]


def width_section(results: dict, verification: dict) -> list[str]:
    """The band's width against the width of the model's central 68% interval."""
    levels = verification["coords"]["level"]
    i68 = min(range(len(levels)), key=lambda i: abs(levels[i] - 0.68))
    rows = []
    for model in (m for m in CALIBRATED if m in results and m in verification["models"]):
        widths = [lead[i68] for lead in verification["models"][model]["width"]]
        rows.append([md.code(model), *(md.number(b / w) for b, w in zip(
            results[model]["mpiw"], widths, strict=True))])
    if not rows:
        return []
    leads = len(rows[0]) - 1
    return ["### The band's width over the width of the central 68% interval", "",
            "What the margin costs: MPIW of the band over the mean width of the same model's "
            "central 68% interval, per lead.", "",
            md.table(["model", *map(str, range(1, leads + 1))], rows), ""]


def decomposition_section(results: dict) -> list[str]:
    """How much of the calibrated ensemble's lead is calibration and how much the forecast:
    CRPS and Brier of each model raw and calibrated, and of the calibrated baselines against
    the calibrated ensemble."""
    pairs = [(raw, cal) for cal, raw in CALIBRATED.items() if cal in results and raw in results]
    if len(pairs) < 2 or not all("brier" in results[m] for pair in pairs for m in pair):
        return []
    out = ["### Calibration or forecast?", "",
           "Relative change of CRPS and Brier score per lead: from each raw model to its "
           "calibrated self (calibration), and from each calibrated baseline to the calibrated "
           "ensemble (forecast); negative is better.", ""]
    for key, label in (("crps", "CRPS"), ("brier", "Brier score")):
        rows = [[f"{md.code(raw)} → {md.code(cal)}",
                 *(md.number(c / r - 1) for r, c in zip(results[raw][key], results[cal][key],
                                                         strict=True))] for raw, cal in pairs]
        rows += [[f"{md.code(cal)} → `ensemble`",
                  *(md.number(e / c - 1) for c, e in zip(results[cal][key],
                                                          results["ensemble"][key], strict=True))]
                 for cal in CALIBRATED if cal != "ensemble" and cal in results]
        leads = len(results["ensemble"][key])
        out += [f"{label}:", "", md.table(["change", *map(str, range(1, leads + 1))], rows), ""]
    return out


def rank_section(verification: dict) -> list[str]:
    """The ensemble's rank histogram at a few leads."""
    ranks = verification["models"].get("ensemble", {}).get("ranks")
    if not ranks or ranks[0][0] is None:
        return []
    shown_leads = [k for k in (1, 5, 10) if k <= len(ranks)]
    n_ranks = len(ranks[0])
    rows = [[str(k), *(md.number(v) for v in ranks[k - 1])] for k in shown_leads]
    return ["### Rank of the truth among the ensemble's members", "",
            f"Fraction of cells with 0..{n_ranks - 1} members below the truth (flat: "
            f"{md.number(1 / n_ranks)}). Crowded outer ranks mean the members alone are too "
            "close together; the ensemble's std adds the residual variance to their spread, "
            "and its calibration rescales the sum.", "",
            md.table(["lead", *map(str, range(n_ranks))], rows), ""]


def manifest_skill_section(manifest: dict) -> list[str]:
    out = []
    for part, title, how in (
            ("validation", "validation split", "recorded by training (and `--recalibrate`)"),
            ("test", "test sample", "recorded by `python benchmarks/bench_ensemble.py --store`")):
        skill = manifest.get(part, {}).get("ensemble")
        if not skill:
            continue
        rows = []
        for key in ("rmse", "persistence_rmse", "rmse_ratio_to_persistence", "picp_raw",
                    "picp_calibrated", "picp_band", "calibration_factors"):
            if key in skill:
                rows.append([md.code(key), *(md.number(v) for v in skill[key])])
        if "rmse_ratio_to_persistence" not in skill and "persistence_rmse" in skill:
            rows.insert(2, ["RMSE / persistence", *(md.number(a / b) for a, b in zip(
                skill["rmse"], skill["persistence_rmse"], strict=True))])
        leads = len(skill["rmse"])
        inits = skill.get("inits", [])
        stride = inits[1] - inits[0] if len(inits) > 1 else "?"
        out += [f"### The ensemble on the {title} (manifest `{part}`)", "",
                f"{len(skill.get('videos', []))} videos x {len(inits)} inits (every {stride}th "
                f"from frame {inits[0] if inits else '?'}), {how}.", "",
                md.table(["", *map(str, range(1, leads + 1))], rows), ""]
    return ["## The ensemble in the manifest", "", *out] if out else []


def pooled_text(summary: dict, yardstick: str = "") -> str:
    """The pooled ratio (``pooled_ratio<yardstick>``, e.g. ``_exh``), with its SEM when the
    summary has one (files of earlier versions do not); "–" when it has no such ratio (files
    made before the ``_whole`` yardstick, or no perfect score at all)."""
    value = summary.get(f"pooled_ratio{yardstick}")
    if value is None:
        return "–"
    sem = summary.get(f"pooled_ratio{yardstick}_sem")
    return f"{value:.3f}" + (f" ± {sem:.3f}" if sem is not None else "")


def ratio_text(summary: dict, key: str) -> str:
    """``summary[key]`` to 3 decimals, "–" where the summary lacks it or it is None."""
    value = summary.get(key)
    return "–" if value is None else f"{value:.3f}"


def mean_sem_text(summary: dict, ratio: str) -> str:
    """``<ratio>_mean ± <ratio>_sem`` to 3 decimals, "–" where there is no mean (no mission
    with a perfect score)."""
    mean, sem = summary.get(f"{ratio}_mean"), summary.get(f"{ratio}_sem")
    if mean is None:
        return "–"
    return f"{mean:.3f} ± {sem:.3f}" if sem is not None else f"{mean:.3f}"


def mission_rows(summary: dict) -> list[list[str]]:
    rows = []
    for model, planners in summary.items():
        for planner, s in planners.items():
            rows.append([
                md.code(model), md.code(planner),
                mean_sem_text(s, "ratio"), ratio_text(s, "ratio_max5"), pooled_text(s),
                mean_sem_text(s, "ratio_exh"),
                pooled_text(s, WHOLE), ratio_text(s, f"ratio{WHOLE}_max5"),
                str(s["n_zero_perfect"]), str(s["n_videos"])])
    return rows


def missions_section(missions: dict[str, dict], sources: dict, results_dir: str) -> list[str]:
    if not missions:
        return []
    out = ["## Glider missions", "",
           "Score / perfect knowledge with the same planner, mean ± SEM over videos (each "
           "video the mean of its runs); *max of runs*: the best run per video, then the mean "
           "(the paper's best-of-runs figure); *pooled*: total score / total perfect score, ± "
           "the ratio estimator's SEM over videos, the headline (a mission with a small perfect "
           "score can give a ratio of several, which inflates the mean and the max of runs); "
           "*vs exhaustive*: score / the exhaustive planner on the truth, a yardstick common to "
           "all planners; *vs whole mission*: score / the whole mission planned at once on the "
           "truth (`oceanlab.planning.whole_mission`: a beam search over whole-mission paths, "
           "then exact re-optimisation of 10-step windows, never below the 10-step perfect "
           "knowledge), the yardstick a forecast glider cannot outscore by seeing further than "
           "10 steps (– in files made before it). Missions whose perfect score is 0 (no band) "
           "are counted and left out of the ratios.", ""]
    paper = sources.get("paper_glider_ratio")
    if paper:
        out += ["The reference paper reports " + ", ".join(
            f"{v:.3f} ({k})" for k, v in paper.items()) + ".", ""]
    for name, data in missions.items():
        settings = data.get("settings", {})
        source = sources.get(name, {})
        out += [f"### {md.code(shown(Path(results_dir) / name))}", ""]
        if source.get("command"):
            out += [f"Made by {md.code(source['command'])}. {source.get('note', '')}".strip(), ""]
        out += [f"{settings.get('runs')} runs per video, seed {settings.get('seed')}, band "
                f"{settings.get('tmin')}-{settings.get('tmax')} °C, frames {settings.get('first')}"
                f"-{settings.get('end')}, horizon {settings.get('depth')}, "
                f"{settings.get('simulations')} MCTS simulations per step.", "",
                md.table(MISSION_COLUMNS, mission_rows(data["summary"])), ""]
    return out


def spans(numbers: list[int]) -> str:
    """Increasing integers as runs: [1, 2, 3, 5] -> '1-3, 5'."""
    runs: list[list[int]] = []
    for n in numbers:
        if runs and n == runs[-1][1] + 1:
            runs[-1][1] = n
        else:
            runs.append([n, n])
    return ", ".join(f"{a}-{b}" if b > a else str(a) for a, b in runs)


def rival_text(ensemble: list, rival: list, name: str) -> str:
    """At which leads the ensemble's RMSE is below ``rival``'s, and their ratio's range."""
    leads = [k + 1 for k, (a, b) in enumerate(zip(ensemble, rival, strict=True))
             if a is not None and b is not None and a < b]
    ratios = [a / b for a, b in zip(ensemble, rival, strict=True) if a is not None and b]
    where = f"at lead{'s' if len(leads) > 1 else ''} {spans(leads)}" if leads else "at no lead"
    return f"{md.code(name)} {where} (RMSE ratio {min(ratios):.3f}-{max(ratios):.3f})"


def beats_line(models: dict) -> list[str]:
    """One line: at which leads the ensemble's index RMSE beats persistence and damped
    persistence ([] without the ensemble or both)."""
    rivals = [m for m in PLUME_RIVALS if m in models]
    if "ensemble" not in models or not rivals:
        return []
    ensemble = models["ensemble"]["rmse"]
    texts = [rival_text(ensemble, models[m]["rmse"], m) for m in rivals]
    return [f"On the index's RMSE the `ensemble` beats {' and '.join(texts)}, of leads "
            f"1-{len(ensemble)}.", ""]


def plume_section(plume: dict | None, manifest: dict, sources: dict,
                  plume_file: str) -> list[str]:
    """The Nino-3.4 plume's skill per lead and model, from ``plume.json`` ([] without one)."""
    if not plume:
        return []
    source, step = sources.get(PLUME, {}), frame_step(manifest)
    band = f"{plume['band_level']:.0%}"
    out = [f"## {PLUME_HEADING}", ""]
    if source.get("command"):
        out += [f"Made by {md.code(source['command'])}.", ""]
    out += [f"{md.code(plume_file)}: the {plume['index']} index ({plume['box']}: the "
            f"cos(lat)-weighted mean of {plume['cells']} water cells of region "
            f"{md.code(plume['region'])} minus its monthly climatology of the training years), "
            f"forecast from {plume['inits']} test inits {plume['first_init']}.."
            f"{plume['last_init']} (test years {spans(plume['test_years'])}), leads "
            f"1-{plume['leads']}, by `index-persistence` (the observed anomaly at the init, "
            f"held) and each model, with its {band} band calibrated per lead on the "
            "validation videos ([design.md](design.md#the-protocol)). A lead is one frame"
            + (f" ({step})." if step else "."), "", *beats_line(plume["models"])]
    for key, heading in (("rmse", "RMSE of the index (°C)"),
                         ("acc", "Anomaly correlation of the index over inits"),
                         ("coverage", f"Coverage of the index's {band} band")):
        out += [f"### {heading}", "", per_lead_table(plume["models"], key), ""]
    return out


def in_source_order(missions: dict[str, dict], sources: dict) -> dict[str, dict]:
    """The mission files in the order ``sources.json`` lists them, then any others."""
    listed = [name for name in sources if name in missions]
    return {name: missions[name] for name in listed + [n for n in missions if n not in listed]}


@dataclass(frozen=True)
class StoredBundle:
    """A bundle's manifest and the stored results of its results folder."""

    results_dir: Path
    bundle_dir: Path
    manifest: dict
    results: dict
    verification: dict | None
    sources: dict
    missions: dict[str, dict]
    plume: dict | None

    @classmethod
    def read(cls, results_dir: str | Path, bundle_dir: str | Path) -> StoredBundle:
        results_dir = Path(results_dir)
        verification, plume = results_dir / TEST_VERIFICATION, results_dir / PLUME
        sources = load_sources(results_dir)
        return cls(results_dir, Path(bundle_dir), read_manifest(bundle_dir),
                   read_json(results_dir / TEST_RESULTS),
                   read_json(verification) if verification.is_file() else None, sources,
                   in_source_order(load_missions(results_dir), sources),
                   read_json(plume) if plume.is_file() else None)

    def inputs(self) -> list[str]:
        """The files the bundle's part of the page is made from, as the page names them."""
        names = [TEST_RESULTS, *([TEST_VERIFICATION] if self.verification else []),
                 *([PLUME] if self.plume else [])]
        return [*(shown(self.results_dir / n) for n in names),
                shown(self.bundle_dir / "manifest.json"),
                *(shown(self.results_dir / n) for n in self.missions)]

    def provenance(self) -> str:
        """Where the commands and notes come from, when ``sources.json`` says ("" if not)."""
        if not self.sources.get("provenance"):
            return ""
        return (f"The commands and notes come from "
                f"{md.code(shown(self.results_dir / SOURCES))}: {self.sources['provenance']}")

    def contents(self) -> str:
        """The links to the sections, the plume's where there is one."""
        if not self.plume:
            return CONTENTS
        return f"{CONTENTS} · [the {PLUME_HEADING}](#{anchor(PLUME_HEADING)})"

    def sections(self) -> list[str]:
        """The bundle, skill, calibration, the manifest's skill, the glider missions and the
        Nino-3.4 plume."""
        return [*bundle_section(self.manifest, shown(self.bundle_dir)),
                *skill_section(self.results, self.manifest, self.sources,
                               shown(self.results_dir / TEST_RESULTS)),
                *calibration_section(self.results, self.manifest, self.verification,
                                     self.missions),
                *manifest_skill_section(self.manifest),
                *missions_section(self.missions, self.sources, str(self.results_dir)),
                *plume_section(self.plume, self.manifest, self.sources,
                               shown(self.results_dir / PLUME))]


def other_bundles(bundle_dir: str | Path) -> list[StoredBundle]:
    """For the default bundle's page, every other shipped bundle with stored test results in
    its ``results_folder``; none for the page of any other bundle."""
    bundle_dir = Path(bundle_dir).resolve()
    if bundle_dir != paths.DEFAULT_BUNDLE.resolve():
        return []
    folders = {b: paths.results_folder(b) for b in paths.shipped_bundles()
               if b.resolve() != bundle_dir}
    return [StoredBundle.read(folder, bundle) for bundle, folder in folders.items()
            if (folder / TEST_RESULTS).is_file()]


def bundle_heading(stored: StoredBundle) -> str:
    """The title of another shipped bundle's section."""
    return f"Bundle {md.code(shown(stored.bundle_dir))}"


def anchor(title: str) -> str:
    """The anchor GitHub gives the first heading ``title`` (repeats get -1, -2 ...)."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def bundle_links(others: list[StoredBundle]) -> list[str]:
    """The link list to the other bundles' sections ([] when there are none)."""
    if not others:
        return []
    return ["", "Other shipped bundles: " + " · ".join(
        f"[{md.code(shown(o.bundle_dir))}](#{anchor(bundle_heading(o))})" for o in others)]


def other_section(stored: StoredBundle) -> list[str]:
    """Another shipped bundle's part of the page, its headings one level down."""
    parts = [f"## {bundle_heading(stored)}", "", data_warning(stored.manifest), ""]
    if stored.provenance():
        parts += [stored.provenance(), ""]
    return parts + [stored.contents(), "", *("#" + p if p.startswith("#") else p
                                    for p in stored.sections())]


def own_links(text: str, before: str) -> str:
    """``text``, a part of the page after ``before``, with its links to its own headings
    numbered as GitHub numbers the anchors of repeated headings."""
    earlier = Counter(anchor(title) for title in HEADING.findall(before))
    own = {anchor(title) for title in HEADING.findall(text)}

    def target(link: re.Match) -> str:
        name = link[1]
        return f"](#{name}-{earlier[name]})" if name in own and earlier[name] else link[0]
    return LOCAL_LINK.sub(target, text)


def results_page(results_dir: str | Path = RESULTS_DIR,
                 bundle_dir: str | Path = DEFAULT_BUNDLE) -> str:
    """``docs/results.md``: the bundle, skill per lead of every model and the glider missions;
    for the default bundle, then a section for each other shipped bundle with stored results."""
    stored = StoredBundle.read(results_dir, bundle_dir)
    others = other_bundles(bundle_dir)
    parts = ["# Results", "",
             generated_note([name for s in (stored, *others) for name in s.inputs()])]
    if stored.provenance():
        parts[-1] += "\n" + stored.provenance()
    parts += ["", data_warning(stored.manifest), "", stored.contents(), *bundle_links(others), "",
              *stored.sections()]
    page = "\n".join(parts).rstrip()
    for other in others:
        page += "\n\n" + own_links("\n".join(other_section(other)).rstrip(), page)
    return page + "\n"
