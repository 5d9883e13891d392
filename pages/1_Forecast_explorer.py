"""Forecast explorer: one init of one test video, lead by lead, for the chosen models."""

import streamlit as st

from oceanlab.appcore import data_source, scores
from oceanlab.viz.fields import cell_band_figure, forecast_animation
from pages import common

DEFAULT_MODELS = ("ensemble", "gp", "gp-iv")

st.title("Forecast explorer")
st.caption("Pick a test video and the last observed frame (the init); press play to step "
           "through leads 1-10 (6 hours each). Coverage: green where the truth lies inside "
           "mean ± std, red outside; land is grey.")
videos, forecasters, labels = common.videos_and_models()

left, middle, right = st.columns([2, 3, 3])
common.keep_in_range("explorer_video", 0, len(videos) - 1)
video_index = left.selectbox("Test video", range(len(videos)), format_func=labels.__getitem__,
                             key="explorer_video")
video = videos[video_index]
inits = data_source.explorer_inits(video)
common.keep_in_range("explorer_init", int(inits[0]), int(inits[-1]))
init = middle.slider("Init (last observed frame)", int(inits[0]), int(inits[-1]),
                     value=int(inits[0]), key="explorer_init")
default = [m for m in DEFAULT_MODELS if m in forecasters] or list(forecasters)[:1]
chosen = right.multiselect("Models", list(forecasters), default=default, key="explorer_models")
if not chosen:
    st.error("Pick at least one model.")
    st.stop()

forecasts = common.forecasts_at(video_index, chosen, init)
truth = scores.truth_after(video, init)
st.plotly_chart(forecast_animation(
    truth, forecasts, title=f"{labels[video_index]}: init {data_source.init_label(video, init)}"),
    key="explorer_animation")
ready = {name: common.video_forecast(video_index, name) for name in chosen}
waiting = [f"{name} {f.n_computed}/{f.inits.size}" for name, f in ready.items() if not f.complete]
st.caption("Every init of this video is forecast: a new init shows at once." if not waiting else
           "Forecasting the other inits of this video in the background (inits done: "
           + ", ".join(waiting) + "); until then a new init takes one forecast per model.")

st.subheader("The band at one cell")
centre_y, centre_x = data_source.default_cell(video)
ny, nx = video.mask.shape
cell_left, cell_right, _ = st.columns([1, 1, 4])
common.keep_in_range("explorer_y", 0, ny - 1)
common.keep_in_range("explorer_x", 0, nx - 1)
y = int(cell_left.number_input("y (row)", 0, ny - 1, centre_y, key="explorer_y"))
x = int(cell_right.number_input("x (column)", 0, nx - 1, centre_x, key="explorer_x"))
if not video.mask[y, x]:
    st.error(f"Cell (y={y}, x={x}) is land; pick a water cell.")
else:
    history = video.frames[max(0, init - 9):init + 1, y, x]
    st.plotly_chart(cell_band_figure(
        truth[:, y, x], {name: (m[:, y, x], s[:, y, x]) for name, (m, s) in forecasts.items()},
        history=history, title=f"cell y={y}, x={x}"), key="explorer_cell")

st.subheader("This init's error and coverage per lead")
table = scores.init_scores(truth, forecasts).pivot(index="lead", columns="model",
                                                   values=["rmse", "coverage"])
table.columns = [f"{model} {metric}" for metric, model in table.columns]
st.dataframe(table.round(3), key="explorer_scores")
st.caption("rmse in °C over the water cells; coverage: share of water cells whose truth lies "
           "inside mean ± std (68% is nominal).")
