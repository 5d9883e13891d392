"""A split's videos and a bundle's forecasters named by plain values (``Inputs``), so a unit
of work in another process or on another machine rebuilds them itself, once per process."""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from oceanlab.data.io import open_ocean
from oceanlab.data.synthetic import load_synthetic
from oceanlab.data.videos import SPLITS, SplitConfig, VideoSet, make_splits
from oceanlab.forecast import Forecaster
from oceanlab.models import load_forecasters
from oceanlab.registry import Bundle, bundle_identity, load_bundle


@dataclass(frozen=True)
class Inputs:
    """The videos of a split and a bundle's forecasters, named by plain values.

    bundle: the bundle folder; identity: ``bundle_identity`` of its manifest (a worker whose
    bundle differs refuses to run). split: "A", "B", "val" or "test"; split_config: how the
    videos are cut (the bundle's). data: a NetCDF file (an ocean file such as the synthetic
    cache, or a temperature file for ``open_ocean``), None for the synthetic ocean of
    ``data_seed``; data_stamp: (size in bytes, mtime in ns) of ``data``, so a changed file is
    read again and results stored for the old one are refused. Build it with ``resolve``.
    """

    bundle: str
    identity: str
    split: str
    split_config: SplitConfig
    data: str | None = None
    data_seed: int = 0
    data_stamp: tuple[int, int] | None = None

    @classmethod
    def resolve(cls, bundle: str | Path, split: str = "test", data: str | Path | None = None,
                data_seed: int = 0) -> Inputs:
        """Inputs of ``split`` for a bundle folder and a data file (None: synthetic)."""
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; use one of {SPLITS}")
        bundle = str(Path(bundle).resolve())
        manifest = load_bundle(bundle).manifest
        stamp = None
        if data is not None:
            data = str(Path(data).resolve())
            if not Path(data).is_file():
                raise FileNotFoundError(f"no data file {data}")
            stat = os.stat(data)
            stamp = (stat.st_size, stat.st_mtime_ns)
        return cls(bundle, bundle_identity(manifest), split, bundle_split_config(manifest),
                   data, data_seed, stamp)

    @property
    def data_name(self) -> str:
        return f"synthetic (seed {self.data_seed})" if self.data is None else self.data

    def manifest(self) -> dict:
        return self._checked_bundle().manifest

    def videos(self) -> VideoSet:
        """The split's videos (frames are read from the ocean on demand)."""
        ocean = _ocean(self.data, self.data_seed, self.data_stamp)
        return make_splits(ocean, self.split_config)[self.split]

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
def _ocean(data: str | None, data_seed: int, data_stamp: tuple[int, int] | None) -> xr.Dataset:
    """The ocean Dataset of a NetCDF file (an ocean file, else a temperature file), or the
    synthetic ocean of ``data_seed`` (a progress bar while it is first generated).
    ``data_stamp`` only keys the cache."""
    if data is None:
        return load_synthetic(data_seed, progress=True)
    try:
        ds = xr.open_dataset(data)
    except (OSError, ValueError):  # not for xarray's engines: open_ocean says why
        return open_ocean(data)
    with ds:
        if "mask" in ds and "sst" in ds and ds["sst"].dims == ("region", "time", "y", "x"):
            return ds.load()
    return open_ocean(data)


@functools.lru_cache(maxsize=2)
def _bundle(path: str) -> Bundle:
    return load_bundle(path)


@functools.lru_cache(maxsize=16)
def _forecaster(bundle: str, identity: str, name: str) -> Forecaster:
    """``identity`` only keys the cache, so other weights at the same path build anew."""
    return load_forecasters(_bundle(bundle), [name])[name]


def bundle_split_config(manifest: dict) -> SplitConfig:
    """The split the bundle was trained with (``manifest["split"]["config"]``), else the default."""
    config = manifest.get("split", {}).get("config")
    if not config:
        return SplitConfig()
    return SplitConfig(**{**config, "pattern": tuple(config["pattern"])})


def spread_indices(n_videos: int, n: int | None) -> list[int]:
    """Indices of ``n`` videos spread evenly over ``n_videos`` (all when ``n`` is None or too
    big)."""
    if n is not None and n < 1:
        raise ValueError(f"--videos must be at least 1, got {n}")
    if n is None or n >= n_videos:
        return list(range(n_videos))
    return [int(i) for i in np.unique(np.linspace(0, n_videos - 1, n).round().astype(int))]
