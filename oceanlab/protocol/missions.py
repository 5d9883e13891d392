"""The glider mission benchmark (paper sec. VI-C): every (model, planner) on seeded missions per
video against perfect knowledge, in this process or as units of work, and its summaries and files.

Each (video, run) has one start and seed shared by every model and planner (a paired
comparison); each model's forecast of a video is computed once for every run and planner. The
missions themselves are ``oceanlab.planning.mission``'s.

Two perfect-knowledge yardsticks: the paper's, the same planner replanning ``depth`` (10) steps
ahead on the true frames at every step (for the forecast-blind planners the exhaustive
planner's), and the whole mission planned on the truth (``planning.whole_mission``, seeded with
every perfect-knowledge path of the run, so it never scores below them), which a forecast
glider cannot outscore by seeing further.

``run_benchmark`` takes forecasts already made; ``run_benchmark_units`` runs the same benchmark
as units of work (``oceanlab.executor``: in this process, on local worker processes or on a
dask cluster), each loading its video and forecaster from plain values (``Inputs``), with
equal results.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from oceanlab import atomic
from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN, END_FRAME, FIRST_INIT
from oceanlab.data.videos import Video, VideoSet
from oceanlab.executor import Unit, run_units
from oceanlab.forecast import Forecast
from oceanlab.planning.exhaustive import ExhaustivePlanner
from oceanlab.planning.mcts import MCTSPlanner
from oceanlab.planning.mission import make_planner, perfect_forecast, run_mission
from oceanlab.planning.reward import band_share, check_band, data_band
from oceanlab.planning.whole_mission import WholeMissionPlanner, mission_hits
from oceanlab.planning.world import DEFAULT_DEPTH, Planner, random_water_start
from oceanlab.protocol.inputs import Inputs

WHOLE_MISSION = WholeMissionPlanner()  # the strong yardstick (its seed: each run's)


def run_benchmark(videos: Sequence[Video], forecasts: dict[str, Sequence[Forecast]],
                  planners: Sequence[str | Planner] = ("mcts",), runs: int = 5, seed: int = 0,
                  tmin: float = DEFAULT_TMIN, tmax: float = DEFAULT_TMAX,
                  first: int = FIRST_INIT, end: int = END_FRAME, simulations: int | None = None,
                  progress: Callable[[int, int], None] | None = None,
                  u_from: str = "forecast") -> xr.Dataset:
    """Score every (model, planner) on ``runs`` missions per video, against perfect knowledge.

    forecasts: model -> one Forecast per video (inits ``first..end - 1``), computed once and
    shared by every run and planner; the videos are gone through in order, so a lazy sequence
    that holds only the latest video's forecast works. Each (video, run) has one start and
    seed shared by every model and planner (paired comparison). Perfect knowledge is the same
    planner on the true frames; for the forecast-blind planners (lawnmower, random) it is the
    exhaustive planner on the true frames, which is also reported for all as
    ``perfect_exhaustive`` and the ``*_exh`` summaries; the whole mission planned on the truth
    (``WHOLE_MISSION``) is ``perfect_whole`` and the ``*_whole`` summaries.
    progress(done, total) is called after each mission. u_from: the planners' band probability
    from each forecast's own cdf ("forecast") or under N(mean, std) ("normal").

    Returns a Dataset with per-run ``score``/``ratio`` (model, planner, video, run),
    ``perfect`` (planner, video, run), ``perfect_exhaustive`` and ``perfect_whole`` (video,
    run) and summaries over
    (model, planner): ``ratio_mean``, ``ratio_sem`` (over videos, each the mean over its runs),
    ``ratio_max5`` (max over runs per video, then mean), ``pooled_ratio`` (total score / total
    perfect) with ``pooled_ratio_sem`` (``pooled_sem``), ``n_zero_perfect`` (missions with
    perfect score 0, left out of the per-mission ratios).
    """
    check_band(tmin, tmax)
    models = list(forecasts)
    if not models:
        raise ValueError("no forecasts given")
    for model, per_video in forecasts.items():
        if len(per_video) != len(videos):
            raise ValueError(
                f"model {model!r} has {len(per_video)} forecasts for {len(videos)} videos")
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    chosen = [make_planner(p, simulations) if isinstance(p, str) else p for p in planners]
    names = [p.name for p in chosen]
    exhaustive = ExhaustivePlanner(depth=max(p.depth for p in chosen))
    n_v, n_m, n_p = len(videos), len(models), len(chosen)
    score = np.zeros((n_m, n_p, n_v, runs), dtype=np.int64)
    perfect = np.zeros((n_p, n_v, runs), dtype=np.int64)
    perfect_exh = np.zeros((n_v, runs), dtype=np.int64)
    perfect_whole = np.zeros((n_v, runs), dtype=np.int64)
    starts = np.zeros((n_v, runs, 2), dtype=np.int64)
    blind = sum(not p.uses_forecast for p in chosen)
    per_run = 2 + sum(p.uses_forecast for p in chosen) * (1 + n_m) + blind
    total, done = n_v * runs * per_run, 0

    def tick():
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total)

    for v, video in enumerate(videos):
        truth = perfect_forecast(video, np.arange(first, end), exhaustive.depth)
        for r in range(runs):
            common = _run_options(video, seed, v, r, tmin, tmax, first, end)
            starts[v, r] = common["start"]
            steered = {**common, "u_from": u_from}
            truths = [run_mission(video, truth, exhaustive, **common)]
            perfect_exh[v, r] = truths[0].total_score
            tick()
            for p, planner in enumerate(chosen):
                if planner.uses_forecast:
                    truths.append(run_mission(video, truth, planner, **common))
                    perfect[p, v, r] = truths[-1].total_score
                    tick()
                    for m, model in enumerate(models):
                        record = run_mission(video, forecasts[model][v], planner, **steered)
                        score[m, p, v, r] = record.total_score
                        tick()
                else:
                    perfect[p, v, r] = perfect_exh[v, r]
                    score[:, p, v, r] = run_mission(video, forecasts[models[0]][v], planner,
                                                    **common).total_score
                    tick()
            perfect_whole[v, r] = whole_mission_score(video, truths, common)
            tick()
    return _benchmark_dataset(score, perfect, perfect_exh, perfect_whole, starts, models, names,
                              [v.region for v in videos], [v.start for v in videos],
                              {"tmin": tmin, "tmax": tmax, "first": first, "end": end,
                               "runs": runs, "seed": seed, "depth": exhaustive.depth,
                               "simulations": simulations or MCTSPlanner().simulations,
                               "u_from": u_from, **whole_settings()})


def whole_mission_score(video: Video, truths: Sequence, common: dict,
                        whole: WholeMissionPlanner = WHOLE_MISSION) -> int:
    """The score of the whole mission planned on the truth (``whole`` with the run's seed)
    from the run's start, improving the perfect-knowledge records ``truths`` as well.
    common: the run's ``run_mission`` options (start, seed, band, first, end)."""
    hits = mission_hits(video.frames, video.mask, common["tmin"], common["tmax"],
                        common["first"], common["end"])
    planner = dataclasses.replace(whole, seed=common["seed"])
    return planner.plan(hits, video.mask, common["start"],
                        seeds=[record.positions for record in truths]).total_score


def whole_settings() -> dict:
    """The strong yardstick's settings, as the benchmark's attrs (``whole_width``, ...)."""
    return {f"whole_{key}": value for key, value in dataclasses.asdict(WHOLE_MISSION).items()
            if key != "seed"}


# The mission window and band a benchmark on a bundle's videos defaults to.

def default_horizon(leads: int) -> int:
    """The planning depth a mission defaults to: the forecast's ``leads``, at most the paper's
    10 steps (``DEFAULT_DEPTH``)."""
    return min(DEFAULT_DEPTH, leads)


def mission_window(length: int, first: int, horizon: int, leads: int,
                   end: int | None = None) -> int:
    """The last frame of missions from frame ``first`` on videos of ``length`` frames, planned
    ``horizon`` steps ahead on forecasts of ``leads`` leads: ``end``, or the paper's 180
    shortened to what the videos allow (``end + horizon`` frames). ValueError naming a remedy
    that works, or saying how many frames the videos lack."""
    longest = length - first - 1  # the deepest horizon that leaves one step
    if longest < 1:
        raise ValueError(f"videos of {length} frames are too short for a mission from frame "
                         f"{first}: one step planned one lead ahead needs {first + 2} frames, "
                         f"{first + 2 - length} more than they have")
    deepest = min(longest, leads)
    if not 1 <= horizon <= deepest:
        raise ValueError(f"a {horizon}-step horizon does not fit missions from frame {first} on "
                         f"videos of {length} frames with forecasts of {leads} leads: choose "
                         f"--horizon in 1..{deepest}")
    last = length - horizon
    if end is None:
        return min(END_FRAME, last)
    if not first < end <= last:
        raise ValueError(f"a mission from frame {first} to {end} with a {horizon}-step horizon "
                         f"does not fit videos of {length} frames: choose --end in "
                         f"{first + 1}..{last}")
    return end


def split_band(videos: VideoSet, first: int) -> tuple[float, float, bool]:
    """The band missions and the band event's Brier score use on ``videos`` when none is
    given: (tmin, tmax, from_data). The default 17.0-17.5 C when some frame from ``first``
    reaches it, else ``reward.data_band`` of all their water from ``first``."""
    water = []
    for index in range(len(videos)):
        video = videos[index]
        frames = video.frames[first:][:, video.mask]
        if band_share(frames, DEFAULT_TMIN, DEFAULT_TMAX) > 0:
            return DEFAULT_TMIN, DEFAULT_TMAX, False
        water.append(frames.ravel())
    return (*data_band(np.concatenate(water)), True)


# The benchmark as units of work (oceanlab.executor): one per (video, model) and one per video
# for perfect knowledge, each loading its video and forecaster from plain values (``Inputs``).

def mission_model_unit(inputs: Inputs, model: str, index: int, position: int,
                       planners: tuple[str, ...], runs: int, seed: int, tmin: float, tmax: float,
                       first: int, end: int, simulations: int | None,
                       depth: int = DEFAULT_DEPTH, u_from: str = "forecast") -> dict:
    """Every run of every forecast-using planner on video ``index`` of the split, planned on
    ``model``'s forecast (computed once, inits ``first..end - 1``, the data spec's leads).
    ``position``: the video's place in the benchmark, which seeds its runs as in
    ``run_benchmark``; u_from: as there.

    Returns ``{"score": (forecast-using planner, run) int64}``.
    """
    video = inputs.videos()[index]
    chosen = [make_planner(name, simulations, depth=depth) for name in planners]
    steering = [planner for planner in chosen if planner.uses_forecast]
    score = np.zeros((len(steering), runs), dtype=np.int64)
    if not steering:
        return {"score": score}
    forecast = inputs.forecasters([model])[model].forecast(video, np.arange(first, end),
                                                           inputs.spec.leads)
    if not any(planner.reward_kind == "scenarios" for planner in steering):
        forecast.samples = None  # an ensemble's members are large and not needed
    for r in range(runs):
        common = _run_options(video, seed, position, r, tmin, tmax, first, end)
        for p, planner in enumerate(steering):
            score[p, r] = run_mission(video, forecast, planner, **common,
                                      u_from=u_from).total_score
    return {"score": score}


def mission_perfect_unit(inputs: Inputs, index: int, position: int, planners: tuple[str, ...],
                         runs: int, seed: int, tmin: float, tmax: float, first: int, end: int,
                         simulations: int | None, depth: int = DEFAULT_DEPTH,
                         whole: WholeMissionPlanner = WHOLE_MISSION) -> dict:
    """Perfect knowledge on video ``index``, and the forecast-blind planners (whose score does
    not depend on the forecast), for every run, as in ``run_benchmark``; ``whole``: the strong
    yardstick (a unit argument, so a store made with other settings is not reused).

    Returns ``{"perfect": (planner, run), "perfect_exhaustive": (run,), "perfect_whole":
    (run,), "blind": (blind planner, run), "start": (run, 2)}``, all int64.
    """
    video = inputs.videos()[index]
    chosen = [make_planner(name, simulations, depth=depth) for name in planners]
    exhaustive = ExhaustivePlanner(depth=max(p.depth for p in chosen))
    truth = perfect_forecast(video, np.arange(first, end), exhaustive.depth)
    blind = [planner for planner in chosen if not planner.uses_forecast]
    out = {"perfect": np.zeros((len(chosen), runs), dtype=np.int64),
           "perfect_exhaustive": np.zeros(runs, dtype=np.int64),
           "perfect_whole": np.zeros(runs, dtype=np.int64),
           "blind": np.zeros((len(blind), runs), dtype=np.int64),
           "start": np.zeros((runs, 2), dtype=np.int64)}
    for r in range(runs):
        common = _run_options(video, seed, position, r, tmin, tmax, first, end)
        out["start"][r] = common["start"]
        truths = [run_mission(video, truth, exhaustive, **common)]
        out["perfect_exhaustive"][r] = truths[0].total_score
        for p, planner in enumerate(chosen):
            if planner.uses_forecast:
                truths.append(run_mission(video, truth, planner, **common))
                out["perfect"][p, r] = truths[-1].total_score
            else:
                out["perfect"][p, r] = out["perfect_exhaustive"][r]
        out["perfect_whole"][r] = whole_mission_score(video, truths, common, whole)
        for b, planner in enumerate(blind):
            out["blind"][b, r] = run_mission(video, truth, planner, **common).total_score
    return out


def _run_seed(seed: int, video: int, run: int) -> int:
    return int(np.random.SeedSequence([seed, video, run]).generate_state(1)[0])


def _run_options(video: Video, seed: int, position: int, run: int, tmin: float, tmax: float,
                 first: int, end: int) -> dict:
    """``run_mission`` options of one (video, run): its seed and start (``position``: the
    video's place in the benchmark)."""
    run_seed = _run_seed(seed, position, run)
    start = random_water_start(video.mask, np.random.default_rng(run_seed))
    return {"start": start, "seed": run_seed, "tmin": tmin, "tmax": tmax, "first": first,
            "end": end}


def run_benchmark_units(inputs: Inputs, models: Sequence[str], indices: Sequence[int],
                        planners: Sequence[str] = ("mcts",), runs: int = 5, seed: int = 0,
                        tmin: float = DEFAULT_TMIN, tmax: float = DEFAULT_TMAX,
                        first: int = FIRST_INIT, end: int = END_FRAME,
                        simulations: int | None = None, depth: int = DEFAULT_DEPTH,
                        store: str | Path | None = None,
                        progress: Callable[[int, int, str], None] | None = None,
                        u_from: str = "forecast", **run_options) -> xr.Dataset:
    """``run_benchmark`` on the videos ``indices`` of ``inputs``' split (in that order) with
    the named ``models`` and ``planners``, as units of work run by
    ``oceanlab.executor.run_units``: one per (video, model), computing that model's forecast
    once for all runs and planners, and one per video for perfect knowledge.

    The same Dataset as ``run_benchmark`` on those videos, whichever executor runs the units.
    store: folder of finished units (a rerun resumes); progress: ``(done, total, key)`` per
    unit; run_options: ``executor``, ``workers``, ``scheduler``, ``retries`` of ``run_units``.
    """
    check_band(tmin, tmax)
    models, planners = list(models), tuple(planners)
    if not models:
        raise ValueError("no forecasts given")
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if len(indices) == 0:
        raise ValueError("no videos given")
    chosen = [make_planner(name, simulations, depth=depth) for name in planners]
    if depth > inputs.spec.leads:
        raise ValueError(f"a {depth}-step planning horizon needs forecasts of {depth} leads; "
                         f"the data spec has {inputs.spec.leads} (--horizon {inputs.spec.leads})")
    options = {"inputs": inputs, "planners": planners, "runs": runs, "seed": seed, "tmin": tmin,
               "tmax": tmax, "first": first, "end": end, "simulations": simulations,
               "depth": depth}
    units, keys = [], {}
    for v, index in enumerate(indices):
        where = {"index": int(index), "position": v}
        name = f"video{v:03d}-{inputs.split}{int(index):04d}"
        keys[v, None] = f"{name}-perfect"
        units.append(Unit(keys[v, None], mission_perfect_unit,
                          {**options, **where, "whole": WHOLE_MISSION}))
        for model in models:
            keys[v, model] = f"{name}-model-{model}"
            units.append(Unit(keys[v, model], mission_model_unit,
                              {**options, **where, "model": model, "u_from": u_from}))
    results = run_units(units, store=store, progress=progress, **run_options)

    steering = [p for p, planner in enumerate(chosen) if planner.uses_forecast]
    blind = [p for p, planner in enumerate(chosen) if not planner.uses_forecast]
    n_v = len(indices)
    score = np.zeros((len(models), len(chosen), n_v, runs), dtype=np.int64)
    perfect = np.zeros((len(chosen), n_v, runs), dtype=np.int64)
    perfect_exh = np.zeros((n_v, runs), dtype=np.int64)
    perfect_whole = np.zeros((n_v, runs), dtype=np.int64)
    starts = np.zeros((n_v, runs, 2), dtype=np.int64)
    for v in range(n_v):
        truth = results[keys[v, None]]
        perfect[:, v], perfect_exh[v], starts[v] = (truth["perfect"], truth["perfect_exhaustive"],
                                                    truth["start"])
        perfect_whole[v] = truth["perfect_whole"]
        score[:, blind, v] = truth["blind"][None]
        for m, model in enumerate(models):
            score[m, steering, v] = results[keys[v, model]]["score"]
    videos = inputs.videos()
    regions = [str(videos.ocean["region"].values[videos.region_index[i]]) for i in indices]
    video_starts = [int(videos.start[i]) for i in indices]
    return _benchmark_dataset(score, perfect, perfect_exh, perfect_whole, starts, models,
                              [planner.name for planner in chosen], regions, video_starts,
                              {"tmin": tmin, "tmax": tmax, "first": first, "end": end,
                               "runs": runs, "seed": seed, "depth": max(p.depth for p in chosen),
                               "simulations": simulations or MCTSPlanner().simulations,
                               "u_from": u_from, **whole_settings()})


# Summaries over (video, run), and the benchmark's files.

def _ratio_summary(score: np.ndarray, perfect: np.ndarray) -> dict[str, np.ndarray]:
    """Summaries over (video, run) of score (..., video, run) against perfect (same shape)."""
    valid = perfect > 0
    ratio = np.where(valid, score / np.where(valid, perfect, 1), np.nan)
    with warnings.catch_warnings():  # all-NaN videos (no band anywhere) give NaN, not a warning
        warnings.simplefilter("ignore", RuntimeWarning)
        per_video = np.nanmean(ratio, axis=-1)
        best_run = np.nanmax(ratio, axis=-1)
        n_videos = np.sum(np.isfinite(per_video), axis=-1)
        mean = np.nanmean(per_video, axis=-1)
        sem = np.nanstd(per_video, axis=-1, ddof=1) / np.sqrt(np.maximum(n_videos, 1))
        max5 = np.nanmean(best_run, axis=-1)
    total_perfect = perfect.sum(axis=(-2, -1))
    pooled = score.sum(axis=(-2, -1)) / np.maximum(total_perfect, 1)
    return {"ratio": ratio, "ratio_mean": mean, "ratio_sem": np.where(n_videos > 1, sem, np.nan),
            "ratio_max5": max5, "pooled_ratio": np.where(total_perfect > 0, pooled, np.nan),
            "pooled_ratio_sem": pooled_sem(score, perfect, pooled),
            "n_zero_perfect": (~valid).sum(axis=(-2, -1)), "n_videos": n_videos}


def pooled_sem(score: np.ndarray, perfect: np.ndarray, pooled: np.ndarray) -> np.ndarray:
    """Standard error of the pooled ratio R = sum(score) / sum(perfect) over videos, the
    ratio estimator's: sqrt(sum_v (S_v - R P_v)^2 / (n (n - 1))) / mean_v P_v, with S_v, P_v
    each video's total score and perfect score. score, perfect (..., video, run); NaN for
    fewer than 2 videos or no perfect score."""
    per_video_score, per_video_perfect = score.sum(-1), perfect.sum(-1)
    n = per_video_score.shape[-1]
    if n < 2:
        return np.full(pooled.shape, np.nan)
    residual = per_video_score - pooled[..., None] * per_video_perfect
    spread = np.sqrt(np.sum(residual ** 2, -1) / (n * (n - 1)))
    mean_perfect = per_video_perfect.mean(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mean_perfect > 0, spread / mean_perfect, np.nan)


def _benchmark_dataset(score, perfect, perfect_exh, perfect_whole, starts, models, names,
                       regions, video_starts, attrs) -> xr.Dataset:
    own = _ratio_summary(score, np.broadcast_to(perfect[None], score.shape))
    exh = _ratio_summary(score, np.broadcast_to(perfect_exh[None, None], score.shape))
    whole = _ratio_summary(score, np.broadcast_to(perfect_whole[None, None], score.shape))
    run_dims = ("model", "planner", "video", "run")
    summary_dims = ("model", "planner")
    data = {
        "score": (run_dims, score, {"long_name": "mission score (eq. 1)"}),
        "perfect": (("planner", "video", "run"), perfect,
                    {"long_name": "perfect-knowledge score, same planner on the truth"}),
        "perfect_exhaustive": (("video", "run"), perfect_exh,
                               {"long_name": "perfect-knowledge score, exhaustive planner"}),
        "perfect_whole": (("video", "run"), perfect_whole,
                          {"long_name": "perfect-knowledge score, the whole mission planned "
                                        "on the truth"}),
        "start": (("video", "run", "cell"), starts),
        "score_mean": (summary_dims, score.mean(axis=(-2, -1))),
        "perfect_mean": (("planner",), perfect.mean(axis=(-2, -1))),
    }
    for suffix, summ in (("", own), ("_exh", exh), ("_whole", whole)):
        data[f"ratio{suffix}"] = (run_dims, summ["ratio"])
        for key in ("ratio_mean", "ratio_sem", "ratio_max5", "pooled_ratio", "pooled_ratio_sem",
                    "n_zero_perfect", "n_videos"):
            name = key.replace("ratio", f"ratio{suffix}", 1) if "ratio" in key else f"{key}{suffix}"
            data[name] = (summary_dims, summ[key])
    coords = {"model": list(models), "planner": list(names), "video": np.arange(len(regions)),
              "run": np.arange(score.shape[-1]), "cell": ["y", "x"],
              "region": ("video", list(regions)),
              "video_start": ("video", np.array(video_starts, dtype=np.int64))}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def benchmark_summary(ds: xr.Dataset) -> dict:
    """{model: {planner: {summary name: value}}} plus the benchmark's settings (with its
    number of videos) and each planner's mean perfect-knowledge score."""
    keys = [k for k in ds.data_vars if ds[k].dims == ("model", "planner")]
    table = {}
    for model in ds["model"].values:
        table[str(model)] = {}
        for planner in ds["planner"].values:
            row = {k: ds[k].sel(model=model, planner=planner).item() for k in keys}
            table[str(model)][str(planner)] = {
                k: (None if isinstance(v, float) and not np.isfinite(v) else
                    (int(v) if isinstance(v, (int, np.integer)) else float(v)))
                for k, v in row.items()}
    settings = {k: (v.item() if hasattr(v, "item") else v) for k, v in ds.attrs.items()}
    return {"settings": {**settings, "videos": int(ds.sizes["video"])},
            "perfect_mean": {str(p): float(v) for p, v in
                             zip(ds["planner"].values, ds["perfect_mean"].values, strict=True)},
            "summary": table}


def summary_dataset(data: dict) -> xr.Dataset:
    """``benchmark_summary``'s dict back as a Dataset of its summaries over (model, planner),
    with the settings as attrs and ``perfect_mean`` over (planner) when the dict has them; None
    values become NaN."""
    table = data["summary"]
    models = list(table)
    planners = list(table[models[0]])
    keys = list(table[models[0]][planners[0]])
    values = {k: (("model", "planner"), np.array(
        [[np.nan if table[m][p].get(k) is None else table[m][p][k] for p in planners]
         for m in models], dtype=float)) for k in keys}
    if "perfect_mean" in data:
        values["perfect_mean"] = (("planner",), np.array(
            [data["perfect_mean"].get(p, np.nan) for p in planners], dtype=float))
    return xr.Dataset(values, coords={"model": models, "planner": planners},
                      attrs=dict(data.get("settings", {})))


def save_benchmark(ds: xr.Dataset, out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``missions.nc`` and ``missions.json`` (the summary) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    nc_path, json_path = out / "missions.nc", out / "missions.json"
    with atomic.atomic_path(nc_path) as tmp:
        ds.to_netcdf(tmp)
    atomic.write_text(json_path, json.dumps(benchmark_summary(ds), indent=2))
    return nc_path, json_path
