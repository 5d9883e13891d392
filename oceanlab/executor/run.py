"""`run_units`: run units on the chosen executor, through the result store when one is given."""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from oceanlab.executor import store as result_store
from oceanlab.executor.dask_cluster import run_dask
from oceanlab.executor.local import run_in_process, run_process_pool
from oceanlab.executor.units import Unit

EXECUTORS = ("local", "dask")

Progress = Callable[[int, int, str], None]


def run_units(
    units: Iterable[Unit],
    executor: str = "local",
    workers: int = 1,
    scheduler: Any = None,
    store: str | os.PathLike | None = None,
    retries: int = 2,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Run every unit; return ``{key: result}`` in the order of ``units``.

    Which executor ran a unit never changes its result (units carry their own seeds).

    executor: "local" runs ``workers`` fresh worker processes (``workers=1``: in this
        process, no pool, so a crashing unit ends the caller); "dask" submits to the
        dask.distributed cluster at ``scheduler``: an address "tcp://host:port", a
        ``distributed.Client`` or a cluster object such as ``LocalCluster`` (``workers`` is
        then the cluster's business and is ignored).
    store: folder of finished results (`oceanlab.executor.store`): each result is saved as
        ``FOLDER/<key>.npz`` as soon as it finishes, and units already in it are loaded, not run.
    retries: extra tries for a unit whose worker was lost, the only failure that is retried.
        Local pool: a unit that kills its worker process gets ``retries + 1`` tries in all.
        Dask: the scheduler reruns a task whose worker died by itself
        (``distributed.scheduler.allowed-failures`` times, default 3); after a ``KilledWorker``
        (or a ``CommClosedError``) run_units resubmits it up to ``retries`` times.
    progress: ``progress(done, total, key)`` after each unit's result is available (also for
        units loaded from the store).

    An exception raised by a unit's function is never retried: the run stops at once with
    `UnitError` (`UnitValueError`, also a ``ValueError``, for a ``ValueError``) naming the unit
    and the original message; results finished before stay in the store.
    """
    units = list(units)
    _check_units(units)
    workers, retries = int(workers), int(retries)
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if retries < 0:
        raise ValueError(f"retries must be >= 0, got {retries}")
    if executor == "dask" and scheduler is None:
        raise ValueError("executor 'dask' needs a scheduler address (tcp://host:port)")

    results: dict[str, Any] = {}
    store_path = Path(store) if store is not None else None
    fingerprints = {}
    if store_path is not None:
        store_path.mkdir(parents=True, exist_ok=True)
        fingerprints = {unit.key: result_store.fingerprint(unit.fn, unit.kwargs)
                        for unit in units}

    def finish(unit: Unit, result: Any) -> None:
        tree, arrays = result_store.encode(result, unit.key)  # also checks the result is plain
        if store_path is not None:
            result_store.save_result(store_path, unit.key, unit.fn, fingerprints[unit.key],
                                     tree, arrays)
        results[unit.key] = result
        if progress is not None:
            progress(len(results), len(units), unit.key)

    todo = []
    for unit in units:
        saved = None
        if store_path is not None:
            saved = result_store.load_result(store_path, unit.key, fingerprints[unit.key])
        if saved is None:
            todo.append(unit)
        else:
            results[unit.key] = saved[0]
            if progress is not None:
                progress(len(results), len(units), unit.key)

    if todo:
        if executor == "dask":
            run_dask(todo, scheduler, retries, finish)
        elif workers == 1:
            run_in_process(todo, finish)
        else:
            run_process_pool(todo, workers, retries, finish)
    return {unit.key: results[unit.key] for unit in units}


def _check_units(units: Sequence[Unit]) -> None:
    keys = Counter()
    for unit in units:
        if not isinstance(unit, Unit):
            raise ValueError(f"run_units takes Unit objects, got {unit!r}")
        keys[unit.key] += 1
    repeated = [key for key, count in keys.items() if count > 1]
    if repeated:
        raise ValueError(f"unit keys must be unique; repeated: {repeated[:5]}")
