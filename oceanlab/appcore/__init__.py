"""Streamlit-free helpers behind the app's pages; the pages wrap them in Streamlit caches and
widgets. Import the module that holds a helper (``from oceanlab.appcore import glider``):

- ``data_source``: the app's data as a ``DataSpec`` (a bundle's own data, the synthetic
  ocean, an upload, a file in the allowed data folder), the checks on a user's file (size,
  NetCDF signature, memory, path), what a file holds, the defaults that fit it (tile, leads),
  and the inits and cells a user picks;
- ``messages``: the core's errors in the page's words (its field names, not CLI options);
- ``model_bundle``: the bundles offered (the default, the shipped ones and those of
  ``OCEANLAB_BUNDLES``), a summary of each, the loaded models of one, its facts, stored test
  results and their CSV, and whether data lie inside the range its normaliser was fitted on;
- ``scores``: one init's forecasts, truth and per-lead scores; test results recomputed;
- ``forecast_cache``: whole-video forecasts filled chunk by chunk, the background thread that
  fills them, and their files on disk;
- ``glider``: the glider mission session, its preview and the whole-mission comparison;
- ``plume``: the ENSO plume page's box check, one model's plume at a time, merged plumes and
  the init months.

Environment variables (all optional): ``OCEANLAB_BUNDLE`` and ``OCEANLAB_BUNDLES`` (see
``model_bundle``), ``OCEANLAB_SYNTH_REGIONS`` / ``OCEANLAB_SYNTH_FRAMES`` and
``OCEANLAB_DATA_DIR`` (see ``data_source``).
"""
