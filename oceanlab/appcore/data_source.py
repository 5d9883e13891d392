"""Where the app's ocean comes from, and the checks between a user's file and memory.

The app reads data through a ``DataSpec`` (``oceanlab.data.spec``): by default the chosen
bundle's own data (``bundle_data``), else the embedded synthetic ocean of another seed, an
uploaded NetCDF file (kept by ``save_upload``) or a file in the server's allowed data folder
(``server_file``). Every message meant for the user (a ``DataError``) names the user's file,
never a server path.

Environment variables (all optional):

- ``OCEANLAB_SYNTH_REGIONS`` / ``OCEANLAB_SYNTH_FRAMES``: the synthetic ocean shrunk to its
  first N regions / N frames (generated on the fly, not cached on disk), for tests and quick
  looks: ``DataSpec(regions=N, frames=N)``;
- ``OCEANLAB_DATA_DIR``: the folder whose files the app may read on the server; unset, the
  app reads no server file but the bundles' own data.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import re
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from oceanlab import atomic
from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.labels import place_text, time_step
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import Video, VideoSet
from oceanlab.forecast import valid_inits
from oceanlab.paths import cache_dir

ENV_SYNTH_REGIONS = "OCEANLAB_SYNTH_REGIONS"
ENV_SYNTH_FRAMES = "OCEANLAB_SYNTH_FRAMES"
ENV_DATA_DIR = "OCEANLAB_DATA_DIR"
# The first bytes of a NetCDF file: classic, 64-bit offset, CDF-5, or HDF5 (netCDF-4), whose
# signature may follow a user block of 512, 1024, 2048... bytes.
CLASSIC_SIGNATURES = (b"CDF\x01", b"CDF\x02", b"CDF\x05")
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
HDF5_OFFSETS = (0, 512, 1024, 2048, 4096)
HEAD_BYTES = HDF5_OFFSETS[-1] + len(HDF5_SIGNATURE)  # what the signature check reads
# float32 copies of the field alive at once while a file is cut into tiles (the field, its
# gap-filled copy, the stacked tiles), on top of the field as xarray decodes it.
WORKING_COPIES = 3
PROBE_FRAMES = 24  # frames read to find what a file holds


class DataError(ValueError):
    """Why data cannot be used, in words for the user (their file's name, no server path)."""


def _positive_env(name: str) -> int | None:
    raw = os.environ.get(name, "").strip()
    if not raw:
        return None
    if not raw.isdigit() or int(raw) < 1:
        raise ValueError(f"{name} must be a positive whole number, got {raw!r}")
    return int(raw)


def synthetic_size() -> tuple[int | None, int | None]:
    """(regions, frames) asked for by ``OCEANLAB_SYNTH_REGIONS`` / ``_FRAMES`` (None: all)."""
    return _positive_env(ENV_SYNTH_REGIONS), _positive_env(ENV_SYNTH_FRAMES)


def synthetic_spec(seed: int = 0, base: DataSpec | None = None) -> DataSpec:
    """The embedded synthetic ocean of ``seed`` as the app reads it (reduced by the
    environment, see the module docstring), with ``base``'s forecast window."""
    regions, frames = synthetic_size()
    base = base or DataSpec()
    return DataSpec(seed=seed, regions=regions, frames=frames, leads=base.leads,
                    first=base.first)


def bundle_data(manifest: dict) -> DataSpec:
    """The bundle's own data (``DataSpec.from_manifest``) as the app reads it: a synthetic
    ocean is reduced as the environment asks, its recorded split kept only when the size is
    the one it was trained on (else the split is chosen for the data: ``auto``)."""
    own = DataSpec.from_manifest(manifest)
    if not own.is_synthetic:
        return own
    regions, frames = synthetic_size()
    if (regions, frames) == (None, None) or (regions, frames) == (own.regions, own.frames):
        return own
    return dataclasses.replace(own, regions=regions, frames=frames, split=None)


def same_source(a: DataSpec, b: DataSpec) -> bool:
    """Whether two specs read the same frames (file or synthetic seed and size)."""
    return (a.path, a.seed, a.regions, a.frames) == (b.path, b.seed, b.regions, b.frames)


def size_text(n_bytes: float) -> str:
    """Bytes in words: '512 bytes', '3.2 MB', '1.5 GB'."""
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= size:
            return f"{n_bytes / size:.1f} {unit}"
    return f"{int(n_bytes)} bytes"


# ---- uploads and server files ----------------------------------------------------------------


def safe_name(name: str) -> str:
    """A file name from a browser, kept to its last part and plain characters."""
    base = Path(str(name).replace("\\", "/")).name
    clean = re.sub(r"[^A-Za-z0-9._-]+", "_", base).strip("._") or "upload.nc"
    return clean[-120:]


def check_netcdf_bytes(name: str, head: bytes, size: int, limit: int | None = None) -> None:
    """Refuse, with its own message each, an empty file, one over ``limit`` bytes and one that
    is not NetCDF (``head``: its first ``HEAD_BYTES`` bytes, or all of a shorter file)."""
    if size == 0:
        raise DataError(f"{name} is empty (0 bytes)")
    if limit is not None and size > limit:
        raise DataError(f"{name} is {size_text(size)}, more than the {size_text(limit)} "
                        "a file may have here")
    hdf5 = any(head[k:k + len(HDF5_SIGNATURE)] == HDF5_SIGNATURE for k in HDF5_OFFSETS)
    if not (head[:4] in CLASSIC_SIGNATURES or hdf5):
        raise DataError(f"{name} is not a NetCDF file (it starts with neither the NetCDF nor "
                        "the HDF5 signature); upload a .nc file of NetCDF-3 or NetCDF-4 data")


def save_upload(name: str, data: bytes, limit: int | None = None) -> Path:
    """Check an uploaded file (``check_netcdf_bytes``) and keep it in the cache folder as
    ``uploads/<content hash>/<its name>``: the hash keys caches, the name labels it."""
    name = safe_name(name)
    check_netcdf_bytes(name, data[:HEAD_BYTES], len(data), limit)
    digest = hashlib.sha256(data).hexdigest()[:16]
    path = cache_dir() / "uploads" / digest / name
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic.write_bytes(path, data)
    return path


def data_folder() -> Path | None:
    """The folder ``OCEANLAB_DATA_DIR`` allows the app to read files from (None: no folder,
    so no server file may be read)."""
    raw = os.environ.get(ENV_DATA_DIR, "").strip()
    return Path(raw).expanduser().resolve() if raw else None


def server_file(text: str, folder: Path | None) -> Path:
    """The file ``text`` names inside ``folder`` (relative to it, or absolute inside it).
    A path with ``..``, outside the folder, or leading out of it through a symbolic link is
    refused with one message that does not say whether such a file exists."""
    if folder is None:
        raise DataError("reading files on this server is off (no data folder is set)")
    text = text.strip()
    refused = DataError(f"{text!r} is not inside the data folder: give a path inside it, "
                        "without '..'")
    given = Path(text)
    if not text or ".." in given.parts:
        raise refused
    root = folder.resolve()
    candidate = given if given.is_absolute() else root / given
    if not Path(os.path.abspath(candidate)).is_relative_to(root):
        raise refused
    real = candidate.resolve()  # follows every symbolic link on the way
    if not real.is_relative_to(root):
        raise refused
    if not real.is_file():
        raise DataError(f"no file {text!r} in the data folder")
    with open(real, "rb") as f:
        check_netcdf_bytes(given.name, f.read(HEAD_BYTES), real.stat().st_size)
    return real


def folder_files(folder: Path | None, limit: int = 50) -> list[str]:
    """Up to ``limit`` NetCDF files in ``folder`` (paths relative to it), for a hint."""
    if folder is None or not folder.is_dir():
        return []
    found = sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                   if p.suffix in (".nc", ".nc4", ".cdf", ".netcdf")
                   and p.resolve().is_relative_to(folder) and p.is_file())
    return found[:limit]


# ---- memory ----------------------------------------------------------------------------------


def available_memory() -> int | None:
    """Bytes of memory free for new data (``MemAvailable``), None when unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def decoded_bytes(path: str | Path) -> int:
    """Bytes a file's largest field takes once decoded and cut into tiles (read from its
    header, no data loaded): the decoded field plus ``WORKING_COPIES`` float32 copies; an
    ocean file (already tiled) is loaded as stored."""
    from oceanlab.data.io import is_ocean

    with xr.open_dataset(path) as ds:
        fields = [v for v in ds.data_vars.values() if v.ndim >= 3]
        if not fields:
            return 0
        largest = max(fields, key=lambda v: v.size)
        copies = 0 if is_ocean(ds) else WORKING_COPIES * 4
        return int(largest.size * (largest.dtype.itemsize + copies))


def check_memory(path: str | Path, name: str, available: int | None = None) -> None:
    """Refuse a file whose decoded size would not fit in the memory free now (``available``
    bytes, default ``available_memory()``), before any of its data is loaded."""
    available = available_memory() if available is None else available
    if available is None:
        return
    try:
        needed = decoded_bytes(path)
    except Exception as err:  # xarray raises many kinds for files it cannot read
        raise DataError(f"{name} could not be read as NetCDF ({_scrub(err, path, name)})"
                        ) from None
    if needed > available:
        raise DataError(f"{name} would take about {size_text(needed)} of memory once decoded, "
                        f"more than the {size_text(available)} free on this server; cut it "
                        "to fewer frames or a smaller area first")


# ---- what a file holds -----------------------------------------------------------------------


@dataclass(frozen=True)
class Detected:
    """What reading a file finds, to prefill the data fields.

    ocean_file: an ocean file (``oceanlab data tile``), read as stored (no reading options);
    fields, times, depths, masks: candidate names in the file; var, time, depth, mask, units,
    anomaly: what the automatic reading picks (None: none found); problem: why the automatic
    reading fails (then the fields must be set by hand), else None; shape: (y, x) cells of
    the picked variable's grid (its last two dimensions), None when there is none; n_time:
    its frames (the length of the picked time axis), None when there is none.
    """

    ocean_file: bool = False
    fields: tuple[str, ...] = ()
    times: tuple[str, ...] = ()
    depths: tuple[str, ...] = ()
    masks: tuple[str, ...] = ()
    var: str | None = None
    time: str | None = None
    depth: str | None = None
    mask: str | None = None
    units: str | None = None
    anomaly: bool = False
    problem: str | None = None
    shape: tuple[int, int] | None = None
    n_time: int | None = None


def detect(path: str | Path, name: str) -> Detected:
    """What ``open_ocean`` would read from a file, found on its first ``PROBE_FRAMES`` frames."""
    from oceanlab.data import cf, io
    from oceanlab.data.calendars import is_cftime

    try:
        ds = xr.open_dataset(path)
    except Exception as err:  # xarray raises many kinds for files it cannot read
        raise DataError(f"{name} could not be read as NetCDF ({_scrub(err, path, name)})"
                        ) from None
    with ds:
        if io.is_ocean(ds):
            return Detected(ocean_file=True, fields=("sst",), var="sst", units="degC",
                            anomaly=io.is_anomaly(ds))
        fields = tuple(str(n) for n, v in ds.data_vars.items()
                       if v.ndim >= 3 and v.dtype.kind in "fiu")
        times = tuple(str(n) for n, v in ds.variables.items() if v.ndim == 1 and (
            v.dtype.kind == "M" or (v.dtype == object and is_cftime(v.values[:1]))))
        probe = ds.isel({ds[t].dims[0]: slice(0, PROBE_FRAMES) for t in times})
        found, problem, anomaly = None, None, False
        for anomaly in (False, True):  # an anomaly field is refused unless asked for
            try:
                found = io.select_temperature(probe, min_frames=1, anomaly=anomaly)
                break
            except ValueError as err:
                problem = problem or _scrub(err, path, name)
            except Exception as err:  # e.g. a truncated file fails when data is read
                problem = problem or _scrub(err, path, name)
                break
        var = found.attrs["source_variable"] if found is not None else (
            fields[0] if fields else None)
        dims = set(ds[var].dims) if var else set()
        on_field = [t for t in times if ds[t].dims[0] in dims]
        depths = tuple(str(n) for n, v in ds.variables.items() if v.ndim == 1
                       and v.dims[0] in dims and str(n).lower() in cf.DEPTH_NAMES)
        masks = tuple(cf.mask_variables(ds, ds[var])) if var else ()
        units = found.attrs.get("source_units") if found is not None else (
            ds[var].attrs.get("units") if var else None)
        return Detected(
            fields=fields, times=times, depths=depths, masks=masks, var=var,
            time=on_field[0] if on_field else None, depth=depths[0] if depths else None,
            mask=masks[0] if masks else None, units=units,
            anomaly=bool(found is not None and anomaly),
            problem=None if found is not None else problem,
            shape=tuple(int(n) for n in ds[var].shape[-2:]) if var else None,
            n_time=int(ds[on_field[0]].size) if on_field else None)


def default_tile(shape: tuple[int, int] | None, n_time: int | None = None,
                 min_frames: int = 1) -> str:
    """The tile the app offers for a grid of ``shape`` (y, x) cells, as the Tile field
    writes it (e.g. ``"13x57"``): what ``auto`` cuts (``tiles.choose_tile``: the whole grid
    when small, else 50x50 where the grid holds it), unless a record of ``n_time`` frames
    needs more regions to give every split videos of ``min_frames`` frames (``auto_split``):
    then squares of the grid's shorter side (at most 50), then of 16 cells, the first that
    does. ``"auto"`` when the shape is unknown."""
    from oceanlab.data.tiles import MIN_TILE, PAPER_TILE, choose_tile
    from oceanlab.data.videos import auto_split

    if shape is None:
        return "auto"
    ny, nx = shape
    side = min(ny, nx, PAPER_TILE)
    candidates = [choose_tile(ny, nx), (side, side), (16, 16)]
    candidates = [c for c in dict.fromkeys(candidates) if min(c) >= MIN_TILE and c[0] <= ny
                  and c[1] <= nx]
    for ty, tx in candidates if n_time else []:
        try:
            auto_split(n_time, (ny // ty) * (nx // tx), min_frames)
        except ValueError:
            continue
        return f"{ty}x{tx}"
    ty, tx = candidates[0] if candidates else choose_tile(ny, nx)
    return f"{ty}x{tx}"


def leads_that_fit(ocean: xr.Dataset, spec: DataSpec, most: int) -> list[int]:
    """The leads 1..``most`` for which ``spec`` cuts ``ocean`` into videos that hold a
    forecast in every split (its split, or ``auto``; ``DataSpec.resolved``)."""
    fits = []
    for leads in range(1, most + 1):
        try:
            dataclasses.replace(spec, leads=leads).resolved(ocean)
        except ValueError:
            continue
        fits.append(leads)
    return fits


def leads_text(fits: list[int]) -> str:
    """'1 to 3', '2' or 'none' (``fits`` ascending)."""
    if not fits:
        return "none"
    if len(fits) == 1:
        return str(fits[0])
    if fits == list(range(fits[0], fits[-1] + 1)):
        return f"{fits[0]} to {fits[-1]}"
    return ", ".join(str(n) for n in fits)


# ---- reading ---------------------------------------------------------------------------------


def _scrub(err: Exception, path: str | Path, name: str) -> str:
    """An error's first line with the server path of the file replaced by its name (and any
    other mention of its folder dropped)."""
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    for form in (Path(path), Path(path).resolve()):
        text = text.replace(str(form), name).replace(f"{form.parent}{os.sep}", "")
    return text


_GENERATING = threading.Lock()


def needs_generating(spec: DataSpec) -> bool:
    """Whether reading ``spec`` first generates the full synthetic ocean (not cached yet)."""
    from oceanlab.data import synthetic

    return (spec.is_synthetic and spec.regions is None and spec.frames is None
            and not synthetic.cache_path(spec.seed).exists())


def generate_synthetic(seed: int, progress=None) -> None:
    """Generate the full synthetic ocean of ``seed`` into the cache unless it is there;
    ``progress(done, total)`` as it goes. One generation at a time (others wait for it)."""
    from oceanlab.data import synthetic

    with _GENERATING:
        if not synthetic.cache_path(seed).exists():
            synthetic.load_synthetic(seed, progress=progress or False)


def load_ocean(spec: DataSpec, name: str | None = None) -> xr.Dataset:
    """The ocean Dataset of ``spec``; a file is checked against the memory free first.
    ``name``: the file's name in messages (default: its own). DataError on bad input."""
    if spec.is_synthetic:
        return spec.open()
    name = name or Path(spec.path).name
    if not Path(spec.path).is_file():
        raise DataError(f"{name} is not on this server (any more)")
    check_memory(spec.path, name)
    try:
        return spec.open()
    except (ValueError, OSError, KeyError, TypeError, IndexError, RuntimeError) as err:
        raise DataError(f"{name} cannot be used: {_scrub(err, spec.path, name)}") from None


def test_videos(ocean: xr.Dataset, spec: DataSpec) -> VideoSet:
    """The test split of ``ocean`` cut as ``spec`` says (``DataSpec.splits``)."""
    return spec.splits(ocean)["test"]


def video_labels(videos: VideoSet) -> list[str]:
    """One label per video: 'index: region, first frame' (its day; its month for monthly
    frames)."""
    times = videos.ocean["time"].values
    names = videos.ocean["region"].values
    step = time_step(times)
    return [f"{i}: {names[r]}, from {step.date(times[s])}"
            for i, (r, s) in enumerate(zip(videos.region_index, videos.start, strict=True))]


def explorer_inits(video: Video, leads: int = DEFAULT_LEADS, first: int = FIRST_INIT
                   ) -> np.ndarray:
    """Inits a user may pick in a video: every one from ``first`` with ``leads`` true frames
    after it."""
    return valid_inits(video.n_frames, leads, first)


def init_label(video: Video, init: int) -> str:
    """'frame 12 (2015-01)' for monthly frames, 'frame 10 (2000-01-03T12)' for 6-hourly."""
    return f"frame {init} ({time_step(video.times).date(video.times[init])})"


def default_cell(video: Video) -> tuple[int, int]:
    """The water cell nearest the grid's centre, as (y, x)."""
    ys, xs = np.nonzero(video.mask)
    if ys.size == 0:
        raise ValueError("this video has no water cell")
    ny, nx = video.mask.shape
    i = int(np.argmin((ys - (ny - 1) / 2) ** 2 + (xs - (nx - 1) / 2) ** 2))
    return int(ys[i]), int(xs[i])


def cell_label(video: Video, y: int, x: int) -> str:
    """A cell by place and index: '3.89°S 117.18°W (y=3, x=5)'."""
    return f"{place_text(video.lat[y, x], video.lon[y, x])} (y={y}, x={x})"


def check_cell(video: Video, y: int, x: int) -> tuple[int, int]:
    """(y, x) as ints inside the grid; ValueError when off the grid."""
    ny, nx = video.mask.shape
    if not (0 <= y < ny and 0 <= x < nx):
        raise ValueError(f"cell ({y}, {x}) is off the {ny}x{nx} grid")
    return int(y), int(x)
