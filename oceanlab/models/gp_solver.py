"""The exact GP of one init (paper sec. VI-A and eq. 18): kernel, solvers, likelihood, forecast.

Two variance flavours share one fit:

- ``gp``: the GP predictive variance of an *observation*, latent variance plus noise,
  ``sf2 - k*^T (K + sn2 I)^-1 k* + sn2`` (what scikit-learn's ``predict(return_std=True)``
  returns with a ``WhiteKernel``). Truth carries the noise too, so this is the honest band.
- ``gp-iv``: interpolation variance (eq. 18), ``V = sum_i w_i (z_i - mu(x*))^2`` with
  ``w = (K + sn2 I)^-1 k*``, clipped at 0; std = sqrt(V).

Exact solver: the training points are (10 times) x (present sample cells), so
``K = Kt (x) Ks`` whatever the land mask, and ``Ks = Ky (x) Kx`` when no sample is on land.
``(K + sn2 I)^-1 = Q diag(1 / (lam_t (x) lam_s + sn2)) Q^T`` from the eigendecompositions of
the factors (each 1-D factor on the full grid, the spatial factor directly with land), and the
queries are Kronecker-structured too (query times x query cells), so mean, variance and
interpolation variance are small matrix products instead of a 25,000 x 1,000 dense solve.
Histories whose missing points are not the same in every frame (data gaps) fall back to an
exact dense Cholesky on the present points.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits  # ships with scikit-learn

from oceanlab.constants import DEFAULT_LEADS
from oceanlab.data.videos import Video

HISTORY = 10  # frames t-9..t, the last observed frame included
STEP = 5  # sample every fifth row and column
_LOG_2PI = np.log(2.0 * np.pi)
_INIT_CHUNK = 32  # inits per batched contraction (bounds memory to a few tens of MB)


@dataclass(frozen=True)
class GPParams:
    """Hyperparameters of the squared-exponential ARD kernel plus white noise.

    signal_var, noise_var: degC^2; length_t: frames; length_y, length_x: cells.
    """

    signal_var: float = 1.0
    length_t: float = 5.0
    length_y: float = 5.0
    length_x: float = 5.0
    noise_var: float = 0.01

    def to_log(self) -> np.ndarray:
        return np.log([self.signal_var, self.length_t, self.length_y, self.length_x,
                       self.noise_var])

    @classmethod
    def from_log(cls, log_params: np.ndarray) -> GPParams:
        return cls(*(float(v) for v in np.exp(log_params)))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, config: dict) -> GPParams:
        """Build from a config dict; extra keys (fit metadata) are ignored."""
        return cls(**{f.name: float(config[f.name]) for f in fields(cls)})


# Bounds of the log-parameters in the maximum-likelihood fit (same order as ``to_log``).
_LOG_BOUNDS = np.log([(1e-4, 1e3), (0.3, 200.0), (0.3, 200.0), (0.3, 200.0), (1e-6, 1e1)])


def sample_step(n: int, min_samples: int = 0) -> int:
    """The step between sampled cells on an axis of ``n`` cells: ``STEP`` (the paper's every
    fifth cell) when ``min_samples`` is 0, else the largest step up to ``STEP`` that keeps at
    least ``min_samples`` cells on the axis (1, every cell, on an axis shorter than that)."""
    if min_samples <= 0:
        return STEP
    return max(1, min(STEP, n // min_samples))


def sample_index(n: int, min_samples: int = 0) -> np.ndarray:
    """Rows (or columns) the GP samples on an axis of ``n`` cells: every ``sample_step``-th,
    centred."""
    step = sample_step(n, min_samples)
    return np.arange(step // 2, n, step)


def _se(a: np.ndarray, b: np.ndarray, length: float) -> np.ndarray:
    """Unit-variance squared-exponential kernel matrix between 1-D coordinates a and b."""
    d = (a[:, None] - b[None, :]) / length
    return np.exp(-0.5 * d * d)


def _se_space(a_yx: np.ndarray, b_yx: np.ndarray, params: GPParams) -> np.ndarray:
    """Unit-variance spatial kernel between cells a_yx (p, 2) and b_yx (q, 2)."""
    return (_se(a_yx[:, 0], b_yx[:, 0], params.length_y)
            * _se(a_yx[:, 1], b_yx[:, 1], params.length_x))


def _train_times() -> np.ndarray:
    """Times of the history frames relative to the init: -9..0 (frames)."""
    return np.arange(1 - HISTORY, 1, dtype=np.float64)


@dataclass
class _KronSolver:
    """(K + sn2 I)^-1 for points = history times x spatial points, K = sf2 Kt (x) Ks.

    qt: (10, 10) and qs: (m, m) eigenvectors; inv: (10, m) = 1 / (lam_t lam_s + sn2).
    On the full grid qs = qy (x) qx and ``grid_eig`` keeps (rows, cols, qy, qx).
    """

    qt: np.ndarray
    qs: np.ndarray
    inv: np.ndarray
    logdet: float
    grid_eig: tuple[np.ndarray, ...] | None = None

    @classmethod
    def build(cls, params: GPParams, space_yx: np.ndarray,
              grid: tuple[np.ndarray, np.ndarray] | None) -> _KronSolver:
        """``grid`` = (rows, cols) when space_yx is their full product (row-major): then the
        spatial factor is itself Ky (x) Kx and is diagonalised from the 1-D factors."""
        t = _train_times()
        lam_t, qt = np.linalg.eigh(params.signal_var * _se(t, t, params.length_t))
        if grid is None:
            lam_s, qs = np.linalg.eigh(_se_space(space_yx, space_yx, params))
        else:
            rows, cols = (g.astype(np.float64) for g in grid)
            lam_y, qy = np.linalg.eigh(_se(rows, rows, params.length_y))
            lam_x, qx = np.linalg.eigh(_se(cols, cols, params.length_x))
            lam_s, qs = np.kron(lam_y, lam_x), np.kron(qy, qx)
        lam = np.clip(lam_t, 0, None)[:, None] * np.clip(lam_s, 0, None)[None, :]
        lam += params.noise_var
        grid_eig = None if grid is None else (rows, cols, qy, qx)
        return cls(qt, qs, 1.0 / lam, float(np.log(lam).sum()), grid_eig)

    def space_projection(self, params: GPParams, space_yx: np.ndarray,
                         query_yx: np.ndarray) -> np.ndarray:
        """k_s(query, space) qs: (q, m); from the 1-D factors on the full grid."""
        if self.grid_eig is None:
            return _se_space(query_yx, space_yx, params) @ self.qs
        rows, cols, qy, qx = self.grid_eig
        by = _se(query_yx[:, 0], rows, params.length_y) @ qy
        bx = _se(query_yx[:, 1], cols, params.length_x) @ qx
        return (by[:, :, None] * bx[:, None, :]).reshape(len(query_yx), -1)

    def project(self, targets: np.ndarray) -> np.ndarray:
        """Q^T y for targets (batch, 10, m), as two plain matrix products."""
        n_batch, n_t, m = targets.shape
        by_space = (targets.reshape(-1, m) @ self.qs).reshape(n_batch, n_t, m)
        return np.einsum("ts,bsm->btm", self.qt.T, by_space)

    def project_solve(self, targets: np.ndarray) -> np.ndarray:
        """Q^T (K + sn2 I)^-1 y for targets (batch, 10, m): the weights in the eigenbasis."""
        return self.project(targets) * self.inv

    def log_marginal(self, targets: np.ndarray) -> float:
        """Summed log marginal likelihood of a batch of targets (batch, 10, m)."""
        projected = self.project(targets)
        quad = float(np.sum(projected * projected * self.inv))
        n_batch, n_points = targets.shape[0], targets[0].size
        return -0.5 * (quad + n_batch * (self.logdet + n_points * _LOG_2PI))


def _kron_predict(params: GPParams, targets: np.ndarray, space_yx: np.ndarray,
                  grid: tuple[np.ndarray, np.ndarray] | None, query_yx: np.ndarray,
                  leads: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, GP variance and interpolation variance on the Kronecker path.

    targets: (batch, 10, m) on history times x space_yx. Returns mean (batch, L, q) of the
    target, observation variance (L, q) and interpolation variance (batch, L, q).
    """
    solver = _KronSolver.build(params, space_yx, grid)
    lead_t = np.arange(1, leads + 1, dtype=np.float64)
    a = (params.signal_var * _se(lead_t, _train_times(), params.length_t)) @ solver.qt
    b_t = np.ascontiguousarray(solver.space_projection(params, space_yx, query_yx).T)  # (m, q)
    explained = (a * a) @ solver.inv @ (b_t * b_t)  # k*^T (K + sn2 I)^-1 k*, (L, q)
    var_gp = np.clip(params.signal_var - explained, 0, None) + params.noise_var
    # k*^T (K + sn2 I)^-1 y for y = z, z^2 and 1 in one product: (3 batch + 1, L, q)
    n = len(targets)
    rhs = np.concatenate([targets, targets * targets, np.ones_like(targets[:1])])
    by_time = np.einsum("lt,btm->blm", a, solver.project_solve(rhs))
    applied = (by_time.reshape(-1, b_t.shape[0]) @ b_t).reshape(len(rhs), leads, -1)
    mean, mean_of_squares, weight_sum = applied[:n], applied[n:2 * n], applied[2 * n]
    var_iv = mean_of_squares - 2 * mean * mean + mean * mean * weight_sum
    return mean, var_gp, np.clip(var_iv, 0, None)


def _dense_points(present: np.ndarray, sample_yx: np.ndarray) -> np.ndarray:
    """(n, 3) (t, y, x) coordinates of present points; present is (10, m_all) bool."""
    t_idx, s_idx = np.nonzero(present)
    return np.column_stack([_train_times()[t_idx], sample_yx[s_idx]])


def _dense_kernel(params: GPParams, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Kernel between (t, y, x) points a (p, 3) and b (q, 3), without noise."""
    return params.signal_var * _se(a[:, 0], b[:, 0], params.length_t) * \
        _se_space(a[:, 1:], b[:, 1:], params)


def _dense_log_marginal(params: GPParams, points: np.ndarray, targets: np.ndarray) -> float:
    """Summed log marginal likelihood of targets (batch, n) at points (n, 3), by Cholesky."""
    k = _dense_kernel(params, points, points) + params.noise_var * np.eye(len(points))
    factor = cho_factor(k, lower=True)
    quad = float(np.sum(targets.T * cho_solve(factor, targets.T)))
    logdet = 2.0 * float(np.log(np.diag(factor[0])).sum())
    return -0.5 * (quad + targets.shape[0] * (logdet + len(points) * _LOG_2PI))


def _dense_predict(params: GPParams, targets: np.ndarray, points: np.ndarray,
                   query_yx: np.ndarray, leads: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact dense fallback: like ``_kron_predict`` with targets (batch, n) at points (n, 3)."""
    k = _dense_kernel(params, points, points) + params.noise_var * np.eye(len(points))
    factor = cho_factor(k, lower=True)
    space = _se_space(query_yx, points[:, 1:], params)  # (q, n)
    shape = (targets.shape[0], leads, len(query_yx))
    mean, var_iv = np.empty(shape), np.empty(shape)
    var_gp = np.empty(shape[1:])
    for lead in range(1, leads + 1):
        k_star = params.signal_var * _se(np.array([float(lead)]), points[:, 0],
                                         params.length_t) * space  # (q, n)
        weights = cho_solve(factor, k_star.T)  # (n, q)
        explained = np.sum(k_star.T * weights, axis=0)
        var_gp[lead - 1] = np.clip(params.signal_var - explained, 0, None) + params.noise_var
        mu = targets @ weights
        mean[:, lead - 1] = mu
        var_iv[:, lead - 1] = ((targets * targets) @ weights - 2 * mu * mu
                               + mu * mu * weights.sum(axis=0))
    return mean, var_gp, np.clip(var_iv, 0, None)


@dataclass
class History:
    """The GP training data of one video for many inits.

    values: (init, 10, m_all) sampled history in degC (NaN where missing); m_all = all sample
    cells of the grid, row-major; sample_yx: (m_all, 2) their cell coordinates.
    """

    values: np.ndarray
    sample_yx: np.ndarray
    grid: tuple[np.ndarray, np.ndarray]

    @classmethod
    def gather(cls, frames: np.ndarray, inits: np.ndarray, min_samples: int = 0) -> History:
        """Sample frames (time, y, x) for inits (``sample_index`` with ``min_samples``); only
        frames init-9..init are read."""
        rows = sample_index(frames.shape[1], min_samples)
        cols = sample_index(frames.shape[2], min_samples)
        sampled = frames[:, rows][:, :, cols].reshape(frames.shape[0], -1)
        window = inits[:, None] + np.arange(1 - HISTORY, 1)[None, :]
        yy, xx = np.meshgrid(rows, cols, indexing="ij")
        sample_yx = np.column_stack([yy.ravel(), xx.ravel()]).astype(np.float64)
        return cls(sampled[window].astype(np.float64), sample_yx, (rows, cols))

    def groups(self) -> list[np.ndarray]:
        """Positions of inits that share one pattern of present points."""
        patterns: dict[bytes, list[int]] = {}
        for position, present in enumerate(np.isfinite(self.values)):
            patterns.setdefault(present.tobytes(), []).append(position)
        return [np.array(positions) for positions in patterns.values()]


def centred(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Targets (value minus the mean of the present points of each init) and those means."""
    offset = np.nanmean(values.reshape(len(values), -1), axis=1)
    return values - offset[:, None, None], offset


def _predict_group(params: GPParams, history: History, positions: np.ndarray,
                   query_yx: np.ndarray, leads: int):
    """Predict inits (positions into history) that share a pattern of present points.

    Returns mean in degC (batch, L, q), GP variance (L, q), interpolation variance (batch, L, q).
    """
    values = history.values[positions]
    present = np.isfinite(values[0])  # (10, m_all)
    if not present.any():
        raise ValueError("the GP has no water sample point in its history (every fifth cell "
                         "is land or missing)")
    targets, offset = centred(values)
    space = present[0]
    if (present == space[None, :]).all():  # same cells in every frame: Kronecker path
        grid = history.grid if space.all() else None
        mean, var_gp, var_iv = _kron_predict(params, targets[:, :, space],
                                             history.sample_yx[space], grid, query_yx, leads)
    else:
        points = _dense_points(present, history.sample_yx)
        mean, var_gp, var_iv = _dense_predict(params, targets[:, present], points,
                                              query_yx, leads)
    return mean + offset[:, None, None], var_gp, var_iv


def _group_log_marginal(params: GPParams, values: np.ndarray, sample_yx: np.ndarray,
                        grid: tuple[np.ndarray, np.ndarray]) -> float:
    """Summed log marginal likelihood of a batch of histories sharing one pattern."""
    targets, _ = centred(values)
    present = np.isfinite(values[0])
    space = present[0]
    if (present == space[None, :]).all():
        solver = _KronSolver.build(params, sample_yx[space], grid if space.all() else None)
        return solver.log_marginal(targets[:, :, space])
    return _dense_log_marginal(params, _dense_points(present, sample_yx), targets[:, present])


def log_marginal_likelihood(params: GPParams, video: Video, inits: np.ndarray,
                            min_samples: int = 0) -> float:
    """Summed log marginal likelihood of the GP histories of ``inits`` (nats)."""
    history = History.gather(video.frames, np.asarray(inits, dtype=np.int64), min_samples)
    return sum(_group_log_marginal(params, history.values[positions], history.sample_yx,
                                   history.grid) for positions in history.groups())


def maximise_likelihood(batches: list[tuple[np.ndarray, np.ndarray, tuple]],
                         start: GPParams) -> tuple[GPParams, float]:
    """Maximise the summed log marginal likelihood over batches (values, sample_yx, grid).

    Optimises log-parameters with L-BFGS-B. Returns the parameters and the mean log
    likelihood per point.
    """
    n_points = sum(int(np.isfinite(v).sum()) for v, _, _ in batches)

    def loss(log_params):
        params = GPParams.from_log(log_params)
        total = sum(_group_log_marginal(params, v, s, g) for v, s, g in batches)
        return -total / n_points

    start_log = np.clip(start.to_log(), _LOG_BOUNDS[:, 0], _LOG_BOUNDS[:, 1])
    with threadpool_limits(1):  # many tiny eigh calls: threads only add overhead
        result = minimize(loss, start_log, method="L-BFGS-B", bounds=_LOG_BOUNDS,
                          options={"maxiter": 200})
    return GPParams.from_log(result.x), float(-result.fun)



def predict_both(params: GPParams, video: Video, inits: np.ndarray,
                 leads: int = DEFAULT_LEADS, refit: bool = False, min_samples: int = 0
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The GP core in float64: mean, GP std and interpolation std, each (init, lead, y, x)
    in degC, NaN on land. Uses frames init-9..init of each init only, sampled as
    ``sample_index`` with ``min_samples``."""
    inits = np.asarray(inits, dtype=np.int64)
    if inits.ndim != 1 or inits.size == 0:
        raise ValueError("inits must be a non-empty 1-D array of frame indices")
    if inits.min() < HISTORY - 1 or inits.max() >= video.n_frames:
        raise ValueError(f"GP inits must lie in {HISTORY - 1}..{video.n_frames - 1} "
                         f"(it uses frames init-{HISTORY - 1}..init)")
    if leads < 1:
        raise ValueError(f"leads must be >= 1, got {leads}")
    ny, nx = video.mask.shape
    water = np.flatnonzero(video.mask.ravel())
    query_yx = np.column_stack(np.unravel_index(water, (ny, nx))).astype(np.float64)
    history = History.gather(video.frames, inits, min_samples)
    mean_water = np.empty((len(inits), leads, len(water)))
    var_gp_water, var_iv_water = np.empty_like(mean_water), np.empty_like(mean_water)
    for group in history.groups():
        step = 1 if refit else _INIT_CHUNK
        for lo in range(0, len(group), step):
            positions = group[lo:lo + step]
            fitted = params
            if refit:
                batch = [(history.values[positions], history.sample_yx, history.grid)]
                fitted, _ = maximise_likelihood(batch, params)
            mu, var_gp, var_iv = _predict_group(fitted, history, positions, query_yx, leads)
            mean_water[positions], var_gp_water[positions] = mu, var_gp[None]
            var_iv_water[positions] = var_iv
    mean, std_gp, std_iv = (np.full((len(inits), leads, ny * nx), np.nan) for _ in range(3))
    mean[..., water] = mean_water
    std_gp[..., water] = np.sqrt(var_gp_water)
    std_iv[..., water] = np.sqrt(var_iv_water)
    shape = (len(inits), leads, ny, nx)
    return mean.reshape(shape), std_gp.reshape(shape), std_iv.reshape(shape)
