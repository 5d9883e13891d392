"""ENSO plume: the Nino-3.4 index forecast from every test init by the chosen models, drawn
from one init against the observed index, with its skill per lead and downloads."""

import json

import streamlit as st
import xarray as xr

from oceanlab.appcore import downloads, plume
from oceanlab.data.spec import DataSpec
from oceanlab.protocol.nino import NINO34
from oceanlab.protocol.plume import COVERING_BUNDLE, describe_plume, plume_scores, plume_table
from oceanlab.viz.plume import SKILL_PANELS, plume_skill, skill_table
from oceanlab.viz.plume import plume as plume_figure
from pages import common
from pages.downloads import data_button, figure_buttons

INIT_KEY = "plume_init"

st.title("ENSO plume")
st.caption(f"The {NINO34.name} index ({NINO34.bounds()}: SST averaged over the box minus its "
           "monthly climatology of the training years, °C) forecast from every init of the "
           "test years. Each model's mean starts from the observed index at the init, with "
           "its members (for an ensemble) and its 68% band, calibrated for the index per lead "
           "on the validation years. `index-persistence`, the observed anomaly at the init "
           "held for every lead, is the yardstick.")

loaded = common.models()  # an unreadable bundle says so first (its data are unknown)
if loaded is None:
    st.stop()
spec = common.current_source()
try:
    ocean = common.ocean(spec)
except ValueError as err:
    st.error(f"The data cannot be read: {err}")
    st.stop()
problem = plume.box_problem(ocean, spec, common.is_own(spec))
if problem is not None:
    st.warning(f"**No ENSO plume for these data.** {problem}")
    st.code(COVERING_BUNDLE, language="bash")
    st.caption("Then pick that bundle on the home page (put it in the folder "
               "`OCEANLAB_BUNDLES` names) or start the app with "
               "`OCEANLAB_BUNDLE=runs/hadisst streamlit run app.py`.")
    st.stop()
if common.test_videos(spec) is None:  # it has said why
    st.stop()
forecasters = loaded.forecasters
chosen = st.multiselect("Models", list(forecasters), key="plume_models",
                        default=plume.default_models(list(forecasters)),
                        help="index-persistence is always drawn beside them")


@st.cache_data(show_spinner=False, max_entries=32)
def model_plume(data: str, stamp: tuple | None, bundle: tuple[str, int],
                names: tuple[str, ...], _spec: DataSpec, _ocean: xr.Dataset,
                _forecasters: dict) -> xr.Dataset:
    """The plume of ``names`` (and index persistence); the arguments named with a leading
    underscore are not hashed: ``data``, ``stamp`` and ``bundle`` stand for them."""
    return plume.model_plume({n: _forecasters[n] for n in names}, _ocean, _spec)


steps = [(name,) for name in chosen] or [()]
bar = st.progress(0.0, text="Forecasting the index")
common.filler().hold()  # the user waits on this: background forecasts wait
try:
    parts = []
    for i, names in enumerate(steps):
        bar.progress(i / len(steps), text=f"Forecasting the index with "
                     f"{names[0] if names else 'index persistence'} ({i + 1}/{len(steps)}): "
                     "every validation init (for its band), then every test init")
        parts.append(model_plume(json.dumps(spec.to_dict(), sort_keys=True), spec.stamp(),
                                 common.bundle_key(), names, spec, ocean, forecasters))
    ds = plume.merge_plumes(parts)
except ValueError as err:
    st.error(f"No plume: {err}")
    st.stop()
finally:
    common.filler().release()
    bar.empty()

months = plume.init_months(ds)
if st.session_state.get(INIT_KEY) not in months:  # other data or bundle: other inits
    st.session_state[INIT_KEY] = plume.default_month(ds)
month = st.selectbox("Init (the month of the last observed frame)", months, key=INIT_KEY,
                     help="first shown: the init with the largest observed anomaly")
st.caption(describe_plume(ds))
figures = {"plume": plume_figure(ds, months.index(month)), "skill": plume_skill(ds)}
st.plotly_chart(figures["plume"], key="plume_figure")
st.plotly_chart(figures["skill"], key="plume_skill")

st.subheader("Skill per lead")
tabs = st.tabs([label for _, label in SKILL_PANELS])
for tab, (metric, _) in zip(tabs, SKILL_PANELS, strict=True):
    tab.dataframe(skill_table(ds, metric).round(3), key=f"plume_{metric}")
st.caption("Over every test init: RMSE of the forecast index (°C), anomaly correlation "
           "(centred, over inits; empty for a forecast without variance) and the share of "
           "observed values inside the calibrated 68% band, per lead.")

st.subheader("Downloads")
name = f"{common.current_bundle().name}-nino34"
data_slots, figure_slots = st.columns(3), st.columns(3)
data_button("plume (CSV)", lambda: downloads.csv_bytes(plume_table(ds), index=False),
            f"{name}-plume.csv", "text/csv", "plume_csv", data_slots[0])
data_button("scores per lead (CSV)", lambda: downloads.csv_bytes(plume_scores(ds), index=False),
            f"{name}-scores.csv", "text/csv", "plume_scores_csv", data_slots[1])
data_button("plume (NetCDF)", lambda: downloads.netcdf_bytes(ds), f"{name}-plume.nc",
            "application/x-netcdf", "plume_netcdf", data_slots[2])
figure_buttons(figures["plume"], f"{name}-plume-{month}", "plume_figure_download",
               figure_slots[0])
figure_buttons(figures["skill"], f"{name}-skill", "plume_skill_download", figure_slots[1])
st.caption("The plume CSV has one row per (model, init, lead) with the observed and forecast "
           "index, the band and each member; the NetCDF holds the whole Dataset (observed "
           "index, climatology, scores).")
