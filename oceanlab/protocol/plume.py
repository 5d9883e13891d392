"""The Nino-3.4 plume: each model's forecast of the index from every init of the test videos,
its members, a band calibrated for the index, and skill per lead against the observed index.

For each model and init, the forecast fields (mean, members, std) are averaged over the box
(``oceanlab.protocol.nino``) and the index's monthly climatology (from the training splits'
frames) is subtracted at each target month. The band of an area mean needs its own
calibration (the cells' errors are correlated, so the box mean of the std is a scale, not the
index's spread): per lead, the standardised errors ``(observed - mean) / scale`` of the index
on the validation videos, ``scale`` the box mean of the forecast's std, give a split-conformal
quantile map (``oceanlab.distribution.fit_quantile_map``) whose central 68% interval is
applied to the test forecasts; a model whose std is not positive everywhere gets scale 1 (the
band of its raw errors). Each init is one sample of the index, not thousands of correlated
cells, so the band carries no margin beyond the conformal finite-sample correction.
``index-persistence``, the observed index anomaly at the init held for every lead (scale 1),
is the climate yardstick beside the bundle's models. Inits shared by overlapping videos are
forecast once.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
import pandas as pd
import xarray as xr

from oceanlab.constants import FIRST_INIT
from oceanlab.data.videos import Video
from oceanlab.distribution import BAND_TARGET, QuantileMap, fit_quantile_map
from oceanlab.forecast import Forecaster, valid_inits
from oceanlab.models.baselines import calendar_months
from oceanlab.protocol.nino import NINO34, Box, box_mean, box_weights, monthly_climatology

INDEX_PERSISTENCE = "index-persistence"
MIN_ACC_SPREAD = 1e-6  # degC: a forecast index steadier than this has no anomaly correlation
PLUME_MODELS = ("ensemble", "persistence", "damped-persistence")  # shown by default, beside
# index persistence; a bundle trained on data that cover the Nino-3.4 box:
COVERING_BUNDLE = "python -m oceanlab train --data hadisst --out runs/hadisst"
SCORE_DIGITS = {"rmse": 4, "acc": 3, "coverage": 3}  # decimals of the stored scores


def _region_videos(videos: Iterable[Video], region: str) -> list[Video]:
    return [v for v in videos if v.region == region]


def covering_region(videos: Sequence[Video], box: Box = NINO34) -> tuple[str, np.ndarray]:
    """The first region among ``videos`` whose grid covers ``box``, and its weights (y, x);
    the ValueError of ``box_weights`` (for the first video) when none does."""
    problems = []
    for video in videos:
        try:
            return video.region, box_weights(video.lat, video.lon, video.mask, box)
        except ValueError as err:
            problems.append(str(err))
    if not problems:
        raise ValueError("no test videos to forecast the index from")
    raise ValueError(problems[0])


def covering_ocean_region(ocean: xr.Dataset, box: Box = NINO34,
                          subject: str = "the data") -> str:
    """The first region of an ocean Dataset (``lat``, ``lon``, ``mask`` over region, y, x)
    whose grid covers ``box``; else a one-line ValueError saying that ``subject`` do not and
    which data would (a bundle trained on HadISST, ``COVERING_BUNDLE``). Reads the grid
    only, no frames."""
    problems = []
    for region in ocean["region"].values:
        one = ocean.sel(region=region)
        try:
            box_weights(one["lat"].values, one["lon"].values, one["mask"].values, box, subject)
        except ValueError as err:
            problems.append(str(err))
        else:
            return str(region)
    regions = ocean.sizes["region"]
    where = f" (its first region; none of its {regions} regions does)" if regions > 1 else ""
    raise ValueError(f"{problems[0]}{where}; a bundle trained on HadISST covers it: "
                     f"{COVERING_BUNDLE}")


def strongest_init(ds: xr.Dataset) -> int:
    """The position along ``init`` of a plume's init with the largest observed index
    anomaly at the init (in size): the plume most worth a first look."""
    return int(np.nanargmax(np.abs(ds["at_init"].values)))


def _new_inits(video: Video, leads: int, first: int, seen: set[int]) -> np.ndarray:
    """The video's valid inits whose frame in the region's series is not in ``seen`` (which
    they join)."""
    inits = np.array([t for t in valid_inits(video.n_frames, leads, first)
                      if video.start + t not in seen], dtype=np.int64)
    seen.update(int(video.start + t) for t in inits)
    return inits


def observed_index(videos: Iterable[Video], weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box mean of every frame of ``videos`` (one region), each frame once, in time order:
    (times (time,), box means (time,) degC)."""
    frames: dict[int, tuple[np.datetime64, float]] = {}
    for video in videos:
        means = box_mean(video.frames, weights)
        for i in range(video.n_frames):
            frames.setdefault(video.start + i, (video.times[i], means[i]))
    order = sorted(frames)
    return (np.array([frames[k][0] for k in order], dtype="datetime64[ns]"),
            np.array([frames[k][1] for k in order], dtype=np.float64))


def _index_forecasts(forecaster: Forecaster | None, videos: Sequence[Video],
                     weights: np.ndarray, climatology: np.ndarray, leads: int,
                     first: int) -> dict[str, np.ndarray]:
    """Index anomalies of ``forecaster`` (None: index persistence) on ``videos`` at every new
    init: ``mean``, ``scale``, ``observed`` (init, lead), ``members`` (init, member, lead) or
    absent, ``init_time`` (init,), ``target_time`` (init, lead) and ``at_init`` (init,) the
    observed anomaly at the init."""
    parts: dict[str, list[np.ndarray]] = {}
    seen: set[int] = set()
    ahead = np.arange(1, leads + 1)
    for video in videos:
        inits = _new_inits(video, leads, first, seen)
        if inits.size == 0:
            continue
        targets = video.times[inits[:, None] + ahead[None, :]]
        normal = climatology[calendar_months(targets)]  # (init, lead)
        truth = box_mean(video.frames[inits[:, None] + ahead[None, :]], weights) - normal
        at_init = box_mean(video.frames[inits], weights) - climatology[
            calendar_months(video.times[inits])]
        part = {"observed": truth, "at_init": at_init, "init_time": video.times[inits],
                "target_time": targets}
        if forecaster is None:
            part["mean"] = np.repeat(at_init[:, None], leads, axis=1)
            part["scale"] = np.ones((inits.size, leads))
        else:
            fc = forecaster.forecast(video, inits, leads)
            part["mean"] = box_mean(fc.mean, weights) - normal
            part["scale"] = box_mean(fc.std, weights)
            if fc.samples is not None:
                part["members"] = box_mean(fc.samples, weights) - normal[:, None]
        for key, value in part.items():
            parts.setdefault(key, []).append(value)
    if not parts:
        raise ValueError(f"no video holds an init from frame {first} with {leads} leads")
    return {key: np.concatenate(value) for key, value in parts.items()}


def index_errors(calibration: dict[str, np.ndarray]) -> QuantileMap:
    """The split-conformal quantile map of the index's standardised validation errors
    ``(observed - mean) / scale`` per lead, band 68% (no margin)."""
    u = ((calibration["observed"] - calibration["mean"]) / calibration["scale"]).T
    return fit_quantile_map(u, np.zeros(u.shape[1]), target=BAND_TARGET)


def _acc(mean: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Anomaly correlation per lead over inits (centred Pearson) of (init, lead) arrays; NaN
    for a lead with fewer than 3 inits or a forecast steadier than ``MIN_ACC_SPREAD``."""
    out = np.full(mean.shape[1], np.nan)
    for k in range(mean.shape[1]):
        ok = np.isfinite(mean[:, k]) & np.isfinite(observed[:, k])
        a, b = mean[ok, k], observed[ok, k]
        if a.size >= 3 and a.std() > MIN_ACC_SPREAD and b.std() > 0:
            out[k] = np.corrcoef(a, b)[0, 1]
    return out


def nino34_plume(forecasters: Mapping[str, Forecaster], splits: Mapping[str, Sequence[Video]],
                 leads: int, first: int = FIRST_INIT,
                 training: tuple[str, ...] = ("A", "B"), box: Box = NINO34) -> xr.Dataset:
    """The plume of ``box``'s index on the test split, with ``index-persistence`` first.

    splits: videos by split name (``training``, ``"val"``, ``"test"``); the region whose grid
    covers the box is used, the others ignored. Returns a Dataset over ``model``, ``init``
    (the init times), ``lead`` (1..leads) and ``member``: ``observed``, ``mean``, ``low``,
    ``high`` (the calibrated 68% band) (model, init, lead), ``members`` (model, init, member,
    lead; NaN for models without members), ``at_init`` (init,), ``index`` (time,) the observed
    index over the test frames, ``climatology`` (month,) degC, and per lead ``rmse``, ``acc``
    and ``coverage`` (model, lead); index values are anomalies in degC.
    """
    region, weights = covering_region(list(splits["test"]), box)
    test = _region_videos(splits["test"], region)
    val = _region_videos(splits["val"], region)
    train = [v for name in training for v in _region_videos(splits[name], region)]
    if not val:
        raise ValueError(f"the validation split has no video of region {region!r} to "
                         f"calibrate the index's band on")
    train_times, train_means = observed_index(train, weights)
    climatology = monthly_climatology(train_means, train_times)
    models: dict[str, Forecaster | None] = {INDEX_PERSISTENCE: None, **forecasters}
    runs = {}
    for name, forecaster in models.items():
        fitted = _index_forecasts(forecaster, val, weights, climatology, leads, first)
        tested = _index_forecasts(forecaster, test, weights, climatology, leads, first)
        if not all((np.isfinite(r["scale"]) & (r["scale"] > 0)).all() for r in (fitted, tested)):
            for run in (fitted, tested):  # no usable std: a band from the raw errors
                run["scale"] = np.ones_like(run["scale"])
        errors = index_errors(fitted)
        edges = np.array([errors.band(k) for k in range(leads)])  # (lead, 2)
        tested["low"] = tested["mean"] + tested["scale"] * edges[:, 0]
        tested["high"] = tested["mean"] + tested["scale"] * edges[:, 1]
        runs[name] = tested
    return _dataset(runs, test, weights, climatology, region, box, leads, first)


def _dataset(runs: dict[str, dict], test: list[Video], weights: np.ndarray,
             climatology: np.ndarray, region: str, box: Box, leads: int,
             first: int) -> xr.Dataset:
    names = list(runs)
    base = runs[names[0]]
    n_members = max((r["members"].shape[1] for r in runs.values() if "members" in r), default=0)
    members = np.full((len(names), base["mean"].shape[0], n_members, leads), np.nan)
    for m, run in enumerate(runs.values()):
        if "members" in run:
            members[m, :, :run["members"].shape[1]] = run["members"]
    stack = {key: np.stack([r[key] for r in runs.values()]) for key in ("mean", "low", "high")}
    observed = base["observed"]
    inside = (stack["low"] <= observed) & (observed <= stack["high"])
    times, means = observed_index(test, weights)
    anomaly = means - climatology[calendar_months(times)]
    deg = {"units": "degC"}
    three = ("model", "init", "lead")
    ds = xr.Dataset(
        {"observed": (("init", "lead"), observed, {**deg, "long_name": "observed index at the "
                                                   "target month"}),
         "mean": (three, stack["mean"], {**deg, "long_name": "forecast index (the model's mean)"}),
         "low": (three, stack["low"], {**deg, "long_name": "low edge of the calibrated 68% band"}),
         "high": (three, stack["high"], {**deg, "long_name": "high edge of the calibrated 68% "
                                         "band"}),
         "members": (("model", "init", "member", "lead"), members,
                     {**deg, "long_name": "each member's forecast index"}),
         "at_init": (("init",), base["at_init"], {**deg, "long_name": "observed index at the "
                                                  "init"}),
         "index": (("time",), anomaly, {**deg, "long_name": f"observed {box.name} index"}),
         "climatology": (("month",), climatology, {**deg, "long_name": "the box mean's monthly "
                                                   "climatology (training splits)"}),
         "rmse": (("model", "lead"), np.sqrt(np.nanmean((stack["mean"] - observed) ** 2, 1)),
                  {**deg, "long_name": "RMSE of the forecast index"}),
         "acc": (("model", "lead"), np.stack([_acc(m, observed) for m in stack["mean"]]),
                 {"units": "1", "long_name": "anomaly correlation over inits"}),
         "coverage": (("model", "lead"), inside.mean(axis=1),
                      {"units": "1", "long_name": "fraction of observed values inside the "
                       "band"})},
        coords={"model": names, "init": base["init_time"], "lead": np.arange(1, leads + 1),
                "member": np.arange(1, n_members + 1), "time": times, "month": np.arange(1, 13),
                "target_time": (("init", "lead"), base["target_time"])},
        attrs={"index": box.name, "box": box.bounds(), "box_lat": list(box.lat),
               "box_lon": list(box.lon), "region": region, "cells": int((weights > 0).sum()),
               "first_init": first, "test_videos": len(test), "band_level": BAND_TARGET,
               "band": "per lead, the central 68% of the index's standardised validation "
                       "errors (observed - mean) / box mean of std, split-conformal"})
    return ds.sortby("init")


def plume_table(ds: xr.Dataset) -> pd.DataFrame:
    """The plume as a long table: one row per (model, init, lead) with the init and target
    times, the observed and forecast index, the band and one column per member (degC)."""
    table = ds[["observed", "mean", "low", "high"]].to_dataframe(
        dim_order=["model", "init", "lead"]).reset_index()
    if ds.sizes["member"]:
        wide = ds["members"].to_dataframe().reset_index().pivot_table(
            index=["model", "init", "lead"], columns="member", values="members", dropna=False)
        wide.columns = [f"member_{m}" for m in wide.columns]
        table = table.merge(wide.reset_index(), on=["model", "init", "lead"], how="left")
    table = table.rename(columns={"init": "init_time"})
    first = ["model", "init_time", "lead", "target_time", "observed", "mean", "low", "high"]
    return table[first + [c for c in table.columns if c not in first]]


def plume_scores(ds: xr.Dataset) -> pd.DataFrame:
    """RMSE (degC), anomaly correlation and band coverage per (model, lead)."""
    return ds[["rmse", "acc", "coverage"]].to_dataframe().reset_index()


def plume_to_json(ds: xr.Dataset) -> dict:
    """The plume's skill as plain JSON: the index, box, region and cells, the number of test
    inits (first and last init month), the test years, the leads, the band level and per
    model compared (index persistence first) ``rmse`` (degC, 4 decimals), ``acc`` and
    ``coverage`` (3 decimals) per lead; NaN becomes null."""
    months = ds["init"].values.astype("datetime64[M]")
    years = np.unique(ds["time"].values.astype("datetime64[Y]").astype(int) + 1970)
    return {"index": ds.attrs["index"], "box": ds.attrs["box"], "region": ds.attrs["region"],
            "cells": ds.attrs["cells"], "inits": int(months.size), "first_init": str(months[0]),
            "last_init": str(months[-1]), "test_years": [int(y) for y in years],
            "leads": ds.sizes["lead"], "band_level": ds.attrs["band_level"],
            "models": {str(m): {key: _rounded(ds[key].sel(model=m).values, digits)
                                for key, digits in SCORE_DIGITS.items()}
                       for m in ds["model"].values}}


def _rounded(values: np.ndarray, digits: int) -> list[float | None]:
    return [round(float(v), digits) if np.isfinite(v) else None for v in values]


def describe_plume(ds: xr.Dataset) -> str:
    """One line on what a plume holds: the box, its cells, the test inits and the band."""
    months = ds["init"].values.astype("datetime64[M]")
    return (f"{ds.attrs['index']} index ({ds.attrs['box']}): the cos(lat)-weighted mean of "
            f"{ds.attrs['cells']} water cells of region {ds.attrs['region']} minus its "
            f"monthly climatology of the training years; {months.size} test inits "
            f"{months[0]}..{months[-1]}, leads 1-{ds.sizes['lead']}; the "
            f"{ds.attrs['band_level']:.0%} band calibrated per lead on the validation videos.")
