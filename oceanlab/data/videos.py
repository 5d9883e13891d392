"""Videos (overlapping windows of frames), splits with no shared frame, and the normaliser.

Each region's series is cut into ``blocks`` equal time blocks; block ``i`` of region ``r`` goes
to split ``pattern[(i + r) % blocks]`` (default ``A,B,V,A,T,B,V,A``, shifted one block per region).
On the default data a block is about 97 days, so one region's blocks cannot give every split
every season; shifting the pattern across regions does (the test split holds a different
season in each region). ``rotate=False`` gives every region the same pattern. Inside a block,
videos of ``length`` frames start every ``length - overlap`` frames. Videos never cross a
block edge, so no frame is in two splits. A split may instead name its blocks' frame
``edges`` (unequal blocks, the same in every region): the climate split
(``oceanlab.data.climate``) cuts contiguous blocks of whole years that way. ``spread_indices``
picks videos spread evenly over a split (evaluation, calibration and selection videos).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import xarray as xr

SPLITS = ("A", "B", "val", "test")
DEFAULT_PATTERN = ("A", "B", "val", "A", "test", "B", "val", "A")
AUTO_PATTERNS = (DEFAULT_PATTERN, ("A", "val", "test", "B"))
MIN_SPLIT_VIDEOS = 2  # the fewest videos ``auto_split`` gives any split


@dataclass(frozen=True)
class Video:
    """A stretch of true frames of one region.

    frames: (time, y, x) float32, degC, NaN on land.
    times: (time,) datetime64[ns].
    mask: (y, x) bool, True on water.
    lat, lon: (y, x) float degrees north / east.
    region: name of the region (or tile) the video was cut from.
    start: index of the video's first frame in the region's full series.
    """

    frames: np.ndarray
    times: np.ndarray
    mask: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    region: str = ""
    start: int = 0

    def __post_init__(self):
        if self.frames.ndim != 3:
            raise ValueError(f"Video.frames must be (time, y, x), got shape {self.frames.shape}")
        if self.times.shape != (self.frames.shape[0],):
            raise ValueError("Video.times must have one entry per frame")
        if self.mask.shape != self.frames.shape[1:]:
            raise ValueError("Video.mask must be (y, x) like the frames")

    @property
    def n_frames(self) -> int:
        return self.frames.shape[0]

    def to_xarray(self) -> xr.DataArray:
        """The frames as a CF-annotated ``(time, y, x)`` DataArray with lat/lon coords."""
        return xr.DataArray(
            self.frames,
            dims=("time", "y", "x"),
            coords={"time": self.times,
                    "lat": (("y", "x"), self.lat), "lon": (("y", "x"), self.lon)},
            name="sst",
            attrs={"units": "degC", "standard_name": "sea_surface_temperature",
                   "region": self.region},
        )


@dataclass(frozen=True)
class SplitConfig:
    """How to cut videos and splits. Frames are the data set's own time steps.

    edges: () for ``blocks`` equal blocks of the series; else ``blocks + 1`` increasing frame
    indices, block ``i`` being frames ``edges[i]..edges[i+1] - 1`` (then ``rotate`` is False:
    every region has the same blocks).
    """

    length: int = 200
    overlap: int = 150
    blocks: int = 8
    pattern: tuple[str, ...] = DEFAULT_PATTERN
    rotate: bool = True
    edges: tuple[int, ...] = ()

    def __post_init__(self):
        if self.length < 2 or not 0 <= self.overlap < self.length:
            raise ValueError(f"need length >= 2 and 0 <= overlap < length, got {self}")
        if len(self.pattern) != self.blocks:
            raise ValueError(f"pattern has {len(self.pattern)} entries for {self.blocks} blocks")
        unknown = set(self.pattern) - set(SPLITS)
        if unknown:
            raise ValueError(f"unknown split names {sorted(unknown)}; use {SPLITS}")
        if self.edges:
            edges = np.asarray(self.edges)
            if len(edges) != self.blocks + 1 or edges[0] < 0 or (np.diff(edges) <= 0).any():
                raise ValueError(f"block edges {list(self.edges)} must be {self.blocks + 1} "
                                 "increasing frame indices from 0 up")
            if self.rotate:
                raise ValueError("block edges give every region the same blocks: rotate=False")

    @property
    def stride(self) -> int:
        return self.length - self.overlap

    def spans(self, n_time: int) -> list[tuple[int, int]]:
        """(first frame, end frame) of each block on a series of ``n_time`` frames."""
        if self.edges:
            if self.edges[-1] > n_time:
                raise ValueError(f"the split's blocks end at frame {self.edges[-1]}, after the "
                                 f"{n_time} frames of the data; use --split auto or climate")
            return list(zip(self.edges[:-1], self.edges[1:], strict=True))
        block_len = n_time // self.blocks
        return [(b * block_len, (b + 1) * block_len) for b in range(self.blocks)]

    def videos_per_block(self, block_len: int) -> int:
        return 0 if block_len < self.length else (block_len - self.length) // self.stride + 1


@dataclass(frozen=True)
class VideoSet:
    """The videos of one split, as (region, start) indices into an ocean Dataset.

    Frames are materialised on demand, so a split costs no memory of its own.
    """

    ocean: xr.Dataset
    region_index: np.ndarray  # (video,) int
    start: np.ndarray  # (video,) int, first frame in the region's series
    length: int

    def __len__(self) -> int:
        return len(self.start)

    def __getitem__(self, i: int) -> Video:
        r, s = int(self.region_index[i]), int(self.start[i])
        sst = self.ocean["sst"]
        return Video(
            frames=np.asarray(sst.values[r, s:s + self.length], dtype=np.float32),
            times=self.ocean["time"].values[s:s + self.length],
            mask=self.ocean["mask"].values[r],
            lat=self.ocean["lat"].values[r],
            lon=self.ocean["lon"].values[r],
            region=str(self.ocean["region"].values[r]),
            start=s,
        )

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    def take(self, videos: list[int]) -> VideoSet:
        """The split's videos ``videos`` (indices into it), as a VideoSet."""
        return replace(self, region_index=self.region_index[videos], start=self.start[videos])

    def frames(self) -> np.ndarray:
        """All videos stacked: (video, time, y, x) float32 degC, NaN on land."""
        sst = self.ocean["sst"].values
        pairs = zip(self.region_index, self.start, strict=True)
        return np.stack([sst[r, s:s + self.length] for r, s in pairs])

    def masks(self) -> np.ndarray:
        """Water masks of all videos: (video, y, x) bool."""
        return self.ocean["mask"].values[self.region_index]

    def frame_ids(self) -> set[tuple[int, int]]:
        """Every (region, frame) pair any video of this split uses."""
        return {(int(r), int(f)) for r, s in zip(self.region_index, self.start, strict=True)
                for f in range(s, s + self.length)}


def video_index(n_time: int, n_regions: int, config: SplitConfig
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every video of ``config`` on a series of ``n_time`` frames in ``n_regions`` regions:
    (region, first frame, split name), each (video,). Empty when a block is shorter than a
    video."""
    spans = config.spans(n_time)
    regions, starts, names = [], [], []
    for r in range(n_regions):
        shift = r if config.rotate else 0
        for b, (start, end) in enumerate(spans):
            split = config.pattern[(b + shift) % config.blocks]
            for k in range(config.videos_per_block(end - start)):
                regions.append(r)
                starts.append(start + k * config.stride)
                names.append(split)
    return np.array(regions, int), np.array(starts, int), np.array(names, dtype=object)


def split_sizes(n_time: int, n_regions: int, config: SplitConfig) -> dict[str, int]:
    """Videos per split that ``config`` cuts from ``n_time`` frames in ``n_regions`` regions."""
    sizes = dict.fromkeys(SPLITS, 0)
    for split, (start, end) in zip(config.pattern, config.spans(n_time), strict=True):
        sizes[split] += config.videos_per_block(end - start) * n_regions
    return sizes


def auto_split(n_time: int, n_regions: int, min_frames: int,
               min_videos: int = MIN_SPLIT_VIDEOS) -> SplitConfig:
    """The split with the longest videos, up to the paper's 200 frames with a quarter of a
    video between starts, that gives every split at least ``min_videos`` videos of at least
    ``min_frames`` frames (a forecast's first init + leads + 1). The paper's 8-block pattern
    is preferred; 4 blocks (one per split) serve shorter series."""
    for length in range(SplitConfig.length, min_frames - 1, -1):
        for pattern in AUTO_PATTERNS:
            config = SplitConfig(length=length, overlap=length - max(1, length // 4),
                                 blocks=len(pattern), pattern=pattern)
            if min(split_sizes(n_time, n_regions, config).values()) >= min_videos:
                return config
    raise ValueError(
        f"{n_time} frames in {n_regions} region(s) are too few to give every split "
        f"{min_videos} videos of {min_frames} frames (first init + leads + 1); "
        f"{_frames_needed(n_regions, min_frames, min_videos)} frames would fit, or use fewer "
        "leads, an earlier first init or more tiles (a smaller --tile)")


def _frames_needed(n_regions: int, min_frames: int, min_videos: int) -> int:
    """The fewest frames for which ``auto_split`` finds a split."""
    n_time = min_frames * len(AUTO_PATTERNS[-1])
    while True:
        for pattern in AUTO_PATTERNS:
            config = SplitConfig(length=min_frames, overlap=min_frames - max(1, min_frames // 4),
                                 blocks=len(pattern), pattern=pattern)
            if min(split_sizes(n_time, n_regions, config).values()) >= min_videos:
                return n_time
        n_time += 1


def describe_split(config: SplitConfig, sizes: dict[str, int],
                   times: np.ndarray | None = None) -> str:
    """One line: the videos and how many each split holds (with ``times``, the (time,)
    datetime64 of the series, a split with block edges names each block's months)."""
    counts = ", ".join(f"{split} {sizes[split]}" for split in SPLITS)
    if config.edges and times is not None:
        spans = "; ".join(f"{split} {str(times[a])[:7]}..{str(times[b - 1])[:7]}"
                          for split, (a, b) in zip(config.pattern, config.spans(len(times)),
                                                   strict=True))
        blocks = f"blocks {spans}"
    elif config.edges:
        blocks = f"blocks at frames {','.join(map(str, config.edges))} ({','.join(config.pattern)})"
    else:
        blocks = f"{config.blocks} time blocks ({','.join(config.pattern)})"
    return (f"videos of {config.length} frames, {config.overlap} shared by neighbours, "
            f"{blocks}: {counts} videos")


def make_splits(ocean: xr.Dataset, config: SplitConfig = SplitConfig()) -> dict[str, VideoSet]:
    """Cut ``ocean`` into videos and assign them to the splits A, B, val, test."""
    n_time = ocean.sizes["time"]
    block_len = n_time // config.blocks
    if config.edges:
        short = [f"{name} ({end - start} frames)" for name, (start, end) in
                 zip(config.pattern, config.spans(n_time), strict=True)
                 if config.videos_per_block(end - start) == 0]
        if short:
            raise ValueError(f"blocks {', '.join(short)} are too short for videos of "
                             f"{config.length} frames; use --split auto or shorter videos")
    elif config.videos_per_block(block_len) == 0:
        raise ValueError(
            f"{n_time} frames make {config.blocks} blocks of {block_len} frames, too short for "
            f"videos of {config.length} frames; use videos of at most {block_len} frames, "
            f"at most {n_time // config.length} blocks (with a pattern of that length), "
            "or the split 'auto'"
        )
    missing = [s for s in SPLITS if s not in config.pattern]
    if missing:
        raise ValueError(f"the split pattern gives no block to {missing}")
    regions, starts, names = video_index(n_time, ocean.sizes["region"], config)
    return {s: VideoSet(ocean, regions[names == s], starts[names == s], config.length)
            for s in SPLITS}


def spread_indices(n_videos: int, n: int | None) -> list[int]:
    """Indices of ``n`` videos spread evenly over a split of ``n_videos`` (all when ``n`` is
    None or too big)."""
    if n is not None and n < 1:
        raise ValueError(f"--videos must be at least 1, got {n}")
    if n is None or n >= n_videos:
        return list(range(n_videos))
    return [int(i) for i in np.unique(np.linspace(0, n_videos - 1, n).round().astype(int))]


@dataclass(frozen=True)
class Normaliser:
    """Affine map of degC to [0, 1] fitted on Training Set A; land (NaN) becomes ``fill``."""

    lo: float
    hi: float

    @classmethod
    def fit(cls, frames: np.ndarray) -> Normaliser:
        """Fit on an array of degC frames (any shape); NaN (land) is ignored."""
        water = frames[np.isfinite(frames)]
        if water.size == 0:
            raise ValueError("cannot fit a normaliser on frames that are all land (NaN)")
        lo, hi = float(water.min()), float(water.max())
        if hi <= lo:
            hi = lo + 1.0
        return cls(lo, hi)

    @property
    def scale(self) -> float:
        """degC per normalised unit."""
        return self.hi - self.lo

    def transform(self, celsius: np.ndarray, fill: float | None = 0.0) -> np.ndarray:
        """degC -> [0, 1]; NaN land becomes ``fill`` (kept NaN when ``fill`` is None)."""
        out = (np.asarray(celsius, dtype=np.float32) - self.lo) / self.scale
        return out if fill is None else np.where(np.isfinite(out), out, np.float32(fill))

    def inverse(self, normalised: np.ndarray) -> np.ndarray:
        """[0, 1] -> degC."""
        return np.asarray(normalised, dtype=np.float32) * self.scale + self.lo

    def to_dict(self) -> dict:
        return {"lo": self.lo, "hi": self.hi}

    @classmethod
    def from_dict(cls, d: dict) -> Normaliser:
        return cls(float(d["lo"]), float(d["hi"]))
