"""A progress bar for `run_units`."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """A ``progress(done, total, key)`` callback drawing a tqdm bar on stderr. Its clock starts
    when it is made (before the run), so the rate and time left count the wait for the first
    result."""

    def __init__(self, description: str = "units"):
        self.description = description
        self.bar = None
        self.started = time.time()  # tqdm's clock

    def __call__(self, done: int, total: int, key: str) -> None:
        from tqdm import tqdm

        if self.bar is None:
            self.bar = tqdm(total=total, desc=self.description, unit="unit", file=sys.stderr)
            self.bar.start_t = self.started
        self.bar.n = done
        self.bar.set_postfix_str(key, refresh=True)
        if done >= total:
            self.close()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
