"""Run units in this process or on a pool of fresh local worker processes.

In this process a unit's exception ends the run at once. In the pool the same holds, and a
worker that dies (the pool breaks) is the only failure that is retried: its unit gets up to
``retries`` more tries, and the units that finished meanwhile are kept. A worker whose parent
is gone (killed, never to collect its result) ends itself within ``ORPHAN_CHECK_S`` seconds.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
import time
from collections import Counter
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from oceanlab.executor.units import Unit, UnitError, run_in_worker, unit_failed

Finish = Callable[[Unit, Any], None]
ORPHAN_CHECK_S = 1.0  # how often a pool worker checks that the process running the pool lives


def run_in_process(units: list[Unit], finish: Finish) -> None:
    """Run each unit here, one after the other; the first exception fails the run."""
    for unit in units:
        try:
            result = unit.run()
        except Exception as err:
            raise unit_failed(unit.key, err) from err
        finish(unit, result)


_started_queue = None  # in a local worker process: where it says which unit it starts


def _start_worker(queue, parent: int) -> None:
    """Pool worker initializer: remember where to say which unit starts, and end this worker
    once the process ``parent`` that runs the pool is gone (``_exit_when_orphaned``)."""
    global _started_queue
    _started_queue = queue
    threading.Thread(target=_exit_when_orphaned, args=(parent,), daemon=True).start()


def _exit_when_orphaned(parent: int) -> None:
    """End this process once ``parent`` no longer exists (checked every ``ORPHAN_CHECK_S``)."""
    while True:
        time.sleep(ORPHAN_CHECK_S)
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            os._exit(1)
        except PermissionError:  # a process of another user took its pid: the parent is gone
            os._exit(1)


def _call_in_worker(unit: Unit) -> Any:
    """Run a unit in a pool worker, first telling the parent (synchronously) it started."""
    _started_queue.put((unit.key, os.getpid()))
    return run_in_worker(unit)


def run_process_pool(units: list[Unit], workers: int, retries: int, finish: Finish) -> None:
    """Rounds of a fresh pool of ``workers`` processes until every unit is done.

    When the pool breaks (a worker died), the units that were running are the suspects: one
    alone is charged a try; several are rerun one at a time in a pool of one worker, so the
    unit that kills its worker is found without charging the others. A unit charged more than
    ``retries`` times fails the run.
    """
    context = _worker_context()
    deaths: Counter[str] = Counter()
    waiting, suspects = list(units), []
    while waiting or suspects:
        batch, width = (suspects, 1) if suspects else (waiting, workers)
        unfinished, running, started = _pool_round(batch, width, context, finish)
        if unfinished and not started:
            raise RuntimeError(
                "the local worker pool broke before any unit started: could a worker not "
                "import the units' functions, or does a script call run_units outside "
                "`if __name__ == '__main__':`?"
            )
        if len(running) == 1:
            (unit,) = running
            deaths[unit.key] += 1
            if deaths[unit.key] > retries:
                raise UnitError(unit.key, f"killed its worker process {deaths[unit.key]} times")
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


def _pool_round(batch: list[Unit], width: int, context, finish: Finish):
    """Run ``batch`` on one pool until it is done or breaks; return (units left unfinished,
    those running when it broke, whether any unit started). A unit's exception fails the run."""
    started_queue = context.SimpleQueue()
    starts: Counter[str] = Counter()
    ends: Counter[str] = Counter()
    pool = ProcessPoolExecutor(
        width,
        mp_context=context,
        initializer=_start_worker,
        initargs=(started_queue, os.getpid()),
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
            # Only the pool itself raises BrokenProcessPool: a unit's own exceptions arrive
            # wrapped in UnitRaised.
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
                failure = unit_failed(unit.key, err)
                break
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
