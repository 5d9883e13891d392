"""Confidence bounds: the report figures (paper figs. 3-5 and a reliability diagram) for every
model, from the bundle's stored test results or recomputed on a few test videos."""

import streamlit as st

from oceanlab import metrics
from oceanlab.appcore import downloads, model_bundle, scores
from oceanlab.viz import verification
from oceanlab.viz.skill import (
    cwc_ceiling,
    cwc_per_lead,
    mpiw_vs_picp,
    reliability,
    rmse_per_lead,
    summary_table,
)
from pages import common
from pages.downloads import data_button, figure_buttons

RECOMPUTED_KEY = "recomputed_results"
CWC_TEXT = (
    "**CWC** (coverage width-based criterion, paper eqs. 19-20) scores a band by its width "
    "and its coverage at once: CWC = NMPIW × (1 + e^(−η (PICP − μ))) when the band covers "
    "less than μ = {mu:.0%} of the truths (PICP < μ), else just NMPIW. NMPIW is the mean "
    "band width (2 × std) divided by the temperature range, η = {eta:g}. A band a few "
    "points short of {mu:.0%} costs a factor e^({eta:g} × gap), so under-covering models "
    "rise by orders of magnitude. Smaller is better.")

VERIFICATION_TEXT = {
    "reliability_per_lead": "Coverage of each central interval minus its nominal level, per "
                            "lead: a calibrated model stays on the zero line at every lead, "
                            "above it is too wide, below too narrow.",
    "width_trade": "What the band's coverage costs: its mean width over the width of the "
                   "model's own central 68% interval, per lead (PICP in the hover).",
    "pit": "Where the truth falls in each model's predictive distribution: flat is calibrated, "
           "U-shaped over-confident, humped under-confident.",
    "spread_skill": "Mean predicted std against RMSE per lead: on the diagonal the spread "
                    "says how large the errors are.",
    "brier": "Brier score of the glider's event, the truth inside [Tmin, Tmax], per lead "
             "(smaller is better).",
    "band_reliability": "Forecast probability of the band event against how often it "
                        "happened: on the diagonal the planner's U means what it says.",
    "ranks": "Rank of the truth among the ensemble members: flat when the members are "
             "exchangeable with the truth, U-shaped when their spread is too small.",
}


def verification_figures_of(results, lead_unit: str | None) -> list[tuple[str, str, object]]:
    """(tab title, name, figure) of the verification plots the results hold, leads in
    ``lead_unit``."""
    out = []
    if "pit" in results:
        out += [("Reliability per lead", "reliability_per_lead",
                 verification.reliability_per_lead(results)),
                ("Width of the band", "width_trade",
                 verification.band_width_trade(results, lead_unit=lead_unit)),
                ("PIT histogram", "pit", verification.pit_histogram(results)),
                ("Spread and skill", "spread_skill", verification.spread_skill(results)),
                ("Brier score", "brier", verification.brier_per_lead(results, lead_unit)),
                ("Band event reliability", "band_reliability",
                 verification.band_reliability(results))]
    if "ranks" in results:
        out.append(("Rank histogram", "ranks", verification.rank_histogram(results)))
    return out


st.title("Confidence bounds")
loaded = common.models()
if loaded is None:
    st.stop()
manifest = loaded.manifest
source = common.current_source()
forecasters = common.usable_forecasters()
recomputed = st.session_state.get(RECOMPUTED_KEY)
if recomputed is not None and recomputed[0] != common.source_key():
    recomputed = None  # computed on other data
stored_fits = common.reads_own_videos(source)
if recomputed is None and not stored_fits:
    st.info(f"The bundle's stored test results are for its own data, "
            f"{common.own_data().describe()}; the pages read {source.describe()}. Recompute "
            "the results on these data below.")

with st.expander("Recompute on test videos", expanded=recomputed is None and not stored_fits):
    videos = common.test_videos()
    if videos is not None:
        common.keep_in_range("bounds_videos", 1, len(videos))
        n_videos = st.number_input("Number of test videos", min_value=1,
                                   max_value=len(videos), value=min(2, len(videos)),
                                   key="bounds_videos")
        names = st.multiselect("Models", list(forecasters), default=list(forecasters),
                               key="bounds_models")
        st.caption(f"{common.time_step(source).leads(source.leads)} from frame "
                   f"{source.first}, as the pages forecast these data.")
        if st.button("Recompute", key="bounds_recompute", type="primary"):
            if not names:
                st.error("Pick at least one model.")
            else:
                bar = st.progress(0.0, text="starting")

                def report(fraction: float, message: str) -> None:
                    bar.progress(fraction, text=message)

                common.filler().hold()  # the user waits on this: background forecasts wait
                try:
                    results = scores.recompute_results(
                        {n: forecasters[n] for n in names}, videos, int(n_videos), manifest,
                        leads=source.leads, first=source.first, report=report)
                except ValueError as err:
                    bar.empty()
                    st.error(f"Recomputing failed: {common.for_page(str(err), source)}")
                else:
                    recomputed = (common.source_key(), int(n_videos), results)
                    st.session_state[RECOMPUTED_KEY] = recomputed
                    bar.progress(1.0, text="done")
                finally:
                    common.filler().release()

if recomputed is not None:
    _, n_videos, results = recomputed
    st.info(f"Recomputed on {n_videos} test video(s) of {source.describe()}.")
    has_stored = bool(manifest.get("test_results"))  # what ``stored_results`` reads
    if stored_fits and has_stored and st.button("Show the bundle's stored results",
                                                key="bounds_stored"):
        del st.session_state[RECOMPUTED_KEY]
        st.rerun()
elif not stored_fits:
    st.stop()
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

lead_unit = common.lead_unit(source)
figures = {"rmse": rmse_per_lead(results, lead_unit), "cwc": cwc_per_lead(results, lead_unit),
           "mpiw": mpiw_vs_picp(results)}
if "coverage" in results:
    figures["reliability"] = reliability(results)
top_left, top_right = st.columns(2)
top_left.plotly_chart(figures["rmse"], key="bounds_rmse")
top_right.plotly_chart(figures["cwc"], key="bounds_cwc")
top_right.markdown(CWC_TEXT.format(mu=metrics.CWC_MU, eta=metrics.CWC_ETA))
ceiling = cwc_ceiling(results)
if ceiling is not None:
    top_right.caption(f"The axis stops at {ceiling:.3g}, so the other models stay readable; "
                      "values above it are drawn on that line as ▲ (their real value in the "
                      "hover and in the note on the line).")
bottom_left, bottom_right = st.columns(2)
bottom_left.plotly_chart(figures["mpiw"], key="bounds_mpiw")
if "reliability" in figures:
    bottom_right.plotly_chart(figures["reliability"], key="bounds_reliability")
else:
    bottom_right.info("These results hold no coverage levels, so no reliability diagram.")

st.subheader("Verification")
verification_figures = verification_figures_of(results, lead_unit)
if verification_figures:
    tabs = st.tabs([title for title, _, _ in verification_figures])
    for tab, (_, name, figure) in zip(tabs, verification_figures, strict=True):
        tab.plotly_chart(figure, key=f"bounds_{name}")
        tab.caption(VERIFICATION_TEXT[name])
        figures[name] = figure
else:
    st.info("These results hold no verification histograms (PIT, ranks, band event): "
            "they come with results from `oceanlab evaluate` or a recompute above.")

st.subheader("Downloads")
table = summary_table(results, leads=tuple(int(k) for k in results["lead"].values))
table.columns = [f"{metric} lead {lead}" for metric, lead in table.columns]
PER_ROW = 4  # download buttons per row, so their names stay readable
slots = [column for _ in range(-(-(len(figures) + 1) // PER_ROW)) for column in
         st.columns(PER_ROW)]
data_button("evaluation table (CSV)", lambda: downloads.csv_bytes(table),
            "evaluation.csv", "text/csv", "bounds_table_csv", slots[0])
for column, (name, figure) in zip(slots[1:], figures.items(), strict=False):
    figure_buttons(figure, f"bounds-{name}", f"bounds_{name}", column)
st.caption("Each figure downloads as an interactive HTML page or as a PNG image (drawn "
           "when you click, in a few seconds).")
