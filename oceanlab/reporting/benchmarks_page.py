"""``docs/benchmarks.md``: every stored benchmark record, its command, provenance and
figures against their targets, each target met or missed (``reporting.targets``)."""

from __future__ import annotations

from pathlib import Path

from oceanlab.reporting import markdown as md
from oceanlab.reporting.generated import generated_note, shown
from oceanlab.reporting.members import members_tables
from oceanlab.reporting.pilot import pilot_tables
from oceanlab.reporting.stored import BENCHMARKS_DIR, load_benchmarks
from oceanlab.reporting.targets import judge


def transcribed(record: dict) -> bool:
    """A record whose figures were copied by hand (a ``provenance``), not stored by ``--out``."""
    return bool(record.get("provenance")) and not record.get("recorded")


# records shown as their own tables, not as flat figures
TABLES = {"pilot": pilot_tables, "members": members_tables}


def benchmark_section(name: str, record: dict, file: str) -> list[str]:
    """One record: its command and provenance, its figures against their targets (or its own
    tables, ``TABLES``), its notes."""
    result = record.get("result", {})
    targets = md.flatten(result.get("targets", {}))
    figures = md.flatten({k: v for k, v in result.items() if k != "targets"})
    out = [f"## {name}", "", f"{md.code(file)}: {md.code(record.get('command', '?'))}"]
    if record.get("recorded"):
        out[-1] += f", recorded {record['recorded']}"
    out.append("")
    if transcribed(record):
        out += [f"**Transcribed, not measured by this code's `--out`:** {record['provenance']}",
                ""]
    if name in TABLES:
        out += TABLES[name](result)
        figures = {}
    if targets:
        rows = [[md.code(k), md.plain(figures.get(k)), md.cell(str(t)),
                 judge(figures.get(k), t)] for k, t in targets.items()]
        out += [md.table(["figure", "measured", "target", "met"], rows, numeric=False), ""]
    if figures:
        out += [md.table(["figure", "value"],
                         [[md.code(k), md.plain(v)] for k, v in figures.items()],
                         numeric=False), ""]
    out += [f"- {md.cell(note)}" for note in record.get("notes", [])]
    return out + ([""] if record.get("notes") else [])


def benchmarks_page(benchmarks_dir: str | Path = BENCHMARKS_DIR) -> str:
    """``docs/benchmarks.md``: every stored benchmark record, its command and provenance."""
    records = load_benchmarks(benchmarks_dir)
    files = {name: shown(Path(benchmarks_dir) / f"{name}.json") for name in records}
    parts = ["# Benchmarks", "", generated_note([shown(benchmarks_dir) + "/*.json"]), "",
             "Each benchmark in `benchmarks/` prints one JSON object; with `--out` it also "
             "stores it in `assets/results/benchmarks/<name>.json`, which this page shows. "
             "Timings depend on the machine and on what else runs on it: compare the ratios "
             "within one record rather than seconds across records.", ""]
    parts += [f"- [{name}](#{name}): {md.code(r.get('command', '?'))}"
              + (" (transcribed)" if transcribed(r) else "") for name, r in records.items()]
    parts.append("")
    for name, record in records.items():
        parts += benchmark_section(name, record, files[name])
    return "\n".join(parts).rstrip() + "\n"
