"""Confidence bounds: the report figures (paper figs. 3-5 and a reliability diagram) for every
model, from the bundle's stored test results or recomputed on a few test videos."""

import streamlit as st

from oceanlab.appcore import model_bundle, scores
from oceanlab.viz.skill import cwc_per_lead, mpiw_vs_picp, reliability, rmse_per_lead
from pages import common

RECOMPUTED_KEY = "recomputed_results"

st.title("Confidence bounds")
loaded = common.models()
if loaded is None:
    st.stop()
manifest, forecasters = loaded.manifest, loaded.forecasters

with st.expander("Recompute on test videos", expanded=False):
    videos = common.test_videos()
    if videos is not None:
        common.keep_in_range("bounds_videos", 1, len(videos))
        n_videos = st.number_input("Number of test videos", min_value=1,
                                   max_value=len(videos), value=min(2, len(videos)),
                                   key="bounds_videos")
        names = st.multiselect("Models", list(forecasters), default=list(forecasters),
                               key="bounds_models")
        if st.button("Recompute", key="bounds_recompute", type="primary"):
            if not names:
                st.error("Pick at least one model.")
            else:
                bar = st.progress(0.0, text="starting")

                def report(done: int, total: int, message: str) -> None:
                    bar.progress(done / max(total, 1), text=f"{message} ({done}/{total})")

                try:
                    results = scores.recompute_results(
                        {n: forecasters[n] for n in names}, videos, int(n_videos), manifest,
                        progress=report)
                except ValueError as err:
                    st.error(f"Recomputing failed: {err}")
                else:
                    st.session_state[RECOMPUTED_KEY] = (int(n_videos), results)
                    bar.progress(1.0, text="done")

if RECOMPUTED_KEY in st.session_state:
    n_videos, results = st.session_state[RECOMPUTED_KEY]
    st.info(f"Recomputed on {n_videos} test video(s) of the {common.current_source().describe()}.")
    if st.button("Show the bundle's stored results", key="bounds_stored"):
        del st.session_state[RECOMPUTED_KEY]
        st.rerun()
else:
    try:
        results = model_bundle.stored_results(manifest)
    except ValueError as err:
        st.error(f"The bundle's test results cannot be read: {err}")
        st.stop()
    if results is None:
        st.warning("This bundle has no stored test results: recompute them above.")
        st.stop()
    info = results.attrs
    st.info(f"Stored test results of the bundle ({info.get('n_videos', '?')} videos, "
            f"{info.get('n_inits', '?')} inits).")

top_left, top_right = st.columns(2)
top_left.plotly_chart(rmse_per_lead(results), key="bounds_rmse")
top_right.plotly_chart(cwc_per_lead(results), key="bounds_cwc")
bottom_left, bottom_right = st.columns(2)
bottom_left.plotly_chart(mpiw_vs_picp(results), key="bounds_mpiw")
if "coverage" in results:
    bottom_right.plotly_chart(reliability(results), key="bounds_reliability")
else:
    bottom_right.info("These results hold no coverage levels, so no reliability diagram.")
