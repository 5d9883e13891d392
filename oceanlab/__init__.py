"""oceanlab: ocean temperature forecasts with confidence bounds, and glider missions on them.

Data flows one way: ``data -> forecast / metrics / registry -> models -> training, protocol``;
the planning engine works on forecasts and arrays only; ``appcore`` (the app's logic) sits on
top. See docs/design.md.
Nothing in this package imports Streamlit; the app in ``app.py`` and ``pages/`` is a thin view.
"""

__version__ = "0.1.0"
