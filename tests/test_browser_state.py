"""The app's state and guards in a real browser: ``streamlit run app.py`` driven by Playwright
in Debian's chromium (as ``tests/test_browser.py``), on the tiny bundle, a second bundle in
``OCEANLAB_BUNDLES``, a data folder (``OCEANLAB_DATA_DIR``) and a 6 MB upload limit.

Each test opens its own browser context (its own Streamlit session) and fails on any
exception shown on a page, any page error and any console error of the app itself.
Never runs ``playwright install``.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_app import SMALL_DATA_ENV, coarse_netcdf, make_tiny_bundle, monthly_netcdf, sst_netcdf
from test_browser import (
    CHROMIUM,
    CHROMIUM_ARGS,
    MISSING,
    ROOT,
    SHOTS,
    VIEWPORT,
    choose,
    click,
    free_port,
    metric_value,
    stop_server,
    wait_healthy,
)
from test_browser import wait_idle as browser_wait_idle

pytestmark = pytest.mark.browser

IDLE_TIMEOUT_S = 120
UPLOAD_LIMIT_MB = 6  # above the 4 MB test files
# Console errors that are not the app's: Streamlit's own status checks, by URL.
STREAMLIT_STATUS_URLS = ("/_stcore/health", "/_stcore/host-config", "/_stcore/script-health")


@pytest.fixture(scope="module", autouse=True)
def _browser_present():
    if MISSING:
        pytest.fail(f"$CI is set, so the browser tests may not skip: {MISSING}", pytrace=False)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """(server URL, data folder, a file outside it, the cache folder, the reduced ocean)."""
    from oceanlab.data.synthetic import generate

    ocean = generate(regions=int(SMALL_DATA_ENV["OCEANLAB_SYNTH_REGIONS"]),
                     n_frames=int(SMALL_DATA_ENV["OCEANLAB_SYNTH_FRAMES"]))
    folder = tmp_path_factory.mktemp("state")
    bundle = make_tiny_bundle(folder / "bundle", ocean)
    (folder / "bundles").mkdir()
    shutil.copytree(bundle, folder / "bundles" / "second")
    data = folder / "data"
    data.mkdir()
    (data / "good.nc").write_bytes(sst_netcdf(ocean, 400))
    outside = folder / "secret.nc"
    outside.write_bytes(sst_netcdf(ocean, 60))
    (data / "escape.nc").symlink_to(outside)
    cache = folder / "cache"
    env = {**os.environ, **SMALL_DATA_ENV, "PYTHONUNBUFFERED": "1",
           "OCEANLAB_BUNDLE": str(bundle), "OCEANLAB_BUNDLES": str(folder / "bundles"),
           "OCEANLAB_DATA_DIR": str(data), "OCEANLAB_CACHE": str(cache),
           "STREAMLIT_SERVER_MAX_UPLOAD_SIZE": str(UPLOAD_LIMIT_MB)}
    port = free_port()
    log = folder / "streamlit.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "streamlit", "run", "app.py", "--server.headless", "true",
             "--server.port", str(port), "--server.address", "127.0.0.1",
             "--browser.gatherUsageStats", "false"],
            cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_healthy(url, proc, log)
        yield {"url": url, "data": data, "outside": outside, "cache": cache, "ocean": ocean,
               "folder": folder}
    finally:
        stop_server(proc)


@pytest.fixture(scope="module")
def browser():
    from playwright import sync_api

    with sync_api.sync_playwright() as pw:
        chromium = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield chromium
        finally:
            chromium.close()


def new_user(browser, url: str):
    """A page in a fresh browser context (a new Streamlit session), recording its errors."""
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    errors: list[str] = []

    def on_console(msg):
        where = (msg.location or {}).get("url", "")
        if msg.type == "error" and not any(u in where or u in msg.text
                                           for u in STREAMLIT_STATUS_URLS):
            errors.append(f"console: {msg.text} ({where})")

    page.on("console", on_console)
    page.on("pageerror", lambda err: errors.append(f"page error: {err}"))
    page.app_errors = errors
    page.goto(url)
    wait_idle(page)
    return page


def wait_idle(page, timeout_s: float = IDLE_TIMEOUT_S) -> None:
    """test_browser's wait for the script to stay idle, with this module's longer timeout."""
    browser_wait_idle(page, timeout_s)


def check_clean(page, name: str) -> None:
    """No exception box, page error or app console error; then a screenshot."""
    SHOTS.mkdir(parents=True, exist_ok=True)
    height = page.evaluate("() => document.querySelector('[data-testid=\"stMain\"]')"
                           ".scrollHeight")
    page.set_viewport_size({"width": VIEWPORT["width"], "height": min(max(height, 800), 4000)})
    page.screenshot(path=str(SHOTS / f"{name}.png"))
    page.set_viewport_size(VIEWPORT)
    exceptions = page.locator('[data-testid="stException"]')
    assert exceptions.count() == 0, exceptions.first.inner_text()
    assert not page.app_errors, page.app_errors


def open_page(page, title: str) -> None:
    page.get_by_role("link", name=title).first.click()
    page.wait_for_function("t => document.querySelector('h1')?.innerText.includes(t)",
                           arg=title if title != "Home" else "oceanlab")
    wait_idle(page)


def pick_mode(page, mode: str) -> None:
    page.locator(".st-key-source_mode").get_by_text(mode, exact=True).click()
    wait_idle(page)


def checked_mode(page) -> str:
    return page.locator(".st-key-source_mode label:has(input:checked)").inner_text().strip()


def upload(page, name: str, data: bytes, tmp_path: Path, expect: str | None = None) -> None:
    """Upload ``data`` as ``name``; wait until the main page shows ``expect`` (default: a
    message box naming the file)."""
    path = tmp_path / name
    path.write_bytes(data)
    page.locator(".st-key-data_upload input[type='file']").set_input_files(str(path))
    wait_for_text(page, expect or name, boxes=expect is None)
    wait_idle(page)


def wait_for_text(page, text: str, boxes: bool = False, timeout_s: float = IDLE_TIMEOUT_S
                  ) -> None:
    """Until the main page (or with ``boxes`` one of its message boxes) shows ``text``."""
    where = "[data-testid=stMain] [data-testid=stAlert]" if boxes else "[data-testid=stMain]"
    page.wait_for_function(
        "([sel, t]) => [...document.querySelectorAll(sel)].some(e => e.innerText.includes(t))",
        arg=[where, text], timeout=timeout_s * 1000)


def body(page) -> str:
    return page.locator('[data-testid="stMain"]').inner_text()


def alerts(page, kind: str) -> list[str]:
    """Texts of the st.error / st.warning / st.success / st.info boxes on the main page."""
    return [a.inner_text() for a in page.locator(
        f'[data-testid="stMain"] [data-testid="stAlertContent{kind}"]').all()]


def selected(page, key: str) -> str:
    """The shown value of the selectbox with Streamlit ``key``."""
    return page.locator(f".st-key-{key} [role='combobox']").input_value().strip()


def test_an_upload_and_every_choice_survive_navigation(browser, setup, tmp_path):
    page = new_user(browser, setup["url"])
    pick_mode(page, "Upload a NetCDF file")
    upload(page, "valid_sst.nc", sst_netcdf(setup["ocean"], 400), tmp_path)
    assert any("valid_sst.nc" in s and "1 region of" in s for s in alerts(page, "Success")), \
        alerts(page, "Error")
    notice = " ".join(alerts(page, "Warning"))
    assert "Not the bundle's own data" in notice and "valid_sst.nc" in notice
    assert "synthetic ocean" in notice  # names the bundle's own data too
    open_page(page, "Forecast explorer")
    label = selected(page, "explorer_video")
    assert "valid_sst-r0-c0" in label and not re.search(r"[0-9a-f]{16}", label), label
    choose(page, "explorer_video", second_option(page, "explorer_video"))
    chosen = selected(page, "explorer_video")
    assert chosen.startswith("1:")
    open_page(page, "Glider mission")
    choose(page, "glider_planner", "greedy")
    open_page(page, "Confidence bounds")
    open_page(page, "Home")
    assert checked_mode(page) == "Upload a NetCDF file"
    assert "Your file valid_sst.nc" in body(page)
    assert any("valid_sst.nc" in s for s in alerts(page, "Success"))
    open_page(page, "Forecast explorer")
    assert selected(page, "explorer_video") == chosen
    open_page(page, "Glider mission")
    assert selected(page, "glider_planner") == "greedy"
    page.reload()  # a reload is a new session: the defaults again, and no error
    wait_idle(page)
    check_clean(page, "state_upload_kept")
    page.context.close()


def second_option(page, key: str) -> str:
    """The label of the second option of the selectbox with ``key`` (opens and closes it)."""
    page.locator(f".st-key-{key} [role='combobox']").click()
    text = page.get_by_role("option").nth(1).inner_text().strip()
    page.keyboard.press("Escape")
    return text


def test_bad_uploads_each_have_their_own_message(browser, setup, tmp_path):
    page = new_user(browser, setup["url"])
    pick_mode(page, "Upload a NetCDF file")
    upload(page, "empty.nc", b"", tmp_path)
    assert any("empty.nc is empty" in e for e in alerts(page, "Error")), alerts(page, "Error")
    upload(page, "bad.nc", b"this is a text file, not NetCDF\n" * 10, tmp_path)
    errors = alerts(page, "Error")
    assert any("bad.nc is not a NetCDF file" in e for e in errors), errors
    text = body(page)
    assert str(setup["cache"]) not in text and "uploads" not in text and "backend" not in text
    # Over the upload limit: refused in the browser, before the server sees it.
    upload(page, "big.nc", b"CDF\x01" + b"\0" * (UPLOAD_LIMIT_MB * 1024 * 1024 + 10), tmp_path,
           expect=f"{UPLOAD_LIMIT_MB:.1f}MB or smaller")
    # The pages go on with the last good source.
    assert any("synthetic ocean" in i for i in alerts(page, "Info"))
    check_clean(page, "state_bad_uploads")
    page.context.close()


def enter(page, key: str, text: str, expect: str) -> None:
    """Type ``text`` into the text input ``key``; wait for a message box showing ``expect``."""
    field = page.locator(f".st-key-{key} input")
    field.fill(text)
    field.press("Enter")
    wait_for_text(page, expect, boxes=True)
    wait_idle(page)


def test_server_files_stay_inside_the_data_folder(browser, setup):
    page = new_user(browser, setup["url"])
    pick_mode(page, "NetCDF file on this server")
    refusals = {}
    for text in ("../secret.nc", str(setup["outside"]), "escape.nc", "/etc/passwd",
                 str(setup["data"] / ".." / "secret.nc")):
        enter(page, "data_server_path", text, f"{text!r} is not inside")
        refusals[text] = alerts(page, "Error")
        assert len(refusals[text]) == 1 and "is not inside the data folder" in \
            refusals[text][0], (text, refusals[text])
        assert "exist" not in refusals[text][0] and "no file" not in refusals[text][0]
    enter(page, "data_server_path", "missing.nc", "no file 'missing.nc' in the data folder")
    enter(page, "data_server_path", "good.nc", "Using file good.nc")
    assert any("good.nc" in s for s in alerts(page, "Success")), alerts(page, "Error")
    assert str(setup["data"]) not in body(page)
    check_clean(page, "state_server_files")
    page.context.close()


def test_switching_bundles_keeps_the_page_choices(browser, setup):
    page = new_user(browser, setup["url"])
    open_page(page, "Forecast explorer")
    choose(page, "explorer_video", second_option(page, "explorer_video"))
    chosen = selected(page, "explorer_video")
    open_page(page, "Home")
    bundles = page.locator(".st-key-bundle_choice [role='combobox']")
    bundles.click()
    page.get_by_role("option").filter(has_text="second").click()
    wait_idle(page)
    assert "second" in selected(page, "bundle_choice")
    assert not alerts(page, "Warning")  # the same data as its own: no notice
    open_page(page, "Forecast explorer")
    assert selected(page, "explorer_video") == chosen
    assert "Bundle: second" in page.locator('[data-testid="stSidebar"]').inner_text()
    check_clean(page, "state_bundle_switch")
    page.context.close()


def test_three_users_at_once(browser, setup, tmp_path):
    """Three sessions at once, each on its own page and video; one flies a whole mission.
    No errors, no session sees another's choices, the mission completes."""
    ocean = setup["ocean"]
    explorer, glider, home = (new_user(browser, setup["url"]) for _ in range(3))
    open_page(explorer, "Forecast explorer")
    choose(explorer, "explorer_video", second_option(explorer, "explorer_video"))
    open_page(glider, "Glider mission")
    choose(glider, "glider_model", "persistence")
    choose(glider, "glider_planner", "greedy")
    pick_mode(home, "Upload a NetCDF file")
    upload(home, "third_user.nc", sst_netcdf(ocean, 400), tmp_path)
    click(glider, "glider_start")
    started = time.monotonic()
    # While the mission flies, the other two keep working.
    for _ in range(3):
        slider = explorer.locator(".st-key-explorer_init input[type='range']")
        slider.press("ArrowRight")
        wait_idle(explorer)
        open_page(home, "Confidence bounds")
        open_page(home, "Home")
    glider.wait_for_function(
        "() => document.body.innerText.includes('Mission done')", timeout=300_000)
    steps = metric_value(glider, "Step")
    assert re.match(r"(\d+) / \1$", steps), steps
    print(f"mission of {steps} steps in {time.monotonic() - started:.1f} s beside two users")
    assert selected(explorer, "explorer_video").startswith("1:")
    assert "synthetic ocean" in explorer.locator('[data-testid="stSidebar"]').inner_text()
    assert checked_mode(home) == "Upload a NetCDF file"
    assert "third_user.nc" in home.locator('[data-testid="stSidebar"]').inner_text()
    assert selected(glider, "glider_model") == "persistence"
    assert "third_user" not in glider.locator('[data-testid="stSidebar"]').inner_text()
    for name, page in (("explorer", explorer), ("glider", glider), ("home", home)):
        check_clean(page, f"state_three_users_{name}")
        page.context.close()


def fill(page, key: str, text: str) -> None:
    """Type ``text`` into the text or number input ``key`` and wait for the run it starts."""
    field = page.locator(f".st-key-{key} input")
    field.fill(text)
    field.press("Enter")
    wait_idle(page)


def test_the_data_source_survives_a_finished_mission(browser, setup, tmp_path):
    """Issue 27 item 1: after a whole glider mission, Home still shows the upload with its
    split and leads, and every page still reads it."""
    page = new_user(browser, setup["url"])
    pick_mode(page, "Upload a NetCDF file")
    upload(page, "mission_sst.nc", sst_netcdf(setup["ocean"], 400), tmp_path)
    fill(page, "data_split", "40:10")
    fill(page, "data_leads", "5")
    wait_for_text(page, "videos of 40 frames")
    open_page(page, "Glider mission")
    choose(page, "glider_model", "persistence")
    choose(page, "glider_planner", "greedy")
    click(page, "glider_start")
    page.wait_for_function("() => document.body.innerText.includes('Mission done')",
                           timeout=IDLE_TIMEOUT_S * 1000)
    wait_idle(page)
    open_page(page, "Home")
    assert checked_mode(page) == "Upload a NetCDF file"
    assert page.locator(".st-key-data_split input").input_value() == "40:10"
    assert page.locator(".st-key-data_leads input").input_value() == "5"
    assert "mission_sst.nc" in page.locator('[data-testid="stSidebar"]').inner_text()
    open_page(page, "Forecast explorer")
    assert "mission_sst" in selected(page, "explorer_video")
    check_clean(page, "state_source_after_mission")
    page.context.close()


def test_a_second_upload_is_read_afresh(browser, setup, tmp_path):
    """Issue 27 item 2: each new file's reading fields are found in it, in either order."""
    page = new_user(browser, setup["url"])
    pick_mode(page, "Upload a NetCDF file")
    for name, data, fields in (("kelvin.nc", monthly_netcdf(), ("analysed_sst", "K")),
                               ("celsius.nc", coarse_netcdf(), ("sst", "degC")),
                               ("kelvin_again.nc", monthly_netcdf(n_time=60),
                                ("analysed_sst", "K"))):
        upload(page, name, data, tmp_path, expect=f"Using file {name}")
        assert (selected(page, "data_var"), selected(page, "data_units")) == fields, name
        assert not alerts(page, "Error"), alerts(page, "Error")
    check_clean(page, "state_second_upload")
    page.context.close()


def test_a_monthly_upload_on_every_page(browser, setup, tmp_path):
    """Issue 27 items 3-5 in a browser: a 54-month upload gets a tile and leads that fit,
    monthly labels, no stored results of other data, a recompute on its own leads, a water
    cell and a mission that says why it is short."""
    page = new_user(browser, setup["url"])
    pick_mode(page, "Upload a NetCDF file")
    upload(page, "ostia_like.nc", monthly_netcdf(), tmp_path, expect="Using file ostia_like.nc")
    assert page.locator(".st-key-data_leads input").input_value() == "2"
    assert "2 leads (monthly)" in page.locator('[data-testid="stSidebar"]').inner_text()
    assert "Leads (months ahead)" in page.locator(".st-key-data_leads").inner_text()
    check_clean(page, "monthly_home")
    open_page(page, "Forecast explorer")
    page.locator(".st-key-explorer_cell .js-plotly-plot").first.wait_for()
    assert "lead (months)" in page.locator(".st-key-explorer_cell").inner_text()
    ticks = page.locator(".st-key-explorer_maps .js-plotly-plot").first.evaluate(
        "gd => [...gd.querySelectorAll('.xtick text, .ytick text')].map(t => t.textContent)")
    assert ticks and all(t.endswith(("°S", "°W")) for t in ticks), ticks  # south and west of 0
    assert not alerts(page, "Error"), alerts(page, "Error")
    check_clean(page, "monthly_explorer")
    open_page(page, "Confidence bounds")
    assert any("stored test results are for its own data" in i for i in alerts(page, "Info"))
    click(page, "bounds_recompute")
    wait_for_text(page, "Recomputed on", boxes=True)
    wait_idle(page)
    assert not alerts(page, "Error"), alerts(page, "Error")
    assert "lead (months)" in page.locator(".st-key-bounds_rmse").inner_text()
    check_clean(page, "monthly_bounds")
    open_page(page, "Glider mission")
    assert any("only 1 step" in i for i in alerts(page, "Info")), alerts(page, "Info")
    check_clean(page, "monthly_glider")
    page.context.close()
