"""``oceanlab data info`` / ``data tile`` / ``data synth`` and the ``oceanlab`` entry points."""

from __future__ import annotations

import json
import subprocess
import sys

import flavours
import numpy as np
import pytest
import xarray as xr

from oceanlab.cli import main
from oceanlab.data import synthetic
from oceanlab.data.io import is_anomaly, open_ocean

N_TIME, N = 40, 32
TIMES = np.datetime64("2015-06-01T03:00", "ns") + np.arange(N_TIME) * np.timedelta64(6, "h")


@pytest.fixture
def sst_file(tmp_path):
    """A 32x32 Kelvin SST file: 4 tiles of 16; the north-east one is 14% water (dropped)."""
    rng = np.random.default_rng(0)
    celsius = np.round(16.5 + rng.normal(0.0, 0.8, (N_TIME, N, N)), 2) + 0.003  # off band edges
    north_east = celsius[:, 16:22, 16:22].copy()
    celsius[:, 16:, 16:] = np.nan
    celsius[:, 16:22, 16:22] = north_east  # 36 of 256 cells
    celsius[:, :, 28:] = np.nan  # a coast: the south-east tile is 25% land
    ds = xr.Dataset(
        {"sst": (("time", "lat", "lon"), celsius + 273.15,
                 {"units": "K", "standard_name": "sea_surface_temperature"})},
        coords={"time": TIMES, "lat": 33.0 + 0.03 * np.arange(N),
                "lon": 240.0 + 0.03 * np.arange(N)},
    )
    path = tmp_path / "small_sst.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    return path, celsius


def expected(celsius, tile=16, min_water=0.2):
    """What the summary should say, computed here from the array written to the file."""
    tiles = [celsius[:, i:i + tile, j:j + tile] for i in (0, 16) for j in (0, 16)]
    kept = [t for t in tiles if np.isfinite(t[0]).mean() >= min_water]
    water = np.concatenate([t[np.isfinite(t)] for t in kept])
    land = np.mean([np.isnan(t[0]).mean() for t in kept])
    return len(kept), water, land


def test_info_prints_the_numbers(sst_file, capsys):
    path, celsius = sst_file
    assert main(["data", "info", str(path), "--tile", "16", "--tmin", "16", "--tmax", "17"]) == 0
    out = capsys.readouterr().out
    n_tiles, water, land = expected(celsius)
    assert f"{n_tiles} regions x {N_TIME} frames x 16 x 16" in out
    assert f"min {water.min():.2f} / mean {water.mean():.2f} / max {water.max():.2f} degC" in out
    assert f"land         {land:.1%}" in out
    band = ((water >= 16) & (water <= 17)).mean()
    assert f"{band:.1%} of water cells" in out
    assert "2015-06-01T03:00:00 .. 2015-06-10T21:00:00, step 6 h" in out
    # 40 frames of 3 tiles cannot give every split 2 videos of 21 frames: what would fit
    assert "note" in out and "too few" in out and "84 frames would fit" in out


def test_info_json(sst_file, capsys):
    path, celsius = sst_file
    assert main(["data", "info", str(path), "--tile", "16", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    n_tiles, water, land = expected(celsius)
    assert summary["shape"] == {"region": n_tiles, "time": N_TIME, "y": 16, "x": 16}
    assert n_tiles == 3 and land == pytest.approx(0.25 / 3)
    assert summary["regions"] == ["small_sst-r0-c0", "small_sst-r0-c1", "small_sst-r1-c0"]
    assert summary["temperature"]["mean"] == pytest.approx(water.mean(), abs=1e-4)
    assert summary["land_fraction"] == pytest.approx(land)
    assert summary["band"] == {"tmin": 17.0, "tmax": 17.5, "water_fraction": pytest.approx(
        ((water >= 17) & (water <= 17.5)).mean(), abs=1e-6)}
    assert summary["time"]["step_hours"] == 6.0 and summary["time"]["regular"]
    assert summary["splits"] is None and "frames would fit" in summary["note"]
    assert summary["split"] == "auto" and summary["leads"] == 10


def test_info_chooses_a_split_for_the_leads_asked(sst_file, capsys):
    path, _ = sst_file
    assert main(["data", "info", str(path), "--tile", "16", "--leads", "2", "--first", "3",
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert min(summary["splits"].values()) >= 2 and summary["split_config"]["length"] >= 6
    assert main(["data", "info", str(path), "--tile", "16", "--split", "paper", "--json"]) == 0
    assert "200 frames" in json.loads(capsys.readouterr().out)["note"]


@pytest.mark.parametrize("argv_tail, words", [
    (["--tile", "64"], "larger than the grid"),
    (["--units", "degF"], "unknown temperature units"),
    (["--tmin", "18", "--tmax", "17"], "below --tmin"),
])
def test_bad_options_exit_2_with_one_line(sst_file, capsys, argv_tail, words):
    path, _ = sst_file
    assert main(["data", "info", str(path), *argv_tail]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1 and "Traceback" not in err


def test_bad_file_exit_2_with_one_line(tmp_path, capsys):
    text = tmp_path / "readme.nc"
    text.write_text("this is not NetCDF\n")
    assert main(["data", "info", str(text)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("oceanlab data: error: xarray could not read")
    assert err.count("\n") == 1 and "Traceback" not in err
    assert main(["data", "info", str(tmp_path / "missing.nc")]) == 2
    assert "no such file" in capsys.readouterr().err


def tiny_ocean(n_time=1600, size=16) -> xr.Dataset:
    """One region, enough frames for one video per block of the default SplitConfig."""
    times = TIMES[0] + np.arange(n_time) * np.timedelta64(6, "h")
    sst = np.full((1, n_time, size, size), 15.0, np.float32)
    sst[..., :4] = np.nan
    lon, lat = np.meshgrid(np.arange(size) * 0.03 - 118, np.arange(size) * 0.03 + 33)
    return xr.Dataset(
        {"sst": (("region", "time", "y", "x"), sst),
         "mask": (("region", "y", "x"), np.isfinite(sst[:, 0]))},
        coords={"region": ["tiny"], "time": times, "lat": (("region", "y", "x"), lat[None]),
                "lon": (("region", "y", "x"), lon[None])},
    )


def test_info_without_file_uses_the_synthetic_ocean(monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(synthetic, "load_synthetic",
                        lambda seed=0, progress=False: calls.append(seed) or tiny_ocean())
    assert main(["data", "info", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert calls == [3] and "synthetic ocean (seed 3)" in out
    # one region: the paper's 8 blocks would give the test split 1 video, auto takes 4 blocks
    assert "videos       A 5, B 5, val 5, test 5 (--split auto: length 200" in out
    assert "land         25.0% of cells" in out
    assert "min 15.00 / mean 15.00 / max 15.00" in out
    assert main(["data", "info", "--seed", "3", "--split", "paper"]) == 0
    assert "videos       A 3, B 2, val 2, test 1 (--split paper" in capsys.readouterr().out


def test_synth_force_regenerates(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("OCEANLAB_CACHE", str(tmp_path))
    cached = synthetic.cache_path(5)
    cached.write_text("stale")
    seen = []

    def fake_load(seed=0, progress=False):
        seen.append((seed, progress, cached.exists()))
        return tiny_ocean(n_time=20)

    monkeypatch.setattr(synthetic, "load_synthetic", fake_load)
    assert main(["data", "synth", "--seed", "5"]) == 0
    assert main(["data", "synth", "--seed", "5", "--force"]) == 0
    assert seen == [(5, True, True), (5, True, False)]
    out = capsys.readouterr().out
    assert "(seed 5): 1 region x 20 frames x 16 x 16 cells" in out and str(cached) in out


def test_help_lists_data_and_its_actions(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    assert "data" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["data", "--help"])
    out = capsys.readouterr().out
    assert "synth" in out and "info" in out and "tile" in out


def test_python_m_oceanlab_help():
    result = subprocess.run([sys.executable, "-m", "oceanlab", "--help"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "data" in result.stdout and "usage: oceanlab" in result.stdout


# ---- real-file flavours (tests/flavours.py) through ``data info`` and ``data tile`` ----------


FLAVOURS = {  # writer, the options the file needs
    "analysis": (flavours.write_monthly_analysis, []),
    "nemo": (flavours.write_nemo, ["--time", "time_centered"]),
    "360_day": (flavours.write_model_calendar, []),
    "anomaly": (flavours.write_anomaly, ["--anomaly"]),
    "roms": (flavours.write_roms, []),
}


@pytest.fixture(params=list(FLAVOURS))
def flavour(request, tmp_path):
    """(Flavour, the options it needs) for each flavour of real file."""
    write, options = FLAVOURS[request.param]
    return write(tmp_path), options


def info_json(capsys, path, *options) -> dict:
    assert main(["data", "info", str(path), "--tile", "16", "--json", *options]) == 0
    return json.loads(capsys.readouterr().out)


def test_info_reads_every_flavour(flavour, capsys):
    f, options = flavour
    summary = info_json(capsys, f.path, *options)
    water = f.celsius[:, :16, :16][:, f.water[:16, :16]]
    assert summary["shape"] == {"region": 1, "time": len(f.dates), "y": 16, "x": 16}
    assert summary["land_fraction"] == pytest.approx(1 - f.water[:16, :16].mean())
    assert summary["temperature"]["mean"] == pytest.approx(water.mean(), abs=f.tolerance)
    assert summary["temperature"]["min"] == pytest.approx(water.min(), abs=f.tolerance)
    assert summary["anomaly"] == ("--anomaly" in options)


def test_tile_writes_an_ocean_file_that_reads_back_unchanged(flavour, tmp_path, capsys):
    f, options = flavour
    out = tmp_path / "tiles" / "ocean.nc"
    assert main(["data", "tile", str(f.path), "--out", str(out), "--tile", "16", *options]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out}: 1 region x {len(f.dates)} frames x 16 x 16 cells" in printed
    tiled = open_ocean(out)
    read = open_ocean(f.path, tile=16, time="time_centered" if "--time" in options else None,
                      anomaly="--anomaly" in options)
    xr.testing.assert_identical(tiled, read)
    assert is_anomaly(tiled) == ("--anomaly" in options)
    direct, again = info_json(capsys, f.path, *options), info_json(capsys, out)  # no options
    assert direct.pop("source") == str(f.path) and again.pop("source") == str(out)
    assert again == direct


def test_info_text_names_the_calendar_and_the_anomaly(tmp_path, capsys):
    model = flavours.write_model_calendar(tmp_path)
    assert main(["data", "info", str(model.path), "--tile", "16"]) == 0
    out = capsys.readouterr().out
    assert "2001-02-15T12:00:00 .. 2001-03-26T12:00:00, step 24 h, 360_day calendar mapped by " \
           "day of year" in out
    assert "temperature  min" in out
    anomaly = flavours.write_anomaly(tmp_path)
    assert main(["data", "info", str(anomaly.path), "--tile", "16", "--anomaly"]) == 0
    out = capsys.readouterr().out
    assert "anomaly      min" in out and "(temperature anomaly, not absolute)" in out


@pytest.mark.parametrize("write, argv_tail, words", [
    (flavours.write_nemo, [], "pass time='time_centered' (CLI --time time_centered)"),
    (flavours.write_anomaly, [], "pass anomaly=True (CLI --anomaly)"),
    (flavours.write_monthly_analysis, ["--anomaly"], "name the anomaly variable with var="),
    (flavours.write_monthly_analysis, ["--tile", "50"], "use a tile of at most 18x20 cells"),
    (flavours.write_monthly_analysis, ["--tile", "3"], "at least 4 cells on a side"),
    (flavours.write_monthly_analysis, ["--min-water", "0.99"], "min_water=0.96"),
    (flavours.write_monthly_analysis, ["--var", "time_bnds"], "'time_bnds' is a bounds variable"),
    (flavours.write_roms, ["--depth", "eta_rho"], "its other axes are ['s_rho']"),
])
@pytest.mark.parametrize("action", ["info", "tile"])
def test_misfits_exit_2_with_one_line_that_says_what_fits(tmp_path, capsys, write, argv_tail,
                                                          words, action):
    path = write(tmp_path).path
    out = ["--out", str(tmp_path / "ocean.nc")] if action == "tile" else []
    argv = ["data", action, str(path), "--tile", "16", *argv_tail, *out]
    assert main(argv) == 2
    lines = capsys.readouterr().err.splitlines()
    errors = [line for line in lines if not line.startswith("note: ")]  # monthly: leads said
    assert len(errors) == 1 and words in errors[0] and "Traceback" not in "".join(lines)
    assert not (tmp_path / "ocean.nc").exists()


def test_tile_needs_a_netcdf_out(tmp_path, capsys):
    path = flavours.write_roms(tmp_path).path
    assert main(["data", "tile", str(path), "--tile", "16", "--out", str(tmp_path / "o.zarr")]) == 2
    assert "ending .nc" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["data", "tile", str(path)])
    assert "--out" in capsys.readouterr().err
