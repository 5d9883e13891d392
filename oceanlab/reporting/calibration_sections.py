"""The results page's calibration section: how the calibrated distributions were fitted,
their targets on the test split, what the band costs in width, how much of the ensemble's
lead is calibration, the rank histogram and the glider with the calibrated U."""

from __future__ import annotations

from oceanlab.models.calibrated import CALIBRATED_BASELINES
from oceanlab.reporting import markdown as md
from oceanlab.reporting.mission_sections import u_section

CALIBRATED = {"ensemble": "ensemble-raw", **CALIBRATED_BASELINES}  # calibrated -> raw model
TARGET_TOLERANCE = 0.02  # coverage within this of nominal at every level 5-95% and lead
BAND_RANGE = (0.68, 0.72)  # the 68% band's PICP on the test split, at every lead


def lowest_models(results: dict, key: str) -> list[str]:
    """Per lead, the model with the lowest ``results[model][key]``."""
    models = [m for m in results if key in results[m]]
    leads = len(results[models[0]][key])
    return [min(models, key=lambda m: (results[m][key][k] is None, results[m][key][k] or 0.0))
            for k in range(leads)]


def worst_deviation(coverage: dict, levels=None) -> list[float]:
    """Per lead, the largest |coverage - nominal| over the nominal levels 5-95%."""
    keys = [k for k in coverage if 0.05 - 1e-9 <= float(k) <= 0.95 + 1e-9]
    leads = len(coverage[keys[0]])
    return [max(abs(coverage[k][i] - float(k)) for k in keys) for i in range(leads)]


def targets_table(results: dict) -> str:
    """The calibration targets on the test split, measured (ensemble: the calibrated one)."""
    ens = results["ensemble"]
    deviation = worst_deviation(ens["coverage"])
    picp = ens["picp"]
    rows = [["coverage within ± 0.02 of nominal, levels 5-95%, every lead",
             f"worst {md.number(max(deviation))} (lead {deviation.index(max(deviation)) + 1})",
             md.plain(max(deviation) <= TARGET_TOLERANCE)],
            ["68% band PICP in [0.68, 0.72] at every lead",
             f"{md.number(min(picp))} - {md.number(max(picp))}",
             md.plain(all(BAND_RANGE[0] <= v <= BAND_RANGE[1] for v in picp))]]
    for key, label in (("cwc", "CWC"), ("crps", "CRPS"), ("brier", "band-event Brier score")):
        if all(key in r for r in results.values()):
            lowest = lowest_models(results, key)
            others = sorted({m for m in lowest if m != "ensemble"})
            rows.append([f"the calibrated ensemble has the lowest {label} at every lead",
                         "lowest: " + ", ".join(f"{md.code(m)} at {lowest.count(m)} leads"
                                                for m in dict.fromkeys(lowest)),
                         md.plain(not others)])
    return md.table(["target", "measured", "met"], rows, numeric=False)


def calibration_section(results: dict, manifest: dict, verification: dict | None,
                        missions: dict[str, dict] | None = None) -> list[str]:
    """The calibrated distributions: how they were fitted, their band levels, what the band
    costs in width, how much of the ensemble's lead is calibration, and the verification."""
    validation = manifest.get("validation", {})
    ensemble_map = manifest.get("components", {}).get("ensemble", {}).get("config", {}).get(
        "errors", {})
    sizes = {k: ensemble_map[k] for k in ("samples", "clusters") if k in ensemble_map}
    fitted = {"ensemble": {**validation.get("ensemble", {}), **sizes},
              **validation.get("calibration", {})}
    if "band_level" not in fitted["ensemble"]:
        return []
    ens = fitted["ensemble"]
    out = ["## Calibration", "",
           "Each calibrated model (`ensemble`, `gp-cal`, `persistence-cal`) keeps its mean and "
           "std and forecasts `T = mean + std * U`, where the standardised error `U` has, per "
           "lead, the empirical distribution of `(truth - mean) / std` on the calibration cells "
           f"({len(ens.get('videos', []))} validation videos x {len(ens.get('inits', []))} "
           "inits): split-conformal quantiles with the finite-sample correction at 405 knots, "
           "linear in between (`oceanlab.distribution.QuantileMap`). Its band, used by PICP, "
           "MPIW and CWC, is the central interval of level 0.68 plus a margin: 1.645 x the "
           "spread of the band's coverage over the calibration videos x sqrt(1 / calibration "
           "videos + 1 / test videos), the largest over leads, so that the band's coverage on "
           f"{manifest.get('split', {}).get('videos', {}).get('test', '?')} unseen videos "
           "stays at or above 0.68 with 95% confidence. Cells of one video are not "
           "independent, so the videos are the sample size. `python "
           "benchmarks/bench_calibration.py` measures the choice against a Student-t fit and "
           "the Gaussian on held-out validation videos.", ""]
    rows = []
    for name, entry in fitted.items():
        if "band_level" in entry:
            rows.append([md.code(name), md.code(CALIBRATED.get(name, "–")),
                         md.number(entry["band_level"], 4), md.number(entry["band_margin"], 3),
                         md.plain(entry.get("samples", "–")),
                         md.plain(entry.get("clusters", len(ens.get("videos", []))))])
    out += [md.table(["model", "raw model", "band level", "margin", "errors per lead",
                      "videos"], rows), ""]
    if "ensemble" in results and "coverage" in results["ensemble"]:
        out += ["### Targets on the test split", "", targets_table(results), ""]
        rows = [[md.code(m), *(md.number(v) for v in worst_deviation(r["coverage"]))]
                for m, r in results.items() if "coverage" in r]
        leads = len(next(iter(results.values()))["rmse"])
        out += ["### Worst |coverage - nominal| over levels 5-95%", "",
                md.table(["model", *map(str, range(1, leads + 1))], rows), ""]
    if verification:
        out += width_section(results, verification)
    out += decomposition_section(results)
    if verification:
        out += rank_section(verification)
    return out + u_section(missions or {})


def width_section(results: dict, verification: dict) -> list[str]:
    """The band's width against the width of the model's central 68% interval."""
    levels = verification["coords"]["level"]
    i68 = min(range(len(levels)), key=lambda i: abs(levels[i] - 0.68))
    rows = []
    for model in (m for m in CALIBRATED if m in results and m in verification["models"]):
        widths = [lead[i68] for lead in verification["models"][model]["width"]]
        rows.append([md.code(model), *(md.number(b / w) for b, w in zip(
            results[model]["mpiw"], widths, strict=True))])
    if not rows:
        return []
    leads = len(rows[0]) - 1
    return ["### The band's width over the width of the central 68% interval", "",
            "What the margin costs: MPIW of the band over the mean width of the same model's "
            "central 68% interval, per lead.", "",
            md.table(["model", *map(str, range(1, leads + 1))], rows), ""]


def decomposition_section(results: dict) -> list[str]:
    """How much of the calibrated ensemble's lead is calibration and how much the forecast:
    CRPS and Brier of each model raw and calibrated, and of the calibrated baselines against
    the calibrated ensemble."""
    pairs = [(raw, cal) for cal, raw in CALIBRATED.items() if cal in results and raw in results]
    if len(pairs) < 2 or not all("brier" in results[m] for pair in pairs for m in pair):
        return []
    out = ["### Calibration or forecast?", "",
           "Relative change of CRPS and Brier score per lead: from each raw model to its "
           "calibrated self (calibration), and from each calibrated baseline to the calibrated "
           "ensemble (forecast); negative is better.", ""]
    for key, label in (("crps", "CRPS"), ("brier", "Brier score")):
        rows = [[f"{md.code(raw)} → {md.code(cal)}",
                 *(md.number(c / r - 1) for r, c in zip(results[raw][key], results[cal][key],
                                                         strict=True))] for raw, cal in pairs]
        rows += [[f"{md.code(cal)} → `ensemble`",
                  *(md.number(e / c - 1) for c, e in zip(results[cal][key],
                                                          results["ensemble"][key], strict=True))]
                 for cal in CALIBRATED if cal != "ensemble" and cal in results]
        leads = len(results["ensemble"][key])
        out += [f"{label}:", "", md.table(["change", *map(str, range(1, leads + 1))], rows), ""]
    return out


def rank_section(verification: dict) -> list[str]:
    """The ensemble's rank histogram at a few leads."""
    ranks = verification["models"].get("ensemble", {}).get("ranks")
    if not ranks or ranks[0][0] is None:
        return []
    shown_leads = [k for k in (1, 5, 10) if k <= len(ranks)]
    n_ranks = len(ranks[0])
    rows = [[str(k), *(md.number(v) for v in ranks[k - 1])] for k in shown_leads]
    return ["### Rank of the truth among the ensemble's members", "",
            f"Fraction of cells with 0..{n_ranks - 1} members below the truth (flat: "
            f"{md.number(1 / n_ranks)}). Crowded outer ranks mean the members alone are too "
            "close together; the ensemble's std adds the residual variance to their spread, "
            "and its calibration rescales the sum.", "",
            md.table(["lead", *map(str, range(n_ranks))], rows), ""]
