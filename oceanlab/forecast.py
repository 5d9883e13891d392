"""The ``Forecast`` type and the ``Forecaster`` protocol: where models meet metrics and planning.

Conventions (every forecaster follows them):

- A ``Video`` holds true frames ``(time, y, x)`` in degrees Celsius, NaN on land.
- An *init* is the index ``t`` of the last observed frame: the forecaster may use frames
  ``0..t`` and nothing later. Lead ``k`` (1-based) is the forecast of frame ``t + k``.
- ``Forecast.mean`` and ``Forecast.std`` are ``(init, lead, y, x)`` float32 arrays in Celsius,
  NaN on land; ``std`` is the forecast's scale: for a Gaussian forecast the 1-sigma (68%)
  band half-width.
- ``Forecast.samples``, when present, is ``(init, member, lead, y, x)``: whole trajectories
  (e.g. each ensemble member's rollout) that a scenario planner can draw from.
- ``Forecast.errors`` is the predictive distribution of the standardised error
  ``(truth - mean) / std`` per lead (``oceanlab.distribution``): ``None`` for N(0, 1), or a
  calibrated ``QuantileMap``. ``cdf``, ``quantile``, ``interval``, ``band`` and
  ``band_probability`` answer from it, per init, lead and cell; a cell with ``std = 0`` is a
  point mass at ``mean``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
import xarray as xr

from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.videos import Video
from oceanlab.distribution import NORMAL, Distribution, QuantileMap, central_probabilities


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
    """Forecasts of a video for several inits and leads (see module doc for shapes)."""

    mean: np.ndarray
    std: np.ndarray
    inits: np.ndarray
    model: str
    samples: np.ndarray | None = None
    times: np.ndarray | None = None
    lat: np.ndarray | None = None
    lon: np.ndarray | None = None
    attrs: dict = field(default_factory=dict)
    errors: QuantileMap | None = None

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

    @property
    def distribution(self) -> Distribution:
        """The distribution of the standardised error per lead (N(0, 1) when not calibrated)."""
        return NORMAL if self.errors is None else self.errors

    def _per_lead(self, values, fn) -> np.ndarray:
        """``mean + std * fn(lead)``-style arrays: ``fn(k, values[:, k])`` for each lead index k
        of ``values`` broadcast to (init, lead, y, x), as float64."""
        values = np.broadcast_to(np.asarray(values, dtype=np.float64), self.mean.shape)
        out = np.empty(self.mean.shape, dtype=np.float64)
        for k in range(self.leads):
            out[:, k] = fn(k, values[:, k])
        return out

    def cdf(self, x) -> np.ndarray:
        """P(T <= x) per init, lead and cell (x broadcast to (init, lead, y, x), degC); NaN
        on land."""
        def lead_cdf(k, xk):
            mean, std = self.mean[:, k], self.std[:, k]
            with np.errstate(divide="ignore", invalid="ignore"):
                p = self.distribution.cdf((xk - mean) / np.where(std > 0, std, 1.0), k)
            p = np.where(std > 0, p, (xk >= mean).astype(np.float64))
            return np.where(np.isfinite(mean) & np.isfinite(std) & ~np.isnan(xk), p, np.nan)
        return self._per_lead(x, lead_cdf)

    def quantile(self, q: float) -> np.ndarray:
        """The ``q`` quantile (degC) per init, lead and cell, (init, lead, y, x) float64."""
        return self._per_lead(0.0, lambda k, _: self.mean[:, k] + self.std[:, k]
                              * self.distribution.quantile(q, k))

    def interval(self, level: float) -> tuple[np.ndarray, np.ndarray]:
        """The central interval of probability ``level``: (low, high) quantiles, degC."""
        lo, hi = central_probabilities(level)
        return self.quantile(lo), self.quantile(hi)

    def band_quantiles(self) -> np.ndarray:
        """(lead, 2): the band's edges in std per lead (-1, 1 for a Gaussian forecast)."""
        return band_edges(self.errors, self.leads)

    def band(self) -> tuple[np.ndarray, np.ndarray]:
        """The forecast's 68% band (low, high), degC: mean +/- std for a Gaussian forecast,
        the calibrated band (``QuantileMap.band_level``) for a calibrated one."""
        edges = self.band_quantiles()[None, :, None, None, :]
        return self.mean + edges[..., 0] * self.std, self.mean + edges[..., 1] * self.std

    def band_probability(self, tmin: float, tmax: float) -> np.ndarray:
        """P(tmin <= T <= tmax) per init, lead and cell from the forecast's own cdf, float32
        in [0, 1]; 0 on land. Where std = 0 it is the indicator of ``mean`` in the band."""
        prob = self.cdf(tmax) - self.cdf(tmin)
        point = (self.mean >= tmin) & (self.mean <= tmax)
        prob = np.where(self.std > 0, prob, point)
        return np.clip(np.nan_to_num(prob, nan=0.0), 0.0, 1.0).astype(np.float32)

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
            self.times, self.lat, self.lon, dict(self.attrs), self.errors,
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
        if self.errors is not None:
            rows = [self.errors.row(k) for k in range(self.leads)]
            coords["probability"] = self.errors.probs
            data["error_quantile"] = (("lead", "probability"), np.array(rows), {
                "units": "1", "long_name": "quantile of the standardised error (T - mean) / std",
                "band_level": self.errors.band_level})
        return xr.Dataset(data, coords=coords, attrs={"model": self.model,
                                                      "distribution": self.distribution.kind,
                                                      **self.attrs})


def band_edges(errors: QuantileMap | None, leads: int) -> np.ndarray:
    """(lead, 2): the 68% band's edges in std per lead of forecasts carrying ``errors``
    (-1, 1 for a Gaussian forecast, ``errors = None``)."""
    distribution = NORMAL if errors is None else errors
    return np.array([distribution.band(k) for k in range(leads)], dtype=np.float64)


def forecaster_errors(forecaster) -> QuantileMap | None:
    """The calibrated distribution a forecaster's forecasts carry (its ``errors``
    attribute), None for a Gaussian forecaster."""
    return getattr(forecaster, "errors", None)


@runtime_checkable
class Forecaster(Protocol):
    """Anything that forecasts a video: ``forecast(video, inits, leads) -> Forecast``.

    ``inits`` are indices of last observed frames; a forecaster must use only frames
    ``0..init`` for each init. One call covers many inits (batched, reusing state). A
    calibrated forecaster also has ``errors``, the ``QuantileMap`` its forecasts carry
    (``forecaster_errors``).
    """

    name: str

    def forecast(self, video: Video, inits: np.ndarray, leads: int = DEFAULT_LEADS) -> Forecast:
        ...
