"""Training learns: a tiny ensemble trained for seconds on a drifting blob beats persistence at
lead 1 on the held-out test split, by a margin that its untrained members miss."""

import numpy as np
import pytest
import torch
from tiny_training import SPLIT, blob_ocean, tiny_config
from tiny_training import train as train_tiny

from oceanlab.data.videos import Normaliser, make_splits
from oceanlab.forecast import truth_cube, valid_inits
from oceanlab.metrics import lead_scores
from oceanlab.models import load_forecasters
from oceanlab.models.ensemble import EnsembleForecaster
from oceanlab.registry import load_bundle
from oceanlab.training import initial_members, initial_residual, warmup_of

torch.set_num_threads(1)
# Next-frame MSE on whole 16x16 frames at a high learning rate: lead 1 in the fewest steps.
CONFIG = tiny_config(members=2, objective="next-frame", window=6, crop=0, batch=4, lr=2e-2,
                     epochs=6, steps_per_epoch=10)
# Lead-1 RMSE at most this fraction of persistence's: well above what the fixed seeds reach,
# well below the untrained members (their delta head starts at persistence).
MARGIN = 0.8


@pytest.fixture(scope="module")
def ocean():
    return blob_ocean()


def lead_1_rmse_ratio(forecaster, videos) -> float:
    """Lead-1 RMSE of ``forecaster`` over persistence's, over the water cells of every valid
    init (of 10-lead forecasts) of ``videos``."""
    model, persistence = [], []
    for i in range(len(videos)):
        video = videos[i]
        inits = valid_inits(len(video.frames))
        truth = truth_cube(video, inits, 1)[:, 0][:, video.mask]
        mean = forecaster.forecast(video, inits).mean[:, 0][:, video.mask]
        model.append(mean - truth)
        persistence.append(video.frames[inits][:, video.mask] - truth)
    err, last = np.concatenate(model).reshape(1, -1), np.concatenate(persistence).reshape(1, -1)
    no_band = np.zeros_like(err)
    return float(lead_scores(err, no_band)["rmse"][0] / lead_scores(last, no_band)["rmse"][0])


def test_a_trained_ensemble_beats_persistence_at_lead_1(ocean, tmp_path):
    splits = make_splits(ocean, SPLIT)
    bundle = load_bundle(train_tiny(ocean, tmp_path, CONFIG))
    trained = load_forecasters(bundle, ["ensemble"])["ensemble"]
    assert lead_1_rmse_ratio(trained, splits["test"]) <= MARGIN
    # the same members at their initial weights do not clear the margin
    untrained = EnsembleForecaster(initial_members(CONFIG, 0, CONFIG.members),
                                   initial_residual(CONFIG),
                                   Normaliser.fit(splits["A"].frames()), None,
                                   context=warmup_of(CONFIG))
    assert lead_1_rmse_ratio(untrained, splits["test"]) > MARGIN
