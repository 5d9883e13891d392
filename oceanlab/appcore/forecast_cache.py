"""Whole-video forecasts that fill in chunk by chunk (on demand, or in the background in a
process of their own), and the files a complete one is kept in, so a page never waits for a
whole video."""

from __future__ import annotations

import atexit
import hashlib
import json
import os
import pickle
import socket
import subprocess
import sys
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np

from oceanlab import atomic
from oceanlab.constants import DEFAULT_LEADS, FIRST_INIT
from oceanlab.data.videos import Video
from oceanlab.forecast import Forecast, Forecaster, forecaster_errors, valid_inits
from oceanlab.paths import cache_dir
from oceanlab.registry import bundle_identity


class VideoForecast:
    """Forecasts of every init of a video (``first..n_frames - 1 - leads``, ``leads``
    leads) that fill in chunk by chunk: on demand (``ensure``, as a mission reaches them) or
    in the background (``BackgroundFiller``), so one forecaster call of a few inits is all a
    page waits for. ``forecast`` is the Forecast (its arrays are filled in place; inits not
    computed yet are NaN). Member samples are kept only with ``keep_samples`` (large; the
    first chunk is then computed at once, to size them). With ``cache_file``, a complete
    forecast is saved there (mean and std, .npz) and loaded from there next time.
    Thread-safe: one chunk is computed at a time.
    """

    def __init__(self, forecaster: Forecaster, video: Video, leads: int = DEFAULT_LEADS,
                 keep_samples: bool = False, chunk: int = 4, cache_file: Path | None = None,
                 first: int = FIRST_INIT):
        self.forecaster, self.video, self.leads, self.chunk = forecaster, video, leads, chunk
        self.inits = valid_inits(video.n_frames, leads, first)
        self.keep_samples, self.cache_file = keep_samples, cache_file
        self.computed = np.zeros(-(-self.inits.size // chunk), dtype=bool)
        self._lock = threading.Lock()
        self._timed = [0.0, 0]  # seconds spent forecasting, inits forecast in them
        shape = (self.inits.size, leads, *video.mask.shape)
        mean, std = np.full(shape, np.nan, np.float32), np.full(shape, np.nan, np.float32)
        samples, first_chunk = None, None
        if cache_file is not None and cache_file.is_file() and not keep_samples:
            with np.load(cache_file) as stored:
                mean[:], std[:] = stored["mean"], stored["std"]
            self.computed[:] = True
        elif keep_samples:
            first_chunk = self._predict(0)
            if first_chunk.samples is not None:
                members = first_chunk.samples.shape[1]
                samples = np.full((shape[0], members, *shape[1:]), np.nan, np.float32)
        self.forecast = Forecast(mean, std, self.inits, forecaster.name, samples=samples,
                                 times=video.times, lat=video.lat, lon=video.lon,
                                 errors=forecaster_errors(forecaster))
        if first_chunk is not None:
            self._store(0, first_chunk)

    @property
    def n_computed(self) -> int:
        """Inits computed so far."""
        return int(sum(min(self.chunk, self.inits.size - k * self.chunk)
                       for k in np.flatnonzero(self.computed)))

    @property
    def complete(self) -> bool:
        return bool(self.computed.all())

    def seconds_left(self) -> float | None:
        """Time the inits not computed yet will take at this forecaster's pace so far (None
        before the first chunk was timed here, e.g. when loaded from the cache file)."""
        seconds, inits = self._timed
        return None if inits == 0 else seconds / inits * (self.inits.size - self.n_computed)

    def _chunk_of(self, init: int) -> int:
        k = (int(init) - int(self.inits[0])) // self.chunk
        if not 0 <= k < self.computed.size:
            raise ValueError(f"init {init} is outside {self.inits[0]}..{self.inits[-1]}")
        return k

    def at(self, init: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(mean, std), each (lead, y, x), of ``init`` if computed already, else None."""
        if not self.computed[self._chunk_of(init)]:
            return None
        i = int(init) - int(self.inits[0])
        return self.forecast.mean[i], self.forecast.std[i]

    def ensure(self, init: int) -> bool:
        """Compute the chunk holding ``init`` if it is not yet; True when it computed."""
        return self.ensure_chunk(self._chunk_of(init))

    def ensure_chunk(self, k: int) -> bool:
        with self._lock:
            if self.computed[k]:
                return False
            self._store(k, self._predict(k))
            return True

    def fill_chunk(self, k: int, predict: Callable[..., tuple[Forecast, float]]) -> bool:
        """Compute chunk ``k`` with ``predict(forecaster, video, inits, leads) -> (Forecast,
        seconds)`` (another process's forecaster) and store it unless it was computed here
        meanwhile; True when it stored. The lock is not held while ``predict`` runs, so the
        page's own ``ensure`` of another chunk never waits for it."""
        if self.computed[k]:
            return False
        fc, seconds = predict(self.forecaster, self.video, self._part(k), self.leads)
        with self._lock:
            if self.computed[k]:
                return False
            self._timed[0] += seconds
            self._timed[1] += fc.inits.size
            self._store(k, fc)
            return True

    def next_chunk(self) -> int | None:
        """The first chunk not computed yet (None when complete)."""
        left = np.flatnonzero(~self.computed)
        return int(left[0]) if left.size else None

    def ensure_all(self, progress=None) -> Forecast:
        """Compute every chunk left (progress: ``callable(done, total, message)``)."""
        while (k := self.next_chunk()) is not None:
            self.ensure_chunk(k)
            if progress:
                progress(self.n_computed, self.inits.size,
                         f"{self.forecaster.name}: {self.n_computed}/{self.inits.size} inits")
        return self.forecast

    def _part(self, k: int) -> np.ndarray:
        return self.inits[k * self.chunk:(k + 1) * self.chunk]

    def _predict(self, k: int) -> Forecast:
        part = self._part(k)
        began = time.perf_counter()
        fc = self.forecaster.forecast(self.video, part, self.leads)
        self._timed[0] += time.perf_counter() - began
        self._timed[1] += part.size
        return fc

    def _store(self, k: int, fc: Forecast) -> None:
        part = slice(k * self.chunk, (k + 1) * self.chunk)
        self.forecast.mean[part], self.forecast.std[part] = fc.mean, fc.std
        if self.forecast.samples is not None:
            self.forecast.samples[part] = fc.samples
        last = int((~self.computed).sum()) == 1 and not self.computed[k]
        if last and self.cache_file is not None and not self.cache_file.is_file():
            with atomic.atomic_path(self.cache_file) as tmp:
                np.savez(tmp, mean=self.forecast.mean, std=self.forecast.std)
        self.computed[k] = True  # after the cache file: complete means cached


WORKER_THREADS = 1  # torch threads of the forecasting process: the other core stays the page's
WORKER_KEEP = 8  # forecasters and videos the forecasting process keeps between chunks


class ForecastWorker:
    """A process of its own that forecasts for the background filler, so that work
    never holds the server's interpreter. ``predict`` sends a forecaster and a video the first
    time (by identity: they are held here while the process keeps them, ``WORKER_KEEP`` of
    each at most), then only the inits, and waits for ``(Forecast, seconds)``. A process that
    died is started again at the next call; ``stop`` ends it."""

    def __init__(self, threads: int = WORKER_THREADS):
        self.threads = threads
        self._process = None
        self._conn = None
        self._held: OrderedDict[int, object] = OrderedDict()  # id -> object the process has
        self._lock = threading.Lock()

    def predict(self, forecaster: Forecaster, video: Video, inits: np.ndarray,
                leads: int) -> tuple[Forecast, float]:
        with self._lock:
            if self._process is None or self._process.poll() is not None:
                self._start()
            message = {"forecaster": id(forecaster), "video": id(video), "inits": inits,
                       "leads": leads, "objects": {}, "drop": []}
            for thing in (forecaster, video):
                if id(thing) in self._held:
                    self._held.move_to_end(id(thing))
                else:
                    self._held[id(thing)] = message["objects"][id(thing)] = thing
            while len(self._held) > 2 * WORKER_KEEP:
                message["drop"].append(self._held.popitem(last=False)[0])
            try:
                self._conn.send_bytes(pickle.dumps(message))  # plain pickle: tensors
                reply = pickle.loads(self._conn.recv_bytes())  # inline, not shared memory
            except (EOFError, OSError) as err:
                self._end()
                raise RuntimeError(f"the forecasting process stopped: {err}") from err
        if "error" in reply:
            raise RuntimeError(reply["error"])
        return reply["forecast"], reply["seconds"]

    def _start(self) -> None:
        """A fresh ``python`` running ``forecast_worker`` on one end of a socket pair. Not
        multiprocessing's spawn: it would import the parent's ``__main__``, which in a
        Streamlit server is the page script."""
        self._end()
        ours, theirs = socket.socketpair()
        path = os.pathsep.join(p for p in sys.path if p and Path(p).is_dir())
        env = {**os.environ, "PYTHONPATH": path}  # the same modules as here, tests' included
        command = [sys.executable, "-c", "import sys; from oceanlab.appcore.forecast_cache "
                   "import forecast_worker; forecast_worker(int(sys.argv[1]), int(sys.argv[2]))",
                   str(theirs.fileno()), str(self.threads)]
        self._process = subprocess.Popen(command, pass_fds=[theirs.fileno()], env=env,
                                         stdin=subprocess.DEVNULL)
        theirs.close()
        self._conn = Connection(ours.detach())

    def _end(self) -> None:
        if self._conn is not None:
            self._conn.close()
        if self._process is not None:
            try:
                self._process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        self._process, self._conn = None, None
        self._held.clear()

    def stop(self) -> None:
        """End the process after the chunk it is computing."""
        with self._lock:
            if self._conn is not None:
                try:
                    self._conn.send_bytes(pickle.dumps(None))
                except OSError:
                    pass
            self._end()


def forecast_worker(fd: int, threads: int) -> None:  # pragma: no cover (its own process)
    """The forecasting process, on socket ``fd``: forecast each request, send back
    ``{"forecast", "seconds"}`` or ``{"error"}``, until the socket closes or a None arrives."""
    import torch

    torch.set_num_threads(threads)
    conn = Connection(fd)
    objects: dict[int, object] = {}
    while True:
        try:
            message = pickle.loads(conn.recv_bytes())
        except EOFError:
            return
        if message is None:
            return
        for key in message["drop"]:
            objects.pop(key, None)
        objects.update(message["objects"])
        try:
            began = time.perf_counter()
            fc = objects[message["forecaster"]].forecast(objects[message["video"]],
                                                         message["inits"], message["leads"])
            reply = {"forecast": fc, "seconds": time.perf_counter() - began}
        except Exception as err:  # the page shows it; the process goes on
            reply = {"error": f"{type(err).__name__}: {err}"}
        conn.send_bytes(pickle.dumps(reply))


class BackgroundFiller:
    """One daemon thread that completes VideoForecasts a chunk at a time, the most recently
    requested first (so the video a user looks at now comes next), each chunk computed by a
    ``ForecastWorker`` process (the thread only waits for it and stores the arrays, so the
    page keeps the interpreter). ``hold`` makes it wait after its current chunk (a live
    mission needs the CPU more);
    ``request`` or ``release`` let it go on; ``defer`` makes it wait a few seconds after its
    current chunk (a page the user is working on renders first). At interpreter exit it stops
    after its current chunk (a thread killed inside torch would abort the process)."""

    def __init__(self):
        self._queue: list[VideoForecast] = []
        self._wake = threading.Condition()
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._held = False
        self._resume_at = 0.0  # time.monotonic() before which no chunk starts (``defer``)
        self.errors: list[str] = []
        self.worker = ForecastWorker()
        atexit.register(self.stop)

    def request(self, forecast: VideoForecast) -> None:
        """Put ``forecast`` first in line (nothing when it is complete)."""
        if forecast.complete:
            return
        with self._wake:
            if self._stopping:
                return
            self._held = False
            if forecast in self._queue:
                self._queue.remove(forecast)
            self._queue.insert(0, forecast)
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._run, name="oceanlab-filler",
                                                daemon=True)
                self._thread.start()
            self._wake.notify()

    def request_all(self, forecasts: list[VideoForecast]) -> None:
        """Put ``forecasts`` first in line, in this order (the first is computed first)."""
        for forecast in reversed(forecasts):
            self.request(forecast)

    def pending(self) -> int:
        with self._wake:
            return len(self._queue)

    def hold(self) -> None:
        """Wait after the current chunk until ``release`` or ``request``."""
        with self._wake:
            self._held = True

    def defer(self, seconds: float) -> None:
        """Start no chunk in the next ``seconds`` (the one running finishes)."""
        with self._wake:
            self._resume_at = max(self._resume_at, time.monotonic() + seconds)

    def release(self) -> None:
        with self._wake:
            self._held = False
            self._wake.notify()

    def stop(self) -> None:
        """Finish the current chunk, then end the thread and the forecasting process."""
        with self._wake:
            self._stopping = True
            self._wake.notify()
        if self._thread is not None:
            self._thread.join()
        self.worker.stop()

    def _run(self) -> None:
        while True:
            with self._wake:
                while (not self._queue or self._held) and not self._stopping:
                    self._wake.wait()
                if self._stopping:
                    return
                wait = self._resume_at - time.monotonic()
                if wait > 0:  # deferred: look again when the wait is over
                    self._wake.wait(wait)
                    continue
                forecast = self._queue[0]
            k = forecast.next_chunk()
            if k is not None:
                try:
                    forecast.fill_chunk(k, self.worker.predict)
                except Exception as err:  # a failing model must not kill the thread
                    self.errors.append(f"{forecast.forecaster.name}: {err}")
                    k = None
            if k is None or forecast.complete:
                with self._wake:
                    if forecast in self._queue:
                        self._queue.remove(forecast)


def cache_folder() -> Path:
    """The folder of the complete whole-video forecasts, in the cache folder."""
    return cache_dir() / "app-forecasts"


def forecast_cache_file(manifest: dict, model: str, video: Video, leads: int,
                        first: int = FIRST_INIT) -> Path:
    """Where the complete VideoForecast of (bundle, model, video, leads, first init) is kept."""
    key = {"bundle": bundle_identity(manifest), "model": model, "region": video.region,
           "start": int(video.start), "n_frames": video.n_frames, "first": first,
           "leads": leads,
           "frames": hashlib.sha1(np.ascontiguousarray(video.frames).tobytes()).hexdigest()}
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
    return cache_folder() / f"{model}-{digest}.npz"
