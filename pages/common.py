"""Streamlit glue shared by the pages: cached data, models and forecasts, and the choice of
data source kept in ``st.session_state``. Everything heavy is in ``oceanlab.appcore``.

Not a page: app.py registers the pages with ``st.navigation``, so this file is never listed.
"""

from __future__ import annotations

import numpy as np
import streamlit as st

from oceanlab.appcore import data_source, forecast_cache, model_bundle, scores
from oceanlab.constants import DEFAULT_LEADS
from oceanlab.registry import BundleError

SOURCE_KEY = "source"


def current_source() -> data_source.DataSource:
    """The data source chosen on the home page (default: the embedded synthetic ocean)."""
    return st.session_state.get(SOURCE_KEY, data_source.DataSource())


def set_source(source: data_source.DataSource) -> None:
    st.session_state[SOURCE_KEY] = source


@st.cache_resource(show_spinner="Loading the ocean...", max_entries=3)
def _ocean(path: str | None, tile: int, size: tuple):
    # ``size`` (the reduced synthetic size) only keys the cache.
    return data_source.load_ocean(data_source.DataSource(path, tile))


def ocean(source: data_source.DataSource):
    """The ocean Dataset of ``source`` (cached once per process); ValueError on bad input."""
    return _ocean(source.path, source.tile, data_source.synthetic_size())


@st.cache_resource(show_spinner=False, max_entries=3)
def _test_videos(path: str | None, tile: int, size: tuple):
    return data_source.test_videos(_ocean(path, tile, size))


def test_videos(source: data_source.DataSource | None = None):
    """The test VideoSet of the chosen source, or None after showing an st.error."""
    source = source or current_source()
    try:
        return _test_videos(source.path, source.tile, data_source.synthetic_size())
    except ValueError as err:
        st.error(f"The data source cannot be used: {err}")
        return None


def bundle_key() -> tuple[str, int]:
    """(bundle folder, its manifest's mtime): a rewritten bundle gets fresh caches."""
    path = model_bundle.bundle_path()
    manifest = path / "manifest.json"
    return str(path), manifest.stat().st_mtime_ns if manifest.is_file() else 0


@st.cache_resource(show_spinner="Loading the models...", max_entries=2)
def _models(path: str, stamp: int):
    # ``stamp`` only keys the cache.
    return model_bundle.load_models(path)


def models() -> model_bundle.LoadedModels | None:
    """The bundle's models, or None after showing an st.error."""
    try:
        return _models(*bundle_key())
    except (BundleError, ValueError, OSError) as err:
        st.error(f"No models: {err}")
        return None


# Whole-video forecasts kept in memory; few, as each holds mean and std of every init, lead
# and cell.
MAX_VIDEO_FORECASTS = 4


@st.cache_resource
def _video_forecasts() -> dict:
    """Process-wide store of ``VideoForecast`` by (source, bundle, video, model, samples)."""
    return {}


@st.cache_resource
def filler() -> forecast_cache.BackgroundFiller:
    """The one background thread that completes whole-video forecasts."""
    return forecast_cache.BackgroundFiller()


def _video_key(video: int, model: str, keep_samples: bool) -> tuple:
    source = current_source()
    return (source.path, source.tile, data_source.synthetic_size(), bundle_key(), video, model,
            keep_samples)


def video_forecast(video: int, model: str, keep_samples: bool = False,
                   create: bool = True) -> forecast_cache.VideoForecast | None:
    """The whole-video forecast of (test video, model) shared by the pages, created (empty,
    or from its disk cache) when missing and ``create``; None when missing otherwise."""
    key = _video_key(video, model, keep_samples)
    store = _video_forecasts()
    if key not in store:
        if not create:
            return None
        source = current_source()
        videos = _test_videos(source.path, source.tile, data_source.synthetic_size())
        loaded = _models(*bundle_key())
        cache_file = forecast_cache.forecast_cache_file(loaded.manifest, model, videos[video],
                                                        DEFAULT_LEADS)
        with st.spinner(f"Preparing the forecasts of {model}..."):
            store[key] = forecast_cache.VideoForecast(loaded.forecasters[model], videos[video],
                                                      keep_samples=keep_samples,
                                                      cache_file=cache_file)
        while len(store) > MAX_VIDEO_FORECASTS:
            store.pop(next(iter(store)))
    return store[key]


@st.cache_data(show_spinner=False, max_entries=512)
def forecast_init(path: str | None, tile: int, size: tuple, bundle: tuple[str, int],
                  video: int, model: str, init: int) -> tuple[np.ndarray, np.ndarray]:
    """(mean, std), each (lead, y, x), of one model at one init of one test video."""
    videos = _test_videos(path, tile, size)
    forecaster = _models(*bundle).forecasters[model]
    return scores.forecast_init(forecaster, videos[video], init)


def forecasts_at(video: int, models: list[str], init: int
                 ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """One init's forecasts of several models: from the whole-video forecast where it is
    computed already, else one forecaster call (cached); then the whole video is queued for
    the background thread, so later inits of this video come at once."""
    source = current_source()
    key = (source.path, source.tile, data_source.synthetic_size(), bundle_key())
    out = {}
    with st.spinner(f"Forecasting from frame {init}..."):
        for name in models:
            whole = video_forecast(video, name)
            out[name] = whole.at(init) or forecast_init(*key, video, name, init)
            filler().request(whole)
    return out


def videos_and_models():
    """(test videos, forecasters by name, video labels); stops the page if either is missing
    (``test_videos`` and ``models`` have already shown why)."""
    videos = test_videos()
    loaded = models()
    if videos is None or loaded is None:
        st.stop()
    return videos, loaded.forecasters, data_source.video_labels(videos)


def keep_in_range(key: str, lo: int, hi: int) -> None:
    """Reset a widget's kept value to ``lo`` when it left [lo, hi] (e.g. after the data source
    changed to shorter videos or a smaller grid); call before creating the widget."""
    value = st.session_state.get(key)
    if value is not None and not lo <= value <= hi:
        st.session_state[key] = lo


def source_caption() -> None:
    """One line in the sidebar saying which data and bundle the pages use."""
    st.sidebar.caption(f"Data: {current_source().describe()}  \n"
                       f"Bundle: `{model_bundle.bundle_path()}`")
