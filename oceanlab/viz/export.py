"""Figures as PNG images, by kaleido. Kaleido 1.x drives a Chrome or Chromium that it finds
(choreographer's search: ``$BROWSER_PATH``, then ``chromium``, ``google-chrome``, ... on the
PATH, e.g. Debian's ``/usr/bin/chromium``); nothing here downloads a browser.
"""

from __future__ import annotations

import functools
import importlib.util

import plotly.graph_objects as go
import plotly.io as pio

PNG_WIDTH = 1100  # layout pixels; the image has PNG_SCALE times as many
PNG_SCALE = 2
DEFAULT_HEIGHT = 500


@functools.cache
def png_unavailable() -> str | None:
    """Why figures cannot be made PNG images here (no kaleido, no Chrome found), or None;
    looked up once per process."""
    if importlib.util.find_spec("kaleido") is None:
        return "PNG images need the kaleido package (pip install kaleido)"
    from choreographer.browsers.chromium import Chromium

    if Chromium.find_browser(skip_local=False) is None:
        return ("PNG images need Chrome or Chromium, which kaleido did not find: install one "
                "or set BROWSER_PATH to it")
    return None


def figure_png(fig: go.Figure, width: int = PNG_WIDTH) -> bytes:
    """``fig`` as a PNG image ``width`` layout pixels wide and as high as its layout says.
    An image shows one frame: an animated figure is drawn at the lead it opens on, without
    its play buttons and slider. RuntimeError (one line) when kaleido cannot run."""
    why = png_unavailable()
    if why:
        raise RuntimeError(why)
    still = fig.to_dict()
    still.pop("frames", None)
    still["layout"].pop("updatemenus", None)
    still["layout"].pop("sliders", None)
    height = fig.layout.height or DEFAULT_HEIGHT
    return pio.to_image(still, format="png", width=width, height=height, scale=PNG_SCALE,
                        validate=False)
