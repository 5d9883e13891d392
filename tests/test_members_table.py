"""The ensemble-size benchmark's table (``oceanlab.reporting.members``): one row per subset,
"–" for what a record lacks, and the stored record (the shipped bundle's subsets) rendered."""

from oceanlab.reporting.benchmarks_page import TABLES, benchmarks_page
from oceanlab.reporting.members import lead_columns, members_tables
from oceanlab.reporting.stored import benchmark_path, read_json


def subset(rmse_ratio: float, mission: bool = True) -> dict:
    """A subset's entry of 10 leads: RMSE / persistence ``rmse_ratio`` at the last lead."""
    scores = {"rmse": [0.1] * 10, "ratio_to_persistence": [0.5] * 9 + [rmse_ratio],
              "crps": [0.05] + [0.1] * 8 + [0.2], "picp": [0.66, 0.7, 0.68],
              "worst_coverage_deviation": 0.031}
    entry = {"forecast_s_per_init": 0.0123, "s_per_video": 4.5, "calibrated": scores,
             "raw": {**scores, "picp": [0.5, 0.9]}}
    if mission:
        entry["mission"] = {"ratio_mean": 0.8, "ratio_sem": None, "pooled_ratio": 0.777}
    return entry


def bundle_result() -> dict:
    return {"bundle": {"folder": "assets/bundle-simvp", "identity": "abc"}, "family": "simvp",
            "members": 20, "training_seconds": {"members": 6000.0}, "videos": 6,
            "inits_per_video": 180,
            "subsets": {"1": subset(0.9), "2": subset(0.8), "4": subset(0.7),
                        "8": subset(0.65), "16": subset(0.61, mission=False),
                        "20": subset(0.6)}}


def test_one_row_per_subset_smallest_first_with_its_figures():
    lines = members_tables(bundle_result())
    rows = [line for line in "\n".join(lines).splitlines() if line.startswith("| ")][1:]
    assert [row.split(" | ")[0] for row in rows] == ["| 1", "| 2", "| 4", "| 8", "| 16", "| 20"]
    assert rows[0] == ("| 1 | 0.500 | 0.500 | 0.900 | 0.0500 | 0.200 | 0.66-0.70 | 0.50-0.90 | "
                       "0.031 | 12.3 | 4.50 | 0.777 |")
    assert rows[4].endswith("| 4.50 | – |")  # no missions for 16 members
    assert ("the simvp ensemble of `assets/bundle-simvp` (20 members, members trained 100 min)"
            in lines[0])


def test_missing_fields_show_a_dash():
    old = {"members": 8, "epochs": 30, "videos": 4, "inits_per_video": 180, "subsets": {}}
    entry = subset(0.7)
    for scores in (entry["calibrated"], entry["raw"]):
        del scores["ratio_to_persistence"]
    del entry["s_per_video"], entry["mission"]
    old["subsets"]["1"] = entry
    row = [line for line in "\n".join(members_tables(old)).splitlines() if line.startswith("| 1 ")]
    assert row == ["| 1 | – | – | – | 0.0500 | 0.200 | 0.66-0.70 | 0.50-0.90 | 0.031 | 12.3 | "
                   "– | – |"]
    assert "a pilot ensemble of 8 members trained 30 epochs" in members_tables(old)[0]
    assert members_tables({"subsets": {}})[-2].count("\n") == 1  # a header and no rows


def test_lead_columns_are_1_5_and_the_last_or_the_middle():
    assert lead_columns(10) == [1, 5, 10]
    assert lead_columns(3) == [1, 2, 3]
    assert lead_columns(1) == [1]


def test_the_stored_record_renders_and_the_page_shows_it_as_a_table():
    assert TABLES["members"] is members_tables
    record = read_json(benchmark_path("members"))
    lines = members_tables(record["result"])
    rows = lines[2].splitlines()[2:]
    assert len(rows) == len(record["result"]["subsets"])
    largest = max(record["result"]["subsets"], key=int)
    subset = record["result"]["subsets"][largest]
    skill = subset["calibrated"]["ratio_to_persistence"]
    glider = subset["mission"]["pooled_ratio"]
    assert rows[-1].startswith(f"| {largest} | {skill[0]:.3f} |")
    assert rows[-1].endswith(f"| {glider:.3f} |")
    page = benchmarks_page()
    assert lines[2] in page and "`subsets.1.raw.rmse`" not in page
