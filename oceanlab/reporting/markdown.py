"""Small Markdown builders for the generated docs: numbers, tables and marked blocks."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence


def number(value, digits: int = 3) -> str:
    """A figure for a table: ``digits`` significant digits, trailing zeros kept (0.660);
    ints as they are; None and NaN as a dash."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    return format(float(value), f"#.{digits}g").rstrip(".")


def plain(value) -> str:
    """A stored value as it was written (floats to 6 significant digits, lists joined)."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if value is None:
        return "–"
    if isinstance(value, float):
        return format(value, ".6g")
    if isinstance(value, list) and all(not isinstance(v, dict | list) for v in value):
        return ", ".join(plain(v) for v in value)
    if isinstance(value, dict | list):
        return cell(json.dumps(value))
    return cell(str(value))


def cell(text: str) -> str:
    """Text safe inside a table cell (pipes escaped, no line breaks)."""
    return text.replace("|", "\\|").replace("\n", " ")


def code(text: str) -> str:
    """Inline code (backticks)."""
    return f"`{text}`"


def table(header: Sequence[str], rows: Sequence[Sequence[str]], numeric: bool = True) -> str:
    """A Markdown table. The first column is left-aligned, the others right-aligned when
    ``numeric`` (figures), else left-aligned (text)."""
    other = "---:" if numeric else ":---"
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join([":---"] + [other] * (len(header) - 1)) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def flatten(tree: dict, prefix: str = "") -> dict[str, object]:
    """Nested dicts as one level of dotted keys (``{"a": {"b": 1}}`` -> ``{"a.b": 1}``)."""
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def replace_block(text: str, block: str, begin: str, end: str) -> str:
    """``text`` with everything between the ``begin`` and ``end`` marker lines replaced by
    ``block``; ValueError when the markers are missing or out of order."""
    start, stop = text.find(begin), text.find(end)
    if start < 0 or stop < start:
        raise ValueError(f"the text has no {begin} ... {end} block")
    return f"{text[:start]}{begin}\n{block.strip()}\n{text[stop:]}"
