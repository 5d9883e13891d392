"""End to end: ``streamlit run app.py`` driven by Playwright in Debian's chromium.

Opens every page, waits for the app to be idle, plays the forecast animation, runs the glider
a few steps and fails on any exception shown on a page or error in the browser console.
Screenshots go to ``test-output/screenshots/``. With ``OCEANLAB_SAVE_SCREENSHOTS=1`` the app
runs on the shipped bundle and the full synthetic ocean (slower) and the screenshots are
also copied to ``assets/screenshots/`` for the README (``KEPT``). Never runs ``playwright
install``. The other browser tests import the server, the browser and the helpers from here.
Without chromium or playwright the tests skip, except under CI (``$CI`` set): there they fail.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from test_app import SMALL_DATA_ENV, make_tiny_bundle

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
SHOTS = ROOT / "test-output" / "screenshots"
README_SHOTS = ROOT / "assets" / "screenshots"
FOR_README = os.environ.get("OCEANLAB_SAVE_SCREENSHOTS") == "1"
KEPT = README_SHOTS if FOR_README else None  # where this tour's screenshots are copied
IDLE_TIMEOUT_S = 300 if FOR_README else 90
VIEWPORT = {"width": 1400, "height": 1000}


def missing_browser() -> str | None:
    """Why these tests cannot run here (chromium or playwright is missing), or None."""
    if not CHROMIUM.exists():
        return (f"browser tests need Debian's chromium at {CHROMIUM} (apt-get install "
                "chromium); it is missing")
    if importlib.util.find_spec("playwright") is None:
        return "browser tests need playwright (pip install -r requirements.txt); it is missing"
    return None


MISSING = missing_browser()
if MISSING and not os.environ.get("CI"):
    pytest.skip(MISSING, allow_module_level=True)


@pytest.fixture(scope="module", autouse=True)
def _browser_present():
    """Under CI (``$CI`` set) a missing browser fails these tests instead of skipping them."""
    if MISSING:
        pytest.fail(f"$CI is set, so the browser tests may not skip: {MISSING}", pytrace=False)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_healthy(url: str, server: subprocess.Popen, log: Path, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if server.poll() is not None:
            raise RuntimeError(f"streamlit exited with {server.returncode}:\n{log.read_text()}")
        try:
            with urllib.request.urlopen(f"{url}/_stcore/health", timeout=2) as reply:
                if reply.status == 200:
                    return
        except OSError:
            time.sleep(0.3)
    raise TimeoutError(f"streamlit was not healthy after {timeout} s:\n{log.read_text()}")


@pytest.fixture(scope="module")
def app_data(tmp_path_factory):
    """(env for the server, the reduced ocean or None for the full default)."""
    from oceanlab.paths import DEFAULT_BUNDLE

    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    if FOR_README:
        if not (DEFAULT_BUNDLE / "manifest.json").is_file():
            pytest.fail(f"OCEANLAB_SAVE_SCREENSHOTS=1 needs the shipped bundle at {DEFAULT_BUNDLE}")
        env.pop("OCEANLAB_BUNDLE", None)
        for name in SMALL_DATA_ENV:
            env.pop(name, None)
        return env, None
    from oceanlab.data.synthetic import generate

    ocean = generate(regions=int(SMALL_DATA_ENV["OCEANLAB_SYNTH_REGIONS"]),
                     n_frames=int(SMALL_DATA_ENV["OCEANLAB_SYNTH_FRAMES"]))
    folder = tmp_path_factory.mktemp("browser")
    env.update(SMALL_DATA_ENV, OCEANLAB_BUNDLE=str(make_tiny_bundle(folder / "bundle", ocean)),
               OCEANLAB_CACHE=str(folder / "cache"))
    return env, ocean


@pytest.fixture(scope="module")
def server(app_data, tmp_path_factory):
    env, _ = app_data
    port = free_port()
    log = tmp_path_factory.mktemp("server") / "streamlit.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "streamlit", "run", "app.py", "--server.headless", "true",
             "--server.port", str(port), "--server.address", "127.0.0.1",
             "--browser.gatherUsageStats", "false"],
            cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_healthy(url, proc, log)
        yield url
    finally:
        stop_server(proc)


def stop_server(proc: subprocess.Popen) -> None:
    """End a ``streamlit run`` process: terminate, then kill after 15 s."""
    proc.terminate()
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


@pytest.fixture(scope="module")
def page(server):
    from playwright import sync_api

    console: list[str] = []
    with sync_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            context = browser.new_context(viewport=VIEWPORT)
            tab = context.new_page()
            tab.on("console", lambda msg: console.append(msg.text) if msg.type == "error"
                   else None)
            tab.on("pageerror", lambda err: console.append(f"page error: {err}"))
            tab.console_errors = console
            tab.goto(server)
            yield tab
        finally:
            browser.close()


# One read of the page: the script state and the status widget, which may vanish between two
# separate locator calls.
IDLE_SCRIPT = """() => {
    const app = document.querySelector('[data-testid="stApp"]');
    const status = document.querySelector('[data-testid="stStatusWidget"]');
    return !!app && app.getAttribute('data-test-script-state') === 'notRunning'
        && !(status && status.innerText.includes('Running'));
}"""


def wait_idle(page, timeout_s: float = IDLE_TIMEOUT_S, quiet_s: float = 1.0) -> None:
    """Wait until the script has run and stayed not running (no 'Running...' status) for
    ``quiet_s`` seconds."""
    app = page.locator('[data-testid="stApp"]')
    app.wait_for(timeout=timeout_s * 1000)
    deadline = time.monotonic() + timeout_s
    quiet_since = None
    while time.monotonic() < deadline:
        idle = page.evaluate(IDLE_SCRIPT)
        if not idle:
            quiet_since = None
        elif quiet_since is None:
            quiet_since = time.monotonic()
        elif time.monotonic() - quiet_since >= quiet_s:
            return
        time.sleep(0.1)
    raise TimeoutError(f"the app was still running after {timeout_s} s")


def check_clean(page, name: str, copy_to: Path | None = None, shots: Path = SHOTS) -> None:
    """No exception box on the page and no error in the console; then a screenshot of the
    whole page, ``shots/NAME.png``, also copied into the folder ``copy_to`` when one is given
    (the README's screenshots)."""
    exceptions = page.locator('[data-testid="stException"]')
    shots.mkdir(parents=True, exist_ok=True)
    shot = shots / f"{name}.png"
    height = page.evaluate("() => document.querySelector('[data-testid=\"stMain\"]')"
                           ".scrollHeight")
    page.set_viewport_size({"width": VIEWPORT["width"], "height": min(max(height, 800), 4000)})
    page.screenshot(path=str(shot))
    page.set_viewport_size(VIEWPORT)
    if copy_to is not None:
        copy_to.mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, copy_to / shot.name)
    assert exceptions.count() == 0, exceptions.first.inner_text()
    assert not page.console_errors, page.console_errors


def open_page(page, title: str) -> None:
    page.get_by_role("link", name=title).first.click()
    page.wait_for_function("t => document.body.innerText.includes(t)", arg=title)
    wait_idle(page)


def metric_value(page, label: str) -> str:
    box = page.locator('[data-testid="stMetric"]').filter(has_text=label).first
    return box.locator('[data-testid="stMetricValue"]').inner_text().strip()


def click(page, key: str) -> None:
    """Click the button with Streamlit ``key``."""
    page.locator(f".st-key-{key} button").click()


def choose(page, key: str, option: str) -> None:
    """Pick ``option`` in the selectbox with Streamlit ``key``."""
    page.locator(f".st-key-{key} [role='combobox']").click()
    page.get_by_role("option", name=option, exact=True).click()
    wait_idle(page)


def set_number(page, label: str, value: float) -> None:
    field = page.get_by_label(label, exact=True)
    field.fill(f"{value:.2f}")
    field.press("Enter")
    wait_idle(page)


def test_home_page(page, app_data):
    wait_idle(page)
    assert page.get_by_text("Bundle:").count() >= 1
    if app_data[1] is not None:  # the tiny bundle has test results (the shipped one may not)
        assert page.get_by_text("Recorded test metrics").count() == 1
    check_clean(page, "home", KEPT)


def play_to_last_lead(page, leads: int) -> None:
    """Press Play on the forecast explorer's maps and wait until plotly, which plays the
    leads in the browser, has drawn the last lead, ``leads`` (its title says 'lead N')."""
    maps = page.locator(".st-key-explorer_maps .js-plotly-plot").first
    maps.wait_for()
    page.set_viewport_size({"width": VIEWPORT["width"], "height": 2400})  # the whole figure
    maps.scroll_into_view_if_needed()
    time.sleep(1.0)
    play = maps.locator(".updatemenu-button").filter(has_text="Play").first.bounding_box()
    page.mouse.click(play["x"] + play["width"] / 2, play["y"] + play["height"] / 2)
    page.wait_for_function(  # plotly plays the leads in the browser: the title follows
        "n => (document.querySelector('.st-key-explorer_maps .js-plotly-plot .gtitle')"
        ".textContent + ' ').includes(` lead ${n} `)", arg=leads,
        timeout=IDLE_TIMEOUT_S * 1000, polling=200)
    page.set_viewport_size(VIEWPORT)
    wait_idle(page)


def test_forecast_explorer_plays(page):
    open_page(page, "Forecast explorer")
    play_to_last_lead(page, 10)
    check_clean(page, "forecast_explorer", KEPT)


def test_confidence_bounds(page):
    open_page(page, "Confidence bounds")
    if page.get_by_text("no stored test results").count() == 0:  # the shipped bundle may lack them
        assert page.locator(".js-plotly-plot").count() >= 4
    check_clean(page, "confidence_bounds", KEPT)


def step_and_run_glider(page, model: str | None = None,
                        band: tuple[float, float] | None = None) -> int:
    """On the glider page: pick ``model`` and the band ``(tmin, tmax)`` when given, take two
    steps one click at a time, run live to step 6 or later, pause and check that the mission
    stays paused; the steps taken."""
    if model is not None:
        choose(page, "glider_model", model)
    if band is not None:  # Tmax first: a band wider than the old one is valid at each change
        set_number(page, "Tmax (°C)", band[1])
        set_number(page, "Tmin (°C)", band[0])
    assert metric_value(page, "Step").startswith("0 /")
    for step in (1, 2):  # each click is one step, once the page has drawn the one before
        click(page, "glider_step")
        page.wait_for_function(
            "n => [...document.querySelectorAll('[data-testid=\"stMetric\"]')].some(m => "
            "m.innerText.includes('Step') && m.innerText.includes(n + ' /'))", arg=step,
            timeout=IDLE_TIMEOUT_S * 1000)
        wait_idle(page)
    assert metric_value(page, "Step").startswith("2 /")
    click(page, "glider_start")
    page.wait_for_function(
        "() => [...document.querySelectorAll('[data-testid=\"stMetric\"]')].some(m => "
        "m.innerText.includes('Step') && /\\b([6-9]|\\d\\d+) \\//.test(m.innerText))",
        timeout=IDLE_TIMEOUT_S * 1000)
    click(page, "glider_pause")
    wait_idle(page)
    steps = int(re.match(r"(\d+)", metric_value(page, "Step")).group(1))
    assert steps >= 6
    time.sleep(1.0)  # paused: no more ticks
    assert int(re.match(r"(\d+)", metric_value(page, "Step")).group(1)) == steps
    return steps


def test_glider_runs_live(page, app_data):
    _, ocean = app_data
    open_page(page, "Glider mission")
    # the cheapest model (its forecast of every init takes no time) and a band holding every
    # temperature (each new cell scores) on the small data
    step_and_run_glider(
        page, model=None if FOR_README else "persistence",
        band=None if ocean is None else (float(np.nanmin(ocean["sst"].values)) - 1,
                                         float(np.nanmax(ocean["sst"].values)) + 1))
    if ocean is not None:
        assert int(metric_value(page, "Score")) > 0
    benchmark = page.get_by_text("This bundle's glider benchmark")  # below the live mission
    assert benchmark.count() == 1
    if FOR_README:  # the shipped bundle has the paper's protocol stored
        assert page.get_by_text("40 test videos × 5 missions").count() == 1
    check_clean(page, "glider_mission", KEPT)
