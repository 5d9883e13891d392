"""oceanlab.data.io: every NetCDF flavour it reads, and every bad input it refuses."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from oceanlab.data.io import open_ocean, open_temperature, select_temperature, to_ocean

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
        {"water": (("record", "row", "col"), celsius, {"units": "K"})},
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


@pytest.mark.parametrize("tile, match", [(8, "at least 16"), (33, "larger than the grid .32x32")])
def test_to_ocean_refuses_bad_tile_sizes(tile, match):
    with pytest.raises(ValueError, match=match):
        to_ocean(temperature(celsius_field(ny=32, nx=32)), tile=tile)


def test_open_ocean_feeds_make_splits(tmp_path):
    from oceanlab.data.videos import SplitConfig, make_splits

    path = write(sst_product(celsius_field()), tmp_path / "bight.nc", {"analysed_sst": PACKED})
    ocean = open_ocean(path, tile=16)
    assert list(ocean["region"].values) == ["bight-r0-c0"]
    assert ocean["mask"].values.sum() == 16 * 16  # the land strip lies outside the tile
    splits = make_splits(ocean, SplitConfig(length=3, overlap=1, blocks=8))
    video = splits["A"][0]
    assert video.frames.shape == (3, 16, 16) and np.isfinite(video.frames).all()
