"""Scores the pages show: one init's forecasts, its true frames and their per-lead RMSE and
coverage, and the test results recomputed on a few test videos."""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.videos import Video, VideoSet
from oceanlab.forecast import Forecaster
from oceanlab.metrics import lead_scores
from oceanlab.paths import cache_dir
from oceanlab.registry import bundle_identity


def forecast_init(forecaster: Forecaster, video: Video, init: int,
                  leads: int = DEFAULT_LEADS) -> tuple[np.ndarray, np.ndarray]:
    """(mean, std) of one init, each (lead, y, x) degC NaN land."""
    fc = forecaster.forecast(video, np.array([init]), leads)
    return fc.mean[0], fc.std[0]


def truth_after(video: Video, init: int, leads: int = DEFAULT_LEADS) -> np.ndarray:
    """True frames ``init+1..init+leads``: (lead, y, x) degC."""
    if init + leads >= video.n_frames:
        raise ValueError(f"init {init} has fewer than {leads} frames after it in this video")
    return video.frames[init + 1:init + 1 + leads]


def init_scores(truth: np.ndarray, forecasts: dict[str, tuple[np.ndarray, np.ndarray]]
                ) -> pd.DataFrame:
    """Per model and lead on the water cells: RMSE (degC), coverage of mean +/- std, mean std.

    truth: (lead, y, x); forecasts: model -> (mean, std), each (lead, y, x). Rows of model,
    lead (1-based), rmse, coverage, mean std; NaN where a lead has no water cell.
    """
    n_leads = truth.shape[0]
    rows = []
    for name, (mean, std) in forecasts.items():
        per_lead = lead_scores((mean - truth).reshape(n_leads, -1), std.reshape(n_leads, -1))
        rows += [{"model": name, "lead": k + 1, "rmse": float(per_lead["rmse"][k]),
                  "coverage": float(per_lead["picp"][k]),
                  "mean std": float(per_lead["mean_std"][k])} for k in range(n_leads)]
    return pd.DataFrame(rows)


def normalised_scale(forecasters: dict[str, Forecaster]) -> float | None:
    """degC per normalised unit (for NMPIW/CWC) from the first model with a normaliser."""
    for forecaster in forecasters.values():
        normaliser = getattr(forecaster, "normaliser", None)
        if normaliser is not None:
            return float(normaliser.scale)
    return None


def recompute_results(forecasters: dict[str, Forecaster], videos: VideoSet, n_videos: int,
                      manifest: dict, progress=None) -> xr.Dataset:
    """``evaluate`` on the first ``n_videos`` test videos (per-video statistics cached in the
    cache folder); progress: ``callable(done, total, message)``."""
    from oceanlab.protocol.evaluation import evaluate

    if not 1 <= n_videos <= len(videos):
        raise ValueError(f"choose 1..{len(videos)} test videos, got {n_videos}")
    return evaluate(forecasters, [videos[i] for i in range(n_videos)], first_init=FIRST_INIT,
                    scale=normalised_scale(forecasters), cache_dir=cache_dir() / "app-results",
                    identity=bundle_identity(manifest), progress=progress, split="test")
