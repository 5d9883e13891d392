"""Model bundles: a folder of safetensors weight files plus ``manifest.json``.

A bundle holds named *components* (``ensemble``, ``gp``, ``baselines``...), each a dict of
numpy arrays saved as ``<component>.safetensors`` with its SHA-256 in the manifest, plus any
JSON-able config under ``manifest["components"][name]["config"]``. Loading never unpickles:
safetensors stores raw arrays only. Writes are atomic (a temporary folder renamed into place).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from safetensors.numpy import load_file, save_file

from oceanlab import atomic

FORMAT = "oceanlab-bundle"
VERSION = 1

Component = tuple[dict, dict[str, np.ndarray]]  # (JSON-able config, arrays by name)


class BundleError(ValueError):
    """A bundle that is missing, corrupt or of the wrong kind."""


@dataclass
class Bundle:
    """A loaded bundle: its manifest and the arrays of each component.

    ``shared`` holds objects that several models built from this bundle share (e.g. the
    ensemble's networks and its last rollout, used by both ``ensemble`` and ``ensemble-raw``).
    """

    path: Path
    manifest: dict
    arrays: dict[str, dict[str, np.ndarray]]
    shared: dict = field(default_factory=dict, repr=False)

    @classmethod
    def held(cls, path: str | Path, components: dict[str, Component]) -> Bundle:
        """The ``components`` (name -> (config, arrays)) of a bundle still to be written at
        ``path``, held in memory, so the models load from them as from the bundle
        ``save_bundle`` will write (its manifest holds only their configs)."""
        entries = {name: {"config": config} for name, (config, _) in components.items()}
        return cls(Path(path), {"components": entries},
                   {name: arrays for name, (_, arrays) in components.items()})

    def component(self, name: str) -> Component:
        """(config, arrays) of one component; ``BundleError`` if the bundle lacks it."""
        if name not in self.arrays:
            raise BundleError(f"bundle {self.path} has no component {name!r} "
                              f"(it has {sorted(self.arrays)})")
        return self.manifest["components"][name].get("config", {}), self.arrays[name]


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def save_bundle(path: str | Path, manifest: dict,
                components: dict[str, Component]) -> Path:
    """Write a bundle atomically. ``components`` maps name -> (config, arrays)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    tmp.chmod(0o755)  # mkdtemp makes it private; a bundle is meant to be read by others
    try:
        entries = {}
        for name, (config, arrays) in components.items():
            file = f"{name}.safetensors"
            save_file({k: np.ascontiguousarray(v) for k, v in arrays.items()}, str(tmp / file))
            (tmp / file).chmod(0o644)
            entries[name] = {"file": file, "sha256": _sha256(tmp / file), "config": config}
        full = {"format": FORMAT, "version": VERSION, **manifest, "components": entries}
        (tmp / "manifest.json").write_text(json.dumps(full, indent=2, default=_json_default))
        if path.exists():
            old = path.with_name(f".{path.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return path


def read_manifest(path: str | Path) -> dict:
    """The manifest of a bundle folder, checked for format and version."""
    path = Path(path)
    file = path / "manifest.json"
    if not file.is_file():
        raise BundleError(f"{path} is not an oceanlab bundle (no manifest.json)")
    try:
        manifest = json.loads(file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise BundleError(f"{file} is not valid JSON: {err}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise BundleError(f"{file} is not an oceanlab bundle manifest")
    if manifest.get("version") != VERSION:
        raise BundleError(f"bundle version {manifest.get('version')} is not supported "
                          f"(this oceanlab reads version {VERSION})")
    return manifest


def load_bundle(path: str | Path) -> Bundle:
    """Load and verify a bundle (every weight file's SHA-256 must match the manifest)."""
    path = Path(path)
    manifest = read_manifest(path)
    arrays = {}
    for name, entry in manifest.get("components", {}).items():
        file = path / entry["file"]
        if not file.is_file():
            raise BundleError(f"bundle {path} lacks {entry['file']} for component {name!r}")
        if _sha256(file) != entry["sha256"]:
            raise BundleError(f"{file} is corrupt (its SHA-256 does not match the manifest)")
        try:
            arrays[name] = load_file(str(file))
        except Exception as err:  # safetensors raises its own error types
            raise BundleError(f"{file} could not be read: {err}") from None
    return Bundle(path, manifest, arrays)


def update_manifest(path: str | Path, **fields) -> dict:
    """Add or replace top-level manifest fields (e.g. test results), atomically."""
    path = Path(path)
    manifest = read_manifest(path)
    manifest.update(fields)
    atomic.write_text(path / "manifest.json", json.dumps(manifest, indent=2, default=_json_default))
    return manifest


def bundle_identity(manifest: dict) -> str:
    """A hash of the bundle's weight files (their SHA-256s) and configs: the key of result
    caches, which a retrained or recalibrated bundle must not reuse."""
    digest = hashlib.sha256()
    for name, entry in sorted(manifest.get("components", {}).items()):
        digest.update(f"{name}:{entry.get('sha256')}:{entry.get('config')}".encode())
    return digest.hexdigest()


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} to a manifest")
