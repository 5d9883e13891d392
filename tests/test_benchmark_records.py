"""Benchmark records say what is true: each target met or missed, transcribed figures marked
as such, and the bundle named by its identity, never by a machine's path."""

import json

import pytest

from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.registry import bundle_identity, read_manifest
from oceanlab.reporting import targets
from oceanlab.reporting.benchmarks_page import benchmarks_page
from oceanlab.reporting.stored import BENCHMARKS_DIR, load_benchmarks, write_benchmark


@pytest.mark.parametrize("measured, target, verdict", [
    (4.2, "< 5", "met"), (5.0, "< 5", "missed"), (2.0, ">= 2", "met"), (1.9, ">= 2", "missed"),
    (1e-7, "<= 1e-6", "met"), (True, True, "met"), (False, True, "missed"),
    ([1.2, 1.1, 0.9], ">= 1 each", "missed"), ([1.2, 1.1], ">= 1 each", "met"),
    (0.05, "0.03-0.15", "met"), (0.2, "0.03-0.15", "missed"),
    (12.0, "roughly 10-25", "not judged"), (None, "< 5", "not measured"),
    ("fast", "< 5", "not judged"),
])
def test_a_target_is_judged(measured, target, verdict):
    assert targets.judge(measured, target) == verdict


def test_the_page_says_which_targets_are_missed_and_which_records_were_transcribed(tmp_path):
    for name, record in {
        "fast": {"command": "python benchmarks/bench_fast.py --out", "recorded": "2026-12-21",
                 "result": {"seconds": 7.0, "targets": {"seconds": "< 5"}}},
        "old": {"command": "python benchmarks/bench_old.py", "provenance": "copied from a note",
                "result": {"ratio": 3.0, "targets": {"ratio": ">= 2"}}},
    }.items():
        (tmp_path / f"{name}.json").write_text(json.dumps(record))
    page = benchmarks_page(tmp_path)
    assert "| `seconds` | 7 | < 5 | missed |" in page
    assert "| `ratio` | 3 | >= 2 | met |" in page
    assert "**Transcribed, not measured by this code's `--out`:** copied from a note" in page
    assert "`python benchmarks/bench_old.py` (transcribed)" in page


def test_a_record_names_its_bundle_by_identity(tmp_path):
    path = write_benchmark("x", {"bundle": str(DEFAULT_BUNDLE), "seconds": 1.0},
                           tmp_path / "x.json", argv=["benchmarks/bench_x.py"])
    bundle = json.loads(path.read_text())["result"]["bundle"]
    assert bundle == {"folder": "assets/bundle-cpu",
                      "identity": bundle_identity(read_manifest(DEFAULT_BUNDLE))}


def strings(tree):
    if isinstance(tree, dict):
        for value in tree.values():
            yield from strings(value)
    elif isinstance(tree, list):
        for value in tree:
            yield from strings(value)
    elif isinstance(tree, str):
        yield tree


def test_no_stored_record_holds_a_machine_path():
    for name, record in load_benchmarks(BENCHMARKS_DIR).items():
        for text in strings(record.get("result", {})):
            assert not text.startswith(("/work", "/home", "/root", "/tmp")), (name, text)


def pilot_run(minutes: float, lead10: float, epochs: int = 7) -> dict:
    """A pilot run's record (bench_pilot.py) with 10 leads; only lead 10's skill varies."""
    scores = {"ratio_to_persistence": [0.5] * 9 + [lead10], "mean_crps": 0.2,
              "picp": [0.66, 0.7], "worst_coverage_error": 0.01}
    return {"budget_minutes": minutes, "training_epochs": {"members": epochs},
            "ensemble": scores, "ensemble-raw": {**scores, "picp": [0.5, 0.9]},
            "parameters": {"members": 100, "residual": 20},
            "cost": {"gflops_per_init": 0.5, "ms_per_init": 60.0, "s_per_video": 8.0}}


def test_the_pilot_shows_one_row_per_run_and_the_best_run_of_each_budget(tmp_path):
    result = {"videos": [0, 4], "data": "the synthetic ocean", "init_stride": 9,
              "reference": {**pilot_run(56.0, 0.8), "bundle": {"folder": "assets/bundle-cpu"},
                            "training_seconds": {"members": 3360.0}},
              "runs": {"simvp@5min": pilot_run(5.0, 0.7), "unet@5min": pilot_run(5.0, 0.9),
                       "unet@20min": pilot_run(20.0, 0.75)}}
    (tmp_path / "pilot.json").write_text(json.dumps(
        {"command": "python benchmarks/bench_pilot.py --out", "recorded": "2026-12-21",
         "result": result}))
    page = benchmarks_page(tmp_path)
    assert "| simvp@5min | 5 | 7 | 0.500 | 0.500 | 0.700 | 0.200 | 0.50-0.90 | 0.66-0.70 |" \
        in page
    assert ("| reference (assets/bundle-cpu as shipped then) | 56 | – | 0.500 | 0.500 | 0.800 |"
            in page)
    assert "- Best at 5 member minutes by the last lead's skill: `simvp@5min` (0.700x" in page
    assert "- Best at 20 member minutes by the last lead's skill: `unet@20min`" in page
    assert "| `runs." not in page  # the runs are tables, not flat figures
