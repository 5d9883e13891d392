"""Forecast explorer: one init of one test video, lead by lead, for the chosen models."""

import numpy as np
import streamlit as st

from oceanlab.appcore import data_source, downloads, scores
from oceanlab.appcore.timing import format_seconds
from oceanlab.forecast import band_edges, forecaster_errors
from oceanlab.viz.fields import cell_band_figure, forecast_maps, map_grid
from oceanlab.viz.skill import shared_groups, shared_label
from pages import common
from pages.downloads import data_button, figure_buttons

DEFAULT_MODELS = ("ensemble", "gp", "gp-iv")
PICK_KEY = "explorer_last_pick"  # (y, x, lead) of the last cell clicked on the maps
DEFER_SECONDS = 3.0  # background forecasting pauses this long after each run of the page
STD_SCALES = ("one per model", "one for all models")
STD_SCALES_KEY = "explorer_std_ranges"  # the std colour scales kept in the session

N_LEADS = common.leads()
st.title("Forecast explorer")
videos, forecasters, labels = common.videos_and_models()
STEP = common.time_step()
st.caption(f"Pick a test video and the last observed frame (the init); step through leads "
           f"1-{N_LEADS} (one {STEP.unit} each) with Play and Pause or the lead slider under "
           "the maps (they play in your browser). Click a cell on the truth map (top left) to "
           "see its band below; hover any map for its values. "
           "Coverage: green where the truth lies inside the model's 68% band (mean ± std "
           "for a Gaussian model, its calibrated band for a calibrated one), red outside; "
           "land is grey.")

left, middle, right = st.columns([2, 3, 3])
common.keep_in_range("explorer_video", 0, len(videos) - 1)
video_index = left.selectbox("Test video", range(len(videos)), format_func=labels.__getitem__,
                             key="explorer_video")
video = videos[video_index]
inits = data_source.explorer_inits(video, N_LEADS, common.first_init())
common.keep_in_range("explorer_init", int(inits[0]), int(inits[-1]))
if inits.size > 1:
    init = middle.slider("Init (last observed frame)", int(inits[0]), int(inits[-1]),
                         value=int(inits[0]), key="explorer_init")
else:  # a slider needs two values
    init = int(inits[0])
    middle.caption(f"Init: frame {init}, the only one these videos hold")
default = [m for m in DEFAULT_MODELS if m in forecasters] or list(forecasters)[:1]
chosen = right.multiselect("Models", list(forecasters), default=default, key="explorer_models")
ny, nx = video.mask.shape
common.keep_in_range("explorer_y", 0, ny - 1)
common.keep_in_range("explorer_x", 0, nx - 1)
grid = map_grid(video.mask.shape, video.lat, video.lon)
centre = data_source.default_cell(video)  # a water cell, afresh for other data or region
common.fill_defaults("explorer_cell_for", (common.source_key(), video.region),
                     {"explorer_y": centre[0], "explorer_x": centre[1]})


def cell_of(event) -> tuple[int, int, int] | None:
    """The (y, x, lead) of the cell clicked on a map (its marker's customdata), or None."""
    points = (event or {}).get("selection", {}).get("points", []) if event else []
    for point in points:
        custom = point.get("customdata")
        if isinstance(custom, dict):  # the browser sends an array as {"0": y, "1": x, ...}
            custom = [custom[k] for k in sorted(custom, key=int)]
        if custom is not None and len(custom) >= 4:
            return int(custom[0]), int(custom[1]), int(custom[3])
    return None


def background_status(names: list[str]) -> None:
    """Progress of the background forecasting of this video's other inits, per model in the
    order they are computed (the models as listed, the first first), as of this run. It is
    not polled: a fragment's timed reruns go on after the user leaves the page, and they drop
    the widget values of the other pages."""
    ready = {name: common.video_forecast(video_index, name) for name in names}
    waiting = {name: f for name, f in ready.items() if not f.complete}
    if not waiting:
        st.caption("Every init of this video is forecast: a new init shows at once.")
        return
    st.caption("Forecasting the other inits of this video in the background, "
               f"{' then '.join(waiting)}; until a model is done, a new init takes one "
               "forecast of it (the progress shown is as of the last change on this page).")
    columns = st.columns(len(waiting))
    for column, (name, forecast) in zip(columns, waiting.items(), strict=True):
        left = forecast.seconds_left()
        when = "" if left is None else f", about {format_seconds(left)} left"
        column.progress(forecast.n_computed / forecast.inits.size,
                        text=f"{name}: {forecast.n_computed}/{forecast.inits.size} inits{when}")


def explorer() -> None:
    # The background thread waits while this run and the browser's drawing of it go on.
    common.filler().defer(DEFER_SECONDS)
    forecasts = common.forecasts_at(video_index, chosen, init)
    truth = scores.truth_after(video, init, N_LEADS)
    shared = shared_groups({name: mean for name, (mean, _) in forecasts.items()})
    edges = {name: band_edges(forecaster_errors(forecasters[name]), N_LEADS)
             for name in forecasts}

    scale_column, note_column = st.columns([2, 5])
    per_model = scale_column.radio(
        "Std colour scale (fixed for this video)", STD_SCALES, horizontal=True,
        key="explorer_std_scale",
        help="from 0 to the 99th percentile of the std at the video's first and last init, "
             "over all leads") == STD_SCALES[0]
    std_ranges = std_scales(forecasts, per_model)
    # The filler runs the latest request first; ask again in the listed order, so the first
    # model (the ensemble by default) is completed first.
    common.filler().request_all([common.video_forecast(video_index, n) for n in chosen])
    if shared:
        note_column.caption("Same mean, one map and one line: " + "; ".join(
            shared_label([first] + [m for m, f in shared.items() if f == first])
            for first in dict.fromkeys(shared.values())) + ". Only their bands differ.")
    temperature_range = (float(np.nanmin(video.frames)), float(np.nanmax(video.frames)))

    cell = int(st.session_state["explorer_y"]), int(st.session_state["explorer_x"])
    last_pick = st.session_state.get(PICK_KEY)
    start = last_pick[2] if last_pick and last_pick[2] <= N_LEADS else 1
    figure = forecast_maps(
        truth, forecasts, grid, temperature_range, std_ranges, shared,
        chosen=cell if video.mask[cell] else None, edges=edges, start=start,
        titles=[f"{labels[video_index]}: init {data_source.init_label(video, init)}, "
                f"lead {k} (frame {init + k})" for k in range(1, N_LEADS + 1)])
    event = st.plotly_chart(figure, key="explorer_maps", on_select="rerun",
                            selection_mode="points")
    picked = cell_of(event)
    if picked is not None and picked != last_pick:  # the maps reopen at the clicked lead
        st.session_state[PICK_KEY] = picked
        st.session_state["explorer_y"], st.session_state["explorer_x"] = picked[:2]
        st.rerun()
    figure_buttons(figure, f"maps-video{video_index}-init{init}", "explorer_maps")
    background_status(chosen)

    st.subheader("The band at one cell")
    cell_left, cell_right, cell_note = st.columns([1, 1, 4])
    y = int(cell_left.number_input("y (row)", 0, ny - 1, key="explorer_y"))
    x = int(cell_right.number_input("x (column)", 0, nx - 1, key="explorer_x"))
    cell_note.caption("Click a cell on the truth map above, or type its row and column.")
    if not video.mask[y, x]:
        st.error(f"Cell (y={y}, x={x}) is land; pick a water cell.")
    else:
        history = video.frames[max(0, init - 9):init + 1, y, x]
        band = cell_band_figure(
            truth[:, y, x], {name: (m[:, y, x], s[:, y, x]) for name, (m, s) in forecasts.items()},
            history=history, title=f"cell {data_source.cell_label(video, y, x)}",
            shared_means=shared, edges=edges, lead_unit=STEP.units)
        st.plotly_chart(band, key="explorer_cell")
        figure_buttons(band, f"band-video{video_index}-init{init}-y{y}-x{x}", "explorer_cell")

    st.subheader("This init's error and coverage per lead")
    table = scores.init_scores(truth, forecasts, edges).pivot(index="lead", columns="model",
                                                       values=["rmse", "coverage"])
    table.columns = [f"{model} {metric}" for metric, model in table.columns]
    st.dataframe(table.round(3), key="explorer_scores")
    st.caption("rmse in °C over the water cells; coverage: share of water cells whose truth "
               "lies inside the model's 68% band (68% is nominal).")
    buttons = st.columns(3)
    data_button("forecast (NetCDF)", lambda: downloads.netcdf_bytes(
        scores.init_dataset(video, init, truth, forecasts)),
        f"forecast-video{video_index}-init{init}.nc", "application/x-netcdf",
        "explorer_forecast_nc", buttons[0])
    data_button("scores (CSV)", lambda: downloads.csv_bytes(table),
                f"scores-video{video_index}-init{init}.csv", "text/csv", "explorer_scores_csv",
                buttons[1])


def std_scales(forecasts: dict, per_model: bool) -> dict[str, tuple[float, float]]:
    """Std colour scale per model, fixed for the video: from the video's first and last
    init (all leads), per model or one over all the chosen models; kept in the session per
    data, bundle, video and models (a redraw does not recompute it)."""
    kept = st.session_state.setdefault(STD_SCALES_KEY, {})
    key = (common.source_key(), common.bundle_key(), video_index, tuple(forecasts), per_model)
    if key not in kept:
        ends = [common.forecasts_at(video_index, chosen, int(t)) for t in (inits[0], inits[-1])]
        own = {name: scores.std_scale([end[name][1] for end in ends]) for name in forecasts}
        shared_range = scores.std_scale([end[name][1] for end in ends for name in forecasts])
        kept[key] = own if per_model else {name: shared_range for name in forecasts}
    return kept[key]


if not chosen:
    st.error("Pick at least one model.")
else:
    explorer()
