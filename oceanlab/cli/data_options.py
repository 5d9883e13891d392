"""The data options every command that reads data shares, and the ``DataSpec`` they give.

``--data FILE`` (or the synthetic ocean's ``--synthetic-seed``), the reading options of
``open_ocean`` (``--var --time --lat --lon --depth --mask/--no-mask --units --anomaly --tile
--min-water``), ``--split`` and the forecast window ``--leads`` / ``--first``. Options left out
keep the base spec's value: the bundle's own data for ``evaluate`` and ``mission``, the defaults
for ``train``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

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
    parser.add_argument("--tile", type=int, help="tile size in cells (default 50)")
    parser.add_argument("--min-water", type=float,
                        help="drop tiles with a smaller water share (default 0.2)")


def add_data_options(parser: argparse.ArgumentParser, default: str, file: bool = True) -> None:
    """Add the shared data options; ``default`` says what is read when they are left out.
    ``file``: also ``--data`` and ``--synthetic-seed`` (commands with a FILE argument say it
    themselves)."""
    group = parser.add_argument_group("data", f"what is read (default: {default})")
    if file:
        group.add_argument("--data", metavar="FILE.nc",
                           help="a NetCDF temperature file, or an ocean file from `data tile`")
        group.add_argument("--synthetic-seed", type=int,
                           help="the embedded synthetic ocean of this seed")
    add_reading_options(group)
    group.add_argument("--split", metavar="auto|paper|L:O[:PATTERN]",
                       help="how videos are cut: auto (the longest that give every split "
                            "videos), paper (200 frames, 150 shared, 8 blocks) or LENGTH:OVERLAP"
                            "[:A,val,test,B]")
    group.add_argument("--leads", type=int, help="frames ahead of each forecast (default 10)")
    group.add_argument("--first", type=int,
                       help="the first init, the last observed frame (default 10)")


def spec_from_args(args: argparse.Namespace, base: DataSpec | None = None) -> DataSpec:
    """The spec the options give on top of ``base`` (default ``DataSpec()``). A new source
    (``--data`` or ``--synthetic-seed``) starts from the defaults of how to read it and keeps
    only the base's split and forecast window."""
    base = base or DataSpec()
    given = {name: getattr(args, name) for name in (*SPEC_OPTIONS, "no_mask", "anomaly")
             if getattr(args, name, None) is not None}
    if "split" in given:
        given["split"] = parse_split(given["split"])
    path = getattr(args, "data", None) or getattr(args, "file", None)
    seed = getattr(args, "synthetic_seed", None)
    if path is not None or seed is not None:
        base = DataSpec(split=base.split, leads=base.leads, first=base.first)
        if path is not None:
            given["path"] = str(Path(path).resolve())  # a bundle's manifest outlives the cwd
        else:
            given["seed"] = seed
    return dataclasses.replace(base, **given)


def notice_if_other(spec: DataSpec, trained_on: DataSpec) -> None:
    """Print on stderr that ``spec``'s source is not the bundle's own, naming both."""
    if (spec.path, spec.seed) != (trained_on.path, trained_on.seed):
        print(f"note: reading {spec.describe()}, not the bundle's own data "
              f"({trained_on.describe()}); split {split_text(spec.split)}, leads {spec.leads}",
              file=sys.stderr)

