"""Rewards: the band probability of a forecast cell, sampled scenarios and a path's return.

The mission scores a step 1 when the glider lands on a cell not visited before in the mission
whose true temperature lies in ``[tmin, tmax]`` (paper eq. 1). The planner's reward for a
forecast cell is ``U = P(tmin <= T <= tmax)`` under ``N(mean, std)`` (eqs. 21-22); ``std = 0``
gives the indicator. A path's return is ``sum_k gamma**(k-1) * r_k`` over its steps
``k = 1..depth``, with ``r_k = 0`` on a cell visited earlier in the mission or earlier in the
path (its start included).
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr

from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN


def check_band(tmin: float, tmax: float) -> tuple[float, float]:
    """The band as floats; ValueError when it is not finite or ``tmin > tmax``."""
    tmin, tmax = float(tmin), float(tmax)
    if not (np.isfinite(tmin) and np.isfinite(tmax)):
        raise ValueError(f"band limits must be finite, got [{tmin}, {tmax}]")
    if tmin > tmax:
        raise ValueError(f"Tmin {tmin} is above Tmax {tmax}")
    return tmin, tmax


def band_share(frames: np.ndarray, tmin: float, tmax: float) -> float:
    """Fraction of the finite values of ``frames`` (any shape, degC) inside [tmin, tmax]."""
    values = frames[np.isfinite(frames)]
    return float(np.mean((values >= tmin) & (values <= tmax))) if values.size else 0.0


def data_band(frames: np.ndarray) -> tuple[float, float]:
    """A band the data reaches: the 40th to 60th percentile of the finite values of
    ``frames`` (degC), rounded outwards to 0.01 C, so about a fifth of the water lies in it."""
    low, high = np.nanpercentile(frames, [40, 60])
    return float(np.floor(low * 100) / 100), float(np.ceil(high * 100) / 100)


def default_band(frames: np.ndarray) -> tuple[float, float, bool]:
    """The band a mission over ``frames`` (degC) uses when none is given: (tmin, tmax,
    from_data). The default 17.0-17.5 C where some value reaches it, else ``data_band``."""
    if band_share(frames, DEFAULT_TMIN, DEFAULT_TMAX) > 0:
        return DEFAULT_TMIN, DEFAULT_TMAX, False
    return (*data_band(frames), True)


def band_probability(mean: np.ndarray, std: np.ndarray, tmin: float = DEFAULT_TMIN,
                     tmax: float = DEFAULT_TMAX) -> np.ndarray:
    """P(tmin <= T <= tmax) for T ~ N(mean, std), elementwise, float32 in [0, 1].

    Where ``std <= 0`` it is the indicator of ``mean`` in the band; NaN (land) gives 0.
    """
    tmin, tmax = check_band(tmin, tmax)
    mean = np.asarray(mean, dtype=np.float64)
    std = np.broadcast_to(np.asarray(std, dtype=np.float64), mean.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        spread = np.where(std > 0, std, 1.0)
        prob = ndtr((tmax - mean) / spread) - ndtr((tmin - mean) / spread)
    inside = (mean >= tmin) & (mean <= tmax)
    prob = np.where(std > 0, prob, inside.astype(np.float64))
    prob = np.where(np.isfinite(mean) & np.isfinite(std), prob, 0.0)
    return np.clip(prob, 0.0, 1.0).astype(np.float32)


def in_band(temperature: np.ndarray, tmin: float = DEFAULT_TMIN,
            tmax: float = DEFAULT_TMAX) -> np.ndarray:
    """Bool: true temperature inside ``[tmin, tmax]`` (False on NaN land)."""
    tmin, tmax = check_band(tmin, tmax)
    temperature = np.asarray(temperature)
    with np.errstate(invalid="ignore"):
        return (temperature >= tmin) & (temperature <= tmax)


def residual_std(samples: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Per-cell noise left beyond the members: ``sqrt(max(std^2 - var_members, 0))``.

    samples: (member, lead, y, x) degC; std: (lead, y, x) degC, the forecast's total std.
    The member variance is the population variance (ddof 0) about the member mean.
    """
    member_var = np.var(np.asarray(samples, dtype=np.float64), axis=0)
    total_var = np.asarray(std, dtype=np.float64) ** 2
    return np.sqrt(np.maximum(total_var - member_var, 0.0)).astype(np.float32)


def scenario_rewards(samples: np.ndarray, std: np.ndarray, tmin: float = DEFAULT_TMIN,
                     tmax: float = DEFAULT_TMAX, rng: np.random.Generator | None = None,
                     draws: int = 1) -> np.ndarray:
    """Whole sampled scenarios for a scenario planner: (member * draws, lead, y, x) float32.

    Each scenario is one member's trajectory (member, lead, y, x) plus Gaussian residual
    noise (``residual_std``) drawn per cell; its value is the in-band indicator (0/1), so a
    scenario keeps the member's correlation in time and space. With ``rng=None`` the noise is
    integrated instead: each member's band probability under N(member, residual std)
    (``draws`` is then ignored; the expectation is the same, with less noise).
    """
    samples = np.asarray(samples, dtype=np.float32)
    if samples.ndim != 4:
        raise ValueError(f"samples must be (member, lead, y, x), got shape {samples.shape}")
    noise_std = residual_std(samples, std)
    if rng is None:
        return band_probability(samples, noise_std[None], tmin, tmax)
    if draws < 1:
        raise ValueError(f"draws must be >= 1, got {draws}")
    rep = np.repeat(samples, draws, axis=0)
    noisy = rep + rng.standard_normal(rep.shape, dtype=np.float32) * noise_std[None]
    return in_band(noisy, tmin, tmax).astype(np.float32)


def expected_reward(reward: np.ndarray) -> np.ndarray:
    """(lead, y, x) per-cell expected reward: ``reward`` itself, or its mean over scenarios."""
    reward = np.asarray(reward, dtype=np.float32)
    if reward.ndim == 4:
        return reward.mean(axis=0)
    if reward.ndim != 3:
        raise ValueError(
            f"reward must be (lead, y, x) or (scenario, lead, y, x), got {reward.shape}")
    return reward


def path_rewards(reward: np.ndarray, path: np.ndarray, visited: np.ndarray) -> np.ndarray:
    """(depth,) expected reward collected at each step of ``path`` (0 on revisits).

    reward: (lead, y, x) or (scenario, lead, y, x); path: (depth + 1, 2); visited: (y, x) bool.
    By linearity the expected reward over scenarios is that of the mean reward.
    """
    mean = expected_reward(reward)
    path = np.asarray(path, dtype=np.int64)
    seen = {tuple(cell) for cell in np.argwhere(visited)}
    seen.add(tuple(path[0]))
    out = np.zeros(len(path) - 1, dtype=np.float64)
    for k in range(1, len(path)):
        cell = (int(path[k, 0]), int(path[k, 1]))
        if cell not in seen:
            value = mean[k - 1, cell[0], cell[1]]
            out[k - 1] = value if np.isfinite(value) else 0.0
            seen.add(cell)
    return out


def path_return(reward: np.ndarray, path: np.ndarray, visited: np.ndarray,
                gamma: float) -> float:
    """Discounted expected return ``sum_k gamma**(k-1) r_k`` of ``path`` (see ``path_rewards``)."""
    steps = path_rewards(reward, path, visited)
    return float(np.sum(steps * gamma ** np.arange(len(steps))))
