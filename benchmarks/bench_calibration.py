"""Calibrated distributions: the empirical quantile map against a Student-t fit and the
Gaussian, fitted on the bundle's calibration videos and scored on the held-out ones. Prints JSON.

    OCEANLAB_CACHE=/tmp/oceanlab-cache .venv/bin/python benchmarks/bench_calibration.py \
        [--bundle assets/bundle-cpu] [--out [FILE]]

The validation split's videos at the bundle's calibration inits (every ``calib_stride``-th)
are forecast once by ``ensemble-raw``, ``gp`` and ``persistence``; the standardised errors
``(truth - mean) / std`` (the ensemble's std times its per-lead factor, as ``ensemble``
forecasts) of the bundle's calibration videos fit, per lead:

- ``empirical``: the split-conformal quantile map the bundle ships (``fit_quantile_map``);
- ``student_t``: U = scale * t(dof), by maximum likelihood on every 10th error;
- ``normal``: U ~ N(0, 1), the per-lead factor alone (the previous calibration).

Each is scored on the other validation videos (never used to fit): the worst |coverage -
nominal| over levels 5-95% per lead, the coverage of the 68% band (with the empirical map's
margin, for all three), and the mean CRPS per lead (degC).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy import stats

from oceanlab.data.synthetic import load_synthetic
from oceanlab.data.videos import make_splits
from oceanlab.distribution import fit_quantile_map
from oceanlab.metrics import RELIABILITY_LEVELS, crps_gaussian_array
from oceanlab.models import load_forecasters
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.protocol.inputs import bundle_split_config
from oceanlab.registry import load_bundle
from oceanlab.reporting.stored import add_out_argument, write_benchmark
from oceanlab.training.calibration import evaluation_inits, forecast_errors

TARGET = 0.02  # held-out coverage within this of nominal


def student_t_crps(u: np.ndarray, dof: float) -> np.ndarray:
    """CRPS of the standard Student-t with ``dof`` > 1 degrees of freedom at u (closed form,
    Jordan et al. 2019)."""
    from scipy.special import beta

    pdf, cdf = stats.t.pdf(u, dof), stats.t.cdf(u, dof)
    return (u * (2 * cdf - 1) + 2 * pdf * (dof + u**2) / (dof - 1)
            - 2 * np.sqrt(dof) * beta(0.5, dof - 0.5) / ((dof - 1) * beta(0.5, dof / 2) ** 2))


def score(lo_hi, u: np.ndarray, band: float, crps: np.ndarray) -> dict:
    """Held-out figures of one method: ``lo_hi(level, lead)`` gives its central interval in
    std; u: (lead, n) held-out errors; crps: (lead,) mean CRPS (degC)."""
    levels = np.asarray(RELIABILITY_LEVELS)
    leads = u.shape[0]
    cover = np.array([[np.mean((u[k] >= lo_hi(q, k)[0]) & (u[k] <= lo_hi(q, k)[1]))
                       for q in levels] for k in range(leads)])
    band_cover = [float(np.mean((u[k] >= lo_hi(band, k)[0]) & (u[k] <= lo_hi(band, k)[1])))
                  for k in range(leads)]
    worst = np.abs(cover - levels[None]).max(1)
    return {"worst_coverage_deviation": [round(float(x), 4) for x in worst],
            "band_coverage": [round(x, 4) for x in band_cover],
            "crps": [round(float(x), 5) for x in crps],
            "within_target": bool(worst.max() <= TARGET)}


def compare(u_fit: np.ndarray, videos_fit: np.ndarray, u_held: np.ndarray,
            std_held: np.ndarray, unseen: int) -> dict:
    """The three methods fitted on (u_fit, videos_fit) and scored on (u_held, std_held)."""
    qm = fit_quantile_map(u_fit, videos_fit, unseen_videos=unseen)
    leads = u_fit.shape[0]
    t_fits = [stats.t.fit(u_fit[k, ::10], floc=0) for k in range(leads)]

    def empirical(q, k):
        return qm.quantile([(1 - q) / 2, (1 + q) / 2], k)

    def student(q, k):
        dof, _, scale = t_fits[k]
        half = scale * stats.t.ppf((1 + q) / 2, dof)
        return -half, half

    def normal(q, k):
        half = stats.norm.ppf((1 + q) / 2)
        return -half, half

    crps = {
        "empirical": [np.mean(std_held[k] * qm.crps(u_held[k], k)) for k in range(leads)],
        "student_t": [np.mean(std_held[k] * t_fits[k][2] * student_t_crps(
            u_held[k] / t_fits[k][2], t_fits[k][0])) for k in range(leads)],
        "normal": [np.mean(crps_gaussian_array(u_held[k] * std_held[k], 0.0, std_held[k]))
                   for k in range(leads)]}
    out = {"band_level": round(qm.band_level, 4), "band_margin": round(qm.band_margin, 4),
           "student_t_dof": [round(float(f[0]), 2) for f in t_fits],
           "student_t_scale": [round(float(f[2]), 3) for f in t_fits]}
    for name, lo_hi in (("empirical", empirical), ("student_t", student), ("normal", normal)):
        out[name] = score(lo_hi, u_held, qm.band_level, np.array(crps[name]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bundle", default=str(DEFAULT_BUNDLE))
    add_out_argument(parser, "calibration")
    args = parser.parse_args()
    started = time.perf_counter()
    bundle = load_bundle(args.bundle)
    config = bundle.manifest["config"]
    splits = make_splits(load_synthetic(bundle.manifest["data"].get("seed", 0)),
                         bundle_split_config(bundle.manifest))
    val = splits["val"]
    calib = bundle.manifest["validation"]["ensemble"]["videos"]  # none of selection's
    held = [v for v in range(len(val)) if v not in calib]
    inits = evaluation_inits(val.length, config["leads"], config["calib_stride"])
    factors = np.asarray(bundle.component("ensemble")[0]["calibration"])[:, None]
    models = load_forecasters(bundle, ["ensemble-raw", "gp", "persistence"])
    result = {"bundle": args.bundle, "calibration_videos": len(calib), "held_out_videos":
              len(held), "inits_per_video": len(inits)}
    for name, forecaster in models.items():
        errs = forecast_errors(forecaster, val, range(len(val)), inits, config["leads"])
        scale = factors if name == "ensemble-raw" else 1.0
        u = [-e / (s * scale) for e, s in zip(errs["err"], errs["std"], strict=True)]
        std = [s * scale for s in errs["std"]]

        def stack(parts, picks):
            return np.concatenate([parts[v] for v in picks], 1)

        labels = np.concatenate([np.full(u[v].shape[1], v) for v in calib])
        key = "ensemble" if name == "ensemble-raw" else f"{name}-cal"
        result[key] = compare(stack(u, calib), labels, stack(u, held), stack(std, held),
                              len(splits["test"]))
    result["seconds"] = round(time.perf_counter() - started, 1)
    result["targets"] = {f"{m}.empirical.within_target": True
                         for m in ("ensemble", "gp-cal", "persistence-cal")}
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("calibration", result, args.out)


if __name__ == "__main__":
    main()
