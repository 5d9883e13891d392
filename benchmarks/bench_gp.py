"""GP baselines: speed against scikit-learn, and skill against persistence. Prints JSON.

    OCEANLAB_CACHE=/tmp/oceanlab-cache .venv/bin/python benchmarks/bench_gp.py --videos 10 \
        [--out [FILE]]

Measured in one run on the full synthetic set (``load_synthetic``):
- the hyperparameter fit on Training Set B, and the baselines' fit (A and validation);
- one init (1000 points, the 50x50 grid, 10 leads, both variances) against scikit-learn's
  ``GaussianProcessRegressor.predict(return_std=True)`` on the same inputs and kernel
  (which gives the mean and GP std only), with the largest difference between the two;
- every init of one test video, fixed and (on a few inits) refitted per init;
- RMSE and PICP of the 68% band (mean +/- 1 std) per lead on ``--videos`` test videos, for
  gp, gp-iv, persistence and climatology.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
from threadpoolctl import threadpool_limits

from oceanlab.data.synthetic import load_synthetic
from oceanlab.data.videos import Video, make_splits
from oceanlab.forecast import valid_inits
from oceanlab.models import baselines, gp
from oceanlab.models.gp_solver import sample_index
from oceanlab.reporting.stored import add_out_argument, write_benchmark

LEADS = 10


def seconds(fn, repeats: int = 1) -> tuple[float, object]:
    """Best wall time of ``repeats`` calls of fn() and its last result."""
    best, result = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def sklearn_predict(params: gp.GPParams, video: Video, init: int) -> dict:
    """scikit-learn on the same 1000 points and water queries: fit and predict times, and
    its mean/std as (lead, y, x) for comparison."""
    rows = sample_index(video.mask.shape[0])
    cols = sample_index(video.mask.shape[1])
    tt, yy, xx = np.meshgrid(np.arange(-9, 1), rows, cols, indexing="ij")
    values = video.frames[init - 9:init + 1][:, rows][:, :, cols].astype(np.float64).ravel()
    points = np.column_stack([tt.ravel(), yy.ravel(), xx.ravel()]).astype(np.float64)
    present = np.isfinite(values)
    points, values = points[present], values[present]
    offset = values.mean()
    kernel = (ConstantKernel(params.signal_var, "fixed")
              * RBF([params.length_t, params.length_y, params.length_x], "fixed")
              + WhiteKernel(params.noise_var, "fixed"))
    model = GaussianProcessRegressor(kernel, alpha=1e-12, optimizer=None)
    fit_s, _ = seconds(lambda: model.fit(points, values - offset))
    wy, wx = np.nonzero(video.mask)
    lead = np.repeat(np.arange(1, LEADS + 1), len(wy))
    queries = np.column_stack([lead, np.tile(wy, LEADS), np.tile(wx, LEADS)]).astype(float)
    predict_s, (mean, std) = seconds(lambda: model.predict(queries, return_std=True))
    shape = (LEADS, *video.mask.shape)
    full_mean, full_std = np.full(shape, np.nan), np.full(shape, np.nan)
    full_mean[:, wy, wx] = (mean + offset).reshape(LEADS, -1)
    full_std[:, wy, wx] = std.reshape(LEADS, -1)
    return {"fit_s": fit_s, "predict_s": predict_s, "n_points": int(present.sum()),
            "n_queries": len(queries), "mean": full_mean, "std": full_std}


def per_lead_scores(forecasts: dict[str, list], truths: list[np.ndarray]) -> dict:
    """RMSE (degC) and PICP of mean +/- 1 std per lead, pooled over water and inits."""
    out = {}
    for name, items in forecasts.items():
        sq, inside, count = np.zeros(LEADS), np.zeros(LEADS), np.zeros(LEADS)
        for (mean, std), truth in zip(items, truths, strict=True):
            err = (mean - truth).astype(np.float64)
            valid = np.isfinite(err)
            sq += np.where(valid, err * err, 0).sum(axis=(0, 2, 3))
            inside += (valid & (np.abs(err) <= std)).sum(axis=(0, 2, 3))
            count += valid.sum(axis=(0, 2, 3))
        out[name] = {"rmse": np.round(np.sqrt(sq / count), 4).tolist(),
                     "picp68": np.round(inside / count, 4).tolist()}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", type=int, default=10,
                        help="test videos scored (spread over the regions; 40 = all)")
    parser.add_argument("--fit-inits", type=int, default=200, help="inits of B in the fit")
    parser.add_argument("--repeats", type=int, default=5, help="repeats of the timed calls")
    parser.add_argument("--threads", type=int, default=1,
                        help="BLAS threads for everything timed (ours and scikit-learn alike)")
    add_out_argument(parser, "gp")
    args = parser.parse_args()
    with threadpool_limits(args.threads):
        report = run(args)
    print(json.dumps(report, indent=1))
    if args.out:
        write_benchmark("gp", report, args.out)


def run(args: argparse.Namespace) -> dict:

    load_s, ocean = seconds(load_synthetic)
    splits = make_splits(ocean)
    fit_s, (gp_config, _) = seconds(lambda: gp.fit_component(splits, n_inits=args.fit_inits))
    params = gp.GPParams.from_dict(gp_config)
    baselines_s, (bl_config, bl_arrays) = seconds(lambda: baselines.fit_component(splits))

    # one init of a test video whose 1000 sample points are all water (Kronecker 3-factor path)
    test = splits["test"]
    full = [i for i in range(len(test))
            if test[i].mask[sample_index(50)][:, sample_index(50)].all()]
    video = test[full[0]]
    init = 100
    forecaster = gp.GPForecaster(params)
    ours_s, (f_gp, _) = seconds(lambda: forecaster.forecast_both(video, np.array([init]), LEADS),
                                args.repeats)
    reference = sklearn_predict(params, video, init)
    inits = valid_inits(video.n_frames, LEADS)
    video_s, _ = seconds(lambda: forecaster.forecast_both(video, inits, LEADS))
    refit_inits = inits[:5]
    refit_s, _ = seconds(lambda: gp.GPForecaster(params, refit=True).forecast_both(
        video, refit_inits, LEADS))
    land_video = test[int(np.argmin([test[i].mask.mean() for i in range(len(test))]))]
    land_s, _ = seconds(lambda: forecaster.forecast_both(land_video, inits, LEADS))

    # skill on test videos spread over the regions
    chosen = np.linspace(0, len(test) - 1, min(args.videos, len(test))).round().astype(int)
    persistence = baselines.PersistenceForecaster(np.array(bl_config["persistence_rms"]))
    climatology = baselines.ClimatologyForecaster(
        bl_config["regions"], bl_arrays["climatology_coef"], bl_arrays["climatology_diurnal"],
        bl_config["hours"], np.array(bl_config["climatology_rms"]))
    forecasts = {"gp": [], "gp-iv": [], "persistence": [], "climatology": []}
    truths = []
    for i in chosen:
        v = test[int(i)]
        v_inits = valid_inits(v.n_frames, LEADS)
        truths.append(np.stack([v.frames[v_inits + k] for k in range(1, LEADS + 1)], axis=1))
        a, b = forecaster.forecast_both(v, v_inits, LEADS)
        for name, f in (("gp", a), ("gp-iv", b), ("persistence", persistence.forecast(v, v_inits)),
                        ("climatology", climatology.forecast(v, v_inits))):
            forecasts[name].append((f.mean, f.std))

    sk_total = reference["fit_s"] + reference["predict_s"]
    water = video.mask
    report = {
        "command": "benchmarks/bench_gp.py " + " ".join(
            f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()),
        "threads": args.threads,
        "load_synthetic_s": round(load_s, 2),
        "gp_fit": {"seconds": round(fit_s, 2), "n_inits": args.fit_inits,
                   "params": params.to_dict(),
                   "log_likelihood_per_point": gp_config["log_likelihood_per_point"]},
        "baselines_fit_s": round(baselines_s, 2),
        "one_init": {
            "region": video.region, "n_points": reference["n_points"],
            "n_queries": reference["n_queries"],
            "ours_ms_mean_gp_and_iv": round(1000 * ours_s, 2),
            "sklearn_fit_ms": round(1000 * reference["fit_s"], 1),
            "sklearn_predict_ms": round(1000 * reference["predict_s"], 1),
            "speedup_vs_sklearn_predict": round(reference["predict_s"] / ours_s, 1),
            "speedup_vs_sklearn_fit_plus_predict": round(sk_total / ours_s, 1),
            "max_abs_diff_mean": float(np.nanmax(np.abs(
                f_gp.mean[0][:, water] - reference["mean"][:, water]))),
            "max_abs_diff_std": float(np.nanmax(np.abs(
                f_gp.std[0][:, water] - reference["std"][:, water]))),
        },
        "one_video": {"n_inits": len(inits), "full_grid_s": round(video_s, 3),
                      "per_init_ms": round(1000 * video_s / len(inits), 2),
                      "land_region": land_video.region,
                      "land_water_fraction": round(float(land_video.mask.mean()), 3),
                      "land_s": round(land_s, 3),
                      "refit_per_init_ms": round(1000 * refit_s / len(refit_inits), 1)},
        "skill": {"n_videos": len(chosen), "regions": sorted({test[int(i)].region
                                                             for i in chosen}),
                  **per_lead_scores(forecasts, truths)},
        "targets": {"one_init.ours_ms_mean_gp_and_iv": "< 50",
                    "one_init.speedup_vs_sklearn_fit_plus_predict": ">= 20",
                    "one_init.max_abs_diff_mean": "<= 1e-6",
                    "one_init.max_abs_diff_std": "<= 1e-6"},
    }
    return report


if __name__ == "__main__":
    main()
