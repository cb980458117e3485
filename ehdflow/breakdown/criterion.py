"""Breakdown models, margins and verdicts.

Two criteria, selectable by name (``CRITERIA``):

* ``voltage``: the breakdown-voltage law V_bd(G) = A·Gⁿ fitted to the
  observations; margin_voltage = V_bd(G)/V. Needs no field solve.
* ``field``: a breakdown field E_bd(G) = B·G^m on the converged peak field,
  calibrated from the same observations (E_peak of the calibration geometry
  at each observed breakdown voltage); margin_field = E_bd(G)/E_peak(V).
  It carries over to other electrode shapes better than the voltage law
  (the peak field sees the shape), but only as far as breakdown is governed
  by the edge field.
* ``both``: the smaller of the two margins.

Verdict for a margin M and required margin M_req > 0 (``verdict``):
``fails`` if M < 1 (breakdown predicted), ``marginal`` if 1 ≤ M < M_req,
``safe`` if M ≥ M_req.

Every argument and attribute is SI (gaps in m, voltages in V, fields in V/m);
kV and mm appear only in messages and in the records written to breakdown.json.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ehdflow.breakdown.data import PAPER_FIG6, PAPER_SOURCE
from ehdflow.breakdown.law import PowerLawFit, fit_breakdown_law, fit_power_law
from ehdflow.breakdown.peak import DEFAULT_LEVELS, peak_field_study, unit_fields
from ehdflow.config.breakdown import CRITERIA, DEFAULT_MARGIN
from ehdflow.config.units import KV, MM
from ehdflow.errors import CaseError


def check_margin(margin: float, key: str = "--margin") -> float:
    """A required margin must be a finite number > 0 (CaseError otherwise)."""
    try:
        m = float(margin)
    except (TypeError, ValueError):
        raise CaseError(key, margin, "a number > 0 (typically ≥ 1)") from None
    if not math.isfinite(m) or m <= 0.0:
        raise CaseError(key, margin, "a number > 0 (typically ≥ 1)")
    return m


def verdict(margin: float, required: float = DEFAULT_MARGIN) -> str:
    """'fails' below 1, 'marginal' in [1, required), 'safe' from ``required`` up."""
    required = check_margin(required)
    if not math.isfinite(margin) or margin < 1.0:
        return "fails"
    return "safe" if margin >= required else "marginal"


def thresholds(required: float) -> dict:
    return {"fails": "margin < 1", "marginal": f"1 <= margin < {required:g}",
            "safe": f"margin >= {required:g}", "required_margin": required}


def with_gap(case, gap: float, name: str | None = None):
    """``case`` with another ``gap`` [m] (stored as the case key ``geometry.gap_mm``).

    ``geometry.file`` is cleared (its keys are already merged in): ``Case.replace``
    would resolve that relative path against the working directory."""
    changes = {"gap_mm": round(float(gap) / MM, 12), "file": ""}  # 7.85 mm stays 7.85 after the round trip
    if name is not None:
        changes["name"] = name
    return case.replace("geometry", **changes)


def default_calibration_case():
    """The paper pump (every case default; docs/reference.md §1.2) on which the field criterion is calibrated."""
    from ehdflow.config.case import case_from_dict

    return case_from_dict({"case": {"name": "paper pump (breakdown calibration)"}})


@dataclass(frozen=True)
class BreakdownModel:
    """Fitted breakdown laws and the criterion that turns them into a margin.

    ``calibration`` holds the field-calibration records as written to
    breakdown.json (``gap_mm``, ``voltage_kV``, ``peak_field_V_m``, ...).
    """

    voltage_law: PowerLawFit
    field_law: PowerLawFit | None = None
    field_distance_m: float | None = None
    criterion: str = "voltage"
    data_source: str = PAPER_SOURCE
    calibration: tuple = ()

    def __post_init__(self):
        if self.criterion not in CRITERIA:
            raise CaseError("--criterion", self.criterion, "one of " + ", ".join(CRITERIA))
        if self.criterion != "voltage" and self.field_law is None:
            raise CaseError("--criterion", self.criterion, "'voltage' (no field calibration in this model)")

    def breakdown_voltage(self, gap: float) -> float:
        """V_bd(G) [V] at ``gap`` [m] from the fitted voltage law."""
        return float(self.voltage_law(gap))

    def breakdown_field(self, gap: float) -> float:
        """E_bd(G) [V/m] at ``gap`` [m] (NaN without a field calibration)."""
        return float(self.field_law(gap)) if self.field_law is not None else math.nan

    def margins(self, gap: float, voltage: float, peak_field: float | None = None) -> dict:
        """margin_voltage, margin_field (NaN without a peak field) and the governing margin.

        ``gap`` [m], ``voltage`` [V], ``peak_field`` [V/m] at that voltage.
        """
        if not voltage > 0:
            raise CaseError("voltage", voltage, "a voltage > 0 V (SI volts, not kV)")
        mv = self.breakdown_voltage(gap) / voltage
        mf = self.breakdown_field(gap) / peak_field if peak_field and self.field_law else math.nan
        m = {"voltage": mv, "field": mf, "both": min(mv, mf)}[self.criterion]
        return {"margin_voltage": mv, "margin_field": mf, "margin": m}

    def summary(self) -> dict:
        """The model for breakdown.json (laws with A in kV/mmⁿ and V/m/mmⁿ, distance in mm)."""
        return {"criterion": self.criterion, "criterion_doc": CRITERIA[self.criterion],
                "data_source": self.data_source, "voltage_law_kV_mm": self.voltage_law.summary(),
                "field_law_V_m_mm": None if self.field_law is None else self.field_law.summary(),
                "field_distance_mm": None if self.field_distance_m is None else self.field_distance_m / MM,
                "field_calibration": list(self.calibration)}


def calibrate_field_law(points, calibration_case=None, distance_m: float | None = None,
                        levels=DEFAULT_LEVELS, method: str = "failures", confidence: float = 0.95):
    """E_bd(G) fitted to the peak field of the calibration geometry at each observed voltage.

    Returns (PowerLawFit in V/m, list of per-point records for breakdown.json,
    in mm and kV). ``distance_m`` [m]. The stated voltage uncertainty carries
    over as u_E = u_V·E_peak/V (plus the GCI).
    """
    base = calibration_case or default_calibration_case()
    records, E, U = [], [], []
    for p in points:
        if len(tuple(levels)) == 1:  # one grid (quick checks): no grid error
            e1, err, order = unit_fields(with_gap(base, p.gap), tuple(levels)[0], distance_m)[0], 0.0, math.nan
        else:
            study = peak_field_study(with_gap(base, p.gap), levels, distance_m)
            e1, err, order = study.fine_per_volt, study.grid_error_per_volt, study.observed_order
        e = e1 * p.voltage
        u = None if p.uncertainty is None else math.hypot(e1 * p.uncertainty, err * p.voltage)
        records.append({"gap_mm": p.gap / MM, "voltage_kV": p.voltage / KV, "censored": p.censored,
                        "peak_field_V_m": e, "observed_order": order, "gci_relative": err / e1,
                        "grid_levels": list(levels)})
        E.append(e)
        U.append(u)
    fit = fit_power_law([p.gap for p in points], E, [p.censored for p in points], U, method, confidence,
                        unit="V/m", key="breakdown data (field calibration)")
    return fit, records


def build_model(points=PAPER_FIG6, criterion: str = "voltage", method: str = "failures",
                confidence: float = 0.95, calibration_case=None, distance_m: float | None = None,
                levels=DEFAULT_LEVELS, source: str | None = None, with_field: bool | None = None) -> BreakdownModel:
    """Fit the voltage law (and, for the field criteria or ``with_field``, the field law).

    ``points``: BreakdownPoint observations (SI); ``distance_m`` [m] of the peak
    field from the edges (default: the calibration case's ``output.peak_field_distance_mm``).
    """
    if criterion not in CRITERIA:
        raise CaseError("--criterion", criterion, "one of " + ", ".join(CRITERIA))
    points = tuple(points)
    vlaw = fit_breakdown_law(points, method, confidence)
    src = source or (PAPER_SOURCE if points == PAPER_FIG6 else "user data")
    if with_field is None:
        with_field = criterion != "voltage"
    if not with_field:
        return BreakdownModel(vlaw, None, None, criterion, src)
    base = calibration_case or default_calibration_case()
    d = base.output.peak_field_distance_mm * MM if distance_m is None else distance_m
    flaw, recs = calibrate_field_law(points, base, d, levels, method, confidence)
    return BreakdownModel(vlaw, flaw, d, criterion, src, tuple(recs))


_DEFAULT_MODELS: dict = {}


def paper_model(criterion: str = "voltage", levels=(0,)) -> BreakdownModel:
    """The model fitted to the paper's Fig. 6 (cached). The field law is calibrated on first
    use, by default on one grid (level 0, 4 solves, well under a second), matching the one-grid
    peak field ``check_breakdown`` uses; pass ``levels=DEFAULT_LEVELS`` for the converged one."""
    key = (criterion, tuple(levels))
    if key not in _DEFAULT_MODELS:
        _DEFAULT_MODELS[key] = build_model(PAPER_FIG6, criterion, levels=levels)
    return _DEFAULT_MODELS[key]


def breakdown_separation(case) -> tuple[str, float]:
    """("gap" or "spacing", distance [m]): the smallest electrode separation of the periodic cell.

    The breakdown law is evaluated at it: an emitter closer to the next pair's
    collector than to its own breaks down across the spacing first.
    """
    from ehdflow.domain.geometry import smallest_separation

    return smallest_separation(case.geometry)


def check_breakdown(case, voltage: float, *, margin: float = DEFAULT_MARGIN, model: BreakdownModel | None = None,
                    criterion: str | None = None) -> tuple[str, float, str]:
    """Quick breakdown check of ``case`` at emitter ``voltage`` [V, SI] → (verdict, margin, message).

    The law is evaluated at the smallest electrode separation (the gap, or
    the spacing to the next pair where that is smaller; the message says
    which). Fast: the voltage criterion (default, the paper's Fig. 6 law) needs no
    solve; the field criteria use one solve at 1 V on the case's own grid
    (cached), not the three-grid study. ``margin`` is the required margin.
    """
    required = check_margin(margin, "margin")
    if not (isinstance(voltage, (int, float)) and math.isfinite(voltage) and voltage > 0):
        raise CaseError("voltage", voltage, "a voltage > 0 V (SI volts, not kV)")
    model = model or paper_model(criterion or "voltage")
    if criterion and criterion != model.criterion:
        model = replace(model, criterion=criterion)
    which, gap = breakdown_separation(case)
    peak = None
    if model.criterion != "voltage":
        peak = unit_fields(case, 0, model.field_distance_m)[0] * voltage
    m = model.margins(gap, voltage, peak)
    v = verdict(m["margin"], required)
    vbd = model.breakdown_voltage(gap)
    notes = []
    if not model.voltage_law.in_range(gap):
        notes.append(f"gap {gap / MM:g} mm is outside the fitted range "
                     f"{min(model.voltage_law.x) / MM:g}-{max(model.voltage_law.x) / MM:g} mm (extrapolated)")
    if case.geometry.arrangement != "coplanar" and model.criterion == "voltage":
        notes.append("the voltage law was fitted on coplanar electrodes; consider criterion='field'")
    where = "gap" if which == "gap" else f"spacing to the next pair (smaller than the {case.geometry.gap_mm:g} mm gap)"
    msg = (f"breakdown check ({model.criterion} criterion, {model.data_source}): {where} {gap / MM:g} mm at "
           f"{voltage / KV:.4g} kV, V_bd ≈ {vbd / KV:.3g} kV, margin {m['margin']:.3g} (required {required:g}): {v}")
    if notes:
        msg += "; " + "; ".join(notes)
    return v, m["margin"], msg
