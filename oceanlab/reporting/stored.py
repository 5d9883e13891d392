"""The figures the repository ships, as JSON under ``assets/results/``: where they live, how
a benchmark stores its own, and reading them back for the generated docs (``pages``). The
default bundle's are in ``assets/results/``; another shipped bundle's (``assets/bundle-NAME``)
are the same files, without benchmarks, in ``assets/results/NAME/``
(``oceanlab.paths.results_folder``).

- ``test_results.json``: ``oceanlab evaluate`` results of the bundle,
  ``{model: {metric: [one value per lead], "coverage": {level: [per lead]}}}``;
- ``test_verification.json``: the same run's verification arrays (``verification.json``:
  widths per level, PIT and rank histograms, the band event's reliability bins);
- ``plume.json``: the Nino-3.4 plume's skill from ``oceanlab evaluate --store`` (bundles whose
  grid covers the box), ``{"inits": n, "test_years": [...], ..., "models": {model: {"rmse" |
  "acc" | "coverage": [per lead]}}}`` (``oceanlab.protocol.plume.plume_to_json``);
- ``missions_<name>.json``: ``oceanlab mission`` summaries,
  ``{"settings": {...}, "perfect_mean": {planner: score}, "summary": {model: {planner: {...}}}}``;
- ``sources.json``: for each of those files the ``command`` that made it and a ``note``, and
  the reference paper's own glider figures (``paper_glider_ratio``);
- ``benchmarks/<name>.json``: one benchmark's printed JSON under ``result``, with the
  ``command`` that printed it and the UTC time it was ``recorded``, or a ``provenance`` where
  the figures were transcribed by hand, and optional ``notes``.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from datetime import UTC, datetime
from pathlib import Path

from oceanlab import atomic
from oceanlab.paths import ASSETS, RESULTS_DIR
from oceanlab.registry import bundle_identity, read_manifest

ROOT = ASSETS.parent
BENCHMARKS_DIR = RESULTS_DIR / "benchmarks"
TEST_RESULTS = "test_results.json"
TEST_VERIFICATION = "test_verification.json"
PLUME = "plume.json"
SOURCES = "sources.json"
MISSIONS_PREFIX = "missions_"


def benchmark_path(name: str) -> Path:
    """Where benchmark ``name`` stores its JSON: ``assets/results/benchmarks/<name>.json``."""
    return BENCHMARKS_DIR / f"{name}.json"


def add_out_argument(parser: argparse.ArgumentParser, name: str) -> None:
    """``--out [FILE]``: also store the printed JSON (default FILE: ``benchmark_path(name)``)."""
    default = benchmark_path(name).relative_to(ROOT)
    parser.add_argument("--out", nargs="?", type=Path, const=benchmark_path(name), default=None,
                        metavar="FILE",
                        help=f"also store the printed JSON in FILE (no FILE: {default})")


def command_line(argv: list[str] | None = None) -> str:
    """The running script's command (``python benchmarks/bench_x.py ...``), its path relative
    to the repository root where it lies inside it."""
    argv = list(sys.argv if argv is None else argv)
    script = Path(argv[0]).resolve()
    if script.is_relative_to(ROOT):
        argv[0] = str(script.relative_to(ROOT))
    return shlex.join(["python", *argv])


def bundle_reference(bundle: str | Path) -> dict:
    """A bundle as a record names it: its folder relative to the repository (the name alone
    when outside it) and its ``bundle_identity``, never a machine's path."""
    path = Path(bundle).resolve()
    shown = path.relative_to(ROOT) if path.is_relative_to(ROOT) else Path(path.name)
    return {"folder": shown.as_posix(), "identity": bundle_identity(read_manifest(path))}


def write_benchmark(name: str, result: dict, path: str | Path,
                    argv: list[str] | None = None) -> Path:
    """Store ``result`` (the benchmark's printed JSON) in ``path`` with its command and time;
    a ``bundle`` path in it is stored as its ``bundle_reference``."""
    if isinstance(result.get("bundle"), str | Path):
        result = {**result, "bundle": bundle_reference(result["bundle"])}
    record = {"benchmark": name, "command": command_line(argv),
              "recorded": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"), "result": result}
    path = Path(path)
    atomic.write_text(path, json.dumps(record, indent=2) + "\n")
    return path


def read_json(path: str | Path) -> dict:
    """A stored JSON object; FileNotFoundError / ValueError naming the file when it is not one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no stored results at {path}")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not valid JSON: {err}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} does not hold a JSON object")
    return data


def load_sources(results_dir: str | Path = RESULTS_DIR) -> dict:
    """``sources.json`` of ``results_dir`` ({} when there is none)."""
    path = Path(results_dir) / SOURCES
    return read_json(path) if path.is_file() else {}


def load_missions(results_dir: str | Path = RESULTS_DIR) -> dict[str, dict]:
    """Every ``missions_<name>.json`` of ``results_dir``: ``{file name: contents}``, sorted."""
    files = sorted(Path(results_dir).glob(f"{MISSIONS_PREFIX}*.json"))
    return {f.name: read_json(f) for f in files}


def load_benchmarks(benchmarks_dir: str | Path = BENCHMARKS_DIR) -> dict[str, dict]:
    """Every stored benchmark of ``benchmarks_dir``: ``{name: record}``, sorted by name."""
    files = sorted(Path(benchmarks_dir).glob("*.json"))
    return {f.stem: read_json(f) for f in files}
