"""The raw skill of a pilot model on a sample of test inits, shared by the pilot benchmarks
(``bench_heads.py``, ``bench_residual.py``): per lead, as lists rounded to 4 decimals."""

from __future__ import annotations

import time

import numpy as np

from oceanlab.training import forecast_errors


def raw_skill(model, test, video_ids, inits, leads: int) -> dict:
    """RMSE and persistence RMSE (degC), their ratio, raw PICP of mean +/- std, the mean std
    (degC) and its ratio to the RMSE, per lead, and the forecast time per init (s) of
    ``model`` on ``inits`` of the ``video_ids`` of ``test``."""
    started = time.perf_counter()
    errs = forecast_errors(model, test, video_ids, inits, leads)
    seconds = time.perf_counter() - started
    err, std, pers = (np.concatenate(errs[k], 1).astype(np.float64)
                      for k in ("err", "std", "persistence"))
    rmse, pers_rmse, spread = (np.sqrt(np.mean(err ** 2, 1)), np.sqrt(np.mean(pers ** 2, 1)),
                               np.mean(std, 1))

    def rounded(values):
        return [round(float(v), 4) for v in values]
    return {"rmse": rounded(rmse), "persistence_rmse": rounded(pers_rmse),
            "ratio_to_persistence": rounded(rmse / pers_rmse),
            "picp_raw": rounded(np.mean(np.abs(err) <= std, 1)),
            "mean_std": rounded(spread), "std_over_rmse": rounded(spread / rmse),
            "forecast_s_per_init": round(seconds / (len(video_ids) * inits.size), 4)}
