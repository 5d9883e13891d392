"""The embedded default ocean: a seeded, SCB-like synthetic sea surface temperature.

Ten 50x50 tiles of 0.03 degree cells (about 3 km) on the California coast in and near the
Southern California Bight, 3104 frames every 6 hours (03, 09, 15, 21 UTC) from 2014-03-01T03
to 2016-04-14T21. Coastlines and islands follow a simplified trace of the real shore; tiles
may overlap a little and are simulated independently.

The temperature is a tracer, stepped frame by frame on a padded tile (so water flows in at
the edges):

1. advected semi-Lagrangian (bilinear, which also supplies weak diffusion) by a
   divergence-free flow ``u = -dpsi/dy, v = dpsi/dx``; the streamfunction is a set of drifting
   Gaussian eddies (10-60 km across, lifetimes 2-12 days, peak speeds 0.6-2 cells per frame)
   that fade to zero at the coast (the coast is a streamline), plus an alongshore coastal jet
   that follows the wind and a weak alongshore current;
2. relaxed (60 frames) toward the climatology: cooler north (-0.35 degC per degree), warmer
   offshore, an annual harmonic peaking at the end of August (larger inshore), the 2014-15
   marine heat wave (with its weaker start in early 2014) and the 2015-16 El Nino;
3. cooled within about 13 km of the coast by wind-driven upwelling: an AR(1) wind index
   (events of days, strongest Mar-Jun), weak inside the Bight, strong west of Point
   Conception; the eddies draw the cold water offshore in filaments;
4. stirred by a weak, smooth, slowly varying (AR(1), 10 days) heat-flux forcing.

Each output frame adds a diurnal skin cycle (warmest 21 UTC, coolest 15 UTC, about 0.1-0.5
degC, varying from day to day) and 0.03 degC measurement noise.

Conventions: ``lon`` is degrees east in -180..180; ``y`` grows northward, ``x`` eastward. The
flow ``u`` (along +x, east) and ``v`` (along +y, north) is in cells per frame; frame ``t + 1``
is ``advect(frame t, u[t], v[t])`` plus the non-advective terms above.
Every region draws from its own ``numpy`` Generator seeded with ``(seed, region index)``, so
a region is the same whichever others are generated with it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import xarray as xr
from scipy import ndimage
from threadpoolctl import threadpool_limits

from oceanlab import atomic
from oceanlab.paths import cache_dir

VERSION = 3
CELL_DEG = 0.03
N_FRAMES = 3104
SIZE = 50
START = np.datetime64("2014-03-01T03:00", "ns")
FRAME = np.timedelta64(6, "h")

# (name, latitude of the south-west cell, longitude of the south-west cell), degrees N / E.
REGIONS: tuple[tuple[str, float, float], ...] = (
    ("Ensenada", 31.30, -118.47),
    ("San Diego", 32.30, -118.47),
    ("Santa Catalina", 32.20, -119.65),
    ("Santa Monica Bay", 33.25, -119.50),
    ("San Nicolas Island", 32.45, -120.80),
    ("Santa Barbara Channel", 33.50, -120.40),
    ("Point Conception", 33.95, -121.90),
    ("Morro Bay", 34.95, -122.30),
    ("Patton Escarpment", 32.30, -122.30),
    ("Cortes Bank", 31.30, -120.40),
)
REGION_NAMES = tuple(name for name, _, _ in REGIONS)

# Mainland coast, south to north, (lat, lon): a simplified trace of the real shore.
_COAST = np.array([
    (30.80, -116.10), (31.30, -116.45), (31.70, -116.70), (32.10, -116.92), (32.53, -117.12),
    (32.67, -117.24), (32.85, -117.27), (33.20, -117.38), (33.46, -117.71), (33.60, -117.90),
    (33.72, -118.10), (33.72, -118.30), (33.78, -118.42), (33.92, -118.43), (34.02, -118.52),
    (34.04, -118.80), (34.01, -118.90), (34.09, -119.08), (34.27, -119.30), (34.41, -119.69),
    (34.46, -120.10), (34.45, -120.47), (34.58, -120.65), (34.90, -120.64), (35.17, -120.75),
    (35.37, -120.87), (35.67, -121.28), (36.00, -121.50), (36.30, -121.90), (37.00, -122.20),
    (37.00, -110.00), (30.80, -110.00),
])
# Islands: (lat, lon, half-length km, half-width km, heading of the long axis, degrees from east).
_ISLANDS = (
    (33.38, -118.43, 17.0, 5.0, 30.0),   # Santa Catalina
    (32.90, -118.50, 11.0, 2.5, 130.0),  # San Clemente
    (33.25, -119.50, 7.0, 3.0, 20.0),    # San Nicolas
    (33.48, -119.03, 1.8, 1.5, 0.0),     # Santa Barbara Island
    (34.00, -119.75, 17.0, 5.0, 5.0),    # Santa Cruz
    (33.96, -120.10, 12.0, 6.0, 0.0),    # Santa Rosa
    (34.04, -120.37, 6.0, 3.0, 0.0),     # San Miguel
    (32.42, -117.25, 2.0, 1.0, 0.0),     # Coronado Islands
)
KM_PER_DEG_LAT = 110.6
KM_PER_CELL = CELL_DEG * KM_PER_DEG_LAT  # about 3.3 km

PAD = 8  # cells of simulated ocean around each tile
SPINUP = 80  # frames simulated before the first output frame
N_EDDIES = 16  # eddy slots per region; a dead eddy is replaced by a new one
PROGRESS_EVERY = 32  # simulation steps between calls of a progress callable

Progress = Callable[[int, int], None]  # (steps done, steps in all)


def _region_indices(regions) -> list[int]:
    if regions is None:
        return list(range(len(REGIONS)))
    if isinstance(regions, int | np.integer):
        if not 1 <= regions <= len(REGIONS):
            raise ValueError(f"regions must be 1..{len(REGIONS)}, got {regions}")
        return list(range(int(regions)))
    index = {name: i for i, name in enumerate(REGION_NAMES)}
    unknown = [r for r in regions if r not in index]
    if unknown:
        raise ValueError(f"unknown regions {unknown}; known: {list(REGION_NAMES)}")
    return [index[r] for r in regions]


def frame_times(n_frames: int = N_FRAMES) -> np.ndarray:
    """(time,) datetime64[ns]: 03, 09, 15, 21 UTC from 2014-03-01T03:00."""
    return START + FRAME * np.arange(n_frames)


# ----------------------------------------------------------------------------- geography


def _grid(lat0: float, lon0: float, n: int, pad: int) -> tuple[np.ndarray, np.ndarray]:
    steps = (np.arange(n + 2 * pad) - pad) * CELL_DEG
    lat, lon = np.meshgrid(lat0 + steps, lon0 + steps, indexing="ij")
    return lat, lon


def _island_polygon(lat, lon, half_len, half_wid, heading, n=40):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    h = np.deg2rad(heading)
    east = half_len * np.cos(a) * np.cos(h) - half_wid * np.sin(a) * np.sin(h)
    north = half_len * np.cos(a) * np.sin(h) + half_wid * np.sin(a) * np.cos(h)
    km_per_deg_lon = KM_PER_DEG_LAT * np.cos(np.deg2rad(lat))
    return np.stack([lat + north / KM_PER_DEG_LAT, lon + east / km_per_deg_lon], axis=1)


def _inside(poly: np.ndarray, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test, vectorised over points."""
    inside = np.zeros(lat.shape, bool)
    y0, x0 = poly[:, 0], poly[:, 1]
    y1, x1 = np.roll(y0, -1), np.roll(x0, -1)
    for ya, xa, yb, xb in zip(y0, x0, y1, x1, strict=True):
        crosses = (ya > lat) != (yb > lat)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = xa + (lat - ya) * (xb - xa) / (yb - ya)
        inside ^= crosses & (lon < x_cross)
    return inside


def _distance_km(polys, lat, lon) -> np.ndarray:
    """Distance (km) from each point to the nearest polygon edge."""
    kx = KM_PER_DEG_LAT * np.cos(np.deg2rad(lat.mean()))
    px, py = lon * kx, lat * KM_PER_DEG_LAT
    best = np.full(lat.shape, np.inf)
    for poly in polys:
        ay, ax = poly[:, 0] * KM_PER_DEG_LAT, poly[:, 1] * kx
        by, bx = np.roll(ay, -1), np.roll(ax, -1)
        for xa, ya, xb, yb in zip(ax, ay, bx, by, strict=True):
            dx, dy = xb - xa, yb - ya
            s = np.clip(((px - xa) * dx + (py - ya) * dy) / (dx * dx + dy * dy), 0, 1)
            best = np.minimum(best, np.hypot(px - xa - s * dx, py - ya - s * dy))
    return best


@lru_cache(maxsize=64)
def _geography(index: int, n: int, pad: int) -> dict[str, np.ndarray]:
    """Water mask and distance to land (cells) of one region on its padded grid.

    The coast is the traced shore plus a smooth wiggle of a few km, fixed per region
    (it does not depend on the seed).
    """
    _, lat0, lon0 = REGIONS[index]
    lat, lon = _grid(lat0, lon0, n, pad)
    polys = [_COAST] + [_island_polygon(*isl) for isl in _ISLANDS]
    land = _inside(polys[0], lat, lon)
    for poly in polys[1:]:
        land |= _inside(poly, lat, lon)
    dist = _distance_km(polys, lat, lon)
    signed = np.where(land, -dist, dist)
    rng = np.random.default_rng([12345, index])
    wiggle = ndimage.gaussian_filter(rng.standard_normal(lat.shape), 4.0, mode="wrap")
    signed = signed + 2.5 * wiggle / wiggle.std()
    water = signed > 0
    return {"lat": lat, "lon": lon, "water": water,
            "dist": np.maximum(signed, 0.0) / KM_PER_CELL}


# ----------------------------------------------------------------------------- forcing in time


def _ar1(rng: np.random.Generator, n: int, tau: float, shape=()) -> np.ndarray:
    """(n, *shape) AR(1) series with unit variance and e-folding time ``tau`` steps."""
    phi = np.exp(-1.0 / tau)
    shocks = rng.standard_normal((n, *shape)) * np.sqrt(1 - phi * phi)
    out = np.empty((n, *shape))
    out[0] = rng.standard_normal(shape)
    for t in range(1, n):
        out[t] = phi * out[t - 1] + shocks[t]
    return out


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _days_since(times: np.ndarray, date: str) -> np.ndarray:
    return (times - np.datetime64(date, "ns")) / np.timedelta64(1, "D")


def _seasonal(times: np.ndarray) -> np.ndarray:
    """Annual harmonic, +1 at the end of August, -1 at the end of February."""
    return np.cos(2 * np.pi * (_days_since(times, "2014-08-28") / 365.25))


def _low_frequency(times: np.ndarray, p) -> np.ndarray:
    """degC: the 2014-15 marine heat wave (with its weaker start in early 2014), then El Nino."""
    onset = _smoothstep(_days_since(times, "2014-08-01") / 60)
    decay = 1 - _smoothstep(_days_since(times, "2015-12-01") / 75)
    heat = (p.precursor + (p.heat_wave - p.precursor) * onset) * decay
    nino = np.exp(-0.5 * (_days_since(times, "2016-02-01") / 60) ** 2)
    return heat + p.el_nino * nino


def _upwelling_season(times: np.ndarray) -> np.ndarray:
    """Mean upwelling-favourable wind, 0..1, peaking in early May."""
    return 0.5 + 0.5 * np.cos(2 * np.pi * _days_since(times, "2014-05-05") / 365.25)


# ----------------------------------------------------------------------------- advection


def advect(field: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """One semi-Lagrangian step: ``field`` at the departure points ``(y - v, x - u)``.

    field, u, v: (..., y, x); u, v in cells per frame. Bilinear, edges clamped.
    """
    shape = np.broadcast_shapes(field.shape, u.shape, v.shape)
    ny, nx = shape[-2:]
    flat = np.ascontiguousarray(np.broadcast_to(field, shape)).reshape(-1)
    yy = np.clip(np.arange(ny, dtype=np.float32)[:, None] - v, 0, ny - 1)
    xx = np.clip(np.arange(nx, dtype=np.float32)[None, :] - u, 0, nx - 1)
    yy, xx = np.broadcast_to(yy, shape), np.broadcast_to(xx, shape)
    y0 = np.minimum(yy.astype(np.int32), ny - 2)
    x0 = np.minimum(xx.astype(np.int32), nx - 2)
    wy = (yy - y0).astype(flat.dtype)
    wx = (xx - x0).astype(flat.dtype)
    plane = (np.arange(flat.size // (ny * nx), dtype=np.int32) * (ny * nx)).reshape(
        shape[:-2] + (1, 1))
    i00 = (plane + y0 * nx + x0).reshape(-1)
    f00, f01 = flat.take(i00), flat.take(i00 + 1)
    f10, f11 = flat.take(i00 + nx), flat.take(i00 + nx + 1)
    wx, wy = wx.reshape(-1), wy.reshape(-1)
    top = f00 + wx * (f01 - f00)
    bottom = f10 + wx * (f11 - f10)
    return (top + wy * (bottom - top)).reshape(shape)


def fill_land(field: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Copy of ``field`` (..., y, x) with land (``~mask``) set to the nearest water value."""
    _, (iy, ix) = ndimage.distance_transform_edt(~mask, return_indices=True)
    return field[..., iy, ix]


def _velocity(psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """u = -dpsi/dy, v = dpsi/dx (cells per frame) by central differences."""
    dpsi_dy, dpsi_dx = np.gradient(psi, axis=(-2, -1))
    return -dpsi_dy, dpsi_dx


# ----------------------------------------------------------------------------- the model


def _eddies(rng: np.random.Generator, n_steps: int, extent: float) -> dict[str, np.ndarray]:
    """Drifting Gaussian eddies in ``N_EDDIES`` slots: (step, slot) centre, width, amplitude."""
    cy, cx, sigma, amp = (np.zeros((n_steps, N_EDDIES)) for _ in range(4))
    sigma += 1.0
    for slot in range(N_EDDIES):
        t = -int(rng.integers(0, 48))
        while t < n_steps:
            life = int(rng.integers(8, 49))  # 2-12 days
            radius = np.exp(rng.uniform(np.log(5.0), np.log(30.0))) / KM_PER_CELL  # cells
            speed = rng.uniform(0.6, 2.0) * rng.choice([-1.0, 1.0])
            y0, x0 = rng.uniform(0, extent, 2)
            vy, vx = rng.normal(-0.1, 0.1), rng.normal(-0.15, 0.1)  # drift, cells per frame
            steps = np.arange(max(t, 0), min(t + life, n_steps))
            age = steps - t
            envelope = np.sin(np.pi * (age + 0.5) / life) ** 2
            cy[steps, slot] = y0 + vy * age
            cx[steps, slot] = x0 + vx * age
            sigma[steps, slot] = radius
            amp[steps, slot] = speed * radius * np.sqrt(np.e) * envelope
            t += life
    return {"cy": cy, "cx": cx, "sigma": sigma, "amp": amp}


def _fourier_basis(n: int, k_max: int = 3) -> np.ndarray:
    """(mode, y, x) smooth unit-variance patterns: sin/cos of wavenumbers up to ``k_max``."""
    grid = np.arange(n) / n * 2 * np.pi
    modes = []
    for ky in range(k_max + 1):
        for kx in range(-k_max, k_max + 1):
            if (ky, kx) <= (0, 0) or ky * ky + kx * kx > k_max * k_max:
                continue
            phase = ky * grid[:, None] + kx * grid[None, :]
            modes += [np.cos(phase) * np.sqrt(2), np.sin(phase) * np.sqrt(2)]
    return np.stack(modes)


@dataclass(frozen=True)
class OceanParams:
    """Constants of the generator (degC, cells of about 3.3 km, frames of 6 h)."""

    base: float = 16.0  # climatological annual mean at 33N, half way offshore
    lat_gradient: float = -0.35  # degC per degree north
    offshore_warming: float = 0.8  # degC from the coast to the open sea
    offshore_scale: float = 25.0  # cells
    seasonal_amplitude: float = 2.1  # degC (larger inshore, smaller offshore)
    precursor: float = 1.5  # degC, the heat wave's weaker start in early 2014
    heat_wave: float = 2.3  # degC, Sep 2014 - end 2015
    el_nino: float = 1.9  # degC, peak Feb 2016
    regional_anomaly: float = 0.4  # degC, slow (30-day) anomaly of each region
    relax_frames: float = 60.0  # relaxation toward climatology
    upwelling_cooling: float = 4.5  # degC, climatological minus upwelled water (at most)
    upwelled_floor: float = 10.5  # degC, upwelled water is never colder
    upwelling_threshold: float = 0.4  # wind index below which nothing upwells
    upwelling_scale: float = 4.0  # cells (about 13 km)
    upwelling_frames: float = 8.0  # relaxation toward upwelled water at unit wind
    wind_frames: float = 20.0  # AR(1) time scale of the wind index
    jet_speed: float = 0.5  # cells per frame alongshore at unit wind
    jet_scale: float = 8.0  # cells
    current_speed: float = 0.15  # uniform alongshore current, cells per frame
    coast_scale: float = 3.0  # cells over which eddies fade at the coast
    forcing_amplitude: float = 0.028  # degC per frame
    forcing_frames: float = 40.0
    initial_anomaly: float = 0.6  # degC
    diurnal_half_range: float = 0.15  # degC
    noise: float = 0.03  # degC


PARAMS = OceanParams()
_DIURNAL_SHAPE = {3: 0.4, 9: -0.4, 15: -1.0, 21: 1.0}  # by UTC hour: warmest 21, coolest 15


def _upwelling_exposure(lon: np.ndarray) -> np.ndarray:
    """Upwelling strength: 0.35 in the Bight (sheltered by Point Conception), 1 west of it."""
    return 0.35 + 0.65 * _smoothstep((-120.0 - lon) / 0.6)


def _static_fields(picks: list[int], size: int, p: OceanParams) -> dict[str, np.ndarray]:
    """(region, y, x) float32 fields on the padded grid that do not change in time."""
    geo = [_geography(i, size, PAD) for i in picks]
    water = np.stack([g["water"] for g in geo])
    dist = np.stack([g["dist"] for g in geo])
    lat = np.stack([g["lat"] for g in geo])
    offshore = 1 - np.exp(-dist / p.offshore_scale)
    fields = {
        "clim_mean": p.base + p.lat_gradient * (lat - 33.0) + p.offshore_warming * (offshore - 0.5),
        "seasonal_gain": p.seasonal_amplitude * (1.1 - 0.2 * offshore),
        "anomaly_gain": 0.7 + 0.3 * offshore,
        "coastal": _upwelling_exposure(np.stack([g["lon"] for g in geo]))
                   * np.exp(-dist / p.upwelling_scale),
        "coast_fade": np.tanh(dist / p.coast_scale),
        "jet_psi": p.jet_scale * np.tanh(dist / p.jet_scale),  # unit-speed alongshore jet
    }
    fields = {k: v.astype(np.float32) for k, v in fields.items()}
    n = size + 2 * PAD
    nearest = [ndimage.distance_transform_edt(~w, return_indices=True)[1] for w in water]
    source = np.stack([(r * n + iy) * n + ix for r, (iy, ix) in enumerate(nearest)])
    fields.update(water=water, lat=lat, lon=np.stack([g["lon"] for g in geo]),
                  land=np.flatnonzero(~water), land_source=source[~water])
    return fields


def _time_forcing(seed: int, picks: list[int], n_steps: int, n_frames: int, n: int,
                  p: OceanParams) -> dict[str, np.ndarray]:
    """Random and prescribed forcing in time, each region from its own generator."""
    times = START + FRAME * (np.arange(n_steps) - SPINUP)
    shared = _ar1(np.random.default_rng([seed, len(REGIONS)]), n_steps, p.wind_frames)
    rngs = [np.random.default_rng([seed, i]) for i in picks]
    wind = np.stack([0.7 * shared + 0.7 * _ar1(r, n_steps, p.wind_frames) for r in rngs], 1)
    wind = _upwelling_season(times)[:, None] + 0.8 * wind  # (step, region)
    regional = np.stack([_ar1(r, n_steps, 120.0) for r in rngs], 1) * p.regional_anomaly
    diurnal = np.stack([np.clip(1 + 0.5 * _ar1(r, n_frames // 4 + 1, 3.0), 0.2, 2.0)
                        for r in rngs])  # (region, day)
    eddies = [_eddies(r, n_steps, float(n)) for r in rngs]
    basis = _fourier_basis(n).reshape(-1, n * n)
    forcing = np.stack([_ar1(r, n_steps, p.forcing_frames, (len(basis),)) for r in rngs], 1)
    initial = np.stack([r.standard_normal(len(basis)) for r in rngs]) @ basis
    out = {
        "seasonal": _seasonal(times),
        "level": (_low_frequency(times, p)[:, None] + regional)[..., None, None],
        "upwelling_rate": (np.clip(wind - p.upwelling_threshold, 0, None)
                           / p.upwelling_frames)[..., None, None],
        "jet_speed": (p.current_speed + p.jet_speed * wind)[..., None, None],
        "basis": basis,
        "forcing": forcing * (p.forcing_amplitude / np.sqrt(len(basis) / 2)),
        "initial": initial.reshape(-1, n, n) * (p.initial_anomaly / np.sqrt(len(basis) / 2)),
        "diurnal": diurnal,
    }
    out.update({k: np.stack([e[k] for e in eddies], 1) for k in eddies[0]})  # (step, region, slot)
    out = {k: v.astype(np.float32) for k, v in out.items()}
    out["rngs"] = rngs
    return out


def _simulate(static, forcing, n_frames, size, p, return_flow, progress):
    """Step the tracer; returns sst (region, time, y, x) and, if asked, u and v, float32."""
    f32 = np.float32
    n_reg, n = static["water"].shape[:2]
    crop = (slice(None), slice(PAD, PAD + size), slice(PAD, PAD + size))
    sst = np.empty((n_reg, n_frames, size, size), f32)
    flow = (np.empty_like(sst), np.empty_like(sst)) if return_flow else None
    cells = np.arange(n, dtype=f32)

    def climatology(step):
        return (static["clim_mean"] + static["seasonal_gain"] * forcing["seasonal"][step]
                + static["anomaly_gain"] * forcing["level"][step])

    temp = climatology(0) + forcing["initial"]
    steps = range(SPINUP + n_frames)
    report = progress if callable(progress) else None
    if progress is True:
        from tqdm import tqdm
        steps = tqdm(steps, desc="synthetic ocean", unit="frame")
    for step in steps:
        frame = step - SPINUP
        if report is not None and step % PROGRESS_EVERY == 0:
            report(step, SPINUP + n_frames)
        if frame >= 0:
            sst[:, frame] = temp[crop]
        # Streamfunction and flow for step -> step + 1. The exponents are floored: float32
        # denormals would make every later operation crawl.
        sig = forcing["sigma"][step][..., None]  # (region, slot, 1)
        gy = np.exp(np.maximum(-0.5 * ((cells - forcing["cy"][step][..., None]) / sig) ** 2, -30))
        gx = np.exp(np.maximum(-0.5 * ((cells - forcing["cx"][step][..., None]) / sig) ** 2, -30))
        gy *= forcing["amp"][step][..., None]
        psi = np.matmul(gy.transpose(0, 2, 1), gx) * static["coast_fade"]
        psi += forcing["jet_speed"][step] * static["jet_psi"]
        u, v = _velocity(psi)
        if flow is not None and frame >= 0:
            flow[0][:, frame], flow[1][:, frame] = u[crop], v[crop]
        if frame == n_frames - 1:
            break
        temp = advect(temp, u, v)
        target = climatology(step + 1)
        temp += (target - temp) / f32(p.relax_frames)
        rate = np.minimum(forcing["upwelling_rate"][step + 1] * static["coastal"], f32(1))
        upwelled = np.maximum(target - f32(p.upwelling_cooling), f32(p.upwelled_floor))
        temp += rate * (upwelled - temp)
        temp += (forcing["forcing"][step + 1] @ forcing["basis"]).reshape(temp.shape)
        temp.reshape(-1)[static["land"]] = temp.reshape(-1)[static["land_source"]]
    return sst, flow


def _add_skin(sst: np.ndarray, times: np.ndarray, forcing, p: OceanParams) -> None:
    """Add the diurnal cycle and measurement noise to sst (region, time, y, x) in place."""
    hours = (times - times.astype("datetime64[D]")) // np.timedelta64(1, "h")
    shape = np.array([_DIURNAL_SHAPE[int(h)] for h in hours], np.float32)
    day = np.arange(len(times)) // 4
    diurnal = p.diurnal_half_range * shape[None, :] * forcing["diurnal"][:, day]
    sst += diurnal[:, :, None, None]
    for k, rng in enumerate(forcing["rngs"]):
        sst[k] += np.float32(p.noise) * rng.standard_normal(sst.shape[1:], dtype=np.float32)


def generate(seed: int = 0, regions=None, n_frames: int = N_FRAMES, size: int = SIZE,
             return_flow: bool = False, progress: bool | Progress = False) -> xr.Dataset:
    """The synthetic ocean Dataset (see module docstring).

    progress: True for a tqdm bar on stderr, or ``callable(done, total)`` called every
    ``PROGRESS_EVERY`` simulation steps (spin-up included).

    regions: None (all), an int (the first n) or a list of names from ``REGION_NAMES``.
    Returns sst (region, time, y, x) float32 degC NaN on land, mask (region, y, x), lat/lon;
    with ``return_flow`` also u, v (region, time, y, x) float32 cells per frame, the flow that
    carried frame t to t+1 (the last frame's flow is the one that would carry it on).
    """
    if n_frames < 1 or size < 8:
        raise ValueError(f"need n_frames >= 1 and size >= 8, got {n_frames}, {size}")
    p = PARAMS
    picks = _region_indices(regions)
    static = _static_fields(picks, size, p)
    forcing = _time_forcing(seed, picks, SPINUP + n_frames, n_frames, size + 2 * PAD, p)
    with threadpool_limits(1):  # tiny matrix products: BLAS threads only add overhead
        sst, flow = _simulate(static, forcing, n_frames, size, p, return_flow, progress)
    times = frame_times(n_frames)
    _add_skin(sst, times, forcing, p)
    crop = (slice(None), slice(PAD, PAD + size), slice(PAD, PAD + size))
    mask = static["water"][crop]
    sst[~np.broadcast_to(mask[:, None], sst.shape)] = np.nan

    cube = ("region", "time", "y", "x")
    coords = {
        "region": ("region", [REGION_NAMES[i] for i in picks]),
        "time": ("time", times),
        "lat": (("region", "y", "x"), static["lat"][crop],
                {"units": "degrees_north", "standard_name": "latitude"}),
        "lon": (("region", "y", "x"), static["lon"][crop],
                {"units": "degrees_east", "standard_name": "longitude"}),
    }
    data = {
        "sst": (cube, sst, {"units": "degC", "standard_name": "sea_surface_temperature",
                            "long_name": "synthetic sea surface temperature"}),
        "mask": (("region", "y", "x"), mask, {"long_name": "True on water, False on land"}),
    }
    if flow is not None:
        note = "cells per frame; the flow that carries frame t to frame t+1"
        data["u"] = (cube, flow[0], {"units": "1", "long_name": f"eastward (+x) velocity, {note}"})
        data["v"] = (cube, flow[1], {"units": "1", "long_name": f"northward (+y) velocity, {note}"})
    attrs = {"title": "oceanlab synthetic SCB-like ocean", "source": "oceanlab.data.synthetic",
             "seed": seed, "version": VERSION, "cell_degrees": CELL_DEG,
             "Conventions": "CF-1.8"}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def cache_path(seed: int = 0) -> Path:
    """Where ``load_synthetic`` keeps the full default set for ``seed``."""
    return cache_dir() / f"synthetic-seed{seed}-v{VERSION}.nc"


def load_synthetic(seed: int = 0, progress: bool | Progress = False) -> xr.Dataset:
    """The full default set (10 regions, 3104 frames, 50x50), generated once then cached
    (progress: as for ``generate``, while generating)."""
    path = cache_path(seed)
    if not path.exists():
        ocean = generate(seed=seed, progress=progress)
        with atomic.atomic_path(path) as tmp:
            ocean.to_netcdf(tmp, engine="h5netcdf")
        return ocean
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        ocean = ds.load()
    return ocean
