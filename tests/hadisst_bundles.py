"""Shared test helper: a tiny bundle trained on HadISST (``--data hadisst``, the whole 13x57
grid as one region, which covers the Nino-3.4 box) by the CLI in seconds, for the ENSO plume's
page, report and browser tests (the session fixture ``hadisst_bundle`` in conftest.py)."""

from __future__ import annotations

from pathlib import Path

from oceanlab.cli import main

TINY = ["--tile", "whole", "--members", "2", "--filters", "4", "--epochs", "1",
        "--steps-per-epoch", "2", "--next-frame-epochs", "0", "--residual-epochs", "1",
        "--residual-steps-per-epoch", "1", "--batch", "2", "--window", "8", "--warmup", "4",
        "--crop", "0", "--calib-videos", "2", "--calib-stride", "1", "--threads", "1",
        "--quiet", "--components", "ensemble,baselines"]


def train_hadisst(out: Path) -> Path:
    """Train the tiny HadISST bundle (ensemble and baselines, its default leads and split)
    into ``out`` with the CLI."""
    code = main(["train", "--data", "hadisst", *TINY, "--out", str(out)])
    assert code == 0, f"oceanlab train exited {code}"
    return out
