"""The glider page says how fast the grid makes the glider: one cell per time step, in km and
m/s beside a real glider's speed."""

import numpy as np
import pytest

from oceanlab.data.labels import cell_km, glider_pace, time_step


def test_a_five_degree_monthly_grid_moves_the_glider_556_km_a_month():
    lat, lon = np.meshgrid(np.arange(-30, 31, 5.0), np.arange(20, 301, 5.0), indexing="ij")
    assert cell_km(lat, lon) == pytest.approx(6371 * np.radians(5), rel=1e-3)  # a meridian step
    months = np.arange("1991-01", "1992-01", dtype="datetime64[M]").astype("datetime64[ns]")
    text = glider_pace(lat, lon, time_step(months))
    assert text.startswith("The glider moves one cell per step: about 556 km per month here")
    assert "(0.21 m/s; an ocean glider makes about 0.25 m/s)" in text


def test_a_2_km_six_hourly_grid_and_grids_without_distances():
    lat, lon = np.meshgrid(np.linspace(32, 33, 54), np.linspace(-118, -117, 48), indexing="ij")
    six_hours = np.datetime64("2000-01-01", "ns") + np.arange(0, 48, 6).astype("timedelta64[h]")
    assert "about 2.1 km per 6-hourly step here (0.097 m/s" in glider_pace(lat, lon,
                                                                          time_step(six_hours))
    assert cell_km(np.zeros((1, 1)), np.zeros((1, 1))) is None
    assert glider_pace(np.full((3, 3), np.nan), np.full((3, 3), np.nan),
                       time_step(six_hours)) is None
