"""Glider mission: a glider replans every step on a fresh forecast to stay in a temperature
band; it runs live, one step per tick, beside a glider with perfect knowledge."""

import streamlit as st

from oceanlab.appcore import data_source, glider
from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN, FIRST_INIT
from oceanlab.planning import PLANNERS
from oceanlab.viz.mission import comparison_bars, mission_figure, score_trace_figure
from pages import common

SESSION_KEY = "glider"
COMPARE_KEY = "glider_comparison"
TICK_SECONDS = 0.1


st.title("Glider mission")
st.caption("Score: one point per step landing on a cell not visited before whose TRUE "
           "temperature is inside [Tmin, Tmax]. The planner sees only the forecast made "
           "from the frames observed so far; perfect knowledge plans on the true future.")
videos, forecasters, labels = common.videos_and_models()

row1 = st.columns([3, 2, 2, 1, 1, 2])
common.keep_in_range("glider_video", 0, len(videos) - 1)
video_index = row1[0].selectbox("Test video", range(len(videos)),
                                format_func=labels.__getitem__, key="glider_video")
model_names = list(forecasters)
model = row1[1].selectbox("Model", model_names, key="glider_model",
                          index=model_names.index("ensemble") if "ensemble" in model_names else 0)
planner = row1[2].selectbox("Planner", PLANNERS, key="glider_planner")
tmin = row1[3].number_input("Tmin (°C)", value=DEFAULT_TMIN, step=0.1, format="%.2f",
                            key="glider_tmin")
tmax = row1[4].number_input("Tmax (°C)", value=DEFAULT_TMAX, step=0.1, format="%.2f",
                            key="glider_tmax")
simulations = row1[5].number_input("MCTS budget (simulations)", 10, 50000, 2000, step=100,
                                   key="glider_sims", disabled=planner not in glider.MCTS_PLANNERS)
video = videos[video_index]
row2 = st.columns([2, 1, 1, 1, 3])
start_mode = row2[0].radio("Start cell", ("random", "chosen"), horizontal=True,
                           key="glider_start_mode")
ny, nx = video.mask.shape
common.keep_in_range("glider_y", 0, ny - 1)
common.keep_in_range("glider_x", 0, nx - 1)
centre_y, centre_x = data_source.default_cell(video)
start_y = row2[1].number_input("start y", 0, ny - 1, centre_y, key="glider_y",
                               disabled=start_mode == "random")
start_x = row2[2].number_input("start x", 0, nx - 1, centre_x, key="glider_x",
                               disabled=start_mode == "random")
seed = row2[3].number_input("seed", 0, 10_000, 0, key="glider_seed")

if tmin > tmax:
    st.error(f"Tmin ({tmin:g} °C) is above Tmax ({tmax:g} °C): the band is empty. "
             "Lower Tmin or raise Tmax.")
    st.stop()
config = glider.GliderConfig(
    video=video_index, model=model, planner=planner, tmin=float(tmin), tmax=float(tmax),
    simulations=int(simulations),
    start=None if start_mode == "random" else (int(start_y), int(start_x)), seed=int(seed))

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
try:
    needs_samples = planner == "mcts-scenarios"
    forecast = common.video_forecast(video_index, model, needs_samples, create=False)
    ready = forecast is not None and forecast.at(FIRST_INIT) is not None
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
    st.stop()
if session is not None:
    if start_clicked and not session.done:
        session.running = True
    if pause_clicked:
        session.running = False
    if step_clicked and not session.running:
        session.step()
# While the mission runs live, background forecasting waits (it would slow every tick);
# the mission computes the forecasts it reaches itself.
if session is not None and session.running:
    common.filler().hold()
else:
    common.filler().release()


def draw(view: dict, status: str, note: str = "") -> None:
    """Metrics, the map and the running scores of a mission view (``GliderSession.view``)."""
    metrics = st.columns(4)
    metrics[0].metric("Step", f"{view['step']} / {view['total_steps']}", border=True)
    metrics[1].metric("Frame", view["frame"], border=True)
    gained = int(view["running"][-1] - view["running"][-2]) if len(view["running"]) > 1 else None
    metrics[2].metric("Score", view["score"], border=True, delta=gained)
    share = f"{view['score'] / view['perfect_score']:.0%} of it" if view["perfect_score"] else None
    metrics[3].metric("Perfect knowledge", view["perfect_score"], border=True, delta=share,
                      delta_color="off")
    start = tuple(int(v) for v in view["path"][0])
    st.caption(f"Mission {status}: {config.planner} on {config.model}, start (y, x) = {start}."
               + (f" {note}" if note else ""))
    st.plotly_chart(mission_figure(
        view["field"], view["band_probability"], config.tmin, config.tmax, view["path"],
        view["planned"], title=f"frame {view['frame']}"), key="glider_map")
    if len(view["running"]) and status != "running":  # one chart less per live tick
        st.plotly_chart(score_trace_figure(view["running"], view["perfect"]),
                        key="glider_scores")


@st.fragment(run_every=TICK_SECONDS if session is not None and session.running else None)
def live_mission() -> None:
    session = st.session_state[SESSION_KEY]
    was_running = session.running
    if session.running:
        session.step()
    status = "running" if session.running else ("done" if session.done else "paused")
    source, note = session.source, ""
    if source is not None and not source.complete:
        note = (f"Forecast computed for {source.n_computed}/{source.inits.size} inits so far "
                "(the rest as the mission reaches them).")
    draw(session.view(), status, note)
    if was_running and not session.running:  # finished: stop ticking
        st.rerun(scope="app")


if session is None:
    st.info(f"Press Start or Step: the mission forecasts its first inits with {model}, then "
            "the later ones as it reaches them (kept for the next mission on this video).")
    draw(preview, "not started")
else:
    live_mission()

if session is not None and session.done:
    st.subheader("Planners and models on this video")
    st.caption("Whole missions from the same start, band and seed; bars are the score as a "
               "share of perfect knowledge's (numbers on the bars: the scores).")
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
            forecasts = {m: common.video_forecast(video_index, m,
                                                  "mcts-scenarios" in planners).ensure_all(
                progress=lambda done, total, msg: bar.progress(done / total, text=msg))
                for m in models}
            st.session_state[COMPARE_KEY] = glider.compare_missions(
                video, forecasts, planners, config, tuple(int(v) for v in session.mission.start),
                progress=lambda done, total, msg: bar.progress(done / total, text=msg))
            bar.empty()
    table = st.session_state.get(COMPARE_KEY)
    if table is not None:
        st.plotly_chart(comparison_bars(
            [f"{p} / {m}" for p, m in zip(table["planner"], table["model"], strict=True)],
            table["score"].tolist(), table["perfect"].tolist()), key="glider_compare_chart")
        st.dataframe(table, hide_index=True)
