"""Predictive distributions of standardised forecast errors, per lead.

A forecast's distribution at a cell is ``T = mean + std * U``, where ``U`` is the standardised
error ``(truth - mean) / std`` (no unit) with one distribution per lead:

- ``StandardNormal``: U ~ N(0, 1), the Gaussian forecasts of the paper; its band is
  ``mean +/- std`` (the 68.27% interval).
- ``QuantileMap``: U's empirical quantiles per lead, fitted on calibration forecasts by
  split-conformal quantiles (``fit_quantile_map``), linear between knots (so its cdf is
  piecewise linear) and bounded by the calibration sample's extremes. Its band is the central
  interval of probability ``band_level``: the 68% target plus a margin for the calibration
  sample's size (``band_margin``).

Both answer ``cdf(u, lead)``, ``quantile(q, lead)``, ``crps(u, lead)`` and ``band(lead)`` on
standardised values; ``oceanlab.forecast.Forecast`` scales them to degC.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

COVERAGE_68 = 0.6826894921370859  # P(|Z| <= 1): the paper's 68% band, mean +/- 1 std
BAND_TARGET = 0.68  # the coverage the paper's CWC asks of the band (mu)
ONE_SIDED_95 = 1.6448536269514722  # Phi^-1(0.95): the margin's confidence
# Knot probabilities: every 0.25% (so the central intervals of 5%, 10%, ..., 95% and 68% fall on
# knots), denser in the tails, and the calibration sample's extremes at 0 and 1.
KNOTS = np.unique(np.concatenate([[0.0, 0.0005, 0.001], np.arange(1, 400) / 400,
                                  [0.999, 0.9995, 1.0]]))


def _check_probability(q, what: str) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if np.any(~((q >= 0) & (q <= 1))):
        raise ValueError(f"{what} must lie in [0, 1], got {q}")
    return q


def central_probabilities(level: float) -> tuple[float, float]:
    """The probabilities ``((1 - level) / 2, (1 + level) / 2)`` bounding a central interval."""
    level = float(level)
    if not 0 < level < 1:
        raise ValueError(f"an interval's level must lie strictly between 0 and 1, got {level}")
    return (1 - level) / 2, (1 + level) / 2


class StandardNormal:
    """U ~ N(0, 1) at every lead; the band is +/- 1 (the paper's mean +/- std)."""

    kind = "normal"
    band_level = COVERAGE_68

    def cdf(self, u: np.ndarray, lead: int) -> np.ndarray:
        return ndtr(u)

    def quantile(self, q, lead: int) -> np.ndarray:
        return ndtri(_check_probability(q, "quantile probabilities"))

    def band(self, lead: int) -> tuple[float, float]:
        return -1.0, 1.0

    def second_moment(self, lead: int) -> float:
        """E[U^2]: the predicted mean squared error in std^2."""
        return 1.0

    def crps(self, u: np.ndarray, lead: int) -> np.ndarray:
        """CRPS of N(0, 1) at u (Gneiting et al. 2005)."""
        return (u * (2 * ndtr(u) - 1) + 2 * np.exp(-0.5 * u**2) / np.sqrt(2 * np.pi)
                - 1 / np.sqrt(np.pi))


NORMAL = StandardNormal()


@dataclass(frozen=True)
class QuantileMap:
    """Empirical distribution of U per lead.

    probs: (knot,) from 0 to 1, increasing; values: (lead, knot) quantiles of U, increasing
    along knots (values[:, 0] and values[:, -1]: the calibration sample's extremes); leads
    past the last reuse it. band_level: the band's nominal probability; band_margin: how much
    of it is the margin above ``BAND_TARGET``; samples: calibration errors per lead;
    clusters: the independent groups they came from (videos), which size the margin.
    """

    probs: np.ndarray
    values: np.ndarray
    band_level: float
    band_margin: float = 0.0
    samples: int = 0
    clusters: int = 0

    kind = "empirical"

    def __post_init__(self):
        probs = np.asarray(self.probs, dtype=np.float64)
        values = np.asarray(self.values, dtype=np.float64)
        if probs.ndim != 1 or values.ndim != 2 or values.shape[1] != probs.size:
            raise ValueError(f"a quantile map needs probs (knot,) and values (lead, knot); got "
                             f"{probs.shape} and {values.shape}")
        if probs[0] != 0 or probs[-1] != 1 or np.any(np.diff(probs) <= 0):
            raise ValueError("quantile map probabilities must increase from 0 to 1")
        if not np.all(np.isfinite(values)) or np.any(np.diff(values, axis=1) <= 0):
            raise ValueError("quantile map values must be finite and increasing")
        central_probabilities(self.band_level)
        object.__setattr__(self, "probs", probs)
        object.__setattr__(self, "values", values)

    @property
    def leads(self) -> int:
        return self.values.shape[0]

    def row(self, lead: int) -> np.ndarray:
        """The quantiles (knot,) of lead index ``lead`` (0-based)."""
        return self.values[min(lead, self.leads - 1)]

    def cdf(self, u: np.ndarray, lead: int) -> np.ndarray:
        return np.interp(u, self.row(lead), self.probs)

    def quantile(self, q, lead: int) -> np.ndarray:
        return np.interp(_check_probability(q, "quantile probabilities"), self.probs,
                         self.row(lead))

    def band(self, lead: int) -> tuple[float, float]:
        lo, hi = self.quantile(central_probabilities(self.band_level), lead)
        return float(lo), float(hi)

    def second_moment(self, lead: int) -> float:
        """E[U^2] of the piecewise-linear quantile function (exact per segment)."""
        a, b = self.row(lead)[:-1], self.row(lead)[1:]
        return float(np.sum(np.diff(self.probs) * (a * a + a * b + b * b) / 3))

    def crps(self, u: np.ndarray, lead: int) -> np.ndarray:
        """CRPS ``int (F(t) - 1{t >= u})^2 dt`` of the piecewise-linear cdf, exactly."""
        x, p = self.row(lead), self.probs
        dx, dp = np.diff(x), np.diff(p)
        below = np.concatenate([[0.0], np.cumsum(dx * (p[:-1]**2 + p[:-1] * p[1:] + p[1:]**2)
                                                 / 3)])  # int_{x0}^{xj} F^2
        c = 1 - p
        above = np.concatenate([np.cumsum((dx * (c[:-1]**2 + c[:-1] * c[1:] + c[1:]**2)
                                           / 3)[::-1])[::-1], [0.0]])  # int_{xj}^{xK} (1-F)^2
        u = np.asarray(u, dtype=np.float64)
        j = np.clip(np.searchsorted(x, u, side="right") - 1, 0, x.size - 2)
        f = np.clip(np.interp(u, x, p), p[j], p[j + 1])
        slope_inv = dx[j] / dp[j]  # dt per unit of probability inside segment j
        inside = (below[j] + (f**3 - p[j]**3) * slope_inv / 3
                  + ((1 - f)**3 - c[j + 1]**3) * slope_inv / 3 + above[j + 1])
        return np.where(u < x[0], x[0] - u + above[0],
                        np.where(u > x[-1], below[-1] + u - x[-1], inside))

    def to_config(self) -> dict:
        """The fields as JSON (a bundle component's config): the band and sample sizes, and
        the knots and quantiles as lists (exact: JSON floats round-trip)."""
        return {"kind": self.kind, "band_level": float(self.band_level),
                "band_margin": float(self.band_margin), "samples": int(self.samples),
                "clusters": int(self.clusters), "probs": self.probs.tolist(),
                "quantiles": self.values.tolist()}

    @classmethod
    def from_config(cls, config: dict) -> QuantileMap:
        """Inverse of ``to_config``; KeyError or ValueError when it is not one."""
        return cls(np.asarray(config["probs"], dtype=np.float64),
                   np.asarray(config["quantiles"], dtype=np.float64),
                   float(config["band_level"]), float(config.get("band_margin", 0.0)),
                   int(config.get("samples", 0)), int(config.get("clusters", 0)))


Distribution = StandardNormal | QuantileMap


def conformal_quantiles(u: np.ndarray, probs: np.ndarray) -> np.ndarray:
    """Split-conformal quantiles of a sample ``u`` (n,) at ``probs``: the order statistic of
    rank ``ceil((n + 1) p)`` below the median and ``floor((n + 1) p)`` above it (the
    finite-sample correction, pushing each quantile outward), clipped to the sample; 0 and 1
    give its extremes."""
    u = np.sort(np.asarray(u, dtype=np.float64))
    n = u.size
    if n < 2:
        raise ValueError("a quantile map needs at least 2 calibration errors per lead")
    probs = np.asarray(probs, dtype=np.float64)
    rank = np.where(probs >= 0.5, np.ceil((n + 1) * probs), np.floor((n + 1) * probs))
    return u[np.clip(rank.astype(np.int64) - 1, 0, n - 1)]


def strictly_increasing(values: np.ndarray) -> np.ndarray:
    """``values`` (..., knot) made strictly increasing along the last axis by the smallest
    steps (ties of the order statistics, e.g. errors of exactly 0)."""
    step = 1e-9 * np.maximum(1.0, np.abs(values).max(axis=-1, keepdims=True))
    ramp = step * np.arange(values.shape[-1])
    return np.maximum.accumulate(values - ramp, axis=-1) + ramp


def band_margin(inside: np.ndarray, clusters: np.ndarray, unseen: int | None = None) -> float:
    """A one-sided 95% margin for the coverage of a band fitted on clustered samples, so that
    the coverage of ``unseen`` other clusters stays at or above its target:
    ``1.645 * sd(per-cluster coverage) * sqrt(1 / n + 1 / unseen)`` for ``n`` calibration
    clusters (the spread of the difference between the two means; ``1 / n`` alone when
    ``unseen`` is None). Cells within a video are not independent, so the videos are the
    samples; with a single one its spread is unknown and the margin is 0. inside:
    (n_samples,) bool; clusters: (n_samples,) labels."""
    labels, index = np.unique(clusters, return_inverse=True)
    if labels.size < 2:
        return 0.0
    per_cluster = np.bincount(index, weights=inside) / np.bincount(index)
    spread = 1 / labels.size + (0 if not unseen else 1 / unseen)
    return float(ONE_SIDED_95 * per_cluster.std(ddof=1) * np.sqrt(spread))


def fit_quantile_map(u: np.ndarray, clusters: np.ndarray, target: float = BAND_TARGET,
                     unseen_videos: int | None = None, probs: np.ndarray = KNOTS) -> QuantileMap:
    """Fit per lead the quantile map of standardised errors ``u`` (lead, n), and its band: the
    central interval of ``target`` plus a margin (``band_margin`` for ``unseen_videos``, the
    largest over leads). clusters: (n,) the video of each error. Samples with a non-finite
    error at any lead are left out."""
    u = np.asarray(u, dtype=np.float64)
    if u.ndim != 2:
        raise ValueError(f"calibration errors must be (lead, n), got shape {u.shape}")
    finite = np.isfinite(u).all(axis=0)
    u, clusters = u[:, finite], np.asarray(clusters)[finite]
    values = strictly_increasing(np.stack([conformal_quantiles(row, probs) for row in u]))
    fitted = QuantileMap(probs, values, target)
    margins = []
    for k, row in enumerate(u):
        lo, hi = fitted.band(k)
        margins.append(band_margin((row >= lo) & (row <= hi), clusters, unseen_videos))
    margin = float(max(margins))
    return QuantileMap(probs, values, min(target + margin, 0.99), margin, u.shape[1],
                       int(np.unique(clusters).size))
