"""Whether a benchmark's figure meets its target, as the generated pages say it: a target is
``True``/``False`` (the figure must equal it), a comparison (``"< 5"``, ``">= 2"``,
``"<= 1e-6"``; ``" each"`` after it: every value of a list), or a range (``"0.03-0.15"``).
Anything else (e.g. ``"roughly 10-25"``) is not judged."""

from __future__ import annotations

import operator
import re

MET, MISSED, NOT_JUDGED, NOT_MEASURED = "met", "missed", "not judged", "not measured"
_NUMBER = r"[-+]?\d*\.?\d+(?:[eE][-+]?\d+)?"
_COMPARISON = re.compile(rf"^(<=|>=|<|>|==)\s*({_NUMBER})\s*(each)?$")
_RANGE = re.compile(rf"^({_NUMBER})\s*-\s*({_NUMBER})$")
_OPERATORS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge,
              "==": operator.eq}


def judge(measured, target) -> str:
    """``MET``, ``MISSED``, ``NOT_JUDGED`` (a target this cannot read) or ``NOT_MEASURED``."""
    if measured is None:
        return NOT_MEASURED
    if isinstance(target, bool):
        return MET if measured is target else MISSED
    text = str(target).strip()
    if match := _COMPARISON.match(text):
        test, bound = _OPERATORS[match[1]], float(match[2])
        values = measured if match[3] and isinstance(measured, list) else [measured]
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            return NOT_JUDGED
        return MET if all(test(float(v), bound) for v in values) else MISSED
    if match := _RANGE.match(text):
        if not isinstance(measured, int | float) or isinstance(measured, bool):
            return NOT_JUDGED
        return MET if float(match[1]) <= measured <= float(match[2]) else MISSED
    return NOT_JUDGED
