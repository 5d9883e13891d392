"""Every model has its own colour and its place beside its raw or calibrated self, in the
figures and on the results page."""

import numpy as np
import xarray as xr

from oceanlab.models import MODELS, _import_all
from oceanlab.models.calibrated import CALIBRATED_BASELINES
from oceanlab.protocol.plume import INDEX_PERSISTENCE
from oceanlab.reporting import calibration_sections
from oceanlab.viz import verification
from oceanlab.viz.skill import MODEL_COLORS, model_color


def registered() -> list[str]:
    _import_all()
    return list(MODELS)


def test_every_registered_model_and_index_persistence_has_a_fixed_colour_of_its_own():
    names = [*registered(), INDEX_PERSISTENCE]
    assert [n for n in names if n not in MODEL_COLORS] == []
    colours = [model_color(n, names).lower() for n in names]
    assert len(set(colours)) == len(names), dict(zip(names, colours, strict=True))


def test_reliability_per_lead_shows_each_raw_baseline_beside_its_calibrated_self():
    names = registered()[::-1]  # the figure's order, not the Dataset's
    levels = np.array([0.5, 0.68, 0.9])
    ds = xr.Dataset({"coverage": (("model", "lead", "level"),
                                  np.full((len(names), 2, levels.size), 0.6))},
                    coords={"model": names, "lead": [1, 2], "level": levels})
    shown = list(dict.fromkeys(t.name for t in verification.reliability_per_lead(ds).data))
    assert sorted(shown) == sorted(names)
    for cal, raw in CALIBRATED_BASELINES.items():
        assert shown.index(cal) == shown.index(raw) + 1, (raw, cal, shown)


def test_calibration_or_forecast_pairs_the_new_baselines_with_their_calibrated_selves():
    def model(crps):
        return {"crps": crps, "brier": [0.05, 0.06]}

    results = {"ensemble": model([0.06, 0.09]), "ensemble-raw": model([0.07, 0.1]),
               "damped-persistence": model([0.2, 0.3]),
               "damped-persistence-cal": model([0.1, 0.2]),
               "climatology": model([0.4, 0.4]), "climatology-cal": model([0.2, 0.4])}
    lines = "\n".join(calibration_sections.decomposition_section(results))
    assert "| `damped-persistence` → `damped-persistence-cal` | -0.500 | -0.333 |" in lines
    assert "| `climatology` → `climatology-cal` | -0.500 | 0.00 |" in lines
    assert "| `damped-persistence-cal` → `ensemble` | -0.400 | -0.550 |" in lines
