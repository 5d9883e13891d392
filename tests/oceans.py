"""Shared test helper: hand-made fields in the team's ocean Dataset format."""

import numpy as np
import xarray as xr


def drifting_blob_ocean(n_regions, n_time, size, seed, base, amplitude, width, speed,
                        trend=0.0) -> xr.Dataset:
    """A warm blob per region drifting across a ``size`` x ``size`` grid with a land corner.

    Temperature (degC) = base + amplitude * exp(-d^2 / width) + trend * t / n_time + noise 0.05;
    the blob moves ``speed`` = (dy, dx) cells per frame; frames are 6-hourly from 2014-03-01.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n_time)[:, None, None]
    y, x = np.mgrid[0:size, 0:size]
    sst, mask = [], []
    for r in range(n_regions):
        cy, cx = (3 + speed[0] * t + r) % size, (2 + speed[1] * t) % size
        field = base + amplitude * np.exp(-((y - cy) ** 2 + (x - cx) ** 2) / width)
        field = field + trend * t / n_time + 0.05 * rng.normal(size=field.shape)
        water = ~((y < 3) & (x > size - 4 + r))
        sst.append(np.where(water, field, np.nan))
        mask.append(water)
    lat = 33 + 0.03 * np.broadcast_to(y, (n_regions, size, size))
    lon = 240 + 0.03 * np.broadcast_to(x, (n_regions, size, size))
    return xr.Dataset(
        {"sst": (("region", "time", "y", "x"), np.array(sst, dtype=np.float32)),
         "mask": (("region", "y", "x"), np.array(mask))},
        coords={"region": [f"r{i}" for i in range(n_regions)],
                "time": np.datetime64("2014-03-01T03") + np.arange(n_time) * np.timedelta64(6, "h"),
                "lat": (("region", "y", "x"), lat), "lon": (("region", "y", "x"), lon)},
    )
