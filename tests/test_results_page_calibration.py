"""The results page's calibration section on hand-made results."""

from oceanlab.reporting.calibration_sections import (
    calibration_section,
    decomposition_section,
    targets_table,
)


def results(picp_ensemble, crps_gp):
    levels = {"0.05": [0.06, 0.05], "0.68": [0.69, 0.70], "0.95": [0.95, 0.93]}
    def model(picp, crps, coverage=levels):
        return {"rmse": [0.1, 0.2], "picp": picp, "mpiw": [0.3, 0.4], "cwc": [0.03, 0.04],
                "crps": crps, "brier": [0.05, 0.06], "coverage": coverage}
    return {"ensemble": model(picp_ensemble, [0.06, 0.09]),
            "ensemble-raw": model([0.9, 0.8], [0.07, 0.1]),
            "gp": model([0.6, 0.6], crps_gp), "gp-cal": model([0.7, 0.7], [0.2, 0.21])}


def test_targets_are_measured_and_judged():
    table = targets_table(results([0.69, 0.71], [0.2, 0.22]))
    assert "worst 0.0200 (lead 2)" in table and "| yes |" in table
    assert "0.690 - 0.710" in table
    assert "lowest: `ensemble` at 2 leads" in table
    bad = targets_table(results([0.67, 0.71], [0.05, 0.22]))
    assert "lowest: `gp` at 1 leads, `ensemble` at 1 leads | no |" in bad
    assert "0.670 - 0.710 | no |" in bad


def test_calibration_or_forecast_pairs_each_raw_model_with_its_calibrated_self():
    lines = "\n".join(decomposition_section(results([0.69, 0.71], [0.2, 0.22])))
    assert "`ensemble-raw` → `ensemble`" in lines and "`gp` → `gp-cal`" in lines
    assert "`gp-cal` → `ensemble`" in lines
    assert "| `ensemble-raw` → `ensemble` | -0.143 | -0.100 |" in lines  # CRPS 0.06 / 0.07 - 1


def test_no_calibration_section_without_a_band_level():
    assert calibration_section(results([0.69, 0.71], [0.2, 0.22]), {}, None) == []
