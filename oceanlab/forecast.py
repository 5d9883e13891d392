"""The ``Forecast`` type and the ``Forecaster`` protocol: where models meet metrics and planning.

Conventions (every forecaster follows them):

- A ``Video`` holds true frames ``(time, y, x)`` in degrees Celsius, NaN on land.
- An *init* is the index ``t`` of the last observed frame: the forecaster may use frames
  ``0..t`` and nothing later. Lead ``k`` (1-based) is the forecast of frame ``t + k``.
- ``Forecast.mean`` and ``Forecast.std`` are ``(init, lead, y, x)`` float32 arrays in Celsius,
  NaN on land; ``std`` is the 1-sigma (68%) band half-width.
- ``Forecast.samples``, when present, is ``(init, member, lead, y, x)``: whole trajectories
  (e.g. each ensemble member's rollout) that a scenario planner can draw from.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import xarray as xr

from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.videos import Video


def valid_inits(n_frames: int, leads: int = DEFAULT_LEADS, first: int = FIRST_INIT) -> np.ndarray:
    """Every init ``t >= first`` whose ``leads`` future frames lie inside ``n_frames`` frames."""
    last = n_frames - 1 - leads
    if last < first:
        raise ValueError(
            f"a video of {n_frames} frames has no init from frame {first} with {leads} leads; "
            f"it needs at least {first + leads + 1} frames"
        )
    return np.arange(first, last + 1)



def truth_cube(video: Video, inits: np.ndarray, leads: int) -> np.ndarray:
    """True frames ``(init, lead, y, x)`` degC: element [i, k-1] is frame ``inits[i] + k``."""
    index = inits[:, None] + np.arange(1, leads + 1)[None, :]
    return np.where(video.mask, video.frames[index], np.nan).astype(np.float32)

@dataclass
class Forecast:
    """Gaussian forecasts of a video for several inits and leads (see module doc for shapes)."""

    mean: np.ndarray
    std: np.ndarray
    inits: np.ndarray
    model: str
    samples: np.ndarray | None = None
    times: np.ndarray | None = None
    lat: np.ndarray | None = None
    lon: np.ndarray | None = None
    attrs: dict = field(default_factory=dict)

    def __post_init__(self):
        self.mean = np.asarray(self.mean, dtype=np.float32)
        self.std = np.asarray(self.std, dtype=np.float32)
        self.inits = np.asarray(self.inits, dtype=np.int64)
        if self.mean.ndim != 4 or self.mean.shape != self.std.shape:
            raise ValueError(
                f"Forecast mean/std must both be (init, lead, y, x); got {self.mean.shape} "
                f"and {self.std.shape}"
            )
        if self.inits.shape != (self.mean.shape[0],):
            raise ValueError("Forecast.inits must have one entry per init")
        if self.samples is not None:
            self.samples = np.asarray(self.samples, dtype=np.float32)
            n_init, n_lead, ny, nx = self.mean.shape
            if self.samples.ndim != 5 or self.samples.shape[0] != n_init or \
                    self.samples.shape[2:] != (n_lead, ny, nx):
                raise ValueError("Forecast.samples must be (init, member, lead, y, x)")

    @property
    def leads(self) -> int:
        return self.mean.shape[1]

    def at(self, init: int) -> Forecast:
        """The forecast for one init (an init index of the video, not a position)."""
        pos = np.flatnonzero(self.inits == init)
        if pos.size == 0:
            raise KeyError(f"init {init} is not in this forecast "
                           f"(inits {self.inits[0]}..{self.inits[-1]})")
        sel = slice(pos[0], pos[0] + 1)
        return Forecast(
            self.mean[sel], self.std[sel], self.inits[sel], self.model,
            None if self.samples is None else self.samples[sel],
            self.times, self.lat, self.lon, dict(self.attrs),
        )

    def to_xarray(self) -> xr.Dataset:
        """CF-annotated Dataset with ``mean``, ``std`` (and ``samples``) over init, lead, y, x."""
        dims = ("init", "lead", "y", "x")
        coords = {"init": self.inits, "lead": np.arange(1, self.leads + 1)}
        if self.lat is not None:
            coords["lat"] = (("y", "x"), self.lat)
            coords["lon"] = (("y", "x"), self.lon)
        if self.times is not None:
            coords["init_time"] = ("init", self.times[self.inits])
        temp = {"units": "degC", "standard_name": "sea_surface_temperature"}
        data = {
            "mean": (dims, self.mean, {**temp, "long_name": "forecast mean"}),
            "std": (dims, self.std, {"units": "degC", "long_name": "forecast standard deviation"}),
        }
        if self.samples is not None:
            data["samples"] = (("init", "member", "lead", "y", "x"), self.samples,
                               {**temp, "long_name": "member trajectories"})
        return xr.Dataset(data, coords=coords, attrs={"model": self.model, **self.attrs})


@runtime_checkable
class Forecaster(Protocol):
    """Anything that forecasts a video: ``forecast(video, inits, leads) -> Forecast``.

    ``inits`` are indices of last observed frames; a forecaster must use only frames
    ``0..init`` for each init. One call covers many inits (batched, reusing state).
    """

    name: str

    def forecast(self, video: Video, inits: np.ndarray, leads: int = DEFAULT_LEADS) -> Forecast:
        ...
