"""The results page's sections on one bundle's manifest and test skill: the bundle (data,
split, training, member selection), the skill per lead of every model, and the ensemble's
skill recorded in the manifest."""

from __future__ import annotations

from oceanlab.metrics import COVERAGE_LEVELS
from oceanlab.reporting import markdown as md
from oceanlab.reporting.bundle_data import data_text, frame_step
from oceanlab.reporting.stored import TEST_RESULTS

PER_LEAD = (  # (key in the results, heading)
    ("rmse", "RMSE (°C)"),
    ("mae", "MAE (°C)"),
    ("picp", "PICP of each forecast's 68% band (mean ± 1 std for a Gaussian forecast)"),
    ("mpiw", "MPIW (°C)"),
    ("nmpiw", "NMPIW (normalised units)"),
    ("cwc", "CWC (smaller is better)"),
    ("crps", "CRPS of each forecast's own distribution (°C)"),
    ("spread", "Spread: the predicted RMS error (°C)"),
    ("brier", "Brier score of the band event (smaller is better)"),
)


def per_lead_table(results: dict, key: str, transform=None) -> str:
    """Rows: models; columns: leads 1..L of ``results[model][key]``."""
    models = [m for m in results if key in results[m]]
    leads = len(results[models[0]][key])
    rows = []
    for model in models:
        values = results[model][key] if transform is None else transform(model)
        rows.append([md.code(model), *(md.number(v) for v in values)])
    return md.table(["model", *map(str, range(1, leads + 1))], rows)


def coverage_table(results: dict, level: float) -> str:
    """Rows: models; columns: leads 1..L of the coverage of the central ``level`` interval."""
    def values(model):
        """The model's coverage per lead at ``level``."""
        coverage = results[model]["coverage"]
        return coverage[next(k for k in coverage if float(k) == level)]
    models = [m for m in results if "coverage" in results[m]]
    leads = len(values(models[0]))
    rows = [[md.code(m), *(md.number(v) for v in values(m))] for m in models]
    return md.table(["model", *map(str, range(1, leads + 1))], rows)


def ratio_to_persistence(results: dict):
    """A model's RMSE per lead over persistence's, as ``per_lead_table``'s transform."""
    reference = results["persistence"]["rmse"]
    return lambda model: [a / b for a, b in zip(results[model]["rmse"], reference, strict=True)]


def bundle_section(manifest: dict, bundle: str) -> list[str]:
    """The bundle: folder, command, data, split, normaliser and versions, then its training
    configuration, time per stage and member selection where the manifest has them."""
    data, split = manifest.get("data", {}), manifest.get("split", {})
    shape = data.get("shape", {})
    videos = split.get("videos", {})
    cut = split.get("config", {})
    rows = [
        ["folder", md.code(bundle)],
        ["command", md.code(manifest.get("command", "–"))],
        ["created", manifest.get("created", "–")],
        ["data", f"{data_text(data)}: {shape.get('region')} "
                 f"region{'' if shape.get('region') == 1 else 's'} x {shape.get('time')} "
                 f"frames x {shape.get('y')} x {shape.get('x')} cells"],
        ["split", ", ".join(f"{k} {v}" for k, v in videos.items())
         + f" videos of {cut.get('length')} frames, overlap {cut.get('overlap')}, "
           f"{cut.get('blocks')} blocks {md.cell(','.join(cut.get('pattern', [])))}"],
        ["normaliser", f"{md.number(manifest['normaliser']['lo'])} .. "
                       f"{md.number(manifest['normaliser']['hi'])} °C"
         if "normaliser" in manifest else "–"],
        ["torch, device, precision", ", ".join(str(manifest.get(k, "–"))
                                               for k in ("torch", "device", "precision"))],
    ]
    if "recalibrated" in manifest:
        recal = manifest["recalibrated"]
        rows.append(["recalibrated", f"{md.code(recal.get('command', '–'))} "
                                     f"({recal.get('created', '–')}, {recal.get('seconds')} s)"])
    out = ["## The bundle", "", md.table(["field", "value"], rows, numeric=False), ""]
    if "config" in manifest:
        config = [[md.code(k), md.plain(v)] for k, v in manifest["config"].items()]
        out += ["Training configuration (`config`):", "",
                md.table(["field", "value"], config, numeric=False), ""]
    if "training_seconds" in manifest:
        seconds = manifest["training_seconds"]
        out += ["Training time per stage (`training_seconds`):", "",
                md.table(["stage", "seconds"],
                         [[k, md.plain(v)] for k, v in seconds.items()]
                         + [["total", md.plain(round(sum(seconds.values()), 1))]]), ""]
    if "selection" in manifest:
        sel = manifest["selection"]
        rows = [[str(b), str(e + 1), md.number(s)]
                for b, (e, s) in enumerate(zip(sel["epoch"], sel["rollout_mse"], strict=True))]
        out += [f"Member selection (`selection`): every {sel.get('every')} epochs, on "
                f"{len(sel.get('videos', []))} validation videos; each member keeps its best "
                "check.",
                "", md.table(["member", "epoch kept (1-based)", "rollout MSE (normalised)"],
                             rows), ""]
    return out


def skill_section(results: dict, manifest: dict, sources: dict, results_file: str) -> list[str]:
    """Skill on the test split: every per-lead score of every model, RMSE over persistence
    and the coverage of each nominal level."""
    info = manifest.get("test_results_info", {})
    source = sources.get(TEST_RESULTS, {})
    same = manifest.get("test_results") == results
    step = frame_step(manifest)
    out = ["## Skill on the test split", ""]
    if source.get("command"):
        out += [f"Made by {md.code(source['command'])}. {source.get('note', '')}".strip(), ""]
    out += [
        f"{md.code(results_file)}: {info.get('n_videos', '?')} {info.get('split', 'test')} "
        f"videos, {info.get('n_inits', '?')} inits from frame {info.get('first_init', '?')}, on "
        f"{info.get('data', '?')}; "
        + ("the same figures as the manifest's `test_results`." if same else
           "**not** the figures of the manifest's `test_results`."),
        "Bands are each forecast's own (mean ± 1 std for a Gaussian forecast, see "
        f"[calibration](#calibration)); NMPIW divides MPIW by the "
        f"normaliser range ({md.number(info.get('scale'), 4)} °C); CWC uses eta = "
        f"{md.number(info.get('cwc_eta', 50.0))} and mu = {md.number(info.get('cwc_mu', 0.68))}"
        " (definitions in [design.md](design.md#metrics)). A lead is one frame"
        + (f" ({step})." if step else "."), ""]
    for key, heading in PER_LEAD[:1]:
        out += [f"### {heading}", "", per_lead_table(results, key), ""]
    if "persistence" in results:
        out += ["### RMSE / persistence RMSE", "",
                per_lead_table(results, "rmse", ratio_to_persistence(results)), ""]
    for key, heading in PER_LEAD[1:]:
        if any(key in v for v in results.values()):
            out += [f"### {heading}", "", per_lead_table(results, key), ""]
    if any("coverage" in v for v in results.values()):
        out += ["Coverage at a nominal level is that of each forecast's own central interval: "
                "the exact normal quantile for a Gaussian forecast (68%: z = 0.994, so it "
                "differs a little from its PICP, z = 1, the 68.27% band), the calibrated "
                "distribution's quantiles for a calibrated one (whose band has its own level, "
                "see [calibration](#calibration)).", ""]
        for level in COVERAGE_LEVELS:
            out += [f"### Coverage of the central {level:.0%} interval", "",
                    coverage_table(results, level), ""]
    return out


def manifest_skill_section(manifest: dict) -> list[str]:
    """The ensemble's skill the manifest records on the validation split and the test sample
    ([] when it records neither)."""
    out = []
    for part, title, how in (
            ("validation", "validation split", "recorded by training (and `--recalibrate`)"),
            ("test", "test sample", "recorded by `python benchmarks/bench_ensemble.py --store`")):
        skill = manifest.get(part, {}).get("ensemble")
        if not skill:
            continue
        rows = []
        for key in ("rmse", "persistence_rmse", "rmse_ratio_to_persistence", "picp_raw",
                    "picp_calibrated", "picp_band", "calibration_factors"):
            if key in skill:
                rows.append([md.code(key), *(md.number(v) for v in skill[key])])
        if "rmse_ratio_to_persistence" not in skill and "persistence_rmse" in skill:
            rows.insert(2, ["RMSE / persistence", *(md.number(a / b) for a, b in zip(
                skill["rmse"], skill["persistence_rmse"], strict=True))])
        leads = len(skill["rmse"])
        inits = skill.get("inits", [])
        stride = inits[1] - inits[0] if len(inits) > 1 else "?"
        out += [f"### The ensemble on the {title} (manifest `{part}`)", "",
                f"{len(skill.get('videos', []))} videos x {len(inits)} inits (every {stride}th "
                f"from frame {inits[0] if inits else '?'}), {how}.", "",
                md.table(["", *map(str, range(1, leads + 1))], rows), ""]
    return ["## The ensemble in the manifest", "", *out] if out else []
