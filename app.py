"""The oceanlab app: the entry point (``st.navigation`` over ``pages/``) and the home page.

Run with ``streamlit run app.py``. The home page picks the bundle and the data (a
``DataSpec``: by default the bundle's own data), kept in ``st.session_state`` for the other
pages, and shows the bundle's recorded test metrics. Every run first hands back the values of
the widgets the page does not draw (``common.keep_widget_state``), so each page's choices
survive navigation.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd
import streamlit as st

from oceanlab.appcore import data_source, model_bundle
from oceanlab.data.spec import DataSpec, parse_split, split_text
from oceanlab.viz.skill import rmse_per_lead, summary_table
from pages import common

OWN, SYNTHETIC, UPLOAD, SERVER = ("The bundle's own data", "Embedded synthetic ocean",
                                  "Upload a NetCDF file", "NetCDF file on this server")
NONE = "(none)"
UPLOADED_KEY = "uploaded"  # {"file_id", "name", "path"} of the session's last good upload
FIELDS_OWNER_KEY = "data_fields_owner"  # what the data fields were filled for
LEADS_OWNER_KEY = "data_leads_owner"  # what the Leads field was filled for
KINDS = ["temperatures", "temperature anomalies"]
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
- **ENSO plume**: the Nino-3.4 index forecast from every test init against the observed
  index, with its skill per lead, on data that cover the Nino-3.4 box (HadISST).
"""


def home() -> None:
    st.title("oceanlab")
    st.markdown(INTRO)
    loaded = bundle_section()
    data_section()
    if loaded is not None:
        results_section(loaded.manifest)


def bundle_section() -> model_bundle.LoadedModels | None:
    """The bundle picker, the offered bundles' table and the chosen bundle's models."""
    st.header("Models")
    choices = common.bundle_choices()
    paths = [c["path"] for c in choices]
    labels = {c["path"]: model_bundle.bundle_label(c) for c in choices}
    st.selectbox("Bundle", paths, format_func=labels.__getitem__, key=common.BUNDLE_KEY,
                 help=f"the default bundle (`{model_bundle.ENV_BUNDLE}`), every bundle "
                      "shipped with oceanlab (`assets/bundle-*`) and every bundle in the "
                      f"folder `{model_bundle.ENV_BUNDLES}` names")
    table = pd.DataFrame(choices).drop(columns=["path"]).set_index("bundle")
    if not table["problem"].astype(bool).any():
        table = table.drop(columns=["problem"])
    st.dataframe(table, key="home_bundles")
    st.caption("Test figures are the bundle's stored ones: RMSE (°C) at the first and last "
               "lead and PICP (share of truths inside mean ± std, 0.68 nominal) over leads.")
    loaded = common.models()
    if loaded is None:
        return None
    st.write("Models: " + ", ".join(f"`{name}`" for name in loaded.forecasters))
    if loaded.missing:
        st.warning("Not available from this bundle: " + "; ".join(
            f"`{name}` ({why})" for name, why in loaded.missing.items()))
    facts = model_bundle.bundle_facts(loaded.manifest)
    st.caption("  \n".join(f"{k}: {v}" for k, v in facts.items()))
    return loaded


def data_section() -> None:
    """Where the ocean comes from and how it is read and cut; the choice is checked (the
    file, the split, the fit with the bundle) before the pages use it."""
    st.header("Data")
    own = common.own_data()
    folder = data_source.data_folder()
    common.log_server_notes()
    modes = [OWN, SYNTHETIC, UPLOAD] + ([SERVER] if folder is not None else [])
    mode = st.radio("Where the ocean comes from", modes, key="source_mode", horizontal=True)
    if mode == OWN:
        base, owner = own, ("own", str(common.current_bundle()))
    elif mode == SYNTHETIC:
        seed = int(st.number_input("Seed of the synthetic ocean", 0, 2**31 - 1,
                                   own.seed if own.is_synthetic else 0, key="data_seed"))
        base = data_source.synthetic_spec(seed, own)
        owner = ("synthetic", seed)
    else:
        path = uploaded_file() if mode == UPLOAD else server_path(folder)
        if path is None:
            current = common.current_source()
            st.info(f"The pages use {current.describe()}.")
            return
        base = DataSpec(path=str(path), leads=own.leads, first=own.first)
        owner = ("file", str(path))
    spec = data_fields(base, owner)
    if spec is None:
        return
    spec = leads_field(spec, own, owner)
    if spec is None:
        return
    problem = common.data_problem(spec)
    if problem is not None:
        st.error(f"{spec.describe()} cannot be used: {problem}")
        st.info(f"The pages use {common.current_source().describe()}.")
        return
    common.set_source(spec)
    ocean = common.ocean(spec)
    videos = common.test_videos(spec)
    times, step, regions = ocean["time"].values, common.time_step(spec), ocean.sizes["region"]
    st.success(
        f"Using {spec.describe()}: {regions} region{'' if regions == 1 else 's'} of "
        f"{ocean.sizes['y']}x{ocean.sizes['x']} cells, {ocean.sizes['time']} "
        f"{step.every} frames ({step.date(times[0])} to {step.date(times[-1])}), "
        f"{len(videos)} test videos, {spec.leads} leads.")
    st.caption(f"Split: {spec.split_summary(ocean)}.")
    for notice in (common.not_own_notice(spec),
                   common.withheld_notice(common.withheld_models(spec))):
        if notice:
            st.warning(notice)


def uploaded_file() -> Path | None:
    """The session's uploaded file: a new upload (checked and kept), else the last good one."""
    upload = st.file_uploader("NetCDF file (SST or ROMS output)",
                              type=["nc", "nc4", "cdf", "netcdf"], key="data_upload")
    kept = st.session_state.get(UPLOADED_KEY)
    if upload is not None and (kept is None or kept["file_id"] != upload.file_id):
        try:
            path = data_source.save_upload(upload.name, upload.getvalue(), common.upload_limit())
        except data_source.DataError as err:
            st.error(str(err))
            return None
        kept = {"file_id": upload.file_id, "name": path.name, "path": str(path)}
        st.session_state[UPLOADED_KEY] = kept
    if kept is None:
        return None
    if upload is None:
        st.caption(f"Your file {kept['name']}, uploaded earlier in this session (upload "
                   "another to replace it).")
    return Path(kept["path"])


def server_path(folder: Path) -> Path | None:
    """The file named in the data folder, or None (after a message when it is refused)."""
    text = st.text_input("Path of a NetCDF file in the data folder (relative to it)",
                         key="data_server_path")
    files = data_source.folder_files(folder)
    if files:
        st.caption("Files there: " + ", ".join(f"`{f}`" for f in files))
    if not text.strip():
        return None
    try:
        return data_source.server_file(text, folder)
    except data_source.DataError as err:
        st.error(str(err))
        return None


def reading_defaults(found: data_source.Detected, base: DataSpec) -> dict:
    """The reading fields' first values (widget key -> value): what the bundle's spec names,
    else what the file holds; the spec's tile, else one that fits the grid and the record."""
    from oceanlab.data.cf import KELVIN

    units = base.units or found.units or "degC"
    mask = None if base.no_mask else (base.mask or found.mask)
    return {"data_var": base.var or found.var or NONE, "data_time": base.time or found.time or NONE,
            "data_depth": base.depth or found.depth or NONE, "data_mask": mask or NONE,
            "data_units": "K" if units.strip().lower() in KELVIN else "degC",
            "data_kind": KINDS[int(base.anomaly or found.anomaly)],
            "data_tile": base.tile if base.tile != "auto" else data_source.default_tile(
                found.shape, found.n_time, base.first + 2)}


def _kept_in(key: str, options: list) -> list:
    """``options``, after resetting a kept value of widget ``key`` that is not among them."""
    if st.session_state.get(key) not in options:
        st.session_state[key] = options[0]
    return options


def reading_changes(values: dict) -> dict:
    """The ``DataSpec`` reading options of the reading fields' values (widget key -> value,
    as ``reading_defaults`` gives them)."""
    var, time, depth, mask = (values[f"data_{name}"] for name in ("var", "time", "depth", "mask"))
    return {"var": None if var == NONE else var, "time": None if time == NONE else time,
            "depth": None if depth == NONE else depth, "mask": None if mask == NONE else mask,
            "no_mask": mask == NONE, "units": values["data_units"],
            "anomaly": values["data_kind"] == KINDS[1], "tile": values["data_tile"].strip()}


def data_fields(base: DataSpec, owner) -> DataSpec | None:
    """``base`` with the reading options and split of the data fields, or None after an
    error. The fields are filled afresh from each new file (``owner``): what it holds. Left
    as filled for the bundle's own file, they spell out what its spec leaves to detection:
    the spec is kept as it is, so the pages know the data for its own (stored results)."""
    changes = {}
    defaults = {"data_split": split_text(base.split)}
    if not base.is_synthetic:
        name = Path(base.path).name
        try:
            found = common.detect(base.path, base.stamp())
        except data_source.DataError as err:
            st.error(common.for_page(str(err), base))
            return None
        if found.ocean_file:
            st.caption(f"{name} is an ocean file (already cut into tiles by "
                       "`oceanlab data tile`): it is read as stored.")
        else:
            if found.problem:
                st.warning(f"Reading {name} as found fails: "
                           f"{common.for_page(found.problem, base)}. Set the fields below.")
            defaults |= reading_defaults(found, base)
    common.fill_defaults(FIELDS_OWNER_KEY, owner, defaults)
    if not base.is_synthetic and not found.ocean_file:
        row = st.columns(4)
        var = row[0].selectbox("Variable", _kept_in("data_var", list(found.fields) or [NONE]),
                               key="data_var")
        time = row[1].selectbox("Time", _kept_in("data_time", list(found.times) or [NONE]),
                                key="data_time")
        depth = row[2].selectbox("Depth axis (surface level read)",
                                 _kept_in("data_depth", [NONE, *found.depths]), key="data_depth")
        mask = row[3].selectbox("Land mask", _kept_in("data_mask", [NONE, *found.masks]),
                                key="data_mask")
        row = st.columns(4)
        units = row[0].selectbox("Units", ["degC", "K"], key="data_units")
        kind = row[1].radio("Values", KINDS, key="data_kind")
        tile = row[2].text_input("Tile (cells)", key="data_tile",
                                 help="regions cut from the grid: NxM cells, N (square), "
                                      "whole (the grid as one region) or auto (the whole grid "
                                      "when small, else 50x50)")
        changes = reading_changes({"data_var": var, "data_time": time, "data_depth": depth,
                                   "data_mask": mask, "data_units": units, "data_kind": kind,
                                   "data_tile": tile})
        if owner[0] == "own" and changes == reading_changes(reading_defaults(found, base)):
            changes = {}
    text = st.text_input("Split", key="data_split",
                         help="how videos are cut: auto (the longest that give every split "
                              "videos), paper (200 frames, 150 shared, 8 blocks) or "
                              "LENGTH:OVERLAP[:A,val,test,B]")
    try:
        return dataclasses.replace(base, split=parse_split(text), **changes)
    except ValueError as err:
        st.error(common.for_page(str(err), base))
        return None


def leads_field(spec: DataSpec, own: DataSpec, owner) -> DataSpec | None:
    """``spec`` with the leads of the Leads field: at first the most its data and split
    allow (at most the bundle's), with those it allows beside it; None after an error."""
    try:
        fits = common.leads_that_fit(spec, own.leads)
        step = common.time_step(spec)
    except data_source.DataError as err:
        st.error(f"{spec.describe()} cannot be used: {common.for_page(str(err), spec)}")
        return None
    allowed = [n for n in fits if n <= spec.leads]
    common.fill_defaults(LEADS_OWNER_KEY, owner,
                         {"data_leads": allowed[-1] if allowed else spec.leads})
    common.keep_in_range("data_leads", 1, own.leads)
    n_leads = st.number_input(f"Leads ({step.units} ahead)", 1, own.leads, key="data_leads",
                              help="at most the bundle's leads")
    st.caption(f"Leads these data allow with this split: {data_source.leads_text(fits)} "
               f"(the bundle forecasts {own.leads}).")
    return dataclasses.replace(spec, leads=int(n_leads))


def results_section(manifest: dict) -> None:
    """The bundle's recorded test metrics: a table at a few leads, downloads, RMSE per lead."""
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
    st.caption(f"On the bundle's own data, {common.own_data().describe()}, whatever the pages "
               "read: the Confidence bounds page recomputes them on other data.")
    table = summary_table(results, metrics=("rmse", "picp", "mpiw", "cwc"))
    # short headers (units in the caption below), so every column fits the page
    table.columns = [f"{metric.split(' (')[0]} {lead}" for metric, lead in table.columns]
    # three significant digits keep every column narrow (a CWC of 4e8 included), so the table
    # fits the page without a scroll bar hiding its last columns
    st.dataframe(table, key="home_metrics", column_config={
        column: st.column_config.NumberColumn(format="%.3g") for column in table.columns})
    st.caption("At the first, middle and last lead (the number after each score): RMSE and MPIW "
               "in °C, PICP the share of truths inside the 68% band, CWC without unit (smaller is "
               "better).")
    name = common.current_bundle().name
    left, right, _ = st.columns([1, 2, 3])
    left.download_button("Table (CSV)", model_bundle.table_csv(table),
                         file_name=f"{name}-test-metrics.csv", mime="text/csv",
                         key="home_metrics_csv", icon=":material/download:")
    right.download_button("Every lead and metric (CSV)", model_bundle.results_csv(results),
                          file_name=f"{name}-test-results.csv", mime="text/csv",
                          key="home_results_csv", icon=":material/download:")
    st.plotly_chart(rmse_per_lead(results, common.lead_unit(common.own_data())), key="home_rmse")


# No page or page_icon icons: the browser would fetch them (as the favicon) from the internet.
st.set_page_config(page_title="oceanlab", layout="wide")
common.keep_widget_state()
navigation = st.navigation([
    st.Page(home, title="Home", default=True),
    st.Page("pages/1_Forecast_explorer.py", title="Forecast explorer"),
    st.Page("pages/2_Confidence_bounds.py", title="Confidence bounds"),
    st.Page("pages/3_Glider_mission.py", title="Glider mission"),
    st.Page("pages/4_ENSO_plume.py", title="ENSO plume"),
])
navigation.run()
common.source_caption()
