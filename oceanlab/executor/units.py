"""Units of work and how they fail.

A `Unit` is a key plus a module-level function and its keyword arguments. An exception raised
by the unit's function is deterministic (bad input, a bug): it is never retried and surfaces as
`UnitError` (`UnitValueError` for a ``ValueError``) naming the unit. In a worker process
`run_in_worker` wraps it in `UnitRaised`, so the executors can tell it from a lost worker.
"""

from __future__ import annotations

import inspect
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from oceanlab.executor.store import file_stem


class UnitError(RuntimeError):
    """A unit failed. ``key`` names it; ``__cause__`` holds the exception behind it."""

    def __init__(self, key: str, message: str):
        super().__init__(f"unit {key!r} {message}")
        self.key = key


class UnitValueError(UnitError, ValueError):
    """A unit raised ``ValueError`` (bad input)."""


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
        if len(file_stem(self.key)) > 200:
            raise ValueError(f"unit key {self.key[:40]!r}... is too long for a file name")
        qualname = getattr(self.fn, "__qualname__", "")
        if not inspect.isfunction(self.fn) or "<" in qualname:
            raise ValueError(
                f"unit {self.key!r}: fn must be a module-level function, got {self.fn!r}"
            )

    def run(self) -> Any:
        """Call the unit's function."""
        return self.fn(**self.kwargs)


class UnitRaised(Exception):
    """An exception raised by a unit's own function in a worker process, carried back to the
    caller. ``error``: that exception; ``traceback_text``: its formatted traceback."""

    def __init__(self, error: BaseException, traceback_text: str):
        super().__init__(error, traceback_text)
        self.error = error
        self.traceback_text = traceback_text

    def __repr__(self) -> str:  # what worker logs show: the unit's exception, not the text
        return f"UnitRaised({self.error!r})"

    def __str__(self) -> str:
        return f"{type(self.error).__name__}: {self.error}"


class RemoteTraceback(Exception):
    """The traceback of an exception raised in a worker, shown as that exception's cause."""

    def __str__(self) -> str:
        return f'\n"""\n{self.args[0]}"""'


def run_in_worker(unit: Unit) -> Any:
    """``unit.run()`` in a worker process; an exception it raises leaves as `UnitRaised`."""
    try:
        return unit.run()
    except Exception as err:
        raise UnitRaised(err, traceback.format_exc()) from None


def unit_failed(key: str, err: BaseException) -> UnitError:
    """The error that ends a run because unit ``key`` raised ``err`` (a `UnitRaised` is
    unwrapped, keeping the worker's traceback): `UnitValueError` for a ``ValueError``, else
    `UnitError`, with the original type and message and ``__cause__`` set to it."""
    if isinstance(err, UnitRaised):
        if err.error.__traceback__ is None:  # not pickled with it (dask's pickling keeps it)
            err.error.__cause__ = RemoteTraceback(err.traceback_text)
        err = err.error
    error_type = UnitValueError if isinstance(err, ValueError) else UnitError
    failure = error_type(key, f"failed: {type(err).__name__}: {err}")
    failure.__cause__ = err
    return failure
