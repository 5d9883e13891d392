"""The README's results block: the headline table per model, the glider's planners, the
calibration targets and the member heads; then the headline table of every other shipped
bundle with stored results."""

from __future__ import annotations

from pathlib import Path

from oceanlab import atomic
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.reporting import markdown as md
from oceanlab.reporting.bundle_data import data_origin, frame_step
from oceanlab.reporting.calibration_sections import targets_table
from oceanlab.reporting.mission_sections import WHOLE, mean_sem_text, pooled_text, ratio_text
from oceanlab.reporting.pilot import pilot_runs
from oceanlab.reporting.results_page import StoredBundle, anchor, bundle_heading, other_bundles
from oceanlab.reporting.stored import RESULTS_DIR, load_benchmarks

README_BEGIN = "<!-- results:begin -->"
README_END = "<!-- results:end -->"
FULL_PROTOCOL = "missions_full.json"  # the paper's fig. 6 protocol: 40 test videos x 5 runs
HEADS = "heads"  # benchmark records of the member heads: heads.json, heads_<budget>.json


def readme_block(results_dir: str | Path = RESULTS_DIR,
                 bundle_dir: str | Path = DEFAULT_BUNDLE) -> str:
    """The README's headline table (``headline``), the glider's planners, the calibration
    targets and the member families' pilot (or, before it, the member heads); then, for the
    default bundle, the headline table of every other shipped bundle with stored results."""
    stored = StoredBundle.read(results_dir, bundle_dir)
    results = stored.results
    full = stored.missions.get(FULL_PROTOCOL, {})
    parts = headline(stored)
    if full.get("summary"):
        parts += ["", *planners_block(full)]
    if "coverage" in results.get("ensemble", {}):
        parts += ["", "Calibration targets on the same inits (the calibrated `ensemble`; "
                  "[docs/results.md](docs/results.md#calibration) has the rest):", "",
                  targets_table(results)]
    benchmarks = load_benchmarks(Path(results_dir) / "benchmarks")
    members = families_block(benchmarks) or heads_block(benchmarks)  # the newest pilot first
    if members:
        parts += ["", *members]
    for other in other_bundles(bundle_dir):
        parts += ["", *other_headline(other)]
    return "\n".join(parts)


def headline(stored: StoredBundle) -> list[str]:
    """Per model, RMSE and PICP at the first and last lead, CRPS at the last, and the MCTS
    glider score of the full protocol (``FULL_PROTOCOL``, when stored); then the data."""
    results, info = stored.results, stored.manifest.get("test_results_info", {})
    missions = stored.missions.get(FULL_PROTOCOL, {}).get("summary", {})
    leads = len(next(iter(results.values()))["rmse"])
    persistence = results.get("persistence", {}).get("rmse")
    rows = []
    for model, r in results.items():
        glider = missions.get(model, {}).get("mcts")  # the pooled ratio: see planners_block
        rows.append([
            md.code(model), md.number(r["rmse"][0]), md.number(r["rmse"][-1]),
            md.number(r["rmse"][-1] / persistence[-1]) if persistence else "–",
            md.number(r["picp"][0]), md.number(r["picp"][-1]), md.number(r["crps"][-1]),
            pooled_text(glider) if glider else "–",
            pooled_text(glider, WHOLE) if glider else "–"])
    header = ["model", "RMSE lead 1 (°C)", f"RMSE lead {leads} (°C)",
              f"lead {leads} / persistence", "PICP lead 1", f"PICP lead {leads}",
              f"CRPS lead {leads} (°C)", "glider / perfect (MCTS, pooled)",
              "glider / whole mission (MCTS, pooled)"]
    return [md.table(header, rows), "",
            f"Data: {info.get('data', '?')}; {info.get('n_videos', '?')} "
            f"{info.get('split', 'test')} videos, {info.get('n_inits', '?')} inits, leads of "
            f"{frame_step(stored.manifest) or 'one frame'}. PICP: the 68% band."]


def other_headline(stored: StoredBundle) -> list[str]:
    """Another shipped bundle's headline table, under what its data are."""
    link = f"docs/results.md#{anchor(bundle_heading(stored))}"
    return [f"{bundle_heading(stored)}, trained and scored on {data_origin(stored.manifest)} "
            f"([docs/results.md]({link}) has the rest):", "", *headline(stored)]


def planners_block(full: dict) -> list[str]:
    """The glider at the full protocol: the ensemble with each planner, mean ± SEM over
    videos, the mean of each video's best run (the paper's figure) and the pooled ratio,
    against the paper's perfect knowledge and against the whole mission planned on the truth
    ("–" in a file made before that yardstick)."""
    settings = full.get("settings", {})
    ensemble = full["summary"].get("ensemble", {})
    rows = [[md.code(planner), pooled_text(s), pooled_text(s, "_exh"), pooled_text(s, WHOLE),
             mean_sem_text(s, "ratio"), ratio_text(s, "ratio_max5"),
             ratio_text(s, f"ratio{WHOLE}_max5")]
            for planner, s in ensemble.items()]
    best = max(((model, planners["mcts"]["pooled_ratio"]) for model, planners in
                full["summary"].items() if "mcts" in planners), key=lambda item: item[1])
    return [f"Glider (`{FULL_PROTOCOL}`): score / perfect knowledge (the same planner on the "
            f"true frames), {settings.get('videos', '?')} test videos × {settings.get('runs', '?')}"
            " runs. *Pooled*: total score / total perfect score, ± its SEM over videos; "
            "*mean*: of each video's mean ratio, ± SEM; *best run*: each video's best run, then "
            "the mean (the paper's figure). A mission whose perfect score is small gives a "
            "ratio far above 1 when the forecast's spread leads the glider to a band the "
            f"{settings.get('depth', '?')}-step horizon of perfect knowledge does not see, so "
            "the mean and best run are "
            f"inflated; the pooled ratio is the headline. Highest pooled with MCTS: "
            f"{md.code(best[0])}. The `ensemble` with every planner (`lawnmower` and `random` "
            "ignore the forecast; their perfect knowledge is the exhaustive planner's), against "
            "one yardstick for all, the exhaustive planner on the truth, and against the strong "
            "one, the whole mission planned at once on the truth (`planning.whole_mission`: "
            "it sees past the horizon, so a glider's ratio to it is not inflated by the "
            f"horizon){whole_note(ensemble)}:", "",
            md.table(["planner", "pooled (± SEM)", "pooled vs exhaustive on the truth",
                      "pooled vs the whole mission on the truth", "mean ± SEM", "best run",
                      "best run vs the whole mission"], rows, numeric=False)]


def whole_note(summary: dict[str, dict]) -> str:
    """A note for a file of (planner) summaries made before the whole-mission yardstick."""
    if any(f"pooled_ratio{WHOLE}" in s for s in summary.values()):
        return ""
    return (f"; `{FULL_PROTOCOL}` was made before that yardstick, so its columns are – until "
            "the protocol is rerun")


def families_block(benchmarks: dict[str, dict]) -> list[str]:
    """The member families at equal training wall time (the ``pilot`` record): per run, its
    budget and the calibrated ensemble's skill at the first and last lead, CRPS and the
    forecast time per init; the shipped bundle last."""
    record = benchmarks.get("pilot")
    if record is None:
        return []
    result = record["result"]
    rows = [[md.code(name), md.plain(round(minutes, 1)),
             md.number(run["ensemble"]["ratio_to_persistence"][0]),
             md.number(run["ensemble"]["ratio_to_persistence"][-1]),
             md.number(run["ensemble"]["mean_crps"]),
             f"{run['cost']['ms_per_init']:.0f} ms"] for name, run, minutes, _ in
            pilot_runs(result)]
    reference = result["reference"]
    return [f"Member families at equal training wall time (`{record['command']}`: the cpu "
            "preset of each family, its members trained for the same minutes on the 2 cores, "
            f"scored on every {result['init_stride']}th init of the same "
            f"{len(result['videos'])} test videos; [docs/benchmarks.md](docs/benchmarks.md#pilot)"
            " has every figure):", "",
            md.table(["run", "member minutes", "RMSE / persistence, lead 1",
                      f"lead {len(reference['ensemble']['rmse'])}", "CRPS (°C)",
                      "forecast per init"], rows, numeric=False)]


def heads_block(benchmarks: dict[str, dict]) -> list[str]:
    """The member heads compared at equal cost: the longest-trained heads record (of those,
    the one with the most variants, then the latest)."""
    records = [r for name, r in benchmarks.items() if name.split("_")[0] == HEADS]
    if not records:
        return []
    record = max(records, key=lambda r: (r["result"]["epochs"], len(r["result"]["heads"]),
                                         r.get("recorded", "")))
    result = record["result"]
    rows = [[md.code(head), md.number(h["ratio_to_persistence"][0]),
             md.number(h["ratio_to_persistence"][-1]), md.number(h["picp_raw"][0]),
             md.number(h["picp_raw"][-1]), f"{h['training_s'] / 60:.1f} min",
             f"{h['forecast_s_per_init'] * 1000:.0f} ms"] for head, h in result["heads"].items()]
    leads = len(next(iter(result["heads"].values()))["rmse"])
    return [f"Member heads at equal cost (`{record['command']}`: {result['members']} members, "
            f"{result['epochs']} epochs, the same {len(result['videos'])} test videos × "
            f"{len(result['inits'])} inits; `delta` is the paper's, `advect` warps the last "
            "frame along a learned displacement, `:1,2,4` dilates the three layers' gate "
            "convolutions; the shipped bundle has `delta`):", "",
            md.table(["head", "RMSE / persistence, lead 1", f"lead {leads}", "raw PICP lead 1",
                      f"lead {leads}", "training", "forecast per init"], rows, numeric=False)]


def write_readme_block(readme: str | Path, results_dir: str | Path = RESULTS_DIR,
                       bundle_dir: str | Path = DEFAULT_BUNDLE) -> Path:
    """Replace the README's ``README_BEGIN`` ... ``README_END`` block by ``readme_block``."""
    readme = Path(readme)
    text = md.replace_block(readme.read_text(), readme_block(results_dir, bundle_dir),
                            README_BEGIN, README_END)
    atomic.write_text(readme, text)
    return readme
