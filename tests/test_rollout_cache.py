"""LastRollout, the rollout cache the ensemble's forecasters share, under two threads at once
(the app's background forecasting and a page)."""

import pickle
import sys
import threading
import time

import numpy as np

from oceanlab.data.videos import Video
from oceanlab.models.ensemble import LastRollout

LEADS = 2


def constant_video(value: float, n_frames: int = 6) -> Video:
    frames = np.full((n_frames, 3, 3), value, np.float32)
    times = (np.datetime64("2015-01-01T03") + np.arange(n_frames) * np.timedelta64(6, "h"))
    return Video(frames, times.astype("datetime64[ns]"), np.ones((3, 3), bool),
                 np.zeros((3, 3)), np.zeros((3, 3)), f"v{value}")


class ValueForecaster:
    """A stand-in whose rollout is the video's value everywhere, so a result shows which
    video it was computed for."""

    def rollout_normalised(self, video, inits, leads):
        value = float(video.frames[0, 0, 0])
        mean = np.full((inits.size, leads, 3, 3), value, np.float32)
        return mean, mean[:, None].repeat(2, axis=1), np.zeros_like(mean)


def test_two_threads_never_get_each_others_rollout():
    cache, forecaster = LastRollout(), ValueForecaster()
    videos = {1.0: constant_video(1.0), 2.0: constant_video(2.0)}
    inits = np.array([1, 2])
    wrong, start = [], threading.Barrier(2)

    def drive(value: float) -> None:
        start.wait()
        for _ in range(4000):
            mean, members, resid = cache.get(forecaster, videos[value], inits, LEADS)
            if not (np.all(mean == value) and np.all(members == value)):
                wrong.append(value)

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as the interpreter allows
    try:
        threads = [threading.Thread(target=drive, args=(v,)) for v in videos]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    finally:
        sys.setswitchinterval(interval)
    assert not wrong, f"{len(wrong)} of 8000 calls got the other video's rollout"


class CountingForecaster(ValueForecaster):
    """Counts its rollouts; each takes a while (and lets other threads run meanwhile, as
    torch does)."""

    def __init__(self):
        self.calls = 0

    def rollout_normalised(self, video, inits, leads):
        self.calls += 1
        time.sleep(0.2)
        return super().rollout_normalised(video, inits, leads)


def test_a_rollout_asked_for_twice_at_once_is_computed_once():
    cache, forecaster = LastRollout(), CountingForecaster()
    video, inits = constant_video(3.0), np.array([1, 2])
    results = []
    threads = [threading.Thread(target=lambda: results.append(
        cache.get(forecaster, video, inits, LEADS))) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert forecaster.calls == 1
    assert all(np.all(mean == 3.0) for mean, _, _ in results)


def test_a_copy_in_another_process_starts_empty():
    cache, forecaster = LastRollout(), CountingForecaster()
    video, inits = constant_video(3.0), np.array([1])
    cache.get(forecaster, video, inits, LEADS)
    copy = pickle.loads(pickle.dumps(cache))
    copy.get(forecaster, video, inits, LEADS)
    assert forecaster.calls == 2


def test_a_cleared_cache_computes_the_rollout_again():
    cache, forecaster = LastRollout(), CountingForecaster()
    video, inits = constant_video(3.0), np.array([1])
    cache.get(forecaster, video, inits, LEADS)
    cache.get(forecaster, video, inits, LEADS)
    assert forecaster.calls == 1
    cache.clear()
    mean, _, _ = cache.get(forecaster, video, inits, LEADS)
    assert forecaster.calls == 2 and np.all(mean == 3.0)
