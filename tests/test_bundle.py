"""The shipped bundle (assets/bundle-cpu): it loads and reproduces the check in its manifest."""

import numpy as np
import pytest
import torch

from oceanlab.data.videos import Video
from oceanlab.models import load_forecasters
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.registry import load_bundle
from oceanlab.training import frames_digest, slice_rmse

pytestmark = pytest.mark.skipif(not (DEFAULT_BUNDLE / "manifest.json").is_file(),
                                reason=f"no shipped bundle at {DEFAULT_BUNDLE} yet "
                                       "(make it with `oceanlab train --preset cpu`)")


@pytest.fixture(scope="module")
def bundle():
    return load_bundle(DEFAULT_BUNDLE)


def check_videos(manifest: dict) -> list[Video]:
    """The check's validation videos, regenerated from the synthetic ocean (one region)."""
    from oceanlab.data.synthetic import generate
    check, data = manifest["check"], manifest["data"]
    assert data["source"] == "synthetic", "the shipped bundle is trained on the synthetic ocean"
    ocean = generate(seed=data["seed"], regions=[check["region"]])
    sst, n = ocean["sst"].values[0], check["length"]
    return [Video(sst[s:s + n], ocean["time"].values[s:s + n], ocean["mask"].values[0],
                  ocean["lat"].values[0], ocean["lon"].values[0], check["region"], s)
            for s in check["starts"]]


def test_manifest_records_what_the_team_needs(bundle):
    m = bundle.manifest
    assert m["command"].startswith("oceanlab train")
    assert {"config", "data", "split", "normaliser", "training_seconds", "validation",
            "check", "torch", "created"} <= set(m)
    val = m["validation"]["ensemble"]
    leads = m["config"]["leads"]
    for key in ("rmse", "picp_raw", "picp_calibrated", "persistence_rmse",
                "calibration_factors"):
        assert len(val[key]) == leads, key
    assert sum(f.stat().st_size for f in DEFAULT_BUNDLE.iterdir()) < 20e6


def test_shipped_bundle_reproduces_its_check(bundle):
    torch.set_num_threads(1)
    check = bundle.manifest["check"]
    videos = check_videos(bundle.manifest)
    # The frames' bytes match on a CPU like the training machine's; another CPU's BLAS and
    # SIMD kernels may round the synthetic ocean's last float32 bit differently, so the RMSE
    # decides, and the digest says which case a failure is.
    frames = "the same" if frames_digest(videos) == check["frames_sha256"] else "not bit-equal"
    model = load_forecasters(bundle, [check["model"]])[check["model"]]
    rmse = slice_rmse(model, videos, np.array(check["inits"]), check["leads"])
    np.testing.assert_allclose(
        [rmse[0], rmse[-1]], [check["rmse_lead_1"], check["rmse_lead_last"]], rtol=1e-4,
        err_msg=f"the bundle's check does not reproduce (frames {frames}): the synthetic "
                "generator or the model code changed since the bundle was trained: retrain it")
