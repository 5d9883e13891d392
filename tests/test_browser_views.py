"""What a user sees on the three views, in a real browser: ``streamlit run app.py`` driven by
Playwright in Debian's chromium (the server, browser and helpers are those of
``test_browser.py``). Each test fails on an exception shown on the page or an error in the
browser console (``check_clean``).
"""
# ruff: noqa: F811  (the fixtures imported from test_browser are the tests' arguments)

from __future__ import annotations

import re
import time

import numpy as np
import pytest
import xarray as xr
from test_browser import (  # noqa: F401  (fixtures)
    SHOTS,
    VIEWPORT,
    _browser_present,
    app_data,
    check_clean,
    choose,
    click,
    metric_value,
    open_page,
    page,
    server,
    wait_idle,
)

pytestmark = pytest.mark.browser

PLOT = ".js-plotly-plot"


def chart(page, key: str):
    """The plotly graph div of the chart with Streamlit ``key``."""
    return page.locator(f".st-key-{key} {PLOT}").first


def figure(page, key: str) -> dict:
    """{data: [{name, type, line colour, marker symbol}], layout: {...}} of a chart."""
    return chart(page, key).evaluate(
        "gd => ({data: gd.data.map(t => ({name: t.name, type: t.type, "
        "colour: t.line && t.line.color, symbol: t.marker && t.marker.symbol})), "
        "layout: JSON.parse(JSON.stringify(gd.layout))})")


def ticks(page, key: str, axis: str = "x") -> list[str]:
    """The tick labels drawn on the ``axis`` ('x' or 'y') axes of a chart."""
    return chart(page, key).evaluate(
        f"gd => [...gd.querySelectorAll('.{axis}tick text')].map(t => t.textContent)")


def text_of(page) -> str:
    return page.locator('[data-testid="stMain"]').inner_text()


def set_field(page, label: str, value: str) -> None:
    """Type ``value`` into the number input labelled ``label`` and press Enter."""
    field = page.get_by_label(label, exact=True)
    field.fill(value)
    field.press("Enter")
    wait_idle(page)


def errors_shown(page) -> list[str]:
    return [e.inner_text() for e in page.locator('[data-testid="stAlertContentError"]').all()]


def click_cell(page, key: str, lon: float, lat: float, axis: str = "") -> str:
    """Click the map point (lon, lat) of subplot ``axis`` ('' for the first) of a chart;
    the hover label shown there before the click."""
    where = ("(gd, a) => { const L = gd._fullLayout, x = L['xaxis' + a[0]],"
             " y = L['yaxis' + a[0]]; const r = gd.getBoundingClientRect();"
             " return [r.left + x._offset + x.l2p(a[1]), r.top + y._offset + y.l2p(a[2])]; }")
    page.set_viewport_size({"width": VIEWPORT["width"], "height": 2400})  # the whole chart
    chart(page, key).scroll_into_view_if_needed()
    time.sleep(1.0)  # plotly redraws for the new size
    box = chart(page, key).evaluate(where, [axis, lon, lat])
    page.mouse.move(box[0], box[1])
    time.sleep(0.3)
    hover = chart(page, key).locator(".hoverlayer").first.text_content()
    page.mouse.click(box[0], box[1])
    page.set_viewport_size(VIEWPORT)
    wait_idle(page)
    return hover


def go(page, title: str) -> None:
    """Open the page ``title`` once the app's own navigation is up (before the first run,
    the sidebar lists Streamlit's default pages/ entries instead)."""
    wait_idle(page)
    open_page(page, title)


# Forecast explorer.

def test_explorer_maps_are_readable_and_a_click_picks_the_cell(page, app_data):
    _, ocean = app_data
    go(page, "Forecast explorer")
    chart(page, "explorer_maps").wait_for()
    # Lon/lat ticks on the maps, with hemispheres (the synthetic ocean is west of 0), no sign.
    x_ticks, y_ticks = ticks(page, "explorer_maps"), ticks(page, "explorer_maps", "y")
    assert x_ticks and all(t.endswith("°W") for t in x_ticks), x_ticks
    assert y_ticks and all(t.endswith("°N") for t in y_ticks), y_ticks
    spec = figure(page, "explorer_maps")
    names = [t["name"] for t in spec["data"] if t["type"] == "heatmap" and t["name"] != "land"]
    assert "gp-iv mean" not in names  # shared with gp: drawn once, and said so
    assert "gp-iv mean = gp mean" in " ".join(a["text"] for a in spec["layout"]["annotations"])
    assert "truth inside" in spec["layout"]["coloraxis2"]["colorbar"]["title"]["text"]
    assert "in band" not in chart(page, "explorer_maps").inner_text()
    assert "Same mean, one map and one line" in text_of(page)
    std_scales = {k: (v["cmin"], v["cmax"]) for k, v in spec["layout"].items()
                  if k.startswith("coloraxis") and k not in ("coloraxis", "coloraxis2")}
    # Click a water cell (not the default) on the truth map: the band chart follows.
    for _ in range(60):  # background forecasting done (the page shows it on a rerun)
        if "Every init of this video" in text_of(page):
            break
        time.sleep(2.0)
        go(page, "Forecast explorer")
    wait_idle(page)
    if ocean is not None:
        lat, lon = ocean["lat"].values[0], ocean["lon"].values[0]
        y, x = 10, 12
        hover = click_cell(page, "explorer_maps", float(lon[y, x]), float(lat[y, x]))
        assert re.search(r"\d°N \d+\.\d\d°W", hover) and "°E" not in hover, hover
        page.wait_for_function(  # cells are ~3 px wide: the click may pick a neighbour
            "() => { const gd = document.querySelector('.st-key-explorer_cell .js-plotly-plot');"
            " return gd && !gd.layout.title.text.includes('y=24, x=24'); }", timeout=30_000)
        title = figure(page, "explorer_cell")["layout"]["title"]["text"]
        got = re.search(r"y=(\d+), x=(\d+)", title)
        assert abs(int(got[1]) - y) <= 1 and abs(int(got[2]) - x) <= 1, title
        assert "°N" in title and "°W" in title and "-" not in title, title
        assert page.get_by_label("y (row)", exact=True).input_value() == got[1]
    # A later init keeps the std colour scales (fixed for the video).
    slider = page.locator(".st-key-explorer_init input[type=range]")
    slider.focus()
    for _ in range(5):
        slider.press("ArrowRight")
    wait_idle(page)
    later = figure(page, "explorer_maps")["layout"]
    assert std_scales == {k: (later[k]["cmin"], later[k]["cmax"]) for k in std_scales}
    check_clean(page, "explorer_maps")


def maps_lead(page) -> int:
    """The lead named in the explorer maps' drawn title."""
    text = chart(page, "explorer_maps").locator(".gtitle").text_content()
    return int(re.search(r"lead (\d+) ", text)[1])


CURRENT_LEAD = ".slider-group > .slider-label"  # plotly's slider: 'lead 4' above the rail


def slider_lead(page) -> int:
    """The lead the maps' own (plotly) slider shows."""
    text = chart(page, "explorer_maps").locator(CURRENT_LEAD).text_content()
    return int(re.search(r"lead (\d+)", text)[1])


def wait_leads(page, test: str, timeout_s: float = 120) -> None:
    """Until ``test`` (JS of ``lead``, the lead in the maps' title) holds and the slider
    shows the same lead. Generous: on a loaded machine one frame can take seconds to draw."""
    page.wait_for_function(
        "test => { const gd = document.querySelector('.st-key-explorer_maps .js-plotly-plot');"
        " const t = gd && gd.querySelector('.gtitle'), v = gd && gd.querySelector("
        "'.slider-group > .slider-label'); if (!t || !v) return false;"
        " const lead = +/lead (\\d+) /.exec(t.textContent)[1];"
        " return +/lead (\\d+)/.exec(v.textContent)[1] === lead && eval(test); }",
        arg=test, timeout=timeout_s * 1000, polling=200)  # on a timer: plotly's animation
    # loop holds the browser's animation frames, which the default polling waits for


def watch_maps(page) -> None:
    """Record in the page every frame the maps draw (``window.leads``), how often an
    animation ended or was interrupted (``window.stops``) and every state the script goes
    through (``window.runs``): a rerun of the page would show there."""
    page.evaluate(
        "() => { window.leads = []; window.runs = []; window.stops = 0;"
        " const gd = document.querySelector('.st-key-explorer_maps .js-plotly-plot');"
        " gd.on('plotly_animatingframe', e => window.leads.push(+e.name));"
        " gd.on('plotly_animated', () => window.stops++);"
        " gd.on('plotly_animationinterrupted', () => window.stops++);"
        " const app = document.querySelector('[data-testid=stApp]');"
        " new MutationObserver(() => window.runs.push(app.getAttribute("
        "'data-test-script-state'))).observe(app, {attributes: true,"
        " attributeFilter: ['data-test-script-state']}); }")


def show_maps(page) -> None:
    """A viewport tall enough for the whole maps figure, scrolled to it."""
    page.set_viewport_size({"width": VIEWPORT["width"], "height": 2400})
    chart(page, "explorer_maps").scroll_into_view_if_needed()
    time.sleep(1.0)  # plotly redraws for the new size


def buttons(page) -> dict[str, tuple[float, float]]:
    """Where the maps' plotly buttons are on the screen, by their first character ('▶',
    '❚'), read while the maps stand still (they do not move)."""
    where = {}
    for button in chart(page, "explorer_maps").locator(".updatemenu-button").all():
        box = button.bounding_box()
        where[button.text_content()[0]] = (box["x"] + box["width"] / 2,
                                           box["y"] + box["height"] / 2)
    return where


def press(page, where: tuple[float, float]) -> None:
    """Click at ``where`` (a button's place from ``buttons``), as a person would: nothing
    waits on the page first, which a playing animation keeps busy."""
    page.mouse.click(*where)


def pause(page, where: tuple[float, float], stops: int) -> int:
    """Press Pause (at ``where``), wait until the animation has stopped (``window.stops``
    passes ``stops``), check that it stays stopped, and return the lead shown."""
    press(page, where)
    page.wait_for_function("n => window.stops > n", arg=stops, timeout=120_000, polling=200)
    shown = page.evaluate("() => window.leads.length")
    time.sleep(3.0)  # paused: no frame comes
    assert page.evaluate("() => window.leads.length") == shown
    lead = maps_lead(page)
    assert slider_lead(page) == lead == page.evaluate("() => window.leads.at(-1)")
    return lead


def slide_to(page, lead: int, drag: bool = False) -> None:
    """Click the maps' plotly slider at ``lead`` (``drag``: drag its grip there)."""
    maps = chart(page, "explorer_maps")
    rail = maps.locator(".slider-rail-touch-rect")
    label = maps.locator(".slider-label-group").filter(has_text=re.compile(f"^{lead}$")).first
    x = label.bounding_box()["x"] + label.bounding_box()["width"] / 2
    box = rail.bounding_box()
    y = box["y"] + box["height"] / 2
    if drag:
        grip = maps.locator(".slider-grip-rect").bounding_box()
        page.mouse.move(grip["x"] + grip["width"] / 2, grip["y"] + grip["height"] / 2)
        page.mouse.down()
        page.mouse.move(x, y, steps=8)
        page.mouse.up()
    else:
        page.mouse.click(x, y)


def test_explorer_plays_pauses_and_slides_in_the_browser_without_a_rerun(page):
    go(page, "Forecast explorer")
    chart(page, "explorer_maps").wait_for()
    show_maps(page)
    wait_leads(page, "lead === 1")
    watch_maps(page)
    button = buttons(page)
    press(page, button["▶"])
    time.sleep(2.5)  # a few leads at 0.8 s (fewer on a loaded machine)
    paused = pause(page, button["❚"], 0)  # the slider shows the lead the maps show; it stays
    assert paused < 10, "Pause did not stop the animation"
    press(page, button["▶"])  # on from the lead shown, to the last
    wait_leads(page, "lead === 10")
    leads = page.evaluate("() => window.leads")
    assert leads == list(range(1, 11)), f"paused at {paused}: {leads}"  # each lead once
    page.wait_for_function("() => window.stops >= 2", timeout=30_000, polling=200)
    press(page, button["▶"])  # at the last lead, Play starts over
    time.sleep(1.0)
    pause(page, button["❚"], 2)
    assert page.evaluate("() => window.leads")[10] == 1
    slide_to(page, 4)  # the slider jumps the maps to a lead
    wait_leads(page, "lead === 4")
    slide_to(page, 8, drag=True)
    wait_leads(page, "lead === 8")
    time.sleep(1.0)
    assert (maps_lead(page), slider_lead(page)) == (8, 8)
    assert page.evaluate("() => window.runs") == []  # the server never ran the page again
    page.set_viewport_size(VIEWPORT)
    # plotly.js rejects an interrupted Play's promise with no reason and its buttons leave it
    # unhandled: one bare 'undefined' page error per Pause that stopped a Play, nothing else.
    interrupted = [e for e in page.console_errors if e == "page error: undefined"]
    assert len(interrupted) <= 2, page.console_errors
    page.console_errors[:] = [e for e in page.console_errors if e not in interrupted]
    check_clean(page, "explorer_play")


def test_explorer_downloads_the_forecast_shown(page, tmp_path):
    go(page, "Forecast explorer")
    with page.expect_download() as info:
        page.locator(".st-key-explorer_forecast_nc button").click()
    path = tmp_path / info.value.suggested_filename
    info.value.save_as(path)
    ds = xr.open_dataset(path, engine="h5netcdf")
    assert {"mean", "std", "truth"} <= set(ds.data_vars)
    assert list(ds["model"].values) == ["ensemble", "gp", "gp-iv"]
    assert ds.sizes["lead"] == 10
    with page.expect_download() as info:
        page.locator(".st-key-explorer_maps_html button").first.click()
    assert info.value.suggested_filename.endswith(".html")
    with page.expect_download(timeout=60_000) as info:  # drawn by kaleido on the click
        page.locator(".st-key-explorer_maps_png button").first.click()
    assert info.value.suggested_filename.endswith(".png")
    png = tmp_path / info.value.suggested_filename
    info.value.save_as(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    check_clean(page, "explorer_downloads")


# Confidence bounds.

def test_bounds_explain_cwc_and_recompute_with_progress(page):
    go(page, "Confidence bounds")
    wait_idle(page)
    text = text_of(page)
    assert "coverage width-based criterion" in text and "NMPIW" in text
    cwc = figure(page, "bounds_cwc")
    assert cwc["layout"]["yaxis"]["type"] == "log"
    page.get_by_text("Recompute on test videos").click()
    models = page.locator(".st-key-bounds_models")
    models.wait_for()
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    page.locator(".st-key-bounds_recompute button").click()
    try:
        page.wait_for_function(
            "() => /inits \\((about .* left in all|estimating the time left)\\)/"
            ".test(document.body.innerText) || document.body.innerText.includes('Recomputed on')",
            timeout=240_000)
    except PlaywrightTimeout:
        page.screenshot(path=str(SHOTS / "bounds_recompute_timeout.png"))
        pytest.fail(f"no recompute progress in 240 s; the page shows: {text_of(page)[:2000]}")
    wait_idle(page)
    assert "Recomputed on" in text_of(page)
    assert page.locator(".st-key-bounds_table_csv button").count() == 1
    check_clean(page, "bounds_recompute")


# Glider mission.

def glider_map(page) -> dict:
    return figure(page, "glider_map")


def test_glider_map_colours_land_and_inputs_refused(page, app_data):
    _, ocean = app_data
    go(page, "Glider mission")
    choose(page, "glider_model", "persistence")
    choose(page, "glider_planner", "greedy")
    spec = glider_map(page)
    colours = {t["name"]: t["colour"] for t in spec["data"]}
    assert len({colours[n] for n in ("band region", "path")}) == 2
    assert any(t["name"] == "start" for t in spec["data"])
    x_ticks = ticks(page, "glider_map")
    assert x_ticks and all(t.endswith("°W") for t in x_ticks), x_ticks
    # A start on land: an error naming it, the map and the sidebar's data line stay up.
    page.locator(".st-key-glider_start_mode").get_by_text("chosen").click()
    wait_idle(page)
    if ocean is not None:
        land = np.argwhere(~ocean["mask"].values[0])
        y, x = (int(v) for v in land[len(land) // 2])
        set_field(page, "start y", str(y))
        set_field(page, "start x", str(x))
        assert any("is land" in e for e in errors_shown(page)), errors_shown(page)
        assert chart(page, "glider_map").count() == 1
        assert "Data:" in page.locator('[data-testid="stSidebar"]').inner_text()
    set_field(page, "start x", "99")
    assert any("start x = 99" in e and "0.." in e for e in errors_shown(page))
    assert page.get_by_label("start x", exact=True).input_value() == "99"
    set_field(page, "start x", "20")
    set_field(page, "start y", "20")
    assert not any("start" in e for e in errors_shown(page)), errors_shown(page)
    # Bands the video never reaches, or empty, are refused with the video's range.
    set_field(page, "Tmax (°C)", "31.00")
    set_field(page, "Tmin (°C)", "30.00")
    assert any("never reached" in e and "run from" in e for e in errors_shown(page))
    set_field(page, "Tmin (°C)", "31.00")
    assert any("must be below Tmax" in e for e in errors_shown(page))
    assert chart(page, "glider_map").count() == 1
    check_clean(page, "glider_inputs")


def test_glider_runs_against_perfect_knowledge_and_compares(page, app_data):
    _, ocean = app_data
    go(page, "Glider mission")
    choose(page, "glider_model", "persistence")
    choose(page, "glider_planner", "greedy")
    if ocean is not None:  # a band holding every temperature: each new cell scores
        set_field(page, "Tmax (°C)", f"{float(np.nanmax(ocean['sst'].values)) + 1:.2f}")
        set_field(page, "Tmin (°C)", f"{float(np.nanmin(ocean['sst'].values)) - 1:.2f}")
    for _ in range(3):
        click(page, "glider_step")
        wait_idle(page)
    assert metric_value(page, "Step").startswith("3 /")
    share = metric_value(page, "Score / perfect knowledge")
    assert re.fullmatch(r"\d+%", share), share
    cut = page.locator('[data-testid="stMetricValue"]').evaluate_all(
        "values => values.filter(v => v.scrollWidth > v.clientWidth + 1).map(v => v.innerText)")
    assert not cut, f"metric values cut off: {cut}"
    spec = glider_map(page)
    names = [t["name"] for t in spec["data"]]
    assert "perfect knowledge" in names and "planned" in names
    colours = {t["name"]: t["colour"] for t in spec["data"] if t["colour"]}
    assert len({colours[n] for n in ("path", "planned", "band region",
                                     "perfect knowledge")}) == 4
    title = spec["layout"]["title"]["text"]
    assert "step 3 of" in title and f"frame {10 + 3} " in title  # frames agree with the step
    with page.expect_download() as info:
        page.locator(".st-key-glider_record_nc button").click()
    assert info.value.suggested_filename.endswith(".nc")
    # Run to the end, then compare against the one yardstick.
    click(page, "glider_start")
    page.wait_for_function("() => document.body.innerText.includes('Planners and models')",
                           timeout=120_000)
    wait_idle(page)
    page.locator(".st-key-glider_compare button").click()
    page.wait_for_function("() => document.querySelector('.st-key-glider_compare_chart')",
                           timeout=120_000)
    wait_idle(page)
    bars = figure(page, "glider_compare_chart")
    assert "exact planner" in bars["layout"]["annotations"][0]["text"]
    assert "one yardstick" in text_of(page)
    check_clean(page, "glider_compare")
