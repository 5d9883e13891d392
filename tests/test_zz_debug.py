import time
import pytest
from test_browser import _browser_present, app_data, page, server, wait_idle, open_page  # noqa
from test_browser_views import chart, click_cell, figure, go
pytestmark = pytest.mark.browser

def test_debug(page, app_data):
    _, ocean = app_data
    go(page, "Forecast explorer")
    lat, lon = ocean["lat"].values[0], ocean["lon"].values[0]
    y, x = 10, 12
    click_cell(page, "explorer_maps", float(lon[y, x]), float(lat[y, x]), "6")
    time.sleep(3)
    wait_idle(page)
    print(page.get_by_label("y (row)", exact=True).input_value())
    print(figure(page, "explorer_cell")["layout"]["title"])
    print(page.locator('[data-testid="stException"]').all_inner_texts())
    page.screenshot(path="/tmp/debug.png", full_page=True)
    print(page.console_errors)
