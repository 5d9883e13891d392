"""The whole mission planned on the truth: a strong perfect-knowledge yardstick.

The paper's perfect knowledge replans 10 steps ahead on the true frames at every step
(receding horizon, ``planning.mission``), so it is myopic: it cannot see a band more than 10
cells away, nor give up a few cells now for a richer patch later, and a forecast glider can
outscore it. ``WholeMissionPlanner`` plans all ``end - first`` steps at once on the true
in-band indicator ``hits`` (``mission_hits``): step ``k`` (1-based) scores 1 when it lands on a
cell not visited before whose truth at frame ``first + k`` is in the band (eq. 1).

1. A beam search over whole-mission paths: a state is a position and the set of cells visited
   (a bitset), ranked by its score so far plus an optimistic look-ahead over the next
   ``horizon`` steps (``_lookahead``: the in-band cells not yet visited within reach of the
   steps, counted at most once per cell and once per step), then by the score itself, then by
   the fewest steps to any in-band cell ignoring the visits (``steps_to_band``, which steers
   where nothing is in sight), then at random. Paths that reach the same cell with the same
   visited set are merged, and at most ``per_cell`` states share a cell (diversity).
2. Iterated improvement (``_improve``): windows of ``window`` steps along the best path (and
   along each ``seeds`` path, e.g. the receding-horizon glider's own) are replaced by the exact
   best sub-path between the same end cells (a branch and bound that accounts exactly for what
   the rest of the path scores), sweep after sweep until no window improves.

The result is a legal path with its exact score: a lower bound on the mission's optimum that
is never below a seed's score. Exact dynamic programming over the whole mission is out of
reach ("visited" makes the reward depend on the whole path); on small missions where the
optimum can be enumerated (``mission_optimum``, by ``exhaustive``'s branch and bound over
every path) ``benchmarks/bench_whole_mission.py`` measures how close it comes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from oceanlab.planning.exhaustive import _best_path, bound_table
from oceanlab.planning.reward import in_band
from oceanlab.planning.world import MOVES, check_path, check_start

DEFAULT_WIDTH = 1024
DEFAULT_PER_CELL = 8
DEFAULT_HORIZON = 24
DEFAULT_WINDOW = 10
MAX_HORIZON = 63  # the look-ahead is one uint64 bitmask of steps
FAR = 511  # "no in-band cell reachable" for steps_to_band


def mission_hits(frames: np.ndarray, water: np.ndarray, tmin: float, tmax: float, first: int,
                 end: int) -> np.ndarray:
    """(end - first, y, x) bool: step ``k`` (index ``k - 1``) lands in the band at ``(y, x)``,
    i.e. the truth ``frames[first + k]`` (frame, y, x) degC is in [tmin, tmax] on water."""
    if not 0 <= first < end < len(frames):
        raise ValueError(f"need 0 <= first < end < {len(frames)} frames, got first={first}, "
                         f"end={end}")
    return in_band(frames[first + 1:end + 1], tmin, tmax) & np.asarray(water, dtype=bool)[None]


def path_scores(hits: np.ndarray, path: np.ndarray) -> np.ndarray:
    """(steps,) int64 0/1 score of each step of ``path`` (steps + 1, 2) under ``hits`` (steps,
    y, x): 1 on a cell not visited before (the start counts as visited) that ``hits``."""
    path = np.asarray(path, dtype=np.int64)
    seen = {tuple(path[0])}
    out = np.zeros(len(path) - 1, dtype=np.int64)
    for k in range(1, len(path)):
        cell = (int(path[k, 0]), int(path[k, 1]))
        out[k - 1] = int(cell not in seen and bool(hits[k - 1][cell]))
        seen.add(cell)
    return out


def mission_optimum(hits: np.ndarray, water: np.ndarray, start, incumbent: int = -1,
                    max_nodes: int = 0) -> tuple[int, np.ndarray | None, bool]:
    """The exact optimum of a mission by branch and bound over every path of ``len(hits)``
    moves (``exhaustive``'s search, undiscounted): (score, path (steps + 1, 2), proven).

    incumbent: a score already reached (e.g. the yardstick's); only better paths are searched,
    and path is None when none beats it. max_nodes > 0 stops the search after that many moves
    tried: proven is then False and the score only a lower bound. Up to ``4**steps`` paths:
    exact on short missions, and on long ones where the bound prunes well.
    """
    hits, water, (sy, sx) = _check(hits, water, start)
    steps = len(hits)
    order = np.tile(np.arange(4), (steps, 1))
    best, path, _, proven = _best_path(hits.astype(np.float32), water, np.zeros_like(water),
                                       sy, sx, steps, 1.0, MOVES, order, True,
                                       float(incumbent), int(max_nodes))
    score = int(round(best))
    return max(score, incumbent), (path if score > incumbent else None), bool(proven)


@dataclass
class WholePlan:
    """A whole mission planned on the truth.

    path: (steps + 1, 2) int64 cells, ``path[0]`` the start; scores: (steps,) 0/1 per step;
    info: ``beam_score`` (the beam search's path), ``seed_scores`` (each seed path's), and
    ``sweeps`` (improvement sweeps run).
    """

    path: np.ndarray
    scores: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def total_score(self) -> int:
        return int(self.scores.sum())


@dataclass(frozen=True)
class WholeMissionPlanner:
    """Beam search over whole-mission paths on the truth, then window improvement (see the
    module). width: states kept per step; per_cell: at most this many of them on one cell;
    horizon: steps of the optimistic look-ahead (1..63); window: steps re-optimised exactly
    at a time (0: no improvement); seed: the random tie-breaks."""

    width: int = DEFAULT_WIDTH
    per_cell: int = DEFAULT_PER_CELL
    horizon: int = DEFAULT_HORIZON
    window: int = DEFAULT_WINDOW
    seed: int = 0

    def __post_init__(self):
        if self.width < 1 or self.per_cell < 1:
            raise ValueError(f"width and per_cell must be >= 1, got {self.width}, "
                             f"{self.per_cell}")
        if not 1 <= self.horizon <= MAX_HORIZON:
            raise ValueError(f"horizon must be in 1..{MAX_HORIZON}, got {self.horizon}")
        if self.window < 0:
            raise ValueError(f"window must be >= 0, got {self.window}")

    def plan(self, hits: np.ndarray, water: np.ndarray, start, seeds=()) -> WholePlan:
        """The best path found from ``start`` over ``len(hits)`` steps. hits: (steps, y, x)
        bool (``mission_hits``); water: (y, x) bool; seeds: paths (steps + 1, 2) from
        ``start`` to improve as well (the result scores at least as much as each)."""
        hits, water, (sy, sx) = _check(hits, water, start)
        steps = len(hits)
        seeds = [np.asarray(s, dtype=np.int64) for s in seeds]
        for s in seeds:
            if s.shape != (steps + 1, 2) or tuple(s[0]) != (sy, sx):
                raise ValueError(f"a seed path must be ({steps + 1}, 2) from {(sy, sx)}, got "
                                 f"shape {s.shape} from {tuple(s[0]) if len(s) else None}")
            check_path(s, water)
        ahead = _ahead_bits(hits, self.horizon)
        allowed = _allowed_bits(self.horizon)
        far = steps_to_band(hits, water)
        zobrist = np.random.default_rng(self.seed).integers(
            0, np.iinfo(np.int64).max, water.size, dtype=np.int64).astype(np.uint64)
        beam = _beam_search(hits, water, sy, sx, self.width, self.per_cell, self.horizon,
                            ahead, allowed, far, zobrist, MOVES, self.seed)
        candidates = [beam, *seeds]
        info = {"beam_score": int(path_scores(hits, beam).sum()),
                "seed_scores": [int(path_scores(hits, s).sum()) for s in seeds], "sweeps": 0}
        best, best_score = beam, -1
        for path in candidates:
            path = path.copy()
            if self.window > 0:
                info["sweeps"] += int(_improve(hits, water, path, self.window, MOVES))
            score = int(path_scores(hits, path).sum())
            if score > best_score:
                best, best_score = path, score
        check_path(best, water)
        return WholePlan(path=best, scores=path_scores(hits, best), info=info)


def steps_to_band(hits: np.ndarray, water: np.ndarray) -> np.ndarray:
    """(steps + 1, y, x) int64: after ``k`` moves at ``(y, x)``, the fewest further moves that
    land on an in-band cell (``hits``), around land but ignoring visits; ``FAR`` if none."""
    return _steps_to_band(np.ascontiguousarray(hits), water, MOVES)


def _check(hits, water, start):
    water = np.asarray(water, dtype=bool)
    hits = np.asarray(hits, dtype=bool)
    if water.ndim != 2 or hits.ndim != 3 or hits.shape[1:] != water.shape:
        raise ValueError(f"hits must be (steps, y, x) over the water's {water.shape} grid, got "
                         f"{hits.shape}")
    if len(hits) < 1:
        raise ValueError("a mission needs at least one step")
    return np.ascontiguousarray(hits & water[None]), water, check_start(water, start)


def _ahead_bits(hits: np.ndarray, horizon: int) -> np.ndarray:
    """(steps + 1, y, x) uint64: bit ``j - 1`` of ``[k, y, x]`` is set when step ``k + j``
    (j = 1..horizon) lands in the band at (y, x)."""
    steps = len(hits)
    out = np.zeros((steps + 1,) + hits.shape[1:], dtype=np.uint64)
    mask = np.uint64((1 << horizon) - 1)
    for k in range(steps - 1, -1, -1):
        out[k] = ((out[k + 1] << np.uint64(1)) | hits[k].astype(np.uint64)) & mask
    return out


def _allowed_bits(horizon: int) -> np.ndarray:
    """(horizon + 1,) uint64: bit ``j - 1`` of entry ``d`` is set when a cell ``d`` moves
    away can be landed on at step ``j`` (j >= d of the same parity, j <= horizon)."""
    out = np.zeros(horizon + 1, dtype=np.uint64)
    for d in range(1, horizon + 1):
        out[d] = sum(1 << (j - 1) for j in range(d, horizon + 1, 2))
    return out


@numba.njit(cache=True)
def _steps_to_band(hits, water, moves):  # pragma: no cover (numba)
    steps, ny, nx = hits.shape
    far = np.full((steps + 1, ny, nx), FAR, np.int64)
    for k in range(steps - 1, -1, -1):
        for y in range(ny):
            for x in range(nx):
                best = FAR
                for a in range(4):
                    yy, xx = y + moves[a, 0], x + moves[a, 1]
                    if yy < 0 or yy >= ny or xx < 0 or xx >= nx or not water[yy, xx]:
                        continue
                    d = 1 if hits[k, yy, xx] else min(FAR, 1 + far[k + 1, yy, xx])
                    best = min(best, d)
                far[k, y, x] = best
    return far


@numba.njit(cache=True)
def _popcount(v):  # pragma: no cover (numba)
    v = v - ((v >> np.uint64(1)) & np.uint64(0x5555555555555555))
    v = (v & np.uint64(0x3333333333333333)) + ((v >> np.uint64(2)) & np.uint64(0x3333333333333333))
    v = (v + (v >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return int((v * np.uint64(0x0101010101010101)) >> np.uint64(56))


@numba.njit(cache=True)
def _is_set(words, idx):  # pragma: no cover (numba)
    return (words[idx >> 6] >> np.uint64(idx & 63)) & np.uint64(1) != np.uint64(0)


@numba.njit(cache=True)
def _lookahead(ahead_k, words, y, x, allowed, radius):  # pragma: no cover (numba)
    """Optimistic in-band score of the next ``radius`` steps from (y, x): over the cells not in
    ``words`` (the visited bitset) within reach, min(steps at which one can be landed on in
    band, cells that can be)."""
    ny, nx = ahead_k.shape
    union = np.uint64(0)
    cells = 0
    for dy in range(-radius, radius + 1):
        yy = y + dy
        if yy < 0 or yy >= ny:
            continue
        rest = radius - abs(dy)
        for dx in range(-rest, rest + 1):
            xx = x + dx
            if xx < 0 or xx >= nx or (dy == 0 and dx == 0):
                continue
            m = ahead_k[yy, xx] & allowed[abs(dy) + abs(dx)]
            if m == np.uint64(0) or _is_set(words, yy * nx + xx):
                continue
            union |= m
            cells += 1
    return min(_popcount(union), cells)


@numba.njit(cache=True)
def _beam_search(hits, water, sy, sx, width, per_cell, horizon, ahead, allowed, far, zobrist,
                 moves, seed):  # pragma: no cover (numba)
    """The best whole-mission path (steps + 1, 2) of a beam search (see the module)."""
    np.random.seed(seed)  # noqa: NPY002 (numba)
    steps, ny, nx = hits.shape
    n_words = (ny * nx + 63) // 64
    visited = np.zeros((width, n_words), np.uint64)
    next_visited = np.zeros((width, n_words), np.uint64)
    score = np.zeros(width, np.int64)
    digest = np.zeros(width, np.uint64)
    cy = np.zeros((steps + 1, width), np.int64)
    cx = np.zeros((steps + 1, width), np.int64)
    parent = np.zeros((steps + 1, width), np.int64)
    n_cand = 4 * width
    c_parent = np.zeros(n_cand, np.int64)
    c_y = np.zeros(n_cand, np.int64)
    c_x = np.zeros(n_cand, np.int64)
    c_score = np.zeros(n_cand, np.int64)
    c_digest = np.zeros(n_cand, np.uint64)
    c_fresh = np.zeros(n_cand, np.bool_)
    c_key = np.zeros(n_cand, np.float64)
    slots = np.zeros((ny, nx), np.int64)
    slot_digest = np.zeros((ny, nx, per_cell), np.uint64)
    start = sy * nx + sx
    visited[0, start >> 6] |= np.uint64(1) << np.uint64(start & 63)
    digest[0] = zobrist[start]
    cy[0, 0], cx[0, 0] = sy, sx
    n = 1
    for k in range(steps):
        m = 0
        for i in range(n):
            y0, x0 = cy[k, i], cx[k, i]
            moved = False
            for a in range(5):
                if a < 4:
                    y, x = y0 + moves[a, 0], x0 + moves[a, 1]
                    if y < 0 or y >= ny or x < 0 or x >= nx or not water[y, x]:
                        continue
                    moved = True
                elif moved:
                    break
                else:  # walled in: stay
                    y, x = y0, x0
                idx = y * nx + x
                fresh = not _is_set(visited[i], idx)
                s = score[i] + (1 if fresh and hits[k, y, x] else 0)
                look = _lookahead(ahead[k + 1], visited[i], y, x, allowed, horizon)
                c_parent[m], c_y[m], c_x[m], c_score[m], c_fresh[m] = i, y, x, s, fresh
                c_digest[m] = digest[i] ^ zobrist[idx] if fresh else digest[i]
                c_key[m] = (((s + look) * 512 + s) * 512 + (FAR - far[k + 1, y, x])
                            + np.random.random())  # noqa: NPY002 (numba)
                m += 1
        order = np.argsort(-c_key[:m])
        kept = 0
        for j in order:
            y, x = c_y[j], c_x[j]
            used = slots[y, x]
            if used >= per_cell:
                continue
            same = False
            for q in range(used):
                if slot_digest[y, x, q] == c_digest[j]:
                    same = True
                    break
            if same:
                continue
            slot_digest[y, x, used] = c_digest[j]
            slots[y, x] = used + 1
            next_visited[kept] = visited[c_parent[j]]
            if c_fresh[j]:
                idx = y * nx + x
                next_visited[kept, idx >> 6] |= np.uint64(1) << np.uint64(idx & 63)
            score[kept], digest[kept] = c_score[j], c_digest[j]
            parent[k + 1, kept], cy[k + 1, kept], cx[k + 1, kept] = c_parent[j], y, x
            kept += 1
            if kept == width:
                break
        for i in range(kept):
            slots[cy[k + 1, i], cx[k + 1, i]] = 0
        visited, next_visited = next_visited, visited
        n = kept
    best = 0
    for i in range(1, n):
        if score[i] > score[best]:
            best = i
    path = np.empty((steps + 1, 2), np.int64)
    i = best
    for k in range(steps, -1, -1):
        path[k, 0], path[k, 1] = cy[k, i], cx[k, i]
        i = parent[k, i]
    return path


@numba.njit(cache=True)
def _improve(hits, water, path, window, moves):  # pragma: no cover (numba)
    """Replace windows of ``path`` (in place) by exact best sub-paths until none improves;
    returns the number of sweeps."""
    steps = path.shape[0] - 1
    for k in range(1, steps + 1):  # a walled-in start stays put: nothing to improve
        if path[k, 0] == path[k - 1, 0] and path[k, 1] == path[k - 1, 1]:
            return 0
    stride = max(1, window // 2)
    sweeps = 0
    improved = True
    while improved:
        improved = False
        sweeps += 1
        a = 0
        while a < steps:
            b = min(a + window, steps)
            if _improve_window(hits, water, path, a, b, moves):
                improved = True
            if b == steps:
                break
            a += stride
    return sweeps


@numba.njit(cache=True)
def _improve_window(hits, water, path, a, b, moves):  # pragma: no cover (numba)
    """The best replacement of steps ``a + 1..b`` of ``path`` (ending on ``path[b]`` unless
    ``b`` is the last step), by branch and bound on the exact change of the whole path's
    score; writes it in place and returns True when it scores strictly more."""
    steps = path.shape[0] - 1
    ny, nx = water.shape
    depth = b - a
    fixed_end = b < steps
    prefix = np.zeros((ny, nx), np.bool_)
    for t in range(a + 1):
        prefix[path[t, 0], path[t, 1]] = True
    later_hit = np.zeros((ny, nx), np.bool_)  # the rest of the path scores here (first visit)
    later_seen = np.zeros((ny, nx), np.bool_)
    for t in range(b + 1, steps + 1):
        y, x = path[t, 0], path[t, 1]
        if not later_seen[y, x]:
            later_seen[y, x] = True
            later_hit[y, x] = hits[t - 1, y, x] and not prefix[y, x]
    gain = np.zeros((depth, ny, nx), np.float32)  # change of the whole score per landing
    for j in range(depth):
        for y in range(ny):
            for x in range(nx):
                if not prefix[y, x]:
                    gain[j, y, x] = (1.0 if hits[a + j, y, x] else 0.0) - (
                        1.0 if later_hit[y, x] else 0.0)
    bound = bound_table(np.maximum(gain, np.float32(0.0)), prefix, depth, 1.0)
    count = np.zeros((ny, nx), np.int64)
    best = 0.0
    for t in range(a + 1, b + 1):  # the current window's value
        y, x = path[t, 0], path[t, 1]
        if count[y, x] == 0:
            best += gain[t - a - 1, y, x]
        count[y, x] += 1
    count[:, :] = 0
    ey, ex = path[b, 0], path[b, 1]
    ys = np.empty(depth + 1, np.int64)
    xs = np.empty(depth + 1, np.int64)
    acc = np.zeros(depth + 1, np.float64)
    next_action = np.zeros(depth + 1, np.int64)
    found = False
    best_y = np.empty(depth + 1, np.int64)
    best_x = np.empty(depth + 1, np.int64)
    ys[0], xs[0] = path[a, 0], path[a, 1]
    d = 0
    while True:
        if d == depth:
            if acc[d] > best + 1e-9 and (not fixed_end or (ys[d] == ey and xs[d] == ex)):
                best = acc[d]
                found = True
                best_y[:] = ys
                best_x[:] = xs
            count[ys[d], xs[d]] -= 1
            d -= 1
            continue
        i = next_action[d]
        if i == 4:
            if d == 0:
                break
            count[ys[d], xs[d]] -= 1
            d -= 1
            continue
        next_action[d] = i + 1
        y, x = ys[d] + moves[i, 0], xs[d] + moves[i, 1]
        if y < 0 or y >= ny or x < 0 or x >= nx or not water[y, x]:
            continue
        if fixed_end and abs(y - ey) + abs(x - ex) > depth - d - 1:
            continue
        value = acc[d]
        if count[y, x] == 0:
            value += gain[d, y, x]
        if value + bound[d + 1, y, x] <= best + 1e-9:
            continue
        d += 1
        ys[d], xs[d] = y, x
        acc[d] = value
        count[y, x] += 1
        next_action[d] = 0
    if found:
        for t in range(1, depth + 1):
            path[a + t, 0], path[a + t, 1] = best_y[t], best_x[t]
    return found
