"""A tour of every page in a real browser on a bundle trained on HadISST (monthly real SST,
the 13x57 5-degree grid as one region, 6 leads): each page opens with no exception on the
page and no error in the console (``check_clean``, which takes the screenshots), and shows
what these data make of it: leads in months, map ticks in degrees with their hemispheres,
the glider's pace on a 5-degree monthly grid, the Nino-3.4 plume.

By default (and in CI) the app runs on the tiny HadISST bundle the session fixture
``hadisst_bundle`` trains in seconds, with the cheapest models where a page forecasts; the
screenshots go to ``test-output/screenshots/hadisst/``. With ``OCEANLAB_SAVE_SCREENSHOTS=1``
it runs on the shipped ``assets/bundle-hadisst`` (the test fails when it is missing) and the
screenshots are also copied to ``assets/screenshots/hadisst/``. The server, the browser and
the helpers are those of ``test_browser.py``.
"""
# ruff: noqa: F811  (the fixtures imported from test_browser are the tests' arguments)

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
from test_browser import (  # noqa: F401  (fixtures)
    FOR_README,
    IDLE_TIMEOUT_S,
    README_SHOTS,
    ROOT,
    SHOTS,
    _browser_present,
    check_clean,
    metric_value,
    open_page,
    page,
    play_to_last_lead,
    server,
    step_and_run_glider,
    wait_idle,
)
from test_browser_plume import PLOTS

from oceanlab.appcore.data_source import bundle_data, load_ocean
from oceanlab.registry import read_manifest

pytestmark = pytest.mark.browser

SHIPPED = ROOT / "assets" / "bundle-hadisst"
HERE = SHOTS / "hadisst"  # apart from the synthetic tour's screenshots of the same names
KEPT = README_SHOTS / "hadisst" if FOR_README else None
CHEAP = "persistence"  # forecasts every init at once
PACE = "The glider moves one cell per step: about 556 km per month here"  # 5 degrees a month


@pytest.fixture(scope="module")
def app_data(request, tmp_path_factory):
    """(env for the server on a HadISST bundle, None: no synthetic ocean): the shipped one
    with ``OCEANLAB_SAVE_SCREENSHOTS=1``, else the tiny one of the session."""
    if FOR_README:
        if not (SHIPPED / "manifest.json").is_file():
            pytest.fail(f"OCEANLAB_SAVE_SCREENSHOTS=1 needs the shipped HadISST bundle at "
                        f"{SHIPPED} (trained by `oceanlab train --preset hadisst --data "
                        "hadisst`); it is missing", pytrace=False)
        bundle = SHIPPED
    else:
        bundle = request.getfixturevalue("hadisst_bundle")
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "OCEANLAB_BUNDLE": str(bundle),
           "OCEANLAB_CACHE": str(tmp_path_factory.mktemp("hadisst-cache"))}
    return env, None


@pytest.fixture(scope="module")
def manifest(app_data) -> dict:
    return read_manifest(Path(app_data[0]["OCEANLAB_BUNDLE"]))


def texts(page, selector: str) -> list[str]:
    """The text of every element ``selector`` matches."""
    return page.locator(selector).all_text_contents()


def shown(page, text: str) -> None:
    """Wait (up to the idle timeout) until ``text`` is on the page: a loaded machine may draw
    it a rerun later than the page went idle."""
    page.get_by_text(text).first.wait_for(timeout=IDLE_TIMEOUT_S * 1000)


def test_home_page(page, manifest):
    wait_idle(page)
    body = page.locator('[data-testid="stMain"]')
    shown(page, "Bundle:")
    assert "HadISST_sst_5x5.nc" in body.inner_text()
    assert "ENSO plume: the Nino-3.4 index forecast" in body.inner_text()  # every page named
    using = page.locator('[data-testid="stAlertContentSuccess"]').inner_text()
    assert "1 region of 13x57 cells, 372 monthly frames (1991-01 to 2021-12), 6 test videos, " \
           "6 leads" in using, using  # one region, frames by their month
    page.locator(".st-key-data_leads").get_by_text("Leads (months ahead)").wait_for(
        timeout=IDLE_TIMEOUT_S * 1000)
    if manifest.get("test_results"):
        shown(page, "Recorded test metrics")
        assert "lead (months)" in texts(page, ".st-key-home_rmse .xtitle")
    check_clean(page, "home", KEPT, HERE)


def test_forecast_explorer_plays_every_month(page, manifest):
    open_page(page, "Forecast explorer")
    leads = manifest["config"]["leads"]
    assert leads == 6
    shown(page, f"step through leads 1-{leads} (one month each)")
    play_to_last_lead(page, leads)
    title = page.locator(".st-key-explorer_maps .gtitle").first.text_content()
    assert re.search(r", from 2014-\d\d: init frame 12 \(2015-\d\d\), lead 6 \(frame 18\)$",
                     title), title  # the months of monthly frames, no day or hour
    maps = ".st-key-explorer_maps .js-plotly-plot"
    lons, lats = texts(page, f"{maps} .xtick text"), texts(page, f"{maps} .ytick text")
    assert lons and all(re.fullmatch(r"\d+°[EW]", t) for t in lons), lons
    assert lats and all(re.fullmatch(r"\d+°[NS]", t) for t in lats), lats
    assert {t[-1] for t in lats} == {"N", "S"}, lats  # 30°S to 30°N
    assert {t[-1] for t in lons} == {"E", "W"}, lons  # 20°E to 60°W, over the date line
    assert texts(page, ".st-key-explorer_cell .xtitle") == ["lead (months)"]
    assert re.search(r"cell \d+\.\d\d°[NS] \d+\.\d\d°[EW]",
                     " ".join(texts(page, ".st-key-explorer_cell .gtitle")))
    check_clean(page, "forecast_explorer", KEPT, HERE)


def test_confidence_bounds_in_months(page, manifest):
    open_page(page, "Confidence bounds")
    # the bundle's own data, as the home page left them: its stored results, where it has any
    assert page.get_by_text("are for its own data").count() == 0
    if not manifest.get("test_results"):  # the tiny bundle stores none: one test video, cheaply
        shown(page, "This bundle has no stored test results")
        page.get_by_text("Recompute on test videos").click()
        models = page.locator(".st-key-bounds_models")
        models.get_by_role("button", name="Clear all").click()
        wait_idle(page)  # the rerun of Clear all would close a list opened during it
        models.locator("[role='combobox']").click()
        page.get_by_role("option", name=CHEAP, exact=True).click()
        page.keyboard.press("Escape")
        wait_idle(page)
        page.get_by_label("Number of test videos").fill("1")
        page.get_by_label("Number of test videos").press("Enter")
        wait_idle(page)
        shown(page, "6 leads (monthly) from frame 12")
        page.locator(".st-key-bounds_recompute button").click()
        page.wait_for_function("() => document.body.innerText.includes('Recomputed on 1 test')",
                               timeout=IDLE_TIMEOUT_S * 1000)
        wait_idle(page)
        assert page.locator(".st-key-bounds_stored").count() == 0  # none to go back to
    else:
        shown(page, "Stored test results of the bundle")
    page.locator(".js-plotly-plot").nth(3).wait_for(timeout=IDLE_TIMEOUT_S * 1000)
    wait_idle(page)
    for key in ("bounds_rmse", "bounds_cwc"):
        assert texts(page, f".st-key-{key} .xtitle") == ["lead (months)"], key
    check_clean(page, "confidence_bounds", KEPT, HERE)


def test_glider_mission_on_a_monthly_grid(page, manifest):
    open_page(page, "Glider mission")
    shown(page, PACE)
    if FOR_README:  # the ensemble on the band the stored benchmark used
        step_and_run_glider(page, band=(27.0, 28.0))
        shown(page, "6 test videos × 5 missions")
    else:  # the cheapest model, and a band holding every temperature: each new cell scores
        sst = load_ocean(bundle_data(manifest))["sst"]
        step_and_run_glider(page, model=CHEAP, band=(float(np.nanmin(sst.values)) - 1,
                                                     float(np.nanmax(sst.values)) + 1))
        assert int(metric_value(page, "Score")) > 0
    title = " ".join(texts(page, ".st-key-glider_map .gtitle"))
    assert re.search(r"frame \d+ \(20[12]\d-\d\d\)", title), title  # a month, not an hour
    check_clean(page, "glider_mission", KEPT, HERE)


def test_enso_plume_draws(page, manifest):
    open_page(page, "ENSO plume")
    page.wait_for_function(PLOTS, timeout=IDLE_TIMEOUT_S * 1000)
    wait_idle(page)
    title = page.locator(".st-key-plume_figure .gtitle").text_content()
    assert re.fullmatch(r"Nino-3\.4 plume from 20(1[4-9]|2[01])-\d\d", title), title
    lead_axes = texts(page, ", ".join(f".st-key-plume_skill .{x}title" for x in ("x", "x2", "x3")))
    assert lead_axes == ["lead (months)"] * 3, lead_axes
    check_clean(page, "enso_plume", KEPT, HERE)
