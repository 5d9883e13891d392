"""Run independent units of work in-process, on local worker processes, or on a Dask cluster.

``run_units([Unit(key, fn, kwargs), ...])`` runs them and returns ``{key: result}`` in their
order, optionally through a result store that makes a rerun resume. Only a lost worker is
retried; a unit that raises stops the run at once with `UnitError` naming it.

Modules: `units` (Unit and its errors), `run` (run_units), `local` (this process and a local
process pool), `dask_cluster` (a dask.distributed cluster), `store` (the result store),
`progress` (ProgressBar).
"""

from oceanlab.executor.dask_cluster import check_scheduler
from oceanlab.executor.progress import ProgressBar
from oceanlab.executor.run import EXECUTORS, run_units
from oceanlab.executor.units import Unit, UnitError, UnitValueError

__all__ = [
    "EXECUTORS",
    "ProgressBar",
    "Unit",
    "UnitError",
    "UnitValueError",
    "check_scheduler",
    "run_units",
]
