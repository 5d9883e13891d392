"""Run units on a dask.distributed cluster, and check that a scheduler answers.

A unit's exception fails the run at once (tasks are submitted without dask retries). A lost
worker is retried: the scheduler reruns a task whose worker died by itself
(``distributed.scheduler.allowed-failures`` times, default 3) before giving up with
``KilledWorker``; after ``KilledWorker`` or a ``CommClosedError`` `run_dask` resubmits the unit
up to ``retries`` times.
"""

from __future__ import annotations

import asyncio
import uuid
from collections import Counter
from collections.abc import Callable
from typing import Any

from oceanlab.executor.units import Unit, UnitError, run_in_worker, unit_failed

SCHEDULER_TIMEOUT_S = 5.0


def run_dask(units: list[Unit], scheduler: Any, retries: int,
             finish: Callable[[Unit, Any], None]) -> None:
    """Submit every unit as a dask future on ``scheduler`` (an address, a Client or a cluster);
    resubmit (under a new task key) a unit whose worker was lost."""
    from distributed import as_completed
    from distributed.comm import CommClosedError
    from distributed.scheduler import KilledWorker

    client, own_client = dask_client(scheduler)
    run_token = uuid.uuid4().hex[:8]
    lost: Counter[str] = Counter()

    def submit(unit: Unit):
        task_key = f"{unit.key}-{run_token}-{lost[unit.key]}"
        return client.submit(run_in_worker, unit, key=task_key, pure=False)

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
            if not isinstance(err, KilledWorker | CommClosedError):
                raise unit_failed(unit.key, err)
            if lost[unit.key] >= retries:
                message = (f"killed its dask worker on {lost[unit.key] + 1} submissions "
                           f"({type(err).__name__}: {err})")
                raise UnitError(unit.key, message) from err
            lost[unit.key] += 1
            new_fut = submit(unit)
            pending[new_fut] = unit
            completed.add(new_fut)
    finally:
        if pending:
            client.cancel(list(pending))
        if own_client:
            client.close()


def dask_client(scheduler: Any):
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
