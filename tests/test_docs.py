"""The generated docs match the stored results, and the docs' links resolve."""

import json
import re
import shutil
from pathlib import Path

import pytest

from oceanlab.cli import main
from oceanlab.paths import DEFAULT_BUNDLE, RESULTS_DIR
from oceanlab.reporting import markdown as md
from oceanlab.reporting.benchmarks_page import benchmarks_page
from oceanlab.reporting.generated import GENERATE_COMMAND
from oceanlab.reporting.mission_sections import pooled_text
from oceanlab.reporting.readme import FULL_PROTOCOL, README_BEGIN, README_END, readme_block
from oceanlab.reporting.results_page import (
    HEADING,
    StoredBundle,
    anchor,
    other_bundles,
    results_page,
)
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
    fig6 = json.loads((RESULTS_DIR / "missions_full.json").read_text())["summary"]
    mcts = fig6["ensemble"]["mcts"]  # the shipped ensemble's pooled MCTS score, fig. 6
    assert f"{mcts['pooled_ratio']:.3f} ± {mcts['pooled_ratio_sem']:.3f}" in results
    benchmarks = benchmarks_page()
    transcribed = [r for r in load_benchmarks().values() if r.get("provenance")]
    assert transcribed  # every transcribed record says so on the page
    assert benchmarks.count("**Transcribed, not measured by this code's") == len(transcribed)
    assert "| `mcts_speedup_vs_naive` | 77 | >= 10 | met |" in benchmarks


def anchors(text: str) -> set[str]:
    """The anchors GitHub gives the headings of ``text``: repeats get -1, -2 ..."""
    seen: dict[str, int] = {}
    out = set()
    for title in HEADING.findall(text):
        name = anchor(title)
        out.add(f"{name}-{seen[name]}" if seen.get(name) else name)
        seen[name] = seen.get(name, 0) + 1
    return out


def test_readme_block_is_the_headline_and_links_to_the_rest():
    """The README's block holds one short table per shipped bundle (skill over persistence,
    PICP, CRPS, the glider's pooled score) and links to the detailed sections, each to a
    heading the generated pages have."""
    block = readme_block()
    stored = StoredBundle.read(RESULTS_DIR, DEFAULT_BUNDLE)
    ens, pers = stored.results["ensemble"], stored.results["persistence"]
    glider = stored.missions[FULL_PROTOCOL]["summary"]["ensemble"]["mcts"]
    row = [*(md.number(ens["rmse"][k] / pers["rmse"][k]) for k in (0, -1)),
           md.number(ens["picp"][0]), md.number(ens["picp"][-1]), md.number(ens["crps"][-1]),
           pooled_text(glider)]
    assert f"| `ensemble` | {' | '.join(row)} |" in block
    assert "| `gp-cal` |" not in block and "calibrated baselines (`gp-cal`" in block
    tables = [line for line in block.splitlines() if line.startswith("|:")]
    assert len(tables) == 1 + len(other_bundles(DEFAULT_BUNDLE))  # no planner or pilot tables
    pages = {"docs/results.md": results_page(), "docs/benchmarks.md": benchmarks_page()}
    links = re.findall(r"\]\((docs/\w+\.md)#([\w-]+)\)", block)
    assert {page for page, _ in links} == set(pages)
    assert ("docs/benchmarks.md", "pilot") in links
    for page, name in links:
        assert name in anchors(pages[page]), f"the block links to a missing {page}#{name}"


def test_the_readmes_links_reach_their_headings():
    readme = (ROOT / "README.md").read_text()
    for target, name in re.findall(r"\]\(([^)#\s]+\.md)#([^)\s]+)\)", readme):
        assert name in anchors((ROOT / target).read_text()), f"README links to {target}#{name}"
    for name in re.findall(r"\]\(#([^)\s]+)\)", readme):
        assert name in anchors(readme), f"README links to its own missing #{name}"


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
