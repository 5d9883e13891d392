"""Compare at the end of a glider mission in a real browser on the tiny 1-lead and 2-lead
bundles the CLI trains on a short monthly series (tests/short_bundles.py): the server,
browser and helpers are those of ``test_browser.py``; the test fails on an exception shown on
the page or an error in the browser console (``check_clean``)."""
# ruff: noqa: F811  (the fixtures imported from test_browser are the tests' arguments)

from __future__ import annotations

import os

import pytest
import short_bundles
from test_browser import (  # noqa: F401  (fixtures)
    _browser_present,
    check_clean,
    choose,
    click,
    open_page,
    page,
    server,
    wait_idle,
)

from oceanlab.registry import read_manifest

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module", params=[1, 2], ids=["1-lead", "2-lead"])
def app_data(request, tmp_path_factory):
    """(env for the server on a tiny bundle of 1 or 2 leads, None: no synthetic ocean)."""
    folder = tmp_path_factory.mktemp(f"short-{request.param}")
    data = short_bundles.write_monthly(folder, offset=-6.0 if request.param == 2 else 0.0)
    bundle = short_bundles.train_bundle(data, folder / "bundle", request.param)
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "OCEANLAB_BUNDLE": str(bundle),
           "OCEANLAB_CACHE": str(folder / "cache")}
    return env, None


def test_compare_at_the_end_of_a_short_lead_mission(page, app_data):
    wait_idle(page)
    open_page(page, "Glider mission")
    choose(page, "glider_model", "persistence")
    choose(page, "glider_planner", "greedy")
    click(page, "glider_start")
    page.wait_for_function("() => document.body.innerText.includes('Planners and models')",
                           timeout=120_000)
    wait_idle(page)
    page.locator(".st-key-glider_compare button").click()
    page.wait_for_function("() => document.querySelector('.st-key-glider_compare_chart')",
                           timeout=120_000)
    wait_idle(page)
    assert page.locator(".st-key-glider_compare_chart .js-plotly-plot").count() == 1
    leads = read_manifest(app_data[0]["OCEANLAB_BUNDLE"])["config"]["leads"]
    check_clean(page, f"glider_compare_{leads}_lead")
