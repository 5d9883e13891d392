"""The ENSO plume page in a real browser on a tiny bundle trained on HadISST: the plume and
skill figures draw, another init redraws the plume, and the page shows no exception and the
console no error (``check_clean``, which also takes the screenshot ``enso_plume.png``). The
server, browser and helpers are those of ``test_browser.py``."""
# ruff: noqa: F811  (the fixtures imported from test_browser are the tests' arguments)

from __future__ import annotations

import os

import pytest
from test_browser import (  # noqa: F401  (fixtures)
    _browser_present,
    check_clean,
    choose,
    open_page,
    page,
    server,
    wait_idle,
)

pytestmark = pytest.mark.browser
PLOTS = "() => document.querySelectorAll('.st-key-plume_figure .js-plotly-plot, " \
        ".st-key-plume_skill .js-plotly-plot').length === 2"


@pytest.fixture(scope="module")
def app_data(hadisst_bundle, tmp_path_factory):
    """(env for the server on the tiny HadISST bundle, None: no synthetic ocean)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "OCEANLAB_BUNDLE": str(hadisst_bundle),
           "OCEANLAB_CACHE": str(tmp_path_factory.mktemp("plume-cache"))}
    return env, None


def test_the_plume_page_draws_and_follows_the_init(page):
    wait_idle(page)
    open_page(page, "ENSO plume")
    page.wait_for_function(PLOTS, timeout=120_000)
    title = page.locator(".st-key-plume_figure .gtitle").text_content()
    assert title.startswith("Nino-3.4 plume from ")
    page.locator(".st-key-plume_init [role='combobox']").click()
    months = page.get_by_role("option").all_inner_texts()
    other = next(m for m in months if not title.endswith(m))  # the first init not shown
    page.keyboard.press("Escape")
    choose(page, "plume_init", other)
    page.wait_for_function("m => document.querySelector('.st-key-plume_figure .gtitle')"
                           ".textContent.endsWith(m)", arg=other, timeout=60_000)
    page.wait_for_function(PLOTS, timeout=60_000)
    check_clean(page, "enso_plume")
