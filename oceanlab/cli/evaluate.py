"""``oceanlab evaluate``: score a bundle's forecasters on a split (the paper's sec. VI-B).

The work is one unit per video (every model on it), run in this process, on ``--workers``
local processes or on a dask cluster (``--executor dask --scheduler ADDRESS``), with the same
results; finished units are kept in ``--out``/units, so a rerun resumes. The band event of the
Brier score is 17.0-17.5 degC, or, when the split's videos never reach it, the band
``oceanlab mission`` takes from the data (``protocol.missions.split_band``). ``--store``
records the test results (``protocol.stored``) and, where the grid covers the Nino-3.4 box, the
skill of the index's plume on the same test videos.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from oceanlab.cli import command_line
from oceanlab.cli.data_options import add_data_options, notice_if_other, spec_from_args
from oceanlab.cli.executor_options import add_executor_args, executor_from_args
from oceanlab.constants import DEFAULT_TMAX, DEFAULT_TMIN
from oceanlab.data.spec import DataSpec
from oceanlab.data.videos import SPLITS
from oceanlab.paths import DEFAULT_BUNDLE


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="score forecasters per lead (RMSE, PICP, MPIW, CWC, CRPS, coverage)",
        description="Forecast every init of every video of a split for leads 1..L with each "
                    "model of a bundle, and write results.nc and results.json.")
    parser.add_argument("--bundle", type=Path, default=DEFAULT_BUNDLE,
                        help="model bundle folder (default: %(default)s)")
    parser.add_argument("--set", default="test", choices=SPLITS,
                        help="which videos: Training Set A or B, validation or test "
                             "(default: %(default)s)")
    parser.add_argument("--videos", type=int, default=None,
                        help="use N videos spread evenly over the split (default: all)")
    parser.add_argument("--models", default=None,
                        help="comma-separated model names (default: all the bundle provides)")
    parser.add_argument("--out", type=Path, required=True,
                        help="folder for the results (finished units are kept in OUT/units)")
    parser.add_argument("--store", action="store_true",
                        help="also record the results in the bundle manifest (test_results, "
                             "test_verification, and the Nino-3.4 plume's skill as plume "
                             "where the data cover the box) and, for a shipped bundle, in its "
                             "results folder")
    parser.add_argument("--no-cache", action="store_true",
                        help="recompute every forecast instead of reusing cached statistics")
    add_data_options(parser, "the bundle's own data, split and leads")
    add_executor_args(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from oceanlab.data.videos import spread_indices
    from oceanlab.executor import ProgressBar
    from oceanlab.protocol.evaluation import evaluate_units
    from oceanlab.protocol.inputs import Inputs
    from oceanlab.protocol.missions import split_band
    from oceanlab.protocol.results import (
        results_info,
        results_to_json,
        save_results,
        verification_to_json,
    )
    from oceanlab.protocol.stored import evaluation_slice, store, stored_plume
    from oceanlab.registry import load_bundle
    from oceanlab.viz.skill import summary_table

    run_options = executor_from_args(args)
    trained_on = DataSpec.from_manifest(load_bundle(args.bundle).manifest)
    spec = spec_from_args(args, trained_on)
    notice_if_other(spec, trained_on)
    inputs = Inputs.resolve(args.bundle, args.set, spec)
    names = [n.strip() for n in args.models.split(",") if n.strip()] if args.models else None
    models = inputs.model_names(names)
    if not models:
        raise ValueError(f"bundle {args.bundle} provides no model")
    videos = inputs.videos()
    indices = spread_indices(len(videos), args.videos)
    normaliser = inputs.manifest().get("normaliser")
    scale = float(normaliser["hi"]) - float(normaliser["lo"]) if normaliser else None
    tmin, tmax, from_data = split_band(videos, inputs.spec.first)
    if from_data:
        print(f"note: the {args.set} videos never reach the default band {DEFAULT_TMIN:g}.."
              f"{DEFAULT_TMAX:g} degC; the band event's Brier score takes {tmin:.2f}..{tmax:.2f}"
              " degC, the 40th to 60th percentile of their water temperatures (the band "
              "`oceanlab mission` uses)", file=sys.stderr)
    ds = evaluate_units(inputs, models, indices, leads=inputs.spec.leads,
                        first_init=inputs.spec.first, scale=scale, tmin=tmin, tmax=tmax,
                        use_cache=not args.no_cache, store=args.out / "units",
                        progress=ProgressBar("evaluate"), **run_options)
    ds.attrs["bundle"] = str(args.bundle)
    save_results(ds, args.out)
    if args.store:
        if args.set != "test":
            raise ValueError(f"--store records test results; these are of --set {args.set}")
        check = evaluation_slice(inputs.forecasters(models), inputs.videos(),
                                 inputs.spec.leads, inputs.spec.first, scale,
                                 ds.attrs["tmin"], ds.attrs["tmax"])
        plume = stored_plume(inputs, models, indices)
        for path in store(inputs.bundle, command_line(args), store_note(ds, indices),
                          test_results=results_to_json(ds), test_results_info=results_info(ds),
                          test_verification=verification_to_json(ds), test_slice=check,
                          **({} if plume is None else {"plume": plume})):
            print(f"stored {path}")
    print(summary_table(ds).to_string(float_format=lambda x: f"{x:.4g}"))
    print(f"wrote {args.out / 'results.nc'} and {args.out / 'results.json'}")
    return 0


def store_note(ds, indices: list[int]) -> str:
    """What a stored evaluation covers, for ``sources.json``."""
    return (f"{len(indices)} {ds.attrs.get('split', 'test')} videos, "
            f"{int(ds.attrs.get('n_inits', 0))} inits from frame {ds.attrs.get('first_init')}, "
            f"leads 1-{ds.sizes['lead']}, models {', '.join(map(str, ds['model'].values))}; "
            f"data: {ds.attrs.get('data', '')}")
