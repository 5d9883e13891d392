"""``oceanlab evaluate``: score a bundle's forecasters on a split (the paper's sec. VI-B)."""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from oceanlab.data.videos import SPLITS, SplitConfig, VideoSet, make_splits
from oceanlab.paths import DEFAULT_BUNDLE, cache_dir


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="score forecasters per lead (RMSE, PICP, MPIW, CWC, CRPS, coverage)",
        description="Forecast every init of every video of a split for leads 1..L with each "
                    "model of a bundle, and write results.nc and results.json.")
    parser.add_argument("--bundle", type=Path, default=DEFAULT_BUNDLE,
                        help="model bundle folder (default: %(default)s)")
    parser.add_argument("--data", type=Path, default=None,
                        help="NetCDF ocean file (default: the synthetic ocean)")
    parser.add_argument("--split", default="test", choices=SPLITS, help="default: %(default)s")
    parser.add_argument("--videos", type=int, default=None,
                        help="use N videos spread evenly over the split (default: all)")
    parser.add_argument("--models", default=None,
                        help="comma-separated model names (default: all the bundle provides)")
    parser.add_argument("--leads", type=int, default=10, help="default: %(default)s")
    parser.add_argument("--out", type=Path, required=True, help="folder for the results")
    parser.add_argument("--store", action="store_true",
                        help="also record the results in the bundle manifest (test_results)")
    parser.add_argument("--no-cache", action="store_true",
                        help="recompute every forecast instead of reusing cached statistics")
    parser.set_defaults(func=run)


def _load_ocean(data: Path | None):
    if data is None:
        from oceanlab.data.synthetic import load_synthetic
        return load_synthetic(), "synthetic (seed 0)"
    from oceanlab.data.io import open_ocean
    return open_ocean(data), str(data)


def spread_subset(videos: VideoSet, n: int | None) -> VideoSet:
    """``n`` videos spread evenly over the set (all of them when ``n`` is None or too big)."""
    if n is None or n >= len(videos):
        return videos
    if n < 1:
        raise ValueError(f"--videos must be at least 1, got {n}")
    pick = np.unique(np.linspace(0, len(videos) - 1, n).round().astype(int))
    return VideoSet(videos.ocean, videos.region_index[pick], videos.start[pick], videos.length)


def bundle_split_config(manifest: dict) -> SplitConfig:
    """The split the bundle was trained with (``manifest["split"]["config"]``), else the default."""
    config = manifest.get("split", {}).get("config")
    if not config:
        return SplitConfig()
    return SplitConfig(**{**config, "pattern": tuple(config["pattern"])})


def bundle_identity(manifest: dict) -> str:
    """A hash of the bundle's weight files (their SHA-256s) and configs."""
    digest = hashlib.sha256()
    for name, entry in sorted(manifest.get("components", {}).items()):
        digest.update(f"{name}:{entry.get('sha256')}:{entry.get('config')}".encode())
    return digest.hexdigest()


def run(args: argparse.Namespace) -> int:
    from oceanlab.evaluate import evaluate, results_info, results_to_json, save_results
    from oceanlab.models import load_forecasters
    from oceanlab.registry import load_bundle, update_manifest
    from oceanlab.viz.skill import summary_table

    bundle = load_bundle(args.bundle)
    names = [n.strip() for n in args.models.split(",") if n.strip()] if args.models else None
    forecasters = load_forecasters(bundle, names)
    if not forecasters:
        raise ValueError(f"bundle {args.bundle} provides no model")
    ocean, data_name = _load_ocean(args.data)
    splits = make_splits(ocean, bundle_split_config(bundle.manifest))
    videos = spread_subset(splits[args.split], args.videos)
    normaliser = bundle.manifest.get("normaliser")
    scale = float(normaliser["hi"]) - float(normaliser["lo"]) if normaliser else None
    with tqdm(total=len(videos) * len(forecasters), desc="evaluate", unit="forecast",
              file=sys.stderr) as bar:
        def progress(done: int, total: int, message: str) -> None:
            bar.set_postfix_str(message)
            bar.update(done - bar.n)

        ds = evaluate(forecasters, videos, leads=args.leads, scale=scale,
                      cache_dir=None if args.no_cache else cache_dir() / "evaluate",
                      progress=progress, identity=bundle_identity(bundle.manifest),
                      split=args.split, data=data_name)
    ds.attrs["bundle"] = str(args.bundle)
    save_results(ds, args.out)
    if args.store:
        update_manifest(bundle.path, test_results=results_to_json(ds),
                        test_results_info=results_info(ds))
    print(summary_table(ds).to_string(float_format=lambda x: f"{x:.4g}"))
    print(f"wrote {args.out / 'results.nc'} and {args.out / 'results.json'}")
    return 0
