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

__all__ = [
    "MODEL_COLORS",
    "cwc_per_lead",
    "mission_scores",
    "model_color",
    "mpiw_vs_picp",
    "reliability",
    "rmse_per_lead",
    "summary_table",
]
