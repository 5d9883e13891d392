"""Download buttons shared by the pages (not a page: app.py lists the pages it shows).

Files are made only when a button is clicked (``data`` is a callable) and a click does not
rerun the page.
"""

from __future__ import annotations

import plotly.graph_objects as go
import streamlit as st

from oceanlab.appcore import downloads
from oceanlab.viz.export import figure_png, png_unavailable


def figure_buttons(fig: go.Figure, name: str, key: str, where=st) -> None:
    """Two buttons that download ``fig`` as ``name``.html (interactive) and ``name``.png;
    their keys are ``key``_html and ``key``_png. The PNG is drawn on the click (kaleido
    takes a few seconds); where it cannot be drawn the button is off and says why."""
    where.download_button(f"{name}.html", lambda: downloads.figure_html(fig),
                          file_name=f"{name}.html", mime="text/html", key=f"{key}_html",
                          on_click="ignore", icon=":material/download:",
                          help="the figure as an interactive HTML page")
    why = png_unavailable()
    where.download_button(f"{name}.png", lambda: figure_png(fig), file_name=f"{name}.png",
                          mime="image/png", key=f"{key}_png", on_click="ignore",
                          icon=":material/download:", disabled=why is not None,
                          help=why or "the figure as a PNG image (drawn when you click)")


def data_button(label: str, make, file_name: str, mime: str, key: str, where=st) -> None:
    """A button that downloads what ``make()`` returns (bytes) as ``file_name``."""
    where.download_button(label, make, file_name=file_name, mime=mime, key=key,
                          on_click="ignore", icon=":material/download:")
