"""The evaluation protocol on a tiny hand-made ocean with hand-made forecasters."""

import json

import numpy as np
import pytest
import xarray as xr
from oceans import drifting_blob_ocean

from oceanlab import metrics
from oceanlab.data.videos import SplitConfig, make_splits
from oceanlab.forecast import Forecast, truth_cube, valid_inits
from oceanlab.protocol.evaluation import evaluate
from oceanlab.protocol.results import (
    RESULT_METRICS,
    load_results,
    results_info,
    results_to_json,
    save_results,
)

SPLIT = SplitConfig(length=30, overlap=10, blocks=4, pattern=("A", "B", "val", "test"))


def tiny_ocean(n_regions=2, n_time=160, size=12, seed=0) -> xr.Dataset:
    """Warm blobs drifting across a 12x12 grid, a land corner, a little noise."""
    return drifting_blob_ocean(n_regions, n_time, size, seed, base=15.0, amplitude=2.0,
                               width=8.0, speed=(0.1, 0.15), trend=0.01)


class Perfect:
    """Cheats: returns the true future with zero spread."""

    name = "perfect"

    def __init__(self):
        self.calls = 0

    def forecast(self, video, inits, leads=10):
        self.calls += 1
        mean = truth_cube(video, inits, leads)
        return Forecast(mean, np.zeros_like(mean), inits, self.name)


class Biased:
    """The truth plus a constant bias, with a constant std."""

    def __init__(self, bias, std, name="biased", identity=None):
        self.name, self.bias, self.std, self.calls = name, bias, std, 0
        if identity is not None:
            self.identity = identity

    def forecast(self, video, inits, leads=10):
        self.calls += 1
        mean = truth_cube(video, inits, leads) + np.float32(self.bias)
        return Forecast(mean, np.full_like(mean, self.std), inits, self.name)


class Persistence:
    """The last observed frame, std 0.3: uses only frames 0..init."""

    name = "persistence"

    def forecast(self, video, inits, leads=10):
        mean = np.repeat(video.frames[inits][:, None], leads, axis=1)
        return Forecast(mean, np.full_like(mean, 0.3), inits, self.name)


@pytest.fixture(scope="module")
def splits():
    return make_splits(tiny_ocean(), SPLIT)


def test_perfect_and_biased(splits):
    test = splits["test"]
    ds = evaluate({"perfect": Perfect(), "biased": Biased(0.25, 0.1)}, test, scale=5.0)
    assert list(ds["model"].values) == ["perfect", "biased"]
    assert list(ds["lead"].values) == list(range(1, 11))
    perfect, biased = ds.sel(model="perfect"), ds.sel(model="biased")
    np.testing.assert_allclose(perfect["rmse"], 0)
    np.testing.assert_allclose(perfect["picp"], 1)
    np.testing.assert_allclose(perfect["coverage"], 1)
    np.testing.assert_allclose(perfect["crps"], 0)
    np.testing.assert_allclose(biased["rmse"], 0.25, rtol=1e-5)
    np.testing.assert_allclose(biased["mae"], 0.25, rtol=1e-5)
    np.testing.assert_allclose(biased["picp"], 0)  # bias 2.5 std: never inside
    np.testing.assert_allclose(biased["mpiw"], 0.2, rtol=1e-5)
    np.testing.assert_allclose(biased["nmpiw"], 0.04, rtol=1e-5)
    np.testing.assert_allclose(biased["cwc"], 0.04 * (1 + np.exp(50 * 0.68)), rtol=1e-5)
    n_inits = len(valid_inits(SPLIT.length))
    assert ds.attrs["n_videos"] == len(test) == 2
    assert ds.attrs["n_inits"] == n_inits * len(test)
    assert int(ds["count"].sel(model="biased", lead=1)) == sum(
        int(m.sum()) for m in test.masks()) * n_inits
    assert int(ds["missing"].sum()) == 0


def test_matches_metrics_module(splits):
    """The sufficient statistics give exactly what oceanlab.metrics gives on the whole cube."""
    videos = list(splits["val"])
    model = Persistence()
    ds = evaluate({"persistence": model}, videos, scale=4.0)
    cubes = []
    for video in videos:
        inits = valid_inits(video.n_frames)
        fc = model.forecast(video, inits)
        cubes.append((truth_cube(video, inits, 10), fc.mean, fc.std))
    dims = ("init", "lead", "y", "x")
    truth, mean, std = (xr.DataArray(np.concatenate([c[i] for c in cubes]), dims=dims)
                        for i in range(3))
    row = ds.sel(model="persistence")
    np.testing.assert_allclose(row["rmse"], metrics.rmse(truth, mean), rtol=1e-5)
    np.testing.assert_allclose(row["mae"], metrics.mae(truth, mean), rtol=1e-5)
    np.testing.assert_allclose(row["picp"], metrics.picp(truth, mean, std), rtol=1e-6)
    np.testing.assert_allclose(row["crps"], metrics.crps_gaussian(truth, mean, std), rtol=1e-5)
    np.testing.assert_allclose(row["mpiw"], metrics.mpiw(std.where(truth.notnull())), rtol=1e-5)
    picp, nmpiw = metrics.picp(truth, mean, std), metrics.nmpiw(std.where(truth.notnull()), 4.0)
    np.testing.assert_allclose(row["cwc"], metrics.cwc(picp, nmpiw), rtol=1e-5)
    cover = metrics.coverage(truth, mean, std, levels=row["level"].values)
    np.testing.assert_allclose(row["coverage"], cover.transpose("lead", "level"), rtol=1e-6)
    assert (row["rmse"].values[-1] > row["rmse"].values[0])  # persistence degrades with lead


def test_init_chunks_add_up(splits):
    model = Biased(0.1, 0.05)
    videos = splits["test"]
    whole = evaluate({"persistence": Persistence()}, videos)
    chunked = evaluate({"persistence": Persistence()}, videos, init_chunk=3)
    xr.testing.assert_allclose(whole, chunked)
    evaluate({"biased": model}, videos, init_chunk=3)
    assert model.calls == len(videos) * 4  # 10 inits per video in chunks of 3


def test_default_scale_is_truth_range(splits):
    videos = splits["test"]
    ds = evaluate({"biased": Biased(0.0, 0.5)}, videos)
    truths = [truth_cube(v, valid_inits(v.n_frames), 10) for v in videos]
    span = max(np.nanmax(t) for t in truths) - min(np.nanmin(t) for t in truths)
    assert ds.attrs["scale"] == pytest.approx(span)
    np.testing.assert_allclose(ds["nmpiw"], 1.0 / span, rtol=1e-5)


def test_cache_hit_on_second_run(splits, tmp_path):
    videos = splits["test"]
    first, second = Biased(0.1, 0.2, identity="w1"), Biased(0.1, 0.2, identity="w1")
    ds1 = evaluate({"biased": first}, videos, cache_dir=tmp_path)
    ds2 = evaluate({"biased": second}, videos, cache_dir=tmp_path)
    assert first.calls == len(videos) and second.calls == 0
    xr.testing.assert_identical(ds1, ds2)
    assert len(list(tmp_path.glob("*.npz"))) == len(videos)
    retrained = Biased(0.3, 0.2, identity="w2")  # other weights: other key
    ds3 = evaluate({"biased": retrained}, videos, cache_dir=tmp_path)
    assert retrained.calls == len(videos)
    np.testing.assert_allclose(ds3["rmse"], 0.3, rtol=1e-5)


def test_no_cache_without_identity(splits, tmp_path):
    model = Perfect()
    evaluate({"perfect": model}, splits["test"], cache_dir=tmp_path)
    evaluate({"perfect": model}, splits["test"], cache_dir=tmp_path)
    assert model.calls == 2 * len(splits["test"])
    assert not list(tmp_path.glob("*.npz"))


def test_progress_and_errors(splits):
    calls = []
    evaluate({"a": Perfect(), "b": Perfect()}, splits["test"],
             progress=lambda done, total, msg: calls.append((done, total)))
    total = 2 * len(splits["test"])
    assert calls[0] == (0, total) and calls[-1] == (total, total) and len(calls) == total + 1

    class Wrong:
        name = "wrong"

        def forecast(self, video, inits, leads=10):
            wrong_shape = np.zeros((len(inits), leads, 2, 2))
            return Forecast(wrong_shape, wrong_shape, inits, self.name)

    with pytest.raises(ValueError, match="wrong"):
        evaluate({"wrong": Wrong()}, splits["test"])
    with pytest.raises(ValueError, match="no forecasters"):
        evaluate({}, splits["test"])


def test_nan_forecast_is_counted_missing(splits):
    class Holes(Biased):
        def forecast(self, video, inits, leads=10):
            fc = super().forecast(video, inits, leads)
            fc.mean[:, :, 5, 5] = np.nan
            return fc

    ds = evaluate({"holes": Holes(0.2, 1.0)}, splits["test"])
    n_inits = ds.attrs["n_inits"]
    np.testing.assert_array_equal(ds["missing"].sel(model="holes"), n_inits)
    np.testing.assert_allclose(ds["rmse"], 0.2, rtol=1e-5)


def test_save_and_load_round_trip(splits, tmp_path):
    ds = evaluate({"perfect": Perfect(), "biased": Biased(0.25, 0.1)}, splits["test"],
                  split="test", data="tiny")
    save_results(ds, tmp_path)
    from_nc = load_results(tmp_path)
    xr.testing.assert_allclose(from_nc, ds)
    assert from_nc.attrs["split"] == "test"
    plain = json.loads((tmp_path / "results.json").read_text())
    assert set(plain) == {"perfect", "biased"}
    assert set(RESULT_METRICS) <= set(plain["biased"]) and len(plain["biased"]["rmse"]) == 10
    assert plain["perfect"]["coverage"]["0.68"] == [1.0] * 10
    manifest = {"test_results": results_to_json(ds), "test_results_info": results_info(ds)}
    from_manifest = load_results(json.loads(json.dumps(manifest)))
    xr.testing.assert_allclose(from_manifest, ds[[*RESULT_METRICS, "coverage"]])
    assert from_manifest.attrs["n_videos"] == 2
    (tmp_path / "results.nc").unlink()
    xr.testing.assert_allclose(load_results(tmp_path), ds[[*RESULT_METRICS, "coverage"]])
    with pytest.raises(FileNotFoundError):
        load_results(tmp_path / "nowhere")


class Calibrated(Persistence):
    """Persistence with a skewed calibrated distribution and two members."""

    name = "calibrated"

    def __init__(self, errors):
        self.errors = errors

    def forecast(self, video, inits, leads=10):
        fc = super().forecast(video, inits, leads)
        members = fc.mean[:, None] + np.float32(0.2) * np.array([-1, 1], np.float32)[
            None, :, None, None, None]
        return Forecast(fc.mean, fc.std, inits, self.name, samples=members, errors=self.errors)


def test_calibrated_forecasts_are_scored_on_their_own_distribution(splits):
    """Coverage, band, CRPS, spread, PIT, ranks and the band event's Brier score of a calibrated
    forecast are those of its own distribution, computed here cell by cell."""
    from oceanlab.distribution import fit_quantile_map
    rng = np.random.default_rng(0)
    errors = fit_quantile_map(np.stack([rng.gamma(2.0, 0.5, 5000) - 1.0] * 10),
                              np.repeat(np.arange(5), 1000))
    model = Calibrated(errors)
    videos = list(splits["val"])
    tmin, tmax = 15.5, 16.5
    ds = evaluate({"calibrated": model}, videos, scale=4.0, tmin=tmin, tmax=tmax)
    row = ds.sel(model="calibrated")
    inside, crps, brier, pit, ranks, var, count = 0, 0, 0, 0, 0, 0, 0
    levels = row["level"].values
    covered = np.zeros((10, len(levels)))
    for video in videos:
        inits = valid_inits(video.n_frames)
        fc = model.forecast(video, inits)
        truth = truth_cube(video, inits, 10)
        ok = np.isfinite(truth)
        lo, hi = fc.band()
        inside = inside + ((truth >= lo) & (truth <= hi) & ok).sum(axis=(0, 2, 3))
        u = (truth - fc.mean) / fc.std  # the interval's test in std, as the statistics do
        for j, level in enumerate(levels):
            a, b = fc.interval(level)
            a, b = (a - fc.mean) / fc.std, (b - fc.mean) / fc.std
            covered[:, j] += ((u >= a - 1e-9) & (u <= b + 1e-9) & ok).sum(axis=(0, 2, 3))
        cell_crps = np.stack([fc.std[:, k] * errors.crps(u[:, k], k) for k in range(10)], 1)
        crps = crps + np.where(ok, cell_crps, 0).sum(axis=(0, 2, 3))
        event = (truth >= tmin) & (truth <= tmax)
        brier = brier + np.where(ok, (fc.band_probability(tmin, tmax) - event) ** 2,
                                 0).sum(axis=(0, 2, 3))
        pit = pit + np.where(ok & (fc.cdf(truth) < 0.05), 1, 0).sum(axis=(0, 2, 3))
        below = (fc.samples < truth[:, None]).sum(1)
        ranks = ranks + np.where(ok & (below == 1), 1, 0).sum(axis=(0, 2, 3))
        var = var + np.where(ok, fc.std.astype(float) ** 2, 0).sum(axis=(0, 2, 3))
        count = count + ok.sum(axis=(0, 2, 3))
    np.testing.assert_allclose(row["picp"], inside / count, rtol=1e-6)
    np.testing.assert_allclose(row["coverage"], covered / count[:, None], atol=1e-4)
    np.testing.assert_allclose(row["crps"], crps / count, rtol=1e-5)
    np.testing.assert_allclose(row["brier"], brier / count, rtol=1e-5)
    np.testing.assert_allclose(row["pit"].isel(pit_bin=0), pit / count, rtol=1e-6)
    np.testing.assert_allclose(row["ranks"].sel(rank=1), ranks / count, rtol=1e-6)
    np.testing.assert_allclose(row["spread"],
                               np.sqrt(var / count * errors.second_moment(0)), rtol=1e-5)
    widths = [errors.band(k)[1] - errors.band(k)[0] for k in range(10)]
    np.testing.assert_allclose(row["mpiw"], 0.3 * np.array(widths), rtol=1e-6)  # std 0.3
    assert float(row["event_count"].sum("event_bin")[0]) == count[0]
    np.testing.assert_allclose(row["pit"].sum("pit_bin"), 1.0)
    assert ds.attrs["tmin"] == tmin and "rank" in ds.dims


def test_an_init_stride_scores_every_nth_init_and_is_cached_apart(splits, tmp_path):
    videos = list(splits["val"])
    model = Persistence()
    strided = evaluate({"persistence": model}, videos, scale=4.0, init_stride=3)
    inits = valid_inits(videos[0].n_frames)[::3]
    assert strided.attrs["n_inits"] == len(inits) * len(videos)
    cubes = [(truth_cube(v, inits, 10), model.forecast(v, inits).mean) for v in videos]
    truth, mean = (xr.DataArray(np.concatenate([c[i] for c in cubes]),
                                dims=("init", "lead", "y", "x")) for i in range(2))
    np.testing.assert_allclose(strided.sel(model="persistence")["rmse"],
                               metrics.rmse(truth, mean, dim=("init", "y", "x")), rtol=1e-5)
    biased = Biased(0.1, 0.05, identity="b1")
    evaluate({"b": biased}, videos, cache_dir=tmp_path, init_stride=3)
    evaluate({"b": biased}, videos, cache_dir=tmp_path)  # every init: not the strided cache
    assert biased.calls == 2 * len(videos)
    with pytest.raises(ValueError, match="init_stride"):
        evaluate({"persistence": model}, videos, init_stride=0)
