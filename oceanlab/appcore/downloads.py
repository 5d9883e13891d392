"""Files the pages offer for download: Datasets as NetCDF, tables as CSV, figures as HTML.

Figures are saved as stand-alone HTML (plotly.js embedded, so they open offline); their PNG
images come from ``oceanlab.viz.export``.
"""

from __future__ import annotations

import pandas as pd
import plotly.graph_objects as go
import xarray as xr


def netcdf_bytes(ds: xr.Dataset) -> bytes:
    """``ds`` as a NetCDF-4 file (h5netcdf engine)."""
    return bytes(ds.to_netcdf(engine="h5netcdf"))


def csv_bytes(table: pd.DataFrame, index: bool = True) -> bytes:
    return table.to_csv(index=index).encode()


def figure_html(fig: go.Figure) -> bytes:
    """A stand-alone HTML page of ``fig`` (plotly.js inside: it opens without a network)."""
    return fig.to_html(include_plotlyjs=True, full_html=True).encode()
