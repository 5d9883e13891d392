"""``oceanlab data``: build the synthetic ocean cache, describe a data set, tile a file.

- ``oceanlab data synth [--seed N] [--force]`` generates and caches the default synthetic ocean.
- ``oceanlab data info [FILE] [reading options] [--tmin T --tmax T] [--json]`` prints shape,
  how the grid was cut into regions, time span (and a model calendar's mapping), land share,
  temperature (or anomaly) range, the share of water in a temperature band, the split chosen
  (and why) and how many videos each split gets (FILE, or ``--data FILE``: a NetCDF
  temperature file, an ocean file or a named source such as ``hadisst``; none: the synthetic
  ocean).
- ``oceanlab data tile FILE --out OCEAN.nc [reading options]`` writes FILE's tiles as an ocean
  file, which every command then reads as it is.

Reading options: ``--var``, ``--time``/``--lat``/``--lon``/``--depth`` (names in the file),
``--mask NAME`` or ``--no-mask``, ``--units``, ``--anomaly`` (the variable is a temperature
anomaly), ``--tile auto|whole|N|NxM``, ``--min-water F``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import xarray as xr

from oceanlab.cli.data_options import (
    DATA_HELP,
    add_data_options,
    add_reading_options,
    spec_from_args,
)
from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN
from oceanlab.data.spec import DataSpec, split_text
from oceanlab.data.videos import SplitConfig, split_sizes


def register(subparsers) -> None:
    parser = subparsers.add_parser("data", help="build the synthetic ocean cache; describe data",
                                   description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="data_command", metavar="ACTION", required=True)

    synth = sub.add_parser("synth", help="generate and cache the default synthetic ocean")
    synth.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    synth.add_argument("--force", action="store_true", help="regenerate even if cached")
    synth.set_defaults(func=run_synth)

    info = sub.add_parser("info", help="describe a NetCDF file or the synthetic ocean")
    info.add_argument("file", nargs="?", metavar="FILE", help=f"{DATA_HELP} (default: the "
                                                               "synthetic ocean)")
    info.add_argument("--data", metavar="FILE.nc|NAME", help="the same as FILE")
    info.add_argument("--seed", type=int, default=0, help="synthetic ocean seed (no FILE)")
    add_data_options(info, "FILE, else the synthetic ocean", file=False)
    info.add_argument("--tmin", type=float, default=DEFAULT_TMIN,
                      help="band low edge, degC (%(default)s)")
    info.add_argument("--tmax", type=float, default=DEFAULT_TMAX,
                      help="band high edge, degC (%(default)s)")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.set_defaults(func=run_info)

    sample = sub.add_parser("sample", help="write a small monthly sample file to try the "
                                           "own-data path on (made-up values)")
    sample.add_argument("file", nargs="?", type=Path, default=Path("sst_monthly.nc"),
                        help="the file to write (default: %(default)s)")
    sample.add_argument("--force", action="store_true", help="overwrite an existing file")
    sample.set_defaults(func=run_sample)

    tile = sub.add_parser("tile", help="cut a NetCDF temperature file into tiles; write them as "
                                       "an ocean file")
    tile.add_argument("file", help="NetCDF temperature file, or a named source (hadisst)")
    tile.add_argument("--out", type=Path, required=True, help="the ocean file to write (.nc)")
    add_reading_options(tile)
    tile.set_defaults(func=run_tile)


def file_spec(args: argparse.Namespace, base: DataSpec | None = None) -> DataSpec:
    """The spec of ``args.file`` or ``args.data`` (neither: the synthetic ocean of
    ``args.seed``) and the options, on top of ``base`` (see ``spec_from_args``)."""
    if getattr(args, "data", None) is not None and args.file is not None:
        raise ValueError(f"give the data once: FILE {args.file} or --data {args.data}")
    spec = spec_from_args(args, base)
    return spec if not spec.is_synthetic else dataclasses.replace(spec, seed=args.seed)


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
    spec = file_spec(args)
    ocean = spec.open(progress=True)
    if spec.is_synthetic:
        source = f"synthetic ocean (seed {args.seed})"
    else:  # a named source also says which file it is
        given = str(args.file or args.data)
        source = given if Path(given).exists() else f"{given}: {spec.path}"
    summary = {"source": source, **summarise(ocean, spec, args.tmin, args.tmax)}
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0


def run_sample(args: argparse.Namespace) -> int:
    from oceanlab.data.sample import write_monthly_sample

    if args.file.suffix != ".nc":
        raise ValueError(f"{args.file} should name a NetCDF file ending .nc")
    if args.file.exists() and not args.force:
        raise ValueError(f"{args.file} exists: choose another name or add --force")
    path, celsius, times = write_monthly_sample(args.file)
    print(f"wrote {path}: {len(times)} monthly frames ({str(times[0])[:7]}..{str(times[-1])[:7]}) "
          f"on {celsius.shape[1]}x{celsius.shape[2]} cells, Kelvin packed in int16, 0-360 "
          "longitudes (made-up values, to try the own-data path)")
    return 0


def run_tile(args: argparse.Namespace) -> int:
    from oceanlab.data.io import is_anomaly, write_ocean

    if args.out.suffix != ".nc":
        raise ValueError(f"--out {args.out} should name a NetCDF file ending .nc")
    ocean = file_spec(args, DataSpec()).open()  # the forecast window does not apply
    write_ocean(ocean, args.out)
    sizes = {d: int(ocean.sizes[d]) for d in ("region", "time", "y", "x")}
    kind = "temperature anomalies" if is_anomaly(ocean) else "degC"
    print(f"wrote {args.out}: {shape_text(sizes)}, {kind}")
    return 0


def summarise(ocean: xr.Dataset, spec: DataSpec | None = None, tmin: float = DEFAULT_TMIN,
              tmax: float = DEFAULT_TMAX) -> dict:
    """Plain-number facts about an ocean Dataset (JSON-ready), with the split ``spec`` gives
    it (default: ``--split auto`` for 10 leads from init 10)."""
    from oceanlab.data.io import is_anomaly

    sst, mask = ocean["sst"].values, ocean["mask"].values.astype(bool)
    times = ocean["time"].values
    water = sst[np.broadcast_to(mask[:, None], sst.shape)]
    water = water[np.isfinite(water)]
    steps_h = np.diff(times) / np.timedelta64(1, "h")
    spec = spec or DataSpec()
    try:
        config = spec.resolved(ocean).split
        splits, note = split_sizes(ocean.sizes["time"], ocean.sizes["region"], config), None
        why = spec.choose_split(ocean)[1]
    except ValueError as err:
        config, splits, note, why = spec.split, None, str(err), None
    return {
        "shape": {d: int(ocean.sizes[d]) for d in ("region", "time", "y", "x")},
        "regions": [str(r) for r in ocean["region"].values],
        "time": {"start": str(times[0])[:19], "end": str(times[-1])[:19],
                 "step_hours": float(np.median(steps_h)) if steps_h.size else None,
                 "regular": bool(steps_h.size and np.all(steps_h == steps_h[0])),
                 "calendar": ocean["time"].attrs.get("source_calendar"),
                 "calendar_conversion": ocean["time"].attrs.get("calendar_conversion")},
        "anomaly": is_anomaly(ocean),
        "land_fraction": float(1.0 - mask.mean()),
        "temperature": {"min": float(water.min()), "mean": float(water.mean()),
                        "max": float(water.max())},
        "band": {"tmin": tmin, "tmax": tmax,
                 "water_fraction": float(((water >= tmin) & (water <= tmax)).mean())},
        "tiles": None if spec.is_synthetic else {
            "tile": str(ocean.attrs.get("tile")), "asked": spec.tile,
            "text": spec.tiles_summary(ocean)},
        "splits": splits,
        "split": split_text(spec.split),
        "split_chosen": why,
        "split_config": None if not isinstance(config, SplitConfig) else {
            "length": config.length, "overlap": config.overlap, "blocks": config.blocks,
            "pattern": list(config.pattern), "edges": list(config.edges),
            "spans": [{"split": name, "from": str(times[a])[:7], "to": str(times[b - 1])[:7]}
                       for name, (a, b) in zip(config.pattern, config.spans(len(times)),
                                               strict=True)] if config.edges else None},
        "leads": spec.leads, "first": spec.first,
        "note": note,
    }


def shape_text(sizes: dict) -> str:
    n = sizes["region"]
    return (f"{n} region{'s' * (n != 1)} x {sizes['time']} frames x {sizes['y']} x "
            f"{sizes['x']} cells (region, time, y, x)")


def format_summary(s: dict) -> str:
    """The summary as aligned text lines."""
    shape, t, temp, band = s["shape"], s["time"], s["temperature"], s["band"]
    hours = t["step_hours"]
    step = ("n/a" if hours is None else f"{hours:g} h" if hours < 48 else
            f"{hours / 24:.4g} days")
    calendar = (f", {t['calendar']} calendar mapped by {t['calendar_conversion']}"
                if t.get("calendar") else "")
    values = "anomaly    " if s["anomaly"] else "temperature"
    cfg = s["split_config"]
    lines = [
        f"source       {s['source']}",
        f"shape        {shape_text(shape)}",
        *([f"regions      {s['tiles']['text']}"] if s.get("tiles") else []),
        f"time         {t['start']} .. {t['end']}, step {step}"
        f"{'' if t['regular'] else ' (irregular)'}{calendar}",
        f"land         {s['land_fraction']:.1%} of cells",
        f"{values}  min {temp['min']:.2f} / mean {temp['mean']:.2f} / max {temp['max']:.2f} "
        f"degC{' (temperature anomaly, not absolute)' if s['anomaly'] else ''}",
        f"band         {band['water_fraction']:.1%} of water cells (all frames) in "
        f"{band['tmin']:g}..{band['tmax']:g} degC",
    ]
    if s["splits"] is not None:
        counts = ", ".join(f"{k} {n}" for k, n in s["splits"].items())
        if s.get("split_chosen") and s["split_chosen"] != "as given":
            lines.append(f"split        --split {s['split']} chose {s['split_chosen']}")
        blocks = (f"blocks at frames {','.join(map(str, cfg['edges']))}" if cfg["edges"] else
                  f"{cfg['blocks']} blocks")
        lines.append(f"videos       {counts} (--split {s['split']}: length {cfg['length']}, "
                     f"overlap {cfg['overlap']}, {blocks} "
                     f"{','.join(cfg['pattern'])}; leads {s['leads']} from init {s['first']})")
        if cfg["spans"]:
            lines.append("blocks       " + ", ".join(f"{b['split']} {b['from']}..{b['to']}"
                                                     for b in cfg["spans"]))
    else:
        lines.append(f"note         no videos with --split {s['split']}: {s['note']}")
    return "\n".join(lines)
