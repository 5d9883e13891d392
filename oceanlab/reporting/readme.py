"""The README's results block: the headline table per model of the shipped bundle and links
to the detailed figures in docs/results.md and docs/benchmarks.md; then the headline table of
every other shipped bundle with stored results."""

from __future__ import annotations

from pathlib import Path

from oceanlab import atomic
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.reporting import markdown as md
from oceanlab.reporting.bundle_data import data_origin, frame_step
from oceanlab.reporting.mission_sections import pooled_text
from oceanlab.reporting.results_page import StoredBundle, anchor, bundle_heading, other_bundles
from oceanlab.reporting.stored import RESULTS_DIR, load_benchmarks

README_BEGIN = "<!-- results:begin -->"
README_END = "<!-- results:end -->"
FULL_PROTOCOL = "missions_full.json"  # the paper's fig. 6 protocol: 40 test videos x 5 runs
HEADS = "heads"  # benchmark records of the member heads: heads.json, heads_<budget>.json
PILOT = "pilot"  # the benchmark record of the member families at equal training wall time
CALIBRATED = "-cal"  # a baseline with the ensemble's calibration (models.calibrated; no torch here)


def readme_block(results_dir: str | Path = RESULTS_DIR,
                 bundle_dir: str | Path = DEFAULT_BUNDLE) -> str:
    """The README's headline table (``headline``) and the links to the detailed figures
    (``links_line``); then, for the default bundle, the headline table of every other shipped
    bundle with stored results."""
    stored = StoredBundle.read(results_dir, bundle_dir)
    parts = headline(stored)
    links = links_line(stored, load_benchmarks(Path(results_dir) / "benchmarks"))
    if links:
        parts += ["", links]
    for other in other_bundles(bundle_dir):
        parts += ["", *other_headline(other)]
    return "\n".join(parts)


def headline(stored: StoredBundle) -> list[str]:
    """Per base model (the calibrated baselines are left to docs/results.md), RMSE over
    persistence's and the 68% band's PICP at the first and last lead, CRPS at the last and the
    MCTS glider's pooled score over perfect knowledge at the full protocol (``FULL_PROTOCOL``,
    when stored); then the data and the glider's protocol."""
    results, info = stored.results, stored.manifest.get("test_results_info", {})
    full = stored.missions.get(FULL_PROTOCOL, {})
    missions, settings = full.get("summary", {}), full.get("settings", {})
    leads = len(next(iter(results.values()))["rmse"])
    persistence = results.get("persistence", {}).get("rmse")

    def skill(r: dict, lead: int) -> str:
        """RMSE over persistence's at ``lead`` (an index), "–" without persistence."""
        return md.number(r["rmse"][lead] / persistence[lead]) if persistence else "–"
    rows = []
    calibrated = [model for model in results if model.endswith(CALIBRATED)]
    for model, r in results.items():
        if model in calibrated:
            continue
        glider = missions.get(model, {}).get("mcts")
        rows.append([md.code(model), skill(r, 0), skill(r, -1), md.number(r["picp"][0]),
                     md.number(r["picp"][-1]), md.number(r["crps"][-1]),
                     pooled_text(glider) if glider else "–"])
    header = ["model", "RMSE / persistence, lead 1", f"RMSE / persistence, lead {leads}",
              "PICP lead 1", f"PICP lead {leads}", f"CRPS lead {leads} (°C)",
              "glider / perfect (MCTS, pooled)"]
    glider = (f" Glider: total score / total score with perfect knowledge (± SEM over videos), "
              f"{settings.get('videos', '?')} test videos × {settings.get('runs', '?')} runs "
              f"(`{FULL_PROTOCOL}`).") if missions else ""
    return [md.table(header, rows), "",
            f"Data: {info.get('data', '?')}; {info.get('n_videos', '?')} "
            f"{info.get('split', 'test')} videos, {info.get('n_inits', '?')} inits, leads of "
            f"{frame_step(stored.manifest) or 'one frame'}. PICP: the 68% band.{glider}"
            + (f" The calibrated baselines ({', '.join(md.code(m) for m in calibrated)}) are "
               f"in docs/results.md." if calibrated else "")]


def other_headline(stored: StoredBundle) -> list[str]:
    """Another shipped bundle's headline table, under what its data are."""
    link = f"docs/results.md#{anchor(bundle_heading(stored))}"
    return [f"{bundle_heading(stored)}, trained and scored on {data_origin(stored.manifest)} "
            f"([docs/results.md]({link}) has the rest):", "", *headline(stored)]


def heads_record(benchmarks: dict[str, dict]) -> str | None:
    """The name of the longest-trained member-heads record (of those, the one with the most
    variants, then the latest); None without any."""
    names = [name for name in benchmarks if name.split("_")[0] == HEADS]
    if not names:
        return None
    return max(names, key=lambda n: (benchmarks[n]["result"]["epochs"],
                                     len(benchmarks[n]["result"]["heads"]),
                                     benchmarks[n].get("recorded", "")))


def links_line(stored: StoredBundle, benchmarks: dict[str, dict]) -> str:
    """Where the figures the headline leaves out are: every model and planner on the glider
    and the calibration in docs/results.md, the member families' pilot and the member
    heads in docs/benchmarks.md (each where stored; "" when none is)."""
    links = []
    if stored.missions:
        links.append(("every model and planner on the glider, against each yardstick",
                      "docs/results.md#glider-missions"))
    if "coverage" in stored.results.get("ensemble", {}):
        links.append(("the calibration and its targets", "docs/results.md#calibration"))
    if PILOT in benchmarks:
        links.append(("the member families at equal training wall time",
                      f"docs/benchmarks.md#{anchor(PILOT)}"))
    heads = heads_record(benchmarks)
    if heads:
        links.append(("the member heads at equal cost", f"docs/benchmarks.md#{anchor(heads)}"))
    if not links:
        return ""
    return "In detail: " + " · ".join(f"[{text}]({target})" for text, target in links) + "."


def write_readme_block(readme: str | Path, results_dir: str | Path = RESULTS_DIR,
                       bundle_dir: str | Path = DEFAULT_BUNDLE) -> Path:
    """Replace the README's ``README_BEGIN`` ... ``README_END`` block by ``readme_block``."""
    readme = Path(readme)
    text = md.replace_block(readme.read_text(), readme_block(results_dir, bundle_dir),
                            README_BEGIN, README_END)
    atomic.write_text(readme, text)
    return readme
