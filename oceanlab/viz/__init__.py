"""Plotly figure builders shared by the app and the CLI report (no Streamlit here).

Each submodule builds figures of one kind; add new ones (e.g. ``fields``, ``mission``) as
modules and re-export their builders below.
"""

from oceanlab.viz.skill import (
    MODEL_COLORS,
    cwc_per_lead,
    mission_scores,
    model_color,
    mpiw_vs_picp,
    reliability,
    rmse_per_lead,
    summary_table,
)
from oceanlab.viz.verification import (
    band_reliability,
    band_width_trade,
    brier_per_lead,
    pit_histogram,
    rank_histogram,
    reliability_per_lead,
    spread_skill,
)

__all__ = [
    "MODEL_COLORS",
    "band_reliability",
    "band_width_trade",
    "brier_per_lead",
    "cwc_per_lead",
    "mission_scores",
    "model_color",
    "mpiw_vs_picp",
    "pit_histogram",
    "rank_histogram",
    "reliability",
    "reliability_per_lead",
    "rmse_per_lead",
    "spread_skill",
    "summary_table",
]
