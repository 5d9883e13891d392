"""App speed in a real browser (Playwright + Debian's chromium), printed as JSON.

    OCEANLAB_CACHE=/tmp/oceanlab-cache .venv/bin/python benchmarks/bench_app.py [--out [FILE]]

Measures, on the shipped bundle (or ``$OCEANLAB_BUNDLE``) and its own data (the full
synthetic ocean):

- ``home_idle_s``: from launching ``streamlit run app.py`` to the home page idle, then
  ``home_warm_s``: the home page of a new browser session on the warm server (target < 5);
- ``explorer_first_s`` / ``explorer_init_change_s``: the forecast explorer's first figure,
  then the figure after moving the init one frame (new forecasts; target < 2), and
  ``explorer_same_init_s``: moving it back (cached forecasts), the floor of a change;
  ``background_fill_s``: until the background thread has forecast every init of the video
  for the three default models, then ``explorer_init_change_filled_s``: a change after that;
- ``glider_first_step_s``: the first step of a mission (it forecasts the first chunk of
  inits), then ``glider_steps_per_s``: steps per second while it runs live, watched for 10 s
  or up to the mission's last step, from the first step change seen to the last (target
  >= 2; the forecast of later inits is computed as the mission reaches them, unless cached
  on disk from an earlier complete run), beside ``glider_step_compute_s``: one step's
  planning outside the app (plan + perfect knowledge) and ``forecast_per_init_s``: the
  default model's forecast cost per init, the two costs a live step can wait for;
- ``glider_steps_per_s_3_users``: steps per second of each of three browser sessions flying
  a mission at once (each readied, then all started together), each on its own test video
  (target >= 1 each), their forecasts computed beforehand (``three_users_prefill_s``, not
  timed) so that the users share only the server.

The synthetic set is generated into the cache first if missing (reported, not timed); the
app's whole-video forecast caches (``app-forecasts``) are cleared first, so every number but
the three users' is of a first visit.
"""

from __future__ import annotations

import argparse
import json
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

from oceanlab.reporting.stored import add_out_argument, write_benchmark

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
LIVE_SECONDS = 10.0
USERS = 3
VIEWPORT = {"width": 1400, "height": 1000}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_idle(page, timeout_s: float = 600, quiet_s: float = 0.5) -> None:
    """Until the script has stayed not running for ``quiet_s`` (as in tests/test_browser.py)."""
    app = page.locator('[data-testid="stApp"]')
    app.wait_for(timeout=timeout_s * 1000)
    deadline, quiet_since = time.monotonic() + timeout_s, None
    while time.monotonic() < deadline:
        if app.get_attribute("data-test-script-state") != "notRunning":
            quiet_since = None
        elif quiet_since is None:
            quiet_since = time.monotonic()
        elif time.monotonic() - quiet_since >= quiet_s:
            return
        time.sleep(0.05)
    raise TimeoutError(f"the app was still running after {timeout_s} s")


def idle_time(page, since: float, quiet_s: float = 0.5) -> float:
    """Seconds from ``since`` to the app going idle (the quiet wait not counted)."""
    wait_idle(page, quiet_s=quiet_s)
    return time.monotonic() - since - quiet_s


def steps_shown(page) -> tuple[int, int]:
    """The mission's (step, total steps) as its Step metric shows them ('12 / 40')."""
    box = page.locator('[data-testid="stMetric"]').filter(has_text="Step").first
    text = box.locator('[data-testid="stMetricValue"]').inner_text()
    step, total = re.match(r"(\d+)\s*/\s*(\d+)", text).groups()
    return int(step), int(total)


def own_data():
    """The bundle's own data spec, as the app reads it."""
    from oceanlab.appcore import data_source, model_bundle
    from oceanlab.registry import read_manifest

    return data_source.bundle_data(read_manifest(model_bundle.bundle_path()))


def own_test_videos():
    """The test videos of the bundle's own data, as the app cuts them."""
    from oceanlab.appcore import data_source

    spec = own_data()
    return data_source.test_videos(data_source.load_ocean(spec), spec)


def prefill_forecasts(videos: list[int]) -> float:
    """Seconds to compute the default model's whole-video forecasts of ``videos`` into the
    app's disk cache (where the server finds them)."""
    from oceanlab.appcore import forecast_cache, model_bundle

    started = time.perf_counter()
    loaded = model_bundle.load_models(model_bundle.bundle_path())
    model = "ensemble" if "ensemble" in loaded.forecasters else next(iter(loaded.forecasters))
    test, leads = own_test_videos(), own_data().leads
    for i in videos:
        cache_file = forecast_cache.forecast_cache_file(loaded.manifest, model, test[i], leads)
        forecast_cache.VideoForecast(loaded.forecasters[model], test[i], leads=leads,
                                     cache_file=cache_file).ensure_all()
    return time.perf_counter() - started


def steps_per_s(pages: list) -> list[float | None]:
    """Steps per second of each page's live mission, all watched at once for ``LIVE_SECONDS``
    (or until every mission has ended: a HadISST mission is 12 steps): the steps between the
    first and the last step change seen, over the time between them (counting whole steps
    over the window instead would drop the step in progress at its end, up to one step in
    ten); None for a mission with fewer than two changes in the window."""
    seen = [[] for _ in pages]  # per page: (time, step) at each change of its step
    shown = [steps_shown(p)[0] for p in pages]
    ended = [False] * len(pages)
    t0 = time.monotonic()
    while time.monotonic() - t0 < LIVE_SECONDS and not all(ended):
        for i, page in enumerate(pages):
            if not ended[i]:
                step, total = steps_shown(page)
                if step != shown[i]:
                    shown[i] = step
                    seen[i].append((time.monotonic(), step))
                ended[i] = step == total
        time.sleep(0.05)
    return [None if len(changes) < 2 else
            round((changes[-1][1] - changes[0][1]) / (changes[-1][0] - changes[0][0]), 2)
            for changes in seen]


def ready_mission(page, video: int) -> None:
    """On the glider page: pick test video ``video`` and take the mission's first step."""
    page.get_by_role("link", name="Glider mission").first.click()
    page.locator(".st-key-glider_step button").wait_for(timeout=600_000)
    wait_idle(page)
    page.locator(".st-key-glider_video [role='combobox']").click()
    page.get_by_role("option").nth(video).click()
    wait_idle(page)
    page.locator(".st-key-glider_step button").click()
    page.wait_for_function(
        "() => [...document.querySelectorAll('[data-testid=\"stMetric\"]')]"
        ".some(m => m.innerText.includes('1 /'))", timeout=600_000)
    wait_idle(page)


def offline_costs(n_steps: int = 20) -> dict:
    """Outside the app: mean seconds of one GliderSession step (the default planner on the
    truth as forecast, planning costs the same, plus perfect knowledge) and of the default
    model's forecast per init (one chunk of a mission forecast)."""
    from oceanlab.appcore import forecast_cache, glider, model_bundle
    from oceanlab.constants import FIRST_INIT
    from oceanlab.planning import perfect_forecast

    video = own_test_videos()[0]
    first, end = glider.mission_span(video, 10)
    session = glider.GliderSession(glider.GliderConfig(video=0, model="truth"), video,
                                    perfect_forecast(video, np.arange(first, end), 10))
    session.step()  # compiles numba code
    started = time.perf_counter()
    for _ in range(n_steps - 1):
        session.step()
    step_s = (time.perf_counter() - started) / (n_steps - 1)
    forecasters = model_bundle.load_models(model_bundle.bundle_path()).forecasters
    model = "ensemble" if "ensemble" in forecasters else next(iter(forecasters))
    started = time.perf_counter()
    lazy = forecast_cache.VideoForecast(forecasters[model], video)
    lazy.ensure(FIRST_INIT)  # one chunk
    per_init = (time.perf_counter() - started) / lazy.n_computed
    return {"glider_step_compute_s": round(step_s, 4), "forecast_model": model,
            "forecast_per_init_s": round(per_init, 3)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_out_argument(parser, "app")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(2)
    from playwright.sync_api import sync_playwright

    from oceanlab.appcore import data_source, forecast_cache, model_bundle
    from oceanlab.data import synthetic

    bundle = model_bundle.bundle_path()
    if not (bundle / "manifest.json").is_file():
        print(json.dumps({"error": f"no bundle at {bundle}"}))
        return 2
    for name in (data_source.ENV_SYNTH_REGIONS, data_source.ENV_SYNTH_FRAMES):
        os.environ.pop(name, None)  # this process reads the bundle's own data, as the server
    env = dict(os.environ)
    seed = own_data().seed
    generated = not synthetic.cache_path(seed).exists()
    shutil.rmtree(forecast_cache.cache_folder(), ignore_errors=True)
    synthetic.load_synthetic(seed)
    env.update(OMP_NUM_THREADS="2")
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    result = {"bundle": str(bundle), "synthetic_generated_first": generated}
    (ROOT / "test-output").mkdir(exist_ok=True)
    log = open(ROOT / "test-output" / "bench_app_server.log", "w")
    with sync_playwright() as pw:  # the browser starts first: its start-up is not the app's
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport=VIEWPORT)
        launched = time.monotonic()
        server = subprocess.Popen(
            [sys.executable, "-m", "streamlit", "run", "app.py", "--server.headless", "true",
             "--server.port", str(port), "--server.address", "127.0.0.1"],
            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
        try:
            while True:
                try:
                    with urllib.request.urlopen(f"{url}/_stcore/health", timeout=2):
                        break
                except OSError:
                    if server.poll() is not None or time.monotonic() - launched > 120:
                        raise RuntimeError("streamlit did not start") from None
                    time.sleep(0.1)
            result["server_healthy_s"] = round(time.monotonic() - launched, 2)
            page.goto(url)
            page.get_by_text("Recorded test metrics").or_(
                page.get_by_text("no recorded test results")).first.wait_for(timeout=600_000)
            result["home_idle_s"] = round(idle_time(page, launched), 2)
            warm = browser.new_page(viewport=VIEWPORT)  # a second session, warm caches
            started = time.monotonic()
            warm.goto(url)
            warm.get_by_text("Recorded test metrics").or_(
                warm.get_by_text("no recorded test results")).first.wait_for(timeout=600_000)
            result["home_warm_s"] = round(idle_time(warm, started), 2)
            warm.close()

            started = time.monotonic()
            page.get_by_role("link", name="Forecast explorer").first.click()
            page.locator(".js-plotly-plot").first.wait_for(timeout=600_000)
            result["explorer_first_s"] = round(idle_time(page, started), 2)
            slider = page.locator(".st-key-explorer_init input[type='range']")
            init = int(slider.get_attribute("value"))
            for key, shown, name in (("ArrowRight", init + 1, "explorer_init_change_s"),
                                     ("ArrowLeft", init, "explorer_same_init_s")):
                started = time.monotonic()
                slider.press(key)
                page.wait_for_function(  # the figure's title names the init it shows
                    "n => (document.querySelector('.js-plotly-plot .gtitle') || {})"
                    ".textContent?.includes(`init frame ${n} `)", arg=shown, timeout=600_000)
                result[name] = round(idle_time(page, started), 2)
            # Once the background thread has forecast every init of the video (its disk
            # cache files appear), an init change needs no forecast at all.
            filled = time.monotonic()
            folder = forecast_cache.cache_folder()
            while len(list(folder.glob("*.npz"))) < 3 and time.monotonic() - filled < 900:
                time.sleep(1.0)
            result["background_fill_s"] = round(time.monotonic() - filled, 1)
            slider.press("ArrowRight")  # to init + 1 (seen already), then one timed change
            wait_idle(page)
            started = time.monotonic()
            slider.press("ArrowRight")
            page.wait_for_function(
                "n => (document.querySelector('.js-plotly-plot .gtitle') || {})"
                ".textContent?.includes(`init frame ${n} `)", arg=init + 2, timeout=600_000)
            result["explorer_init_change_filled_s"] = round(idle_time(page, started), 2)

            page.get_by_role("link", name="Glider mission").first.click()
            wait_idle(page)
            started = time.monotonic()
            page.locator(".st-key-glider_step button").click()
            page.wait_for_function(
                "() => [...document.querySelectorAll('[data-testid=\"stMetric\"]')]"
                ".some(m => m.innerText.includes('1 /'))", timeout=600_000)
            result["glider_first_step_s"] = round(idle_time(page, started), 2)
            page.locator(".st-key-glider_start button").click()
            time.sleep(1.0)  # let the ticks settle
            result["glider_steps_per_s"] = steps_per_s([page])[0]
            page.locator(".st-key-glider_pause button").click()
            wait_idle(page)
            page.close()

            # Three users at once, each flying a mission on its own video.
            result["three_users_prefill_s"] = round(prefill_forecasts(list(range(USERS))), 1)
            users = [browser.new_context(viewport=VIEWPORT).new_page() for _ in range(USERS)]
            for user in users:
                user.goto(url)
                wait_idle(user)
            for video, user in enumerate(users):
                ready_mission(user, video)
            for user in users:  # started together: a short mission would end before the rest
                user.locator(".st-key-glider_start button").click()
            time.sleep(1.0)
            result["glider_steps_per_s_3_users"] = steps_per_s(users)
        finally:
            browser.close()
            server.terminate()
            try:
                server.wait(timeout=15)
            except subprocess.TimeoutExpired:
                server.kill()
            log.close()
    result.update(offline_costs())
    result["targets"] = {"home_warm_s": "< 5", "explorer_init_change_s": "< 2",
                         "glider_steps_per_s": ">= 2", "glider_steps_per_s_3_users": ">= 1 each"}
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("app", result, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
