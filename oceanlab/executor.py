"""Run independent units of work in-process, on local worker processes, or on a Dask cluster.

A `Unit` is a key plus a module-level function and its keyword arguments. `run_units(units)`
runs them and returns ``{key: result}`` in the order of ``units``; which executor ran a unit
never changes its result (units carry their own seeds).

Results must be plain: numpy arrays (not object dtype), numpy scalars, ``None``/bool/int/float/
str, and dicts (str keys), lists and tuples of them. With ``store=FOLDER`` each result is saved
as ``FOLDER/<key>.npz`` (arrays + a JSON tree, read back with ``allow_pickle=False``) atomically
as soon as it finishes, and a rerun with the same store only runs the units not saved yet.

Failures: an exception inside a unit is retried ``retries`` times, then raised as `UnitError`
(a `UnitValueError`, which is also a ``ValueError``, when the unit raised a ``ValueError``) with
the unit key in the message. A worker process that dies loses only its own unit, which is
rerun up to ``retries`` times; the other units' results are kept.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import hashlib
import inspect
import json
import multiprocessing
import os
import pickle
import signal
import sys
import time
import uuid
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from oceanlab import atomic

EXECUTORS = ("local", "dask")
SCHEDULER_TIMEOUT_S = 5.0
STORE_FORMAT = 1

Progress = Callable[[int, int, str], None]


class UnitError(RuntimeError):
    """A unit failed on every try. ``key`` names it; ``__cause__`` holds its last exception."""

    def __init__(self, key: str, message: str):
        super().__init__(f"unit {key!r} {message}")
        self.key = key


class UnitValueError(UnitError, ValueError):
    """A unit raised ``ValueError`` (bad input) on every try."""


@dataclass(frozen=True, eq=False)
class Unit:
    """One independent piece of work: ``fn(**kwargs)``, named by ``key``.

    ``fn`` must be a module-level function (so worker processes can import it) and ``kwargs``
    picklable. Keys are unique within a run and name the unit's file in a store.
    """

    key: str
    fn: Callable[..., Any]
    kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.key, str) or not self.key:
            raise ValueError(f"a unit key must be a non-empty string, got {self.key!r}")
        if len(_file_stem(self.key)) > 200:
            raise ValueError(f"unit key {self.key[:40]!r}... is too long for a file name")
        qualname = getattr(self.fn, "__qualname__", "")
        if not inspect.isfunction(self.fn) or "<" in qualname:
            raise ValueError(
                f"unit {self.key!r}: fn must be a module-level function, got {self.fn!r}"
            )

    def run(self) -> Any:
        """Call the unit's function."""
        return self.fn(**self.kwargs)

    def fingerprint(self) -> str:
        """A sha256 of the function's name and the pickled kwargs: what the store checks.

        Hashing costs about a second per GB of kwargs: pass big inputs as paths or seeds.
        """
        digest = hashlib.sha256(_function_name(self.fn).encode())
        digest.update(pickle.dumps(self.kwargs, protocol=4))
        return digest.hexdigest()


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

    executor: "local" runs ``workers`` fresh worker processes (``workers=1``: in this
        process, no pool, so a crashing unit ends the caller); "dask" submits to the
        dask.distributed cluster at ``scheduler``: an address "tcp://host:port", a
        ``distributed.Client`` or a cluster object such as ``LocalCluster`` (``workers`` is
        then the cluster's business and is ignored).
    store: folder of finished results; units already in it are loaded, not run.
    retries: extra tries. Local: a unit gets ``retries + 1`` tries in all, whether it raised or
        its worker died. Dask: the scheduler retries exceptions ``retries`` times (and by
        itself reruns a task whose worker died, ``distributed.scheduler.allowed-failures``
        times, default 3); after a ``KilledWorker`` run_units resubmits up to ``retries`` times.
    progress: ``progress(done, total, key)`` after each unit's result is available (also for
        units loaded from the store).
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
    fingerprints = {unit.key: unit.fingerprint() for unit in units} if store_path else {}
    if store_path is not None:
        store_path.mkdir(parents=True, exist_ok=True)

    def finish(unit: Unit, result: Any) -> None:
        tree, arrays = _encode(result, unit.key)
        if store_path is not None:
            _save_result(store_path, unit, fingerprints[unit.key], tree, arrays)
        results[unit.key] = result
        if progress is not None:
            progress(len(results), len(units), unit.key)

    todo = []
    for unit in units:
        saved = _load_result(store_path, unit, fingerprints[unit.key]) if store_path else None
        if saved is None:
            todo.append(unit)
        else:
            results[unit.key] = saved[0]
            if progress is not None:
                progress(len(results), len(units), unit.key)

    if todo:
        if executor == "dask":
            _run_dask(todo, scheduler, retries, finish)
        elif workers == 1:
            _run_in_process(todo, retries, finish)
        else:
            _run_process_pool(todo, workers, retries, finish)
    return {unit.key: results[unit.key] for unit in units}


# ---------------------------------------------------------------------------------- executors


def _run_in_process(units: list[Unit], retries: int, finish) -> None:
    for unit in units:
        for attempt in range(retries + 1):
            try:
                result = unit.run()
            except Exception as err:
                if attempt == retries:
                    raise _unit_failed(unit.key, err, retries + 1) from err
            else:
                finish(unit, result)
                break


_started_queue = None  # in a local worker process: where it says which unit it starts


def _remember_started_queue(queue) -> None:
    global _started_queue
    _started_queue = queue


def _call_in_worker(unit: Unit) -> Any:
    """Run a unit in a pool worker, first telling the parent (synchronously) it started."""
    _started_queue.put((unit.key, os.getpid()))
    return unit.run()


def _run_process_pool(units: list[Unit], workers: int, retries: int, finish) -> None:
    """Rounds of a fresh process pool until every unit is done.

    When the pool breaks (a worker died), the units that were running are the suspects: one
    alone is charged a try; several are rerun one at a time in a pool of one worker, so the
    unit that kills its worker is found without charging the others.
    """
    context = _worker_context()
    tries: Counter[str] = Counter()
    waiting, suspects = list(units), []
    while waiting or suspects:
        batch, width = (suspects, 1) if suspects else (waiting, workers)
        unfinished, running, started = _pool_round(batch, width, context, tries, retries, finish)
        if unfinished and not started:
            raise RuntimeError(
                "the local worker pool broke before any unit started: could a worker not "
                "import the units' functions, or does a script call run_units outside "
                "`if __name__ == '__main__':`?"
            )
        if len(running) == 1:
            (unit,) = running
            tries[unit.key] += 1
            if tries[unit.key] > retries:
                raise UnitError(unit.key, f"killed its worker process {tries[unit.key]} times")
        if batch is suspects:
            suspects = unfinished
        else:
            suspects = running if len(running) > 1 else []
            suspect_keys = {unit.key for unit in suspects}
            waiting = [unit for unit in unfinished if unit.key not in suspect_keys]


def _worker_context():
    """forkserver where the platform has it (workers fork from a clean server that has
    imported this module, so they start fast), else spawn; never plain fork (unsafe with
    torch's threads)."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([__name__])
    return context


def _pool_round(batch, width, context, tries, retries, finish):
    """Run ``batch`` on one pool; return (units left unfinished, those running at a break,
    whether any unit started)."""
    started_queue = context.SimpleQueue()
    starts: Counter[str] = Counter()
    ends: Counter[str] = Counter()
    pool = ProcessPoolExecutor(
        width,
        mp_context=context,
        initializer=_remember_started_queue,
        initargs=(started_queue,),
    )
    worker_pids: set[int] = set()

    def read_starts() -> None:
        while not started_queue.empty():
            key, pid = started_queue.get()
            starts[key] += 1
            worker_pids.add(pid)

    pending: dict[Future, Unit] = {pool.submit(_call_in_worker, unit): unit for unit in batch}
    failure: BaseException | None = None
    try:
        while pending and failure is None:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            read_starts()
            if any(isinstance(fut.exception(), BrokenProcessPool) for fut in done):
                break
            for fut in done:
                unit = pending.pop(fut)
                ends[unit.key] += 1
                err = fut.exception()
                if err is None:
                    finish(unit, fut.result())
                    continue
                if isinstance(err, KeyboardInterrupt):
                    raise KeyboardInterrupt from err
                tries[unit.key] += 1
                if tries[unit.key] > retries:
                    failure = _unit_failed(unit.key, err, tries[unit.key])
                    failure.__cause__ = err
                    break
                pending[pool.submit(_call_in_worker, unit)] = unit
    except BaseException:  # Ctrl-C, or an error in finish/progress: stop the workers now
        read_starts()
        for pid in worker_pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGTERM)
        raise
    finally:
        # On a failed unit, units already running finish and are kept; the rest are cancelled.
        pool.shutdown(wait=True, cancel_futures=True)
    for fut, unit in list(pending.items()):
        if not fut.cancelled() and fut.exception() is None:
            finish(unit, fut.result())
            del pending[fut]
    if failure is not None:
        raise failure
    read_starts()
    started_queue.close()
    unfinished = list(pending.values())
    running = [unit for unit in unfinished if starts[unit.key] > ends[unit.key]]
    return unfinished, running, bool(starts)


def _run_dask(units: list[Unit], scheduler: Any, retries: int, finish) -> None:
    """Submit every unit as a dask future; resubmit (under a new key) on KilledWorker."""
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    client, own_client = _dask_client(scheduler)
    run_token = uuid.uuid4().hex[:8]
    killed: Counter[str] = Counter()

    def submit(unit: Unit):
        task_key = f"{unit.key}-{run_token}-{killed[unit.key]}"
        return client.submit(Unit.run, unit, key=task_key, retries=retries, pure=False)

    pending = {submit(unit): unit for unit in units}
    completed = as_completed(list(pending), loop=client.loop)
    try:
        for fut in completed:
            unit = pending.pop(fut)
            if fut.status == "finished":
                finish(unit, fut.result())
                fut.release()
                continue
            err = fut.exception()
            if isinstance(err, KilledWorker) and killed[unit.key] < retries:
                killed[unit.key] += 1
                new_fut = submit(unit)
                pending[new_fut] = unit
                completed.add(new_fut)
            elif isinstance(err, KilledWorker):
                message = f"killed its dask worker on {killed[unit.key] + 1} submissions ({err})"
                raise UnitError(unit.key, message) from err
            else:
                raise _unit_failed(unit.key, err, retries + 1) from err
    finally:
        if pending:
            client.cancel(list(pending))
        if own_client:
            client.close()


def _dask_client(scheduler: Any):
    """(client, whether we opened it) for an address, a Client or a cluster object."""
    from distributed import Client

    if hasattr(scheduler, "submit"):
        return scheduler, False
    if not isinstance(scheduler, str) and not hasattr(scheduler, "scheduler_address"):
        raise ValueError(f"scheduler must be an address, a Client or a cluster, got {scheduler!r}")
    try:
        client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise ValueError(f"cannot reach the dask scheduler at {scheduler!r}: {err}") from err
    return client, True


def check_scheduler(address: str) -> None:
    """Raise ValueError unless a dask scheduler at ``address`` answers within
    ``SCHEDULER_TIMEOUT_S`` seconds (for CLIs: it runs its own asyncio event loop)."""
    try:
        identity = asyncio.run(_scheduler_identity(address, SCHEDULER_TIMEOUT_S))
    except (OSError, TimeoutError) as err:
        raise ValueError(f"cannot reach the dask scheduler at {address!r}: {err}") from err
    except Exception as err:  # a bad address, or something else listening there
        raise ValueError(
            f"{address!r} is not a dask scheduler address ({type(err).__name__}: {err})"
        ) from err
    if not isinstance(identity, dict) or identity.get("type") != "Scheduler":
        raise ValueError(f"{address!r} answered, but not as a dask scheduler")


async def _scheduler_identity(address: str, timeout: float):
    from distributed.comm import connect

    comm = await connect(address, timeout=timeout)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await asyncio.wait_for(comm.read(), timeout)
    finally:
        await comm.close()


def _unit_failed(key: str, err: BaseException, tries: int) -> UnitError:
    error_type = UnitValueError if isinstance(err, ValueError) else UnitError
    plural = "1 try" if tries == 1 else f"{tries} tries"
    return error_type(key, f"failed after {plural}: {type(err).__name__}: {err}")


def _check_units(units: Sequence[Unit]) -> None:
    keys = Counter()
    for unit in units:
        if not isinstance(unit, Unit):
            raise ValueError(f"run_units takes Unit objects, got {unit!r}")
        keys[unit.key] += 1
    repeated = [key for key, count in keys.items() if count > 1]
    if repeated:
        raise ValueError(f"unit keys must be unique; repeated: {repeated[:5]}")


def _function_name(fn: Callable) -> str:
    return f"{fn.__module__}:{fn.__qualname__}"


# ------------------------------------------------------------------------------------- store


def _file_stem(key: str) -> str:
    """A reversible, file-system-safe name for a key (``/`` and friends are %-escaped)."""
    return quote(key, safe="")


def _encode(value: Any, key: str, arrays: list | None = None) -> tuple[Any, list[np.ndarray]]:
    """A JSON tree for a plain result, with arrays replaced by their index in ``arrays``."""
    arrays = [] if arrays is None else arrays
    if value is None or isinstance(value, bool | int | float | str):
        return {"value": value}, arrays
    if isinstance(value, np.generic) or type(value) is np.ndarray:
        array = np.asarray(value)
        if array.dtype.hasobject:
            raise TypeError(f"unit {key!r} returned an object array; results must be plain")
        arrays.append(array)
        return {"array": len(arrays) - 1, "scalar": isinstance(value, np.generic)}, arrays
    if isinstance(value, dict):
        if not all(isinstance(name, str) for name in value):
            raise TypeError(f"unit {key!r} returned a dict with non-str keys")
        items = {name: _encode(item, key, arrays)[0] for name, item in value.items()}
        return {"dict": items}, arrays
    if type(value) in (list, tuple):
        kind = type(value).__name__
        return {kind: [_encode(item, key, arrays)[0] for item in value]}, arrays
    raise TypeError(
        f"unit {key!r} returned a {type(value).__name__}; results must be plain (numpy arrays, "
        "numbers, strings, None, and dicts/lists/tuples of them)"
    )


def _decode(tree: Any, arrays: Sequence[np.ndarray]) -> Any:
    if "value" in tree:
        return tree["value"]
    if "array" in tree:
        array = arrays[tree["array"]]
        return array[()] if tree["scalar"] else array
    if "dict" in tree:
        return {name: _decode(item, arrays) for name, item in tree["dict"].items()}
    if "list" in tree:
        return [_decode(item, arrays) for item in tree["list"]]
    return tuple(_decode(item, arrays) for item in tree["tuple"])


def _save_result(store: Path, unit: Unit, fingerprint: str, tree, arrays) -> None:
    """Write ``store/<key>.npz`` atomically (temporary file, fsync, rename)."""
    meta = {
        "format": STORE_FORMAT,
        "key": unit.key,
        "fn": _function_name(unit.fn),
        "fingerprint": fingerprint,
        "tree": tree,
    }
    entries = {f"a{index}": array for index, array in enumerate(arrays)}
    entries["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    final = store / f"{_file_stem(unit.key)}.npz"
    with atomic.atomic_path(final) as temporary, open(temporary, "wb") as handle:
        np.savez(handle, **entries)
        handle.flush()
        os.fsync(handle.fileno())


def _load_result(store: Path, unit: Unit, fingerprint: str) -> tuple[Any] | None:
    """``(result,)`` saved for this unit, or None when the store has none.

    A saved result made by another function or other kwargs is refused (ValueError), so a
    store is never silently reused for different work.
    """
    path = store / f"{_file_stem(unit.key)}.npz"
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as saved:
            meta = json.loads(bytes(saved["meta"]))
            arrays = [saved[f"a{index}"] for index in range(len(saved.files) - 1)]
    except (OSError, ValueError, KeyError) as err:
        raise ValueError(f"{path} is not a readable result ({err}); delete it to rerun") from err
    if meta.get("format") != STORE_FORMAT or meta.get("key") != unit.key:
        raise ValueError(f"{path} is not an oceanlab result for unit {unit.key!r}")
    if meta["fingerprint"] != fingerprint:
        raise ValueError(
            f"{path} holds a result of unit {unit.key!r} made by {meta['fn']} with other "
            "arguments; use a fresh store folder (or delete that file) to rerun it"
        )
    return (_decode(meta["tree"], arrays),)


# -------------------------------------------------------------------------------- progress


class ProgressBar:
    """A ``progress(done, total, key)`` callback drawing a tqdm bar on stderr. Its clock starts
    when it is made (before the run), so the rate and time left count the wait for the first
    result."""

    def __init__(self, description: str = "units"):
        self.description = description
        self.bar = None
        self.started = time.time()  # tqdm's clock

    def __call__(self, done: int, total: int, key: str) -> None:
        from tqdm import tqdm

        if self.bar is None:
            self.bar = tqdm(total=total, desc=self.description, unit="unit", file=sys.stderr)
            self.bar.start_t = self.started
        self.bar.n = done
        self.bar.set_postfix_str(key, refresh=True)
        if done >= total:
            self.close()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


# ------------------------------------------------------------------------------------- CLI


def add_executor_args(parser: argparse.ArgumentParser) -> None:
    """Add ``--executor``, ``--workers`` and ``--scheduler`` to a CLI parser."""
    group = parser.add_argument_group("execution")
    group.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="local worker processes (default) or an existing dask.distributed cluster",
    )
    group.add_argument(
        "--workers",
        type=int,
        default=1,
        help="local worker processes; 1 runs in this process (default: 1)",
    )
    group.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="dask scheduler address, e.g. tcp://10.0.0.5:8786 (with --executor dask)",
    )


def executor_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """``run_units`` keyword arguments from parsed ``add_executor_args`` options.

    Raises ValueError for ``--workers`` < 1, ``--scheduler`` without ``--executor dask``,
    ``--executor dask`` without ``--scheduler``, or a scheduler not answering within
    ``SCHEDULER_TIMEOUT_S`` seconds.
    """
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.executor == "local":
        if args.scheduler:
            raise ValueError("--scheduler needs --executor dask")
        return {"executor": "local", "workers": args.workers}
    if not args.scheduler:
        raise ValueError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
    check_scheduler(args.scheduler)
    return {"executor": "dask", "workers": args.workers, "scheduler": args.scheduler}
