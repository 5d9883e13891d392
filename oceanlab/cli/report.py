"""``oceanlab report``: one self-contained HTML page of skill figures (paper figs. 3-5)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "report", help="write an HTML skill report from `oceanlab evaluate` results",
        description="Build one self-contained HTML page (plotly inlined once) of per-lead RMSE, "
                    "CWC, MPIW against PICP, reliability and a summary table; with mission "
                    "results, also the glider scores.")
    parser.add_argument("--results", type=Path, required=True,
                        help="folder holding results.nc / results.json")
    parser.add_argument("--out", type=Path, default=None,
                        help="HTML file to write (default: RESULTS/report.html)")
    parser.add_argument("--missions", type=Path, default=None,
                        help="folder (or file) of mission results (default: missions.nc / "
                             "missions.json in RESULTS, when there)")
    parser.add_argument("--title", default="oceanlab skill report")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from oceanlab.protocol.results import load_results
    from oceanlab.report import MISSION_FILES, load_missions, write_report

    results = load_results(args.results)
    missions_source = args.missions
    if missions_source is None and args.results.is_dir() and any(
            (args.results / f).is_file() for f in MISSION_FILES):
        missions_source = args.results
    missions = load_missions(missions_source) if missions_source is not None else None
    out = args.out or args.results / "report.html"
    write_report(out, results, missions, args.title)
    print(f"wrote {out}")
    return 0
