"""A dependency-free one-line progress bar: done/total, running, failed, cached, elapsed, ETA.

On a TTY the line is redrawn in place with a carriage return (at most every
0.2 s); otherwise (CI logs, files) a plain line is printed at most every
``plain_interval`` seconds (a minute: ``ehdflow.io.progress.PLAIN_INTERVAL_S``)
and once at the end. The ETA is the median task wall time × remaining tasks /
workers, ``ETA unknown`` before any task finished.
"""

from __future__ import annotations

import math
import statistics
import sys
import time

from ehdflow.io.progress import PLAIN_INTERVAL_S, eta_text
from ehdflow.io.progress import clock as _clock


class Progress:
    """Progress of a sweep of ``total`` tasks, ``cached`` of them loaded from the cache."""

    def __init__(self, total: int, cached: int = 0, workers: int = 1, stream=None, enabled: bool = True,
                 plain_interval: float = PLAIN_INTERVAL_S, width: int = 24):
        self.total, self.cached, self.workers = total, cached, max(1, int(workers))
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.plain_interval, self.width = plain_interval, width
        self.done = cached
        self.failed = 0
        self.running = 0
        self.times: list[float] = []
        self.t0 = time.monotonic()
        self._last = -math.inf
        self._last_len = 0
        self._last_text = ""

    def task_finished(self, wall_time: float | None, failed: bool = False) -> None:
        """Count one computed task (ok or failed) and its wall time."""
        self.done += 1
        self.running = max(0, self.running - 1)
        self.failed += bool(failed)
        if wall_time is not None and wall_time >= 0:
            self.times.append(float(wall_time))

    def eta(self) -> float | None:
        """Seconds left: median task time × remaining / workers (None before any task finished)."""
        remaining = self.total - self.done
        if remaining <= 0:
            return 0.0
        if not self.times:
            return None
        return statistics.median(self.times) * remaining / self.workers

    def line(self) -> str:
        """The progress line (no newline)."""
        frac = self.done / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        bar = "#" * filled + "." * (self.width - filled)
        elapsed = time.monotonic() - self.t0
        return (f"[{bar}] {self.done}/{self.total} done, {self.running} running, {self.failed} failed, "
                f"{self.cached} cached | {_clock(elapsed)} elapsed, {eta_text(self.eta())}")

    def update(self, running: int | None = None, force: bool = False) -> None:
        """Redraw (TTY, throttled) or print a plain line (every ``plain_interval`` s)."""
        if running is not None:
            self.running = running
        if not self.enabled:
            return
        now = time.monotonic()
        interval = 0.2 if self.tty else self.plain_interval
        if not force and now - self._last < interval:
            return
        self._last = now
        text = self.line()
        self._last_text = text
        try:
            if self.tty:
                pad = " " * max(0, self._last_len - len(text))
                self.stream.write("\r" + text + pad)
                self._last_len = len(text)
            else:
                self.stream.write(text + "\n")
            self.stream.flush()
        except (OSError, ValueError):
            self.enabled = False

    def close(self) -> None:
        """Final line (and newline on a TTY)."""
        self.running = 0
        if not self.enabled:
            return
        if self.tty or self.line() != self._last_text:
            self._last = -math.inf
            self.update(force=True)
        if self.tty:
            try:
                self.stream.write("\n")
                self.stream.flush()
            except (OSError, ValueError):
                pass
