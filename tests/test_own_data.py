"""A scientist's own file end to end: ``data info`` -> ``train`` (tiny) -> ``evaluate`` ->
``mission`` -> ``report`` through the CLI alone, then the app on that bundle, on a monthly CF
analysis in packed Kelvin with 0-360 longitudes (tests/flavours.py); and the misfits that
must fail fast with one line."""

import json
import time
from pathlib import Path

import flavours
import pytest
from streamlit.testing.v1 import AppTest

from oceanlab.cli import main
from oceanlab.data.spec import DataSpec
from oceanlab.protocol import stored
from oceanlab.protocol.inputs import Inputs
from oceanlab.protocol.results import load_results
from oceanlab.registry import load_bundle, read_manifest

APP = str(Path(__file__).resolve().parent.parent / "app.py")
# 54 monthly frames of one 16x16 tile: videos of 11 frames hold an init from frame 9 with 1
# lead; the members see 4 true frames before they roll out.
DATA = ["--tile", "16", "--leads", "1", "--first", "9"]
TINY = ["--members", "2", "--filters", "4", "--epochs", "1", "--steps-per-epoch", "2",
        "--next-frame-epochs", "0", "--residual-epochs", "1", "--residual-steps-per-epoch", "1",
        "--batch", "2", "--window", "8", "--warmup", "4", "--crop", "0", "--calib-videos", "2",
        "--calib-stride", "1", "--threads", "1", "--quiet"]


@pytest.fixture(scope="module")
def monthly(tmp_path_factory):
    return flavours.write_monthly_analysis(tmp_path_factory.mktemp("monthly"))


def test_a_monthly_file_goes_through_every_command(monthly, tmp_path, capsys, monkeypatch):
    path = str(monthly.path)
    assert main(["data", "info", path, *DATA]) == 0
    info = capsys.readouterr().out
    assert "54 frames" in info and "--split auto" in info and "leads 1 from init 9" in info

    bundle = tmp_path / "bundle"
    assert main(["train", "--data", path, *DATA, *TINY, "--out", str(bundle),
                 "--components", "ensemble,baselines"]) == 0
    err = capsys.readouterr().err
    assert "data: file ts_Amon_analysis.nc; tiles of 16x16 cells from the 18x20 grid" in err
    assert "monthly frames, but the climate split needs at least 14 calendar years" in err
    assert "videos of 11 frames" in err
    manifest = load_bundle(bundle).manifest
    spec = manifest["data_spec"]
    assert spec["path"] == str(monthly.path.resolve()) and spec["tile"] == "16x16"
    assert spec["leads"] == 1 and spec["first"] == 9 and spec["split"]["length"] >= 11
    assert manifest["config"]["leads"] == 1
    assert load_bundle(bundle).component("baselines")[0]["leads"] == 1

    results = tmp_path / "eval"  # no --data: the bundle's own file, split and leads
    assert main(["evaluate", "--bundle", str(bundle), "--out", str(results), "--store"]) == 0
    out, err = capsys.readouterr()
    assert "not the bundle's own data" not in err and "persistence" in out
    ds = load_results(results)
    # its test videos never reach 17-17.5 degC: the Brier score's band is the data's
    assert "never reach the default band" in err and ds.attrs["tmax"] < 17.0
    assert list(ds["lead"].values) == [1] and ds.attrs["data"] == spec["path"]
    assert set(ds["model"].values) >= {"ensemble", "ensemble-raw", "persistence"}
    check = read_manifest(bundle)["test_slice"]  # --store: a slice that recomputes
    inputs = Inputs.resolve(bundle, "test", DataSpec.from_manifest(read_manifest(bundle)))
    _, videos = stored.slice_videos(inputs.videos(), 1, 9)
    assert check["inits"] == [9] and sorted(check["results"]) == sorted(ds["model"].values)
    assert stored.slice_results(inputs.forecasters(list(check["results"])), videos, 1, 9,
                                check["scale"], check["tmin"], check["tmax"]) == check["results"]

    missions = tmp_path / "missions"
    assert main(["mission", "--bundle", str(bundle), "--videos", "1", "--runs", "1",
                 "--planner", "greedy", "lawnmower", "--horizon", "1", "--models", "persistence",
                 "--out", str(missions), "--store"]) == 0
    summary = json.loads((missions / "missions.json").read_text())
    assert summary["settings"]["first"] == 9 and summary["settings"]["end"] == 10
    assert read_manifest(bundle)["missions"] == summary  # --store: the app shows it
    capsys.readouterr()

    report = tmp_path / "report.html"
    assert main(["report", "--results", str(results), "--missions", str(missions),
                 "--out", str(report)]) == 0
    assert "persistence" in report.read_text()

    # the app on that bundle opens that file, its split and its one lead, with no notice
    monkeypatch.setenv("OCEANLAB_BUNDLE", str(bundle))
    monkeypatch.setenv("OCEANLAB_CACHE", str(tmp_path / "app-cache"))
    at = AppTest.from_file(APP, default_timeout=60).run()
    assert not at.exception, [e.value for e in at.exception]
    shown, trained_on = at.session_state["source"], DataSpec.from_manifest(manifest)
    # the fields as filled (the file's detected names) keep the spec as trained: its own data
    assert shown == trained_on, (shown, trained_on)
    assert at.number_input(key="data_leads").value == 1
    warnings = [w.value for w in at.warning]  # the bundle has no GP: that is said, no more
    assert not any("own data" in w for w in warnings) and all("gp" in w for w in warnings)
    assert any("ts_Amon_analysis" in text for text in markdown_of(at))
    for page in ("pages/1_Forecast_explorer.py", "pages/2_Confidence_bounds.py",
                 "pages/3_Glider_mission.py"):
        at.switch_page(page).run()
        assert not at.exception, (page, [e.value for e in at.exception])
        assert not at.error, (page, [e.value for e in at.error])
        if page == "pages/2_Confidence_bounds.py":  # the stored results: of its own data
            info = [i.value for i in at.info]
            assert any(i.startswith("Stored test results of the bundle") for i in info), info
            assert not any("are for its own data" in i for i in info), info
    benchmark = at.dataframe[-1].value  # the stored benchmark, blind planner once
    assert list(benchmark["planner"]) == ["greedy", "lawnmower"]
    assert list(benchmark["model"]) == ["persistence", "(no forecast)"]
    assert any(c.key == "glider_benchmark_chart" for c in at.get("plotly_chart"))


def markdown_of(at) -> list[str]:
    """Every text the page shows (markdown, captions, info and success boxes)."""
    return [e.value for kind in ("markdown", "caption", "info", "success")
            for e in at.get(kind)]


@pytest.mark.parametrize("argv, words", [
    (["--leads", "10"], "would fit"),  # 54 frames cannot give every split such videos
    (["--leads", "1", "--first", "9", "--split", "paper"], "give no video of 200 frames"),
    (["--leads", "1", "--first", "3"], "first init must be at least 4"),
])
def test_misfits_fail_in_seconds_before_training(monthly, tmp_path, capsys, argv, words):
    started = time.perf_counter()
    code = main(["train", "--data", str(monthly.path), "--tile", "16", *argv, *TINY,
                 "--out", str(tmp_path / "never")])
    errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert code == 2 and len(errors) == 1 and words in errors[0], errors
    assert time.perf_counter() - started < 10 and not (tmp_path / "never").exists()


def test_evaluate_on_other_data_names_both_and_refuses_what_does_not_fit(monthly, tmp_path,
                                                                          capsys):
    anomaly = flavours.write_anomaly(tmp_path)
    bundle = tmp_path / "bundle"
    assert main(["train", "--data", str(monthly.path), *DATA, *TINY, "--out", str(bundle),
                 "--components", "ensemble"]) == 0
    capsys.readouterr()
    code = main(["evaluate", "--bundle", str(bundle), "--data", str(anomaly.path), "--anomaly",
                 "--tile", "16", "--out", str(tmp_path / "eval")])
    err = capsys.readouterr().err
    assert code == 2
    assert "not the bundle's own data" in err and "anomalies" in err and "temperatures" in err
