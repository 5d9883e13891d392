"""A self-contained HTML skill report: the figures of ``oceanlab.viz.skill``, the verification
figures of ``oceanlab.viz.verification`` (when the results hold them) and a table.

The plotly library is inlined once (with the first figure), so the page opens offline.
An optional mission section shows each model's glider score as a share of perfect knowledge,
an optional plume section the Nino-3.4 plume (``oceanlab.protocol.plume``) with its files.
"""

from __future__ import annotations

import html
import json
from collections.abc import Sequence
from pathlib import Path

import xarray as xr

from oceanlab import atomic
from oceanlab.planning import forecast_blind
from oceanlab.protocol.missions import summary_dataset
from oceanlab.protocol.plume import (
    INDEX_PERSISTENCE,
    describe_plume,
    plume_scores,
    plume_table,
    strongest_init,
)
from oceanlab.viz import mission, skill, verification
from oceanlab.viz import plume as plume_figures

MISSION_FILES = ("missions.nc", "missions.json")
PLUME_FILES = {"csv": "plume.csv", "scores": "plume-scores.csv", "netcdf": "plume.nc"}

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 2em; }
table.skill { border-collapse: collapse; font-size: 0.9em; }
table.skill th, table.skill td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; }
.note { color: #555; font-size: 0.9em; }
.scroll { overflow-x: auto; }
"""

_METRICS_NOTE = (
    "Scored on water cells of every init from frame {first_init}, leads 1-{leads}. "
    "RMSE, MAE, CRPS and MPIW in °C. PICP: fraction of true values inside the forecast's own "
    "68% band (mean ± std for a Gaussian forecast, the calibrated band for a calibrated one). "
    "NMPIW: MPIW divided by the normaliser range ({scale:.3g} °C). "
    "CWC = NMPIW (1 + g e<sup>-50 (PICP - 0.68)</sup>), g = 1 if PICP &lt; 0.68. "
    "Coverage: of each forecast's own central intervals (the exact normal quantile for a "
    "Gaussian forecast, 68% → z = 0.994). CRPS: of each forecast's own distribution. "
    "Brier: of the forecast probability of the band event (the glider's band)."
)


def load_missions(source: str | Path) -> xr.Dataset:
    """Mission results from a folder (``missions.nc`` or ``missions.json``) or a file.

    JSON may be ``oceanlab mission``'s summary, xarray's ``to_dict()`` layout,
    ``{model: {planner: {var: value}}}`` or
    ``{model: {var: value}}``; the Dataset needs ``ratio_mean`` (``ratio_sem`` optional).
    """
    path = Path(source)
    if path.is_dir():
        found = [path / f for f in MISSION_FILES if (path / f).is_file()]
        if not found:
            raise FileNotFoundError(f"{path} holds neither of {MISSION_FILES}")
        path = found[0]
    if not path.is_file():
        raise FileNotFoundError(f"no mission results at {path}")
    if path.suffix == ".json":
        ds = _missions_from_json(json.loads(path.read_text()))
    else:
        with xr.open_dataset(path) as opened:
            ds = opened.load()
    if "ratio_mean" not in ds:
        raise ValueError(f"{path} has no ratio_mean variable (it has {sorted(ds.data_vars)})")
    return ds


def _missions_from_json(data: dict) -> xr.Dataset:
    if "data_vars" in data:
        return xr.Dataset.from_dict(data)
    if "summary" in data:  # oceanlab mission's missions.json
        return summary_dataset(data)
    models = list(data)
    first = data[models[0]]
    if isinstance(next(iter(first.values())), dict):  # {model: {planner: {var: value}}}
        return summary_dataset({"summary": data})
    names = list(first)
    return xr.Dataset({v: ("model", [data[m].get(v) for m in models]) for v in names},
                      coords={"model": models})


def _figure_html(fig, first: bool) -> str:
    return fig.to_html(full_html=False, include_plotlyjs=first,
                       default_height=f"{skill.FIGURE_HEIGHT}px")


def plume_section(ds: xr.Dataset, files: Sequence[str] = (), first: bool = False) -> list[str]:
    """The ENSO plume's part of the report: what it holds, its scores per lead, the plume
    from the init with the largest observed anomaly, the skill per lead and links to
    ``files`` (names beside the report). ``first``: this section's figure inlines plotly."""
    tables = "".join(
        f"<h3>{html.escape(label)}</h3><div class=\"scroll\">"
        + plume_figures.skill_table(ds, metric).to_html(
            classes="skill", float_format=lambda x: f"{x:.3g}", na_rep="–", border=0,
            index_names=False)
        + "</div>" for metric, label in plume_figures.SKILL_PANELS)
    links = " · ".join(f"<a href=\"{html.escape(f)}\">{html.escape(f)}</a>" for f in files)
    parts = [f"<h2>ENSO plume: the {html.escape(ds.attrs['index'])} index</h2>",
             f"<p class=\"note\">{html.escape(describe_plume(ds))} "
             f"<code>{INDEX_PERSISTENCE}</code> holds the observed anomaly at the init.</p>",
             tables,
             "<p class=\"note\">Per lead (frames ahead), over every test init: RMSE of the "
             "forecast index (°C), anomaly correlation (– for a forecast without variance) "
             "and the share of observed values inside the calibrated 68% band.</p>",
             f"<p class=\"note\">Downloads: {links}</p>" if links else "",
             _figure_html(plume_figures.plume(ds, strongest_init(ds)), first),
             _figure_html(plume_figures.plume_skill(ds), False)]
    return [p for p in parts if p]


def build_report(results: xr.Dataset, missions: xr.Dataset | None = None,
                 title: str = "oceanlab skill report", plume: xr.Dataset | None = None,
                 plume_files: Sequence[str] = ()) -> str:
    """The report as one HTML page (a string); with ``plume`` (``nino34_plume``'s Dataset)
    its section last, linking ``plume_files``."""
    figures = [
        ("Prediction error (paper fig. 3)", skill.rmse_per_lead(results)),
        ("Coverage width criterion (paper fig. 4)", skill.cwc_per_lead(results)),
        ("Band width against coverage (paper fig. 5)", skill.mpiw_vs_picp(results)),
    ]
    if "coverage" in results:
        figures.append(("Reliability diagram", skill.reliability(results)))
    if "pit" in results:
        figures += [
            ("Reliability per lead, raw and calibrated",
             verification.reliability_per_lead(results)),
            ("Band width against the central 68% interval",
             verification.band_width_trade(results)),
            ("PIT histogram", verification.pit_histogram(results)),
            ("Spread against skill", verification.spread_skill(results)),
            ("Brier score of the band event", verification.brier_per_lead(results)),
            ("Reliability of the band event", verification.band_reliability(results)),
        ]
    if "ranks" in results:
        figures.append(("Rank histogram", verification.rank_histogram(results)))
    if missions is not None:
        figures.append(("Glider missions (paper fig. 6)",
                        mission.benchmark_figure(missions,
                                                 forecast_blind(missions["planner"].values))
                        if "planner" in missions.dims
                        else skill.mission_scores(missions)))
    attrs = results.attrs
    info = ", ".join(f"{k}: {html.escape(str(attrs[k]))}"
                     for k in ("data", "split", "n_videos", "n_inits") if attrs.get(k) not in
                     (None, ""))
    note = _METRICS_NOTE.format(first_init=attrs.get("first_init", 10),
                                leads=int(results["lead"].max()),
                                scale=float(attrs.get("scale", float("nan"))))
    table = skill.summary_table(results).to_html(
        classes="skill", float_format=lambda x: f"{x:.4g}", na_rep="–", border=0)
    parts = [
        "<!DOCTYPE html>", "<html lang=\"en\">", "<head>", "<meta charset=\"utf-8\">",
        f"<title>{html.escape(title)}</title>", f"<style>{_STYLE}</style>", "</head>", "<body>",
        f"<h1>{html.escape(title)}</h1>",
        f"<p class=\"note\">{info}</p>" if info else "",
        "<h2>Summary</h2>", f"<div class=\"scroll\">{table}</div>", f"<p class=\"note\">{note}</p>",
    ]
    for i, (heading, fig) in enumerate(figures):
        parts += [f"<h2>{html.escape(heading)}</h2>", _figure_html(fig, first=i == 0)]
    if plume is not None:
        parts += plume_section(plume, plume_files, first=not figures)
    parts += ["</body>", "</html>"]
    return "\n".join(p for p in parts if p)


def plume_paths(out: str | Path) -> dict[str, Path]:
    """The plume's files beside the report ``out``: e.g. report-plume.csv (one row per model,
    init and lead), report-plume-scores.csv, report-plume.nc (the Dataset)."""
    out = Path(out)
    return {kind: out.with_name(f"{out.stem}-{name}") for kind, name in PLUME_FILES.items()}


def write_report(out: str | Path, results: xr.Dataset, missions: xr.Dataset | None = None,
                 title: str = "oceanlab skill report", plume: xr.Dataset | None = None) -> Path:
    """Write ``build_report`` to ``out`` (an .html file); with ``plume``, its files first
    (``plume_paths``), which the report links."""
    out = Path(out)
    files = plume_paths(out) if plume is not None else {}
    if plume is not None:
        atomic.write_text(files["csv"], plume_table(plume).to_csv(index=False))
        atomic.write_text(files["scores"], plume_scores(plume).to_csv(index=False))
        atomic.write_bytes(files["netcdf"], bytes(plume.to_netcdf(engine="h5netcdf")))
    atomic.write_text(out, build_report(results, missions, title, plume,
                                        [p.name for p in files.values()]))
    return out
