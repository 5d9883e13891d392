"""The result store: each finished unit's result as ``FOLDER/<key>.npz``.

A result must be plain: numpy arrays (not object dtype), numpy scalars, ``None``/bool/int/float/
str, and dicts (str keys), lists and tuples of them. It is saved as its arrays plus a JSON tree
(``meta``) describing how they nest, so it reads back with ``allow_pickle=False``. The tree also
holds the unit's fingerprint (its function's name and pickled kwargs), so a store is never
silently reused for other work.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from oceanlab import atomic

STORE_FORMAT = 1


def file_stem(key: str) -> str:
    """A reversible, file-system-safe name for a unit key (``/`` and friends are %-escaped)."""
    return quote(key, safe="")


def function_name(fn: Callable) -> str:
    """``module:qualname`` of a module-level function."""
    return f"{fn.__module__}:{fn.__qualname__}"


def fingerprint(fn: Callable, kwargs: dict[str, Any]) -> str:
    """A sha256 of the function's name and the pickled kwargs: what a saved result must match.

    Hashing reads every byte of the kwargs: pass big inputs as paths or seeds.
    """
    digest = hashlib.sha256(function_name(fn).encode())
    digest.update(pickle.dumps(kwargs, protocol=4))
    return digest.hexdigest()


def encode(value: Any, key: str, arrays: list | None = None) -> tuple[Any, list[np.ndarray]]:
    """A JSON tree for a plain result, with arrays replaced by their index in ``arrays``.

    Raises TypeError (naming unit ``key``) for a value that is not plain.
    """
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
        items = {name: encode(item, key, arrays)[0] for name, item in value.items()}
        return {"dict": items}, arrays
    if type(value) in (list, tuple):
        kind = type(value).__name__
        return {kind: [encode(item, key, arrays)[0] for item in value]}, arrays
    raise TypeError(
        f"unit {key!r} returned a {type(value).__name__}; results must be plain (numpy arrays, "
        "numbers, strings, None, and dicts/lists/tuples of them)"
    )


def decode(tree: Any, arrays: Sequence[np.ndarray]) -> Any:
    """The result ``encode`` turned into ``tree`` and ``arrays``."""
    if "value" in tree:
        return tree["value"]
    if "array" in tree:
        array = arrays[tree["array"]]
        return array[()] if tree["scalar"] else array
    if "dict" in tree:
        return {name: decode(item, arrays) for name, item in tree["dict"].items()}
    if "list" in tree:
        return [decode(item, arrays) for item in tree["list"]]
    return tuple(decode(item, arrays) for item in tree["tuple"])


def save_result(store: Path, key: str, fn: Callable, unit_fingerprint: str, tree,
                arrays: Sequence[np.ndarray]) -> None:
    """Write ``store/<key>.npz`` atomically (temporary file, fsync, rename)."""
    meta = {
        "format": STORE_FORMAT,
        "key": key,
        "fn": function_name(fn),
        "fingerprint": unit_fingerprint,
        "tree": tree,
    }
    entries = {f"a{index}": array for index, array in enumerate(arrays)}
    entries["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    final = store / f"{file_stem(key)}.npz"
    with atomic.atomic_path(final) as temporary, open(temporary, "wb") as handle:
        np.savez(handle, **entries)
        handle.flush()
        os.fsync(handle.fileno())


def load_result(store: Path, key: str, unit_fingerprint: str) -> tuple[Any] | None:
    """``(result,)`` saved for unit ``key``, or None when the store has none.

    A saved result made by another function or other kwargs is refused (ValueError), so a
    store is never silently reused for different work.
    """
    path = store / f"{file_stem(key)}.npz"
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as saved:
            meta = json.loads(bytes(saved["meta"]))
            arrays = [saved[f"a{index}"] for index in range(len(saved.files) - 1)]
    except (OSError, ValueError, KeyError) as err:
        raise ValueError(f"{path} is not a readable result ({err}); delete it to rerun") from err
    if meta.get("format") != STORE_FORMAT or meta.get("key") != key:
        raise ValueError(f"{path} is not an oceanlab result for unit {key!r}")
    if meta["fingerprint"] != unit_fingerprint:
        raise ValueError(
            f"{path} holds a result of unit {key!r} made by {meta['fn']} with other "
            "arguments; use a fresh store folder (or delete that file) to rerun it"
        )
    return (decode(meta["tree"], arrays),)
