"""oceanlab: ocean temperature forecasts with confidence bounds, and glider missions on them.

Data flows one way: ``data -> models -> forecast -> metrics -> planning -> protocol -> viz``.
Nothing in this package imports Streamlit; the app in ``app.py`` and ``pages/`` is a thin view.
"""

__version__ = "0.1.0"
