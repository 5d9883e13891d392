"""oceanlab.data.io: every NetCDF flavour it reads, and every bad input it refuses."""

from __future__ import annotations

import flavours
import numpy as np
import pytest
import xarray as xr

from oceanlab.data.io import (
    is_anomaly,
    is_ocean,
    open_ocean,
    open_temperature,
    select_temperature,
    to_ocean,
    write_ocean,
)

N_TIME, NY, NX = 30, 20, 24
TIMES = np.datetime64("2014-03-01T03:00", "ns") + np.arange(N_TIME) * np.timedelta64(6, "h")
LAT = 32.0 + 0.03 * np.arange(NY)
LON_EAST = 238.0 + 0.03 * np.arange(NX)  # 0..360 convention (as OurOcean ROMS files)


def celsius_field(n_time=N_TIME, ny=NY, nx=NX) -> np.ndarray:
    """A smooth warm blob drifting east over 15 C water: (time, y, x) degC."""
    t, y, x = np.meshgrid(np.arange(n_time), np.arange(ny), np.arange(nx), indexing="ij")
    return (15.0 + 2.0 * np.exp(-((x - 5 - 0.3 * t) ** 2 + (y - ny / 2) ** 2) / 20.0)
            ).astype(np.float64)


def land() -> np.ndarray:
    """(y, x) True on a coastal strip: the last 5 columns."""
    mask = np.zeros((NY, NX), bool)
    mask[:, -5:] = True
    return mask


def sst_product(celsius: np.ndarray, lon=LON_EAST, lat=LAT) -> xr.Dataset:
    """A CF SST product: Kelvin, NaN on land (written as _FillValue)."""
    kelvin = np.where(land(), np.nan, celsius + 273.15)
    return xr.Dataset(
        {"analysed_sst": (("time", "lat", "lon"), kelvin, {
            "units": "kelvin", "standard_name": "sea_surface_foundation_temperature"}),
         "analysis_error": (("time", "lat", "lon"), np.full_like(kelvin, 0.4), {"units": "K"})},
        coords={"time": TIMES,
                "lat": ("lat", lat, {"units": "degrees_north", "standard_name": "latitude"}),
                "lon": ("lon", lon, {"units": "degrees_east", "standard_name": "longitude"})},
    )


PACKED = {"dtype": "int16", "scale_factor": 0.01, "add_offset": 273.15, "_FillValue": -32768}


def write(ds: xr.Dataset, path, encoding=None, engine="h5netcdf"):
    ds.to_netcdf(path, engine=engine, encoding=encoding or {})
    return path


def test_packed_kelvin_with_fill_values(tmp_path):
    celsius = celsius_field()
    celsius[:, 0, 0] = 17.0  # 290.15 K
    path = write(sst_product(celsius), tmp_path / "sst.nc", {"analysed_sst": PACKED})
    with xr.open_dataset(path, mask_and_scale=False) as raw:
        packed = raw["analysed_sst"].values
    assert packed.dtype == np.int16 and (packed == -32768).any()

    da = open_temperature(path)
    assert da.dims == ("time", "y", "x") and da.shape == (N_TIME, NY, NX)
    assert da.dtype == np.float32 and da.attrs["units"] == "degC"
    assert da.attrs["standard_name"] == "sea_surface_temperature"
    assert np.abs(da.values[:, 0, 0] - 17.0).max() < 1e-3
    water = ~land()
    assert np.isnan(da.values[:, land()]).all() and np.isfinite(da.values[:, water]).all()
    assert np.abs(da.values[:, water] - celsius[:, water]).max() < 0.006  # packing step 0.01 K
    assert np.array_equal(da["time"].values, TIMES)
    assert da["lat"].shape == (NY, NX) and da["lon"].shape == (NY, NX)


@pytest.mark.parametrize("engine", ["h5netcdf", "netcdf4"])
def test_0_360_and_180_longitudes_give_the_same_result(tmp_path, engine):
    celsius = celsius_field()
    east = open_temperature(write(sst_product(celsius), tmp_path / "east.nc", engine=engine))
    west = open_temperature(write(sst_product(celsius, lon=LON_EAST - 360.0), tmp_path / "w.nc"))
    assert np.allclose(east["lon"].values, LON_EAST - 360.0)
    assert -180 <= east["lon"].values.min() and east["lon"].values.max() <= 180
    np.testing.assert_array_equal(east.values, west.values)
    np.testing.assert_allclose(east["lon"].values, west["lon"].values, atol=1e-9)


def test_north_up_latitudes_are_flipped_to_grow_northwards(tmp_path):
    celsius = celsius_field()
    ds = sst_product(celsius).isel(lat=slice(None, None, -1))
    da = open_temperature(write(ds, tmp_path / "northup.nc"))
    assert (np.diff(da["lat"].values[:, 0]) > 0).all()
    water = ~land()
    np.testing.assert_allclose(da.values[:, water], celsius[:, water], atol=1e-4)


@pytest.mark.parametrize("name, attrs, land_value", [
    ("mask", {}, 0),                                                  # 1 = water
    ("lsm", {"standard_name": "land_binary_mask"}, 1),                # 1 = land
    ("land_sea_mask", {}, 1),                                         # 1 = land (ECMWF style)
    ("mask", {"flag_masks": np.array([1, 2, 4], np.int8),             # GHRSST L4 bit flags
              "flag_meanings": "water land optional_lake_surface"}, 2),
])
def test_mask_variable_is_applied(tmp_path, name, attrs, land_value):
    celsius = celsius_field()
    ds = sst_product(celsius)
    ds["analysed_sst"] = ds["analysed_sst"].fillna(280.0)  # land holds values, only the mask says
    water_value = 1 if land_value != 1 else 0
    ds[name] = (("lat", "lon"), np.where(land(), land_value, water_value).astype(np.int8), attrs)
    da = open_temperature(write(ds, tmp_path / "masked.nc"))
    assert np.isnan(da.values[:, land()]).all()
    assert np.isfinite(da.values[:, ~land()]).all()
    unmasked = open_temperature(tmp_path / "masked.nc", mask=False)
    np.testing.assert_allclose(unmasked.values[:, land()], 280.0 - 273.15, atol=1e-4)


def native_roms(n_levels=4) -> xr.Dataset:
    """ROMS history file: temp (ocean_time, s_rho, eta_rho, xi_rho), 0 on land, mask_rho."""
    celsius = celsius_field()
    levels = np.stack([celsius - 0.5 * (n_levels - 1 - k) for k in range(n_levels)], axis=1)
    levels = np.where(land()[None, None], 0.0, levels)  # ROMS writes 0 on land
    eta, xi = np.meshgrid(np.arange(NY), np.arange(NX), indexing="ij")
    return xr.Dataset(
        {"temp": (("ocean_time", "s_rho", "eta_rho", "xi_rho"), levels,
                  {"units": "Celsius", "long_name": "time-averaged potential temperature",
                   "coordinates": "lon_rho lat_rho s_rho ocean_time"}),
         "mask_rho": (("eta_rho", "xi_rho"), (~land()).astype(np.float64),
                      {"long_name": "mask on RHO-points", "flag_values": np.array([0.0, 1.0]),
                       "flag_meanings": "land water"}),
         "mask_u": (("eta_u", "xi_u"), np.ones((NY, NX - 1))),
         "lat_rho": (("eta_rho", "xi_rho"), 32.0 + 0.03 * eta + 0.01 * xi,
                     {"units": "degree_north"}),
         "lon_rho": (("eta_rho", "xi_rho"), -122.0 + 0.03 * xi - 0.01 * eta,
                     {"units": "degree_east"})},
        coords={"ocean_time": ("ocean_time", TIMES),
                "s_rho": ("s_rho", (np.arange(n_levels) - n_levels + 0.5) / n_levels,
                          {"standard_name": "ocean_s_coordinate_g2", "positive": "up"})},
    )


def test_native_roms_takes_the_top_s_level_and_masks_land(tmp_path):
    ds = native_roms()
    path = tmp_path / "roms_his.nc"
    ds.to_netcdf(path, engine="h5netcdf",
                 encoding={"ocean_time": {"units": "seconds since 2014-01-01 00:00:00"}})
    da = open_temperature(path)
    assert da.shape == (N_TIME, NY, NX)
    water = ~land()
    np.testing.assert_allclose(da.values[:, water], celsius_field()[:, water], atol=1e-5)
    assert np.isnan(da.values[:, land()]).all()
    np.testing.assert_allclose(da["lat"].values, ds["lat_rho"].values)
    assert np.array_equal(da["time"].values, TIMES)
    deeper = open_temperature(path, depth="s_rho", mask="mask_rho")
    np.testing.assert_array_equal(deeper.values, da.values)


def test_curvilinear_lat_lon_data_variables(tmp_path):
    celsius = celsius_field()
    j, i = np.meshgrid(np.arange(NY), np.arange(NX), indexing="ij")
    ds = xr.Dataset(
        {"sst": (("time", "nj", "ni"), np.where(land(), np.nan, celsius),
                 {"units": "degree_Celsius", "standard_name": "sea_surface_temperature"}),
         "latitude": (("nj", "ni"), 33.0 + 0.02 * j + 0.01 * i, {"units": "degrees_north"}),
         "longitude": (("nj", "ni"), 241.0 + 0.02 * i - 0.01 * j, {"units": "degrees_east"})},
        coords={"time": TIMES},
    )
    da = open_temperature(write(ds, tmp_path / "curvi.nc"))
    np.testing.assert_allclose(da["lat"].values, ds["latitude"].values)
    np.testing.assert_allclose(da["lon"].values, ds["longitude"].values - 360.0)
    np.testing.assert_allclose(da.values[:, ~land()], celsius[:, ~land()], atol=1e-5)


def test_regridded_roms_takes_the_surface_depth(tmp_path):
    celsius = celsius_field()
    depth = np.array([0.0, 10.0, 50.0])
    temp = np.stack([celsius - 0.05 * d for d in depth], axis=1)
    temp = np.where(land()[None, None], np.nan, temp)
    ds = xr.Dataset(
        {"temp": (("time", "depth", "lat", "lon"), temp, {"units": "degrees C"})},
        coords={"time": TIMES, "depth": ("depth", depth, {"units": "m", "positive": "down"}),
                "lat": LAT, "lon": LON_EAST},
    )
    path = write(ds, tmp_path / "ourocean.nc",
                 {"temp": {"dtype": "float32", "_FillValue": -9999.0}})
    da = open_temperature(path)
    np.testing.assert_allclose(da.values[:, ~land()], celsius[:, ~land()], atol=1e-4)
    assert np.isnan(da.values[:, land()]).all()
    named = open_temperature(path, depth="depth", units="degC")
    np.testing.assert_array_equal(named.values, da.values)


def test_user_names_variable_and_coordinates(tmp_path):
    celsius = celsius_field()
    ds = xr.Dataset(
        {"water": (("record", "row", "col"), celsius, {"units": "K"}),
         "salt": (("record", "row", "col"), np.full_like(celsius, 33.5), {"units": "1e-3"})},
        coords={"when": ("record", TIMES), "phi": (("row", "col"), np.meshgrid(LON_EAST, LAT)[1]),
                "lam": (("row", "col"), np.meshgrid(LON_EAST, LAT)[0])},
    )
    path = write(ds, tmp_path / "odd.nc")
    with pytest.raises(ValueError, match="no temperature variable.*water.*--var"):
        open_temperature(path)
    da = open_temperature(path, var="water", time="when", lat="phi", lon="lam", units="degC")
    np.testing.assert_allclose(da.values, celsius, atol=1e-5)  # units= overrides the file's K


def test_several_candidates_are_listed(tmp_path):
    ds = sst_product(celsius_field())
    ds["sst"] = ds["analysed_sst"].assign_attrs(standard_name="sea_surface_temperature")
    path = write(ds, tmp_path / "two.nc")
    listed = r"several temperature variables \['analysed_sst', 'sst'\]"
    with pytest.raises(ValueError, match=listed):
        open_temperature(path)
    assert open_temperature(path, var="sst").shape == (N_TIME, NY, NX)


@pytest.mark.parametrize("units, offset", [
    ("degC", 0.0), ("Celsius", 0.0), ("deg_C", 0.0), ("degree_Celsius", 0.0), ("degrees C", 0.0),
    ("°C", 0.0), ("K", 273.15), ("kelvin", 273.15), ("degK", 273.15), ("degrees_K", 273.15)])
def test_unit_spellings(units, offset):
    ds = sst_product(celsius_field())
    ds["analysed_sst"] = (ds["analysed_sst"] - 273.15 + offset).assign_attrs(units=units)
    da = select_temperature(ds)
    np.testing.assert_allclose(da.values[:, ~land()], celsius_field()[:, ~land()], atol=1e-4)


def test_model_calendar_times_become_datetime64(tmp_path):
    ds = sst_product(celsius_field())
    ds["time"] = ("time", np.arange(N_TIME) * 0.25,
                  {"units": "days since 2014-03-01 03:00", "calendar": "noleap"})
    path = tmp_path / "noleap.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    with xr.open_dataset(path) as raw:
        assert raw["time"].dtype == object  # cftime objects
    da = open_temperature(path)
    assert da["time"].dtype == np.dtype("datetime64[ns]")
    assert np.array_equal(da["time"].values, TIMES)


# ---- bad input -------------------------------------------------------------------------------


def test_no_time_axis(tmp_path):
    ds = xr.Dataset({"sst": (("frame", "lat", "lon"), celsius_field(), {"units": "degC"})},
                    coords={"lat": LAT, "lon": LON_EAST})
    with pytest.raises(ValueError, match="no time axis"):
        open_temperature(write(ds, tmp_path / "notime.nc"))


def test_time_without_cf_units(tmp_path):
    ds = sst_product(celsius_field()).assign_coords(time=np.arange(N_TIME) * 6.0)
    with pytest.raises(ValueError, match="not dates.*since"):
        open_temperature(write(ds, tmp_path / "hours.nc"))


def test_several_labels_of_one_time_axis(tmp_path):
    ds = sst_product(celsius_field()).rename(time="time_counter")
    ds = ds.assign_coords(time_centered=("time_counter", TIMES + np.timedelta64(3, "h")))
    da = open_temperature(write(ds, tmp_path / "nemo.nc"))
    assert np.array_equal(da["time"].values, TIMES)  # the dimension's own coordinate


def test_too_few_frames(tmp_path):
    path = write(sst_product(celsius_field()).isel(time=slice(0, 5)), tmp_path / "short.nc")
    with pytest.raises(ValueError, match="only 5 frames.*at least 20"):
        open_temperature(path)
    assert open_temperature(path, min_frames=5).shape[0] == 5


def test_all_nan(tmp_path):
    ds = sst_product(celsius_field())
    ds["analysed_sst"][:] = np.nan
    path = write(ds, tmp_path / "empty.nc", {"analysed_sst": PACKED})
    with pytest.raises(ValueError, match="all NaN"):
        open_temperature(path)


def test_duplicate_times(tmp_path):
    times = TIMES.copy()
    times[7] = times[6]
    path = write(sst_product(celsius_field()).assign_coords(time=times), tmp_path / "dup.nc")
    with pytest.raises(ValueError, match="duplicate times.*2014-03-02T15:00"):
        open_temperature(path)


def test_unsorted_times(tmp_path):
    times = TIMES.copy()
    times[[10, 11]] = times[[11, 10]]
    path = write(sst_product(celsius_field()).assign_coords(time=times), tmp_path / "unsorted.nc")
    with pytest.raises(ValueError, match="not increasing: frame 11"):
        open_temperature(path)


@pytest.mark.parametrize("units, match", [("degF", "unknown temperature units 'degF'"),
                                          (None, "no units attribute.*units=")])
def test_unknown_or_missing_units(tmp_path, units, match):
    ds = sst_product(celsius_field())
    ds["analysed_sst"].attrs.pop("units")
    if units:
        ds["analysed_sst"].attrs["units"] = units
    with pytest.raises(ValueError, match=match):
        open_temperature(write(ds, tmp_path / "units.nc"))


@pytest.mark.parametrize("hint", ["C", "Celsius", "degrees_C", "K"])
def test_a_global_units_attribute_is_a_hint_the_values_confirm(tmp_path, hint):
    ds = sst_product(celsius_field())  # Kelvin values
    ds["analysed_sst"].attrs.pop("units")
    if hint != "K":
        ds["analysed_sst"] = ds["analysed_sst"] - 273.15
    ds.attrs["units"] = hint
    path = write(ds, tmp_path / "global_units.nc")
    da = open_temperature(path)
    assert da.attrs["source_units"] == hint and da.attrs["units"] == "degC"
    np.testing.assert_allclose(da.values[:, ~land()], celsius_field()[:, ~land()], atol=1e-4)


def test_a_global_units_hint_the_values_refute_is_refused(tmp_path):
    ds = sst_product(celsius_field())  # Kelvin values, a global attribute saying C
    ds["analysed_sst"].attrs.pop("units")
    ds.attrs["units"] = "C"
    with pytest.raises(ValueError, match=r"with units 'C' \(from the file's global units "
                                         r"attribute \(the variable has none\)\), not sea"):
        open_temperature(write(ds, tmp_path / "refuted.nc"))
    ds.attrs["units"] = "m"  # not a temperature: no hint
    with pytest.raises(ValueError, match=r"no units attribute \(nor does the file"):
        open_temperature(write(ds, tmp_path / "metres.nc"))
    ds.attrs["units"] = "C"  # the caller's units win over the hint
    assert open_temperature(tmp_path / "refuted.nc", units="K").attrs["source_units"] == "K"


def test_kelvin_labelled_celsius_is_refused(tmp_path):
    ds = sst_product(celsius_field())
    ds["analysed_sst"].attrs["units"] = "degC"
    with pytest.raises(ValueError, match="not sea temperatures"):
        open_temperature(write(ds, tmp_path / "wrong.nc"))


def test_text_file_is_not_netcdf(tmp_path):
    path = tmp_path / "notes.nc"
    path.write_text("time,lat,lon,sst\n2014-03-01,32,-120,15.0\n")
    with pytest.raises(ValueError, match=r"xarray could not read .*notes\.nc as NetCDF"):
        open_temperature(path)


def test_missing_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        open_temperature(tmp_path / "nowhere.nc")


# ---- tiles -----------------------------------------------------------------------------------


def temperature(celsius: np.ndarray) -> xr.DataArray:
    n_time, ny, nx = celsius.shape
    lon, lat = np.meshgrid(-120.0 + 0.03 * np.arange(nx), 32.0 + 0.03 * np.arange(ny))
    return xr.DataArray(celsius.astype(np.float32), dims=("time", "y", "x"),
                        coords={"time": TIMES[:n_time], "lat": (("y", "x"), lat),
                                "lon": (("y", "x"), lon)})


def test_to_ocean_tiles_masks_and_fills_gaps():
    celsius = celsius_field(ny=40, nx=36)
    celsius[:, :, :16] = np.nan          # the left tile column is land
    celsius[:, 20, 30] = np.nan          # finite in 0% of frames: land
    celsius[5, 25, 25] = np.nan          # one gap: linear in time
    celsius[:2, 26, 26] = np.nan         # gap at the start: nearest in time
    celsius[:4, 27, 27] = np.nan         # 4/30 missing (< 90% finite): land
    ocean = to_ocean(temperature(celsius), tile=16, name="f")

    assert list(ocean["region"].values) == ["f-r0-c1", "f-r1-c1"]
    assert ocean["sst"].dims == ("region", "time", "y", "x")
    assert ocean["sst"].shape == (2, N_TIME, 16, 16) and ocean["sst"].dtype == np.float32
    assert ocean["mask"].dtype == bool and ocean["lat"].dims == ("region", "y", "x")
    r1 = ocean.sel(region="f-r1-c1")
    sst, mask = r1["sst"].values, r1["mask"].values
    assert not mask[20 - 16, 30 - 16] and not mask[27 - 16, 27 - 16]
    assert mask.sum() == 16 * 16 - 2
    assert np.isnan(sst[:, ~mask]).all() and np.isfinite(sst[:, mask]).all()
    expected = 0.5 * (celsius[4, 25, 25] + celsius[6, 25, 25])
    assert sst[5, 25 - 16, 25 - 16] == pytest.approx(expected, abs=1e-5)
    assert sst[0, 26 - 16, 26 - 16] == pytest.approx(celsius[2, 26, 26], abs=1e-6)
    np.testing.assert_allclose(r1["lon"].values[0], -120.0 + 0.03 * np.arange(16, 32))


def test_to_ocean_drops_tiles_with_little_water_and_refuses_all_land():
    celsius = celsius_field(ny=32, nx=32)
    celsius[:, :, :29] = np.nan  # about 10% water in the right-hand tiles
    assert to_ocean(temperature(celsius), tile=16, min_water=0.05).sizes["region"] == 2
    with pytest.raises(ValueError, match="all tiles are land/NaN"):
        to_ocean(temperature(celsius), tile=16, min_water=0.2)


@pytest.mark.parametrize("tile, match", [
    (3, "at least 4 cells on a side; use --tile whole"),
    ("2x20", "at least 4 cells on a side"),
    (33, r"larger than the grid \(32x32 cells\); use a tile of at most 32x32"),
    ("16x40", r"tile 16x40 is larger than the grid"),
    ("big", "use auto, whole, N .N x N cells. or NxM"),
])
def test_to_ocean_refuses_bad_tile_sizes(tile, match):
    with pytest.raises(ValueError, match=match):
        to_ocean(temperature(celsius_field(ny=32, nx=32)), tile=tile)


@pytest.mark.parametrize("given, canonical", [
    (16, "16x16"), ("16", "16x16"), ("13x19", "13x19"), (" 13 X 19 ", "13x19"), ([13, 19], "13x19"),
    (0, "whole"), ("0", "whole"), ("Whole", "whole"), ("auto", "auto")])
def test_tiles_have_one_spelling(given, canonical):
    from oceanlab.data.tiles import parse_tile

    assert parse_tile(given) == canonical


@pytest.mark.parametrize("ny, nx, tile", [
    (13, 57, (13, 57)),      # HadISST's 5-degree grid: small, one region
    (32, 32, (32, 32)),      # an upload the old 50-cell default refused
    (64, 64, (64, 64)),
    (18, 432, (18, 50)),     # a long narrow strip: its full short side by 50
    (120, 300, (50, 50)),    # a large grid: the paper's tiles
])
def test_auto_tile_fits_the_grid(ny, nx, tile):
    from oceanlab.data.tiles import choose_tile

    assert choose_tile(ny, nx) == tile
    ocean = to_ocean(temperature(celsius_field(n_time=3, ny=ny, nx=nx)))
    assert (ocean.sizes["y"], ocean.sizes["x"]) == tile
    assert ocean.sizes["region"] == (ny // tile[0]) * (nx // tile[1])
    assert ocean.attrs["tile"] == f"{tile[0]}x{tile[1]}" and ocean.attrs["tile_asked"] == "auto"


def test_non_square_tiles_and_the_whole_grid():
    celsius = celsius_field(ny=13, nx=57)
    celsius[:, :, 38:] = np.nan  # the last tile column is land
    ocean = to_ocean(temperature(celsius), tile="13x19", name="f")
    assert list(ocean["region"].values) == ["f-r0-c0", "f-r0-c1"]
    assert ocean["sst"].shape == (2, N_TIME, 13, 19)
    np.testing.assert_array_equal(ocean["sst"].values[1], celsius[:, :, 19:38].astype(np.float32))
    np.testing.assert_allclose(ocean["lon"].values[1, 0], -120.0 + 0.03 * np.arange(19, 38))
    whole = to_ocean(temperature(celsius), tile="whole", name="f")
    assert list(whole["region"].values) == ["f-r0-c0"]
    assert whole["sst"].shape == (1, N_TIME, 13, 57)
    assert whole.attrs["tile"] == whole.attrs["grid"] == "13x57"
    small = to_ocean(temperature(celsius_field(ny=5, nx=7)), tile=0)  # under 16 cells a side
    assert small["sst"].shape == (1, N_TIME, 5, 7)
    with pytest.raises(ValueError, match="grid of 3x7 cells is too small"):
        to_ocean(temperature(celsius_field(ny=3, nx=7)))


def test_open_ocean_feeds_make_splits(tmp_path):
    from oceanlab.data.videos import SplitConfig, make_splits

    path = write(sst_product(celsius_field()), tmp_path / "bight.nc", {"analysed_sst": PACKED})
    ocean = open_ocean(path, tile=16)
    assert list(ocean["region"].values) == ["bight-r0-c0"]
    assert ocean["mask"].values.sum() == 16 * 16  # the land strip lies outside the tile
    splits = make_splits(ocean, SplitConfig(length=3, overlap=1, blocks=8))
    video = splits["A"][0]
    assert video.frames.shape == (3, 16, 16) and np.isfinite(video.frames).all()


# ---- the flavours of real files (tests/flavours.py) -----------------------------------------


@pytest.fixture
def analysis(tmp_path):
    return flavours.write_monthly_analysis(tmp_path)


@pytest.fixture
def nemo(tmp_path):
    return flavours.write_nemo(tmp_path)


@pytest.fixture
def anomaly_file(tmp_path):
    return flavours.write_anomaly(tmp_path)


@pytest.fixture
def roms(tmp_path):
    return flavours.write_roms(tmp_path)


def assert_read_as_written(da: xr.DataArray, flavour: flavours.Flavour):
    """The right variable, (time, y, x) degC, land NaN, water as written, times increasing."""
    assert da.attrs["source_variable"] == flavour.var and da.attrs["units"] == "degC"
    assert da.dims == ("time", "y", "x") and da.shape == flavour.celsius.shape
    assert da.dtype == np.float32
    assert np.isnan(da.values[:, flavour.land]).all()
    assert np.isfinite(da.values[:, flavour.water]).all()
    np.testing.assert_allclose(da.values[:, flavour.water], flavour.celsius[:, flavour.water],
                               atol=flavour.tolerance)
    times = da["time"].values
    assert times.dtype == np.dtype("datetime64[ns]") and (np.diff(times) > np.timedelta64(0)).all()
    assert (np.diff(da["lat"].values, axis=0) > 0).all()  # y grows northwards
    assert -180 <= da["lon"].values.min() and da["lon"].values.max() <= 180


def test_monthly_packed_kelvin_analysis(analysis):
    with xr.open_dataset(analysis.path, mask_and_scale=False) as raw:
        assert raw["ts"].dtype == np.int16 and (raw["ts"].values == -32767).any()
        assert raw["lon"].values.max() > 180 and (np.diff(raw["lat"].values) < 0).all()
    da = open_temperature(analysis.path)
    assert_read_as_written(da, analysis)
    assert np.array_equal(da["time"].values, analysis.dates)
    assert da.attrs["source_units"] == "K"
    assert da.attrs["source_standard_name"] == "surface_temperature"
    assert da.attrs["standard_name"] == "sea_surface_temperature"
    assert da.attrs["long_name"] == "Surface Temperature"  # the file's attrs are kept
    assert da.attrs["comment"] == "skin temperature over the ocean"
    assert not {"valid_min", "scale_factor", "_FillValue"} & set(da.attrs)
    lon = da["lon"].values[0]
    assert lon[0] == 175.25 and lon[-1] == 175.25 + 0.5 * 19 - 360  # across the dateline


def test_nemo_time_counter_without_units_names_time_centered(nemo):
    with pytest.raises(ValueError) as refused:
        open_temperature(nemo.path)
    message = str(refused.value)
    assert "'time_counter'" in message and "not dates" in message
    assert "time='time_centered' (CLI --time time_centered)" in message
    assert "bounds" not in message and "\n" not in message
    da = open_temperature(nemo.path, time="time_centered")
    assert_read_as_written(da, nemo)  # the surface level of thetao, land from _FillValue
    assert np.array_equal(da["time"].values, nemo.dates)
    with xr.open_dataset(nemo.path) as raw:
        np.testing.assert_allclose(da["lat"].values, raw["nav_lat"].values)
    assert da.attrs["source_standard_name"] == "sea_water_potential_temperature"
    assert da.attrs["long_name"] == "Sea Water Potential Temperature"


def test_bounds_and_coordinates_are_never_candidates(nemo):
    with pytest.raises(ValueError, match=r"the fields \(3\+ dims\) are \['so', 'thetao'\]"):
        open_temperature(nemo.path, var="nothing", time="time_centered")
    with pytest.raises(ValueError, match="'bounds_nav_lat' is a bounds variable, not a field"):
        open_temperature(nemo.path, var="bounds_nav_lat", time="time_centered")
    with pytest.raises(ValueError, match="'nav_lat' is a coordinate, not a field"):
        open_temperature(nemo.path, var="nav_lat", time="time_centered")


def test_a_single_float_field_with_a_time_axis_is_found():
    ds = sst_product(celsius_field()).rename(analysed_sst="t_surf").drop_vars("analysis_error")
    ds["t_surf"].attrs.pop("standard_name")
    ds["lat_bounds"] = (("lat", "lon", "nv"), np.zeros((NY, NX, 4)))  # 3-D, but bounds
    ds["lat"].attrs["bounds"] = "lat_bounds"
    ds["climatology"] = (("month", "lat", "lon"), np.zeros((12, NY, NX)))  # no time axis
    da = select_temperature(ds)
    assert da.attrs["source_variable"] == "t_surf"
    ds["t_skin"] = ds["t_surf"]
    with pytest.raises(ValueError, match=r"no temperature variable.*\['climatology', 't_skin', "
                                         r"'t_surf'\].*--var"):
        select_temperature(ds)


def test_native_roms_history_file(roms):
    da = open_temperature(roms.path)  # temp, not salt or zeta; the top s_rho level; mask_rho
    assert_read_as_written(da, roms)
    assert np.array_equal(da["time"].values, roms.dates)
    assert da.attrs["long_name"] == "time-averaged potential temperature"
    assert da.attrs["source_units"] == "Celsius"


CALENDAR_RULES = {"360_day": "day of year", "noleap": "date", "365_day": "date",
                  "all_leap": "day of year", "366_day": "day of year", "julian": "date"}


@pytest.mark.parametrize("calendar", list(CALENDAR_RULES))
def test_model_calendars_keep_every_frame_season_and_hour(tmp_path, calendar):
    flavour = flavours.write_model_calendar(tmp_path, calendar)  # 2001-02-15 for 40 days
    with xr.open_dataset(flavour.path) as raw:
        assert raw["time"].dtype == object  # xarray decodes model calendars to cftime
    da = open_temperature(flavour.path)
    assert_read_as_written(da, flavour)
    assert da["time"].attrs == {"source_calendar": calendar,
                                "calendar_conversion": CALENDAR_RULES[calendar]}
    times = da["time"].values
    if CALENDAR_RULES[calendar] == "date":
        by_date = [np.datetime64(d.strftime("%Y-%m-%dT%H:%M:%S"), "ns") for d in flavour.dates]
        assert np.array_equal(times, by_date)
    steps = np.diff(times) / np.timedelta64(1, "h")
    assert np.median(steps) == 24 and set(steps) <= {24.0, 48.0}
    day_of_year = (times - times.astype("datetime64[Y]")) / np.timedelta64(1, "D")
    file_day = np.array([d.dayofyr - 0.5 for d in flavour.dates])
    assert np.abs(day_of_year - file_day).max() <= 2.5  # the season stays
    assert ((times - times.astype("datetime64[D]")) == np.timedelta64(12, "h")).all()


def test_six_hourly_360_day_years_keep_the_hours_and_the_frame_order(tmp_path):
    flavour = flavours.write_model_calendar(tmp_path, "360_day", start=(2001, 1, 1),
                                            n_time=2 * 360 * 4, step_hours=6)
    times = open_temperature(flavour.path)["time"].values
    hours = (times - times.astype("datetime64[D]")) // np.timedelta64(1, "h")
    assert set(hours) == {0, 6, 12, 18}
    steps = np.diff(times) / np.timedelta64(1, "h")
    assert np.median(steps) == 6 and set(steps) == {6.0, 30.0}  # a skipped day now and then
    assert str(times[-1]) == "2003-01-01T06:00:00.000000000"  # 2002-12-30T12 + 18 h


def test_daily_all_leap_common_year_keeps_exact_steps(tmp_path):
    flavour = flavours.write_model_calendar(tmp_path, "all_leap", start=(2001, 1, 1), n_time=366)
    times = open_temperature(flavour.path)["time"].values
    assert (np.diff(times) == np.timedelta64(1, "D")).all()
    with xr.open_dataset(flavour.path) as raw:
        assert raw["time"].dtype == object
    assert open_temperature(flavour.path)["time"].attrs["calendar_conversion"] == "elapsed"


def test_model_calendar_times_cut_into_videos(tmp_path):
    from oceanlab.data.videos import SplitConfig, make_splits

    flavour = flavours.write_model_calendar(tmp_path, "360_day", n_time=40)
    ocean = open_ocean(flavour.path, tile=16)
    assert ocean["time"].attrs["source_calendar"] == "360_day"
    video = make_splits(ocean, SplitConfig(length=4, overlap=2, blocks=8))["A"][0]
    assert video.times.dtype == np.dtype("datetime64[ns]") and video.frames.shape == (4, 16, 16)


def test_anomaly_is_refused_as_a_temperature(anomaly_file):
    with pytest.raises(ValueError) as refused:
        open_temperature(anomaly_file.path)
    message = str(refused.value)
    assert "'anom' is a temperature anomaly" in message and "Daily sea surface" in message
    assert "anomaly=True (CLI --anomaly)" in message and "\n" not in message
    with pytest.raises(ValueError, match="'anom' is a temperature anomaly"):
        open_temperature(anomaly_file.path, var="anom")


def test_anomaly_reads_with_its_own_attributes(anomaly_file):
    da = open_temperature(anomaly_file.path, anomaly=True)
    assert_read_as_written(da, anomaly_file)
    assert da.attrs["anomaly"] == 1
    assert da.attrs["long_name"] == "Daily sea surface temperature anomalies"
    assert "standard_name" not in da.attrs and "valid_min" not in da.attrs
    ocean = to_ocean(da, tile=16)
    assert is_anomaly(ocean) and ocean["sst"].attrs["long_name"] == da.attrs["long_name"]
    assert "standard_name" not in ocean["sst"].attrs


def test_anomaly_beside_the_absolute_field(tmp_path):
    flavour = flavours.write_anomaly(tmp_path, with_sst=True)
    absolute = open_temperature(flavour.path)
    assert absolute.attrs["source_variable"] == "sst" and "anomaly" not in absolute.attrs
    anomaly = open_temperature(flavour.path, anomaly=True)
    assert anomaly.attrs["source_variable"] == "anom"
    np.testing.assert_allclose(anomaly.values[:, flavour.water],
                               flavour.celsius[:, flavour.water], atol=flavour.tolerance)


@pytest.mark.parametrize("units", ["K", "degC"])
def test_anomaly_in_kelvin_is_a_difference(units):
    anomaly = celsius_field() - 15.0
    ds = xr.Dataset({"sst_anomaly": (("time", "lat", "lon"), anomaly, {"units": units})},
                    coords={"time": TIMES, "lat": LAT, "lon": LON_EAST})
    np.testing.assert_allclose(select_temperature(ds, anomaly=True).values, anomaly, atol=1e-5)
    named = ds.rename(sst_anomaly="dT")  # unlabelled: the caller's word is taken
    np.testing.assert_allclose(select_temperature(named, var="dT", anomaly=True).values,
                               anomaly, atol=1e-5)
    ds["sst_anomaly"] = ds["sst_anomaly"] + 40.0
    with pytest.raises(ValueError, match="not temperature anomalies"):
        select_temperature(ds, anomaly=True)


def test_anomaly_by_standard_name_and_none_found():
    ds = sst_product(celsius_field() - 15.0).rename(analysed_sst="foundation")
    ds["foundation"].attrs["standard_name"] = "sea_surface_temperature_anomaly"
    with pytest.raises(ValueError, match="standard_name 'sea_surface_temperature_anomaly'"):
        select_temperature(ds)
    with pytest.raises(ValueError, match="no temperature anomaly variable found"):
        select_temperature(sst_product(celsius_field()), anomaly=True)


# ---- ocean files -----------------------------------------------------------------------------


def test_ocean_file_reads_back_unchanged(tmp_path, nemo):
    ocean = open_ocean(nemo.path, tile=16, time="time_centered")
    path = write_ocean(ocean, tmp_path / "ocean.nc")
    again = open_ocean(path)
    assert is_ocean(again)
    xr.testing.assert_identical(again, ocean)
    assert again["mask"].dtype == bool and again["sst"].dtype == np.float32
    xr.testing.assert_identical(open_ocean(path, tile=32, var="x"), ocean)  # options unused
    with pytest.raises(ValueError, match="already cut into tiles.*open_ocean"):
        open_temperature(path)
    with pytest.raises(ValueError, match="absolute temperatures.*without anomaly=True"):
        open_ocean(path, anomaly=True)


def test_anomaly_ocean_file_stays_an_anomaly(tmp_path, anomaly_file):
    ocean = open_ocean(anomaly_file.path, tile=16, anomaly=True)
    again = open_ocean(write_ocean(ocean, tmp_path / "anomaly_ocean.nc"))
    xr.testing.assert_identical(again, ocean)
    assert is_anomaly(again)


def test_write_ocean_refuses_other_datasets(tmp_path):
    with pytest.raises(ValueError, match="needs an ocean Dataset"):
        write_ocean(sst_product(celsius_field()), tmp_path / "x.nc")


# ---- misfits: one line that says what would fit ----------------------------------------------


@pytest.mark.parametrize("options, words", [
    ({"var": "nothing"}, "the fields (3+ dims) are ['so', 'thetao']"),
    ({}, "--time time_centered"),
    ({"time": "deptht"}, "pass time='time_centered'"),
    ({"time": "nav_lat"}, "those that are: ['time_centered']"),
    ({"time": "time_centered", "depth": "x"}, "its other axes are ['deptht']"),
    ({"time": "time_centered", "units": "degF"}, "expected degC or K"),
    ({"time": "time_centered", "units": "K"}, "check the units"),
    ({"time": "time_centered", "min_frames": 40}, "need at least 40"),
    ({"time": "time_centered", "anomaly": True}, "name the anomaly variable with var="),
])
def test_misfits_say_what_would_fit_in_one_line(nemo, options, words):
    with pytest.raises(ValueError) as refused:
        open_temperature(nemo.path, **options)
    assert words in str(refused.value) and "\n" not in str(refused.value)


def test_tiles_that_do_not_fit_say_what_would(analysis):
    with pytest.raises(ValueError, match=r"use a tile of at most 18x20 cells, or --tile whole"):
        open_ocean(analysis.path, tile=50)
    with pytest.raises(ValueError, match=r"the wettest has 96%, so min_water=0.96"):
        open_ocean(analysis.path, tile=16, min_water=0.99)
    assert open_ocean(analysis.path).sizes == {"region": 1, "time": 54, "y": 18, "x": 20}
