"""Square-wave voltage drive: switching times and the drive circuit's limit."""

from __future__ import annotations

import math
import warnings

from ehdflow.config.units import KV
from ehdflow.errors import CaseError


class DriveLimitWarning(RuntimeWarning):
    """The requested drive lies beyond what the paper's circuit demonstrated."""


def check_drive_limits(drive) -> None:
    """Warn (or raise if ``drive.strict_limits``) beyond the circuit's 20 Hz limit.

    The paper's circuit (Fig. 8) reached at most 20 Hz, at 5.2 kV. We take
    that as a frequency limit at any voltage: faster switching is flagged.
    """
    if drive.voltage > drive.max_voltage:
        raise CaseError("drive.voltage_kV", drive.voltage / KV,
                        f"at most {drive.max_voltage / KV} kV (electrode breakdown)")
    if drive.frequency > drive.max_frequency:
        msg = (f"{drive.frequency:g} Hz exceeds the drive circuit's demonstrated "
               f"{drive.max_frequency:g} Hz at {drive.max_frequency_voltage / KV:g} kV")
        if drive.strict_limits:
            raise CaseError("drive.frequency_Hz", drive.frequency,
                            f"at most {drive.max_frequency:g} Hz", hint=msg)
        warnings.warn(msg, DriveLimitWarning, stacklevel=3)


#: drive periods one simulation may integrate: each period is two constant-voltage pieces integrated one after
#: the other (about 1 ms per period for the paper robot on one core), so this bounds a run to minutes
MAX_DRIVE_PERIODS = 100_000


def check_drive_periods(frequency: float, duration: float, duty: float, key: str = "drive.frequency_Hz",
                        circuit_limit: float | None = None) -> None:
    """Refuse a square-wave drive of ``frequency`` [Hz] over ``duration`` [s] with more than
    ``MAX_DRIVE_PERIODS`` periods (a constant drive, duty 0 or 1, has no period): a CaseError naming ``key``
    with the highest frequency allowed for that duration, before anything is integrated.
    ``circuit_limit`` [Hz], where known, is quoted: the frequency the drive circuit demonstrated."""
    if not 0.0 < duty < 1.0 or frequency * duration <= MAX_DRIVE_PERIODS:
        return
    known = f"; the drive circuit demonstrated {circuit_limit:g} Hz" if circuit_limit else ""
    raise CaseError(key, frequency, f"at most {MAX_DRIVE_PERIODS / duration:g} Hz for a {duration:g} s simulation "
                    f"(at most {MAX_DRIVE_PERIODS:,} drive periods, each integrated piece by piece)",
                    f"{frequency * duration:.3g} periods requested: shorten the duration or lower the frequency"
                    + known)


def segments(voltage: float, frequency: float, duty: float, t_end: float, t_start=0.0):
    """Constant-voltage pieces [(t0, t1, V)] of the square wave on [t_start, t_end].

    The wave is ``voltage`` for the first ``duty`` of each period 1/frequency
    and zero for the rest; duty 0 and 1 give a constant drive.
    """
    if duty <= 0.0 or voltage == 0.0:
        return [(t_start, t_end, 0.0)]
    if duty >= 1.0:
        return [(t_start, t_end, voltage)]
    period = 1.0 / frequency
    out = []
    k = math.floor(t_start / period)
    while True:
        t_on, t_off, t_next = k * period, (k + duty) * period, (k + 1) * period
        for a, b, v in ((t_on, t_off, voltage), (t_off, t_next, 0.0)):
            a, b = max(a, t_start), min(b, t_end)
            if b - a > 1e-12 * period:
                out.append((a, b, v))
        if t_next >= t_end:
            return out
        k += 1


def delayed_segments(voltage: float, frequency: float, duty: float, t_end: float, delay_on: float,
                     delay_off: float):
    """Pieces [(t0, t1, V)] of the voltage the pump acts on: the square wave with each switch-on delayed by
    ``delay_on`` [s] and each switch-off by ``delay_off`` [s] (its dead times); an on-piece that the delays
    empty is dropped."""
    pieces = segments(voltage, frequency, duty, t_end)
    edges = []   # (time, voltage after it)
    for t0, _, v in pieces:
        edges.append((t0 + (delay_on if v else delay_off) if t0 > 0 or v else t0, v))
    if pieces and pieces[0][2]:                 # the pump starts off and switches on after delay_on
        edges[0] = (min(delay_on, t_end), voltage)
        edges.insert(0, (0.0, 0.0))
    out, last = [], None
    for k, (a, v) in enumerate(edges):
        b = edges[k + 1][0] if k + 1 < len(edges) else t_end
        a, b = min(max(a, last if last is not None else 0.0), t_end), min(b, t_end)
        if b - a > 1e-12 * max(t_end, 1e-30):
            if out and out[-1][2] == v:
                out[-1] = (out[-1][0], b, v)
            else:
                out.append((a, b, v))
            last = b
    if not out or out[0][0] > 0.0:
        out.insert(0, (0.0, out[0][0] if out else t_end, 0.0))
    return out


def square_wave(t, voltage: float, frequency: float, duty: float):
    """Voltage [V] of the square wave at time(s) ``t`` [s] (NumPy-vectorised)."""
    import numpy as np

    t = np.asarray(t, dtype=float)
    phase = np.mod(t * frequency, 1.0)
    return np.where(phase < duty, voltage, 0.0) if 0 < duty < 1 else np.full_like(
        t, voltage if duty >= 1 else 0.0)
