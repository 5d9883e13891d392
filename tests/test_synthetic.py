"""Acceptance tests of the embedded synthetic ocean (oceanlab.data.synthetic).

The full default set is generated once per session; flow checks use a small set made with
``return_flow=True``.
"""

import numpy as np
import pytest
from scipy import ndimage

from oceanlab.data import synthetic
from oceanlab.data.synthetic import REGIONS, advect, fill_land, generate, load_synthetic
from oceanlab.data.videos import make_splits

BAND = (17.0, 17.5)


@pytest.fixture(scope="session")
def full_ocean():
    """The full default set: 10 regions, 3104 frames, 50x50."""
    return generate()


@pytest.fixture(scope="session")
def flow_ocean():
    """Four regions, 600 frames, with the generator's own flow."""
    return generate(regions=["San Diego", "Santa Catalina", "Point Conception", "Cortes Bank"],
                    n_frames=600, return_flow=True)


def in_band(sst: np.ndarray) -> np.ndarray:
    return (sst >= BAND[0]) & (sst <= BAND[1])


def anomalies(sst: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(time, cell) water values minus each cell's fitted mean, annual and semi-annual cycle."""
    n = sst.shape[0]
    phase = 2 * np.pi * np.arange(n) / (4 * 365.25)
    design = np.stack([np.ones(n), np.cos(phase), np.sin(phase),
                       np.cos(2 * phase), np.sin(2 * phase)], axis=1)
    water = sst[:, mask].astype(np.float64)
    return water - design @ (np.linalg.pinv(design) @ water)


def rmse(pred: np.ndarray, true: np.ndarray, mask: np.ndarray) -> float:
    return float(np.sqrt(np.mean((pred[..., mask] - true[..., mask]) ** 2)))


def persistence_rmse(sst, mask, lead, inits):
    """RMSE over regions of using frame t as the forecast of frame t + lead."""
    errors = [rmse(sst[r, inits], sst[r, inits + lead], mask[r]) for r in range(sst.shape[0])]
    return float(np.sqrt(np.mean(np.square(errors))))


def advection_rmse(sst, mask, u, v, lead, inits):
    """RMSE over regions of moving frame t along the true flow for ``lead`` steps."""
    errors = []
    for r in range(sst.shape[0]):
        field = fill_land(sst[r, inits], mask[r])
        for k in range(lead):
            field = advect(field, u[r, inits + k], v[r, inits + k])
        errors.append(rmse(field, sst[r, inits + lead], mask[r]))
    return float(np.sqrt(np.mean(np.square(errors))))


# ------------------------------------------------------------------ layout and metadata


def test_regions_are_ten_named_tiles_in_the_paper_box():
    assert len(REGIONS) == 10
    assert len({name for name, _, _ in REGIONS}) == 10
    span = (synthetic.SIZE - 1) * synthetic.CELL_DEG
    for _, lat, lon in REGIONS:
        assert 31.3 <= lat and lat + span <= 43.0
        assert 232.5 - 360 <= lon and lon + span <= 243.0 - 360


def test_format_coordinates_and_attributes(full_ocean):
    ds = full_ocean
    assert ds["sst"].dims == ("region", "time", "y", "x")
    assert ds["sst"].shape == (10, 3104, 50, 50)
    assert ds["sst"].dtype == np.float32
    assert ds["mask"].dtype == bool and ds["mask"].dims == ("region", "y", "x")
    assert ds["sst"].attrs["units"] == "degC"
    assert ds["sst"].attrs["standard_name"] == "sea_surface_temperature"
    assert ds["lat"].attrs["standard_name"] == "latitude"
    assert ds["lon"].attrs["units"] == "degrees_east"
    times = ds["time"].values
    assert times[0] == np.datetime64("2014-03-01T03:00")
    assert times[-1] == np.datetime64("2016-04-14T21:00")  # 776 days; 2016 is a leap year
    assert np.all(np.diff(times) == np.timedelta64(6, "h"))
    assert list(ds["region"].values) == [name for name, _, _ in REGIONS]
    lat = ds["lat"].values
    np.testing.assert_allclose(np.diff(lat, axis=1), synthetic.CELL_DEG, atol=1e-9)
    np.testing.assert_allclose(lat[:, 0, 0], [r[1] for r in REGIONS])


def test_region_selection_is_consistent():
    some = generate(regions=2, n_frames=40)
    named = generate(regions=["San Diego"], n_frames=40)
    assert list(some["region"].values) == ["Ensenada", "San Diego"]
    # Equal up to float32 rounding: BLAS may sum a product of 1 region and of 2 in other orders.
    np.testing.assert_allclose(named["sst"].values[0], some["sst"].values[1], rtol=0, atol=1e-4)
    assert np.nanmax(np.abs(named["sst"].values[0] - some["sst"].values[0])) > 1.0  # not region 0
    with pytest.raises(ValueError):
        generate(regions=["Atlantis"], n_frames=10)
    with pytest.raises(ValueError):
        generate(regions=0, n_frames=10)


# ------------------------------------------------------------------ values


def test_land_is_nan_exactly_where_the_mask_says(full_ocean):
    sst, mask = full_ocean["sst"].values, full_ocean["mask"].values
    assert np.array_equal(np.isnan(sst), np.broadcast_to(~mask[:, None], sst.shape))
    assert (~mask).any(axis=(1, 2)).sum() >= 6  # a coast in most regions
    assert mask.mean() > 0.5


def test_temperatures_are_in_a_plausible_range(full_ocean):
    water = full_ocean["sst"].values[:, ::7]
    lo, hi = np.nanpercentile(water, [0.1, 99.9])
    assert 10.0 <= lo and hi <= 25.0
    assert 8.0 <= np.nanmin(water) and np.nanmax(water) <= 27.0


def test_the_glider_band_is_common_but_not_everywhere(full_ocean):
    sst, mask = full_ocean["sst"].values, full_ocean["mask"].values
    fraction = in_band(sst).sum(axis=(2, 3)) / mask.sum(axis=(1, 2))[:, None]
    assert 0.03 <= fraction.mean() <= 0.15


def test_the_band_is_present_on_most_frames_of_every_split(full_ocean):
    for name, videos in make_splits(full_ocean).items():
        present = in_band(videos.frames()).any(axis=(2, 3))
        assert present.mean() >= 0.6, f"split {name}: band on {present.mean():.0%} of frames"


def test_spatial_variability_within_a_frame(full_ocean):
    sst = full_ocean["sst"].values[:, ::5]
    spatial_std = np.nanstd(sst.reshape(*sst.shape[:2], -1), axis=2)
    assert 0.5 <= np.median(spatial_std) <= 2.0


def test_diurnal_cycle_is_warmest_at_21_and_coolest_at_15_utc(full_ocean):
    sst = full_ocean["sst"].values
    daily = np.nanmean(sst, axis=(2, 3)).reshape(sst.shape[0], -1, 4)  # (region, day, hour)
    cycle = (daily - daily.mean(axis=2, keepdims=True)).mean(axis=(0, 1))  # 03, 09, 15, 21 UTC
    assert np.argmax(cycle) == 3 and np.argmin(cycle) == 2
    assert 0.1 <= cycle.max() - cycle.min() <= 0.6


def test_spring_upwelling_keeps_the_coast_colder_than_offshore(full_ocean):
    sst, mask, times = (full_ocean[k].values for k in ("sst", "mask", "time"))
    months = times.astype("datetime64[M]").astype(int) % 12 + 1
    spring = sst[:, (months >= 3) & (months <= 6)].mean(axis=1)  # (region, y, x), NaN land
    contrasts = []
    for r in np.flatnonzero((~mask).any(axis=(1, 2))):
        km_to_land = ndimage.distance_transform_edt(mask[r]) * 3.3
        near, far = mask[r] & (km_to_land <= 15), km_to_land >= 0.7 * km_to_land.max()
        contrasts.append(spring[r][near].mean() - spring[r][far].mean())
    assert np.mean(contrasts) < -1.0 and max(contrasts) < 0


# ------------------------------------------------------------------ dynamics


def test_anomalies_persist_from_frame_to_frame(full_ocean):
    sst, mask = full_ocean["sst"].values[..., ::2, ::2], full_ocean["mask"].values[:, ::2, ::2]
    lag1 = []
    for r in range(sst.shape[0]):
        anom = anomalies(sst[r], mask[r])
        lag1.append(np.corrcoef(anom[:-1].ravel(), anom[1:].ravel())[0, 1])
    assert min(lag1) > 0.9


def test_persistence_error_grows_with_lead(full_ocean):
    sst, mask = full_ocean["sst"].values, full_ocean["mask"].values
    inits = np.arange(20, sst.shape[1] - 11, 37)
    lead1 = persistence_rmse(sst, mask, 1, inits)
    lead10 = persistence_rmse(sst, mask, 10, inits)
    assert lead10 >= 2 * lead1


def test_flow_is_divergence_free_and_eddy_fast(flow_ocean):
    u, v = flow_ocean["u"].values, flow_ocean["v"].values
    du_dx = np.gradient(u, axis=-1)[..., 1:-1, 1:-1]
    dv_dy = np.gradient(v, axis=-2)[..., 1:-1, 1:-1]
    speed = np.hypot(u, v)
    assert np.abs(du_dx + dv_dy).max() < 1e-4 * speed.max()
    assert 0.6 <= np.percentile(speed, 99) <= 3.0


def test_advecting_along_the_true_flow_beats_persistence(flow_ocean):
    ds = flow_ocean
    sst, mask = ds["sst"].values, ds["mask"].values
    inits = np.arange(10, sst.shape[1] - 11, 23)
    persist = persistence_rmse(sst, mask, 10, inits)
    moved = advection_rmse(sst, mask, ds["u"].values, ds["v"].values, 10, inits)
    assert moved <= 0.8 * persist
    one_step = advection_rmse(sst, mask, ds["u"].values, ds["v"].values, 1, inits)
    assert one_step < persistence_rmse(sst, mask, 1, inits)


# ------------------------------------------------------------------ determinism and cache


def test_generation_is_deterministic_per_seed():
    a = generate(seed=3, regions=2, n_frames=60, return_flow=True)
    b = generate(seed=3, regions=2, n_frames=60, return_flow=True)
    c = generate(seed=4, regions=2, n_frames=60)
    for name in ("sst", "u", "v"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    assert not np.allclose(a["sst"].values, c["sst"].values, equal_nan=True)
    np.testing.assert_array_equal(a["mask"].values, c["mask"].values)  # geography is fixed


def test_cache_is_written_once_and_read_back(full_ocean, monkeypatch, tmp_path):
    monkeypatch.setenv("OCEANLAB_CACHE", str(tmp_path))
    calls = []

    def counted_generate(seed=0, progress=False):
        calls.append(seed)
        return full_ocean  # what generate() gives for seed 0, without making it again

    monkeypatch.setattr(synthetic, "generate", counted_generate)
    first = load_synthetic()
    path = synthetic.cache_path(0)
    assert path.parent == tmp_path and path.exists()
    assert not [p for p in tmp_path.iterdir() if p != path]  # no temporary file left
    again = load_synthetic()
    assert calls == [0]
    assert first is full_ocean
    for name in ("sst", "mask", "lat", "lon", "time", "region"):
        np.testing.assert_array_equal(again[name].values, full_ocean[name].values)
    assert again["mask"].dtype == bool
    assert again["sst"].attrs["units"] == "degC"
