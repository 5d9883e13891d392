"""The data options every command that reads data shares, and the ``DataSpec`` they give.

``--data FILE`` or a named source (``--data hadisst``; or the synthetic ocean's
``--synthetic-seed``), the reading options of ``open_ocean`` (``--var --time --lat --lon --depth
--mask/--no-mask --units --anomaly --tile --min-water``), ``--split`` and the forecast window
``--leads`` / ``--first``. Options left out keep the base spec's value: the bundle's own data
for ``evaluate`` and ``mission``, the defaults for ``train`` and ``data info`` (on a file of
monthly frames, 6 leads from init 12, said on stderr).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from oceanlab.data.climate import monthly_window
from oceanlab.data.sources import NAMED_SOURCES, data_path
from oceanlab.data.spec import DataSpec, parse_split, split_text

SPEC_OPTIONS = ("var", "time", "lat", "lon", "depth", "mask", "units", "tile", "min_water",
                "split", "leads", "first")


def add_reading_options(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """The options of ``open_ocean``: which variable and coordinates, mask, units, tiles."""
    parser.add_argument("--var", help="temperature variable (default: found by CF attributes)")
    for name in ("time", "lat", "lon", "depth"):
        parser.add_argument(f"--{name}", help=f"name of the {name} coordinate (default: found)")
    parser.add_argument("--mask", help="land/sea mask variable (default: found)")
    parser.add_argument("--no-mask", action="store_true", default=None,
                        help="apply no mask variable")
    parser.add_argument("--units", help="temperature units, overriding the file (degC or K)")
    parser.add_argument("--anomaly", action="store_true", default=None,
                        help="the variable is a temperature anomaly, not a temperature")
    parser.add_argument("--tile", metavar="auto|whole|N|NxM",
                        help="regions cut from the grid: auto (default: the whole grid when it "
                             "has at most 64x64 cells, else 50x50 tiles where the grid holds "
                             "them), whole (one region; 0 says the same), N (N x N cells) or "
                             "NxM (N cells north-south by M east-west)")
    parser.add_argument("--min-water", type=float,
                        help="drop tiles with a smaller water share (default 0.2)")


def add_data_options(parser: argparse.ArgumentParser, default: str, file: bool = True) -> None:
    """Add the shared data options; ``default`` says what is read when they are left out.
    ``file``: also ``--data`` and ``--synthetic-seed`` (commands with a FILE argument say it
    themselves)."""
    group = parser.add_argument_group("data", f"what is read (default: {default})")
    if file:
        group.add_argument("--data", metavar="FILE.nc|NAME", help=DATA_HELP)
        group.add_argument("--synthetic-seed", type=int,
                           help="the embedded synthetic ocean of this seed")
    add_reading_options(group)
    group.add_argument("--split", metavar="auto|climate|paper|L:O[:PATTERN[:EDGES]]",
                       help="how videos are cut: auto (on monthly data the climate split, "
                            "else the longest videos that give every split 2), climate "
                            "(contiguous calendar years, the last 5 or more tested), paper "
                            "(200 frames, 150 shared, 8 blocks) or LENGTH:OVERLAP"
                            "[:A,val,test,B[:BLOCK EDGES]]")
    group.add_argument("--leads", type=int,
                       help="frames ahead of each forecast (default 10; 6 on monthly data)")
    group.add_argument("--first", type=int,
                       help="the first init, the last observed frame (default 10; 12 on "
                            "monthly data)")


DATA_HELP = ("a NetCDF temperature file, an ocean file from `data tile`, or a named source: "
             + "; ".join(f"{s.name}: {s.title}" for s in NAMED_SOURCES.values()))


def spec_from_args(args: argparse.Namespace, base: DataSpec | None = None) -> DataSpec:
    """The spec the options give on top of ``base`` (default ``DataSpec()``). A new source
    (``--data`` or ``--synthetic-seed``) starts from the defaults of how to read it and keeps
    only the base's split and forecast window. Without a ``base``, a file of monthly frames
    forecasts 6 leads from init 12 unless ``--leads`` / ``--first`` say otherwise."""
    defaults = base is None
    base = base or DataSpec()
    given = {name: getattr(args, name) for name in (*SPEC_OPTIONS, "no_mask", "anomaly")
             if getattr(args, name, None) is not None}
    if "split" in given:
        given["split"] = parse_split(given["split"])
    path = getattr(args, "data", None) or getattr(args, "file", None)
    seed = getattr(args, "synthetic_seed", None)
    if path is not None or seed is not None:
        base = DataSpec(split=base.split, leads=base.leads, first=base.first)
        if path is not None:  # a bundle's manifest outlives the cwd: an absolute path
            given["path"] = str(data_path(path).resolve())
        else:
            given["seed"] = seed
    spec = dataclasses.replace(base, **given)
    if defaults and not spec.is_synthetic and not {"leads", "first"} <= set(given):
        spec = monthly_defaults(spec, keep={"leads", "first"} & set(given))
    return spec


def monthly_defaults(spec: DataSpec, keep: set[str]) -> DataSpec:
    """``spec`` forecasting 6 leads from init 12 when its file holds monthly frames, but for
    the fields in ``keep`` (given), said on stderr; else as it is."""
    from oceanlab.data.io import file_times

    window = monthly_window(file_times(spec.path, var=spec.var, time=spec.time,
                                       anomaly=spec.anomaly))
    if window is None:
        return spec
    chosen = {name: value for name, value in zip(("leads", "first"), window, strict=True)
              if name not in keep}
    spec = dataclasses.replace(spec, **chosen)
    print(f"note: monthly frames: forecasting {spec.leads} leads (months) from init "
          f"{spec.first}{' (a year of history)' if spec.first == 12 else ''}; --leads / "
          "--first to change", file=sys.stderr)
    return spec


def notice_if_other(spec: DataSpec, trained_on: DataSpec) -> None:
    """Print on stderr that ``spec``'s source is not the bundle's own, naming both."""
    if (spec.path, spec.seed) != (trained_on.path, trained_on.seed):
        print(f"note: reading {spec.describe()}, not the bundle's own data "
              f"({trained_on.describe()}); split {split_text(spec.split)}, leads {spec.leads}",
              file=sys.stderr)

