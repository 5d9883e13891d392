"""Skill figures from a results Dataset (``oceanlab.protocol.evaluation``): the paper's
figs. 3-5 and more.

Every figure has one trace per model, coloured the same way everywhere (``model_color``);
reference lines (the 68% target, the reliability diagonal) are layout shapes, not traces.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import plotly.colors
import plotly.graph_objects as go
import xarray as xr

MODEL_COLORS = {
    "ensemble": "#1f77b4",
    "ensemble-raw": "#9467bd",
    "gp": "#d62728",
    "gp-cal": "#8c564b",
    "gp-iv": "#ff7f0e",
    "persistence": "#7f7f7f",
    "persistence-cal": "#17becf",
    "climatology": "#2ca02c",
    "climatology-cal": "#00441b",
    "gp-iv-cal": "#a63603",
    "damped-persistence": "#bcbd22",
    "damped-persistence-cal": "#636300",
    "index-persistence": "#e377c2",
}
FALLBACK_COLORS = plotly.colors.qualitative.Safe
TARGET_PICP = 0.68
FIGURE_HEIGHT = 420
TABLE_METRICS = ("rmse", "mae", "crps", "picp", "mpiw", "cwc", "brier")
METRIC_LABELS = {
    "rmse": "RMSE (°C)", "mae": "MAE (°C)", "crps": "CRPS (°C)", "picp": "PICP",
    "mpiw": "MPIW (°C)", "nmpiw": "NMPIW", "cwc": "CWC", "spread": "spread (°C)",
    "brier": "Brier (band)",
}


def model_color(name: str, models: list[str] | None = None) -> str:
    """The colour of a model: fixed for the team's models, else from a fallback palette
    (by the model's position among the unknown ones in ``models``, else by a stable hash)."""
    if name in MODEL_COLORS:
        return MODEL_COLORS[name]
    others = [m for m in (models or []) if m not in MODEL_COLORS]
    index = others.index(name) if name in others else sum(map(ord, name))
    return FALLBACK_COLORS[index % len(FALLBACK_COLORS)]


def _models(ds: xr.Dataset) -> list[str]:
    return [str(m) for m in ds["model"].values]


def _layout(fig: go.Figure, title: str, xaxis: str, yaxis: str) -> go.Figure:
    """Titles, the common height and the legend in rows under the plot (at the figure's
    bottom edge), so a half-page figure keeps its plot's width for the axis."""
    fig.update_layout(title=title, xaxis_title=xaxis, yaxis_title=yaxis, height=FIGURE_HEIGHT,
                      template="plotly_white", legend=LEGEND_BELOW,
                      margin={"l": 60, "r": 20, "t": 50, "b": 50})
    return fig


def lead_title(unit: str | None = None) -> str:
    """A lead axis's title in the data's steps: 'lead (months)', or 'lead (steps ahead)'
    when the step is not known."""
    return f"lead ({unit or 'steps ahead'})"


LEGEND_BELOW = {"title": {"text": "model"}, "orientation": "h", "x": 0, "xanchor": "left",
                "yref": "container", "y": 0, "yanchor": "bottom"}


def log_axis(values: np.ndarray) -> dict:
    """A log axis (``update_xaxes`` / ``update_yaxes`` arguments) labelled at the powers of
    ten the positive finite ``values`` span, written 10^k, with unlabelled minor ticks at
    2..9 times each; spanning less than two powers, it is labelled at 1, 2 and 5 times them
    in plain numbers (0.5, 1, 2), so a label never stands for more than one value (and no
    minor tick marks a labelled value: its dash would run into the label)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values) & (values > 0)]
    if values.size == 0:
        return {"type": "log"}
    low, high = np.floor(np.log10(values.min())), np.ceil(np.log10(values.max()))
    powers = 10.0 ** np.arange(low, high + 1)
    inside = powers[(powers >= values.min()) & (powers <= values.max())]
    if inside.size >= 2:
        ticks = list(powers)
        text = [_power_of_ten(p) for p in powers]
    else:
        ticks = [d * p for p in powers for d in (1, 2, 5)]
        text = [f"{t:g}" for t in ticks]
    minor = [m for m in (d * p for p in powers for d in range(2, 10))
             if not np.isclose(ticks, m, rtol=1e-9, atol=0).any()]
    return {"type": "log", "tickvals": ticks, "ticktext": text,
            "minor": {"ticks": "outside", "tickvals": minor, "ticklen": 4, "showgrid": False}}


def _power_of_ten(value: float) -> str:
    """10^k as '1', '10' or '10<sup>k</sup>' (k as a signed integer, minus a real minus)."""
    k = int(round(np.log10(value)))
    if k in (0, 1):
        return f"{10 ** k}"
    return f"10<sup>{k}</sup>".replace("-", "−")


def shared_groups(values: dict[str, np.ndarray]) -> dict[str, str]:
    """Models whose arrays equal an earlier model's (NaN equal to NaN, 1e-6 relative):
    model -> that earlier model. E.g. ``ensemble-raw`` -> ``ensemble``, whose means are one."""
    shared: dict[str, str] = {}
    names = list(values)
    for i, name in enumerate(names):
        for first in names[:i]:
            if first in shared:
                continue
            a, b = np.asarray(values[first]), np.asarray(values[name])
            if a.shape == b.shape and np.allclose(a, b, rtol=1e-6, atol=0, equal_nan=True):
                shared[name] = first
                break
    return shared


def shared_label(names: list[str]) -> str:
    """One legend name for models drawn as one line: 'gp', or 'gp = gp-iv (shared mean)'."""
    return names[0] if len(names) == 1 else " = ".join(names) + " (shared mean)"


MEAN_ONLY_METRICS = ("rmse", "mae")


def _per_lead(ds: xr.Dataset, metric: str, values: xr.DataArray | None = None) -> go.Figure:
    """One line per model of ``metric`` against lead (``values``: what to draw, default the
    metric itself). For a metric of the mean alone (RMSE, MAE), models with the same mean
    draw one line, named after all of them."""
    fig = go.Figure()
    models = _models(ds)
    values = ds[metric] if values is None else values
    shared = {}
    if metric in MEAN_ONLY_METRICS:
        shared = shared_groups({m: np.stack([ds[k].sel(model=m).values for k in
                                             MEAN_ONLY_METRICS if k in ds]) for m in models})
    for model in models:
        if model in shared:
            continue
        name = shared_label([model] + [m for m, first in shared.items() if first == model])
        fig.add_trace(go.Scatter(
            x=ds["lead"].values, y=values.sel(model=model).values, name=name,
            mode="lines+markers", line={"color": model_color(model, models)},
            customdata=ds[metric].sel(model=model).values,
            hovertemplate=f"{name}<br>lead %{{x}}<br>{metric} %{{customdata:.4g}}<extra></extra>",
        ))
    fig.update_xaxes(dtick=1)
    return fig


def rmse_per_lead(ds: xr.Dataset, lead_unit: str | None = None) -> go.Figure:
    """Paper fig. 3: RMSE (degC) against lead, one line per model (one per shared mean);
    ``lead_unit``: the data's steps, e.g. 'months' (``lead_title``)."""
    return _layout(_per_lead(ds, "rmse"), "Prediction error per lead", lead_title(lead_unit),
                   METRIC_LABELS["rmse"])


CWC_SPREAD = 100.0  # the CWC axis spans at most this factor above the typical model's top


def cwc_ceiling(ds: xr.Dataset) -> float | None:
    """Top of the CWC axis: ``CWC_SPREAD`` x the median over models of each model's largest
    CWC, when some model goes above it (else None: every value fits)."""
    tops = ds["cwc"].max("lead").values
    tops = tops[np.isfinite(tops) & (tops > 0)]
    if tops.size == 0:
        return None
    ceiling = float(np.median(tops)) * CWC_SPREAD
    return ceiling if tops.max() > ceiling else None


def cwc_per_lead(ds: xr.Dataset, lead_unit: str | None = None) -> go.Figure:
    """Paper fig. 4: CWC against lead on a log axis (an under-covering band costs
    e^(50 * gap)). Values above ``cwc_ceiling`` are drawn at the ceiling as triangles (the
    real value in the hover, each such model's largest in a note on the ceiling line), so one
    model far off the scale does not squash the others. ``lead_unit``: as ``rmse_per_lead``."""
    ceiling = cwc_ceiling(ds)
    values = ds["cwc"] if ceiling is None else ds["cwc"].clip(max=ceiling)
    fig = _per_lead(ds, "cwc", values)
    if ceiling is not None:
        off = []
        for trace in fig.data:
            real = np.asarray(trace.customdata, dtype=float)
            over = real > ceiling
            if over.any():
                off.append(f"{trace.name} up to {np.nanmax(real):.3g}")
                trace.marker = {"symbol": np.where(over, "triangle-up", "circle").tolist(),
                                "size": np.where(over, 11, 6).tolist()}
        fig.add_hline(y=ceiling, line_dash="dot", line_color="grey")
        fig.add_annotation(text="▲ off the scale: " + ", ".join(off), showarrow=False,
                           xref="paper", x=1, xanchor="right", yanchor="top",
                           y=float(np.log10(ceiling)))  # annotations on a log axis: log10
        floor = float(np.nanmin(values.where(values > 0).values))
        fig.update_yaxes(range=[np.log10(floor) - 0.3, np.log10(ceiling) + 0.3])
    fig = _layout(fig, "Coverage width criterion per lead (smaller is better)",
                  lead_title(lead_unit), METRIC_LABELS["cwc"])
    fig.update_yaxes(**log_axis(values.values))
    return fig


def mpiw_vs_picp(ds: xr.Dataset) -> go.Figure:
    """Paper fig. 5: mean band width (degC) against coverage, marker size growing with lead,
    with the 68% target as a vertical line."""
    fig = go.Figure()
    models = _models(ds)
    leads = ds["lead"].values
    sizes = 6 + 14 * (leads - leads.min()) / max(leads.max() - leads.min(), 1)
    for model in models:
        row = ds.sel(model=model)
        fig.add_trace(go.Scatter(
            x=row["picp"].values, y=row["mpiw"].values, name=model, mode="lines+markers",
            marker={"size": sizes, "color": model_color(model, models)},
            line={"color": model_color(model, models), "width": 1}, customdata=leads,
            hovertemplate=(f"{model}<br>lead %{{customdata}}<br>PICP %{{x:.3f}}"
                           "<br>MPIW %{y:.3f} °C<extra></extra>"),
        ))
    fig.add_vline(x=TARGET_PICP, line_dash="dash", line_color="black",
                  annotation_text="68%", annotation_position="top")
    return _layout(fig, "Band width against coverage (marker size: lead)", "PICP",
                   METRIC_LABELS["mpiw"])


def pooled_coverage(ds: xr.Dataset) -> xr.DataArray:
    """Coverage per (model, level) over all leads, weighted by the scored cells when known."""
    if "count" in ds:
        weights = ds["count"].fillna(0)
        return (ds["coverage"] * weights).sum("lead") / weights.sum("lead")
    return ds["coverage"].mean("lead")


def reliability(ds: xr.Dataset, lead: int | None = None,
                models: list[str] | None = None) -> go.Figure:
    """Reliability diagram: observed against nominal coverage of each model's own central
    intervals (normal for a Gaussian forecast, calibrated for a calibrated one), at one
    ``lead`` or pooled over leads, with the diagonal; ``models`` (default all) picks e.g. a
    model raw and calibrated (``oceanlab.viz.verification.reliability_per_lead`` shows every
    lead)."""
    observed = pooled_coverage(ds) if lead is None else ds["coverage"].sel(lead=lead)
    everyone = _models(ds)
    chosen = everyone if models is None else [m for m in models if m in everyone]
    fig = go.Figure()
    for model in chosen:
        fig.add_trace(go.Scatter(
            x=ds["level"].values, y=observed.sel(model=model).values, name=model,
            mode="lines+markers", line={"color": model_color(model, everyone)},
            hovertemplate=f"{model}<br>nominal %{{x:.2f}}<br>observed %{{y:.3f}}<extra></extra>",
        ))
    fig.add_shape(type="line", x0=0, y0=0, x1=1, y1=1, line={"dash": "dash", "color": "black"})
    fig.update_xaxes(range=[0, 1])
    fig.update_yaxes(range=[0, 1])
    which = "all leads" if lead is None else f"lead {lead}"
    return _layout(fig, f"Reliability ({which})", "nominal coverage", "observed coverage")


def summary_table(ds: xr.Dataset, leads: tuple[int, ...] | None = None,
                  metrics: tuple[str, ...] = TABLE_METRICS) -> pd.DataFrame:
    """Model x (metric, lead) table of the chosen metrics at the chosen leads (those present;
    default: the first, middle and last lead of ``ds``)."""
    present = [int(k) for k in ds["lead"].values]
    if leads is None:
        leads = sorted({present[0], present[max(len(present) // 2 - 1, 0)], present[-1]})
    leads = tuple(int(k) for k in leads if k in present)
    columns, values = [], []
    for metric in (m for m in metrics if m in ds):
        for k in leads:
            columns.append((METRIC_LABELS.get(metric, metric), k))
            values.append(ds[metric].sel(lead=k).values)
    return pd.DataFrame(np.array(values).T, index=pd.Index(_models(ds), name="model"),
                        columns=pd.MultiIndex.from_tuples(columns, names=["metric", "lead"]))


def mission_scores(missions: xr.Dataset) -> go.Figure:
    """Score as a share of perfect knowledge per model (``ratio_mean`` with ``ratio_sem``
    error bars over the first dim); one bar group per value of any second dim (planner)."""
    mean = missions["ratio_mean"]
    first, *rest = mean.dims
    labels = [str(v) for v in mean[first].values]
    sem = missions["ratio_sem"] if "ratio_sem" in missions else None
    groups = [None] if not rest else [str(v) for v in mean[rest[0]].values]
    fig = go.Figure()
    for g, group in enumerate(groups):
        pick = {d: 0 for d in rest[1:]} | ({} if group is None else {rest[0]: g})
        y = mean.isel(pick).values
        err = None if sem is None else sem.transpose(*mean.dims).isel(pick).values
        colors = ([model_color(m, labels) for m in labels] if len(groups) == 1
                  else FALLBACK_COLORS[g % len(FALLBACK_COLORS)])
        fig.add_trace(go.Bar(
            x=labels, y=y, name=group or "score", marker_color=colors,
            error_y=None if err is None else {"type": "data", "array": err, "visible": True},
        ))
    fig.add_hline(y=1.0, line_dash="dot", line_color="black", annotation_text="perfect knowledge")
    _layout(fig, "Mission score as a share of perfect knowledge (mean ± SEM)", first,
            "score / perfect-knowledge score")
    fig.update_layout(barmode="group", showlegend=len(groups) > 1,
                      legend_title_text=rest[0] if rest else "")
    return fig
