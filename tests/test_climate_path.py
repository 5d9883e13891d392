"""A coarse, wide climate file (HadISST's flavour: global units, int64 lat/lon, under 16 cells
north-south, 18 years of months) through ``data info`` -> ``train`` (tiny) -> ``evaluate`` ->
``mission`` -> ``report`` with options alone, cut into non-square tiles, on the climate split
that ``--split auto`` chooses; then the app on that bundle."""

import json
from pathlib import Path

import flavours
import pytest
from streamlit.testing.v1 import AppTest

from oceanlab.cli import main
from oceanlab.protocol.results import load_results
from oceanlab.registry import load_bundle

APP = str(Path(__file__).resolve().parent.parent / "app.py")
TINY = ["--members", "2", "--filters", "4", "--epochs", "1", "--steps-per-epoch", "2",
        "--next-frame-epochs", "0", "--residual-epochs", "1", "--residual-steps-per-epoch", "1",
        "--batch", "2", "--window", "8", "--warmup", "4", "--crop", "0", "--calib-videos", "2",
        "--calib-stride", "1", "--threads", "1", "--quiet"]


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    return flavours.write_coarse_monthly(tmp_path_factory.mktemp("coarse"))  # 2000-2017, 6x22


def test_info_keeps_a_small_grid_whole_and_tests_on_the_last_years(coarse, capsys):
    assert main(["data", "info", str(coarse.path)]) == 0
    out, err = capsys.readouterr()
    assert "1 region x 216 frames x 6 x 22 cells" in out
    assert "the whole grid (6x22 cells) as one region (--tile auto)" in out
    assert "--split auto chose the climate split" in out and "2015/16 El Nino" in out
    assert "test 2013-01..2017-12" in out and "leads 6 from init 12" in out
    assert "monthly frames: forecasting 6 leads (months) from init 12" in err


def test_a_coarse_file_goes_through_every_command_in_non_square_tiles(coarse, tmp_path, capsys,
                                                                      monkeypatch):
    path = str(coarse.path)
    bundle = tmp_path / "bundle"
    assert main(["train", "--data", path, "--tile", "6x11", *TINY, "--out", str(bundle),
                 "--components", "ensemble,baselines"]) == 0
    err = capsys.readouterr().err
    assert "tiles of 6x11 cells from the 6x22 grid: 2 regions kept (--tile 6x11)" in err
    manifest = load_bundle(bundle).manifest
    spec = manifest["data_spec"]
    assert spec["tile"] == "6x11" and spec["leads"] == 6 and spec["first"] == 12
    assert spec["split"]["edges"] == [0, 60, 108, 156, 216]  # 2000, 2005, 2009, 2013, end
    assert spec["split"]["rotate"] is False and manifest["config"]["leads"] == 6

    results = tmp_path / "eval"
    assert main(["evaluate", "--bundle", str(bundle), "--videos", "2",
                 "--out", str(results)]) == 0
    out, err = capsys.readouterr()
    assert "not the bundle's own data" not in err and "persistence" in out
    ds = load_results(results)
    assert list(ds["lead"].values) == [1, 2, 3, 4, 5, 6]

    missions = tmp_path / "missions"
    assert main(["mission", "--bundle", str(bundle), "--videos", "1", "--runs", "1",
                 "--planner", "greedy", "--horizon", "2", "--models", "persistence",
                 "--out", str(missions)]) == 0
    summary = json.loads((missions / "missions.json").read_text())
    assert summary["settings"]["first"] == 12 and summary["settings"]["end"] == 28
    capsys.readouterr()

    report = tmp_path / "report.html"
    assert main(["report", "--results", str(results), "--missions", str(missions),
                 "--out", str(report)]) == 0
    assert "persistence" in report.read_text()

    monkeypatch.setenv("OCEANLAB_BUNDLE", str(bundle))
    monkeypatch.setenv("OCEANLAB_CACHE", str(tmp_path / "app-cache"))
    at = AppTest.from_file(APP, default_timeout=60).run()
    assert not at.exception, [e.value for e in at.exception]
    assert at.session_state["source"].tile == "6x11"
    assert at.text_input(key="data_tile").value == "6x11"
    for page in ("pages/1_Forecast_explorer.py", "pages/2_Confidence_bounds.py",
                 "pages/3_Glider_mission.py"):
        at.switch_page(page).run()
        assert not at.exception, (page, [e.value for e in at.exception])


def test_a_glider_starts_inside_a_grid_smaller_than_its_margin():
    import numpy as np

    from oceanlab.planning.world import START_MARGIN, random_water_start

    rng = np.random.default_rng(0)
    starts = {random_water_start(np.ones((6, 11), bool), rng) for _ in range(50)}
    assert START_MARGIN == 5 and {y for y, _ in starts} <= {2, 3}  # 2 cells in: all it allows
    assert {x for _, x in starts} <= set(range(2, 9))
    assert all(5 <= y < 15 for y, _ in
               (random_water_start(np.ones((20, 20), bool), rng) for _ in range(20)))
