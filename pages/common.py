"""Streamlit glue shared by the pages: the state a browser session keeps (its widgets' values,
its data source, its bundle), cached data, models and forecasts. Everything heavy is in
``oceanlab.appcore``.

Data are ``DataSpec``s: the session's choice on the home page (``SOURCE_KEY``), else the
chosen bundle's own data. Large shared objects (the ocean, its videos, the models, whole-video
forecasts) are ``st.cache_resource``; small derived data (manifests, what a file holds, fit
checks, one init's forecast) ``st.cache_data``.

Not a page: app.py registers the pages with ``st.navigation``, so this file is never listed.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import numpy as np
import streamlit as st
import xarray as xr
from streamlit.errors import StreamlitWidgetAlreadyInstantiatedError

from oceanlab.appcore import data_source, forecast_cache, messages, model_bundle, scores
from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data import labels
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import VideoSet
from oceanlab.registry import BundleError, read_manifest

SOURCE_KEY = "source"  # the DataSpec chosen on the home page (absent: the bundle's own data)
BUNDLE_KEY = "bundle_choice"  # the bundle picker's widget: the chosen bundle folder
LOG = logging.getLogger("oceanlab.app")


# ---- the session's state ---------------------------------------------------------------------


def keep_widget_state() -> None:
    """Keep every widget's value across pages and reruns: Streamlit drops the value of a
    widget its page does not draw, so each run hands them back as the session's own values.
    Buttons and other bool widgets (whose values cannot be set), empty values, uploads and
    selection states are left to Streamlit, and so are the widgets this run has drawn
    already. Call it at the start of every timed fragment too: a fragment's run leaves the
    values kept only under their widgets' ids, which the next page switch drops (the data
    source reset after a glider mission)."""
    for key in list(st.session_state.keys()):
        value = st.session_state[key]
        if value is None or isinstance(value, bool | dict) or _is_upload(value):
            continue
        try:
            st.session_state[key] = value
        except StreamlitWidgetAlreadyInstantiatedError:  # drawn this run: it keeps its own
            continue


def _is_upload(value) -> bool:
    items = value if isinstance(value, list) else [value]
    return any(hasattr(item, "file_id") for item in items)


def fill_defaults(owner_key: str, owner, defaults: dict) -> None:
    """Give the widgets their ``defaults`` (widget key -> value) when what they were filled
    for (``owner``, e.g. the data and region) changed, else only those not set yet. Call
    before creating the widgets, which then take no default of their own."""
    if st.session_state.get(owner_key) != owner:
        st.session_state[owner_key] = owner
        st.session_state.update(defaults)
    else:
        for key, value in defaults.items():
            st.session_state.setdefault(key, value)


def upload_limit() -> int:
    """Bytes an uploaded file may have (``server.maxUploadSize``, in MB)."""
    return int(st.get_option("server.maxUploadSize")) * 1024 * 1024


# ---- bundles ---------------------------------------------------------------------------------


def _stamp(path: Path) -> int:
    manifest = path / "manifest.json"
    return manifest.stat().st_mtime_ns if manifest.is_file() else 0


@st.cache_data(show_spinner=False, max_entries=64)
def _summary(path: str, stamp: int) -> dict:
    # ``stamp`` only keys the cache.
    return model_bundle.bundle_summary(path)


def bundle_choices() -> list[dict]:
    """The bundles a user may pick, each ``bundle_summary`` with its ``path``."""
    return [{"path": str(p), **_summary(str(p), _stamp(p))}
            for p in model_bundle.bundle_folders()]


def current_bundle() -> Path:
    """The bundle chosen in this session (default: the first offered)."""
    folders = model_bundle.bundle_folders()
    chosen = st.session_state.get(BUNDLE_KEY)
    return next((f for f in folders if str(f) == chosen), folders[0])


def bundle_key() -> tuple[str, int]:
    """(bundle folder, its manifest's mtime): a rewritten bundle gets fresh caches."""
    path = current_bundle()
    return str(path), _stamp(path)


@st.cache_data(show_spinner=False, max_entries=16)
def _manifest(path: str, stamp: int) -> dict | None:
    try:
        return read_manifest(path)
    except BundleError:
        return None


def manifest() -> dict | None:
    """The chosen bundle's manifest, None when it cannot be read (``models`` says why)."""
    return _manifest(*bundle_key())


@st.cache_resource(show_spinner="Loading the models...", max_entries=3)
def _models(path: str, stamp: int):
    # ``stamp`` only keys the cache.
    return model_bundle.load_models(path)


def models() -> model_bundle.LoadedModels | None:
    """The chosen bundle's models, or None after showing an st.error."""
    try:
        return _models(*bundle_key())
    except (BundleError, ValueError, OSError) as err:
        st.error(f"No models: {err}")
        return None


# ---- data ------------------------------------------------------------------------------------


def own_data() -> DataSpec:
    """The chosen bundle's own data (the synthetic ocean when its manifest is unreadable)."""
    found = manifest()
    return data_source.bundle_data(found) if found is not None else data_source.synthetic_spec()


def current_source() -> DataSpec:
    """The data the pages use: the session's choice, else the bundle's own data; never more
    leads than the bundle forecasts."""
    own = own_data()
    chosen = st.session_state.get(SOURCE_KEY)
    if chosen is None:
        return own
    return dataclasses.replace(chosen, leads=min(chosen.leads, own.leads))


def set_source(spec: DataSpec) -> None:
    st.session_state[SOURCE_KEY] = spec


def source_key() -> str:
    """The current source as a key (its spec's JSON): what page defaults are filled for."""
    return _key(current_source())


def reads_own_videos(spec: DataSpec) -> bool:
    """Whether ``spec`` cuts the bundle's own data into its own videos (leads aside), the
    data its stored results were computed on."""
    own = own_data()
    return dataclasses.replace(spec, leads=own.leads) == own


def is_own(spec: DataSpec) -> bool:
    """Whether ``spec`` reads the chosen bundle's own data."""
    return data_source.same_source(spec, own_data())


def leads() -> int:
    """Frames ahead of each forecast on the pages (the data's, at most the bundle's)."""
    return current_source().leads


def first_init() -> int:
    """The first init the pages offer (the last observed frame)."""
    return current_source().first


def _key(spec: DataSpec) -> str:
    return json.dumps(spec.to_dict(), sort_keys=True)


def _reading_key(spec: DataSpec) -> str:
    """The cache key of the frames alone (split and forecast window left out)."""
    return _key(dataclasses.replace(spec, split=None, leads=DEFAULT_LEADS, first=FIRST_INIT))


def _file_stamp(spec: DataSpec) -> tuple | None:
    try:
        return spec.stamp()
    except OSError:
        return None


@st.cache_resource(show_spinner="Loading the ocean...", max_entries=3)
def _ocean(reading: str, stamp: tuple | None) -> xr.Dataset:
    # ``stamp`` (a file's size and mtime) only keys the cache.
    return data_source.load_ocean(DataSpec.from_dict(json.loads(reading)))


def ocean(spec: DataSpec | None = None) -> xr.Dataset:
    """The ocean Dataset of ``spec`` (default: the current source), cached once per process;
    a first start generates the synthetic ocean under a progress bar. DataError (a
    ValueError) on bad input."""
    spec = spec or current_source()
    if data_source.needs_generating(spec):
        text = "Generating the synthetic ocean (the first start only; later starts read it)"
        bar = st.progress(0.0, text=text)
        data_source.generate_synthetic(
            spec.seed, progress=lambda done, total: bar.progress(
                done / total, text=f"{text}: step {done} of {total}"))
        bar.empty()
    return _ocean(_reading_key(spec), _file_stamp(spec))


@st.cache_resource(show_spinner=False, max_entries=6)
def _test_videos(key: str, stamp: tuple | None) -> VideoSet:
    spec = DataSpec.from_dict(json.loads(key))
    return data_source.test_videos(_ocean(_reading_key(spec), stamp), spec)


@st.cache_data(show_spinner="Checking the data against the bundle...", max_entries=32)
def _fit_problem(key: str, stamp: tuple | None, bundle: tuple[str, int]) -> str | None:
    spec = DataSpec.from_dict(json.loads(key))
    found = _manifest(*bundle)
    if found is None:
        return None
    try:
        spec.check_fits(_ocean(_reading_key(spec), stamp), DataSpec.from_manifest(found),
                        found.get("normaliser"))
    except ValueError as err:
        return str(err)
    return None


def data_problem(spec: DataSpec) -> str | None:
    """Why the pages cannot use ``spec`` with the chosen bundle (the file, its split, or a
    misfit with the bundle) in the page's words, or None."""
    try:
        ocean(spec)
        _test_videos(_key(spec), _file_stamp(spec))
        problem = _fit_problem(_key(spec), _file_stamp(spec), bundle_key())
    except ValueError as err:
        problem = str(err)
    return None if problem is None else for_page(problem, spec)


def for_page(text: str, spec: DataSpec) -> str:
    """A core message about ``spec`` in the page's words (``messages.for_page``)."""
    return messages.for_page(text, None if spec.is_synthetic else Path(spec.path).name)


@st.cache_data(show_spinner=False, max_entries=32)
def _leads_that_fit(key: str, stamp: tuple | None, most: int) -> list[int]:
    spec = DataSpec.from_dict(json.loads(key))
    return data_source.leads_that_fit(_ocean(_reading_key(spec), stamp), spec, most)


def leads_that_fit(spec: DataSpec, most: int) -> list[int]:
    """The leads 1..``most`` that ``spec``'s data and split allow (``ocean(spec)`` first)."""
    ocean(spec)
    return _leads_that_fit(_key(spec), _file_stamp(spec), most)


@st.cache_data(show_spinner=False, max_entries=32)
def _time_step(reading: str, stamp: tuple | None) -> labels.TimeStep:
    return labels.time_step(_ocean(reading, stamp)["time"].values)


def time_step(spec: DataSpec | None = None) -> labels.TimeStep:
    """The time step of ``spec``'s frames (default: the current source) in words."""
    spec = spec or current_source()
    ocean(spec)
    return _time_step(_reading_key(spec), _file_stamp(spec))


def lead_unit(spec: DataSpec | None = None) -> str | None:
    """The steps of ``spec``'s frames (default: the current source), e.g. 'months', for the
    lead axes; None when its data cannot be read."""
    try:
        return time_step(spec).units
    except ValueError:
        return None


@st.cache_data(show_spinner=False, max_entries=32)
def _misfit(reading: str, stamp: tuple | None, bundle: tuple[str, int]) -> str | None:
    found = _manifest(*bundle)
    return model_bundle.normaliser_misfit(_ocean(reading, stamp), (found or {}).get("normaliser"))


def withheld_models(spec: DataSpec | None = None) -> dict[str, str]:
    """The chosen bundle's models that cannot forecast ``spec``'s data (default: the current
    source), each with why: the normalised models where the data pass the normaliser's
    range (``model_bundle.normaliser_misfit``)."""
    spec = spec or current_source()
    loaded = models()
    if loaded is None:
        return {}
    why = _misfit(_reading_key(spec), _file_stamp(spec), bundle_key())
    if why is None:
        return {}
    return dict.fromkeys(model_bundle.normalised_models(loaded.forecasters), why)


def withheld_notice(withheld: dict[str, str]) -> str | None:
    """The notice naming the models left out and why (None when none is)."""
    if not withheld:
        return None
    names = ", ".join(f"`{name}`" for name in withheld)
    why = next(iter(withheld.values()))
    return (f"Left out on every page: {names}. {why[0].upper()}{why[1:]}, so its networks "
            "would forecast values they never saw; the other models (GP, persistence, "
            "climatology) forecast these data.")


def usable_forecasters() -> dict | None:
    """The chosen bundle's forecasters that can forecast the current data (a warning on the
    page names those left out), or None after an error (``models`` shows it)."""
    loaded = models()
    if loaded is None:
        return None
    withheld = withheld_models()
    notice = withheld_notice(withheld)
    if notice:
        st.warning(notice)
    return {name: f for name, f in loaded.forecasters.items() if name not in withheld}


def test_videos(source: DataSpec | None = None) -> VideoSet | None:
    """The test VideoSet of the chosen source, or None after showing an st.error."""
    source = source or current_source()
    problem = data_problem(source)
    if problem is not None:
        st.error(f"The data cannot be used: {problem}")
        return None
    return _test_videos(_key(source), _file_stamp(source))


@st.cache_resource(show_spinner=False)
def log_server_notes() -> None:
    """Notes for whoever runs the server, logged once per process (not shown to visitors)."""
    if data_source.data_folder() is None:
        LOG.info("Reading files on this server is off: set %s to the folder the app may "
                 "read from.", data_source.ENV_DATA_DIR)


@st.cache_data(show_spinner=False, max_entries=32)
def detect(path: str, stamp: tuple | None) -> data_source.Detected:
    """What a file holds (``data_source.detect``), to prefill the data fields."""
    return data_source.detect(path, Path(path).name)


# ---- forecasts -------------------------------------------------------------------------------

# Whole-video forecasts kept in memory; few, as each holds mean and std of every init, lead
# and cell.
MAX_VIDEO_FORECASTS = 4


@st.cache_resource
def _video_forecasts() -> dict:
    """Process-wide store of ``VideoForecast`` by (data, bundle, video, model, samples)."""
    return {}


@st.cache_resource
def filler() -> forecast_cache.BackgroundFiller:
    """The one background thread that completes whole-video forecasts."""
    return forecast_cache.BackgroundFiller()


def video_forecast(video: int, model: str, keep_samples: bool = False,
                   create: bool = True) -> forecast_cache.VideoForecast | None:
    """The whole-video forecast of (test video, model) shared by the pages, created (empty,
    or from its disk cache) when missing and ``create``; None when missing otherwise."""
    source = current_source()
    key = (_key(source), _file_stamp(source), bundle_key(), video, model, keep_samples)
    store = _video_forecasts()
    if key not in store:
        if not create:
            return None
        videos = _test_videos(_key(source), _file_stamp(source))
        loaded = _models(*bundle_key())
        cache_file = forecast_cache.forecast_cache_file(loaded.manifest, model, videos[video],
                                                        source.leads, source.first)
        with st.spinner(f"Preparing the forecasts of {model}..."):
            store[key] = forecast_cache.VideoForecast(
                loaded.forecasters[model], videos[video], leads=source.leads,
                keep_samples=keep_samples, cache_file=cache_file, first=source.first)
        while len(store) > MAX_VIDEO_FORECASTS:
            store.pop(next(iter(store)))
    return store[key]


@st.cache_data(show_spinner=False, max_entries=512)
def forecast_init(key: str, stamp: tuple | None, bundle: tuple[str, int], video: int,
                  model: str, init: int) -> tuple[np.ndarray, np.ndarray]:
    """(mean, std), each (lead, y, x), of one model at one init of one test video of the
    data ``key`` (a spec's JSON)."""
    spec = DataSpec.from_dict(json.loads(key))
    videos = _test_videos(key, stamp)
    forecaster = _models(*bundle).forecasters[model]
    return scores.forecast_init(forecaster, videos[video], init, spec.leads)


def forecasts_at(video: int, models: list[str], init: int
                 ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """One init's forecasts of several models: from the whole-video forecast where it is
    computed already, else one forecaster call (cached); then the whole video is queued for
    the background thread, so later inits of this video come at once."""
    source = current_source()
    key = (_key(source), _file_stamp(source), bundle_key())
    out = {}
    with st.spinner(f"Forecasting from frame {init}..."):
        for name in models:
            whole = video_forecast(video, name)
            out[name] = whole.at(init) or forecast_init(*key, video, name, init)
            filler().request(whole)
    return out


# ---- page helpers ----------------------------------------------------------------------------


def videos_and_models():
    """(test videos, the forecasters that can forecast them by name, video labels); stops
    the page if either is missing (``test_videos`` and ``models`` have already shown why)."""
    videos = test_videos() if models() is not None else None
    forecasters = usable_forecasters() if videos is not None else None
    if videos is None or not forecasters:
        st.stop()
    return videos, forecasters, data_source.video_labels(videos)


def keep_in_range(key: str, lo: int, hi: int) -> None:
    """Reset a widget's kept value to ``lo`` when it left [lo, hi] (e.g. after the data source
    changed to shorter videos or a smaller grid); call before creating the widget."""
    value = st.session_state.get(key)
    if value is not None and not lo <= value <= hi:
        st.session_state[key] = lo


def not_own_notice(spec: DataSpec) -> str | None:
    """The notice that ``spec`` is not the chosen bundle's own data (naming both), or None."""
    if is_own(spec):
        return None
    return (f"Not the bundle's own data: the pages read {spec.describe()}, while the bundle "
            f"'{current_bundle().name}' was trained on {own_data().describe()}.")


def source_caption() -> None:
    """The sidebar's lines on which data (its leads and time step) and bundle the pages use
    (a warning when the data is not the bundle's own)."""
    source = current_source()
    try:
        leads_words = time_step(source).leads(source.leads)
    except ValueError:  # data that cannot be read: the page says why
        leads_words = f"{source.leads} lead{'' if source.leads == 1 else 's'}"
    st.sidebar.caption(f"Data: {source.describe()}, {leads_words}  \n"
                       f"Bundle: {current_bundle().name}")
    notice = not_own_notice(source)
    if notice:
        st.sidebar.warning(notice)
