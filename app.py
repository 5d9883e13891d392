"""The oceanlab app: the entry point (``st.navigation`` over ``pages/``) and the home page.

Run with ``streamlit run app.py``. The home page picks the data source (kept in
``st.session_state`` for the other pages) and shows the loaded bundle's recorded metrics.
"""

from pathlib import Path

import streamlit as st

from oceanlab.appcore import data_source, model_bundle
from oceanlab.viz.skill import rmse_per_lead, summary_table
from pages import common

MODES = ("Embedded synthetic ocean", "Upload a NetCDF file", "NetCDF file on this server")
INTRO = """
**oceanlab** forecasts gridded sea surface temperature with confidence bounds and uses the
forecasts to plan an ocean glider's path, after *ConvLSTM ensembles versus Gaussian-process
baselines* (bootstrapped ConvLSTM ensembles, GP baselines, PICP/MPIW/CWC scoring and a Monte
Carlo Tree Search glider).

- **Forecast explorer**: one init of a test video, lead by lead: truth, each model's mean,
  standard deviation and where the truth falls inside its band; the band at one cell.
- **Confidence bounds**: per-lead RMSE, CWC, band width against coverage and reliability
  for every model on the test set.
- **Glider mission**: a glider looking for water in a temperature band, replanning every
  step on a fresh forecast, against a glider with perfect knowledge of the future.
"""


def home() -> None:
    st.title("oceanlab")
    st.markdown(INTRO)
    data_source_section()
    bundle_section()


def data_source_section() -> None:
    st.header("Data source")
    if "source_mode" in st.session_state:  # keep the widget's value across pages
        st.session_state.source_mode = st.session_state.source_mode
    mode = st.radio("Where the ocean comes from", MODES, key="source_mode", horizontal=True)
    tile = 50
    candidate = None
    if mode == MODES[0]:
        candidate = data_source.DataSource()
    else:
        tile = int(st.number_input("Tile size (cells)", min_value=16, max_value=500, value=50,
                                   help="the file is cut into square regions of this size"))
        if mode == MODES[1]:
            upload = st.file_uploader("NetCDF file (SST or ROMS output)",
                                      type=["nc", "nc4", "cdf", "netcdf"])
            if upload is not None:
                path = data_source.save_upload(upload.name, upload.getvalue())
                candidate = data_source.DataSource(str(path), tile, label=upload.name)
        else:
            text = st.text_input("Path of a NetCDF file on the server", key="source_path")
            if text.strip():
                path = Path(text.strip()).expanduser()
                candidate = data_source.DataSource(str(path), tile, label=path.name)
    if candidate is not None:
        try:
            videos = data_source.test_videos(common.ocean(candidate))
        except ValueError as err:
            st.error(f"{candidate.label or candidate.describe()} cannot be used: {err}")
        else:
            common.set_source(candidate)
            ocean = videos.ocean
            times = ocean["time"].values
            st.success(
                f"Using the {candidate.describe()}: {ocean.sizes['region']} regions of "
                f"{ocean.sizes['y']}x{ocean.sizes['x']} cells, {ocean.sizes['time']} frames "
                f"({str(times[0])[:10]} to {str(times[-1])[:10]}), {len(videos)} test videos.")
            return
    st.info(f"The pages use the {common.current_source().describe()}.")


def bundle_section() -> None:
    st.header("Models")
    st.write(f"Bundle: `{model_bundle.bundle_path()}` "
             f"(set `{model_bundle.ENV_BUNDLE}` to use another).")
    loaded = common.models()
    if loaded is None:
        return
    manifest = loaded.manifest
    st.write("Models: " + ", ".join(f"`{name}`" for name in loaded.forecasters))
    if loaded.missing:
        st.warning("Not available from this bundle: " + "; ".join(
            f"`{name}` ({why})" for name, why in loaded.missing.items()))
    facts = model_bundle.bundle_facts(manifest)
    st.caption("  \n".join(f"{k}: {v}" for k, v in facts.items()))
    try:
        results = model_bundle.stored_results(manifest)
    except ValueError as err:
        st.error(f"The bundle's test results cannot be read: {err}")
        return
    if results is None:
        st.info("This bundle has no recorded test results; compute them on the "
                "Confidence bounds page.")
        return
    st.subheader("Recorded test metrics")
    table = summary_table(results, metrics=("rmse", "picp", "mpiw", "cwc"))
    table.columns = [f"{metric} {lead}" for metric, lead in table.columns]
    st.dataframe(table.round(3))
    st.plotly_chart(rmse_per_lead(results), key="home_rmse")


# No page or page_icon icons: the browser would fetch them (as the favicon) from the internet.
st.set_page_config(page_title="oceanlab", layout="wide")
navigation = st.navigation([
    st.Page(home, title="Home", default=True),
    st.Page("pages/1_Forecast_explorer.py", title="Forecast explorer"),
    st.Page("pages/2_Confidence_bounds.py", title="Confidence bounds"),
    st.Page("pages/3_Glider_mission.py", title="Glider mission"),
])
navigation.run()
common.source_caption()
