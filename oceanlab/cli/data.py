"""``oceanlab data``: build the synthetic ocean cache, and describe a data set.

- ``oceanlab data synth [--seed N] [--force]`` generates and caches the default synthetic ocean.
- ``oceanlab data info [FILE] [--var NAME] [--tile N] [--tmin T --tmax T] [--json]`` prints
  shape, time span, land share, temperature range, the share of water in a temperature band,
  and how many videos each split gets (FILE: a NetCDF file; none: the synthetic ocean).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import xarray as xr

from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN


def register(subparsers) -> None:
    parser = subparsers.add_parser("data", help="build the synthetic ocean cache; describe data",
                                   description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="data_command", metavar="ACTION", required=True)

    synth = sub.add_parser("synth", help="generate and cache the default synthetic ocean")
    synth.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    synth.add_argument("--force", action="store_true", help="regenerate even if cached")
    synth.set_defaults(func=run_synth)

    info = sub.add_parser("info", help="describe a NetCDF file or the synthetic ocean")
    info.add_argument("file", nargs="?", type=Path,
                      help="NetCDF file (default: the synthetic ocean)")
    info.add_argument("--seed", type=int, default=0, help="synthetic ocean seed (no FILE)")
    info.add_argument("--var", help="temperature variable (default: found by CF attributes)")
    for name in ("time", "lat", "lon", "depth"):
        info.add_argument(f"--{name}", help=f"name of the {name} coordinate (default: found)")
    masking = info.add_mutually_exclusive_group()
    masking.add_argument("--mask", help="land/sea mask variable (default: found)")
    masking.add_argument("--no-mask", action="store_true", help="apply no mask variable")
    info.add_argument("--units", help="temperature units, overriding the file (degC or K)")
    info.add_argument("--tile", type=int, default=50, help="tile size in cells (default 50)")
    info.add_argument("--min-water", type=float, default=0.2,
                      help="drop tiles with a smaller water share (default 0.2)")
    info.add_argument("--tmin", type=float, default=DEFAULT_TMIN,
                      help="band low edge, degC (%(default)s)")
    info.add_argument("--tmax", type=float, default=DEFAULT_TMAX,
                      help="band high edge, degC (%(default)s)")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.set_defaults(func=run_info)


def run_synth(args: argparse.Namespace) -> int:
    from oceanlab.data.synthetic import cache_path, load_synthetic

    path = cache_path(args.seed)
    if args.force:
        path.unlink(missing_ok=True)
    ocean = load_synthetic(args.seed, progress=True)
    sizes = {d: int(ocean.sizes[d]) for d in ("region", "time", "y", "x")}
    print(f"synthetic ocean (seed {args.seed}): {shape_text(sizes)}")
    print(f"cached at {path}")
    return 0


def run_info(args: argparse.Namespace) -> int:
    if args.tmax < args.tmin:
        raise ValueError(f"--tmax {args.tmax} is below --tmin {args.tmin}")
    if args.file is None:
        from oceanlab.data.synthetic import load_synthetic

        ocean = load_synthetic(args.seed, progress=True)
        source = f"synthetic ocean (seed {args.seed})"
    else:
        from oceanlab.data.io import open_ocean

        ocean = open_ocean(args.file, tile=args.tile, min_water=args.min_water, var=args.var,
                           time=args.time, lat=args.lat, lon=args.lon, depth=args.depth,
                           units=args.units, mask=False if args.no_mask else args.mask)
        source = str(args.file)
    summary = {"source": source, **summarise(ocean, args.tmin, args.tmax)}
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0


def summarise(ocean: xr.Dataset, tmin: float = DEFAULT_TMIN, tmax: float = DEFAULT_TMAX) -> dict:
    """Plain-number facts about an ocean Dataset (JSON-ready)."""
    from oceanlab.data.videos import SplitConfig, make_splits

    sst, mask = ocean["sst"].values, ocean["mask"].values.astype(bool)
    times = ocean["time"].values
    water = sst[np.broadcast_to(mask[:, None], sst.shape)]
    water = water[np.isfinite(water)]
    steps_h = np.diff(times) / np.timedelta64(1, "h")
    config = SplitConfig()
    try:
        splits, note = {k: len(v) for k, v in make_splits(ocean, config).items()}, None
    except ValueError as err:
        splits, note = None, str(err)
    return {
        "shape": {d: int(ocean.sizes[d]) for d in ("region", "time", "y", "x")},
        "regions": [str(r) for r in ocean["region"].values],
        "time": {"start": str(times[0])[:19], "end": str(times[-1])[:19],
                 "step_hours": float(np.median(steps_h)) if steps_h.size else None,
                 "regular": bool(steps_h.size and np.all(steps_h == steps_h[0]))},
        "land_fraction": float(1.0 - mask.mean()),
        "temperature": {"min": float(water.min()), "mean": float(water.mean()),
                        "max": float(water.max())},
        "band": {"tmin": tmin, "tmax": tmax,
                 "water_fraction": float(((water >= tmin) & (water <= tmax)).mean())},
        "splits": splits,
        "split_config": {"length": config.length, "overlap": config.overlap,
                         "blocks": config.blocks},
        "note": note,
    }


def shape_text(sizes: dict) -> str:
    n = sizes["region"]
    return (f"{n} region{'s' * (n != 1)} x {sizes['time']} frames x {sizes['y']} x "
            f"{sizes['x']} cells (region, time, y, x)")


def format_summary(s: dict) -> str:
    """The summary as aligned text lines."""
    shape, t, temp, band = s["shape"], s["time"], s["temperature"], s["band"]
    step = "n/a" if t["step_hours"] is None else f"{t['step_hours']:g} h"
    cfg = s["split_config"]
    lines = [
        f"source       {s['source']}",
        f"shape        {shape_text(shape)}",
        f"time         {t['start']} .. {t['end']}, step {step}"
        f"{'' if t['regular'] else ' (irregular)'}",
        f"land         {s['land_fraction']:.1%} of cells",
        f"temperature  min {temp['min']:.2f} / mean {temp['mean']:.2f} / max {temp['max']:.2f} "
        "degC",
        f"band         {band['water_fraction']:.1%} of water cells (all frames) in "
        f"{band['tmin']:g}..{band['tmax']:g} degC",
    ]
    if s["splits"] is not None:
        counts = ", ".join(f"{k} {n}" for k, n in s["splits"].items())
        lines.append(f"videos       {counts} (length {cfg['length']}, overlap {cfg['overlap']}, "
                     f"{cfg['blocks']} blocks)")
    else:
        lines.append(f"note         no videos with the default split: {s['note']}")
    return "\n".join(lines)
