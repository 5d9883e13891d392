"""Stored figures agree with the code: each file under assets/results/ that has a manifest copy
equals it, ``store`` writes both, and the shipped bundle's stored test slice recomputes."""

import json
import shutil

import numpy as np
import torch

from oceanlab import paths
from oceanlab.data.videos import Video
from oceanlab.models import load_forecasters
from oceanlab.paths import DEFAULT_BUNDLE, RESULTS_DIR
from oceanlab.protocol import stored
from oceanlab.registry import load_bundle, read_manifest
from oceanlab.training import frames_digest

SCORES = ("rmse", "mae", "picp", "mpiw", "crps", "brier")


def test_each_stored_file_equals_its_copy_in_the_manifest():
    manifest = read_manifest(DEFAULT_BUNDLE)
    for field, name in stored.SHIPPED_FILES.items():
        if field not in manifest:  # e.g. no plume: the synthetic grid misses the box
            assert not (RESULTS_DIR / name).exists(), f"assets/results/{name} has no {field}"
            continue
        on_disk = json.loads((RESULTS_DIR / name).read_text())
        assert on_disk == manifest[field], f"assets/results/{name} differs from manifest {field}"


def test_store_writes_the_manifest_and_for_the_shipped_bundle_its_files(tmp_path, monkeypatch):
    assets = tmp_path / "assets"
    shutil.copytree(DEFAULT_BUNDLE, assets / "bundle-cpu")
    (assets / "results").mkdir()
    monkeypatch.setattr(paths, "ASSETS", assets)
    monkeypatch.setattr(paths, "RESULTS_DIR", assets / "results")
    monkeypatch.setattr(paths, "DEFAULT_BUNDLE", assets / "bundle-cpu")
    results = {"ensemble": {"rmse": [0.1, 0.2]}}
    written = stored.store(assets / "bundle-cpu", "oceanlab evaluate --store", "two leads",
                           test_results=results, test_slice={"videos": [0]})
    assert written == [assets / "results" / "test_results.json"]
    assert json.loads(written[0].read_text()) == results
    manifest = read_manifest(assets / "bundle-cpu")
    assert manifest["test_results"] == results and manifest["test_slice"] == {"videos": [0]}
    sources = json.loads((assets / "results" / "sources.json").read_text())
    assert sources["test_results.json"]["command"] == "oceanlab evaluate --store"
    other = tmp_path / "mine"
    shutil.copytree(DEFAULT_BUNDLE, other)
    assert stored.store(other, "oceanlab evaluate --store", "", test_results=results) == []
    assert read_manifest(other)["test_results"] == results


def slice_videos(check: dict, seed: int) -> list[Video]:
    """The stored slice's videos, regenerated from the synthetic ocean (one region)."""
    from oceanlab.data.synthetic import generate

    ocean = generate(seed=seed, regions=[check["region"]])
    sst, n = ocean["sst"].values[0], check["frames"]
    return [Video(sst[s:s + n], ocean["time"].values[s:s + n], ocean["mask"].values[0],
                  ocean["lat"].values[0], ocean["lon"].values[0], check["region"], s)
            for s in check["starts"]]


def test_the_shipped_bundles_stored_test_slice_recomputes():
    """Every model of the shipped bundle, recomputed on the slice ``evaluate --store`` kept,
    scores what it stored (to float32 rounding across CPUs)."""
    torch.set_num_threads(1)
    bundle = load_bundle(DEFAULT_BUNDLE)
    check = bundle.manifest.get("test_slice")
    assert check is not None, "the shipped bundle has no test_slice: run oceanlab evaluate --store"
    assert sorted(check["results"]) == sorted(bundle.manifest["test_results"])
    videos = slice_videos(check, bundle.manifest["data"]["seed"])
    frames = "the same" if frames_digest(videos) == check["frames_sha256"] else "not"
    forecasters = load_forecasters(bundle, list(check["results"]))
    again = stored.slice_results(forecasters, videos, check["leads"], check["first"],
                                 check["scale"], check["tmin"], check["tmax"])
    for model, scores in check["results"].items():
        for score in SCORES:
            np.testing.assert_allclose(
                np.array(again[model][score], float), np.array(scores[score], float),
                rtol=1e-3, atol=1e-5,
                err_msg=f"{model} {score} on the stored slice (frames {frames} bit-equal)")
