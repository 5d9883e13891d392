"""Speed-up of oceanlab.executor on CPU-bound numpy units; prints JSON.

Runs the same seeded units in-process (workers=1), on a local pool of 2 workers and, with
--dask, on a 2-worker dask LocalCluster, checks the results are identical and reports the
wall-clock speed-up over workers=1 (start-up included). Start-up is also reported on its
own: the dask cluster's, and a 2-worker local pool's time for two trivial units. The ideal
speed-up is 2.0 on 2 idle cores; a shared machine (see load_average_1min) gets less.

    .venv/bin/python benchmarks/bench_executor.py [--units 8] [--size 1000000] [--dask]
"""

import argparse
import json
import os
import time

import numpy as np

from oceanlab.executor import Unit, run_units


def sort_work(seed: int, size: int, rounds: int) -> dict:
    """Single-threaded CPU work: sort ``rounds`` seeded normal arrays of ``size`` values."""
    rng = np.random.default_rng(seed)
    checksum = 0.0
    for _ in range(rounds):
        values = np.sort(rng.normal(size=size))
        checksum += float(values[size // 3] - values[-1])
    return {"seed": seed, "checksum": checksum}


def timed(units, **options) -> tuple[float, dict]:
    start = time.perf_counter()
    results = run_units(units, **options)
    return time.perf_counter() - start, results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--units", type=int, default=8)
    parser.add_argument("--size", type=int, default=1_000_000)
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--dask", action="store_true", help="also time a 2-worker LocalCluster")
    args = parser.parse_args()

    units = [
        Unit(f"unit-{index}", sort_work, {"seed": index, "size": args.size, "rounds": args.rounds})
        for index in range(args.units)
    ]
    trivial = [
        Unit(f"trivial-{index}", sort_work, {"seed": index, "size": 1, "rounds": 1})
        for index in range(2)
    ]
    overhead_s, _ = timed(trivial, workers=2)
    serial_s, serial = timed(units)
    pool_s, pooled = timed(units, workers=2)
    assert pooled == serial, "local pool results differ from in-process results"
    report = {
        "benchmark": "executor",
        "units": args.units,
        "unit_seconds_in_process": round(serial_s / args.units, 3),
        "workers1_s": round(serial_s, 3),
        "local_workers2_s": round(pool_s, 3),
        "local_speedup": round(serial_s / pool_s, 2),
        "local_pool_start_s": round(overhead_s, 3),
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
    if args.dask:
        from distributed import Client, LocalCluster

        start = time.perf_counter()
        with (
            LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
            ) as cluster,
            Client(cluster, set_as_default=False) as client,
        ):
            report["dask_cluster_start_s"] = round(time.perf_counter() - start, 3)
            dask_s, on_dask = timed(units, executor="dask", scheduler=client)
        assert on_dask == serial, "dask results differ from in-process results"
        report["dask_workers2_s"] = round(dask_s, 3)
        report["dask_speedup"] = round(serial_s / dask_s, 2)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
