"""Bundles the CLI trains on a short monthly series (tests/short_bundles.py): every page of the
app on a 1-lead and a 2-lead bundle, Compare included, with no traceback; and the mission and
evaluate commands on a 2-lead bundle of data that never reach the default band."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import short_bundles
from streamlit.testing.v1 import AppTest

from oceanlab.cli import main
from oceanlab.constants import DEFAULT_TMIN
from oceanlab.data.spec import DataSpec
from oceanlab.protocol.missions import mission_window, split_band
from oceanlab.protocol.results import load_results
from oceanlab.registry import read_manifest

APP = str(Path(__file__).resolve().parent.parent / "app.py")
PAGES = ("pages/1_Forecast_explorer.py", "pages/2_Confidence_bounds.py",
         "pages/3_Glider_mission.py")


@pytest.fixture(scope="module")
def bundles(tmp_path_factory) -> dict[int, Path]:
    """leads -> a tiny bundle: 1 lead on the file as written, 2 leads on it 6 degC colder
    (never reaching the default band)."""
    folder = tmp_path_factory.mktemp("short")
    warm = short_bundles.write_monthly(folder)
    cold = short_bundles.write_monthly(folder, offset=-6.0)
    return {1: short_bundles.train_bundle(warm, folder / "bundle-1", 1),
            2: short_bundles.train_bundle(cold, folder / "bundle-2", 2)}


def problems(at: AppTest) -> list[str]:
    return [e.value for e in at.exception] + [e.value for e in at.error]


@pytest.mark.parametrize("leads", [1, 2])
def test_every_page_and_compare_on_a_short_lead_bundle(bundles, leads, tmp_path, monkeypatch):
    monkeypatch.setenv("OCEANLAB_BUNDLE", str(bundles[leads]))
    monkeypatch.setenv("OCEANLAB_CACHE", str(tmp_path / "cache"))
    at = AppTest.from_file(APP, default_timeout=60).run()
    assert not problems(at), problems(at)
    for page in PAGES:
        at.switch_page(page).run()
        assert not problems(at), (page, problems(at))
    at.session_state["glider_model"] = "persistence"
    at.session_state["glider_planner"] = "greedy"
    at.run()
    at.button(key="glider_step").click().run()
    session = at.session_state["glider"]
    assert session.mission.planner.depth == leads  # the plan reaches as far as the forecast
    while not session.done:
        session.step()
    at.run()
    at.multiselect(key="compare_planners").set_value(["greedy", "mcts", "random"])
    at.button(key="glider_compare").click().run()
    assert not problems(at), problems(at)
    table = at.dataframe[0].value
    assert list(table["planner"]) == ["exhaustive", "greedy", "mcts", "random"]
    assert table["score"].iloc[1] == session.score  # the live mission, replayed whole
    assert any(c.key == "glider_compare_chart" for c in at.get("plotly_chart"))


def test_a_mission_follows_the_bundles_leads_and_band(bundles, tmp_path, capsys):
    bundle = bundles[2]
    out = tmp_path / "missions"
    assert main(["mission", "--bundle", str(bundle), "--videos", "1", "--runs", "2",
                 "--planner", "greedy", "--models", "persistence", "--out", str(out)]) == 0
    printed, err = capsys.readouterr()
    settings = json.loads((out / "missions.json").read_text())["settings"]
    spec = DataSpec.from_manifest(read_manifest(bundle))
    test = spec.splits(spec.open(progress=False))["test"]
    tmin, tmax, from_data = split_band(test, spec.first)
    assert from_data and tmax < DEFAULT_TMIN  # the data never reach 17-17.5 degC
    assert settings["depth"] == 2 and settings["first"] == 10 and settings["end"] == 11
    assert (settings["tmin"], settings["tmax"]) == (tmin, tmax) and "note:" in err
    assert "nan" not in printed
    if not np.any(json.loads((out / "missions.json").read_text())["perfect_mean"]["greedy"]):
        assert "perfect knowledge scored 0 in every mission" in printed

    # a band every cell is in: perfect knowledge scores, and the ratios are numbers
    assert main(["mission", "--bundle", str(bundle), "--videos", "1", "--runs", "2",
                 "--planner", "greedy", "--models", "persistence", "--tmin", "-5", "--tmax",
                 "40", "--out", str(tmp_path / "wide")]) == 0
    printed = capsys.readouterr().out
    assert "perfect knowledge scored 0" not in printed and "nan" not in printed
    row = next(line for line in printed.splitlines() if line.startswith("persistence"))
    assert float(row.split()[2]) > 0


def test_a_mission_with_no_perfect_score_says_so(bundles, tmp_path, capsys):
    """A band only the first frame (where nothing scores) reaches: every perfect score is 0."""
    bundle = bundles[2]
    spec = DataSpec.from_manifest(read_manifest(bundle))
    video = spec.splits(spec.open(progress=False))["test"][0]
    warmest = float(np.nanmax(video.frames[10]))
    assert warmest > np.nanmax(video.frames[11]) + 0.02
    assert main(["mission", "--bundle", str(bundle), "--videos", "1", "--runs", "1",
                 "--planner", "greedy", "--models", "persistence", "--tmin",
                 f"{warmest - 0.001:.4f}", "--tmax", f"{warmest + 0.01:.4f}",
                 "--out", str(tmp_path / "missions")]) == 0
    printed = capsys.readouterr().out
    assert "perfect knowledge scored 0 in every mission" in printed and "nan" not in printed


@pytest.mark.parametrize("argv, remedy", [
    (["--horizon", "5"], ["--horizon", "2"]),  # deeper than the forecast's 2 leads
    (["--end", "12"], ["--end", "11"]),  # past the last frame a 2-step plan allows
])
def test_a_refused_mission_names_a_remedy_that_works(bundles, tmp_path, capsys, argv, remedy):
    common = ["mission", "--bundle", str(bundles[2]), "--videos", "1", "--runs", "1",
              "--planner", "greedy", "--models", "persistence"]
    assert main([*common, *argv, "--out", str(tmp_path / "refused")]) == 2
    err = capsys.readouterr().err
    assert f"choose {remedy[0]} in " in err and err.strip().endswith(f"..{remedy[1]}"), err
    assert main([*common, *remedy, "--out", str(tmp_path / "remedied")]) == 0


def test_too_short_videos_say_by_how_much():
    with pytest.raises(ValueError, match="needs 12 frames, 1 more than they have"):
        mission_window(11, 10, 1, 1)
    with pytest.raises(ValueError, match=r"choose --horizon in 1\.\.1$"):
        mission_window(12, 10, 2, 2)
    assert mission_window(13, 10, 2, 2) == 11
    assert mission_window(200, 10, 10, 10) == 180  # the paper's


def test_evaluate_scores_the_band_a_mission_uses(bundles, tmp_path, capsys):
    bundle = bundles[2]
    assert main(["evaluate", "--bundle", str(bundle), "--models", "persistence",
                 "--out", str(tmp_path / "eval")]) == 0
    assert "note:" in capsys.readouterr().err
    assert main(["mission", "--bundle", str(bundle), "--videos", "2", "--runs", "1",
                 "--planner", "greedy", "--models", "persistence",
                 "--out", str(tmp_path / "missions")]) == 0
    settings = json.loads((tmp_path / "missions" / "missions.json").read_text())["settings"]
    ds = load_results(tmp_path / "eval")
    assert ds.attrs["tmin"] < DEFAULT_TMIN
    assert (ds.attrs["tmin"], ds.attrs["tmax"]) == (settings["tmin"], settings["tmax"])
    assert np.isfinite(ds["brier"].sel(model="persistence")).all()
