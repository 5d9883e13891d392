"""Speed-up of oceanlab.executor on CPU-bound numpy units; prints JSON.

Runs the same seeded units in-process (workers=1), on a local pool of 2 workers and, with
--dask, on a 2-worker dask LocalCluster, checks the results are identical and reports the
wall-clock speed-up over workers=1 (best of --repeats alternating timings; a local pool's
start-up included, a dask cluster's not). Start-up is also reported on its own: the dask
cluster's, and a 2-worker local pool's time for two trivial units. The ideal speed-up is 2.0
on 2 idle cores; a shared machine (see load_average_1min) gets less. units_running_at_once
(the units' summed run time over the span they ran in) shows the parallelism the executor
achieved whatever the load: 1.0 in-process, up to 2.0 with 2 workers.

    .venv/bin/python benchmarks/bench_executor.py [--units 8] [--repeats 3] [--dask] [--out [FILE]]
"""

import argparse
import json
import os
import time

import numpy as np

from oceanlab.executor import Unit, run_units
from oceanlab.reporting.stored import add_out_argument, write_benchmark


def sort_work(seed: int, size: int, rounds: int) -> dict:
    """Single-threaded CPU work: sort ``rounds`` seeded normal arrays of ``size`` values.
    Returns the checksum and the unit's start/end wall-clock times (s since the epoch)."""
    started = time.time()
    rng = np.random.default_rng(seed)
    checksum = 0.0
    for _ in range(rounds):
        values = np.sort(rng.normal(size=size))
        checksum += float(values[size // 3] - values[-1])
    return {"checksum": checksum, "started": started, "ended": time.time()}


def timed(units, **options) -> tuple[float, dict, float]:
    """(wall seconds, checksums by key, mean units running at once while any ran)."""
    start = time.perf_counter()
    results = run_units(units, **options)
    seconds = time.perf_counter() - start
    busy = sum(r["ended"] - r["started"] for r in results.values())
    span = max(r["ended"] for r in results.values()) - min(r["started"] for r in results.values())
    return seconds, {key: r["checksum"] for key, r in results.items()}, busy / span


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--units", type=int, default=8)
    parser.add_argument("--size", type=int, default=1_000_000)
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=3, help="alternating timings; best kept")
    parser.add_argument("--dask", action="store_true", help="also time a 2-worker LocalCluster")
    add_out_argument(parser, "executor")
    args = parser.parse_args()

    units = [
        Unit(f"unit-{index}", sort_work, {"seed": index, "size": args.size, "rounds": args.rounds})
        for index in range(args.units)
    ]
    trivial = [
        Unit(f"trivial-{index}", sort_work, {"seed": index, "size": 1, "rounds": 1})
        for index in range(2)
    ]
    overhead_s, _, _ = timed(trivial, workers=2)
    cluster = client = None
    if args.dask:
        from distributed import Client, LocalCluster

        start = time.perf_counter()
        cluster = LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        )
        client = Client(cluster, set_as_default=False)
        cluster_start_s = time.perf_counter() - start

    modes = {"workers1": {}, "local_workers2": {"workers": 2}}
    if client is not None:
        modes["dask_workers2"] = {"executor": "dask", "scheduler": client}
    times = {mode: [] for mode in modes}
    concurrency = {mode: [] for mode in modes}
    _, serial, _ = timed(units)
    for _ in range(args.repeats):  # alternate, so load from other users hits every mode alike
        for mode, options in modes.items():
            seconds, results, in_flight = timed(units, **options)
            assert results == serial, f"{mode} results differ from in-process results"
            times[mode].append(round(seconds, 3))
            concurrency[mode].append(round(in_flight, 2))
    if client is not None:
        client.close()
        cluster.close()

    best = {mode: min(seconds) for mode, seconds in times.items()}
    report = {
        "benchmark": "executor",
        "units": args.units,
        "unit_seconds_in_process": round(best["workers1"] / args.units, 3),
        "best_s": best,
        "all_s": times,
        "local_speedup": round(best["workers1"] / best["local_workers2"], 2),
        "local_pool_start_s": round(overhead_s, 3),
        "units_running_at_once": concurrency,
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
    if client is not None:
        report["dask_speedup"] = round(best["workers1"] / best["dask_workers2"], 2)
        report["dask_cluster_start_s"] = round(cluster_start_s, 3)
    print(json.dumps(report, indent=2))
    if args.out:
        write_benchmark("executor", report, args.out)


if __name__ == "__main__":
    main()
