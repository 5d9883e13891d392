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
TINY_SPLIT = {"length": 100, "overlap": 0}  # the tiny bundle's videos: 100 frames, none shared


def tiny_spec(ocean):
    """The data spec the tiny bundle records for ``ocean`` (its own data)."""
    from oceanlab.data.spec import DataSpec
    from oceanlab.data.videos import SplitConfig

    return DataSpec(regions=ocean.sizes["region"], frames=ocean.sizes["time"],
                    split=SplitConfig(**TINY_SPLIT)).resolved(ocean)


def small_test_videos(ocean):
    """The test videos the app cuts from ``ocean`` with the tiny bundle."""
    return tiny_spec(ocean).splits(ocean)["test"]


def make_tiny_bundle(path: Path, ocean) -> Path:
    """A bundle of every model, built in seconds: an untrained 2-member ensemble with 4
    filters, GP hyperparameters set by hand (not fitted), fitted baselines, and test results
    from ``evaluate`` on one short video."""
    import torch

    from oceanlab.data.videos import Normaliser, Video
    from oceanlab.models import baselines, ensemble, load_forecasters
    from oceanlab.models.convlstm import ConvLSTMConfig, ConvLSTMNet
    from oceanlab.models.gp import GPParams
    from oceanlab.protocol.evaluation import evaluate
    from oceanlab.protocol.results import results_info, results_to_json, verification_to_json
    from oceanlab.registry import load_bundle, save_bundle, update_manifest
    from oceanlab.training import TrainConfig
    from oceanlab.training.components import fit_calibration

    torch.manual_seed(0)
    spec = tiny_spec(ocean)
    splits = spec.splits(ocean)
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
    manifest = {"preset": "tiny-test", "normaliser": normaliser.to_dict(),
                "data_spec": spec.to_dict(), "created": "2026-12-16T10:00:00+00:00",
                "training_seconds": {"ensemble": 0.0}}
    save_bundle(path, manifest, components)
    calibration, _ = fit_calibration(load_bundle(path), splits,  # gp-cal, persistence-cal
                                     TrainConfig(members=2, calib_videos=1, calib_stride=20))
    save_bundle(path, manifest, {**components, "calibration": calibration})
    forecasters = load_forecasters(load_bundle(path))
    video = splits["test"][0]
    short = Video(video.frames[:25], video.times[:25], video.mask, video.lat, video.lon,
                  video.region, video.start)
    results = evaluate(forecasters, [short], scale=normaliser.scale, split="test")
    update_manifest(path, test_results=results_to_json(results),
                    test_results_info=results_info(results),
                    test_verification=verification_to_json(results))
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
    names = " ".join(trace["name"] for trace in spec["data"])  # shared means: one line
    assert all(model in names for model in ("ensemble", "gp", "persistence"))
    assert not errors(at)
    assert not at.warning, [w.value for w in at.warning]  # every model loaded


def test_home_rejects_a_bad_upload_and_a_bad_path(app_env, tmp_path, monkeypatch):
    monkeypatch.setenv("OCEANLAB_DATA_DIR", str(tmp_path))  # server files are off without it
    at = run_page()
    at.radio(key="source_mode").set_value("Upload a NetCDF file").run()
    at.get("file_uploader")[0].set_value(("broken.nc", b"not a netcdf file",
                                          "application/x-netcdf"))
    at.run()
    assert not at.exception
    assert any("broken.nc" in e for e in errors(at)), errors(at)
    at.radio(key="source_mode").set_value("NetCDF file on this server").run()
    at.text_input(key="data_server_path").set_value("missing.nc").run()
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
    assert any("sst.nc" in s.value and "1 region of" in s.value for s in at.success)
    at.switch_page("pages/1_Forecast_explorer.py").run()
    assert not at.exception, [e.value for e in at.exception]
    assert at.slider(key="explorer_init").max == 80 - 11  # the auto split: 80-frame videos
    maps = chart(at, "explorer_maps")
    assert maps["data"] and len(maps["frames"]) == 10  # a frame per lead, played in the browser


def test_a_missing_bundle_is_an_error_on_every_page(app_env, monkeypatch, tmp_path):
    monkeypatch.setenv("OCEANLAB_BUNDLE", str(tmp_path / "no-bundle"))
    for page in (None, "pages/1_Forecast_explorer.py", "pages/2_Confidence_bounds.py",
                 "pages/3_Glider_mission.py"):
        at = run_page(page)
        assert any("no-bundle" in e for e in errors(at)), (page, errors(at))


# Forecast explorer.

def heatmaps(spec: dict) -> dict[str, np.ndarray]:
    """The maps of an explorer figure by name."""
    return {t["name"]: array(t["z"]) for t in spec["data"]
            if t["type"] == "heatmap" and t["name"] != "land"}


def frame_maps(spec: dict, lead: int) -> dict[str, np.ndarray]:
    """The maps of an explorer figure's frame for ``lead``, by the name of the trace each
    redraws."""
    frame = next(f for f in spec["frames"] if f["name"] == str(lead))
    return {spec["data"][i]["name"]: array(t["z"]) for i, t in zip(frame["traces"],
                                                                 frame["data"], strict=True)
            if "z" in t}


def test_explorer_animates_ten_leads_in_the_browser_and_follows_the_init(app_env):
    at = run_page("pages/1_Forecast_explorer.py")
    assert "explorer_lead" not in [s.key for s in at.slider]  # no server-side lead slider
    assert "explorer_play" not in [b.key for b in at.button]
    spec = chart(at, "explorer_maps")
    maps = heatmaps(spec)
    # gp-iv shares gp's mean: its mean map is not drawn twice.
    assert list(maps) == ["truth"] + [f"{m} {p}" for m in ("ensemble", "gp", "gp-iv")
                                      for p in ("mean", "std", "coverage")
                                      if (m, p) != ("gp-iv", "mean")]
    coverage = maps["gp coverage"]
    assert set(np.unique(coverage[np.isfinite(coverage)])) <= {0.0, 1.0}
    assert np.isnan(coverage).any(), "land should be NaN (drawn grey)"
    ticks = spec["layout"]["xaxis"]["ticktext"] + spec["layout"]["yaxis"]["ticktext"]
    assert ticks and all(t[-2:] in ("°W", "°N") and "-" not in t for t in ticks)  # degrees
    # Every lead is sent once, as a plotly frame the browser plays with its own controls.
    assert [f["name"] for f in spec["frames"]] == [str(k) for k in range(1, 11)]
    assert set(frame_maps(spec, 1)) == set(maps)
    np.testing.assert_array_equal(frame_maps(spec, 1)["truth"], maps["truth"])
    assert not np.allclose(frame_maps(spec, 5)["truth"], maps["truth"], equal_nan=True)
    assert all(f"lead {k} (frame " in f["layout"]["title"]["text"]
               for k, f in enumerate(spec["frames"], start=1))
    slider = spec["layout"]["sliders"][0]
    assert slider["active"] == 0
    assert [s["args"][0] for s in slider["steps"]] == [[str(k)] for k in range(1, 11)]
    play, pause = spec["layout"]["updatemenus"][0]["buttons"]
    assert (play["method"], pause["method"]) == ("animate", "animate")
    assert play["args"][0] is None and play["args"][1]["fromcurrent"]
    std_range = [(spec["layout"][k]["cmin"], spec["layout"][k]["cmax"]) for k in spec["layout"]
                 if k.startswith("coloraxis") and k not in ("coloraxis", "coloraxis2")]
    init = at.slider(key="explorer_init").value
    at.slider(key="explorer_init").set_value(init + 7).run()
    assert not at.exception
    moved = chart(at, "explorer_maps")
    assert not np.allclose(heatmaps(moved)["truth"], maps["truth"], equal_nan=True)
    # The std colour scales are fixed for the video: a new init keeps them.
    assert std_range == [(moved["layout"][k]["cmin"], moved["layout"][k]["cmax"])
                         for k in moved["layout"] if k.startswith("coloraxis")
                         and k not in ("coloraxis", "coloraxis2")]


def test_explorer_maps_reopen_at_the_lead_a_cell_was_clicked_on(app_env):
    at = run_page("pages/1_Forecast_explorer.py", state={"explorer_last_pick": (20, 20, 6)})
    spec = chart(at, "explorer_maps")
    assert spec["layout"]["sliders"][0]["active"] == 5
    assert "lead 6 (frame" in spec["layout"]["title"]["text"]
    np.testing.assert_array_equal(heatmaps(spec)["truth"], frame_maps(spec, 6)["truth"])


def test_explorer_models_and_cell(app_env, small_app_ocean):
    at = run_page("pages/1_Forecast_explorer.py")
    at.multiselect(key="explorer_models").set_value(["persistence"]).run()
    spec = chart(at, "explorer_maps")
    assert list(heatmaps(spec)) == ["truth", "persistence mean", "persistence std",
                                    "persistence coverage"]
    band = chart(at, "explorer_cell")
    assert {"truth", "persistence mean", "observed"} <= {t["name"] for t in band["data"]}
    table = at.dataframe[0].value
    assert list(table.index) == list(range(1, 11))
    assert {"persistence rmse", "persistence coverage"} <= set(table.columns)
    # A land cell is an error, not a traceback.
    land_y, land_x = np.argwhere(~small_test_videos(small_app_ocean)[0].mask)[0]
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
    # The stored verification: every plot in its own tab, from the manifest's arrays.
    assert [t.label for t in at.tabs] == [
        "Reliability per lead", "Width of the band", "PIT histogram", "Spread and skill",
        "Brier score", "Band event reliability", "Rank histogram"]
    pit = chart(at, "bounds_pit")
    assert {t["name"] for t in pit["data"]} >= {"ensemble", "gp-cal"}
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
    assert any(c.value.startswith("The glider moves one cell per step: about")
               and "per 6-hourly step" in c.value for c in at.caption), "no pace caption"
    at.number_input(key="glider_tmin").set_value(18.0)
    at.number_input(key="glider_tmax").set_value(17.0).run()
    assert not at.exception
    assert any("must be below Tmax" in e for e in errors(at)), errors(at)
    assert chart(at, "glider_map")["data"]  # the map stays up
    at.number_input(key="glider_tmin").set_value(30.0)
    at.number_input(key="glider_tmax").set_value(31.0).run()
    assert any("never reached" in e and "run from" in e for e in errors(at)), errors(at)
    at.number_input(key="glider_tmin").set_value(16.0)
    at.number_input(key="glider_tmax").set_value(17.0).run()
    assert not errors(at)


def test_glider_refuses_out_of_range_inputs_and_recovers(app_env):
    at = run_page("pages/3_Glider_mission.py", {**FAST_GLIDER, "glider_start_mode": "chosen"})
    at.number_input(key="glider_x").set_value(99).run()
    assert any("start x = 99" in e and "0..49" in e for e in errors(at)), errors(at)
    assert chart(at, "glider_map")["data"]
    at.number_input(key="glider_x").set_value(20)
    at.selectbox(key="glider_planner").set_value("mcts").run()
    at.number_input(key="glider_sims").set_value(0).run()
    assert any("budget" in e and "10..50000" in e for e in errors(at)), errors(at)
    at.number_input(key="glider_sims").set_value(2000).run()
    assert not errors(at)
    assert metric(at, "Step").startswith("0 /")


def test_glider_waits_for_start_before_forecasting(app_env):
    at = run_page("pages/3_Glider_mission.py", {"glider_model": "climatology",
                                                "glider_video": 1})
    assert not at.exception and not errors(at)
    assert "glider" not in at.session_state  # nothing forecast before Start or Step
    assert metric(at, "Step").startswith("0 /")
    spec = chart(at, "glider_map")
    assert any("no forecast yet" in a["text"] for a in spec["layout"]["annotations"])
    assert any("No benchmark is stored" in c.value for c in at.caption)  # the tiny bundle
    at.button(key="glider_step").click().run()
    assert metric(at, "Step").startswith("1 /")
    source = at.session_state["glider"].source  # the later inits: forecast in the background
    deadline = time.monotonic() + 120
    while not source.complete and time.monotonic() < deadline:
        time.sleep(0.1)
    assert source.complete, f"{source.n_computed} of {source.inits.size} inits forecast"


def metric(at: AppTest, label: str) -> str:
    return next(m.value for m in at.metric if m.label == label)


def test_glider_steps_advance_the_path_and_the_score(app_env, small_app_ocean):
    from oceanlab.appcore import data_source

    video = small_test_videos(small_app_ocean)[0]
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
    from oceanlab.appcore import forecast_cache, model_bundle

    video = small_test_videos(small_app_ocean)[0]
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


def test_background_filler_waits_while_deferred(tiny_bundle, small_app_ocean):
    from oceanlab.appcore import forecast_cache, model_bundle

    video = small_test_videos(small_app_ocean)[0]
    short = type(video)(video.frames[:30], video.times[:30], video.mask, video.lat, video.lon,
                        video.region, video.start)
    persistence = model_bundle.load_models(tiny_bundle).forecasters["persistence"]
    lazy = forecast_cache.VideoForecast(persistence, short, chunk=4)
    filler = forecast_cache.BackgroundFiller()
    filler.defer(1.0)
    filler.request(lazy)
    time.sleep(0.5)
    assert lazy.n_computed == 0  # deferred: not a chunk yet
    deadline = time.monotonic() + 30
    while not lazy.complete and time.monotonic() < deadline:
        time.sleep(0.05)
    assert lazy.complete and not filler.errors
    filler.stop()


def test_video_forecast_of_a_calibrated_model_carries_its_distribution(
        tiny_bundle, small_app_ocean, tmp_path):
    """The app's whole-video forecasts (and the glider's U from them) use the calibrated
    distribution, also when loaded from the cache file (which holds only mean and std)."""
    from oceanlab.appcore import forecast_cache, model_bundle

    video = small_test_videos(small_app_ocean)[0]
    short = type(video)(video.frames[:30], video.times[:30], video.mask, video.lat, video.lon,
                        video.region, video.start)
    calibrated = model_bundle.load_models(tiny_bundle).forecasters["persistence-cal"]
    cache = tmp_path / "cal.npz"
    forecast_cache.VideoForecast(calibrated, short, chunk=4, cache_file=cache).ensure_all()
    cached = forecast_cache.VideoForecast(calibrated, short, chunk=4, cache_file=cache).forecast
    direct = calibrated.forecast(short, np.arange(10, 20), 10)
    assert cached.errors is calibrated.errors is not None
    np.testing.assert_allclose(cached.band()[0], direct.band()[0], atol=1e-5)
    np.testing.assert_allclose(cached.band_probability(17.0, 17.5),
                               direct.band_probability(17.0, 17.5), atol=1e-5)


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
    from oceanlab.appcore import glider, scores

    video = small_test_videos(small_app_ocean)[0]
    truth = scores.truth_after(video, 20)
    table = scores.init_scores(truth, {"exact": (truth, np.full_like(truth, 0.1)),
                                        "off": (truth + 1.0, np.full_like(truth, 0.5))})
    exact, off = table[table.model == "exact"], table[table.model == "off"]
    assert list(exact.lead) == list(range(1, 11))
    np.testing.assert_allclose(exact.rmse, 0.0, atol=1e-6)
    np.testing.assert_allclose(exact.coverage, 1.0)
    np.testing.assert_allclose(off.rmse, 1.0, atol=1e-5)
    np.testing.assert_allclose(off.coverage, 0.0)
    # A calibrated band [mean - 3 std, mean - 1 std] holds the truth 1 degC below a mean
    # with std 0.5.
    edges = {"off": np.tile([-3.0, -1.0], (10, 1))}
    shifted = scores.init_scores(truth, {"off": (truth + 1.0, np.full_like(truth, 0.5))}, edges)
    np.testing.assert_allclose(shifted.coverage, 1.0)
    assert glider.mission_span(video, 10) == (10, video.n_frames - 10)
    with pytest.raises(ValueError, match="fewer than"):
        scores.truth_after(video, video.n_frames - 5)


# ---- The app's data, bundles and session state (DataSpec, uploads, server files, picker) ----


def anomaly_netcdf(ocean, frames: int) -> bytes:
    """One region of ``ocean`` as an SST anomaly file (K differences), as bytes."""
    import xarray as xr

    lat, lon = ocean["lat"].values[0], ocean["lon"].values[0]
    sst = ocean["sst"].values[0, :frames]
    ds = xr.Dataset(
        {"ssta": (("time", "lat", "lon"), sst - sst.mean(axis=0),  # NaN stays on land
                  {"units": "K", "long_name": "sea surface temperature anomaly"})},
        coords={"time": ocean["time"].values[:frames],
                "lat": ("lat", lat[:, 0], {"units": "degrees_north"}),
                "lon": ("lon", lon[0, :], {"units": "degrees_east"})})
    return ds.to_netcdf(engine="h5netcdf")


def test_home_reads_the_bundles_own_data_by_default(app_env, small_app_ocean):
    from oceanlab.appcore import data_source

    at = run_page()
    assert at.radio(key="source_mode").value == "The bundle's own data"
    assert "NetCDF file on this server" not in at.radio(key="source_mode").options
    assert at.session_state["source"] == tiny_spec(small_app_ocean)
    assert at.text_input(key="data_split").value == "100:0:A,B,val,A,test,B,val,A"
    assert at.number_input(key="data_leads").value == 10
    assert not at.warning, [w.value for w in at.warning]  # its own data: no notice
    # The server's setting is for whoever runs it (the log), not for a visitor.
    assert data_source.ENV_DATA_DIR not in " ".join(c.value for c in at.caption)


def test_another_source_is_named_beside_the_bundles_own(app_env, small_app_ocean):
    at = run_page()
    at.radio(key="source_mode").set_value("Upload a NetCDF file").run()
    at.get("file_uploader")[0].set_value(("mine.nc", sst_netcdf(small_app_ocean, 400),
                                          "application/x-netcdf"))
    at.run()
    assert not errors(at), errors(at)
    # The fields are prefilled from what the file holds.
    assert at.selectbox(key="data_var").value == "sst"
    assert at.selectbox(key="data_time").value == "time"
    assert at.selectbox(key="data_units").value == "K"
    assert at.radio(key="data_kind").value == "temperatures"
    assert at.text_input(key="data_split").value == "auto"
    notice = " ".join(w.value for w in at.warning)
    assert "file mine.nc" in notice and "the synthetic ocean (seed 0" in notice
    source = at.session_state["source"]
    assert source.path.endswith("/mine.nc") and source.split is None
    # A split of the user's: 40-frame videos, 10 shared.
    at.text_input(key="data_split").set_value("40:10").run()
    assert at.session_state["source"].split.length == 40
    assert any("videos of 40 frames" in c.value for c in at.caption)
    at.switch_page("pages/1_Forecast_explorer.py").run()
    assert not at.exception
    labels = at.selectbox(key="explorer_video").options
    assert labels[0].startswith("0: mine-r0-c0"), labels
    assert at.slider(key="explorer_init").max == 40 - 11


def test_data_that_does_not_fit_the_bundle_is_refused(app_env, small_app_ocean):
    at = run_page()
    at.radio(key="source_mode").set_value("Upload a NetCDF file").run()
    at.get("file_uploader")[0].set_value(("anomalies.nc", anomaly_netcdf(small_app_ocean, 400),
                                          "application/x-netcdf"))
    at.run()
    assert not at.exception
    assert at.radio(key="data_kind").value == "temperature anomalies"  # found in the file
    assert any("anomalies.nc" in e and "holds anomalies but the bundle was trained on "
               "temperatures" in e for e in errors(at)), errors(at)
    assert "source" not in at.session_state or at.session_state["source"].path is None


def test_page_choices_survive_a_visit_to_home(app_env):
    # AppTest runs a page's file alone, without app.py around it (which hands the widget
    # values back on every run in a browser), so only a page -> home -> page round trip is
    # checked here; tests/test_browser_state.py checks the rest in a browser. (A choice among
    # options that change, such as the videos of other data, starts afresh.)
    at = run_page("pages/1_Forecast_explorer.py")
    at.selectbox(key="explorer_video").set_value(1).run()
    at.slider(key="explorer_init").set_value(30).run()
    at.switch_page("app.py").run()
    at.switch_page("pages/1_Forecast_explorer.py").run()
    assert not at.exception
    assert at.selectbox(key="explorer_video").value == 1
    assert at.slider(key="explorer_init").value == 30
    at.switch_page("pages/3_Glider_mission.py").run()
    at.selectbox(key="glider_planner").set_value("greedy").run()
    at.switch_page("app.py").run()
    at.switch_page("pages/3_Glider_mission.py").run()
    assert at.selectbox(key="glider_planner").value == "greedy"


def fake_assets(tmp_path: Path, bundles: dict[str, bool]) -> Path:
    """An assets folder with a folder per name of ``bundles``, holding a manifest.json when
    its value is True."""
    assets = tmp_path / "assets"
    for name, is_bundle in bundles.items():
        (assets / name).mkdir(parents=True)
        if is_bundle:
            (assets / name / "manifest.json").write_text("{}")
    return assets


def test_the_bundles_offered_are_the_default_then_the_shipped_and_the_folders(monkeypatch,
                                                                            tmp_path):
    from oceanlab import paths
    from oceanlab.appcore.model_bundle import bundle_folders

    assets = fake_assets(tmp_path, {"bundle-cpu": True, "bundle-hadisst": True,
                                    "bundle-half": False, "results": False, "mine": True})
    monkeypatch.setattr(paths, "ASSETS", assets)
    monkeypatch.setattr(paths, "DEFAULT_BUNDLE", assets / "bundle-cpu")
    monkeypatch.delenv("OCEANLAB_BUNDLE", raising=False)
    monkeypatch.delenv("OCEANLAB_BUNDLES", raising=False)
    assert bundle_folders() == [assets / "bundle-cpu", assets / "bundle-hadisst"]
    # Another default first; a shipped bundle the folder holds too is offered once.
    monkeypatch.setenv("OCEANLAB_BUNDLE", str(assets / "bundle-hadisst"))
    monkeypatch.setenv("OCEANLAB_BUNDLES", str(assets))
    assert bundle_folders() == [assets / "bundle-hadisst", assets / "bundle-cpu",
                                assets / "mine"]


def test_the_bundle_picker_lists_every_bundle_and_keeps_choices(app_env, monkeypatch,
                                                                 tmp_path):
    import shutil

    from oceanlab import paths

    folder = tmp_path / "bundles"
    folder.mkdir()
    shutil.copytree(app_env, folder / "other")
    (folder / "not-a-bundle").mkdir()
    monkeypatch.setenv("OCEANLAB_BUNDLES", str(folder))
    assets = fake_assets(tmp_path, {})
    shutil.copytree(app_env, assets / "bundle-hadisst")  # a second shipped bundle
    monkeypatch.setattr(paths, "ASSETS", assets)
    at = run_page("pages/1_Forecast_explorer.py")
    at.multiselect(key="explorer_models").set_value(["persistence", "gp"]).run()
    at.switch_page("app.py").run()
    picker = at.selectbox(key="bundle_choice")
    assert picker.options == [f"{name} (the synthetic ocean (seed 0, first 2 regions x 800 "
                              "frames), 2 members)"
                              for name in (app_env.name, "bundle-hadisst", "other")]
    table = at.dataframe[0].value
    assert list(table.index) == [app_env.name, "bundle-hadisst", "other"]
    assert {"data", "grid", "members", "trained", "rmse first lead", "picp"} <= set(
        table.columns)
    picker.set_value(str(folder / "other")).run()
    assert not at.exception and not errors(at)
    assert "Bundle: other" in " ".join(c.value for c in at.sidebar.caption)
    at.switch_page("pages/1_Forecast_explorer.py").run()
    assert at.multiselect(key="explorer_models").value == ["persistence", "gp"]


def test_the_picker_names_each_bundles_grid():
    from oceanlab.appcore.model_bundle import bundle_summary, grid_text
    from oceanlab.paths import ASSETS

    assert grid_text({"data": {"shape": {"region": 10, "time": 3104, "y": 50, "x": 50}}}) == (
        "50x50 cells, 10 regions")
    assert grid_text({}) == ""
    assert bundle_summary(ASSETS / "bundle-hadisst")["grid"] == "13x57 cells, 1 region"


def test_home_offers_the_results_as_csv(app_env):
    import pandas as pd

    at = run_page()
    downloads = {b.proto.label: b for b in at.get("download_button")}
    assert set(downloads) == {"Table (CSV)", "Every lead and metric (CSV)"}, set(downloads)
    from oceanlab.appcore import model_bundle
    from oceanlab.registry import read_manifest

    results = model_bundle.stored_results(read_manifest(app_env))
    from io import BytesIO

    table = pd.read_csv(BytesIO(model_bundle.results_csv(results)))
    assert {"model", "lead", "rmse", "picp", "cwc"} <= set(table.columns)
    assert len(table) == results.sizes["model"] * results.sizes["lead"]


def test_uploads_are_checked_and_kept_under_their_name(tmp_path, monkeypatch):
    from oceanlab.appcore import data_source

    monkeypatch.setenv("OCEANLAB_CACHE", str(tmp_path))
    with pytest.raises(data_source.DataError, match=r"^empty\.nc is empty \(0 bytes\)$"):
        data_source.save_upload("empty.nc", b"")
    with pytest.raises(data_source.DataError, match=r"^bad\.nc is not a NetCDF file"):
        data_source.save_upload("bad.nc", b"hello, not netcdf")
    with pytest.raises(data_source.DataError, match=r"^big\.nc is 2\.0 kB, more than the "
                                                     r"1\.0 kB"):
        data_source.save_upload("big.nc", b"CDF\x01" + bytes(1996), limit=1000)
    path = data_source.save_upload("../../odd name.nc", b"CDF\x01" + bytes(10))
    assert path.name == "odd_name.nc" and path.parent.parent == tmp_path / "uploads"
    hdf5 = data_source.save_upload("h.nc", bytes(512) + data_source.HDF5_SIGNATURE + bytes(8))
    assert hdf5.is_file()
    assert not list(tmp_path.glob("uploads/*/empty.nc"))  # refused files are not kept


def test_server_files_only_inside_the_data_folder(tmp_path, small_app_ocean):
    from oceanlab.appcore import data_source

    folder = tmp_path / "data"
    (folder / "sub").mkdir(parents=True)
    (folder / "sub" / "a.nc").write_bytes(sst_netcdf(small_app_ocean, 30))
    secret = tmp_path / "secret.nc"
    secret.write_bytes(sst_netcdf(small_app_ocean, 30))
    (folder / "out.nc").symlink_to(secret)
    (folder / "inside.nc").symlink_to(folder / "sub" / "a.nc")
    (folder / "text.nc").write_text("no")
    assert data_source.server_file("sub/a.nc", folder) == folder / "sub" / "a.nc"
    assert data_source.server_file(str(folder / "sub" / "a.nc"), folder).is_file()
    assert data_source.server_file("inside.nc", folder) == folder / "sub" / "a.nc"
    messages = set()
    for text in ("../secret.nc", str(secret), "out.nc", "sub/../../secret.nc", "/etc/passwd",
                 "/no/such/file.nc", str(folder) + "/../secret.nc"):
        with pytest.raises(data_source.DataError) as refused:
            data_source.server_file(text, folder)
        messages.add(str(refused.value).replace(repr(text), "X"))
    assert messages == {"X is not inside the data folder: give a path inside it, without '..'"}
    with pytest.raises(data_source.DataError, match="no file 'gone.nc' in the data folder"):
        data_source.server_file("gone.nc", folder)
    with pytest.raises(data_source.DataError, match="text.nc is not a NetCDF file"):
        data_source.server_file("text.nc", folder)
    with pytest.raises(data_source.DataError, match="reading files on this server is off"):
        data_source.server_file("sub/a.nc", None)
    assert data_source.folder_files(folder) == ["inside.nc", "sub/a.nc", "text.nc"]


def test_a_file_too_large_for_memory_is_refused_before_loading(tmp_path, small_app_ocean):
    from oceanlab.appcore import data_source

    path = tmp_path / "sst.nc"
    path.write_bytes(sst_netcdf(small_app_ocean, 100))
    needed = data_source.decoded_bytes(path)
    assert needed == 100 * 50 * 50 * (4 + 4 * data_source.WORKING_COPIES)
    data_source.check_memory(path, "sst.nc", available=needed)
    with pytest.raises(data_source.DataError, match=r"^sst\.nc would take about 4\.0 MB of "
                                                     r"memory once decoded, more than the "
                                                     r"1\.0 MB free"):
        data_source.check_memory(path, "sst.nc", available=1_000_000)


def test_detect_finds_what_a_file_holds(tmp_path, small_app_ocean):
    from oceanlab.appcore import data_source

    sst, anomalies, text = tmp_path / "sst.nc", tmp_path / "a.nc", tmp_path / "t.nc"
    sst.write_bytes(sst_netcdf(small_app_ocean, 30))
    anomalies.write_bytes(anomaly_netcdf(small_app_ocean, 30))
    text.write_text("no")
    found = data_source.detect(sst, "sst.nc")
    assert (found.var, found.time, found.units, found.anomaly, found.problem) == (
        "sst", "time", "K", False, None)
    assert found.fields == ("sst",) and found.depths == () and found.mask is None
    found = data_source.detect(anomalies, "a.nc")
    assert (found.var, found.anomaly, found.problem) == ("ssta", True, None)
    with pytest.raises(data_source.DataError) as refused:
        data_source.detect(text, "t.nc")
    assert str(tmp_path) not in str(refused.value) and "t.nc" in str(refused.value)


def test_the_reduced_synthetic_ocean_is_a_data_spec(monkeypatch):
    from oceanlab.appcore import data_source
    from oceanlab.data.spec import DataSpec
    from oceanlab.data.videos import SplitConfig

    shipped = {"data": {"source": "synthetic", "seed": 0},
               "split": {"config": {"length": 200, "overlap": 150, "blocks": 8,
                                    "pattern": list(SplitConfig().pattern)}}}
    monkeypatch.delenv("OCEANLAB_SYNTH_REGIONS", raising=False)
    monkeypatch.delenv("OCEANLAB_SYNTH_FRAMES", raising=False)
    assert data_source.bundle_data(shipped) == DataSpec(split=SplitConfig())
    monkeypatch.setenv("OCEANLAB_SYNTH_REGIONS", "2")
    monkeypatch.setenv("OCEANLAB_SYNTH_FRAMES", "800")
    reduced = data_source.bundle_data(shipped)
    assert reduced == DataSpec(regions=2, frames=800)  # split chosen for the smaller ocean
    assert data_source.synthetic_spec(3) == DataSpec(seed=3, regions=2, frames=800)
    assert not data_source.same_source(reduced, DataSpec())
    trained_small = {"data_spec": DataSpec(regions=2, frames=800,
                                           split=SplitConfig(length=100, overlap=0)).to_dict()}
    assert data_source.bundle_data(trained_small).split.length == 100  # its own split kept
    assert not data_source.needs_generating(reduced)


def test_the_synthetic_ocean_reports_progress():
    from oceanlab.data import synthetic

    seen = []
    synthetic.generate(regions=1, n_frames=40, progress=lambda done, total: seen.append(
        (done, total)))
    total = synthetic.SPINUP + 40
    assert seen == [(k, total) for k in range(0, total, synthetic.PROGRESS_EVERY)]


# ---- The app follows the data (issue 27): monthly, coarse and tropical uploads --------------


def monthly_netcdf(n_time: int = 54, ny: int = 18, nx: int = 48, kelvin: bool = True,
                   var: str = "analysed_sst", warm: float = 0.0, step: float = 0.25,
                   lat0: float = -10.0, lon0: float = -120.0) -> bytes:
    """A monthly analysis as bytes (OSTIA-like: Kelvin, mid-month times, 1-D lat/lon from
    ``lat0`` / ``lon0`` in ``step`` degrees, south and west of 0): ``flavours.surface_field``
    (about 10-19 degC, an island and a coast) plus ``warm`` degC."""
    import xarray as xr
    from flavours import surface_field

    months = np.datetime64("2010-01", "M") + np.arange(n_time)
    times = months.astype("datetime64[ns]") + np.timedelta64(14, "D")
    days = (times - times.astype("datetime64[Y]")) / np.timedelta64(1, "D")
    celsius = surface_field(days, ny, nx) + warm
    ds = xr.Dataset(
        {var: (("time", "lat", "lon"), (celsius + 273.15 if kelvin else celsius
                                        ).astype(np.float32),
               {"units": "K" if kelvin else "degC",
                "standard_name": "sea_surface_temperature"})},
        coords={"time": times,
                "lat": ("lat", lat0 + step * np.arange(ny), {"units": "degrees_north"}),
                "lon": ("lon", lon0 + step * np.arange(nx), {"units": "degrees_east"})})
    return ds.to_netcdf(engine="h5netcdf")


def coarse_netcdf() -> bytes:
    """A coarse monthly grid in degC: 16 x 36 cells of 5 degrees, 10 years."""
    return monthly_netcdf(n_time=120, ny=16, nx=36, kelvin=False, var="sst", step=5.0,
                          lat0=-40.0, lon0=20.0)


def upload(at: AppTest, name: str, data: bytes) -> AppTest:
    """Upload ``data`` as ``name`` on Home (the upload mode picked first)."""
    if at.radio(key="source_mode").value != "Upload a NetCDF file":
        at.radio(key="source_mode").set_value("Upload a NetCDF file").run()
    at.get("file_uploader")[0].set_value((name, data, "application/x-netcdf"))
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def sidebar_text(at: AppTest) -> str:
    return " ".join(c.value for c in at.sidebar.caption)


def test_each_upload_fills_the_fields_afresh(app_env):
    """Item 2: every reading field is detected again from each new file, in both orders."""
    at, shown = run_page(), []
    for name, data, fields in (("kelvin.nc", monthly_netcdf(), ("analysed_sst", "K")),
                               ("celsius.nc", coarse_netcdf(), ("sst", "degC")),
                               ("kelvin_again.nc", monthly_netcdf(n_time=60),
                                ("analysed_sst", "K"))):
        upload(at, name, data)
        assert (at.selectbox(key="data_var").value, at.selectbox(key="data_units").value
                ) == fields, name
        shown += errors(at)
    assert not shown, shown
    assert at.session_state["source"].path.endswith("kelvin_again.nc")


def test_defaults_fit_each_upload(app_env):
    """Item 5: the tile and the leads start at what the file allows (the leads it allows
    named beside them); the explorer's cell and the glider's band and start are recomputed
    for the data in use."""
    from oceanlab.appcore import data_source, glider

    at = run_page("pages/3_Glider_mission.py", FAST_GLIDER)
    assert at.number_input(key="glider_tmin").value == 17.0
    at.switch_page("pages/1_Forecast_explorer.py").run()
    at.switch_page("app.py").run()
    upload(at, "monthly.nc", monthly_netcdf(warm=8.0))  # 18-27 degC: 17-17.5 never reached
    assert at.text_input(key="data_tile").value == "18x18"  # 54 months: whole grid too few
    assert at.number_input(key="data_leads").value == 2  # 54 frames: 2 leads at most
    assert any("Leads these data allow with this split: 1 to 2" in c.value for c in at.caption)
    assert not errors(at), errors(at)
    source = at.session_state["source"]
    video = data_source.test_videos(data_source.load_ocean(source), source)[0]
    at.switch_page("pages/1_Forecast_explorer.py").run()
    assert not errors(at), errors(at)
    cell = (at.number_input(key="explorer_y").value, at.number_input(key="explorer_x").value)
    assert cell == data_source.default_cell(video) and video.mask[cell]
    at.switch_page("pages/3_Glider_mission.py").run()
    band = glider.default_band(video, 2, source.first)
    assert band[2], "the data never reach 17-17.5 degC"
    assert (at.number_input(key="glider_tmin").value, at.number_input(key="glider_tmax").value
            ) == pytest.approx(band[:2], abs=1e-9)
    assert (at.number_input(key="glider_y").value, at.number_input(key="glider_x").value
            ) == data_source.default_cell(video)
    assert not errors(at), errors(at)


def test_labels_follow_the_data(app_env):
    """Item 4: the lead unit, time step and places come from the data; a one-step mission
    says why it is short."""
    at = upload(run_page(), "monthly.nc", monthly_netcdf())
    assert "2 leads (monthly)" in sidebar_text(at), sidebar_text(at)
    assert any("monthly frames" in s.value for s in at.success)
    assert at.number_input(key="data_leads").label == "Leads (months ahead)"
    at.switch_page("pages/1_Forecast_explorer.py").run()
    assert not errors(at), errors(at)
    band = chart(at, "explorer_cell")
    assert band["layout"]["xaxis"]["title"]["text"] == "lead (months)"
    title = band["layout"]["title"]["text"]
    assert "°S" in title and "°W" in title and "-" not in title, title
    maps = chart(at, "explorer_maps")
    ticks = maps["layout"]["xaxis"]["ticktext"] + maps["layout"]["yaxis"]["ticktext"]
    assert ticks and all(t[-2:] in ("°W", "°S") for t in ticks), ticks  # south and west of 0
    places = [t["text"] for t in maps["data"] if t["name"] == "truth"][0]
    assert "°S " in places[0][0] and places[0][0].endswith("°W"), places[0][0]
    assert any("one month each" in c.value for c in at.caption)
    at.switch_page("pages/3_Glider_mission.py").run()
    assert metric(at, "Step") == "0 / 1"
    assert any("only 1 step" in i.value and "Split" in i.value for i in at.info), \
        [i.value for i in at.info]
    at.switch_page("app.py").run()
    at.radio(key="source_mode").set_value("The bundle's own data").run()
    assert "10 leads (6-hourly)" in sidebar_text(at), sidebar_text(at)
    assert at.number_input(key="data_leads").label == "Leads (6-hourly steps ahead)"
    assert chart(at, "home_rmse")["layout"]["xaxis"]["title"]["text"] == "lead (6-hourly steps)"
    at.switch_page("pages/1_Forecast_explorer.py").run()
    assert chart(at, "explorer_cell")["layout"]["xaxis"]["title"]["text"] == \
        "lead (6-hourly steps)"
    at.switch_page("pages/2_Confidence_bounds.py").run()
    for key in ("bounds_rmse", "bounds_cwc", "bounds_brier", "bounds_width_trade"):
        assert chart(at, key)["layout"]["xaxis"]["title"]["text"] == "lead (6-hourly steps)"


def test_recompute_follows_the_data(app_env):
    """Item 3: on an upload the stored results (of the bundle's own data) are not shown;
    Recompute scores the upload with its own leads; its results stay with that upload."""
    at = upload(run_page(), "monthly.nc", monthly_netcdf())
    at.switch_page("pages/2_Confidence_bounds.py").run()
    assert not errors(at), errors(at)
    assert not any("Stored test results" in i.value for i in at.info)
    assert any("stored test results are for its own data" in i.value for i in at.info)
    assert not at.get("plotly_chart")  # no figure of other data
    at.number_input(key="bounds_videos").set_value(1)
    at.multiselect(key="bounds_models").set_value(["persistence", "climatology"])
    at.button(key="bounds_recompute").click().run()
    assert not at.exception and not errors(at), errors(at)
    assert any("Recomputed on 1" in i.value and "monthly.nc" in i.value for i in at.info)
    assert array(chart(at, "bounds_rmse")["data"][0]["x"]).tolist() == [1, 2]
    assert chart(at, "bounds_rmse")["layout"]["xaxis"]["title"]["text"] == "lead (months)"
    at.switch_page("app.py").run()
    at.radio(key="source_mode").set_value("The bundle's own data").run()
    at.switch_page("pages/2_Confidence_bounds.py").run()
    assert any("Stored test results" in i.value for i in at.info)
    assert not any("Recomputed" in i.value for i in at.info)


def test_errors_name_the_page_fields(app_env):
    """Item 6: an error says once which file cannot be used and names the page's fields,
    not command-line options; the server's notes are not shown to visitors."""
    at = upload(run_page(), "ostia_monthly.nc", monthly_netcdf())
    assert not any("OCEANLAB_DATA_DIR" in c.value for c in at.caption)
    at.number_input(key="data_leads").set_value(10).run()
    shown = errors(at)
    assert len(shown) == 1 and "Leads" in shown[0] and "--" not in shown[0], shown
    assert "earlier" not in shown[0], shown  # the page has no first-init field
    assert any("Leads these data allow with this split: 1 to 2" in c.value for c in at.caption)
    at.text_input(key="data_tile").set_value("40").run()  # larger than the 18-cell side
    shown = errors(at)
    assert len(shown) == 1 and shown[0].count("cannot be used") == 1, shown
    assert "use a tile of at most 18x48 cells" in shown[0] and "--" not in shown[0], shown
    at.text_input(key="data_tile").set_value("16").run()
    at.text_input(key="data_split").set_value("paper").run()
    shown = errors(at)
    assert shown and all("--" not in e and "Split" in e for e in shown), shown


def test_data_outside_the_normaliser_leave_the_ensemble_out(app_env):
    """Item 7: a tropical file, warmer than the bundle's normaliser saw, is said so on Home
    and on every page before a forecast; the other models still forecast it."""
    at = run_page("pages/1_Forecast_explorer.py")  # the ensemble chosen on the pages
    assert "ensemble" in at.multiselect(key="explorer_models").value
    at.switch_page("pages/3_Glider_mission.py").run()
    assert at.selectbox(key="glider_model").value == "ensemble"
    at.switch_page("pages/2_Confidence_bounds.py").run()
    at.switch_page("app.py").run()
    upload(at, "tropical.nc", coarse_netcdf_warm())
    assert any("Left out on every page: `ensemble`" in w.value for w in at.warning), \
        [w.value for w in at.warning]
    assert not errors(at), errors(at)
    at.switch_page("pages/1_Forecast_explorer.py").run()
    assert not errors(at), errors(at)
    assert any("`ensemble`" in w.value and "normaliser" in w.value for w in at.warning)
    options = at.multiselect(key="explorer_models").options
    assert "ensemble" not in options and {"gp", "persistence", "climatology"} <= set(options)
    assert "ensemble" not in {t["name"].split()[0] for t in chart(at, "explorer_maps")["data"]}
    at.switch_page("pages/3_Glider_mission.py").run()
    assert "ensemble" not in at.selectbox(key="glider_model").options
    assert not errors(at), errors(at)
    at.switch_page("pages/2_Confidence_bounds.py").run()
    assert "ensemble" not in at.multiselect(key="bounds_models").options
    assert not at.exception and not errors(at), errors(at)
    at.switch_page("app.py").run()
    upload(at, "temperate.nc", coarse_netcdf())  # inside the range: every model again
    assert not any("Left out" in w.value for w in at.warning)


def coarse_netcdf_warm() -> bytes:
    """The coarse grid 13 degC warmer: about 24-32 degC."""
    return monthly_netcdf(n_time=120, ny=16, nx=36, kelvin=False, var="sst", step=5.0,
                          lat0=-40.0, lon0=20.0, warm=13.0)


def test_glider_is_ready_not_paused_before_it_starts(app_env):
    """Item 10: a mission not started yet is not 'paused'."""
    at = run_page("pages/3_Glider_mission.py", FAST_GLIDER)
    at.button(key="glider_reset").click().run()
    captions = " ".join(c.value for c in at.caption)
    assert "Mission ready" in captions and "Mission paused" not in captions, captions
    at.button(key="glider_step").click().run()
    assert "Mission paused" in " ".join(c.value for c in at.caption)


def test_recompute_progress_counts_models_forecast_together():
    """Item 10: evaluate forecasts every model of a video chunk by chunk; the progress counts
    all of them against all of them, and the time left shrinks to zero."""
    from oceanlab.appcore import scores

    seen = []
    tracker = scores.RecomputeProgress(["a", "b"], [64, 64],
                                       lambda fraction, text: seen.append((fraction, text)))
    tracker.steps_done(0)
    for video in range(2):
        for _ in range(2):  # two chunks of 32 inits, each model in turn
            for name in ("a", "b"):
                tracker.inits_done(name, 32)
        tracker.steps_done(2 * video + 1)
        tracker.steps_done(2 * video + 2)
    texts = [text for _, text in seen]
    assert "video 1/2: 64/128 forecasts" in texts[2]
    for text in texts[:-1]:
        done, total = (int(n) for n in text.split(": ")[1].split(" ")[0].split("/"))
        assert done <= total, text
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and texts[-1] == "done"
    assert tracker.seconds_left() == 0


def test_the_forecast_netcdf_carries_units(small_app_ocean):
    """Item 10: the forecast download's mean and std say their units."""
    from oceanlab.appcore import scores

    video = small_test_videos(small_app_ocean)[0]
    truth = scores.truth_after(video, 20)
    ds = scores.init_dataset(video, 20, truth, {"m": (truth, np.full_like(truth, 0.5))})
    assert ds["mean"].attrs["units"] == ds["std"].attrs["units"] == "degC"
    assert ds["truth"].attrs["units"] == "degC"


def test_page_words_replace_the_cli_options():
    from oceanlab.appcore import messages

    text = messages.for_page(
        "x.nc cannot be used: 54 frames in 1 region(s) are too few to give every split 2 "
        "videos of 21 frames (first init + leads + 1); 104 frames would fit, or use fewer "
        "leads, an earlier first init or more tiles (a smaller --tile)", "x.nc")
    assert text.startswith("54 frames") and "--" not in text and "Tile" in text
    assert "fewer Leads" in text and "earlier" not in text
    assert messages.for_page("'ts' has no units; pass units=... (CLI --units)") == \
        "'ts' has no units; set Units"


def test_home_metrics_table_keeps_every_column_narrow(app_env):
    """Issue 27 item 8: the Home metrics table writes every number to three significant
    digits, so its CWC columns (values up to 1e8) no longer push the table past the page."""
    import json

    at = run_page()
    table = next(d for d in at.dataframe if any(str(c).startswith("CWC") for c in d.value.columns))
    config = json.loads(table.proto.columns)
    assert all(config[str(c)]["type_config"]["format"] == "%.3g" for c in table.value.columns)
