"""The app's background forecasting runs in a process of its own (ForecastWorker), so the
server's interpreter stays the page's: the same forecasts as in-process, errors reported,
a dead process replaced."""

import os
import time

import numpy as np
import pytest

from oceanlab.appcore import forecast_cache
from oceanlab.data.videos import Video
from oceanlab.forecast import Forecast


def ramp_video(n_frames: int = 24) -> Video:
    frames = (10 + np.arange(n_frames, dtype=np.float32)[:, None, None]
              + np.zeros((1, 4, 5), np.float32))
    times = np.datetime64("2015-01-01T03") + np.arange(n_frames) * np.timedelta64(6, "h")
    return Video(frames, times.astype("datetime64[ns]"), np.ones((4, 5), bool),
                 np.zeros((4, 5)), np.zeros((4, 5)), "ramp")


class PidPersistence:
    """Persistence whose std is the id of the process that computed it."""

    name = "pid-persistence"

    def forecast(self, video, inits, leads=10):
        mean = np.repeat(video.frames[inits][:, None], leads, axis=1)
        std = np.full_like(mean, os.getpid())
        return Forecast(mean, std, inits, self.name)


class Failing:
    name = "failing"

    def forecast(self, video, inits, leads=10):
        raise ValueError("no forecast today")


@pytest.fixture
def worker():
    worker = forecast_cache.ForecastWorker()
    yield worker
    worker.stop()


def test_the_worker_forecasts_in_another_process_as_this_one_would(worker):
    video, inits = ramp_video(), np.arange(10, 14)
    fc, seconds = worker.predict(PidPersistence(), video, inits, 3)
    here = PidPersistence().forecast(video, inits, 3)
    np.testing.assert_array_equal(fc.mean, here.mean)
    assert np.all(fc.std != os.getpid()) and seconds >= 0
    again, _ = worker.predict(PidPersistence(), video, inits, 3)  # a new forecaster object
    assert np.all(again.std == fc.std)  # the same process


def test_a_failing_forecaster_is_an_error_and_the_process_goes_on(worker):
    with pytest.raises(RuntimeError, match="ValueError: no forecast today"):
        worker.predict(Failing(), ramp_video(), np.arange(10, 12), 2)
    fc, _ = worker.predict(PidPersistence(), ramp_video(), np.arange(10, 12), 2)
    assert fc.mean.shape == (2, 2, 4, 5)


def test_a_dead_process_is_started_again(worker):
    video = ramp_video()
    first, _ = worker.predict(PidPersistence(), video, np.arange(10, 12), 2)
    worker._process.kill()
    worker._process.wait()
    second, _ = worker.predict(PidPersistence(), video, np.arange(10, 12), 2)
    assert second.std[0, 0, 0, 0] != first.std[0, 0, 0, 0]


def test_the_background_filler_fills_from_the_worker_process():
    video = ramp_video()
    lazy = forecast_cache.VideoForecast(PidPersistence(), video, leads=3, chunk=4)
    filler = forecast_cache.BackgroundFiller()
    try:
        filler.request(lazy)
        deadline = time.monotonic() + 60
        while not lazy.complete and time.monotonic() < deadline:
            time.sleep(0.05)
        assert lazy.complete and not filler.errors
        np.testing.assert_array_equal(lazy.forecast.mean,
                                      PidPersistence().forecast(video, lazy.inits, 3).mean)
        assert np.all(lazy.forecast.std != os.getpid())  # computed elsewhere
        assert lazy.seconds_left() == 0
    finally:
        filler.stop()


def test_the_filler_reports_a_failing_model_and_goes_on():
    video = ramp_video()
    bad = forecast_cache.VideoForecast(Failing(), video, leads=3, chunk=4)
    good = forecast_cache.VideoForecast(PidPersistence(), video, leads=3, chunk=4)
    filler = forecast_cache.BackgroundFiller()
    try:
        filler.request_all([bad, good])
        deadline = time.monotonic() + 60
        while not good.complete and time.monotonic() < deadline:
            time.sleep(0.05)
        assert good.complete and not bad.complete
        assert filler.errors == ["failing: ValueError: no forecast today"]
    finally:
        filler.stop()
