"""The ``--executor``, ``--workers`` and ``--scheduler`` options shared by the sub-commands that
run units of work (``oceanlab.executor.run_units``)."""

from __future__ import annotations

import argparse
from typing import Any

from oceanlab.executor import EXECUTORS, check_scheduler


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
    ``oceanlab.executor.dask_cluster.SCHEDULER_TIMEOUT_S`` seconds.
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
