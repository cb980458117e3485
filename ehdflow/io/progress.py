"""Progress of the items of one step (voltages of a pump curve, cases of a breakdown study, ring simulations).

A progress callback has the signature ``progress(done, total, text)``: called
after each finished item, ``done`` of ``total``, ``text`` naming the item.
``StepProgress(label)`` is such a callback that writes to stderr:

- on a terminal, one line redrawn in place
  (``label: 3/11 7 kV | 00:12 elapsed, ETA 00:20 (median 00:04 a state, 15 measured)``);
- elsewhere (a pipe, a log file, CI) plain lines, at most one every
  ``plain_interval`` seconds (``PLAIN_INTERVAL_S``, a minute), always the
  first and the last item.

The ETA is measured, never assumed: the median wall time of the items
computed so far (``measured``: an item loaded from a cache took no time and
does not count), per state where an item has several (``states_per_item``:
the states of a pump-curve voltage), times the states left. Before any item
was computed it is ``ETA unknown``.

``Heartbeat`` prints a line at least every ``HEARTBEAT_S`` seconds while one
item runs and nothing else was printed (what is running and for how long), so
a long solve is never silent. ``CurveMonitor`` puts the two together for a
pump curve and rewrites the solver's time-average lines into the files' units
(``time_average_line``): the current mean ± its interval per pair (Pa, or
mL/min for the free state's flow), the windows done and an estimate of the
time to the stated precision (``n/a`` while the run is too short to say).

``--quiet`` on any command means no progress and no informational lines
(warnings and errors are still printed); it passes ``progress=None``.
"""

from __future__ import annotations

import math
import re
import statistics
import sys
import threading
import time

#: on a non-terminal stream, at most one progress line this often [s] (the first and the last item always)
PLAIN_INTERVAL_S = 60.0
#: a running item prints a line at least this often [s] when nothing else was printed
HEARTBEAT_S = 60.0


def clock(seconds: float | None) -> str:
    """``mm:ss`` (or ``h:mm:ss``); ``--:--`` when unknown."""
    if seconds is None or not math.isfinite(seconds):
        return "--:--"
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


def duration(seconds: float) -> str:
    """A measured duration: ``0.42 s``, ``12 s`` below a minute, else ``clock``'s ``mm:ss``."""
    if not math.isfinite(seconds):
        return "--:--"
    if seconds < 10:
        return f"{seconds:.2g} s"
    return f"{seconds:.0f} s" if seconds < 60 else clock(seconds)


def eta_text(seconds: float | None) -> str:
    """``ETA mm:ss``, or ``ETA unknown`` when nothing was measured yet (never a made-up number)."""
    return "ETA unknown" if seconds is None or not math.isfinite(seconds) else f"ETA {clock(seconds)}"


def _write(stream, text: str) -> None:
    try:
        stream.write(text)
        stream.flush()
    except (OSError, ValueError):
        pass


class StepProgress:
    """A ``progress(done, total, text)`` callback that prints ``label: done/total text | elapsed, ETA``.

    ``states_per_item``: the states one item holds (a pump-curve voltage's characteristic points), so the ETA
    is the median cost of a state times the states left; ``clock``: the time source [s] (tests pass a fake)."""

    def __init__(self, label: str, stream=None, plain_interval: float = PLAIN_INTERVAL_S, tty: bool | None = None,
                 clock=time.monotonic, states_per_item: int = 1):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) if tty is None else tty
        self.plain_interval = plain_interval
        self.clock = clock
        self.states_per_item = max(1, int(states_per_item))
        self.t0 = clock()
        self._t_item = self.t0        # when the item now running started
        self._last = -math.inf
        self._width = 0
        self.lines: list[str] = []
        self.state_seconds: list[float] = []   # per state of every computed item
        self.on_line = None          # called with every printed line (the heartbeat resets its silence)

    def eta(self, done: int, total: int) -> float | None:
        """Seconds left: median seconds a state × the states left; None before any item was computed."""
        if done >= total:
            return 0.0
        if not self.state_seconds:
            return None
        return statistics.median(self.state_seconds) * (total - done) * self.states_per_item

    def line(self, done: int, total: int, text: str = "") -> str:
        """The progress text (no newline)."""
        elapsed = self.clock() - self.t0
        item = f" {text}" if text else ""
        eta = eta_text(self.eta(done, total))
        if self.state_seconds and done < total:
            per = "a state" if self.states_per_item > 1 else "an item"
            median = duration(statistics.median(self.state_seconds))
            eta += f" (median {median} {per}, {len(self.state_seconds)} measured)"
        return f"{self.label}: {done}/{total}{item} | {clock(elapsed)} elapsed, {eta}"

    def __call__(self, done: int, total: int, text: str = "", measured: bool = True) -> None:
        now = self.clock()
        if measured:
            self.state_seconds += [(now - self._t_item) / self.states_per_item] * self.states_per_item
        self._t_item = now
        last = done >= total
        if not self.tty and not last and done > 1 and now - self._last < self.plain_interval:
            return
        self._last = now
        text = self.line(done, total, text)
        self.lines.append(text)
        if self.tty:
            _write(self.stream, "\r" + text + " " * max(0, self._width - len(text)) + ("\n" if last else ""))
            self._width = 0 if last else len(text)
        else:
            _write(self.stream, text + "\n")
        if self.on_line:
            self.on_line(text)


def report_item(progress, done: int, total: int, text: str, measured: bool = True) -> None:
    """Call a progress callback for one finished item; a ``StepProgress`` (or anything with ``measured``) also
    learns whether the item was computed (``measured``) or loaded from a cache (no cost to measure)."""
    if progress is None:
        return
    if isinstance(progress, (StepProgress, CurveMonitor)):
        progress(done, total, text, measured=measured)
    else:
        progress(done, total, text)


def step_progress(label: str, enabled: bool = True, stream=None):
    """``StepProgress(label)`` when ``enabled``, else None (the callers' "no progress")."""
    return StepProgress(label, stream) if enabled else None


class Heartbeat:
    """A line at least every ``interval`` seconds while an item runs and nothing else was printed:
    ``label: still running <what> | mm:ss in it, mm:ss elapsed``.

    ``running(what)`` names the item that starts; ``printed()`` says a line was just printed (the silence
    restarts); ``tick()`` prints if the silence lasted ``interval`` (``start`` runs it on a daemon thread, every
    ``poll`` seconds, until ``stop``); ``clock``: the time source [s]."""

    def __init__(self, label: str, stream=None, interval: float = HEARTBEAT_S, clock=time.monotonic,
                 poll: float | None = None):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.interval = float(interval)
        self.clock = clock
        self.poll = min(5.0, self.interval / 4.0) if poll is None else poll
        self.t0 = self._since = self._quiet = clock()
        self.what = ""
        self.lines: list[str] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None

    def running(self, what: str) -> None:
        with self._lock:
            self.what = what
            self._since = self._quiet = self.clock()

    def naming(self, part: str) -> None:
        """Name the part of the running item now running (``3 kV: blocked state``), its timer kept."""
        with self._lock:
            if self.what:
                self.what = f"{self.what.split(': ')[0]}: {part}"

    def printed(self, _text: str = "") -> None:
        with self._lock:
            self._quiet = self.clock()

    def tick(self) -> str | None:
        """Print the heartbeat line if nothing was printed for ``interval`` seconds; the line, or None."""
        with self._lock:
            now = self.clock()
            if not self.what or now - self._quiet < self.interval:
                return None
            self._quiet = now
            text = (f"{self.label}: still running {self.what} | {clock(now - self._since)} in it, "
                    f"{clock(now - self.t0)} elapsed")
            self.lines.append(text)
        _write(self.stream, text + "\n")
        return text

    def start(self) -> "Heartbeat":
        def beat():
            while not self._stop.wait(self.poll):
                self.tick()

        self._thread = threading.Thread(target=beat, name="ehdflow-heartbeat", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
        return False


#: a time-average line of the coupled solve (``ehdflow.coupled.pair`` around ``numerics.solvers.bdf``)
_AVERAGE_LINE = re.compile(
    r"^\s*(?P<branch>\S+) (?P<kV>[-+.\deE]+) kV, time average of (?P<unit>Q \[m²/s\]|Δp per pair \[Pa\]): "
    r"t = (?P<t>\S+) s: mean (?P<mean>\S+) ± (?P<hw>\S+) \((?P<conf>[\d.]+) %, (?P<status>\w+), "
    r"burn-in (?P<burn>\d+) windows, (?P<steps>\d+) steps\)\s*$")
#: the leading words of a solver line naming its state: ``blocked 3 kV`` (eigenvalues, time average)
_STATE_LINE = re.compile(r"^\s*(?P<branch>[A-Za-z_][\w.]*) (?P<kV>[-+.\deE]+) kV[:,]")


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _quantity(x: float, digits: int) -> str:
    return f"{x:.{digits}g}" if math.isfinite(x) else "n/a"


class AverageTracker:
    """Turns the solver's time-average lines of one curve into the files' units with an estimate.

    ``flow_factor``: what turns the printed 2D flow rate [m²/s] into the flow per pair in mL/min (the depth
    [m] / 1 mL/min in m³/s); ``rel_target``: the stated relative half-width (``[pump] average_rel_interval``);
    ``burn_in``: the windows the average always discards before it prints its first line, ``limit``: the
    windows after which it stops (the time average's ``burn_in`` and ``t_max``); ``clock`` [s]."""

    def __init__(self, flow_factor: float, rel_target: float, burn_in: int = 2, limit: int = 42,
                 clock=time.monotonic):
        self.flow_factor, self.rel_target, self.clock = flow_factor, rel_target, clock
        self.burn_in, self.limit = int(burn_in), int(limit)
        self.seen: dict = {}   # (branch, kV) -> [wall clock of each line]

    def line(self, text: str) -> str | None:
        """The rewritten line of a time-average ``text`` (None when it is not one)."""
        m = _AVERAGE_LINE.match(text)
        if not m:
            return None
        key = (m["branch"], m["kV"])
        stamps = self.seen.setdefault(key, [])
        stamps.append(self.clock())
        windows = self.burn_in + len(stamps)              # a line after every window past the fixed burn-in
        averaged = max(windows - int(m["burn"]), 0)
        mean, hw = _number(m["mean"]), _number(m["hw"])
        if m["unit"].startswith("Q"):
            f, what, unit = self.flow_factor, "Q per pair", "mL/min"
        else:
            f, what, unit = 1.0, "Δp per pair", "Pa"
        mean, hw = mean * f, hw * f
        interval = f"± {_quantity(hw, 2)} {unit}" if math.isfinite(hw) else "± n/a"
        head = (f"{m['branch']} {m['kV']} kV time average: {what} {_quantity(mean, 5)} {interval} "
                f"({m['conf']} %, {m['status']}; {windows} windows done, {averaged} averaged, t = {m['t']} s)")
        return f"{head}; {self.estimate(mean, hw, averaged, windows, stamps)}"

    def estimate(self, mean, hw, averaged, windows, stamps) -> str:
        """``to ±5 %: ~N windows more, ~mm:ss`` from the half-width's 1/√n fall and the measured seconds a window
        (``n/a`` while the interval or the cost is not known)."""
        goal = f"to ±{100 * self.rel_target:g} %"
        target = self.rel_target * abs(mean)
        if not (math.isfinite(hw) and math.isfinite(mean) and averaged > 0 and target > 0):
            return f"{goal}: n/a (too short to estimate)"
        if hw <= target:
            return f"{goal}: reached (confirmed at the next window)"
        more = math.ceil(averaged * (hw / target) ** 2 - averaged)
        per = statistics.median(b - a for a, b in zip(stamps, stamps[1:])) if len(stamps) > 1 else None
        cost = f", ~{clock(more * per)}" if per is not None else ", time n/a (one window measured)"
        beyond = windows + more > self.limit
        tail = f" (beyond the {self.limit}-window limit: it will stop imprecise)" if beyond else ""
        return f"{goal}: ~{more} windows more{cost}{tail}"


class CurveMonitor:
    """The progress of one pump curve: a ``StepProgress`` over its voltages (ETA per state), a ``Heartbeat``
    while a voltage runs and the solver's lines (``detail``) with the time averages in the files' units.

    ``items``: the text of each item in order (e.g. ``3 kV``), so the heartbeat names the one running;
    ``average``: an ``AverageTracker`` (None: the solver's lines as they are); ``states_per_item``: the states
    of a voltage. Use it as a context manager (the heartbeat thread runs inside)."""

    def __init__(self, label: str, items=(), average: AverageTracker | None = None, states_per_item: int = 1,
                 stream=None, clock=time.monotonic, heartbeat_s: float = HEARTBEAT_S,
                 plain_interval: float = PLAIN_INTERVAL_S, tty: bool = False):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.items = list(items)
        self.step = StepProgress(label, self.stream, plain_interval, tty, clock, states_per_item)
        self.heartbeat = Heartbeat(label, self.stream, heartbeat_s, clock)
        self.step.on_line = self.heartbeat.printed
        self.average = average
        self._running(0)

    def _running(self, done: int) -> None:
        # after the last item (the files are written) nothing is "still running"
        self.heartbeat.running(self.items[done] if done < len(self.items) else "")

    def __call__(self, done: int, total: int, text: str = "", measured: bool = True) -> None:
        self.step(done, total, text, measured=measured)
        self._running(done)

    def detail(self, text: str) -> None:
        """A solver line within a voltage: printed (a time-average line rewritten), and the running state named."""
        m = _STATE_LINE.match(text)
        if m:
            self.heartbeat.naming(f"{m['branch']} state")
        line = (self.average.line(text) if self.average else None) or text.strip()
        line = f"{self.label}: {line}"
        _write(self.stream, line + "\n")
        self.heartbeat.printed(line)

    def start_line(self) -> str:
        """The line that opens a curve: ``label: 0/N voltages (S states each) | 00:00 elapsed, ETA unknown``."""
        states = f" ({self.step.states_per_item} states each)" if self.step.states_per_item > 1 else ""
        text = self.step.line(0, len(self.items), f"voltages{states}") if self.items else ""
        if text:
            _write(self.stream, text + "\n")
            self.heartbeat.printed(text)
        return text

    def __enter__(self):
        self.start_line()
        self.heartbeat.start()
        return self

    def __exit__(self, *exc):
        self.heartbeat.stop()
        return False
