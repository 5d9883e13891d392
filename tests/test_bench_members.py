"""``benchmarks/bench_members.py --bundle``: the first k members of an existing bundle of a
direct family, each calibrated and scored on the test split its manifest records, with no
training; the 1-member subset is exactly member 0 of the bundle."""

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest
from tiny_training import SPLIT, blob_ocean, tiny_config

from oceanlab.data.io import write_ocean
from oceanlab.data.spec import DataSpec
from oceanlab.forecast import truth_cube, valid_inits
from oceanlab.models import load_forecasters
from oceanlab.registry import load_bundle
from oceanlab.reporting.members import members_tables
from oceanlab.reporting.stored import bundle_reference
from oceanlab.training import Run, train_ensemble

ROOT = Path(__file__).resolve().parent.parent
MEMBERS = 3


def bench_members():
    """The benchmark script as a module (``benchmarks/`` is no package)."""
    spec = importlib.util.spec_from_file_location("bench_members",
                                                  ROOT / "benchmarks" / "bench_members.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def simvp_bundle(tmp_path_factory) -> Path:
    """A tiny 3-member SimVP bundle trained on the drifting blob, read from a file (so the
    benchmark opens the data its manifest names), in seconds; its members differ."""
    folder = tmp_path_factory.mktemp("bench-members")
    spec = DataSpec(path=str(write_ocean(blob_ocean(), folder / "blob.nc")), split=SPLIT)
    config = tiny_config(arch="simvp", members=MEMBERS, window=16, warmup=6, hidden=8,
                         blocks=1, epochs=3, steps_per_epoch=4, lr=1e-2, crop=0)
    return train_ensemble(spec.open(), config, Run(folder / "bundle", progress=False,
                                                    threads=1), spec, components=())


def water_rmse(cube: np.ndarray, truth: np.ndarray, water: np.ndarray) -> np.ndarray:
    """RMSE per lead of (init, lead, y, x) ``cube`` against ``truth`` over ``water``."""
    return np.sqrt(np.mean(((cube - truth)[:, :, water]) ** 2, axis=(0, 2)))


def figures(tree, path=""):
    """Every number of a nested record, with where it is."""
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from figures(value, f"{path}.{key}")
    elif isinstance(tree, list):
        for i, value in enumerate(tree):
            yield from figures(value, f"{path}[{i}]")
    else:
        yield path, tree


def test_bundle_mode_scores_the_first_k_members_of_the_bundle(simvp_bundle, tmp_path):
    out = tmp_path / "members.json"
    result = bench_members().main(["--bundle", str(simvp_bundle), "--videos", "1",
                                   "--mission-runs", "1", "--threads", "1", "--out", str(out)])
    bundle = load_bundle(simvp_bundle)
    assert list(result["subsets"]) == ["1", "2", "3"]
    assert result["bundle"] == bundle_reference(simvp_bundle)
    assert (result["family"], result["members"]) == ("simvp", MEMBERS)
    assert result["training_seconds"] == bundle.manifest["training_seconds"]
    for where, value in figures(result["subsets"]):
        if where.endswith("ratio_sem"):  # the SEM over one video
            assert value is None
        else:
            assert isinstance(value, int | float) and math.isfinite(value), (where, value)
    for entry in result["subsets"].values():
        assert set(entry) >= {"raw", "calibrated", "mission", "forecast_s_per_init",
                              "s_per_video"}
    # the whole ensemble calibrated again is calibrated as `oceanlab train` calibrated it
    np.testing.assert_allclose(result["subsets"][str(MEMBERS)]["calibration_factors"],
                               result["bundle_calibration"], atol=2e-4)

    # the 1-member subset is member 0 of the bundle: its raw RMSE is that of member 0's
    # forecast (the bundle's own ensemble forecast, member 0's samples), scored here alone
    spec = DataSpec.from_manifest(bundle.manifest)
    test = spec.splits(spec.open())["test"]
    video = test[result["test_videos"][0]]
    inits = valid_inits(video.n_frames, spec.leads, spec.first)
    assert result["inits_per_video"] == inits.size
    forecast = load_forecasters(bundle, ["ensemble-raw"])["ensemble-raw"].forecast(
        video, inits, spec.leads)
    truth = truth_cube(video, inits, spec.leads)
    alone = [water_rmse(forecast.samples[:, m], truth, video.mask) for m in range(MEMBERS)]
    one = result["subsets"]["1"]
    np.testing.assert_allclose(one["raw"]["rmse"], alone[0], atol=1e-4)
    assert np.abs(alone[1] - alone[0]).max() > 1e-3  # another member would not match
    np.testing.assert_allclose(result["subsets"][str(MEMBERS)]["raw"]["rmse"],
                               water_rmse(forecast.mean, truth, video.mask), atol=1e-4)
    persistence = water_rmse(video.frames[inits][:, None], truth, video.mask)
    np.testing.assert_allclose(one["raw"]["ratio_to_persistence"], alone[0] / persistence,
                               atol=1e-3)

    record = json.loads(out.read_text())
    assert record["benchmark"] == "members" and record["result"] == result
    rows = members_tables(record["result"])[2].splitlines()[2:]
    assert [row.split(" | ")[0] for row in rows] == ["| 1", "| 2", "| 3"]
