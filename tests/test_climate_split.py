"""The climate split (oceanlab.data.climate): contiguous calendar years, tested on the last
five or more (back to a strong El Nino where the record allows), no window across two splits;
``--split auto`` chooses it on monthly data and says why, and keeps the paper's split on the
six-hourly synthetic ocean."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from oceanlab.data.climate import climate_split, is_monthly, monthly_window
from oceanlab.data.spec import DataSpec, parse_split, split_text
from oceanlab.data.synthetic import generate
from oceanlab.data.videos import SplitConfig, auto_split, make_splits, split_sizes


def monthly(first_year: int, n_years: int) -> np.ndarray:
    """Mid-month datetime64[ns] times, January ``first_year`` on, ``n_years`` whole years."""
    months = np.datetime64(f"{first_year}-01", "M") + np.arange(12 * n_years)
    return months.astype("datetime64[D]").astype("datetime64[ns]") + np.timedelta64(15, "D")


def ocean_of(times: np.ndarray, regions: int = 1, ny: int = 4, nx: int = 5) -> xr.Dataset:
    """A small ocean Dataset on ``times``: sst (region, time, y, x) = the frame index."""
    sst = np.broadcast_to(np.arange(len(times), dtype=np.float32)[None, :, None, None],
                          (regions, len(times), ny, nx)).copy()
    grid = np.zeros((regions, ny, nx))
    return xr.Dataset(
        {"sst": (("region", "time", "y", "x"), sst),
         "mask": (("region", "y", "x"), np.ones((regions, ny, nx), bool))},
        coords={"region": [f"r{i}" for i in range(regions)], "time": times,
                "lat": (("region", "y", "x"), grid), "lon": (("region", "y", "x"), grid)})


def year_of(times: np.ndarray, frame: int) -> int:
    return int(str(times[frame])[:4])


def test_monthly_steps_are_told_from_others():
    assert is_monthly(monthly(1991, 2)) and monthly_window(monthly(1991, 2)) == (6, 12)
    six_hourly = np.datetime64("2014-03-01", "ns") + np.arange(50) * np.timedelta64(6, "h")
    assert not is_monthly(six_hourly) and monthly_window(six_hourly) is None


def test_hadisst_years_test_back_to_the_2015_el_nino():
    times = monthly(1991, 31)  # HadISST as sacpy ships it: 1991-01..2021-12
    config, why = climate_split(times, 1, first=12, leads=6)
    a, b, val, test, end = config.edges
    assert [year_of(times, e) for e in (a, b, val, test)] == [1991, 2006, 2010, 2014]
    assert end == len(times) and config.pattern == ("A", "B", "val", "test")
    # the first test init comes a year into the test years: January 2015, before the peak
    assert str(times[test + 12])[:7] == "2015-01"
    assert config.length == 12 + 6 + 12 and config.stride == 12 and not config.rotate
    assert "last 8 tested" in why and "2015/16 El Nino" in why
    assert split_sizes(len(times), 1, config) == {"A": 13, "B": 2, "val": 2, "test": 6}


def test_no_window_straddles_two_splits_and_every_block_is_contiguous():
    times = monthly(1991, 31)
    config, _ = climate_split(times, 3, first=12, leads=6)
    splits = make_splits(ocean_of(times, regions=3), config)
    used = {name: videos.frame_ids() for name, videos in splits.items()}
    for name, (start, end) in zip(config.pattern, config.spans(len(times)), strict=True):
        frames = {f for _, f in used[name]}
        assert min(frames) >= start and max(frames) < end, name  # inside its block
    names = list(used)
    for i, x in enumerate(names):
        for y in names[i + 1:]:
            assert not used[x] & used[y], (x, y)
    first_test = min(f for _, f in used["test"])
    assert first_test == config.edges[3]  # the test videos start at the test years


def test_five_test_years_when_no_strong_el_nino_is_in_the_record():
    times = monthly(2025, 20)  # after the 2023/24 event
    config, why = climate_split(times, 1, first=12, leads=6)
    assert year_of(times, config.edges[3]) == 2040  # the last 5 years
    assert "last 5 tested" in why and "holds no strong El Nino" in why


def test_a_short_record_says_how_many_years_it_needs():
    with pytest.raises(ValueError, match="needs at least 17 calendar years .* span 10"):
        climate_split(monthly(2000, 10), 1, first=12, leads=6)
    config, why = climate_split(monthly(2000, 18), 1, first=12, leads=6)  # just enough
    assert "2015/16" in why and year_of(monthly(2000, 18), config.edges[3]) == 2013


def test_auto_chooses_the_climate_split_on_monthly_data_and_says_why():
    times = monthly(1991, 31)
    spec = DataSpec(leads=6, first=12)
    config, why = spec.choose_split(ocean_of(times))
    assert config.edges and why.startswith("the climate split")
    resolved = spec.resolved(ocean_of(times))
    assert resolved.split == config
    summary = spec.split_summary(ocean_of(times))
    assert "--split auto chose the climate split" in summary
    assert "test 2014-01..2021-12" in summary
    short = DataSpec(leads=1, first=9).choose_split(ocean_of(monthly(2010, 5)))  # 60 months
    assert not short[0].edges and short[1].startswith("monthly frames, but the climate split")


def test_climate_on_request_and_its_refusal():
    steps = np.arange(4 * 366 * 20) * np.timedelta64(6, "h")
    six_hourly = np.datetime64("2000-01-01", "ns") + steps
    config, why = DataSpec(split="climate", leads=2, first=4).choose_split(
        ocean_of(six_hourly, ny=1, nx=1))
    assert config.stride == 1461 and "climate split" in why  # a year of 6-hourly frames
    with pytest.raises(ValueError, match="climate split needs at least"):
        DataSpec(split="climate").resolved(ocean_of(monthly(2000, 6)))


def test_the_papers_split_on_the_synthetic_ocean_is_unchanged():
    ocean = generate(regions=2, n_frames=800, size=16)
    config, why = DataSpec().choose_split(ocean)
    assert config == auto_split(800, 2, 21) and "climate" not in why
    assert DataSpec().choose_split(ocean.isel(region=[0]))[0].edges == ()
    assert auto_split(3104, 10, min_frames=21) == SplitConfig()


def test_climate_splits_round_trip_through_manifests_and_text():
    config, _ = climate_split(monthly(1991, 31), 1, first=12, leads=6)
    spec = DataSpec(path="/x/HadISST_sst_5x5.nc", split=config, tile="whole")
    assert DataSpec.from_dict(spec.to_dict()) == spec
    text = split_text(config)
    assert text == "30:18:A,B,val,test:0,180,228,276,372" and parse_split(text) == config
    assert parse_split("climate") == "climate" and split_text("climate") == "climate"
    assert DataSpec.from_dict(DataSpec(split="climate").to_dict()).split == "climate"
    old = {**spec.to_dict(), "tile": 50, "split": {k: v for k, v in spec.to_dict()["split"].items()
                                                   if k != "edges"}}
    assert DataSpec.from_dict(old).tile == "50x50"  # an old manifest's int tile
    assert DataSpec.from_dict(old).split.edges == ()
    older = {"data": {"source": "file", "path": "/x/sst.nc"}}  # before data_spec: 50x50 tiles
    assert DataSpec.from_manifest(older).tile == "50x50"
    assert DataSpec.from_manifest({"data": {"source": "synthetic", "seed": 0}}) == DataSpec()


@pytest.mark.parametrize("fields, match", [
    ({"edges": (0, 10, 5, 20, 30), "rotate": False}, "increasing frame indices"),
    ({"edges": (0, 10, 20)}, "must be 5 increasing"),
    ({"edges": (0, 10, 20, 30, 40)}, "rotate=False"),
])
def test_bad_block_edges_are_refused(fields, match):
    with pytest.raises(ValueError, match=match):
        SplitConfig(length=5, overlap=0, blocks=4, pattern=("A", "B", "val", "test"), **fields)


def test_edges_past_the_data_are_refused():
    config = SplitConfig(length=5, overlap=0, blocks=4, pattern=("A", "B", "val", "test"),
                         rotate=False, edges=(0, 10, 20, 30, 400))
    with pytest.raises(ValueError, match="end at frame 400, after the 100 frames"):
        DataSpec(split=config, leads=1, first=2).resolved(ocean_of(monthly(2000, 9)[:100]))
