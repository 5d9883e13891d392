"""``benchmarks/bench_ensemble.py`` on tiny bundles of the ConvLSTM and of SimVP: the vectorised
training step and the loop over the members ``split_members`` cuts it into give the same losses,
gradients and forecasts (and a wrong split would not), and the whole benchmark runs on a bundle
of either family, with forecasts of the bundle's leads, members and context."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from tiny_training import SPLIT, blob_ocean, tiny_config

from oceanlab.data.io import write_ocean
from oceanlab.data.spec import DataSpec
from oceanlab.forecast import valid_inits
from oceanlab.models import load_forecasters
from oceanlab.models.archs import arch_of
from oceanlab.registry import load_bundle, read_manifest
from oceanlab.training import Run, train_ensemble

ROOT = Path(__file__).resolve().parent.parent
MEMBERS = 3  # members of the timed nets (the bundles have 2)
FAMILIES = {  # window 17 holds 2 SimVP inits of 6 frames and 10 leads: a batch of inits
    "convlstm": dict(epochs=2),
    "simvp": dict(arch="simvp", window=17, warmup=6, hidden=8, blocks=1, epochs=2, crop=0),
}


def bench_ensemble():
    """The benchmark script as a module (``benchmarks/`` is no package)."""
    spec = importlib.util.spec_from_file_location("bench_ensemble",
                                                  ROOT / "benchmarks" / "bench_ensemble.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def bench():
    return bench_ensemble()


@pytest.fixture(scope="module", params=sorted(FAMILIES))
def bundle(request, tmp_path_factory) -> Path:
    """A tiny 2-member bundle of each family trained on the drifting blob, read from a file (so
    the benchmark opens the data its manifest names), in seconds."""
    folder = tmp_path_factory.mktemp(f"bench-ensemble-{request.param}")
    spec = DataSpec(path=str(write_ocean(blob_ocean(), folder / "blob.nc")), split=SPLIT)
    config = tiny_config(members=2, steps_per_epoch=2, **FAMILIES[request.param])
    return train_ensemble(spec.open(), config, Run(folder / "bundle", progress=False,
                                                    threads=1), spec, components=())


def member_config(bundle: Path):
    return load_forecasters(load_bundle(bundle), ["ensemble"])["ensemble"].members.config


@pytest.mark.parametrize("shape", ["small", "preset"])
def test_the_loop_over_the_members_is_the_vectorised_step(bench, bundle, shape):
    config = member_config(bundle)
    train = read_manifest(bundle)["config"]
    if shape == "small":
        step = bench.Step.make(config, MEMBERS, 2, config.context + config.leads
                               if arch_of(config) == "simvp" else 10, 32, 32)
    else:
        step = bench.Step.make(config, MEMBERS, train["batch"], train["window"], 16, 12)
    assert [net.config.members for net in step.singles] == [1] * MEMBERS
    same = step.differences()
    assert same["max_abs_output_difference"] < 1e-5
    assert same["max_abs_loss_difference"] < 1e-5
    assert same["max_abs_gradient_difference"] < 1e-5
    # the check sees a wrong split: the members' nets in another order
    grads = [p.grad.abs().max() for p in step.grouped.parameters()]
    assert min(grads) > 0  # every weight is trained, none left at a zero gradient
    step.singles = step.singles[1:] + step.singles[:1]
    wrong = step.differences()
    assert wrong["max_abs_output_difference"] > 1e-3
    assert wrong["max_abs_loss_difference"] > 0  # means over many random cells: close
    assert wrong["max_abs_gradient_difference"] > 1e-4


def test_the_benchmark_runs_on_a_bundle_of_either_family(bench, bundle, tmp_path):
    out, threads = tmp_path / "ensemble.json", torch.get_num_threads()
    try:
        result = bench.main(["--bundle", str(bundle), "--members", str(MEMBERS), "--repeats",
                             "1", "--threads", "1", "--videos", "2", "--stride", "5", "--store",
                             "--out", str(out)])
    finally:
        torch.set_num_threads(threads)
    manifest = read_manifest(bundle)
    config, train = member_config(bundle), manifest["config"]
    family, leads, direct = arch_of(config), train["leads"], arch_of(config) != "convlstm"
    assert (result["family"], result["members"]) == (family, 2)

    small, preset = result["train_step"], result["train_step_preset_shape"]
    for step in (small, preset):
        assert step["members"] == MEMBERS and step["vectorised_s"] > 0 and step["loop_s"] > 0
        for key in ("output", "loss", "gradient"):
            assert step[f"max_abs_{key}_difference"] < 1e-5
    if direct:
        assert small["input"] == [2, config.context, MEMBERS, 32, 32]
        assert small["inits_per_window"] == 1
        assert preset["inits_per_window"] == train["window"] - train["warmup"] - leads + 1 == 2
        assert preset["input"] == [train["batch"] * 2, train["warmup"], MEMBERS, 16, 16]
        assert (small["hidden"], small["blocks"]) == (train["hidden"], train["blocks"])
        convs = result["convolutions"]
        assert "gate_convolutions" not in result
    else:
        assert small["input"] == [2, 10, MEMBERS, config.in_channels, 32, 32]
        assert preset["input"] == [train["batch"], train["window"], MEMBERS, config.in_channels,
                                   train["crop"], train["crop"]]
        assert small["filters"] == train["filters"]
        convs = result["gate_convolutions"]
        assert convs["calls"] == 10 * len(train["filters"])  # every layer at every frame
    assert convs["calls"] > 0 and convs["grouped_s"] > 0 and convs["speedup_bound"] > 0

    video = DataSpec.from_manifest(manifest)
    test = video.splits(video.open())["test"]
    n_inits = valid_inits(test[0].n_frames, leads, video.first).size
    for precision in ("fp32", "bf16"):
        fc = result[f"forecast_{precision}"]
        assert (fc["n_inits"], fc["leads"], fc["members"]) == (n_inits, leads, 2)
        assert fc["context_frames"] == train["warmup"]
        assert fc["one_init_s"] > 0 and fc["all_inits_s"] > 0
    chunks = result["forecast_chunks"]
    assert chunks["n_inits"] == min(32, n_inits) and list(chunks["seconds"]) == [
        "1", "4", "8", "16", "32"]
    gap = result["bf16_vs_fp32"]
    assert len(gap["rmse_fp32"]) == len(gap["rmse_bf16"]) == leads
    assert gap["max_abs_mean_difference_c"] < 0.5
    # bf16 ran: not the fp32 rollout the cache held (its key does not hold the precision)
    assert gap["max_abs_mean_difference_c"] + gap["max_abs_std_difference_c"] > 0

    skill = result["test_skill"]
    assert len(skill["videos"]) == min(2, len(test))
    for key in ("rmse", "persistence_rmse", "picp_raw", "picp_calibrated", "picp_band",
                "rmse_ratio_to_persistence"):
        assert len(skill[key]) == leads and np.isfinite(skill[key]).all(), key
    assert manifest["test"] == {"ensemble": skill}  # --store

    record = json.loads(out.read_text())
    assert record["benchmark"] == "ensemble" and record["result"]["family"] == family
    assert record["result"]["bundle"]["folder"] == "bundle"  # outside the repository: its name
    assert set(record["result"]["targets"]) == {"train_step.speedup", "forecast_fp32.one_init_s",
                                                "forecast_fp32.all_inits_s"}
    # the forecasts the benchmark times have the bundle's leads and members
    model = load_forecasters(load_bundle(bundle), ["ensemble"])["ensemble"]
    forecast = model.forecast(test[0], valid_inits(test[0].n_frames, leads, video.first)[:3],
                              leads)
    assert forecast.mean.shape == (3, leads, *test[0].mask.shape)
    assert forecast.samples.shape == (3, 2, leads, *test[0].mask.shape)
