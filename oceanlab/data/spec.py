"""One data specification (``DataSpec``): everything that turns a NetCDF file, or the embedded
synthetic ocean, into the videos a bundle is trained, evaluated and flown on.

A spec names the source (a file and how to read it: variable, coordinates, mask, units,
anomaly, tiles; or the synthetic ocean's seed), how the series is cut into videos (a
``SplitConfig``; None for ``--split auto``: the climate split on monthly data, else
``auto_split``; "climate" for the climate split on any data), and the forecast window it must
hold (``first`` init and ``leads``). ``resolved(ocean)`` fixes the split (and a file's tile,
"auto" until then) and checks that every split has videos that hold that window; the
bundle's manifest records the resolved spec under ``data_spec``, so ``evaluate``, ``mission``
and the app read the bundle's own data by default.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.climate import CLIMATE, climate_split, is_monthly
from oceanlab.data.sources import local_path, portable, source_name
from oceanlab.data.tiles import describe_tiles, parse_tile
from oceanlab.data.videos import (
    SPLITS,
    SplitConfig,
    VideoSet,
    auto_split,
    describe_split,
    make_splits,
    split_sizes,
)

OLD_TILE = 50  # the tile every file was cut into before the tile was recorded
READING_FIELDS = ("var", "time", "lat", "lon", "depth", "mask", "no_mask", "units", "anomaly",
                  "tile", "min_water")


@dataclass(frozen=True)
class DataSpec:
    """Where the frames come from and how they are cut. Frozen and hashable (a cache key).

    path: a NetCDF temperature or ocean file; None for the embedded synthetic ocean of
    ``seed`` (``regions`` / ``frames``: only its first N regions / frames, generated on the
    fly). var, time, lat, lon, depth, mask: names in the file (None: found); no_mask: apply no
    mask variable; units: "degC" or "K", overriding the file; anomaly: the variable is a
    temperature anomaly; tile, min_water: ``to_ocean``'s tiles (tile: "auto", "whole" or
    "NxM" cells, any form ``parse_tile`` reads given; old manifests' ints read as N x N).
    split: how videos are cut (None: auto; "climate": the climate split). leads: frames
    ahead; first: the first init (last observed frame).
    """

    path: str | None = None
    seed: int = 0
    regions: int | None = None
    frames: int | None = None
    var: str | None = None
    time: str | None = None
    lat: str | None = None
    lon: str | None = None
    depth: str | None = None
    mask: str | None = None
    no_mask: bool = False
    units: str | None = None
    anomaly: bool = False
    tile: str = "auto"
    min_water: float = 0.2
    split: SplitConfig | str | None = None
    leads: int = DEFAULT_LEADS
    first: int = FIRST_INIT

    def __post_init__(self):
        if self.leads < 1:
            raise ValueError(f"leads must be at least 1, got {self.leads}")
        if self.first < 1:
            raise ValueError(f"the first init must be at least 1, got {self.first}")
        if self.path is not None and (self.regions is not None or self.frames is not None):
            raise ValueError("regions and frames shrink the synthetic ocean only, not a file")
        if isinstance(self.split, str) and self.split != CLIMATE:
            raise ValueError(f"split {self.split!r}: a SplitConfig, None (auto) or {CLIMATE!r}")
        object.__setattr__(self, "tile", parse_tile(self.tile))  # one spelling per tile

    @property
    def is_synthetic(self) -> bool:
        return self.path is None

    @property
    def min_frames(self) -> int:
        """Frames a video needs to hold one forecast: ``first + leads + 1``."""
        return self.first + self.leads + 1

    def describe(self) -> str:
        """The source in a few words (for messages and captions)."""
        if self.is_synthetic:
            reduced = ("" if self.regions is None and self.frames is None else
                       f", first {self.regions or 'all'} regions x {self.frames or 'all'} frames")
            return f"the synthetic ocean (seed {self.seed}{reduced})"
        kind = "anomaly file" if self.anomaly else "file"
        named = source_name(self.path)
        return f"{kind} {Path(self.path).name}" + (f" (--data {named})" if named else "")

    def reading(self) -> dict:
        """``open_ocean``'s keyword arguments."""
        options = {name: getattr(self, name) for name in READING_FIELDS if name != "no_mask"}
        options["mask"] = False if self.no_mask else self.mask
        return options

    def open(self, progress: bool = False) -> xr.Dataset:
        """The ocean Dataset: ``(region, time, y, x)`` degC (or anomaly) ``sst`` with its mask.
        A missing file is a FileNotFoundError; a file that cannot be read, a ValueError."""
        from oceanlab.data import synthetic
        from oceanlab.data.io import open_ocean

        if self.is_synthetic:
            if self.regions is None and self.frames is None:
                return synthetic.load_synthetic(self.seed, progress=progress)
            return synthetic.generate(seed=self.seed, regions=self.regions,
                                      n_frames=self.frames or synthetic.N_FRAMES)
        return open_ocean(self.path, **self.reading())

    def stamp(self) -> tuple[int, int] | None:
        """(size in bytes, mtime in ns) of the file, so a changed file is read again."""
        if self.is_synthetic:
            return None
        stat = os.stat(self.path)
        return stat.st_size, stat.st_mtime_ns

    def choose_split(self, ocean: xr.Dataset) -> tuple[SplitConfig, str]:
        """The split of ``ocean`` and why: the one given; "climate": ``climate_split``; None
        (auto): the climate split on monthly data when the record is long enough, else
        ``auto_split`` (the longest videos that give every split 2)."""
        if isinstance(self.split, SplitConfig):
            return self.split, "as given"
        times, n_regions = ocean["time"].values, ocean.sizes["region"]
        if self.split == CLIMATE:
            return climate_split(times, n_regions, self.first, self.leads)
        monthly = ""
        if is_monthly(times):
            try:
                return climate_split(times, n_regions, self.first, self.leads)
            except ValueError as err:
                monthly = f"monthly frames, but {err}; so "
        config = auto_split(ocean.sizes["time"], n_regions, self.min_frames)
        return config, (f"{monthly}the longest videos (up to 200 frames) that give every "
                        "split 2 or more")

    def resolved(self, ocean: xr.Dataset) -> DataSpec:
        """This spec with its split fixed for ``ocean`` (``choose_split``) and a file's tile
        the one ``ocean`` was cut into, after checking that every split has a video of at
        least ``min_frames`` frames. Fails with one line that says what would fit."""
        n_time, n_regions = ocean.sizes["time"], ocean.sizes["region"]
        split = self.choose_split(ocean)[0]
        if split.length < self.min_frames:
            raise ValueError(
                f"videos of {split.length} frames cannot hold an init from frame {self.first} "
                f"with {self.leads} leads ({self.min_frames} frames); use --split auto, longer "
                f"videos, fewer leads or an earlier --first")
        sizes = split_sizes(n_time, n_regions, split)
        empty = [name for name in SPLITS if sizes[name] == 0]
        if empty:
            raise ValueError(
                f"{n_time} frames give no video of {split.length} frames to {', '.join(empty)} "
                f"with {split.blocks} time blocks; use --split auto or shorter videos "
                f"(at most {n_time // split.blocks} frames)")
        from oceanlab.data.io import is_anomaly

        tile = self.tile if self.is_synthetic else ocean.attrs.get("tile", self.tile)
        return dataclasses.replace(self, split=split, anomaly=self.anomaly or is_anomaly(ocean),
                                   tile=tile)

    def splits(self, ocean: xr.Dataset) -> dict[str, VideoSet]:
        """The videos of every split of ``ocean`` (the split resolved first)."""
        return make_splits(ocean, self.resolved(ocean).split)

    def split_summary(self, ocean: xr.Dataset) -> str:
        """One line: how a file was cut into regions, the split chosen for ``ocean`` (and why,
        when chosen) and its videos per split."""
        split = self.resolved(ocean).split
        why = self.choose_split(ocean)[1]
        chosen = "" if why == "as given" else f"--split {split_text(self.split)} chose {why}; "
        tiles = "" if self.is_synthetic else f"{self.tiles_summary(ocean)}; "
        sizes = split_sizes(ocean.sizes["time"], ocean.sizes["region"], split)
        return tiles + chosen + describe_split(split, sizes, ocean["time"].values)

    def tiles_summary(self, ocean: xr.Dataset) -> str:
        """How the file was cut into ``ocean``'s regions, e.g. "the whole grid (13x57 cells)
        as one region (--tile auto)"."""
        shape = tuple(ocean.sizes[d] for d in ("y", "x"))
        grid = tuple(int(n) for n in str(ocean.attrs.get("grid", "x".join(map(str, shape))))
                     .split("x"))
        asked = ocean.attrs.get("tile_asked", ocean.attrs.get("tile", self.tile))
        return describe_tiles(asked, shape, grid, ocean.sizes["region"])

    def check_fits(self, ocean: xr.Dataset, trained_on: DataSpec, normaliser: dict | None
                   ) -> None:
        """Refuse data a bundle's models cannot forecast: an anomaly field for a bundle
        ``trained_on`` absolute temperatures (or the other way round), or values far outside
        the range its normaliser was fitted on (``{"lo", "hi"}`` in degC)."""
        from oceanlab.data.io import is_anomaly

        anomaly = self.anomaly or is_anomaly(ocean)
        if anomaly != trained_on.anomaly:
            raise ValueError(
                f"{self.describe()} holds {'anomalies' if anomaly else 'temperatures'} but the "
                f"bundle was trained on {'anomalies' if trained_on.anomaly else 'temperatures'}"
                f" ({trained_on.describe()}): train a bundle on it")
        if normaliser is None:
            return
        lo, hi = float(normaliser["lo"]), float(normaliser["hi"])
        sst = ocean["sst"].values
        low, high = (float(v) for v in np.nanpercentile(sst, [1, 99]))
        if high < lo - (hi - lo) or low > hi + (hi - lo):
            raise ValueError(
                f"{self.describe()} ({low:.2f}..{high:.2f} degC) lies far outside the range "
                f"this bundle's normaliser was fitted on ({lo:.2f}..{hi:.2f} degC, "
                f"{trained_on.describe()}): train a bundle on it")

    def to_dict(self) -> dict:
        """JSON-ready fields (the split as a dict, "climate" or None; a named source's file
        by its name, ``portable``)."""
        d = asdict(self)
        if self.path is not None:
            d["path"] = portable(self.path)
        if isinstance(self.split, SplitConfig):
            d["split"] = {**asdict(self.split), "pattern": list(self.split.pattern),
                          "edges": list(self.split.edges)}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> DataSpec:
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - fields
        if unknown:
            raise ValueError(f"unknown data spec fields {sorted(unknown)}")
        path = None if d.get("path") is None else local_path(d["path"])
        return cls(**{**d, "path": path, "split": split_from_dict(d.get("split"))})

    @classmethod
    def from_manifest(cls, manifest: dict) -> DataSpec:
        """The spec a bundle was trained on: ``data_spec``, else (older bundles) the data
        source, split and leads its manifest records (a file cut, as then, in 50x50 tiles)."""
        if "data_spec" in manifest:
            return cls.from_dict(manifest["data_spec"])
        data = manifest.get("data", {})
        split = manifest.get("split", {}).get("config")
        path = data.get("path") if data.get("source") == "file" else None
        return cls(path=path, tile="auto" if path is None else OLD_TILE,
                   seed=int(data.get("seed", 0)), split=split_from_dict(split or None),
                   leads=int(manifest.get("config", {}).get("leads", DEFAULT_LEADS)))


def split_from_dict(d: dict | str | None) -> SplitConfig | str | None:
    """A manifest's split: a SplitConfig's fields (lists for its tuples), "climate" or None."""
    if d is None or isinstance(d, str):
        return d
    return SplitConfig(**{**d, "pattern": tuple(d["pattern"]),
                          "edges": tuple(d.get("edges", ()))})


def parse_split(text: str) -> SplitConfig | str | None:
    """``--split``: "auto" (None), "climate" (the climate split, chosen for the data),
    "paper" (200-frame videos, 150 shared, 8 blocks) or ``LENGTH:OVERLAP[:PATTERN[:EDGES]]``
    with PATTERN a comma list of A, B, val, test (default: the paper's 8 blocks when the
    pattern is omitted) and EDGES the blocks' first frames and the end, as commas (no
    rotation across regions)."""
    text = text.strip()
    if text == "auto":
        return None
    if text == CLIMATE:
        return CLIMATE
    if text == "paper":
        return SplitConfig()
    parts = text.split(":")
    try:
        length, overlap = int(parts[0]), int(parts[1])
        edges = tuple(int(e) for e in parts[3].split(",")) if len(parts) > 3 else ()
    except (IndexError, ValueError):
        raise ValueError(f"--split {text!r}: use auto, climate, paper or "
                         "LENGTH:OVERLAP[:PATTERN[:EDGES]] (e.g. 24:18, 24:18:A,val,test,B or "
                         "30:18:A,B,val,test:0,180,228,276,372)") from None
    if len(parts) > 4:
        raise ValueError(f"--split {text!r}: at most LENGTH:OVERLAP:PATTERN:EDGES")
    if len(parts) > 2:
        pattern = tuple(p.strip() for p in parts[2].split(","))
        return SplitConfig(length=length, overlap=overlap, blocks=len(pattern), pattern=pattern,
                           rotate=not edges, edges=edges)
    return SplitConfig(length=length, overlap=overlap)


def split_text(split: SplitConfig | str | None) -> str:
    """The ``--split`` value that gives ``split``."""
    if split is None:
        return "auto"
    if isinstance(split, str):
        return split
    if split == SplitConfig():
        return "paper"
    text = f"{split.length}:{split.overlap}:{','.join(split.pattern)}"
    return text + (f":{','.join(map(str, split.edges))}" if split.edges else "")
