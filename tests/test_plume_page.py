"""The ENSO plume in the app (``pages/4_ENSO_plume.py`` headless, ``AppTest``) and in the HTML
report (``oceanlab report --plume``), on a tiny bundle trained on HadISST; and the one-line
refusal, before any forecast, of data that miss the Nino-3.4 box (the shipped synthetic
bundle, a tiny bundle of a Californian file)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import short_bundles
import xarray as xr
from streamlit.testing.v1 import AppTest
from test_app import SMALL_DATA_ENV

from oceanlab.appcore import plume as app_plume
from oceanlab.cli import main
from oceanlab.data.spec import DataSpec
from oceanlab.models import load_forecasters
from oceanlab.protocol.plume import (
    COVERING_BUNDLE,
    INDEX_PERSISTENCE,
    nino34_plume,
    plume_scores,
    plume_table,
)
from oceanlab.registry import load_bundle

ROOT = Path(__file__).resolve().parent.parent
APP = str(ROOT / "app.py")
PAGE = "pages/4_ENSO_plume.py"
DEFAULT = ["ensemble", "persistence", "damped-persistence"]
BOX = "do not cover the Nino-3.4 box (5S-5N, 170W-120W)"


@pytest.fixture(scope="module")
def reference(hadisst_bundle):
    """(spec, ocean, forecasters, the plume of the default models) of the HadISST bundle,
    computed here without the app."""
    bundle = load_bundle(hadisst_bundle)
    spec = DataSpec.from_manifest(bundle.manifest)
    ocean = spec.open()
    forecasters = load_forecasters(bundle, DEFAULT)
    return spec, ocean, forecasters, nino34_plume(forecasters, spec.splits(ocean), spec.leads,
                                                  spec.first)


def page_on(bundle: str | None, monkeypatch, tmp_path) -> AppTest:
    """The ENSO plume page of the app on ``bundle`` (None: the shipped one) and, where it is
    synthetic, the small synthetic ocean."""
    for name, value in SMALL_DATA_ENV.items():
        monkeypatch.setenv(name, value)
    if bundle is None:
        monkeypatch.delenv("OCEANLAB_BUNDLE", raising=False)
    else:
        monkeypatch.setenv("OCEANLAB_BUNDLE", bundle)
    monkeypatch.setenv("OCEANLAB_CACHE", str(tmp_path / "cache"))
    at = AppTest.from_file(APP, default_timeout=120).run()
    assert not at.exception, [e.value for e in at.exception]
    at.switch_page(PAGE).run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def chart_title(at: AppTest, index: int) -> str:
    return json.loads(at.get("plotly_chart")[index].proto.spec)["layout"]["title"]["text"]


def test_the_page_says_the_shipped_bundle_misses_the_box_before_forecasting(monkeypatch,
                                                                             tmp_path):
    def no_forecast(*args, **kwargs):
        raise AssertionError("the plume was computed")

    monkeypatch.setattr(app_plume, "nino34_plume", no_forecast)
    at = page_on(None, monkeypatch, tmp_path)
    [warning] = [w.value for w in at.warning]
    assert "No ENSO plume for these data" in warning
    assert f"The bundle's data, the synthetic ocean (seed 0, first 2 regions x 800 frames), {BOX}"\
        in warning and "none of its 2 regions does" in warning
    assert warning.endswith(f"a bundle trained on HadISST covers it: {COVERING_BUNDLE}")
    assert [c.value for c in at.code] == [COVERING_BUNDLE] and "--data hadisst" in COVERING_BUNDLE
    assert not at.multiselect and not at.get("plotly_chart") and not at.error


def test_a_missing_bundle_is_an_error_before_the_box(monkeypatch, tmp_path):
    at = page_on(str(tmp_path / "no-bundle"), monkeypatch, tmp_path)
    assert any("no-bundle" in e.value for e in at.error) and not at.warning


def test_the_page_draws_the_plume_of_a_hadisst_bundle(hadisst_bundle, reference, monkeypatch,
                                                     tmp_path):
    *_, ds = reference
    at = page_on(str(hadisst_bundle), monkeypatch, tmp_path)
    assert at.multiselect(key="plume_models").value == DEFAULT
    months = [str(m) for m in ds["init"].values.astype("datetime64[M]")]
    picker = at.selectbox(key="plume_init")
    strongest = months[int(np.argmax(np.abs(ds["at_init"].values)))]
    assert picker.options == months and picker.value == strongest
    assert len(at.get("plotly_chart")) == 2
    assert chart_title(at, 0) == f"Nino-3.4 plume from {strongest}"
    names = [INDEX_PERSISTENCE, *DEFAULT]
    for i, metric in enumerate(("rmse", "acc", "coverage")):  # a tab each, in this order
        table = at.dataframe[i].value
        assert list(table.index) == names and list(table.columns) == list(ds["lead"].values)
        np.testing.assert_allclose(table.to_numpy(float), ds[metric].sel(model=names).values,
                                   atol=5e-4)
    labels = [b.proto.label for b in at.get("download_button")]
    assert labels[:3] == ["plume (CSV)", "scores per lead (CSV)", "plume (NetCDF)"]
    assert len(labels) == 7  # and each figure as HTML and PNG

    at.selectbox(key="plume_init").select(months[0]).run()
    assert not at.exception and chart_title(at, 0) == f"Nino-3.4 plume from {months[0]}"
    at.multiselect(key="plume_models").set_value([]).run()
    assert not at.exception
    assert list(at.dataframe[0].value.index) == [INDEX_PERSISTENCE]


def test_plumes_of_one_model_each_merge_into_the_plume_of_all(reference):
    spec, ocean, forecasters, ds = reference
    parts = [app_plume.model_plume({name: f}, ocean, spec) for name, f in forecasters.items()]
    merged = app_plume.merge_plumes(parts)
    xr.testing.assert_identical(merged, ds)
    alone = app_plume.merge_plumes([app_plume.model_plume({}, ocean, spec)])
    assert list(alone["model"].values) == [INDEX_PERSISTENCE]


def test_the_report_adds_the_plume_and_its_files(hadisst_bundle, reference, tmp_path, capsys):
    *_, ds = reference
    results = tmp_path / "eval"
    assert main(["evaluate", "--bundle", str(hadisst_bundle), "--videos", "1", "--models",
                 "persistence", "--out", str(results)]) == 0
    capsys.readouterr()
    assert main(["report", "--results", str(results), "--plume"]) == 0
    page = (results / "report.html").read_text()
    assert "ENSO plume: the Nino-3.4 index" in page and "Nino-3.4 plume from" in page
    for name in ("report-plume.csv", "report-plume-scores.csv", "report-plume.nc"):
        assert f'href="{name}"' in page and (results / name).is_file()
    table = pd.read_csv(results / "report-plume.csv")
    expected = plume_table(ds)
    assert list(table.columns) == list(expected.columns)
    np.testing.assert_allclose(table["high"], expected["high"])
    np.testing.assert_allclose(table["member_2"], expected["member_2"], equal_nan=True)
    scores = pd.read_csv(results / "report-plume-scores.csv")
    np.testing.assert_allclose(scores["coverage"], plume_scores(ds)["coverage"])
    with xr.open_dataset(results / "report-plume.nc", engine="h5netcdf") as back:
        xr.testing.assert_allclose(back[["mean", "low", "high", "rmse"]],
                                   ds[["mean", "low", "high", "rmse"]])


def test_the_report_refuses_a_plume_of_data_that_miss_the_box(hadisst_bundle, tmp_path,
                                                              capsys):
    results = tmp_path / "eval"
    assert main(["evaluate", "--bundle", str(hadisst_bundle), "--videos", "1", "--models",
                 "persistence", "--out", str(results)]) == 0
    californian = short_bundles.train_bundle(short_bundles.write_monthly(tmp_path),
                                             tmp_path / "californian", 1)
    capsys.readouterr()
    out = tmp_path / "report.html"
    assert main(["report", "--results", str(results), "--plume", str(californian),
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and BOX in err and COVERING_BUNDLE in err
    assert err.startswith(f"oceanlab report: error: the data of bundle {californian}")
    assert not out.exists()
    assert main(["report", "--results", str(results), "--plume", "--plume-models", "gp",
                 "--out", str(out)]) == 2
    assert "has no component 'gp'" in capsys.readouterr().err and not out.exists()
