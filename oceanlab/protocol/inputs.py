"""A split's videos and a bundle's forecasters named by plain values (``Inputs``), so a unit
of work in another process or on another machine rebuilds them itself, once per process."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import xarray as xr

from oceanlab.data.sources import source_name
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import SPLITS, VideoSet, make_splits
from oceanlab.forecast import Forecaster
from oceanlab.models import load_forecasters
from oceanlab.registry import Bundle, bundle_identity, load_bundle


@dataclass(frozen=True)
class Inputs:
    """The videos of a split and a bundle's forecasters, named by plain values.

    bundle: the bundle folder; identity: ``bundle_identity`` of its manifest (a worker whose
    bundle differs refuses to run). split: "A", "B", "val" or "test"; spec: the data and how
    its videos are cut (split resolved); data_stamp: (size in bytes, mtime in ns) of the data
    file, so a changed file is read again and results stored for the old one are refused.
    Build it with ``resolve``.
    """

    bundle: str
    identity: str
    split: str
    spec: DataSpec
    data_stamp: tuple[int, int] | None = None

    @classmethod
    def resolve(cls, bundle: str | Path, split: str = "test",
                data: DataSpec | str | Path | None = None) -> Inputs:
        """Inputs of ``split`` for a bundle folder and its data: None, the data the bundle
        was trained on; a file, that file cut as the bundle's data was (split, leads, first
        init); a ``DataSpec``, as it says. Data the bundle's models cannot forecast is
        refused (``DataSpec.check_fits``)."""
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; use one of {SPLITS}")
        bundle = str(Path(bundle).resolve())
        manifest = load_bundle(bundle).manifest
        trained_on = DataSpec.from_manifest(manifest)
        if data is None:
            spec = trained_on
        elif isinstance(data, DataSpec):
            spec = data
        else:
            spec = DataSpec(path=str(Path(data).resolve()), split=trained_on.split,
                            leads=trained_on.leads, first=trained_on.first)
        ocean = _ocean(spec, spec.stamp())
        spec.check_fits(ocean, trained_on, manifest.get("normaliser"))
        spec = spec.resolved(ocean)
        return cls(bundle, bundle_identity(manifest), split, spec, spec.stamp())

    @property
    def data(self) -> str | None:
        """The data file (None: the synthetic ocean)."""
        return self.spec.path

    @property
    def data_name(self) -> str:
        """The data in results: the source's description for the synthetic ocean and a named
        source (no machine path), else the file's path."""
        named = self.spec.path is None or source_name(self.spec.path) is not None
        return self.spec.describe() if named else self.spec.path

    def manifest(self) -> dict:
        return self._checked_bundle().manifest

    def videos(self) -> VideoSet:
        """The split's videos (frames are read from the ocean on demand)."""
        return self.splits()[self.split]

    def splits(self) -> dict[str, VideoSet]:
        """The videos of every split, by split name."""
        return make_splits(_ocean(self.spec, self.data_stamp), self.spec.split)

    def model_names(self, requested: Sequence[str] | None = None) -> list[str]:
        """``requested`` (checked), or every model the bundle provides."""
        names = None if requested is None else list(requested)
        return list(load_forecasters(self._checked_bundle(), names))

    def forecasters(self, names: Sequence[str]) -> dict[str, Forecaster]:
        """The named forecasters, each built once per process."""
        self._checked_bundle()
        return {name: _forecaster(self.bundle, self.identity, name) for name in names}

    def _checked_bundle(self) -> Bundle:
        """The bundle, loaded once per process (again when its weights changed)."""
        bundle = _bundle(self.bundle)
        if bundle_identity(bundle.manifest) != self.identity:
            _bundle.cache_clear()
            _forecaster.cache_clear()
            bundle = _bundle(self.bundle)
        if bundle_identity(bundle.manifest) != self.identity:
            raise ValueError(f"the bundle at {self.bundle} is not the one these inputs name "
                             "(other weights); resolve the inputs again")
        return bundle


@functools.lru_cache(maxsize=2)
def _ocean(spec: DataSpec, data_stamp: tuple[int, int] | None) -> xr.Dataset:
    """The ocean Dataset ``spec`` names, read once per process (a progress bar while the
    synthetic ocean is first generated). ``data_stamp`` only keys the cache."""
    return spec.open(progress=True)


@functools.lru_cache(maxsize=2)
def _bundle(path: str) -> Bundle:
    return load_bundle(path)


@functools.lru_cache(maxsize=16)
def _forecaster(bundle: str, identity: str, name: str) -> Forecaster:
    """``identity`` only keys the cache, so other weights at the same path build anew."""
    return load_forecasters(_bundle(bundle), [name])[name]

