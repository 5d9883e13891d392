"""The generated docs match the stored results, and the docs' links resolve."""

import json
import re
import shutil
from pathlib import Path

import pytest

from oceanlab.cli import main
from oceanlab.reporting import markdown as md
from oceanlab.reporting.benchmarks_page import benchmarks_page
from oceanlab.reporting.generated import GENERATE_COMMAND
from oceanlab.reporting.readme import README_BEGIN, README_END
from oceanlab.reporting.results_page import results_page
from oceanlab.reporting.stored import (
    add_out_argument,
    benchmark_path,
    load_benchmarks,
    write_benchmark,
)

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
STALE = f"is out of date: run `{GENERATE_COMMAND}` and commit the result"


def test_committed_docs_are_what_the_stored_results_generate(tmp_path):
    readme = tmp_path / "README.md"
    shutil.copy(ROOT / "README.md", readme)
    out = {"results.md": tmp_path / "results.md", "benchmarks.md": tmp_path / "benchmarks.md"}
    assert main(["report", "--markdown", str(out["results.md"]), "--benchmarks",
                 str(out["benchmarks.md"]), "--readme", str(readme)]) == 0
    for name, generated in out.items():
        assert generated.read_text() == (ROOT / "docs" / name).read_text(), f"docs/{name} {STALE}"
    assert readme.read_text() == (ROOT / "README.md").read_text(), f"README.md's block {STALE}"


def test_generated_pages_show_sources_and_provenance():
    results = results_page()
    assert "Synthetic data" in results and "`assets/results/test_results.json`" in results
    assert "0.819 ± 0.011" in results  # the shipped ensemble's pooled MCTS score, fig. 6
    benchmarks = benchmarks_page()
    transcribed = [r for r in load_benchmarks().values() if r.get("provenance")]
    assert transcribed  # every transcribed record says so on the page
    assert benchmarks.count("**Transcribed, not measured by this code's") == len(transcribed)
    assert "| `mcts_speedup_vs_naive` | 77 | >= 10 | met |" in benchmarks


def test_readme_block_needs_its_markers(tmp_path):
    with pytest.raises(ValueError, match="results:begin"):
        md.replace_block("no markers here", "x", README_BEGIN, README_END)
    text = f"a\n{README_BEGIN}\nold\n{README_END}\nb\n"
    assert md.replace_block(text, "new", README_BEGIN, README_END) == (
        f"a\n{README_BEGIN}\nnew\n{README_END}\nb\n")
    (tmp_path / "README.md").write_text("nothing to replace")
    assert main(["report", "--readme", str(tmp_path / "README.md")]) == 2


def test_report_needs_something_to_write():
    assert main(["report"]) == 2


def test_number_formatting():
    assert [md.number(v) for v in (0.66, 0.0317, 67761.57, 10.0, 3, None, float("nan"))] == [
        "0.660", "0.0317", "6.78e+04", "10.0", "3", "–", "–"]
    assert md.flatten({"a": {"b": 1, "c": {"d": 2}}, "e": {}}) == {"a.b": 1, "a.c.d": 2, "e": {}}


def test_benchmark_records(tmp_path):
    import argparse

    parser = argparse.ArgumentParser()
    add_out_argument(parser, "planning")
    assert parser.parse_args([]).out is None
    assert parser.parse_args(["--out"]).out == benchmark_path("planning")
    assert parser.parse_args(["--out", "x.json"]).out == Path("x.json")
    path = write_benchmark("planning", {"speedup": 2.5, "targets": {"speedup": ">= 2"}},
                           tmp_path / "benchmarks" / "planning.json",
                           argv=[str(ROOT / "benchmarks" / "bench_planning.py"), "--videos", "2"])
    record = json.loads(path.read_text())
    assert record["command"] == "python benchmarks/bench_planning.py --videos 2"
    assert record["result"]["speedup"] == 2.5 and record["recorded"].endswith("Z")
    page = benchmarks_page(tmp_path / "benchmarks")
    assert "| `speedup` | 2.5 | >= 2 |" in page and "recorded" in page


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_links_resolve_and_design_md_is_not_cited(page):
    text = page.read_text()
    assert "DESIGN.md" not in text
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
        if not target.startswith(("http://", "https://")):
            assert (page.parent / target).exists(), f"{page.name} links to missing {target}"
