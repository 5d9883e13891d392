"""Where ``oceanlab train`` writes: a new folder by default, never over an existing bundle
unless asked (``--resume`` of its own run, ``--force`` otherwise), and never into the shipped
bundle."""

from __future__ import annotations

import datetime as dt

import pytest
import short_bundles

from oceanlab.cli import main
from oceanlab.cli.train import default_out
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.registry import read_manifest
from oceanlab.training import Run

TRAIN_1_LEAD = [*short_bundles.LEADS_DATA[1], *short_bundles.TINY]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return short_bundles.write_monthly(tmp_path_factory.mktemp("data"))


def test_training_never_overwrites_a_bundle_unless_forced(data, tmp_path, capsys):
    out = short_bundles.train_bundle(data, tmp_path / "bundle", 1)
    written = (out / "manifest.json").read_text()
    argv = ["train", "--data", str(data), *TRAIN_1_LEAD, "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "exists and training never overwrites it" in err and "--force" in err
    assert main([*argv, "--resume"]) == 2  # its run finished: nothing to resume
    assert "no checkpoint" in capsys.readouterr().err
    assert (out / "manifest.json").read_text() == written
    assert main([*argv, "--force"]) == 0
    assert read_manifest(out)["command"].endswith("--force")


def test_training_without_out_writes_a_new_folder(data, tmp_path, monkeypatch, capsys):
    shipped = DEFAULT_BUNDLE / "manifest.json"
    before = shipped.stat().st_mtime_ns if shipped.is_file() else None
    monkeypatch.chdir(tmp_path)
    argv = ["train", "--data", str(data), *TRAIN_1_LEAD]
    assert main(argv) == 0 and main(argv) == 0
    written = sorted((tmp_path / "runs").glob("bundle-cpu-*"))
    assert len(written) == 2 and all((b / "manifest.json").is_file() for b in written)
    err = capsys.readouterr().err
    assert all(f"writing a new bundle {b.relative_to(tmp_path)}" in err for b in written)
    assert (shipped.stat().st_mtime_ns if shipped.is_file() else None) == before


def test_new_folders_are_numbered_when_the_name_is_taken(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    now = dt.datetime(2026, 12, 16, 15, 45, 9, tzinfo=dt.UTC)
    first = default_out("paper", now)
    assert str(first) == "runs/bundle-paper-20261216-154509"
    first.mkdir(parents=True)
    assert default_out("paper", now).name == "bundle-paper-20261216-154509-2"


@pytest.mark.parametrize("option", [["--recalibrate"], ["--only-components", "gp"],
                                    ["--resume"]])
def test_options_on_an_existing_bundle_must_name_it(option, capsys):
    assert main(["train", *option, "--quiet"]) == 2
    assert "name it with --out BUNDLE" in capsys.readouterr().err


def test_a_resumed_run_may_write_its_own_bundle(tmp_path):
    out = tmp_path / "bundle"
    out.mkdir()
    run = Run(out, resume=True)
    with pytest.raises(ValueError, match="no checkpoint"):
        run.check_output()
    run.checkpoint.parent.mkdir()
    run.checkpoint.write_bytes(b"")  # an interrupted run (its bundle written, then stopped)
    run.check_output()
    with pytest.raises(ValueError, match="--force"):
        Run(out).check_output()
    Run(out, force=True).check_output()
