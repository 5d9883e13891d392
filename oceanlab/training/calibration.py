"""Per-lead calibration on validation videos: the ensemble's forecast errors, std factors,
validation skill, the recomputable check slice and calibrated bundle component, and the
calibrated distributions (``QuantileMap``) of the ensemble and the baselines, which make the
bundle's ``calibration`` component (``oceanlab.models.calibrated``)."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import numpy as np

from oceanlab.constants import FIRST_INIT
from oceanlab.data.videos import Normaliser, VideoSet, spread_indices
from oceanlab.distribution import COVERAGE_68, QuantileMap, fit_quantile_map
from oceanlab.forecast import Forecaster, truth_cube, valid_inits
from oceanlab.metrics import lead_scores
from oceanlab.models.calibrated import CALIBRATED_BASELINES
from oceanlab.models.convlstm import ConvLSTMNet
from oceanlab.models.ensemble import EnsembleForecaster, to_component
from oceanlab.training.config import TrainConfig
from oceanlab.training.windows import warmup_of


def evaluation_inits(n_frames: int, leads: int, stride: int, first: int = FIRST_INIT
                     ) -> np.ndarray:
    """Every ``stride``-th valid init from ``first`` of a video of ``n_frames`` frames."""
    return valid_inits(n_frames, leads, first)[::stride]


def calibration_videos(n_videos: int, n: int, selection: Sequence[int] = ()) -> list[int]:
    """The calibration videos among a validation split of ``n_videos``: ``n`` spread evenly over
    it, or, when that spread meets a video of member ``selection``, ``n`` spread over the videos
    selection left (all of them when fewer), so no selection video is ever a calibration video
    (the members' kept weights were chosen on those)."""
    spread = spread_indices(n_videos, n)
    used = set(selection)
    if used.isdisjoint(spread):
        return spread
    free = [i for i in range(n_videos) if i not in used]
    if not free:
        raise ValueError(f"all {n_videos} validation videos are member-selection videos: "
                         "none is left to calibrate on")
    return [free[i] for i in spread_indices(len(free), n)]


def water_cells(cube: np.ndarray, water: np.ndarray) -> np.ndarray:
    """(lead, cell) from an (init, lead, y, x) cube: its water cells, init-major per lead."""
    return cube[:, :, water].transpose(1, 0, 2).reshape(cube.shape[1], -1)


def forecast_errors(forecaster: Forecaster, videos: VideoSet, video_ids, inits,
                    leads: int) -> dict[str, list[np.ndarray]]:
    """Per video: errors (forecast minus truth), std and persistence errors over water cells,
    each (lead, cell) float32 degC."""
    out = {"err": [], "std": [], "persistence": []}
    for v in video_ids:
        video = videos[int(v)]
        fc = forecaster.forecast(video, inits, leads)
        truth = truth_cube(video, inits, leads)
        last = video.frames[inits][:, None]
        out["err"].append(water_cells(fc.mean - truth, video.mask))
        out["std"].append(water_cells(fc.std, video.mask))
        out["persistence"].append(water_cells(last - truth, video.mask))
    return out


def calibrate(err: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Per-lead factor c_k: the 68.27% quantile of |err| / std (both (lead, cell))."""
    return np.quantile(np.abs(err) / std, COVERAGE_68, axis=1).astype(np.float32)


def fit_errors(err: list[np.ndarray], std: list[np.ndarray], unseen_videos: int) -> QuantileMap:
    """The calibrated distribution of standardised errors ``(truth - mean) / std`` from per-video
    errors and std (lists of (lead, cell), as ``forecast_errors`` gives), with a band margin
    for calibrating on these videos and scoring ``unseen_videos`` others."""
    with np.errstate(divide="ignore", invalid="ignore"):  # std 0: left out by the fit
        u = np.concatenate([-e / s for e, s in zip(err, std, strict=True)], 1)
    videos = np.concatenate([np.full(e.shape[1], i) for i, e in enumerate(err)])
    return fit_quantile_map(u, videos, unseen_videos=unseen_videos)


def baseline_errors(forecasters: dict[str, Forecaster], val: VideoSet, video_ids, inits,
                    leads: int, unseen_videos: int) -> dict[str, QuantileMap]:
    """The calibrated distributions of ``CALIBRATED_BASELINES`` whose base is in
    ``forecasters`` (base name -> forecaster), fitted on the same videos and inits as the
    ensemble's."""
    out = {}
    for name, base in CALIBRATED_BASELINES.items():
        if base in forecasters:
            errs = forecast_errors(forecasters[base], val, video_ids, inits, leads)
            out[name] = fit_errors(errs["err"], errs["std"], unseen_videos)
    return out


def calibration_component(distributions: dict[str, QuantileMap], videos: list[int],
                          inits: np.ndarray) -> tuple[dict, dict]:
    """The bundle component ``calibration``: one quantile map per calibrated baseline, and the
    validation videos and inits they were fitted on."""
    config = {"videos": [int(v) for v in videos], "inits": [int(t) for t in inits],
              "models": {name: {"base": CALIBRATED_BASELINES[name], **errors.to_config()}
                         for name, errors in distributions.items()}}
    return config, {}


def skill(err: np.ndarray, std: np.ndarray, persistence: np.ndarray,
          factors: np.ndarray) -> dict[str, list[float]]:
    """RMSE, PICP (raw and with ``factors``) and persistence RMSE per lead (arrays (lead, cell)),
    rounded to 6 decimals for the manifest.

    The RMSEs are means in the arrays' float32, as the validation and test figures of existing
    bundles are: ``metrics.lead_scores`` accumulates in float64, which changes some of them in
    the 6th decimal."""
    def rounded(a):
        return [round(float(x), 6) for x in a]
    return {"rmse": rounded(np.sqrt(np.mean(err ** 2, 1))),
            "picp_raw": rounded(np.mean(np.abs(err) <= std, 1)),
            "picp_calibrated": rounded(np.mean(np.abs(err) <= std * factors[:, None], 1)),
            "persistence_rmse": rounded(np.sqrt(np.mean(persistence ** 2, 1)))}


def slice_rmse(forecaster, videos: list, inits: np.ndarray, leads: int) -> np.ndarray:
    """RMSE per lead (float64, degC) of ``forecaster`` over ``videos`` x ``inits``, water only."""
    err = np.concatenate([water_cells(forecaster.forecast(video, inits, leads).mean
                                      - truth_cube(video, inits, leads), video.mask)
                          for video in videos], 1)
    return lead_scores(err, np.zeros_like(err))["rmse"]  # no band: only the RMSE is used


def frames_digest(videos: list) -> str:
    """SHA-256 of the videos' frames: proves a check runs on the same data (on the same kind
    of CPU: another may round the synthetic ocean's last float32 bit differently)."""
    digest = hashlib.sha256()
    for video in videos:
        digest.update(np.ascontiguousarray(video.frames, dtype=np.float32).tobytes())
    return digest.hexdigest()


def check_slice(forecaster: EnsembleForecaster, videos: VideoSet, leads: int,
                first: int = FIRST_INIT) -> dict:
    """A small, recomputable slice of the validation split: two videos of its first region
    (first and last of that region), two inits each, and the ensemble's RMSE on exactly that."""
    same_region = np.flatnonzero(videos.region_index == videos.region_index[0])
    chosen = [videos[int(i)] for i in np.unique(same_region[[0, -1]])]
    inits = valid_inits(videos.length, leads, first)[[0, -1]]
    rmse = slice_rmse(forecaster, chosen, inits, leads)
    return {"split": "val", "region": chosen[0].region,
            "region_index": int(videos.region_index[0]),
            "starts": [int(v.start) for v in chosen], "length": int(videos.length),
            "inits": inits.tolist(), "leads": leads, "model": forecaster.name,
            "frames_sha256": frames_digest(chosen),
            "rmse_lead_1": float(rmse[0]), "rmse_lead_last": float(rmse[-1])}


def calibrated_component(members: ConvLSTMNet, residual: ConvLSTMNet, normaliser: Normaliser,
                         val: VideoSet, config: TrainConfig, unseen_videos: int,
                         first: int = FIRST_INIT, selection: Sequence[int] = ()
                         ) -> tuple[tuple[dict, dict], dict, dict]:
    """Fit the per-lead calibration on the validation split's calibration videos (none of the
    member ``selection`` videos), inits from ``first``: the bundle component (with the
    calibrated distribution of the ensemble's standardised errors, its band margin for
    ``unseen_videos`` test videos), the validation metrics and the check slice."""
    calib_videos = calibration_videos(len(val), config.calib_videos, selection)
    context = warmup_of(config)  # what the bundle's forecaster will use
    raw = EnsembleForecaster(members, residual, normaliser, None, name="ensemble-raw",
                             context=context)
    inits = evaluation_inits(val.length, config.leads, config.calib_stride, first)
    errs = forecast_errors(raw, val, calib_videos, inits, config.leads)
    err, std, pers = (np.concatenate(errs[k], 1) for k in ("err", "std", "persistence"))
    factors = calibrate(err, std)
    errors = fit_errors(errs["err"], [s * factors[:, None] for s in errs["std"]], unseen_videos)
    validation = {"videos": calib_videos, "inits": inits.tolist(),
                  "calibration_factors": factors.tolist(), **skill(err, std, pers, factors),
                  "band_level": round(errors.band_level, 6),
                  "band_margin": round(errors.band_margin, 6)}
    calibrated = EnsembleForecaster(members, residual, normaliser, factors, context=context)
    check = check_slice(calibrated, val, config.leads, first)
    component = to_component(members, residual, normaliser, factors,
                             {"train_config": config.to_dict()}, errors)
    return component, validation, check
