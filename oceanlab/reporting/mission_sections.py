"""The results page's glider tables: the stored missions per model and planner against
each yardstick, and the planner's U from the forecast's cdf beside the normal U; the ratio
texts the README's glider figures share."""

from __future__ import annotations

from pathlib import Path

from oceanlab.reporting import markdown as md
from oceanlab.reporting.generated import shown

MISSION_COLUMNS = ("model", "planner", "ratio (mean ± SEM)", "max of runs", "pooled (± SEM)",
                   "vs exhaustive (mean ± SEM)", "vs whole mission: pooled (± SEM)",
                   "vs whole mission: max of runs", "no-band missions", "videos scored")
WHOLE = "_whole"  # the summaries against the whole mission planned on the truth
U_FILES = {"forecast": "missions_u_forecast.json", "normal": "missions_u_normal.json"}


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
    """One row per model and planner of a missions file's summary (``MISSION_COLUMNS``)."""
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
    """Glider missions: what the ratios mean, then one table per stored missions file, with
    its command and settings ([] without any)."""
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


def in_source_order(missions: dict[str, dict], sources: dict) -> dict[str, dict]:
    """The mission files in the order ``sources.json`` lists them, then any others."""
    listed = [name for name in sources if name in missions]
    return {name: missions[name] for name in listed + [n for n in missions if n not in listed]}
