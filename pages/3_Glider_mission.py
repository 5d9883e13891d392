"""Glider mission: a glider replans every step on a fresh forecast to stay in a temperature
band; it runs live, one step per tick, beside a glider with perfect knowledge."""

import numpy as np
import streamlit as st

from oceanlab.appcore import data_source, downloads, glider
from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN
from oceanlab.data.labels import glider_pace, time_step
from oceanlab.planning import PLANNERS, forecast_blind
from oceanlab.planning.world import DEFAULT_DEPTH
from oceanlab.viz.fields import map_grid
from oceanlab.viz.mission import (
    benchmark_figure,
    comparison_bars,
    mission_figure,
    score_trace_figure,
)
from pages import common
from pages.downloads import data_button, figure_buttons

SESSION_KEY = "glider"
COMPARE_KEY = "glider_comparison"
TICK_SECONDS = 0.3
SLOW_STEP_SECONDS = 1.0  # steps slower than this get a spinner naming the step

st.title("Glider mission")
st.caption("Score: one point per step landing on a cell not visited before whose TRUE "
           "temperature is inside [Tmin, Tmax]. The planner sees only the forecast made "
           "from the frames observed so far. Perfect knowledge, the yardstick, is the exact "
           "planner on the true future frames, from the same start.")
videos, forecasters, labels = common.videos_and_models()

row1 = st.columns([3, 2, 2, 1, 1, 2])
common.keep_in_range("glider_video", 0, len(videos) - 1)
video_index = row1[0].selectbox("Test video", range(len(videos)),
                                format_func=labels.__getitem__, key="glider_video")
model_names = list(forecasters)
model = row1[1].selectbox("Model", model_names, key="glider_model",
                          index=model_names.index("ensemble") if "ensemble" in model_names else 0)
planner = row1[2].selectbox("Planner", PLANNERS, key="glider_planner")
video = videos[video_index]
depth = min(DEFAULT_DEPTH, common.leads())  # a plan reaches no further than the forecast
first = common.first_init()
band_lo, band_hi, band_from_data = glider.default_band(video, depth, first)
centre_y, centre_x = data_source.default_cell(video)
# The band and the start cell are filled afresh for other data or another region.
common.fill_defaults("glider_defaults_for", (common.source_key(), video.region), {
    "glider_tmin": float(band_lo), "glider_tmax": float(band_hi), "glider_y": centre_y,
    "glider_x": centre_x})
tmin = row1[3].number_input("Tmin (°C)", step=0.1, format="%.2f", key="glider_tmin")
tmax = row1[4].number_input("Tmax (°C)", step=0.1, format="%.2f", key="glider_tmax")
if band_from_data and (tmin, tmax) == (band_lo, band_hi):
    st.caption(f"This video never reaches the default band {DEFAULT_TMIN:g}–{DEFAULT_TMAX:g} "
               f"°C; the band starts at the 40th–60th percentile of its temperatures.")
lo_sims, hi_sims = glider.SIMULATIONS_RANGE
simulations = row1[5].number_input(
    "MCTS budget (simulations)", value=2000, step=100, key="glider_sims",
    disabled=planner not in glider.MCTS_PLANNERS, help=f"{lo_sims}..{hi_sims}")
ny, nx = video.mask.shape
grid = map_grid(video.mask.shape, video.lat, video.lon)
STEP = time_step(video.times)
pace = glider_pace(video.lat, video.lon, STEP)
if pace:
    st.caption(pace)
row2 = st.columns([2, 1, 1, 1, 3])
start_mode = row2[0].radio("Start cell", ("random", "chosen"), horizontal=True,
                           key="glider_start_mode")
start_y = row2[1].number_input("start y", step=1, key="glider_y",
                               disabled=start_mode == "random", help=f"row, 0..{ny - 1}")
start_x = row2[2].number_input("start x", step=1, key="glider_x",
                               disabled=start_mode == "random", help=f"column, 0..{nx - 1}")
lo_seed, hi_seed = glider.SEED_RANGE
seed = row2[3].number_input("seed", value=0, step=1, key="glider_seed",
                            help=f"{lo_seed}..{hi_seed}")
show_perfect = row2[4].checkbox("Draw perfect knowledge's path", value=True,
                                key="glider_show_perfect")

start = None if start_mode == "random" else (start_y, start_x)
problems = glider.input_errors(
    video, tmin=tmin, tmax=tmax, start=start, seed=seed, depth=depth, first=first,
    simulations=simulations if planner in glider.MCTS_PLANNERS else None)


def draw(view: dict, status: str, note: str = "", config=None) -> None:
    """Metrics, the map and the running scores of a mission view (``GliderSession.view``)."""
    metrics = st.columns(4)
    metrics[0].metric("Step", f"{view['step']} / {view['total_steps']}", border=True)
    metrics[1].metric("Score", view["score"], border=True)
    metrics[2].metric("Perfect knowledge", view["perfect_score"], border=True)
    share = f"{view['score'] / view['perfect_score']:.0%}" if view["perfect_score"] else "–"
    metrics[3].metric("Score / perfect knowledge", share, border=True)  # short: a metric cuts
    start_cell = tuple(int(v) for v in view["path"][0])
    if config is not None:
        st.caption(f"Mission {status}: {config.planner} on {config.model}, start "
                   f"{data_source.cell_label(video, *start_cell)}." + (f" {note}" if note else ""))
    when = STEP.date(video.times[view["frame"]])  # '2015-07' for a monthly frame
    title = f"frame {view['frame']} ({when}), step {view['step']} of {view['total_steps']}"
    figure = mission_figure(
        view["field"], view["band_probability"], float(tmin), float(tmax), view["path"],
        view["planned"], view["perfect_path"] if show_perfect else None, grid, title=title)
    st.plotly_chart(figure, key="glider_map")
    if len(view["running"]) and status != "running":  # one chart less per live tick
        trace = score_trace_figure(view["running"], view["perfect"])
        st.plotly_chart(trace, key="glider_scores")
        buttons = st.columns(3)
        figure_buttons(figure, f"glider-map-video{video_index}", "glider_map", buttons[0])
        figure_buttons(trace, f"glider-scores-video{video_index}", "glider_scores",
                       buttons[1])


def field_only() -> None:
    """The map of the video's first mission frame, with no mission (inputs to fix first)."""
    fig = mission_figure(video.frames[first], None, float(tmin), float(tmax),
                         np.empty((0, 2), dtype=int), grid=grid,
                         title=f"frame {first}: fix the inputs above to plan a mission")
    st.plotly_chart(fig, key="glider_map")


def mission_page() -> None:
    config = glider.GliderConfig(
        video=video_index, model=model, planner=planner, tmin=float(tmin), tmax=float(tmax),
        simulations=int(simulations), start=None if start is None else (int(start_y),
                                                                       int(start_x)),
        seed=int(seed), depth=depth, first=first)
    buttons = st.columns([1, 1, 1, 1, 3])
    start_clicked = buttons[0].button("Start", key="glider_start", type="primary",
                                      icon=":material/play_arrow:")
    pause_clicked = buttons[1].button("Pause", key="glider_pause", icon=":material/pause:")
    step_clicked = buttons[2].button("Step", key="glider_step", icon=":material/skip_next:")
    reset_clicked = buttons[3].button("Reset", key="glider_reset", icon=":material/restart_alt:")

    session = st.session_state.get(SESSION_KEY)
    if session is not None and session.config != config:  # new settings: a new mission
        session = None
        st.session_state.pop(SESSION_KEY, None)
        st.session_state.pop(COMPARE_KEY, None)
    needs_samples = planner == "mcts-scenarios"
    try:
        forecast = common.video_forecast(video_index, model, needs_samples, create=False)
        ready = forecast is not None and forecast.at(first) is not None
        if reset_clicked or (session is None and (start_clicked or step_clicked or ready)):
            forecast = common.video_forecast(video_index, model, needs_samples)
            with st.spinner(f"Forecasting the first inits with {model}..."):
                session = glider.GliderSession(config, video, forecast)
            common.filler().request(forecast)  # the later inits, ahead of the mission
            st.session_state[SESSION_KEY] = session
            st.session_state.pop(COMPARE_KEY, None)
        preview = glider.preview_view(config, video) if session is None else None
    except ValueError as err:
        st.error(f"The mission cannot start: {err}")
        field_only()
        return
    if session is not None:
        if start_clicked and not session.done:
            session.running = True
        if pause_clicked:
            session.running = False
        if step_clicked and not session.running:
            with st.spinner(f"Planning step {session.steps + 1} with {planner}..."):
                session.step()
    # While the mission runs live, background forecasting waits (it would slow every tick);
    # the mission computes the forecasts it reaches itself.
    if session is not None and session.running:
        common.filler().hold()
    else:
        common.filler().release()

    @st.fragment(run_every=TICK_SECONDS if session is not None and session.running else None)
    def live_mission() -> None:
        common.keep_widget_state()  # a tick must not loosen the other pages' values
        session = st.session_state[SESSION_KEY]
        was_running = session.running
        if session.running:
            if planner == "mcts-scenarios" or session.step_seconds > SLOW_STEP_SECONDS:
                with st.spinner(f"Planning step {session.steps + 1} of {session.total_steps} "
                                f"with {planner} (the last step took "
                                f"{session.step_seconds:.0f} s)..."):
                    session.step()
            else:
                session.step()
        status = ("running" if session.running else "done" if session.done
                  else "paused" if session.steps else "ready (press Start or Step)")
        source, note = session.source, ""
        if source is not None and not source.complete:
            note = (f"Forecast computed for {source.n_computed}/{source.inits.size} inits so "
                    "far (the rest as the mission reaches them).")
        draw(session.view(), status, note, config)
        if was_running and not session.running:  # finished: stop ticking
            st.rerun(scope="app")

    if session is None:
        st.info(f"Press Start or Step: the mission forecasts its first inits with {model}, "
                "then the later ones as it reaches them (kept for the next mission on this "
                "video).")
        draw(preview, "not started", config=config)
        return
    live_mission()
    if session.steps and not session.running:
        data_button("mission record (NetCDF)",
                    lambda: downloads.netcdf_bytes(session.record_dataset()),
                    f"mission-video{video_index}-{planner}-{model}.nc", "application/x-netcdf",
                    "glider_record_nc")
    if session.done:
        compare(session, config)


def compare(session, config) -> None:
    st.subheader("Planners and models on this video")
    st.caption("Whole missions from the same start, band and seed. Every bar is a share of "
               "one yardstick: the score of the exact planner on the true future frames "
               "(perfect knowledge). Numbers on the bars: the scores.")
    pick = st.columns(2)
    planners = pick[0].multiselect(
        "Planners", PLANNERS, key="compare_planners",
        default=list(dict.fromkeys([planner, "greedy", "lawnmower", "random"])))
    models = pick[1].multiselect("Models", model_names, default=[model], key="compare_models")
    if st.button("Compare", key="glider_compare"):
        if not planners or not models:
            st.error("Pick at least one planner and one model.")
        else:
            bar = st.progress(0.0, text="forecasts")

            def report(done: int, total: int, message: str) -> None:
                bar.progress(done / max(total, 1), text=message)

            forecasts = {m: common.video_forecast(video_index, m,
                                                  "mcts-scenarios" in planners).ensure_all(
                progress=report) for m in models}
            st.session_state[COMPARE_KEY] = glider.compare_missions(
                video, forecasts, planners, config, tuple(int(v) for v in session.mission.start),
                progress=report)
            bar.empty()
    table = st.session_state.get(COMPARE_KEY)
    if table is not None:
        yardstick, runs = table.iloc[0], table.iloc[1:]
        bars = comparison_bars(
            [f"{p} / {m}" for p, m in zip(runs["planner"], runs["model"], strict=True)],
            runs["score"].tolist(), float(yardstick["score"]))
        st.plotly_chart(bars, key="glider_compare_chart")
        st.dataframe(table, hide_index=True,
                     column_config={"share": st.column_config.NumberColumn(format="percent")})
        buttons = st.columns(3)
        data_button("comparison (CSV)", lambda: downloads.csv_bytes(table, index=False),
                    f"comparison-video{video_index}.csv", "text/csv", "glider_compare_csv",
                    buttons[0])
        figure_buttons(bars, f"comparison-video{video_index}", "glider_compare", buttons[1])


short = glider.short_mission_note(video, depth, first)
if short:
    st.info(short)
if problems:
    for problem in problems:
        st.error(problem)
    field_only()
else:
    mission_page()

benchmark = glider.stored_benchmark(common.manifest())
st.subheader("This bundle's glider benchmark")
if benchmark is None:
    st.caption("No benchmark is stored with this bundle: `oceanlab mission --bundle DIR "
               "--planner mcts greedy lawnmower random --store` records one.")
else:
    settings = benchmark.attrs
    st.caption(f"Recorded by `oceanlab mission --store`: {settings.get('videos', '?')} test "
               f"videos × {settings.get('runs', '?')} missions with seeded random starts, band "
               f"{settings.get('tmin', '?')}–{settings.get('tmax', '?')} °C, frames "
               f"{settings.get('first', '?')}–{settings.get('end', '?')}. Each bar: total "
               "score / total score of one yardstick for every planner, the exhaustive "
               "planner on the true frames, ± SEM over videos; the dashed lines are planners "
               "that ignore the forecast. The table has each planner against its own perfect "
               "knowledge (the same planner on the truth) too. A mission's own ratio can "
               "exceed 1 (a forecast's spread can lead "
               f"to a band beyond perfect knowledge's {settings.get('depth', '?')}-step "
               "horizon), so the mean of the ratios runs high.")
    chart = benchmark_figure(benchmark, forecast_blind(benchmark["planner"].values))
    st.plotly_chart(chart, key="glider_benchmark_chart")
    table = glider.benchmark_table(benchmark)
    st.dataframe(table, hide_index=True, column_config={
        name: st.column_config.NumberColumn(format="%.3f")
        for name in ("pooled", "pooled SEM", "pooled vs exhaustive", "mean", "mean SEM",
                     "best run")})
    buttons = st.columns(3)
    data_button("benchmark (CSV)", lambda: downloads.csv_bytes(table, index=False),
                "glider-benchmark.csv", "text/csv", "glider_benchmark_csv", buttons[0])
    figure_buttons(chart, "glider-benchmark", "glider_benchmark", buttons[1])
