"""The mission benchmark and the evaluation as units of work: the same results in-process, on
local worker processes and on a dask LocalCluster; a store makes a rerun resume."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import asdict

import numpy as np
import pytest
import xarray as xr
from oceans import drifting_blob_ocean

from oceanlab.cli import main
from oceanlab.constants import FIRST_INIT
from oceanlab.data.videos import SplitConfig, make_splits
from oceanlab.forecast import Forecast
from oceanlab.models import MODELS as MODEL_LOADERS
from oceanlab.models.baselines import fit_component
from oceanlab.protocol import evaluation, missions
from oceanlab.protocol.evaluation import evaluate, evaluate_units
from oceanlab.protocol.inputs import Inputs
from oceanlab.protocol.missions import run_benchmark, run_benchmark_units
from oceanlab.protocol.results import load_results
from oceanlab.registry import load_bundle, save_bundle

SPLIT = SplitConfig(length=190, overlap=0, blocks=4, pattern=("A", "B", "val", "test"))
MODELS = ["persistence", "climatology", "damped-persistence"]
PLANNERS = ["greedy", "mcts", "random"]
MISSION = {"runs": 2, "seed": 3, "end": 24, "simulations": 20}


def tiny_ocean(n_regions=2, n_time=800, size=16, seed=0) -> xr.Dataset:
    """Warm blobs drifting across a 16x16 grid around the 17-17.5 C band, a land corner."""
    return drifting_blob_ocean(n_regions, n_time, size, seed, base=16.2, amplitude=1.6,
                               width=10.0, speed=(0.05, 0.07))


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Inputs:
    """A tiny ocean file and a baselines-only bundle fitted on it, as plain-value inputs."""
    folder = tmp_path_factory.mktemp("distributed")
    ocean = tiny_ocean()
    ocean.to_netcdf(folder / "ocean.nc")
    manifest = {"split": {"config": asdict(SPLIT)}, "normaliser": {"lo": 14.0, "hi": 19.0}}
    bundle = save_bundle(folder / "bundle", manifest,
                         {"baselines": fit_component(make_splits(ocean, SPLIT))})
    return Inputs.resolve(bundle, "test", folder / "ocean.nc")


def executors(local_cluster):
    """In-process and dask; local workers are tested with a store (each pool start costs
    seconds: its workers import and load everything)."""
    return [{}, {"executor": "dask", "scheduler": local_cluster}]


def test_inputs_are_plain_and_load_the_bundle_and_data(inputs, tmp_path):
    assert isinstance(inputs.bundle, str) and isinstance(inputs.data, str)
    assert inputs.spec.split == SPLIT and len(inputs.videos()) == 2
    assert inputs.model_names() == MODELS
    assert inputs.videos()[1].n_frames == 190
    assert hash(inputs) == hash(Inputs.resolve(inputs.bundle, "test", inputs.data))
    with pytest.raises(FileNotFoundError):
        Inputs.resolve(inputs.bundle, "test", tmp_path / "nowhere.nc")
    changed = dataclasses.replace(inputs, identity="other")
    with pytest.raises(ValueError, match="not the one"):
        changed.forecasters(["persistence"])


def test_evaluation_is_the_same_on_every_executor_and_resumes(inputs, local_cluster, tmp_path,
                                                              monkeypatch):
    videos = inputs.videos()
    expected = evaluate(inputs.forecasters(MODELS), [videos[1], videos[0]], scale=5.0,
                        identity=inputs.identity, split="test", data=inputs.data)
    for options in executors(local_cluster):
        ds = evaluate_units(inputs, MODELS, [1, 0], scale=5.0, **options)
        xr.testing.assert_identical(ds, expected)
    assert float(expected["rmse"].sel(model="persistence", lead=10)) > 0

    store = tmp_path / "units"
    first = evaluate_units(inputs, MODELS, [1, 0], scale=5.0, store=store, workers=2)
    assert sorted(path.name for path in store.iterdir()) == [
        "evaluate-test-0000.npz", "evaluate-test-0001.npz"]

    def no_work(*args, **kwargs):
        raise AssertionError("a stored unit ran again")

    monkeypatch.setattr(evaluation, "video_summary", no_work)
    xr.testing.assert_identical(evaluate_units(inputs, MODELS, [1, 0], scale=5.0, store=store),
                                first)
    xr.testing.assert_identical(first, expected)


def test_missions_are_the_same_on_every_executor_and_resume(inputs, local_cluster, tmp_path,
                                                            monkeypatch):
    videos = inputs.videos()
    chosen = [videos[1], videos[0]]
    forecasters = inputs.forecasters(MODELS)
    inits = np.arange(FIRST_INIT, MISSION["end"])
    forecasts = {name: [f.forecast(video, inits) for video in chosen]
                 for name, f in forecasters.items()}
    expected = run_benchmark(chosen, forecasts, PLANNERS, **MISSION)
    assert int(expected["perfect_exhaustive"].sum()) > 0
    assert int(expected["score"].sel(planner="greedy").sum()) > 0
    for options in executors(local_cluster):
        ds = run_benchmark_units(inputs, MODELS, [1, 0], PLANNERS, **MISSION, **options)
        xr.testing.assert_identical(ds, expected)

    store = tmp_path / "units"
    seen = []
    first = run_benchmark_units(inputs, MODELS, [1, 0], PLANNERS, **MISSION, store=store,
                                workers=2, progress=lambda *done: seen.append(done))
    units = 2 * (1 + len(MODELS))  # 2 videos x (perfect + each model)
    assert [done for done, _, _ in seen] == list(range(1, units + 1)) and seen[-1][1] == units
    assert len(list(store.glob("*.npz"))) == units

    def no_work(*args, **kwargs):
        raise AssertionError("a stored unit ran again")

    monkeypatch.setattr(missions, "run_mission", no_work)
    again = run_benchmark_units(inputs, MODELS, [1, 0], PLANNERS, **MISSION, store=store)
    xr.testing.assert_identical(again, first)
    xr.testing.assert_identical(first, expected)


def test_cli_mission_and_evaluate_take_executor_options(inputs, local_cluster, tmp_path, capsys):
    common = ["--bundle", inputs.bundle, "--data", inputs.data]
    dask = ["--executor", "dask", "--scheduler", local_cluster.scheduler_address]
    out = tmp_path / "missions"
    mission = ["mission", *common, "--videos", "1", "--runs", "1", "--planner", "greedy",
               "--models", "persistence", "--out", str(out)]
    assert main([*mission, *dask]) == 0
    summary = json.loads((out / "missions.json").read_text())
    assert set(summary["summary"]) == {"persistence"}
    assert len(list((out / "units").glob("*.npz"))) == 2
    with xr.open_dataset(out / "missions.nc") as ds:
        xr.testing.assert_identical(ds.load(), run_benchmark_units(
            inputs, ["persistence"], [0], ["greedy"], runs=1))
    assert main(mission) == 0  # in-process now: resumes from OUT/units
    assert json.loads((out / "missions.json").read_text()) == summary

    results = tmp_path / "results"
    assert main(["evaluate", *common, "--out", str(results), "--videos", "1", "--store"]) == 0
    ds = load_results(results)
    assert ds.attrs["n_videos"] == 1 and list(ds["model"].values) == MODELS
    expected = evaluate(inputs.forecasters(MODELS), [inputs.videos()[0]], scale=5.0)
    np.testing.assert_array_equal(ds["rmse"], expected["rmse"])
    np.testing.assert_array_equal(ds["nmpiw"], expected["nmpiw"])  # scale 19 - 14 (normaliser)
    assert ds.attrs["data"] == inputs.data and ds.attrs["bundle"] == inputs.bundle
    stored = load_bundle(inputs.bundle).manifest
    np.testing.assert_allclose(load_results(stored)["rmse"], ds["rmse"])
    capsys.readouterr()
    bad = ["evaluate", *common, "--out", str(results), "--workers", "2", "--scheduler",
           "tcp://127.0.0.1:9"]
    assert main(bad) == 2
    assert "--executor dask" in capsys.readouterr().err
    assert main(["evaluate", "--bundle", str(tmp_path / "none"), "--out", str(results)]) == 2


class LaggedPersistence:
    """Persistence with lagged frames as members (for scenario planners)."""

    name = "lagged"

    def forecast(self, video, inits, leads=10):
        inits = np.asarray(inits)
        mean = np.repeat(video.frames[inits][:, None], leads, axis=1)
        lagged = np.stack([video.frames[inits - j] for j in range(3)], axis=1)
        samples = np.repeat(lagged[:, :, None], leads, axis=2)
        return Forecast(mean, np.full_like(mean, 0.3), inits, self.name, samples=samples)


def test_cli_mission_scenario_planner_and_bad_band(inputs, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(MODEL_LOADERS, "lagged", lambda bundle: LaggedPersistence())
    out = tmp_path / "missions"
    code = main(["mission", "--bundle", inputs.bundle, "--data", inputs.data, "--videos", "1",
                 "--runs", "1", "--planner", "mcts-scenarios", "--simulations", "20",
                 "--models", "lagged", "--out", str(out)])
    assert code == 0
    summary = json.loads((out / "missions.json").read_text())
    assert set(summary["summary"]["lagged"]) == {"mcts-scenarios"}
    assert "pooled" in capsys.readouterr().out
    assert main(["mission", "--tmin", "18", "--tmax", "17", "--out", str(out)]) == 2
    assert "Tmin" in capsys.readouterr().err
