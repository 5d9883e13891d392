"""App speed in a real browser (Playwright + Debian's chromium), printed as JSON.

    OCEANLAB_CACHE=/tmp/oceanlab-cache .venv/bin/python benchmarks/bench_app.py [--out [FILE]]

Measures, on the shipped bundle (or ``$OCEANLAB_BUNDLE``) and the full synthetic ocean:

- ``home_idle_s``: from launching ``streamlit run app.py`` to the home page idle (target < 10);
- ``explorer_first_s`` / ``explorer_init_change_s``: the forecast explorer's first figure,
  then the figure after moving the init one frame (new forecasts; target < 3), and
  ``explorer_same_init_s``: moving it back (cached forecasts), the floor of a change;
  ``background_fill_s``: until the background thread has forecast every init of the video
  for the three default models, then ``explorer_init_change_filled_s``: a change after that;
- ``glider_first_step_s``: the first step of a mission (it forecasts the first chunk of
  inits), then ``glider_steps_per_s``: steps per second while it runs live (target >= 2;
  the forecast of later inits is computed as the mission reaches them, unless cached on disk
  from an earlier complete run), beside ``glider_step_compute_s``: one step's planning outside
  the app (plan + perfect knowledge) and ``forecast_per_init_s``: the default model's
  forecast cost per init, the two costs a live step can wait for.

The synthetic set is generated into the cache first if missing (reported, not timed); the
app's whole-video forecast caches (``app-forecasts``) are cleared first, so every number is
of a first visit.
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


def steps_shown(page) -> int:
    box = page.locator('[data-testid="stMetric"]').filter(has_text="Step").first
    return int(re.match(r"\d+", box.locator('[data-testid="stMetricValue"]').inner_text()).group())


def offline_costs(n_steps: int = 20) -> dict:
    """Outside the app: mean seconds of one GliderSession step (the default planner on the
    truth as forecast, planning costs the same, plus perfect knowledge) and of the default
    model's forecast per init (one chunk of a mission forecast)."""
    from oceanlab.appcore import data_source, forecast_cache, glider, model_bundle
    from oceanlab.constants import FIRST_INIT
    from oceanlab.planning import perfect_forecast

    video = data_source.test_videos(data_source.load_ocean(data_source.DataSource()))[0]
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
    generated = not synthetic.cache_path().exists()
    shutil.rmtree(forecast_cache.cache_folder(), ignore_errors=True)
    synthetic.load_synthetic()
    env = {k: v for k, v in os.environ.items()
           if k not in (data_source.ENV_SYNTH_REGIONS, data_source.ENV_SYNTH_FRAMES)}
    env.update(OMP_NUM_THREADS="2")
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    result = {"bundle": str(bundle), "synthetic_generated_first": generated}
    (ROOT / "test-output").mkdir(exist_ok=True)
    log = open(ROOT / "test-output" / "bench_app_server.log", "w")
    with sync_playwright() as pw:  # the browser starts first: its start-up is not the app's
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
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
            started = time.monotonic()
            slider.press("ArrowRight")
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
            time.sleep(2.0)  # let the ticks settle
            first, t0 = steps_shown(page), time.monotonic()
            time.sleep(LIVE_SECONDS)
            last, t1 = steps_shown(page), time.monotonic()
            page.locator(".st-key-glider_pause button").click()
            result["glider_steps_per_s"] = round((last - first) / (t1 - t0), 2)
        finally:
            browser.close()
            server.terminate()
            try:
                server.wait(timeout=15)
            except subprocess.TimeoutExpired:
                server.kill()
            log.close()
    result.update(offline_costs())
    result["targets"] = {"home_idle_s": "< 10", "explorer_init_change_s": "< 3",
                         "glider_steps_per_s": ">= 2"}
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("app", result, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
