"""``oceanlab report``: an HTML skill report of ``oceanlab evaluate`` results (paper figs. 3-5),
and the generated Markdown docs built from the stored results (``oceanlab.reporting.generated``).

- ``oceanlab report --results DIR [--out FILE] [--missions DIR] [--plume [BUNDLE]]``: one
  self-contained HTML page; ``--plume`` adds the Nino-3.4 plume (and writes its CSV and
  NetCDF beside the page).
- ``oceanlab report --markdown docs/results.md --benchmarks docs/benchmarks.md --readme
  README.md``: the results page, the benchmarks page and the README's results block, from
  ``--stored`` (default ``assets/results``) and ``--bundle`` (default the shipped bundle); for
  the default bundle, the results page and the README block go on with every other shipped
  bundle that has stored results (``oceanlab.paths.results_folder``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.protocol.plume import PLUME_MODELS
from oceanlab.reporting.stored import RESULTS_DIR


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "report", help="write an HTML skill report, or the generated Markdown docs",
        description="With --results: one self-contained HTML page (plotly inlined once) of "
                    "per-lead RMSE, CWC, MPIW against PICP, reliability and a summary table; "
                    "with mission results, also the glider scores. With --markdown, "
                    "--benchmarks or --readme: the Markdown docs generated from the stored "
                    "results (assets/results/ and the bundle manifest).")
    html = parser.add_argument_group("HTML report")
    html.add_argument("--results", type=Path, default=None,
                      help="folder holding results.nc / results.json")
    html.add_argument("--out", type=Path, default=None,
                      help="HTML file to write (default: RESULTS/report.html)")
    html.add_argument("--missions", type=Path, default=None,
                      help="folder (or file) of mission results (default: missions.nc / "
                           "missions.json in RESULTS, when there)")
    html.add_argument("--title", default="oceanlab skill report")
    html.add_argument("--plume", nargs="?", const="", default=None, metavar="BUNDLE",
                      help="add the Nino-3.4 plume of the bundle the results name (or of "
                           "BUNDLE) on its own data, and write its CSV and NetCDF beside the "
                           "report; refused when the data do not cover 5S-5N, 170W-120W")
    html.add_argument("--plume-models", default=",".join(PLUME_MODELS), metavar="NAMES",
                      help="comma-separated models of the plume, beside index persistence "
                           "(default: %(default)s, those the bundle has)")
    docs = parser.add_argument_group("generated Markdown docs")
    docs.add_argument("--markdown", type=Path, metavar="FILE",
                      help="write the results page (docs/results.md)")
    docs.add_argument("--benchmarks", type=Path, metavar="FILE",
                      help="write the benchmarks page (docs/benchmarks.md)")
    docs.add_argument("--readme", type=Path, metavar="FILE",
                      help="rewrite the results block of this README in place")
    docs.add_argument("--stored", type=Path, default=RESULTS_DIR,
                      help="folder of the stored results (default: assets/results; its "
                           "benchmarks/ subfolder holds the benchmark records)")
    docs.add_argument("--bundle", type=Path, default=DEFAULT_BUNDLE,
                      help="bundle whose manifest the results page describes (default: "
                           "assets/bundle-cpu, whose page and README block go on with every "
                           "other shipped bundle that has results in assets/results/NAME/)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.results is None and not (args.markdown or args.benchmarks or args.readme):
        raise ValueError("give --results (HTML report) or --markdown / --benchmarks / --readme")
    if args.results is not None:
        write_html(args)
    if args.markdown or args.benchmarks or args.readme:
        write_markdown(args)
    return 0


def write_html(args: argparse.Namespace) -> None:
    from oceanlab.protocol.results import load_results, load_verification
    from oceanlab.reporting.html import MISSION_FILES, load_missions, plume_paths, write_report

    results = load_results(args.results)
    if "pit" not in results:
        extra = load_verification(args.results)
        results = results if extra is None else results.merge(extra)
    missions_source = args.missions
    if missions_source is None and args.results.is_dir() and any(
            (args.results / f).is_file() for f in MISSION_FILES):
        missions_source = args.results
    missions = load_missions(missions_source) if missions_source is not None else None
    plume = None if args.plume is None else bundle_plume(
        Path(args.plume) if args.plume else results_bundle(results), args.plume_models)
    out = args.out or args.results / "report.html"
    write_report(out, results, missions, args.title, plume)
    if plume is not None:
        print("wrote " + ", ".join(str(p) for p in plume_paths(out).values()))
    print(f"wrote {out}")


def results_bundle(results) -> Path:
    """The bundle that made ``results`` (``evaluate`` records it)."""
    if not results.attrs.get("bundle"):
        raise ValueError("the results do not name their bundle; name it: --plume BUNDLE")
    return Path(results.attrs["bundle"])


def bundle_plume(bundle: Path, names: str):
    """The Nino-3.4 plume of ``bundle``'s models ``names`` (comma-separated; of the default
    ones, those the bundle has) on the bundle's own data; refused in one line, before any
    forecast, when its grid does not cover the box."""
    from oceanlab.data.spec import DataSpec
    from oceanlab.models import load_forecasters
    from oceanlab.protocol.plume import covering_ocean_region, nino34_plume
    from oceanlab.registry import BundleError, load_bundle

    loaded = load_bundle(bundle)
    spec = DataSpec.from_manifest(loaded.manifest)
    ocean = spec.open(progress=True)
    covering_ocean_region(ocean, subject=f"the data of bundle {bundle}, {spec.describe()},")
    default = names == ",".join(PLUME_MODELS)
    forecasters = {}
    for name in (n.strip() for n in names.split(",") if n.strip()):
        try:
            forecasters.update(load_forecasters(loaded, [name]))
        except BundleError:
            if not default:  # a model asked for by name must be there
                raise
    print(f"forecasting the Nino-3.4 index with index-persistence"
          f"{''.join(', ' + n for n in forecasters)}", file=sys.stderr)
    return nino34_plume(forecasters, spec.splits(ocean), spec.leads, spec.first)


def write_markdown(args: argparse.Namespace) -> None:
    from oceanlab import atomic
    from oceanlab.reporting.benchmarks_page import benchmarks_page
    from oceanlab.reporting.readme import write_readme_block
    from oceanlab.reporting.results_page import results_page

    if args.markdown:
        atomic.write_text(args.markdown, results_page(args.stored, args.bundle))
        print(f"wrote {args.markdown}")
    if args.benchmarks:
        atomic.write_text(args.benchmarks, benchmarks_page(args.stored / "benchmarks"))
        print(f"wrote {args.benchmarks}")
    if args.readme:
        write_readme_block(args.readme, args.stored, args.bundle)
        print(f"rewrote the results block of {args.readme}")
