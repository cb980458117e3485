"""The ring's pump from an ehdflow pump-curve file: per-pair pressure, its Δp–Q characteristic and response.

``load_pump_file`` reads what ``ehdflow pump-curve`` writes (``pump_curve.json``,
``pump_curve.csv`` beside it, or the folder holding them) into a
``RingPumpCurve``, a ``PumpCurve`` that also knows

* the calibration it was written with (``scaling``: pairs, arrangement, C_p,
  C_q, factor mode): the ring's pressure per pair is the pair cell's blocked
  pressure rise with the file's pressure factor, Δp₀(V) = dp0_pair · f_p, and
  its free flow Q₀(V) = Q0_pair · f_q (pairs in the ring are in series, so a
  series stack passes the per-pair free flow);
* the voltage range of its rows: a drive above the last row V_max is a
  ``CaseError`` naming the voltage and the range unless ``extrapolation`` is
  ``"constant"`` (held at the last row), ``"linear"`` (the last segment's
  slope) or ``"fit"`` (the least-squares a V² + b V through the origin on the
  rows, the paper's form, fitted to the pressure and to the free flow
  separately: ``pressure_fit``, ``flow_fit``); between 0 V (pump off: no pressure, no flow, known exactly) and the
  first row the curve is interpolated linearly to that point;
* the pump's Δp–Q characteristic per wetted pair. With a per-voltage table
  (``points[i]["characteristic"]`` in the JSON, samples with
  ``flow_rate_per_pair_mL_min`` and ``pressure_rise_per_pair_Pa``, or
  ``pump_characteristic.csv`` beside it with those columns and
  ``voltage_kV``; unfactored per-pair values, the file's factors applied
  here) the loss Δp₀ − Δp(Q) is interpolated linearly in Q (extended
  linearly beyond the table's ends) and in V; without one,
  the linear characteristic through (0, Δp₀) and (Q₀, 0), i.e. an internal
  resistance r(V) = Δp₀/Q₀ per wetted pair. With the pump off the
  resistance is that of the lowest voltage row (the passive channel; exact
  for a Stokes pump, whose characteristic has a V-independent slope);
* the pump's response: τ_on, τ_off and the delays of a first-order lag with
  dead time, per voltage, from ``pump_response.json`` (``ehdflow ring
  pump-response``), interpolated as τ·V (the ion transit time scales as 1/V)
  and held as τ·V beyond its voltages; or, only when no response file is
  given or found, the explicit fallback ``pump.response_time_ms``.

A plain ``voltage_kV,pressure_Pa,flow_rate_mL_min`` table (no JSON) has no
pair count or calibration of its own: then ``pump.curve_pairs`` must give the
pairs its pressure belongs to.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from ehdflow.config.ring import EXTRAPOLATIONS
from ehdflow.config.units import KV, ML_PER_MIN
from ehdflow.errors import CaseError
from ehdflow.pump.table import PumpCurve, load_pump_table, read_table

RANGE_SLACK = 1e-9
CHARACTERISTIC_CSV = "pump_characteristic.csv"
RESPONSE_JSON = "pump_response.json"


def calibration_factor(mode: str, c: float) -> float:
    """The factor a simulated value is multiplied by under the scaling's ``factor_mode`` and its C_p or C_q."""
    return {"divide": 1.0 / c, "multiply": c, "none": 1.0}[mode]


@dataclass(frozen=True)
class PumpResponse:
    """First-order lag with dead time per voltage: rows (V [V], τ_on [s], delay_on [s], τ_off [s], delay_off [s])."""

    rows: tuple
    source: str = ""

    def at(self, voltage: float) -> tuple:
        """(τ_on, delay_on, τ_off, delay_off) [s] at ``voltage`` [V]: τ·V interpolated linearly in V."""
        r = np.array(self.rows, dtype=float)
        v = abs(voltage) if voltage else r[0, 0]
        out = []
        for col in (1, 2, 3, 4):
            tv = np.interp(v, r[:, 0], r[:, col] * r[:, 0])
            out.append(float(tv / v))
        return tuple(out)


@dataclass(frozen=True)
class RingPumpCurve(PumpCurve):
    """A ``PumpCurve`` from an ehdflow pump-curve file (module docstring); pressures already per the file's
    pairs (``pairs``, may be any positive number), flows [m³/s] the per-pair free flow Q₀ of the series stack."""

    voltage_range: tuple = (0.0, math.inf)   # [V] rows of the file
    extrapolation: str = "none"
    scale: float = 1.0                       # factor on the pressure (pump.pressure_scale)
    characteristics: tuple = ()              # ((V, flows m³/s, pressures Pa per pair), ...), unfactored->factored
    response: PumpResponse | None = None
    scaling: dict | None = None              # the file's calibration (pairs, arrangement, Cp, Cq, factor_mode)
    flow_limited: bool = True                # False: ideal pressure source (pump.characteristic = 'ideal')
    current_per_pair_A: tuple = ()           # [A] per pair at voltage_V (0 at 0 V), () where the file has none
    bands: tuple = ()                        # ((name, relative 95 % half-widths per row of voltage_V), ...)

    def current_per_pair(self, voltage_V: float) -> float | None:
        """Current [A] of one pair at ``voltage_V`` [V] (linear in V between rows, held beyond), None without."""
        if not self.current_per_pair_A:
            return None
        return float(np.interp(abs(voltage_V), self.voltage_V, self.current_per_pair_A))

    # ---- range -----------------------------------------------------------
    def check_voltage(self, voltage_V: float) -> None:
        """CaseError when |voltage_V| is above the file's last row and extrapolation is 'none'.

        Below the first row the curve is interpolated to the pump-off point (0 V: no pressure, no flow), a
        known point rather than an extrapolation."""
        v = abs(voltage_V)
        lo, hi = self.voltage_range
        if v == 0.0 or self.extrapolation != "none":
            return
        if v > hi * (1 + RANGE_SLACK):
            raise CaseError("drive voltage", f"{v / KV:g} kV",
                            f"within the pump curve's range 0-{hi / KV:g} kV (rows {lo / KV:g}-{hi / KV:g} kV, "
                            f"0 kV: pump off) ({self.source})",
                            hint="extend the pump curve, or set pump.extrapolate = 'constant', 'linear' or 'fit' "
                                 "(--extrapolate) to use it beyond its rows")

    def _interp(self, voltage_V: float, values, fit=None) -> float:
        v = abs(voltage_V)
        if v == 0.0:
            return 0.0
        self.check_voltage(v)
        V, y = np.asarray(self.voltage_V), np.asarray(values, dtype=float)
        rows = V > 0
        Vr, yr = V[rows], y[rows]
        if self.extrapolation == "linear" and Vr.size >= 2 and v > Vr[-1]:
            return float(yr[-1] + (yr[-1] - yr[-2]) / (Vr[-1] - Vr[-2]) * (v - Vr[-1]))
        if self.extrapolation == "fit" and fit is not None and v > Vr[-1]:
            return float(fit(v / KV))
        return float(np.interp(v, V, y))

    def _fit(self, values):
        """Least-squares ``ehdflow.pump.fit.QuadraticFit`` y = a V² + b V (V in kV) through the rows (V > 0)."""
        from ehdflow.pump.fit import fit_quadratic

        V, y = np.asarray(self.voltage_V), np.asarray(values, dtype=float)
        rows = V > 0
        if np.count_nonzero(rows) < 2:
            raise CaseError("pump.extrapolate", "fit", f"a pump curve with at least two rows ({self.source})")
        return fit_quadratic(V[rows] / KV, y[rows])

    @cached_property
    def pressure_fit(self):
        """a V² + b V (V in kV) [Pa] of the rows' pressure, before ``scale`` (extrapolation 'fit')."""
        return self._fit(self.pressure_Pa)

    @cached_property
    def flow_fit(self):
        """a V² + b V (V in kV) [m³/s] of the rows' free flow (extrapolation 'fit'); None without a flow column."""
        return self._fit(self.flow_rate_m3_s) if self.flow_rate_m3_s else None

    # ---- PumpCurve interface -------------------------------------------------
    @property
    def voltage_max(self) -> float:
        return self.voltage_range[1]

    def pressure(self, voltage_V: float) -> float:
        """Blocked pressure [Pa] of the file's ``pairs`` at ``voltage_V`` [V], times ``scale``."""
        fit = self.pressure_fit if self.extrapolation == "fit" else None
        return self.scale * self._interp(voltage_V, self.pressure_Pa, fit)

    def pressure_within(self, voltage_V: float) -> float:
        lo, hi = self.voltage_range
        if not (lo <= abs(voltage_V) <= hi):
            return math.nan
        return self.pressure(voltage_V)

    def flow_rate(self, voltage_V: float) -> float:
        """Free flow Q₀ [m³/s] of the (series) pump at ``voltage_V`` [V]."""
        if not self.flow_rate_m3_s:
            raise CaseError("pump curve", self.source, "a table with a flow_rate_mL_min column")
        return self._interp(voltage_V, self.flow_rate_m3_s, self.flow_fit if self.extrapolation == "fit" else None)

    # ---- characteristic --------------------------------------------------------
    def pair_resistance(self, voltage_V: float) -> float:
        """Internal resistance r(V) = Δp₀/Q₀ [Pa s/m³] of one wetted pair (linear characteristic)."""
        if not self.flow_limited or not self.flow_rate_m3_s:
            return 0.0
        V = np.asarray(self.voltage_V)
        v = abs(voltage_V) if voltage_V else float(V[V > 0][0])
        q = self.flow_rate(v)
        if q <= 0.0:
            raise CaseError("pump curve", self.source, f"a free flow > 0 at {v / KV:g} kV (flow-limited pump)")
        return self.pressure_per_pair(v) / q

    def pair_loss(self, voltage_V: float):
        """The loss Δp₀ − Δp(Q) [Pa] of one wetted pair as a function of Q [m³/s] at ``voltage_V`` [V], from the
        per-voltage characteristic tables; None without tables (use ``pair_resistance``)."""
        if not self.flow_limited or not self.characteristics:
            return None
        vs = np.array([c[0] for c in self.characteristics])
        v = abs(voltage_V) if voltage_V else float(vs[0])
        self.check_voltage(v)
        k = int(np.clip(np.searchsorted(vs, v), 1, len(vs) - 1)) if len(vs) > 1 else 0
        if len(vs) == 1:
            parts = [(1.0, self.characteristics[0])]
        else:
            w = float(np.clip((v - vs[k - 1]) / (vs[k] - vs[k - 1]), 0.0, 1.0))
            parts = [(1.0 - w, self.characteristics[k - 1]), (w, self.characteristics[k])]
        s = self.scale
        tables = [(w, np.asarray(c[1], float), s * (np.asarray(c[2], float)[0] - np.asarray(c[2], float)))
                  for w, c in parts if w > 0.0]

        def loss(q: float) -> float:
            total = 0.0
            for w, qs, ls in tables:
                if q <= qs[0]:
                    val = ls[0] + (ls[1] - ls[0]) / (qs[1] - qs[0]) * (q - qs[0])
                elif q >= qs[-1]:
                    val = ls[-1] + (ls[-1] - ls[-2]) / (qs[-1] - qs[-2]) * (q - qs[-1])
                else:
                    val = float(np.interp(q, qs, ls))
                total += w * val
            return total

        return loss

    def response_at(self, voltage_V: float):
        """(τ_on, delay_on, τ_off, delay_off) [s] at ``voltage_V`` or None (use the fallback)."""
        return None if self.response is None else self.response.at(voltage_V)


# ---------------------------------------------------------------- reading


def _resolve(path: Path, key: str) -> tuple:
    """(json path or None, csv path or None) of a pump-curve file or folder."""
    if path.is_dir():
        j, c = path / "pump_curve.json", path / "pump_curve.csv"
        if not (j.is_file() or c.is_file()):
            raise CaseError(key, str(path), "a folder holding pump_curve.json or pump_curve.csv")
        return (j if j.is_file() else None), (c if c.is_file() else None)
    if not path.is_file():
        raise CaseError(key, str(path), "an existing pump-curve file (pump_curve.json, a CSV, or their folder)")
    if path.suffix.lower() == ".json":
        return path, None
    sib = path.with_name("pump_curve.json")   # only ehdflow's own pump_curve.csv has its JSON beside it
    return (sib if path.name == "pump_curve.csv" and sib.is_file() else None), path


def pump_inputs(path, response=None) -> tuple:
    """Every file ``load_pump_file(path, response=response)`` may read, present or not (a file that appears
    can change the curve as much as one that changes): the curve (``pump_curve.json`` and ``pump_curve.csv`` of a
    folder, the JSON beside an ehdflow ``pump_curve.csv``), ``pump_characteristic.csv`` beside it, and the
    response file (``response``, else ``pump_response.json`` beside the curve). Absolute paths, no duplicates."""
    path = Path(path).absolute()
    if path.is_dir():
        folder, files = path, [path / "pump_curve.json", path / "pump_curve.csv"]
    else:
        folder, files = path.parent, [path]
        if path.suffix.lower() != ".json" and path.name == "pump_curve.csv":
            files.append(path.with_name("pump_curve.json"))
    files.append(folder / CHARACTERISTIC_CSV)
    files.append(Path(response).absolute() if response else folder / RESPONSE_JSON)
    return tuple(dict.fromkeys(files))


def pump_input_digests(path, response=None, memo: dict | None = None) -> dict:
    """{file: sha256 hex of its bytes, or None when absent} of ``pump_inputs(path, response)``: what a cache key
    of a result computed from this pump needs (the path names a file, the digest its content).

    ``memo``: a dict kept across calls so that a file named by many samples is read once."""
    from ehdflow.io.atomic import file_digest

    memo = {} if memo is None else memo
    out = {}
    for f in pump_inputs(path, response):
        if f not in memo:
            memo[f] = file_digest(f) if f.is_file() else None
        out[str(f)] = memo[f]
    return out


def _read_json(path: Path, key: str) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise CaseError(key, str(path), "a readable pump_curve.json", str(exc)) from None


def _characteristics(points, fp: float, fq: float, folder: Path, key: str) -> tuple:
    """Per-voltage Δp(Q) tables per pair, factored: ((V, flows m³/s, pressures Pa), ...) or ()."""
    tables = {}
    for pt in points:
        ch = pt.get("characteristic")
        if not ch:
            continue
        try:
            q = [c["flow_rate_per_pair_mL_min"] for c in ch]
            p = [c.get("pressure_rise_per_pair_Pa", c.get("pressure_per_pair_Pa")) for c in ch]
        except (KeyError, TypeError, AttributeError):
            raise CaseError(f"{key} characteristic at {pt.get('voltage_kV')} kV", "(bad samples)",
                            "samples with flow_rate_per_pair_mL_min and pressure_rise_per_pair_Pa") from None
        tables[float(pt["voltage_kV"])] = (q, p)
    csv_path = folder / CHARACTERISTIC_CSV
    if not tables and csv_path.is_file():
        t = read_table(csv_path, key, ("voltage_kV", "flow_rate_per_pair_mL_min", "pressure_rise_per_pair_Pa"))
        for v in np.unique(t["voltage_kV"]):
            sel = t["voltage_kV"] == v
            tables[float(v)] = (t["flow_rate_per_pair_mL_min"][sel], t["pressure_rise_per_pair_Pa"][sel])
    out = []
    for v in sorted(tables):
        q, p = (np.asarray(a, float) for a in tables[v])
        order = np.argsort(q)
        q, p = q[order] * ML_PER_MIN * fq, p[order] * fp
        if q.size < 2 or np.any(np.diff(q) <= 0) or not np.all(np.isfinite(p)):
            raise CaseError(f"{key} characteristic at {v:g} kV", q.size,
                            "at least two distinct, finite (Q, Δp) points")
        if q[0] > 0:   # anchor Q = 0 on the table's own line (blocked end)
            q = np.concatenate([[0.0], q])
            p = np.concatenate([[p[0] - (p[1] - p[0]) / (q[2] - q[1]) * q[1]], p])
        out.append((v * KV, tuple(q), tuple(p)))
    return tuple(out)


#: (band name, half-width column, value column) of the rows' intervals: grid bands and statistical intervals
BAND_COLUMNS = (("dp0_grid_band", "dp0_grid_band_Pa", "pressure_Pa"),
                ("Q0_grid_band", "Q0_grid_band_mL_min", "flow_rate_mL_min"),
                ("dp0_ci95", "dp0_ci95_Pa", "pressure_Pa"), ("Q0_ci95", "Q0_ci95_mL_min", "flow_rate_mL_min"))


def _number(x) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else None


def _row_extras(points) -> tuple:
    """(current per pair [A] with 0 at 0 V, or (); the rows' relative bands ``((name, (0, rel, ...)), ...)``, a
    row without a band as nan) of pump-curve points sorted by voltage."""
    cur = [_number(p.get("current_per_pair_uA")) for p in points]
    current = tuple([0.0] + [c * 1e-6 for c in cur]) if cur and all(c is not None for c in cur) else ()
    bands = []
    for name, col, value in BAND_COLUMNS:
        rel = []
        for p in points:
            b, v = _number(p.get(col)), _number(p.get(value))
            rel.append(abs(b / v) if b is not None and v else math.nan)
        if any(math.isfinite(r) for r in rel):
            bands.append((name, tuple([math.nan] + rel)))
    return current, tuple(bands)


def load_response(path, key: str = "pump.response") -> PumpResponse:
    """A ``pump_response.json`` (``ehdflow ring pump-response``) as a PumpResponse."""
    path = Path(path)
    if not path.is_file():
        raise CaseError(key, str(path), "an existing pump_response.json")
    d = _read_json(path, key)
    rows = []
    for r in d.get("voltages", []):
        try:
            row = (r["voltage_kV"] * KV, r["tau_on_s"], r["delay_on_s"], r["tau_off_s"], r["delay_off_s"])
        except (KeyError, TypeError):
            raise CaseError(key, str(path), "voltages[] with voltage_kV, tau_on_s, delay_on_s, tau_off_s, "
                            "delay_off_s") from None
        if not all(isinstance(x, (int, float)) and math.isfinite(x) and x >= 0 for x in row) or row[0] <= 0:
            raise CaseError(f"{key} {path}", row, "finite, non-negative times and a voltage > 0")
        rows.append(row)
    if not rows:
        raise CaseError(key, str(path), "at least one voltage in 'voltages'")
    rows.sort()
    return PumpResponse(tuple(rows), str(path))


def load_pump_file(path, key: str = "pump.table", curve_pairs: float = 0.0, extrapolation: str = "none",
                   scale: float = 1.0, characteristic: str = "auto", response=None,
                   check_pairs: bool = True) -> RingPumpCurve:
    """The ring's pump from an ehdflow pump-curve file (module docstring).

    ``curve_pairs``: pairs of a plain table without metadata (0: refuse such a table).
    ``characteristic``: 'auto' or 'characteristic' (flow-limited), 'ideal' (pressure source).
    ``response``: a pump_response.json path, or None to look for one beside the curve.
    ``check_pairs``: a ``curve_pairs`` that differs from the file's pairs is an error (else it is ignored:
    the file's pairs are used).
    """
    if extrapolation not in EXTRAPOLATIONS:
        raise CaseError("pump.extrapolate", extrapolation, "one of " + ", ".join(EXTRAPOLATIONS))
    path = Path(path)
    jpath, cpath = _resolve(path, key)
    folder = (jpath or cpath).parent
    if jpath is not None:
        d = _read_json(jpath, key)
        sc, points = d.get("scaling"), d.get("points")
        if not isinstance(sc, dict) or not points:
            raise CaseError(key, str(jpath), "an ehdflow pump_curve.json with 'scaling' and 'points'")
        try:
            pairs, mode = float(sc["pairs"]), sc["factor_mode"]
            fp, fq = calibration_factor(mode, float(sc["Cp"])), calibration_factor(mode, float(sc["Cq"]))
            V = np.array([p["voltage_kV"] for p in points], float)
            dp = np.array([p["pressure_per_pair_Pa"] for p in points], float) * fp
            q0 = np.array([p["flow_rate_per_pair_mL_min"] for p in points], float) * fq
            P_file = np.array([p["pressure_Pa"] for p in points], float)
        except (KeyError, TypeError, ValueError) as exc:
            raise CaseError(key, str(jpath), "an ehdflow pump_curve.json (scaling: pairs, Cp, Cq, factor_mode; "
                            "points: voltage_kV, pressure_per_pair_Pa, flow_rate_per_pair_mL_min, pressure_Pa)",
                            f"missing or bad {exc}") from None
        n_series = pairs if sc.get("arrangement", "series") == "series" else 1.0
        if not np.allclose(P_file, dp * n_series, rtol=1e-6, atol=1e-12):
            raise CaseError(key, str(jpath), "pressure_Pa = pressure_per_pair_Pa × pairs × factor of its scaling",
                            "the file's pump pressure does not follow its own calibration")
        order = np.argsort(V)
        V, dp, q0 = V[order], dp[order], q0[order]
        if check_pairs and curve_pairs and abs(curve_pairs - pairs) > 1e-9 * pairs:
            raise CaseError("pump.curve_pairs", curve_pairs, f"unset (the pump-curve file gives {pairs:g} pairs)",
                            hint="the pairs come from the file; scale the pressure with pump.pressure_scale")
        chars = _characteristics(points, fp, fq, folder, key)
        src = f"ehdflow pump curve {jpath}"
        scaling = dict(sc)
        current, bands = _row_extras([points[i] for i in order])
    else:
        if not curve_pairs:
            raise CaseError("pump.curve_pairs", None, "the electrode pairs of the plain table " + str(cpath),
                            hint="a table without its pump_curve.json has no pair count; give pump.curve_pairs, "
                                 "or point to the ehdflow pump_curve.json")
        plain = load_pump_table(cpath, 1, key)
        rows = np.asarray(plain.voltage_V) > 0
        pairs = float(curve_pairs)
        V = np.asarray(plain.voltage_V)[rows] / KV
        dp = np.asarray(plain.pressure_Pa)[rows] / pairs
        q0 = np.asarray(plain.flow_rate_m3_s)[rows] / ML_PER_MIN
        chars, src, scaling = (), f"table {cpath}", None
        current, bands = (), ()
    if V.size < 1 or V[0] <= 0:
        raise CaseError(key, str(path), "rows at voltages > 0 kV")
    if characteristic not in ("auto", "characteristic", "ideal"):
        raise CaseError("pump.characteristic", characteristic, "one of 'auto', 'characteristic', 'ideal'")
    resp = None
    if response:
        resp = load_response(response, "pump.response")
    elif (folder / RESPONSE_JSON).is_file():
        resp = load_response(folder / RESPONSE_JSON, "pump.response")
    vv = np.concatenate([[0.0], V]) * KV
    pp = np.concatenate([[0.0], dp * pairs])
    qq = np.concatenate([[0.0], q0]) * ML_PER_MIN
    curve = RingPumpCurve(tuple(vv), tuple(pp), tuple(qq), pairs, src, None, None,
                          voltage_range=(float(V[0] * KV), float(V[-1] * KV)), extrapolation=extrapolation,
                          scale=float(scale), characteristics=chars, response=resp, scaling=scaling,
                          flow_limited=characteristic != "ideal", current_per_pair_A=current, bands=bands)
    if extrapolation == "fit":
        curve.pressure_fit   # noqa: B018 - a curve of one row cannot be fitted: say so now, not mid-run
    return curve


def with_pressure_per_pair(curve: PumpCurve, pressure_Pa: float, voltage_V: float) -> PumpCurve:
    """``curve`` scaled so that its pressure per pair at ``voltage_V`` [V] is ``pressure_Pa`` [Pa]."""
    now = curve.pressure_per_pair(voltage_V)
    if not now > 0:
        raise CaseError("pump.pressure_per_pair_Pa", pressure_Pa,
                        f"a curve with pressure > 0 at drive.voltage_kV = {voltage_V / KV:g}")
    if isinstance(curve, RingPumpCurve):
        return replace(curve, scale=curve.scale * pressure_Pa / now)
    f = pressure_Pa / now
    return replace(curve, pressure_Pa=tuple(np.asarray(curve.pressure_Pa) * f),
                   polynomial=None if curve.polynomial is None else tuple(c * f for c in curve.polynomial),
                   source=f"{curve.source} × {f:.6g}")


def scaled(curve: PumpCurve, factor: float) -> PumpCurve:
    """``curve`` with its pressure times ``factor`` (pump.pressure_scale)."""
    if factor == 1.0:
        return curve
    if isinstance(curve, RingPumpCurve):
        return replace(curve, scale=curve.scale * factor)
    return replace(curve, pressure_Pa=tuple(np.asarray(curve.pressure_Pa) * factor),
                   polynomial=None if curve.polynomial is None else tuple(c * factor for c in curve.polynomial),
                   source=f"{curve.source} × {factor:.6g}")


def recalibrated(source, cp: float, cq: float, out_dir) -> Path:
    """A copy of the pump-curve JSON ``source`` (a file or its folder) with the calibration C_p, C_q (same
    factor mode) in its scaling and its pump columns (pressure_Pa, flow_rate_mL_min) recomputed from the
    per-pair ones; written atomically as ``out_dir/pump_curve.json``, which it returns."""
    from ehdflow.io.atomic import write_json_atomic

    src = Path(source)
    src = src / "pump_curve.json" if src.is_dir() else src
    d = _read_json(src, "pump curve")
    sc = dict(d["scaling"])
    sc.update({"Cp": float(cp), "Cq": float(cq), "recalibrated_from": str(src)})
    fp, fq = calibration_factor(sc["factor_mode"], cp), calibration_factor(sc["factor_mode"], cq)
    series = sc.get("arrangement", "series") == "series"
    n_p, n_q = (sc["pairs"], 1) if series else (1, sc["pairs"])
    pts = []
    for p in d["points"]:
        pts.append({**p, "pressure_Pa": p["pressure_per_pair_Pa"] * n_p * fp,
                    "flow_rate_mL_min": p["flow_rate_per_pair_mL_min"] * n_q * fq})
    out = Path(out_dir) / "pump_curve.json"
    write_json_atomic(out, {**d, "scaling": sc, "points": pts})
    return out
