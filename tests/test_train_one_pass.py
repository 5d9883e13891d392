"""Training in one pass through memory: the ensemble, the teammates' components and the
baselines' calibration are fitted in memory and the bundle is written once, never read back;
a component that fails to fit is reported and skipped."""

from __future__ import annotations

import inspect
import json
import sys

import pytest
from tiny_training import blob_ocean, tiny_config, train

from oceanlab import registry
from oceanlab.models import component_fits
from oceanlab.registry import load_bundle
from oceanlab.training import add_components


@pytest.fixture
def bundle_io(monkeypatch):
    """Every write (``save_bundle``) and read (``load_bundle``, ``read_manifest``) of a bundle
    by any oceanlab module, as (function name, path), in order."""
    calls = []
    for name in ("save_bundle", "load_bundle", "read_manifest"):
        original = getattr(registry, name)

        def counted(path, *args, _name=name, _original=original, **kwargs):
            calls.append((_name, path))
            return _original(path, *args, **kwargs)

        for module in list(sys.modules.values()):
            if (getattr(module, "__name__", "").startswith("oceanlab")
                    and getattr(module, name, None) is original):
                monkeypatch.setattr(module, name, counted)
    return calls


def test_training_writes_the_bundle_once_and_never_reads_it(tmp_path, bundle_io):
    out = train(blob_ocean(), tmp_path, tiny_config(members=2, epochs=1),
                components=("gp", "baselines"))
    assert bundle_io == [("save_bundle", out)]
    bundle = load_bundle(out)
    assert list(bundle.arrays) == ["ensemble", "gp", "baselines", "calibration"]
    assert "gp-cal" in bundle.component("calibration")[0]["models"]
    assert list(bundle.manifest["training_seconds"]) == ["members", "residual", "calibration",
                                                          "gp", "baselines"]
    assert set(bundle.manifest["validation"]) == {"ensemble", "calibration"}
    assert not (tmp_path / "bundle.partial").exists()  # the checkpoint goes after the write
    bundle_io.clear()
    add_components(out, blob_ocean(), ["baselines"])
    # read once (load_bundle reads the manifest it checks), written once
    assert bundle_io == [("load_bundle", out), ("read_manifest", out), ("save_bundle", out)]


def test_a_component_that_fails_is_reported_and_skipped(tmp_path, monkeypatch, capsys,
                                                         bundle_io):
    def fail(splits, spec, seed):
        raise RuntimeError("no GP today")

    monkeypatch.setitem(component_fits(), "gp", fail)
    out = train(blob_ocean(), tmp_path, tiny_config(members=2, epochs=1),
                components=("gp", "baselines"))
    err = capsys.readouterr().err
    assert (f"component 'gp' failed (RuntimeError: no GP today); add it later with "
            f"`oceanlab train --only-components gp --out {out}`") in err
    assert bundle_io == [("save_bundle", out)]
    bundle = load_bundle(out)
    assert list(bundle.arrays) == ["ensemble", "baselines", "calibration"]
    assert "gp" not in bundle.manifest["training_seconds"]
    assert "gp-cal" not in bundle.component("calibration")[0]["models"]


def test_a_failed_calibration_is_reported_and_the_bundle_kept(tmp_path, monkeypatch, capsys):
    def fail(*args):
        raise ValueError("no calibration today")

    monkeypatch.setattr("oceanlab.training.components.baseline_errors", fail)
    out = train(blob_ocean(), tmp_path, tiny_config(members=2, epochs=1),
                components=("baselines",))
    assert ("calibrating the baselines failed (ValueError: no calibration today); refit it "
            f"later with `oceanlab train --recalibrate --out {out}`") in capsys.readouterr().err
    bundle = load_bundle(out)
    assert list(bundle.arrays) == ["ensemble", "baselines"]
    assert list(bundle.manifest["validation"]) == ["ensemble"]


def test_every_teammate_component_has_one_fit_signature():
    fits = component_fits()
    assert sorted(fits) == ["baselines", "gp"]
    for fit in fits.values():
        assert list(inspect.signature(fit).parameters) == ["splits", "spec", "seed"]


def test_components_added_later_get_their_calibration_and_stale_figures_go(tmp_path):
    """A bundle trained with the ensemble alone, then ``--only-components gp,baselines`` (how
    the HadISST bundle was made): the added baselines are calibrated as in one training run,
    and test figures stored before the change are dropped from the manifest."""
    ocean = blob_ocean()
    out = train(ocean, tmp_path, tiny_config(members=2, epochs=1), components=())
    assert list(load_bundle(out).arrays) == ["ensemble"]
    manifest_file = out / "manifest.json"
    manifest = json.loads(manifest_file.read_text())
    manifest["test_results"] = {"ensemble": {"rmse": [1.0]}}
    manifest_file.write_text(json.dumps(manifest))
    add_components(out, ocean, ["gp", "baselines"])
    bundle = load_bundle(out)
    assert list(bundle.arrays) == ["ensemble", "gp", "baselines", "calibration"]
    assert {"gp-cal", "persistence-cal"} <= set(bundle.component("calibration")[0]["models"])
    assert "calibration" in bundle.manifest["validation"]
    assert "test_results" not in bundle.manifest
