"""Where the app's ocean comes from, the test videos cut from it, and what a user picks in a
video (an init, a cell).

``OCEANLAB_SYNTH_REGIONS`` / ``OCEANLAB_SYNTH_FRAMES`` (optional) shrink the embedded
synthetic ocean to the first N regions / N frames (generated on the fly, not cached on disk),
for tests and quick looks. Unset, the full default set comes from ``load_synthetic`` (cached).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from oceanlab import atomic
from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.videos import SplitConfig, Video, VideoSet, make_splits
from oceanlab.forecast import valid_inits
from oceanlab.paths import cache_dir

ENV_SYNTH_REGIONS = "OCEANLAB_SYNTH_REGIONS"
ENV_SYNTH_FRAMES = "OCEANLAB_SYNTH_FRAMES"
MIN_VIDEO_FRAMES = FIRST_INIT + DEFAULT_LEADS + 1


@dataclass(frozen=True)
class DataSource:
    """Where the app's ocean comes from: the embedded synthetic set (``path`` None) or a
    NetCDF file cut into ``tile`` x ``tile`` regions. Hashable, so it can key caches."""

    path: str | None = None
    tile: int = 50
    label: str = ""

    @property
    def is_synthetic(self) -> bool:
        return self.path is None

    def describe(self) -> str:
        if self.is_synthetic:
            regions, frames = synthetic_size()
            size = "" if regions is None and frames is None else \
                f" (reduced: {regions or 'all'} regions, {frames or 'all'} frames)"
            return f"embedded synthetic SCB-like ocean{size}"
        return f"NetCDF file {self.label or Path(self.path).name} ({self.tile}x{self.tile} tiles)"


def _positive_env(name: str) -> int | None:
    raw = os.environ.get(name, "").strip()
    if not raw:
        return None
    if not raw.isdigit() or int(raw) < 1:
        raise ValueError(f"{name} must be a positive whole number, got {raw!r}")
    return int(raw)


def synthetic_size() -> tuple[int | None, int | None]:
    """(regions, frames) asked for by ``OCEANLAB_SYNTH_REGIONS`` / ``_FRAMES`` (None: default)."""
    return _positive_env(ENV_SYNTH_REGIONS), _positive_env(ENV_SYNTH_FRAMES)


def load_ocean(source: DataSource) -> xr.Dataset:
    """The ocean Dataset of ``source``; ValueError with the loader's message on bad input."""
    if source.is_synthetic:
        from oceanlab.data import synthetic

        regions, frames = synthetic_size()
        if regions is None and frames is None:
            return synthetic.load_synthetic()
        return synthetic.generate(regions=regions, n_frames=frames or synthetic.N_FRAMES)
    from oceanlab.data.io import open_ocean

    path = Path(source.path)
    if not path.is_file():
        raise ValueError(f"no file at {path}")
    try:
        return open_ocean(path, tile=source.tile)
    except ValueError:
        raise
    except (OSError, KeyError, TypeError, IndexError) as err:
        raise ValueError(f"{path.name} could not be read as NetCDF: {err}") from None


def save_upload(name: str, data: bytes) -> Path:
    """Keep an uploaded file in the cache folder, named by its content hash (a stable cache key)."""
    digest = hashlib.sha256(data).hexdigest()[:16]
    folder = cache_dir() / "uploads"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{digest}-{Path(name).name}"
    if not path.exists():
        atomic.write_bytes(path, data)
    return path


def split_config(n_time: int) -> SplitConfig:
    """The paper's splits (200-frame videos, 150 overlap) when the series is long enough,
    else one video per time block (for short files and the reduced test ocean)."""
    default = SplitConfig()
    if n_time // default.blocks >= default.length:
        return default
    length = n_time // default.blocks
    if length < MIN_VIDEO_FRAMES:
        raise ValueError(f"{n_time} frames are too few: the app needs {default.blocks} time "
                         f"blocks of at least {MIN_VIDEO_FRAMES} frames "
                         f"({default.blocks * MIN_VIDEO_FRAMES} frames)")
    return SplitConfig(length=length, overlap=0)


def test_videos(ocean: xr.Dataset) -> VideoSet:
    """The test split of ``ocean`` (see ``split_config``)."""
    return make_splits(ocean, split_config(ocean.sizes["time"]))["test"]


def video_labels(videos: VideoSet) -> list[str]:
    """One label per video: 'index: region, first day (frames)'."""
    times = videos.ocean["time"].values
    names = videos.ocean["region"].values
    return [f"{i}: {names[r]}, from {np.datetime_as_string(times[s], unit='D')}"
            for i, (r, s) in enumerate(zip(videos.region_index, videos.start, strict=True))]


def explorer_inits(video: Video, leads: int = DEFAULT_LEADS) -> np.ndarray:
    """Inits a user may pick in a video: every one with ``leads`` true frames after it."""
    return valid_inits(video.n_frames, leads, FIRST_INIT)


def init_label(video: Video, init: int) -> str:
    return f"frame {init} ({np.datetime_as_string(video.times[init], unit='h')})"


def default_cell(video: Video) -> tuple[int, int]:
    """The water cell nearest the grid's centre, as (y, x)."""
    ys, xs = np.nonzero(video.mask)
    if ys.size == 0:
        raise ValueError("this video has no water cell")
    ny, nx = video.mask.shape
    i = int(np.argmin((ys - (ny - 1) / 2) ** 2 + (xs - (nx - 1) / 2) ** 2))
    return int(ys[i]), int(xs[i])


def check_cell(video: Video, y: int, x: int) -> tuple[int, int]:
    """(y, x) as ints inside the grid; ValueError when off the grid."""
    ny, nx = video.mask.shape
    if not (0 <= y < ny and 0 <= x < nx):
        raise ValueError(f"cell ({y}, {x}) is off the {ny}x{nx} grid")
    return int(y), int(x)
