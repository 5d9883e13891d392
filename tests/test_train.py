"""``oceanlab train`` end to end on a tiny ocean: bundle, forecasts, resume, corrupt bundles."""

import json

import numpy as np
import pytest
import torch
import xarray as xr

from oceanlab.cli import main
from oceanlab.data.io import write_ocean
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import SplitConfig, make_splits
from oceanlab.forecast import Forecaster
from oceanlab.models import load_forecasters
from oceanlab.registry import BundleError, load_bundle, update_manifest
from oceanlab.training import Run, Stopped, TrainConfig, train_ensemble, warmup_of

SPLIT = SplitConfig(length=40, overlap=20)
TINY = ["--members", "2", "--filters", "4", "--epochs", "1", "--steps-per-epoch", "2",
        "--residual-epochs", "1", "--residual-steps-per-epoch", "1", "--batch", "2",
        "--window", "14", "--warmup", "6", "--next-frame-epochs", "0", "--crop", "12",
        "--calib-videos", "2",
        "--calib-stride", "5", "--split", "40:20", "--threads", "1",
        "--components", "ensemble", "--quiet"]


def tiny_ocean(n_frames=320, size=16, regions=1) -> xr.Dataset:
    """Warm blobs drifting over a cool background, land in one corner (degC, NaN land)."""
    t = np.arange(n_frames)[None, :, None, None]
    y, x = np.mgrid[:size, :size]
    r = np.arange(regions)[:, None, None, None]
    sst = 15 + 2 * np.sin(2 * np.pi * t / 120) + 3 * np.exp(
        -(((x - 0.4 * t - 3 * r) % size - size / 2) ** 2 + (y - size / 2) ** 2) / 10.0)
    mask = np.ones((regions, size, size), bool)
    mask[:, :3, :4] = False
    sst = np.where(mask[:, None], sst, np.nan).astype(np.float32)
    times = np.datetime64("2015-01-01T03", "ns") + np.arange(n_frames) * np.timedelta64(6, "h")
    lat = np.broadcast_to(33 + 0.03 * y, (regions, size, size))
    lon = np.broadcast_to(-118 + 0.03 * x, (regions, size, size))
    return xr.Dataset(
        {"sst": (("region", "time", "y", "x"), sst), "mask": (("region", "y", "x"), mask)},
        coords={"region": [f"r{i}" for i in range(regions)], "time": times,
                "lat": (("region", "y", "x"), lat), "lon": (("region", "y", "x"), lon)})


@pytest.fixture
def tiny_data(tmp_path):
    """The tiny ocean as an ocean file, and ``--data`` naming it."""
    ocean = tiny_ocean()
    path = write_ocean(ocean, tmp_path / "tiny-ocean.nc")
    return ocean, ["--data", str(path)]


def test_cli_trains_an_advecting_lead_aware_ensemble_that_loads_and_forecasts(tiny_data, tmp_path):
    out = tmp_path / "advect"
    assert main(["train", "--out", str(out), *TINY, *tiny_data[1], "--head", "advect",
                 "--lead-residual", "--dilations", "1,2,2"]) == 0
    bundle = load_bundle(out)
    assert bundle.manifest["config"]["advect"] is True
    assert bundle.manifest["config"]["dilations"] == [1, 2, 2]
    assert bundle.manifest["config"]["lead_residual"] is True
    model = load_forecasters(bundle, ["ensemble"])["ensemble"]
    assert model.members.config.advect and not model.residual.config.advect
    assert model.members.config.dilations == model.residual.config.dilations == (1, 2, 2)
    assert model.residual.config.lead_channel == 10  # told the lead, over 10 leads
    assert model.members.head.out_channels == 2 * 3  # 2 members x (dy, dx, source)
    video = make_splits(tiny_data[0], SPLIT)["test"][0]
    fc = model.forecast(video, np.array([12, 20]), 10)
    assert np.isfinite(fc.mean[:, :, video.mask]).all()
    assert (fc.std[:, :, video.mask] > 0).all()


def test_cli_trains_a_bundle_that_loads_and_forecasts(tiny_data, tmp_path):
    out = tmp_path / "bundle"
    assert main(["train", "--out", str(out), *TINY, *tiny_data[1], "--sst-gain", "5",
                 "--select-starts", "3"]) == 0
    bundle = load_bundle(out)
    manifest = bundle.manifest
    assert manifest["config"]["members"] == 2 and manifest["config"]["filters"] == [4, 4, 4]
    assert manifest["config"]["sst_gain"] == 5.0 and manifest["config"]["select_starts"] == 3
    assert manifest["split"]["videos"] == {"A": 3, "B": 2, "val": 2, "test": 1}
    validation = manifest["validation"]["ensemble"]
    assert len(validation["rmse"]) == len(validation["calibration_factors"]) == 10
    assert set(manifest["training_seconds"]) >= {"members", "residual", "calibration"}
    assert "train" in manifest["command"] and manifest["torch"] == torch.__version__
    assert not (tmp_path / "bundle.partial").exists()  # the checkpoint is cleaned up
    models = load_forecasters(bundle, ["ensemble", "ensemble-raw"])
    video = make_splits(tiny_data[0], SPLIT)["test"][0]
    cal = models["ensemble"].forecast(video, np.array([12, 20]), 10)
    raw = models["ensemble-raw"].forecast(video, np.array([12, 20]), 10)
    assert isinstance(models["ensemble"], Forecaster)
    assert models["ensemble"].members.config.sst_gain == 5.0
    assert cal.mean.shape == (2, 10, 16, 16) and cal.samples.shape == (2, 2, 10, 16, 16)
    factors = np.array(validation["calibration_factors"], np.float32)
    water = video.mask
    np.testing.assert_allclose(cal.std[:, :, water], raw.std[:, :, water] *
                               factors[None, :, None], rtol=1e-5)


def test_checkpoint_resume_gives_the_uninterrupted_result(tmp_path):
    ocean = tiny_ocean()
    config = TrainConfig(members=2, filters=(4, 4, 4), epochs=2, steps_per_epoch=2,
                         residual_epochs=1, residual_steps_per_epoch=1, batch=2, window=14,
                         warmup=6, crop=12, calib_videos=1, calib_stride=10)
    spec = DataSpec(split=SPLIT)
    straight = train_ensemble(ocean, config, Run(tmp_path / "straight", progress=False,
                                                 threads=1), spec, components=())
    seen = []
    run = Run(tmp_path / "resumed", progress=False, threads=1, max_epochs_this_run=1,
              on_epoch=lambda stage, epoch, loss: seen.append((stage, epoch)))
    with pytest.raises(Stopped):
        train_ensemble(ocean, config, run, spec, components=())
    assert run.checkpoint.is_file() and not (tmp_path / "resumed").exists()
    run.resume, run.max_epochs_this_run = True, None
    train_ensemble(ocean, config, run, spec, components=())
    assert seen == [("members", 0), ("members", 1), ("residual", 0)]  # epoch 0 not redone
    a = load_bundle(straight).component("ensemble")[1]
    b = load_bundle(tmp_path / "resumed").component("ensemble")[1]
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_allclose(a[key], b[key], atol=1e-6, err_msg=key)


def test_resume_refuses_another_config(tmp_path):
    ocean = tiny_ocean()
    config = TrainConfig(members=2, filters=(4, 4, 4), epochs=2, steps_per_epoch=1,
                         residual_epochs=1, residual_steps_per_epoch=1, batch=1, window=14,
                         warmup=6, crop=12, calib_videos=1, calib_stride=10)
    run = Run(tmp_path / "b", progress=False, threads=1, max_epochs_this_run=1)
    with pytest.raises(Stopped):
        train_ensemble(ocean, config, run, DataSpec(split=SPLIT), components=())
    run.resume = True
    other = TrainConfig(**{**config.to_dict(), "filters": (4, 4, 4), "lr": 1e-4})
    with pytest.raises(ValueError, match="another config"):
        train_ensemble(ocean, other, run, DataSpec(split=SPLIT), components=())


def test_corrupt_or_mismatched_bundles_give_bundle_errors(tiny_data, tmp_path):
    out = tmp_path / "bundle"
    assert main(["train", "--out", str(out), *TINY, *tiny_data[1]]) == 0
    weights = out / "ensemble.safetensors"
    data = bytearray(weights.read_bytes())
    data[-10] ^= 0xFF
    weights.write_bytes(bytes(data))
    with pytest.raises(BundleError, match="corrupt"):
        load_bundle(out)
    data[-10] ^= 0xFF
    weights.write_bytes(bytes(data))
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["components"]["ensemble"]["config"]["members_net"]["filters"] = [6, 6, 6]
    (out / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(BundleError, match="shape"):
        load_forecasters(load_bundle(out), ["ensemble"])


def test_bad_options_are_clear_errors(tiny_data, tmp_path, capsys):
    assert main(["train", "--out", str(tmp_path / "x"), *TINY, *tiny_data[1], "--window", "5",
                 "--warmup", "6"]) == 2
    assert "warmup" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "x"), *TINY[:-3], *tiny_data[1], "--components",
                 "ensemble,weather"]) == 2
    assert "unknown components" in capsys.readouterr().err


def test_only_components_adds_to_an_existing_bundle(tiny_data, tmp_path):
    out = tmp_path / "bundle"
    assert main(["train", "--out", str(out), *TINY, *tiny_data[1]]) == 0
    before = load_bundle(out)
    assert sorted(before.arrays) == ["ensemble"]
    # no --data: the bundle's own data, and its leads
    assert before.manifest["data_spec"]["path"] == tiny_data[1][1]
    assert main(["train", "--out", str(out), "--only-components", "baselines", "--quiet"]) == 0
    after = load_bundle(out)
    assert after.component("baselines")[0]["leads"] == 10
    # the baselines come with their calibration, refitted beside the ensemble's
    assert sorted(after.arrays) == ["baselines", "calibration", "ensemble"]
    assert after.manifest["check"] == before.manifest["check"]
    for key, value in before.component("ensemble")[1].items():
        np.testing.assert_array_equal(after.component("ensemble")[1][key], value)
    assert "baselines" in after.manifest["training_seconds"]


def test_recalibrate_refits_the_calibration_and_keeps_the_weights(tiny_data, tmp_path):
    out = tmp_path / "bundle"
    assert main(["train", "--out", str(out), *TINY, *tiny_data[1]]) == 0
    before = load_bundle(out)
    update_manifest(out, test={"ensemble": {"rmse": [1.0]}})  # figures of the old calibration
    manifest_path = out / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["validation"]["ensemble"]["rmse"] = [0.0] * 10  # as if from an older forecaster
    manifest_path.write_text(json.dumps(manifest))
    assert main(["train", "--recalibrate", "--out", str(out), "--quiet"]) == 0
    after = load_bundle(out)
    # the same forecaster refits the same factors and metrics; the stale figures are gone
    assert after.manifest["validation"] == before.manifest["validation"]
    assert after.manifest["check"] == before.manifest["check"]
    assert "test" not in after.manifest
    assert after.manifest["recalibrated"]["command"].startswith("oceanlab train --recalibrate")
    assert after.manifest["command"] == before.manifest["command"]
    for key, value in before.component("ensemble")[1].items():
        np.testing.assert_array_equal(after.component("ensemble")[1][key], value)


def test_recalibrate_can_change_the_calibration_inits(tiny_data, tmp_path, capsys):
    out = tmp_path / "bundle"
    assert main(["train", "--out", str(out), *TINY, *tiny_data[1]]) == 0
    before = load_bundle(out)
    assert main(["train", "--recalibrate", "--out", str(out), "--calib-stride", "3",
                 "--quiet"]) == 0
    after = load_bundle(out)
    assert after.manifest["config"]["calib_stride"] == 3
    assert after.manifest["recalibrated"]["overrides"] == {"calib_stride": 3}
    inits_before = before.manifest["validation"]["ensemble"]["inits"]
    inits_after = after.manifest["validation"]["ensemble"]["inits"]
    assert inits_after[:2] == [inits_before[0], inits_before[0] + 3]
    assert len(inits_after) > len(inits_before)
    code = main(["train", "--recalibrate", "--out", str(out), "--calib-stride", "0", "--quiet"])
    assert code != 0
    assert "calib_stride must be >= 1" in capsys.readouterr().err
    assert load_bundle(out).manifest == after.manifest  # a bad override changes nothing


def test_rollout_objective_can_start_with_next_frame_epochs():
    config = TrainConfig(objective="rollout", window=18, warmup=8, next_frame_epochs=2)
    assert [warmup_of(config, e) for e in (0, 1, 2, 3)] == [17, 17, 8, 8]
    assert warmup_of(TrainConfig(objective="next-frame", window=18), 5) == 17


def test_training_calibrates_the_ensemble_and_the_baselines(tiny_data, tmp_path):
    """The ensemble's forecasts carry its calibrated distribution; with the baselines, the
    bundle holds the calibrated baselines too, and --recalibrate refits both."""
    out = tmp_path / "bundle"
    tiny = [a if a != "ensemble" else "ensemble,baselines" for a in TINY]
    assert main(["train", "--out", str(out), *tiny, *tiny_data[1]]) == 0
    bundle = load_bundle(out)
    assert sorted(bundle.arrays) == ["baselines", "calibration", "ensemble"]
    validation = bundle.manifest["validation"]
    assert validation["ensemble"]["band_level"] == pytest.approx(
        0.68 + validation["ensemble"]["band_margin"], abs=1e-6)
    assert set(validation["calibration"]) == {"persistence-cal", "climatology-cal",
                                              "damped-persistence-cal"}
    models = load_forecasters(bundle, ["ensemble", "ensemble-raw", "persistence",
                                       "persistence-cal"])
    assert "gp-cal" not in load_forecasters(bundle)  # no gp component: no gp-cal
    video = make_splits(tiny_data[0], SPLIT)["test"][0]
    inits = np.array([12, 20])
    cal, raw = (models[n].forecast(video, inits, 10) for n in ("ensemble", "ensemble-raw"))
    assert cal.errors.band_level == pytest.approx(validation["ensemble"]["band_level"], abs=1e-6)
    assert raw.errors is None
    base, calibrated = (models[n].forecast(video, inits, 10)
                        for n in ("persistence", "persistence-cal"))
    np.testing.assert_array_equal(base.mean, calibrated.mean)
    assert calibrated.model == "persistence-cal" and calibrated.errors is not None
    assert main(["train", "--recalibrate", "--out", str(out), "--quiet"]) == 0
    after = load_bundle(out)
    assert after.manifest["validation"] == bundle.manifest["validation"]
    assert after.component("calibration")[0] == bundle.component("calibration")[0]
    assert after.component("ensemble")[0]["errors"] == bundle.component("ensemble")[0]["errors"]
    assert all(a.dtype == np.float32 for a in after.component("ensemble")[1].values())


def test_cli_refuses_dilations_that_do_not_fit_the_layers(tiny_data, tmp_path, capsys):
    code = main(["train", "--out", str(tmp_path / "never"), *TINY, *tiny_data[1],
                 "--dilations", "1,2"])
    assert code == 2 and "one integer >= 1 per layer (3)" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()
