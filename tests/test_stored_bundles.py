"""Stored results per shipped bundle: ``--store`` on a second shipped bundle ``bundle-NAME``
writes its own files in ``results/NAME/``, and the generated results page and README block get
a section for it while the default bundle's part stays as it was."""

import json
import re
import shutil
from pathlib import Path

import pytest

from oceanlab import paths
from oceanlab.cli import main
from oceanlab.data.videos import spread_indices
from oceanlab.paths import DEFAULT_BUNDLE, RESULTS_DIR, results_folder
from oceanlab.protocol.inputs import Inputs
from oceanlab.protocol.plume import PLUME_MODELS
from oceanlab.protocol.stored import stored_plume
from oceanlab.registry import read_manifest
from oceanlab.reporting import markdown as md
from oceanlab.reporting.bundle_data import data_warning, frame_step
from oceanlab.reporting.plume_section import beats_line, spans
from oceanlab.reporting.readme import readme_block
from oceanlab.reporting.results_page import results_page

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def assets(tmp_path, monkeypatch, hadisst_bundle):
    """A copy of the shipped assets, with a tiny HadISST bundle as a second shipped bundle
    ``bundle-hadisst`` (nothing stored for it yet), in place of the real ones."""
    assets = tmp_path / "assets"
    shutil.copytree(DEFAULT_BUNDLE, assets / "bundle-cpu")
    shutil.copytree(RESULTS_DIR, assets / "results",  # not the shipped HadISST bundle's
                    ignore=shutil.ignore_patterns("hadisst"))
    shutil.copytree(hadisst_bundle, assets / "bundle-hadisst")
    monkeypatch.setattr(paths, "ASSETS", assets)
    monkeypatch.setattr(paths, "DEFAULT_BUNDLE", assets / "bundle-cpu")
    monkeypatch.setattr(paths, "RESULTS_DIR", assets / "results")
    return assets


def files(folder: Path) -> dict[Path, bytes]:
    return {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def default_part(text: str) -> list[str]:
    """The page's lines without what another bundle changes: the sources and the links."""
    text = re.sub(r"\n\nOther shipped bundles: [^\n]*", "", text)
    return [line for line in text.splitlines() if not line.startswith("Generated from")]


def test_results_folder_is_none_outside_the_assets(tmp_path):
    assert results_folder(DEFAULT_BUNDLE) == RESULTS_DIR
    assert results_folder(tmp_path / "bundle-cpu") is None
    assert results_folder(tmp_path / "bundle-hadisst") is None


def test_the_data_warning_says_what_the_data_are():
    manifest = {"data": {"source": "file", "path": "/somewhere/mine.nc",
                         "description": "file mine.nc"}}
    assert data_warning(manifest) == "> The bundle was trained and scored on file mine.nc."
    assert frame_step(manifest) is None
    assert frame_step({"data": {"source": "synthetic", "seed": 0}}) == "6 hours"


def test_a_second_shipped_bundle_stores_and_shows_its_own_results(assets, tmp_path):
    default, bundle = assets / "results", assets / "bundle-hadisst"
    assert results_folder(bundle) == default / "hadisst"
    own = default / "hadisst"
    before = files(default)
    page_before = results_page(default, assets / "bundle-cpu")
    block_before = readme_block(default, assets / "bundle-cpu")
    assert main(["evaluate", "--bundle", str(bundle), "--set", "test", "--videos", "1",
                 "--store", "--out", str(tmp_path / "eval")]) == 0
    assert main(["mission", "--bundle", str(bundle), "--videos", "1", "--runs", "1",
                 "--planner", "greedy", "--models", "ensemble",
                 "persistence", "--end", "16", "--tmin", "20", "--tmax", "35", "--store",
                 "--out", str(tmp_path / "missions")]) == 0
    assert sorted(p.name for p in own.iterdir()) == [
        "missions_full.json", "plume.json", "sources.json", "test_results.json",
        "test_verification.json"]
    assert {p: b for p, b in files(default).items() if own not in p.parents} == before

    readme = tmp_path / "README.md"
    shutil.copy(ROOT / "README.md", readme)
    assert main(["report", "--markdown", str(tmp_path / "results.md"), "--readme", str(readme),
                 "--stored", str(default), "--bundle", str(assets / "bundle-cpu")]) == 0
    page = (tmp_path / "results.md").read_text()
    heading = f"## Bundle `{bundle}`"
    head, section = page.split(f"\n\n{heading}\n")
    assert default_part(head) == default_part(page_before)
    assert f"`{own / 'test_results.json'}`" in page.splitlines()[3]  # named as a source
    assert "Other shipped bundles: [`" in head
    assert "> **Real data.** The bundle was trained and scored on HadISST monthly SST" in section
    assert "A lead is one frame (a month)." in section
    assert "[calibration](#calibration-1)" in section  # its own, not the default's
    assert "\n### The bundle\n" in section and "\n### Glider missions\n" in section
    assert "\n## " not in section
    assert f"`{own / 'missions_full.json'}`" in section

    block = readme_block(default, assets / "bundle-cpu")
    assert block.startswith(block_before + "\n\nBundle `")
    extra = block.removeprefix(block_before)
    assert "trained and scored on HadISST monthly SST" in extra and "| `ensemble` |" in extra
    assert "leads of a month" in extra and "(docs/results.md#bundle-" in extra
    assert extra.strip() in readme.read_text()


def test_evaluate_store_keeps_the_plume_of_a_bundle_that_covers_the_box(assets, tmp_path):
    bundle, own = assets / "bundle-hadisst", assets / "results" / "hadisst"
    assert main(["evaluate", "--bundle", str(bundle), "--set", "test", "--videos", "1",
                 "--store", "--out", str(tmp_path / "eval")]) == 0
    plume = json.loads((own / "plume.json").read_text())
    assert plume == read_manifest(bundle)["plume"]
    assert "evaluate" in json.loads((own / "sources.json").read_text())["plume.json"]["command"]
    videos = Inputs.resolve(bundle, "test").videos()
    video = videos[spread_indices(len(videos), 1)[0]]  # the one video evaluated
    years = sorted({int(str(t)[:4]) for t in video.times})
    assert plume["test_years"] == years and plume["leads"] == 6
    assert plume["inits"] == video.n_frames - 6 - 12  # a year of history, 6 leads
    assert list(plume["models"]) == ["index-persistence", *PLUME_MODELS]
    for scores in plume["models"].values():
        assert sorted(scores) == ["acc", "coverage", "rmse"]
        assert all(len(v) == 6 for v in scores.values())

    page = results_page(assets / "results", assets / "bundle-cpu")
    assert "[the Nino-3.4 plume](#nino-34-plume)" in page
    section = page.split("\n### Nino-3.4 plume\n")[1]
    assert f"from {plume['inits']} test inits {plume['first_init']}.." in section
    for key in ("rmse", "acc", "coverage"):
        row = [md.number(v) for v in plume["models"]["ensemble"][key]]
        assert f"| `ensemble` | {' | '.join(row)} |" in section
    assert beats_line(plume["models"])[0] in section


def test_the_synthetic_bundle_stores_no_plume():
    inputs = Inputs.resolve(DEFAULT_BUNDLE, "test")
    assert stored_plume(inputs, list(PLUME_MODELS), [0]) is None
    assert "plume" not in read_manifest(DEFAULT_BUNDLE)
    assert not (RESULTS_DIR / "plume.json").exists()


def test_the_plume_line_says_where_the_ensemble_beats_persistence_either_way():
    assert spans([1, 2, 3, 5, 7, 8]) == "1-3, 5, 7-8"
    models = {"ensemble": {"rmse": [0.1, 0.2, 0.5, 0.3]},
              "persistence": {"rmse": [0.2, 0.3, 0.4, 0.4]},
              "damped-persistence": {"rmse": [0.05, 0.1, 0.2, 0.2]}}
    assert beats_line(models)[0] == (
        "On the index's RMSE the `ensemble` beats `persistence` at leads 1-2, 4 (RMSE ratio "
        "0.500-1.250) and `damped-persistence` at no lead (RMSE ratio 1.500-2.500), of leads "
        "1-4.")
    assert beats_line({"ensemble": models["ensemble"]}) == []
