"""The results page's Nino-3.4 plume section: the index's skill per lead and model from
``plume.json``, and where the ensemble beats persistence."""

from __future__ import annotations

from oceanlab.reporting import markdown as md
from oceanlab.reporting.bundle_data import frame_step
from oceanlab.reporting.bundle_sections import per_lead_table
from oceanlab.reporting.stored import PLUME

PLUME_HEADING = "Nino-3.4 plume"
PLUME_RIVALS = ("persistence", "damped-persistence")  # the ensemble's RMSE is set against


def spans(numbers: list[int]) -> str:
    """Increasing integers as runs: [1, 2, 3, 5] -> '1-3, 5'."""
    runs: list[list[int]] = []
    for n in numbers:
        if runs and n == runs[-1][1] + 1:
            runs[-1][1] = n
        else:
            runs.append([n, n])
    return ", ".join(f"{a}-{b}" if b > a else str(a) for a, b in runs)


def rival_text(ensemble: list, rival: list, name: str) -> str:
    """At which leads the ensemble's RMSE is below ``rival``'s, and their ratio's range."""
    leads = [k + 1 for k, (a, b) in enumerate(zip(ensemble, rival, strict=True))
             if a is not None and b is not None and a < b]
    ratios = [a / b for a, b in zip(ensemble, rival, strict=True) if a is not None and b]
    where = f"at lead{'s' if len(leads) > 1 else ''} {spans(leads)}" if leads else "at no lead"
    return f"{md.code(name)} {where} (RMSE ratio {min(ratios):.3f}-{max(ratios):.3f})"


def beats_line(models: dict) -> list[str]:
    """One line: at which leads the ensemble's index RMSE beats persistence and damped
    persistence ([] without the ensemble or both)."""
    rivals = [m for m in PLUME_RIVALS if m in models]
    if "ensemble" not in models or not rivals:
        return []
    ensemble = models["ensemble"]["rmse"]
    texts = [rival_text(ensemble, models[m]["rmse"], m) for m in rivals]
    return [f"On the index's RMSE the `ensemble` beats {' and '.join(texts)}, of leads "
            f"1-{len(ensemble)}.", ""]


def plume_section(plume: dict | None, manifest: dict, sources: dict,
                  plume_file: str) -> list[str]:
    """The Nino-3.4 plume's skill per lead and model, from ``plume.json`` ([] without one)."""
    if not plume:
        return []
    source, step = sources.get(PLUME, {}), frame_step(manifest)
    band = f"{plume['band_level']:.0%}"
    out = [f"## {PLUME_HEADING}", ""]
    if source.get("command"):
        out += [f"Made by {md.code(source['command'])}.", ""]
    out += [f"{md.code(plume_file)}: the {plume['index']} index ({plume['box']}: the "
            f"cos(lat)-weighted mean of {plume['cells']} water cells of region "
            f"{md.code(plume['region'])} minus its monthly climatology of the training years), "
            f"forecast from {plume['inits']} test inits {plume['first_init']}.."
            f"{plume['last_init']} (test years {spans(plume['test_years'])}), leads "
            f"1-{plume['leads']}, by `index-persistence` (the observed anomaly at the init, "
            f"held) and each model, with its {band} band calibrated per lead on the "
            "validation videos ([design.md](design.md#the-protocol)). A lead is one frame"
            + (f" ({step})." if step else "."), "", *beats_line(plume["models"])]
    for key, heading in (("rmse", "RMSE of the index (°C)"),
                         ("acc", "Anomaly correlation of the index over inits"),
                         ("coverage", f"Coverage of the index's {band} band")):
        out += [f"### {heading}", "", per_lead_table(plume["models"], key), ""]
    return out
