"""Speed of the embedded synthetic ocean; prints JSON.

- generate_s: making the full default set (10 regions x 3104 frames x 50x50); target < 30 s
  on 2 cores;
- open_cached_s: ``load_synthetic()`` when the NetCDF cache exists; target < 2 s;
- advect: one semi-Lagrangian step of all regions on the padded grid, vectorised
  (``synthetic.advect``) versus a loop of ``scipy.ndimage.map_coordinates`` per region.

Run: ``OCEANLAB_CACHE=/tmp/oceanlab-cache .venv/bin/python benchmarks/bench_data.py [--out [FILE]]``
"""

import argparse
import json
import time

import numpy as np
from scipy import ndimage

from oceanlab.data import synthetic
from oceanlab.reporting.stored import add_out_argument, write_benchmark


def seconds(fn, repeat=1):
    start = time.perf_counter()
    for _ in range(repeat):
        result = fn()
    return (time.perf_counter() - start) / repeat, result


def naive_advect(field, u, v):
    """The same step with map_coordinates, one region at a time (order 1, edges clamped)."""
    ny, nx = field.shape[-2:]
    yy, xx = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    return np.stack([
        ndimage.map_coordinates(f, [np.clip(yy - vr, 0, ny - 1), np.clip(xx - ur, 0, nx - 1)],
                                order=1, mode="nearest")
        for f, ur, vr in zip(field, u, v, strict=True)
    ])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_out_argument(parser, "data")
    args = parser.parse_args()
    generate_s, ocean = seconds(synthetic.generate)
    synthetic.load_synthetic()  # writes the cache if it is missing
    open_s, cached = seconds(synthetic.load_synthetic)
    same = bool(np.array_equal(cached["sst"].values, ocean["sst"].values, equal_nan=True))

    rng = np.random.default_rng(0)
    n = synthetic.SIZE + 2 * synthetic.PAD
    field = (15 + rng.standard_normal((10, n, n))).astype(np.float32)
    u, v = (rng.uniform(-2, 2, (10, n, n)).astype(np.float32) for _ in range(2))
    fast_s, fast = seconds(lambda: synthetic.advect(field, u, v), repeat=200)
    naive_s, slow = seconds(lambda: naive_advect(field, u, v), repeat=50)
    result = {
        "generate_s": round(generate_s, 2), "generate_target_s": 30.0,
        "open_cached_s": round(open_s, 3), "open_target_s": 2.0,
        "cache_equals_generate": same,
        "cache_file_mb": round(synthetic.cache_path(0).stat().st_size / 2**20, 1),
        "advect_step_ms": round(fast_s * 1e3, 3),
        "advect_naive_map_coordinates_ms": round(naive_s * 1e3, 3),
        "advect_speedup": round(naive_s / fast_s, 2),
        "advect_max_abs_diff": float(np.abs(fast - slow).max()),
    }
    print(json.dumps(result, indent=2))
    if args.out:
        write_benchmark("data", result, args.out)


if __name__ == "__main__":
    main()
