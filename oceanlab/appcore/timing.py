"""Time left of slow work, as the pages say it ('about 3 min 5 s left')."""

from __future__ import annotations


def format_seconds(seconds: float) -> str:
    """'45 s', '3 min 5 s' or '1 h 02 min'."""
    seconds = max(0, int(round(seconds)))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"


def time_left(elapsed: float, done: float, total: float) -> float | None:
    """Seconds left when ``done`` of ``total`` units took ``elapsed`` seconds (None before
    the first unit is done)."""
    if done <= 0:
        return None
    return elapsed / done * max(total - done, 0)


def left_text(elapsed: float, done: float, total: float) -> str:
    """'about 3 min 5 s left', or 'estimating the time left' before the first unit."""
    left = time_left(elapsed, done, total)
    return "estimating the time left" if left is None else f"about {format_seconds(left)} left"
