"""Streamlit-free helpers behind the app's pages; the pages wrap them in Streamlit caches and
widgets. Import the module that holds a helper (``from oceanlab.appcore import glider``):

- ``data_source``: where the ocean comes from (synthetic or NetCDF, uploads), the test videos
  cut from it, and the inits and cells a user picks in a video;
- ``model_bundle``: the bundle folder, its loaded models, its facts and stored test results;
- ``scores``: one init's forecasts, truth and per-lead scores; test results recomputed;
- ``forecast_cache``: whole-video forecasts filled chunk by chunk, the background thread that
  fills them, and their files on disk;
- ``glider``: the glider mission session, its preview and the whole-mission comparison.

Environment variables (all optional): ``OCEANLAB_BUNDLE`` (see ``model_bundle``),
``OCEANLAB_SYNTH_REGIONS`` / ``OCEANLAB_SYNTH_FRAMES`` (see ``data_source``).
"""
