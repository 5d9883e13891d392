"""The Nino-3.4 index and plume on a tiny monthly Pacific whose box is built by hand."""

import json

import numpy as np
import pytest
import xarray as xr

from oceanlab.data.videos import Video
from oceanlab.distribution import fit_quantile_map
from oceanlab.forecast import Forecast
from oceanlab.models import baselines
from oceanlab.protocol import nino, plume
from oceanlab.viz import plume as plume_figures

LAT = np.array([-7.5, -5.0, -2.5, 0.0, 2.5, 5.0, 7.5])  # rows 1..5 inside 5S-5N
LON = np.arange(-175.0, -110.0, 5.0)  # columns 1..11 are -170..-120
LEADS, FIRST = 3, 2


def water() -> np.ndarray:
    mask = np.ones((LAT.size, LON.size), bool)
    mask[3, 5] = False  # land inside the box (0N, 150W)
    mask[0, :4] = False  # and outside it
    return mask


def pacific(n_months: int = 120, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Monthly times from 2000-01 (mid-month) and SST (time, y, x) degC: a seasonal cycle, an
    AR(1) anomaly stronger in the box's east, and noise; NaN on land."""
    rng = np.random.default_rng(seed)
    months = np.datetime64("2000-01", "M") + np.arange(n_months)
    times = months.astype("datetime64[ns]") + np.timedelta64(14, "D")
    anomaly = np.zeros(n_months)
    for t in range(1, n_months):
        anomaly[t] = 0.8 * anomaly[t - 1] + 0.4 * rng.normal()
    yy, xx = np.meshgrid(LAT, LON, indexing="ij")
    season = np.cos(2 * np.pi * (np.arange(n_months) % 12 - 4) / 12)[:, None, None]
    sst = (27 - 0.05 * np.abs(yy) + (1 + 0.02 * xx / 10) * season
           + anomaly[:, None, None] * (1 + (xx + 170) / 100)
           + 0.1 * rng.normal(size=(n_months, *yy.shape)))
    return times, np.where(water(), sst, np.nan).astype(np.float32)


def videos(times, sst, lo: int, hi: int, length: int = 12, stride: int = 6) -> list[Video]:
    lat, lon = np.meshgrid(LAT, LON, indexing="ij")
    return [Video(sst[s:s + length], times[s:s + length], water(), lat, lon, "pacific", s)
            for s in range(lo, hi - length + 1, stride)]


@pytest.fixture(scope="module")
def ocean():
    times, sst = pacific()
    splits = {"A": videos(times, sst, 0, 48), "B": videos(times, sst, 48, 72),
              "val": videos(times, sst, 72, 96), "test": videos(times, sst, 96, 120)}
    return times, sst, splits


def hand_box_mean(frame: np.ndarray) -> float:
    """The cos(lat)-weighted mean of the water cells with 5S <= lat <= 5N, 170W <= lon <= 120W,
    written out cell by cell."""
    total = weight = 0.0
    for i, lat in enumerate(LAT):
        for j, lon in enumerate(LON):
            if -5 <= lat <= 5 and -170 <= lon <= -120 and water()[i, j]:
                total += np.cos(np.radians(lat)) * float(frame[i, j])
                weight += np.cos(np.radians(lat))
    return total / weight


def hand_climatology(times, sst) -> np.ndarray:
    """Each calendar month's mean box average over the training frames (months 0..71)."""
    means = np.array([hand_box_mean(f) for f in sst[:72]])
    return np.array([means[m::12].mean() for m in range(12)])


def test_box_weights_and_the_index_are_the_hand_average(ocean):
    times, sst, _ = ocean
    lat, lon = np.meshgrid(LAT, LON + 360, indexing="ij")  # 0..360 longitudes wrap
    weights = nino.box_weights(lat, lon, water())
    assert (weights > 0).sum() == 5 * 11 - 1 and weights.sum() == pytest.approx(1.0)
    index = nino.box_mean(sst[:5], weights)
    np.testing.assert_allclose(index, [hand_box_mean(f) for f in sst[:5]], rtol=1e-12)
    clim = nino.monthly_climatology(nino.box_mean(sst[:72], weights), times[:72])
    np.testing.assert_allclose(clim, hand_climatology(times, sst), rtol=1e-12)


def test_data_that_miss_the_box_are_refused_in_one_line():
    lat, lon = np.meshgrid(33 + 0.03 * np.arange(20), -118 + 0.03 * np.arange(20),
                           indexing="ij")
    with pytest.raises(ValueError, match=r"do not cover the Nino-3\.4 box \(5S-5N, 170W-120W\): "
                                         r"the grid spans 33N-33\.57N, 118W-117\.43W$"):
        nino.box_weights(lat, lon, np.ones((20, 20), bool))
    lat, lon = np.meshgrid(LAT, LON, indexing="ij")
    with pytest.raises(ValueError, match="holds no water"):
        nino.box_weights(lat, lon, np.abs(lat) > 6)
    with pytest.raises(ValueError, match="lack calendar months"):
        nino.monthly_climatology(np.ones(6), np.datetime64("2000-01", "M") + np.arange(6))


class Members:
    """Persistence of the field with members 0.3 degC either side, std 0.5."""

    name = "members"

    def forecast(self, video, inits, leads=LEADS):
        mean = np.repeat(video.frames[inits][:, None], leads, axis=1)
        shift = np.array([-0.3, 0.3], np.float32)[None, :, None, None, None]
        return Forecast(mean, np.full_like(mean, 0.5), inits, self.name,
                        samples=mean[:, None] + shift)


def test_the_plume_is_the_hand_index_of_truth_and_forecasts(ocean):
    times, sst, splits = ocean
    damped_fit = baselines.fit_damped_persistence(
        baselines.fit_climatology(splits["A"] + splits["B"]), splits["A"] + splits["B"])
    ds = plume.nino34_plume({"members": Members(), "damped-persistence": damped_fit}, splits,
                            LEADS, FIRST)
    assert list(ds["model"].values) == ["index-persistence", "members", "damped-persistence"]
    clim = hand_climatology(times, sst)
    # every init of the test months, once (videos overlap), from FIRST into the first video
    first_init = 96 + FIRST
    expected_inits = times[first_init:120 - LEADS]
    np.testing.assert_array_equal(ds["init"].values, expected_inits)
    for i in (0, 7, len(expected_inits) - 1):
        t = first_init + i
        for k in range(1, LEADS + 1):
            month = (t + k) % 12
            obs = hand_box_mean(sst[t + k]) - clim[month]
            assert ds["observed"].values[i, k - 1] == pytest.approx(obs, abs=1e-9)
            persisted = hand_box_mean(sst[t]) - clim[month]  # the field persisted
            assert ds["mean"].sel(model="members").values[i, k - 1] == pytest.approx(
                persisted, abs=1e-5)
            held = hand_box_mean(sst[t]) - clim[t % 12]  # the anomaly persisted
            assert ds["mean"].sel(model="index-persistence").values[i, k - 1] == pytest.approx(
                held, abs=1e-9)
            np.testing.assert_allclose(ds["members"].sel(model="members").values[i, :, k - 1],
                                       [persisted - 0.3, persisted + 0.3], atol=1e-5)
    assert np.isnan(ds["members"].sel(model="damped-persistence")).all()
    damped = ds.sel(model="damped-persistence")  # fitted without a spread: raw-error band
    assert (damped["low"] < damped["mean"]).all() and (damped["mean"] < damped["high"]).all()
    np.testing.assert_allclose(ds["index"].values,
                               [hand_box_mean(f) - clim[m % 12] for m, f in
                                zip(range(96, 120), sst[96:], strict=True)], atol=1e-9)


def test_the_band_is_calibrated_per_lead_on_validation_and_scored(ocean):
    _, _, splits = ocean
    ds = plume.nino34_plume({}, splits, LEADS, FIRST)
    persistence = ds.sel(model="index-persistence")
    val = plume.nino34_plume({}, {**splits, "test": splits["val"]}, LEADS, FIRST)
    errors = (val["observed"] - val["mean"].sel(model="index-persistence")).values
    # the validation inits 74..92, each once, give the conformal 68% band of the raw errors
    assert errors.shape == (19, LEADS)
    expected = fit_quantile_map(errors.T, np.zeros(19))
    assert expected.band_level == 0.68 and ds.attrs["band_level"] == 0.68
    for k in range(LEADS):
        lo, hi = expected.band(k)
        np.testing.assert_allclose(persistence["low"].values[:, k],
                                   persistence["mean"].values[:, k] + lo, atol=1e-9)
        np.testing.assert_allclose(persistence["high"].values[:, k],
                                   persistence["mean"].values[:, k] + hi, atol=1e-9)
    error = persistence["mean"] - ds["observed"]
    np.testing.assert_allclose(persistence["rmse"], np.sqrt((error ** 2).mean("init")))
    inside = (persistence["low"] <= ds["observed"]) & (ds["observed"] <= persistence["high"])
    np.testing.assert_allclose(persistence["coverage"], inside.mean("init"))
    for k in range(LEADS):
        assert persistence["acc"].values[k] == pytest.approx(
            np.corrcoef(persistence["mean"].values[:, k], ds["observed"].values[:, k])[0, 1])


def test_the_plume_writes_netcdf_and_csv(ocean, tmp_path):
    _, _, splits = ocean
    ds = plume.nino34_plume({"members": Members()}, splits, LEADS, FIRST)
    ds.to_netcdf(tmp_path / "plume.nc", engine="h5netcdf")
    back = xr.open_dataset(tmp_path / "plume.nc", engine="h5netcdf")
    xr.testing.assert_allclose(back.load(), ds)
    table = plume.plume_table(ds)
    assert len(table) == ds.sizes["model"] * ds.sizes["init"] * LEADS
    assert list(table.columns[:8]) == ["model", "init_time", "lead", "target_time", "observed",
                                       "mean", "low", "high"]
    row = table[(table.model == "members") & (table.lead == 2)].iloc[3]
    assert row["member_1"] == pytest.approx(ds["members"].sel(model="members").values[3, 0, 1])
    assert row["observed"] == pytest.approx(ds["observed"].values[3, 1])
    (tmp_path / "plume.csv").write_text(table.to_csv(index=False))
    scores = plume.plume_scores(ds)
    assert set(scores.columns) == {"model", "lead", "rmse", "acc", "coverage"}
    assert len(scores) == ds.sizes["model"] * LEADS


def test_the_plume_figure_draws_one_init_against_the_observed_index(ocean):
    _, _, splits = ocean
    ds = plume.nino34_plume({"members": Members()}, splits, LEADS, FIRST)
    fig = plume_figures.plume(ds, np.datetime64("2008-07-15"))
    assert plume_figures.init_position(ds, np.datetime64("2008-07")) == 4
    assert fig.layout.title.text == "Nino-3.4 plume from 2008-07"
    one = ds.sel(init=np.datetime64("2008-07-15", "ns"))
    by_name = {}
    for trace in fig.data:
        by_name.setdefault(trace.name, []).append(trace)
    np.testing.assert_allclose(by_name["observed"][0].y, ds["index"].values)
    mean = by_name["members"][0]
    np.testing.assert_allclose(mean.y, [float(one["at_init"]), *one["mean"].sel(
        model="members").values])
    members = by_name["members members"]
    assert len(members) == 2 and [t.showlegend for t in members] == [True, False]
    np.testing.assert_allclose(members[1].y[1:], one["members"].sel(model="members").values[1])
    band = by_name["index-persistence 68% band"][0]
    persistence = one.sel(model="index-persistence")
    np.testing.assert_allclose(band.y, [*persistence["high"].values,
                                        *persistence["low"].values[::-1]])
    assert "index-persistence members" not in by_name  # no members, none drawn
    assert len(plume_figures.plume(ds, 0, ["members"]).data) == 1 + 1 + 2 + 1
    with pytest.raises(ValueError, match="no init at 2030-01-01; its inits run 2008-03..2009-09"):
        plume_figures.plume(ds, np.datetime64("2030-01-01"))
    with pytest.raises(ValueError, match="no models"):
        plume_figures.plume(ds, 0, ["ensemble"])


def test_the_plume_skill_figure_shows_each_metric_per_lead(ocean):
    _, _, splits = ocean
    ds = plume.nino34_plume({"members": Members()}, splits, LEADS, FIRST)
    fig = plume_figures.plume_skill(ds)
    assert [a.text for a in fig.layout.annotations] == ["RMSE (°C)", "anomaly correlation",
                                                         "68% band coverage"]
    assert len(fig.data) == 3 * ds.sizes["model"]
    for trace, (metric, model) in zip(fig.data, [(m, n) for m in ("rmse", "acc", "coverage")
                                                 for n in ds["model"].values], strict=True):
        np.testing.assert_allclose(trace.y, ds[metric].sel(model=model).values)
    # the leads in the index's months, as on the other pages' lead axes
    assert [fig.layout[f"xaxis{i}"].title.text for i in ("", 2, 3)] == ["lead (months)"] * 3


def test_the_plume_stores_as_plain_rounded_json(ocean):
    _, _, splits = ocean
    ds = plume.nino34_plume({"members": Members()}, splits, LEADS, FIRST)
    stored = json.loads(json.dumps(plume.plume_to_json(ds), allow_nan=False))
    assert {k: stored[k] for k in ("index", "box", "inits", "first_init", "last_init",
                                   "test_years", "leads", "band_level")} == {
        "index": "Nino-3.4", "box": "5S-5N, 170W-120W", "inits": 19, "first_init": "2008-03",
        "last_init": "2009-09", "test_years": [2008, 2009], "leads": LEADS, "band_level": 0.68}
    assert list(stored["models"]) == ["index-persistence", "members"]
    for model, scores in stored["models"].items():
        for key, digits in plume.SCORE_DIGITS.items():
            np.testing.assert_allclose(scores[key], ds[key].sel(model=model).values,
                                       atol=0.5 * 10.0 ** -digits)
            assert scores[key] == [round(v, digits) for v in scores[key]]
