"""Calibration of C_p and C_q against a measured pump curve.

With ``factor_mode = "divide"`` the model is P_meas(V) = P_sim(V) / C_p, so
k = 1/C_p is the slope of a line through the origin: k = ΣP_meas P_sim /
ΣP_sim², with standard error s/√ΣP_sim² (s² = residual variance, n − 1
degrees of freedom). The 95 % interval of C_p is the inverse of k's interval
(monotone map). ``multiply`` fits C directly; the same for C_q with Q.

Two intervals are reported per factor, because they answer different questions:

* ``ci95``: the 95 % interval of the least-squares factor from its standard
  error (Student t, n − 1 degrees of freedom). It assumes independent
  scatter of the measured points about the scaled simulation.
* ``per_voltage``: the range (min–max) of the factor computed at each
  measured voltage alone, C_i = P_sim(V_i)/P_meas(V_i) (divide) or
  P_meas/P_sim (multiply). When the measurement is itself a smooth fit
  (eqs. 8–9) its "residuals" are a shape mismatch, not noise, and this range
  shows how much the factor depends on the voltage it is taken at. The
  least-squares 1/C is the mean of the 1/C_i weighted by P_sim(V_i)², so the
  fitted factor always lies inside this range.

Inputs are checked first: voltages finite, in kV (a column in volts is
refused), without repeats, and sorted (rows in any order give the same
fit); every value used finite and of a plausible magnitude. Only the
measured voltages inside the simulated range are used (the overlap of the
two ranges; the simulation is never extrapolated), and the result names them
(``VoltageOverlap``); an empty overlap is an error naming both ranges. One
measured point (fewer than parameters + 1) gives a factor without an interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from ehdflow.config.pump import CALIBRATION_MODES
from ehdflow.errors import CaseError
from ehdflow.pump.table import MAX_FLOW_ML_MIN, MAX_PRESSURE_PA, check_values, check_voltages_kV


@dataclass(frozen=True)
class FactorFit:
    """A fitted factor; ``ci95`` is None when too few points leave no degree of freedom."""

    value: float
    ci95: tuple | None
    r_squared: float | None
    n: int
    #: the factor at each measured voltage alone (module docstring), in the order of the sorted voltages
    per_voltage: tuple = ()

    @property
    def per_voltage_range(self) -> tuple | None:
        """(min, max) of the per-voltage factors, None without any."""
        return (min(self.per_voltage), max(self.per_voltage)) if self.per_voltage else None

    @property
    def interval_text(self) -> str:
        """``95 %: lo-hi, R^2 r; per voltage lo-hi`` or why there is no interval."""
        rng = self.per_voltage_range
        pv = "" if rng is None else f"; per voltage {rng[0]:.4g}-{rng[1]:.4g}"
        if self.ci95 is None:
            return f"no interval: {self.n} point(s) for 1 parameter" + pv
        return f"95 %: {self.ci95[0]:.4g}-{self.ci95[1]:.4g}, R^2 {self.r_squared:.4f}" + pv

    def as_dict(self):
        out = {"value": self.value, "ci95": None if self.ci95 is None else [float(c) for c in self.ci95],
               "ci95_method": "least-squares standard error, Student t with n - 1 degrees of freedom",
               "r_squared": self.r_squared, "n_points": self.n,
               "per_voltage": [float(c) for c in self.per_voltage],
               "per_voltage_range": None if not self.per_voltage else [float(c) for c in self.per_voltage_range]}
        if self.ci95 is None:
            out["interval_note"] = f"not estimated: {self.n} point(s) for 1 parameter leave no degree of freedom"
        return out


#: voltages closer than this [kV] count as equal when the measured and simulated ranges are overlapped
VOLTAGE_TOL_KV = 1e-9


@dataclass(frozen=True)
class VoltageOverlap:
    """Which measured voltages [kV] a calibration used: those inside both the measured and the simulated range
    (``used_kV``), the rest left out (``left_out_kV``, outside the simulated range, where the simulation would
    have to be extrapolated); the two ranges as (first, last) [kV]."""

    measured_kV: tuple
    simulated_kV: tuple
    used_kV: tuple
    left_out_kV: tuple

    @property
    def text(self) -> str:
        """``measured voltages used: 1, 2, 3 kV (the overlap of measured 1-11 kV and simulated 1-3 kV; left out:
        4, ... kV)``."""
        def kv(v):
            return ", ".join(f"{x:g}" for x in v) + " kV"

        left = f"; left out: {kv(self.left_out_kV)}" if self.left_out_kV else "; none left out"
        return (f"measured voltages used: {kv(self.used_kV)} (the overlap of measured {_range_text(self.measured_kV)} "
                f"and simulated {_range_text(self.simulated_kV)}{left})")

    def as_dict(self) -> dict:
        return {"used_kV": [float(v) for v in self.used_kV], "left_out_kV": [float(v) for v in self.left_out_kV],
                "measured_range_kV": [float(v) for v in self.measured_kV],
                "simulated_range_kV": [float(v) for v in self.simulated_kV],
                "rule": "measured voltages inside the simulated range (the simulation interpolated linearly, "
                        "never extrapolated)"}


def _range_text(r) -> str:
    return f"{r[0]:g} kV" if r[0] == r[1] else f"{r[0]:g}-{r[1]:g} kV"


def voltage_overlap(V_sim, V_meas, need: int = 1, what: str = "the simulated range") -> tuple:
    """(mask of the measured voltages ``V_meas`` [kV] inside [min, max] of ``V_sim`` [kV], ``VoltageOverlap``).

    A CaseError naming both ranges when fewer than ``need`` measured voltages lie in the overlap (``what``
    names the simulated range in the message)."""
    V_sim, V_meas = np.asarray(V_sim, dtype=float), np.asarray(V_meas, dtype=float)
    lo, hi = float(V_sim.min()), float(V_sim.max())
    inside = (V_meas >= lo - VOLTAGE_TOL_KV) & (V_meas <= hi + VOLTAGE_TOL_KV)
    overlap = VoltageOverlap((float(V_meas.min()), float(V_meas.max())), (lo, hi),
                             tuple(float(v) for v in V_meas[inside]), tuple(float(v) for v in V_meas[~inside]))
    if np.count_nonzero(inside) < need:
        raise CaseError("measured voltage_kV", _range_text(overlap.measured_kV),
                        f"at least {need} measured voltage(s) inside {what} {_range_text((lo, hi))}",
                        f"{int(np.count_nonzero(inside))} of the {V_meas.size} measured voltages lie there; "
                        "extend the simulated curve (pump.voltage_min_kV, pump.voltage_max_kV) or measure inside it")
    return inside, overlap


@dataclass(frozen=True)
class CalibrationResult:
    Cp: FactorFit
    Cq: FactorFit
    factor_mode: str
    #: the physical-parameter fit (``ParameterFit``) where one was asked for (ehdflow calibrate --fit-parameter)
    parameter: object = None
    #: the measured voltages the factors were fitted on (``VoltageOverlap``)
    voltages: VoltageOverlap | None = None
    #: what became of the pump file (ehdflow.jobs.calibrate): written, or why not
    pump_file_note: str | None = None

    def as_dict(self):
        out = {"Cp": self.Cp.as_dict(), "Cq": self.Cq.as_dict(), "factor_mode": self.factor_mode}
        if self.voltages is not None:
            out["voltages"] = self.voltages.as_dict()
        return out


def _slope_fit(sim, meas, key):
    sim = np.asarray(sim, dtype=float)
    meas = np.asarray(meas, dtype=float)
    if sim.size < 1 or np.all(sim == 0):
        raise CaseError(key, sim.size, "at least one point with a nonzero simulated value")
    k = float(np.sum(meas * sim) / np.sum(sim ** 2))
    if sim.size < 2:  # no degree of freedom: no interval, no R²
        return k, None, None
    resid = meas - k * sim
    dof = sim.size - 1
    s2 = float(np.sum(resid ** 2) / dof)
    se = np.sqrt(s2 / np.sum(sim ** 2))
    t = stats.t.ppf(0.975, dof)
    sst = float(np.sum((meas - meas.mean()) ** 2))
    r2 = 1 - float(np.sum(resid ** 2)) / sst if sst > 0 else 1.0
    return k, (k - t * se, k + t * se), r2


def per_voltage_factors(sim, meas, mode: str) -> tuple:
    """The factor at each point alone: sim/meas (``divide``) or meas/sim (``multiply``); points where the
    divisor is zero are left out."""
    sim = np.asarray(sim, dtype=float)
    meas = np.asarray(meas, dtype=float)
    num, den = (sim, meas) if mode == "divide" else (meas, sim)
    use = den != 0
    return tuple(float(x) for x in num[use] / den[use])


def _factor(sim, meas, mode, key):
    k, ci, r2 = _slope_fit(sim, meas, key)
    if not np.isfinite(k):
        raise CaseError(key, k, "a finite slope measured/simulated")
    pv = per_voltage_factors(sim, meas, mode)
    if mode == "divide":
        if k <= 0:
            raise CaseError(key, k, "a positive slope measured/simulated",
                            "the simulated and measured curves have opposite signs")
        if ci is None:
            return FactorFit(1.0 / k, None, None, len(sim), pv)
        lo, hi = ci
        hi_c = 1.0 / lo if lo > 0 else float("inf")
        return FactorFit(1.0 / k, (1.0 / hi, hi_c), r2, len(sim), pv)
    return FactorFit(k, ci, r2, len(sim), pv)


def _checked(V, P, Q, which: str):
    """``V, P, Q`` as float arrays sorted by voltage, after the checks of the module docstring."""
    V, P, Q = (np.asarray(x, dtype=float).ravel() for x in (V, P, Q))
    if not (V.size == P.size == Q.size):
        raise CaseError(f"{which} curve", [V.size, P.size, Q.size], "columns of equal length")
    check_voltages_kV(V, f"{which} curve")
    check_values(P, "pressure", MAX_PRESSURE_PA, f"{which} curve")
    check_values(Q, "flow rate", MAX_FLOW_ML_MIN, f"{which} curve")
    order = np.argsort(V, kind="stable")
    return V[order], P[order], Q[order]


def calibrate_factors(V_sim, P_sim, Q_sim, V_meas, P_meas, Q_meas, mode: str = "divide") -> CalibrationResult:
    """Fit C_p, C_q so that the scaled simulation (before factors) matches the measurement.

    ``P_sim``/``Q_sim``: pump values with the pair count applied but no factor,
    on voltages ``V_sim``; only the measured voltages inside the simulated range
    are used (``voltage_overlap``; the result's ``voltages`` says which), and the
    simulation is interpolated linearly onto them. A one-voltage simulation (one
    operating point) calibrates against a measurement at that voltage.
    """
    if mode == "none":
        raise CaseError("pump.factor_mode", mode, "'divide' or 'multiply' to calibrate factors")
    V_sim, P_sim, Q_sim = _checked(V_sim, P_sim, Q_sim, "simulated")
    V_meas, P_meas, Q_meas = _checked(V_meas, P_meas, Q_meas, "measured")
    inside, overlap = voltage_overlap(V_sim, V_meas)
    V_meas, P_meas, Q_meas = V_meas[inside], P_meas[inside], Q_meas[inside]
    ps = np.interp(V_meas, V_sim, P_sim)
    qs = np.interp(V_meas, V_sim, Q_sim)
    return CalibrationResult(_factor(ps, P_meas, mode, "pressure"), _factor(qs, Q_meas, mode, "flow rate"), mode,
                             voltages=overlap)


# ---------------------------------------------------------------- one physical parameter


@dataclass(frozen=True)
class ParameterFit:
    """One physical parameter fitted to a measured curve from a family of pump curves computed at several of its
    values (``fit_parameter``). ``value``: the best value; ``per_voltage``: the value fitted at each measured
    voltage alone (pressure and flow together; empty when the factors are fitted too, since one voltage then
    fixes nothing); ``identifiable``: False when the misfit does not change over the family's range."""

    key: str
    value: float
    factors: str            # "fit" (C_p, C_q profiled out) or "fixed"
    Cp: float
    Cq: float
    family_range: tuple
    misfit: float           # the objective at the best value (sum of squared log residuals)
    identifiable: bool
    per_voltage: tuple = ()
    #: the measured voltages used: those inside every family curve's range (``VoltageOverlap``)
    voltages: VoltageOverlap | None = None

    def as_dict(self) -> dict:
        return {"voltages": None if self.voltages is None else self.voltages.as_dict(),
                "key": self.key, "value": self.value, "factors": self.factors, "Cp": self.Cp, "Cq": self.Cq,
                "family_range": [float(x) for x in self.family_range], "misfit_sum_log_residual_sq": self.misfit,
                "identifiable": self.identifiable, "per_voltage": [float(x) for x in self.per_voltage],
                "method": "log P and log Q of the family interpolated linearly in log(parameter) at each measured "
                          "voltage (exact for power laws); least squares in log P and log Q"
                          + ("; C_p and C_q profiled out (their log is the mean log residual)"
                             if self.factors == "fit" else "; C_p and C_q held fixed")}


def _loglog(lp, lvalues, logY):
    """logY (K, n) at log parameter ``lp``, linear in log parameter between neighbouring family members."""
    i = int(np.clip(np.searchsorted(lvalues, lp) - 1, 0, lvalues.size - 2))
    w = (lp - lvalues[i]) / (lvalues[i + 1] - lvalues[i])
    return (1 - w) * logY[i] + w * logY[i + 1]


def fit_parameter(key: str, values, curves, V_meas, P_meas, Q_meas, factors: str = "fit", Cp: float = 1.0,
                  Cq: float = 1.0, mode: str = "divide") -> ParameterFit:
    """Fit the parameter ``key`` from pump curves ``curves`` = [(V [kV], P [Pa], Q [mL/min]) unfactored] computed
    at the parameter ``values`` (>= 2, positive, distinct) to the measured P, Q at ``V_meas`` (inside every curve's
    range; all values positive). ``factors``: "fit" profiles C_p, C_q out (the parameter is then identified by the
    curve's shape only), "fixed" uses the given ``Cp``, ``Cq`` (``mode`` divide or multiply)."""
    from scipy.optimize import minimize_scalar

    if factors not in ("fit", "fixed"):
        raise CaseError("factors", factors, "'fit' or 'fixed'")
    if mode not in CALIBRATION_MODES:
        raise CaseError("pump.factor_mode", mode, " or ".join(repr(m) for m in CALIBRATION_MODES))
    values = np.asarray(values, dtype=float)
    if values.size < 2 or len(curves) != values.size or np.any(~np.isfinite(values)) or np.any(values <= 0) \
            or np.unique(values).size != values.size:
        raise CaseError(key, values.tolist(), "at least two distinct positive values, one per pump curve")
    V_meas, P_meas, Q_meas = _checked(V_meas, P_meas, Q_meas, "measured")
    if np.any(P_meas <= 0) or np.any(Q_meas <= 0):
        raise CaseError("measured curve", "non-positive value", "positive pressures and flow rates (log residuals)")
    order = np.argsort(values)
    checked = [_checked(*curves[k], f"simulated ({key} = {values[k]:g})") for k in order]
    # the measured voltages inside every curve's range (the overlap of them all with the measurement)
    lo, hi = max(float(c[0].min()) for c in checked), min(float(c[0].max()) for c in checked)
    if lo > hi + VOLTAGE_TOL_KV:
        raise CaseError(f"simulated curves ({key})", "disjoint voltage ranges", "curves whose voltages overlap",
                        ", ".join(f"{key} = {values[k]:g}: {_range_text((c[0].min(), c[0].max()))}"
                                  for k, c in zip(order, checked)))
    inside, overlap = voltage_overlap(np.array([lo, hi]), V_meas, what=f"every curve of the family ({key})")
    V_meas, P_meas, Q_meas = V_meas[inside], P_meas[inside], Q_meas[inside]
    lmp, lmq = np.log(P_meas), np.log(Q_meas)
    logP, logQ = [], []
    for k, (V, P, Q) in zip(order, checked):
        p, q = np.interp(V_meas, V, P), np.interp(V_meas, V, Q)
        if np.any(p <= 0) or np.any(q <= 0):
            raise CaseError(f"simulated ({key} = {values[k]:g})", "non-positive value",
                            "positive pressures and flow rates at the measured voltages")
        logP.append(np.log(p))
        logQ.append(np.log(q))
    lvalues = np.log(values[order])
    logP, logQ = np.array(logP), np.array(logQ)
    sign = 1.0 if mode == "divide" else -1.0     # log(pump) = log(sim) - sign * log C

    def residuals(lp, idx=slice(None)):
        rp = _loglog(lp, lvalues, logP)[idx] - lmp[idx]
        rq = _loglog(lp, lvalues, logQ)[idx] - lmq[idx]
        if factors == "fit":
            return rp - rp.mean(), rq - rq.mean(), rp.mean(), rq.mean()
        return rp - sign * np.log(Cp), rq - sign * np.log(Cq), sign * np.log(Cp), sign * np.log(Cq)

    def objective(lp, idx=slice(None)):
        rp, rq, _, _ = residuals(lp, idx)
        return float(np.sum(rp ** 2) + np.sum(rq ** 2))

    def best(idx=slice(None)):
        grid = np.linspace(lvalues[0], lvalues[-1], 8 * lvalues.size + 1)   # the global basin first, then Brent
        j = int(np.argmin([objective(g, idx) for g in grid]))
        lo, hi = grid[max(j - 1, 0)], grid[min(j + 1, grid.size - 1)]
        r = minimize_scalar(lambda x: objective(x, idx), bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-12})
        return float(r.x), [objective(g, idx) for g in grid]

    lp, sampled = best()
    spread = max(sampled) - min(sampled)
    identifiable = bool(spread > 1e-10 * (1.0 + max(sampled)))
    _, _, cp_log, cq_log = residuals(lp)
    per_voltage = () if factors == "fit" else tuple(float(np.exp(best(slice(i, i + 1))[0]))
                                                    for i in range(V_meas.size))
    if factors == "fit":
        cp, cq = float(np.exp(sign * cp_log)), float(np.exp(sign * cq_log))
    else:
        cp, cq = float(Cp), float(Cq)
    return ParameterFit(key, float(np.exp(lp)), factors, cp, cq, (float(values.min()), float(values.max())),
                        objective(lp), identifiable, per_voltage, overlap)
