"""The Streamlit app, headless (``streamlit.testing.v1.AppTest``), on a tiny untrained bundle
and the reduced synthetic ocean (``OCEANLAB_SYNTH_REGIONS=2``, ``OCEANLAB_SYNTH_FRAMES=800``)."""

from __future__ import annotations

import base64
import json
import time
from pathlib import Path

import numpy as np
import pytest
from streamlit.testing.v1 import AppTest

ROOT = Path(__file__).resolve().parent.parent
APP = str(ROOT / "app.py")
SMALL_DATA_ENV = {"OCEANLAB_SYNTH_REGIONS": "2", "OCEANLAB_SYNTH_FRAMES": "800"}
TIMEOUT = 60


def make_tiny_bundle(path: Path, ocean) -> Path:
    """A bundle of every model, built in seconds: an untrained 2-member ensemble with 4
    filters, GP hyperparameters set by hand (not fitted), fitted baselines, calibrated
    baselines' distributions fitted on Gaussian draws, and test results from ``evaluate`` on
    one short video."""
    import torch

    from oceanlab.appcore import data_source
    from oceanlab.data.videos import Normaliser, Video, make_splits
    from oceanlab.distribution import fit_quantile_map
    from oceanlab.models import baselines, ensemble, load_forecasters
    from oceanlab.models.convlstm import ConvLSTMConfig, ConvLSTMNet
    from oceanlab.models.gp import GPParams
    from oceanlab.protocol.evaluation import evaluate
    from oceanlab.protocol.results import results_info, results_to_json
    from oceanlab.registry import load_bundle, save_bundle, update_manifest
    from oceanlab.training.calibration import calibration_component

    torch.manual_seed(0)
    splits = make_splits(ocean, data_source.split_config(ocean.sizes["time"]))
    normaliser = Normaliser.fit(splits["A"].frames())
    members = ConvLSTMNet(ConvLSTMConfig(filters=(4,), members=2))
    residual = ConvLSTMNet(ConvLSTMConfig(filters=(4,), members=1, delta=False))
    gp_params = GPParams(signal_var=0.5, length_t=6.0, length_y=8.0, length_x=8.0,
                         noise_var=0.005)
    components = {
        "ensemble": ensemble.to_component(members, residual, normaliser, np.ones(10)),
        "gp": (gp_params.to_dict(), {}),
        "baselines": baselines.fit_component(splits),
    }
    draws = np.random.default_rng(0).standard_normal((10, 2000))
    errors = fit_quantile_map(draws, np.repeat(np.arange(4), 500))
    components["calibration"] = calibration_component(
        {"gp-cal": errors, "persistence-cal": errors}, [0], np.arange(10, 20))
    save_bundle(path, {"preset": "tiny-test", "normaliser": normaliser.to_dict(),
                       "training_seconds": {"ensemble": 0.0}}, components)
    forecasters = load_forecasters(load_bundle(path))
    video = splits["test"][0]
    short = Video(video.frames[:25], video.times[:25], video.mask, video.lat, video.lon,
                  video.region, video.start)
    results = evaluate(forecasters, [short], scale=normaliser.scale, split="test")
    update_manifest(path, test_results=results_to_json(results),
                    test_results_info=results_info(results))
    return path


@pytest.fixture(scope="session")
def small_app_ocean():
    """The reduced synthetic ocean the app loads under ``SMALL_DATA_ENV``."""
    from oceanlab.data.synthetic import generate

    return generate(regions=int(SMALL_DATA_ENV["OCEANLAB_SYNTH_REGIONS"]),
                    n_frames=int(SMALL_DATA_ENV["OCEANLAB_SYNTH_FRAMES"]))


@pytest.fixture(scope="session")
def tiny_bundle(tmp_path_factory, small_app_ocean) -> Path:
    return make_tiny_bundle(tmp_path_factory.mktemp("app") / "bundle", small_app_ocean)


@pytest.fixture
def app_env(tiny_bundle, tmp_path, monkeypatch) -> Path:
    for name, value in SMALL_DATA_ENV.items():
        monkeypatch.setenv(name, value)
    monkeypatch.setenv("OCEANLAB_BUNDLE", str(tiny_bundle))
    monkeypatch.setenv("OCEANLAB_CACHE", str(tmp_path / "cache"))
    return tiny_bundle


def run_page(page: str | None = None, state: dict | None = None) -> AppTest:
    """Run the app (then switch to ``page``), widget values preset from ``state``."""
    at = AppTest.from_file(APP, default_timeout=TIMEOUT)
    for key, value in (state or {}).items():
        at.session_state[key] = value
    at.run()
    if page is not None:
        at.switch_page(page).run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def chart(at: AppTest, key: str) -> dict:
    """The plotly spec (decoded JSON) of the chart with ``key``."""
    found = [c for c in at.get("plotly_chart") if c.key == key]
    assert found, f"no chart {key!r}; charts: {[c.key for c in at.get('plotly_chart')]}"
    return json.loads(found[0].proto.spec)


def array(value) -> np.ndarray:
    """A plotly data array: a list, or a typed array ``{"dtype", "bdata", "shape"}``."""
    if isinstance(value, dict) and "bdata" in value:
        flat = np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.dtype(value["dtype"]))
        shape = [int(n) for n in str(value.get("shape", len(flat))).split(",")]
        return flat.reshape(shape)
    return np.array(value, dtype=float)


def errors(at: AppTest) -> list[str]:
    return [e.value for e in at.error]


# Home.

def test_home_shows_the_source_and_the_bundle_metrics(app_env):
    at = run_page()
    assert any("synthetic" in s.value for s in at.success)
    assert at.dataframe, "the recorded metrics table is missing"
    spec = chart(at, "home_rmse")
    assert {trace["name"] for trace in spec["data"]} >= {"ensemble", "gp", "persistence"}
    assert not errors(at)
    assert not at.warning, [w.value for w in at.warning]  # every model loaded


def test_home_rejects_a_bad_upload_and_a_bad_path(app_env, tmp_path):
    at = run_page()
    at.radio(key="source_mode").set_value("Upload a NetCDF file").run()
    at.get("file_uploader")[0].set_value(("broken.nc", b"not a netcdf file",
                                          "application/x-netcdf"))
    at.run()
    assert not at.exception
    assert any("broken.nc" in e for e in errors(at)), errors(at)
    at.radio(key="source_mode").set_value("NetCDF file on this server").run()
    at.text_input(key="source_path").set_value(str(tmp_path / "missing.nc")).run()
    assert not at.exception
    assert any("missing.nc" in e for e in errors(at)), errors(at)
    # The other pages keep using the last good source.
    assert any("synthetic" in i.value for i in at.info)


def sst_netcdf(ocean, frames: int) -> bytes:
    """One region of ``ocean`` as a CF SST file in Kelvin with 1-D lat/lon, as bytes."""
    import xarray as xr

    lat, lon = ocean["lat"].values[0], ocean["lon"].values[0]
    ds = xr.Dataset(
        {"sst": (("time", "lat", "lon"), ocean["sst"].values[0, :frames] + 273.15,
                 {"units": "K", "standard_name": "sea_surface_temperature"})},
        coords={"time": ocean["time"].values[:frames],
                "lat": ("lat", lat[:, 0], {"units": "degrees_north"}),
                "lon": ("lon", lon[0, :], {"units": "degrees_east"})})
    return ds.to_netcdf(engine="h5netcdf")


def test_an_uploaded_netcdf_becomes_the_source_of_every_page(app_env, small_app_ocean):
    at = run_page("pages/1_Forecast_explorer.py")
    slider = at.slider(key="explorer_init")
    slider.set_value(slider.max).run()  # beyond the uploaded file's shorter videos
    at.switch_page("app.py").run()
    at.radio(key="source_mode").set_value("Upload a NetCDF file").run()
    at.get("file_uploader")[0].set_value(("sst.nc", sst_netcdf(small_app_ocean, 400),
                                          "application/x-netcdf"))
    at.run()
    assert not at.exception and not errors(at), errors(at)
    assert any("sst.nc" in s.value and "1 regions" in s.value for s in at.success)
    at.switch_page("pages/1_Forecast_explorer.py").run()
    assert not at.exception, [e.value for e in at.exception]
    assert at.slider(key="explorer_init").max == 400 // 8 - 11  # 50-frame videos
    assert len(chart(at, "explorer_animation")["frames"]) == 10


def test_a_missing_bundle_is_an_error_on_every_page(app_env, monkeypatch, tmp_path):
    monkeypatch.setenv("OCEANLAB_BUNDLE", str(tmp_path / "no-bundle"))
    for page in (None, "pages/1_Forecast_explorer.py", "pages/2_Confidence_bounds.py",
                 "pages/3_Glider_mission.py"):
        at = run_page(page)
        assert any("no-bundle" in e for e in errors(at)), (page, errors(at))


# Forecast explorer.

def test_explorer_animates_ten_leads_and_follows_the_init(app_env):
    at = run_page("pages/1_Forecast_explorer.py")
    spec = chart(at, "explorer_animation")
    assert len(spec["frames"]) == 10
    assert [s["label"] for s in spec["layout"]["sliders"][0]["steps"]] == [str(k) for k in
                                                                            range(1, 11)]
    labels = [b["label"] for b in spec["layout"]["updatemenus"][0]["buttons"]]
    assert any("play" in b for b in labels) and any("pause" in b for b in labels)
    names = [t["name"] for t in spec["data"]]
    assert names == ["truth"] + [f"{m} {p}" for m in ("ensemble", "gp", "gp-iv")
                                 for p in ("mean", "std", "coverage")]
    coverage = array(spec["data"][names.index("gp coverage")]["z"])
    assert set(np.unique(coverage[np.isfinite(coverage)])) <= {0.0, 1.0}
    assert np.isnan(coverage).any(), "land should be NaN (drawn grey)"
    truth_lead1 = array(spec["frames"][0]["data"][0]["z"])
    truth_lead5 = array(spec["frames"][4]["data"][0]["z"])
    assert not np.allclose(truth_lead1, truth_lead5, equal_nan=True)

    init = at.slider(key="explorer_init").value
    at.slider(key="explorer_init").set_value(init + 7).run()
    assert not at.exception
    moved = chart(at, "explorer_animation")
    assert not np.allclose(array(moved["frames"][0]["data"][0]["z"]), truth_lead1,
                           equal_nan=True)
    assert not np.allclose(array(moved["data"][1]["z"]), array(spec["data"][1]["z"]),
                           equal_nan=True)


def test_explorer_models_and_cell(app_env, small_app_ocean):
    from oceanlab.appcore import data_source

    at = run_page("pages/1_Forecast_explorer.py")
    at.multiselect(key="explorer_models").set_value(["persistence"]).run()
    spec = chart(at, "explorer_animation")
    assert [t["name"] for t in spec["data"]] == ["truth", "persistence mean",
                                                 "persistence std", "persistence coverage"]
    band = chart(at, "explorer_cell")
    assert {"truth", "persistence mean", "observed"} <= {t["name"] for t in band["data"]}
    table = at.dataframe[0].value
    assert list(table.index) == list(range(1, 11))
    assert {"persistence rmse", "persistence coverage"} <= set(table.columns)
    # A land cell is an error, not a traceback.
    land_y, land_x = np.argwhere(~data_source.test_videos(small_app_ocean)[0].mask)[0]
    at.number_input(key="explorer_y").set_value(int(land_y))
    at.number_input(key="explorer_x").set_value(int(land_x)).run()
    assert not at.exception
    assert any("is land" in e for e in errors(at)), errors(at)


def test_explorer_with_no_model_is_an_error(app_env):
    at = run_page("pages/1_Forecast_explorer.py")
    at.multiselect(key="explorer_models").set_value([]).run()
    assert not at.exception
    assert any("at least one model" in e for e in errors(at))


# Confidence bounds.

def test_confidence_bounds_figures_and_recompute(app_env):
    at = run_page("pages/2_Confidence_bounds.py")
    for key in ("bounds_rmse", "bounds_cwc", "bounds_mpiw", "bounds_reliability"):
        assert chart(at, key)["data"], key
    assert any("Stored" in i.value for i in at.info)
    at.number_input(key="bounds_videos").set_value(1)
    at.multiselect(key="bounds_models").set_value(["persistence", "climatology"])
    at.button(key="bounds_recompute").click().run()
    assert not at.exception, [e.value for e in at.exception]
    assert any("Recomputed on 1" in i.value for i in at.info)
    spec = chart(at, "bounds_rmse")
    assert {t["name"] for t in spec["data"]} == {"persistence", "climatology"}


# Glider mission.

FAST_GLIDER = {"glider_model": "persistence", "glider_planner": "greedy"}


def test_glider_rejects_an_empty_band(app_env):
    at = run_page("pages/3_Glider_mission.py", FAST_GLIDER)
    assert not errors(at)
    at.number_input(key="glider_tmin").set_value(18.0)
    at.number_input(key="glider_tmax").set_value(17.0).run()
    assert not at.exception
    assert any("above Tmax" in e for e in errors(at)), errors(at)


def test_glider_waits_for_start_before_forecasting(app_env):
    at = run_page("pages/3_Glider_mission.py", {"glider_model": "climatology",
                                                "glider_video": 1})
    assert not at.exception and not errors(at)
    assert "glider" not in at.session_state  # nothing forecast before Start or Step
    assert metric(at, "Step").startswith("0 /")
    spec = chart(at, "glider_map")
    assert any("no forecast yet" in a["text"] for a in spec["layout"]["annotations"])
    at.button(key="glider_step").click().run()
    assert metric(at, "Step").startswith("1 /")
    assert at.session_state["glider"].source.n_computed >= 24


def metric(at: AppTest, label: str) -> str:
    return next(m.value for m in at.metric if m.label == label)


def test_glider_steps_advance_the_path_and_the_score(app_env, small_app_ocean):
    from oceanlab.appcore import data_source

    video = data_source.test_videos(small_app_ocean)[0]
    y, x = data_source.default_cell(video)  # the page's default chosen start
    here = float(video.frames[10][y, x])  # a band around the start's temperature
    at = run_page("pages/3_Glider_mission.py", {
        **FAST_GLIDER, "glider_start_mode": "chosen", "glider_tmin": round(here - 1.0, 2),
        "glider_tmax": round(here + 1.0, 2)})
    assert not at.exception and not errors(at)
    assert metric(at, "Step").startswith("0 /")
    for _ in range(3):
        at.button(key="glider_step").click().run()
    assert not at.exception
    assert metric(at, "Step").startswith("3 /")
    assert int(metric(at, "Score")) > 0
    spec = chart(at, "glider_map")
    path = next(t for t in spec["data"] if t["name"] == "path")
    assert len(array(path["x"])) == 4
    assert any(t["name"] == "planned" for t in spec["data"])
    # Start runs one step per tick; pause stops it; reset goes back to step 0.
    at.button(key="glider_start").click().run()
    assert at.session_state["glider"].running
    assert metric(at, "Step").startswith("4 /")
    at.button(key="glider_pause").click().run()
    assert not at.session_state["glider"].running
    at.button(key="glider_reset").click().run()
    assert metric(at, "Step").startswith("0 /")


def test_video_forecast_fills_by_chunk_in_the_background_and_caches(
        tiny_bundle, small_app_ocean, tmp_path):
    from oceanlab.appcore import data_source, forecast_cache, model_bundle

    video = data_source.test_videos(small_app_ocean)[0]
    short = type(video)(video.frames[:30], video.times[:30], video.mask, video.lat, video.lon,
                        video.region, video.start)  # inits 10..19
    ensemble = model_bundle.load_models(tiny_bundle).forecasters["ensemble"]
    cache = tmp_path / "video.npz"
    lazy = forecast_cache.VideoForecast(ensemble, short, keep_samples=True, chunk=4,
                                        cache_file=cache)
    assert lazy.n_computed == 4 and not lazy.complete  # samples: the first chunk at once
    assert lazy.at(13) is not None and lazy.at(14) is None
    assert np.isnan(lazy.forecast.mean[4:]).all()
    assert lazy.ensure(13) is False and lazy.ensure(14) is True  # 14 opens the 2nd chunk
    filler = forecast_cache.BackgroundFiller()
    filler.request(lazy)
    deadline = time.monotonic() + 60
    while not lazy.complete and time.monotonic() < deadline:
        time.sleep(0.05)
    assert lazy.complete and not filler.errors and cache.is_file()
    whole = ensemble.forecast(short, np.arange(10, 20), 10)
    # the first two chunks see the same history as the whole call (their teacher pass starts at
    # frame 0); the third starts 16 frames (the forecaster's context) before its first init
    same = slice(0, 8)
    np.testing.assert_allclose(lazy.forecast.mean[same], whole.mean[same], atol=1e-5)
    np.testing.assert_allclose(lazy.forecast.std[same], whole.std[same], atol=1e-5)
    np.testing.assert_allclose(lazy.forecast.samples[same], whole.samples[same], atol=1e-5)
    np.testing.assert_allclose(lazy.forecast.mean, whole.mean, atol=0.05)
    again = forecast_cache.VideoForecast(ensemble, short, chunk=4, cache_file=cache)
    assert again.complete and again.forecast.samples is None
    np.testing.assert_array_equal(again.forecast.mean, lazy.forecast.mean)
    fresh = forecast_cache.VideoForecast(ensemble, short, chunk=4)
    assert fresh.n_computed == 0  # without samples nothing is computed up front
    seen = []
    fresh.ensure_all(progress=lambda done, total, msg: seen.append((done, total)))
    assert seen == [(4, 10), (8, 10), (10, 10)]


def test_glider_end_compares_planners(app_env):
    at = run_page("pages/3_Glider_mission.py", FAST_GLIDER)
    at.button(key="glider_step").click().run()
    session = at.session_state["glider"]
    while not session.done:
        session.step()
    at.run()
    assert not at.exception
    at.multiselect(key="compare_planners").set_value(["greedy", "random"])
    at.button(key="glider_compare").click().run()
    assert not at.exception, [e.value for e in at.exception]
    bars = chart(at, "glider_compare_chart")
    assert list(bars["data"][0]["x"]) == ["greedy / persistence", "random / (no forecast)"]
    table = at.dataframe[0].value
    live = table[(table["planner"] == "greedy")]["score"].iloc[0]
    assert live == session.score  # the same mission, replayed whole


# appcore helpers on their own.

def test_split_config_shortens_videos_for_short_series():
    from oceanlab.appcore import data_source
    from oceanlab.data.videos import SplitConfig

    assert data_source.split_config(3104) == SplitConfig()
    short = data_source.split_config(800)
    assert (short.length, short.overlap) == (100, 0)
    with pytest.raises(ValueError, match="too few"):
        data_source.split_config(100)


def test_bundle_facts_name_the_training_and_the_recalibration():
    from oceanlab.appcore import model_bundle

    manifest = {"components": {"ensemble": {}, "gp": {}}, "created": "2026-12-14T03:38:45",
                "command": "oceanlab train --preset cpu", "training_seconds": {"a": 60, "b": 30},
                "config": {"members": 4, "filters": [8, 8, 8], "epochs": 360},
                "recalibrated": {"created": "2026-12-14T05:18:40",
                                 "command": "oceanlab train --recalibrate --calib-stride 9"}}
    facts = model_bundle.bundle_facts(manifest)
    assert facts["components"] == "ensemble, gp"
    assert facts["training time"] == "1.5 min"
    assert facts["ensemble"].startswith("4 members, filters (8, 8, 8), 360 epochs")
    assert facts["recalibrated"] == ("2026-12-14T05:18:40 "
                                     "oceanlab train --recalibrate --calib-stride 9")
    assert "recalibrated" not in model_bundle.bundle_facts({"components": {}})


def test_init_scores_and_mission_span(small_app_ocean):
    from oceanlab.appcore import data_source, glider, scores

    video = data_source.test_videos(small_app_ocean)[0]
    truth = scores.truth_after(video, 20)
    table = scores.init_scores(truth, {"exact": (truth, np.full_like(truth, 0.1)),
                                        "off": (truth + 1.0, np.full_like(truth, 0.5))})
    exact, off = table[table.model == "exact"], table[table.model == "off"]
    assert list(exact.lead) == list(range(1, 11))
    np.testing.assert_allclose(exact.rmse, 0.0, atol=1e-6)
    np.testing.assert_allclose(exact.coverage, 1.0)
    np.testing.assert_allclose(off.rmse, 1.0, atol=1e-5)
    np.testing.assert_allclose(off.coverage, 0.0)
    assert glider.mission_span(video, 10) == (10, video.n_frames - 10)
    with pytest.raises(ValueError, match="fewer than"):
        scores.truth_after(video, video.n_frames - 5)
