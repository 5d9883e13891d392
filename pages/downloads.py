"""Download buttons shared by the pages (not a page: app.py lists the pages it shows).

Files are made only when a button is clicked (``data`` is a callable) and a click does not
rerun the page.
"""

from __future__ import annotations

import plotly.graph_objects as go
import streamlit as st

from oceanlab.appcore import downloads


def figure_button(fig: go.Figure, name: str, key: str, where=st) -> None:
    """A button that downloads ``fig`` as ``name``.html."""
    where.download_button(f"{name}.html", lambda: downloads.figure_html(fig),
                          file_name=f"{name}.html", mime="text/html", key=key,
                          on_click="ignore", icon=":material/download:",
                          help="the figure as an interactive HTML page (PNG would need the "
                               "kaleido package, which is not installed)")


def data_button(label: str, make, file_name: str, mime: str, key: str, where=st) -> None:
    """A button that downloads what ``make()`` returns (bytes) as ``file_name``."""
    where.download_button(label, make, file_name=file_name, mime=mime, key=key,
                          on_click="ignore", icon=":material/download:")
