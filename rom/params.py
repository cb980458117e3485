"""Robot parameters as frozen SI dataclasses, loaded from a documented TOML case.

The TOML carries units in its key names (``outer_radius_mm``, ``volume_mL``);
its sections are ``ehdflow.config.ring.ROBOT_SECTIONS`` (the one ``meta()``
schema of every case file, listed in docs/case_reference.md). Everything
below the loader is SI. Unknown keys, wrong types, out-of-range values and
missing required keys raise ``ehdflow.errors.CaseError(key, value, allowed)``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ehdflow.config.files import read_toml, shipped_root
from ehdflow.config.ring import FLOW_UNITS, PAPER_ROBOT_FILE, ROBOT_SECTIONS, ClassifierSection, MechanismsSection
from ehdflow.config.schema import build_section
from ehdflow.config.units import G_CM2, KV, ML, MM, MPA_S, MS, UN_M_S, G
from ehdflow.errors import CaseError
from ehdflow.pump.table import PumpCurve, polynomial_curve
from rom.pump import RingPumpCurve, load_pump_file, scaled, with_pressure_per_pair

PAPER_ROBOT = shipped_root() / PAPER_ROBOT_FILE
__all__ = ["PAPER_ROBOT", "Ring", "Liquid", "Channel", "Electrodes",
           "Pump", "Drive", "Simulation", "Mechanisms", "Classifier", "RobotParams", "params_from_dict", "load_params"]


@dataclass(frozen=True)
class Ring:
    """The rolling ring without liquid: radii [m], mass [kg], inertia [kg m^2]."""

    outer_radius: float      # R1, rolling radius
    inner_radius: float      # R2, radius of the channel centre-line (slug radius)
    mass: float              # m1
    inertia: float           # J1 about the ring centre
    rolling_resistance: float  # k1, dimensionless: lever arm k1*R1
    static_resistance_ratio: float  # break-away torque / rolling torque (>= 1)
    viscous_coefficient: float  # xi_m1 [N m s], torque -xi_m1 * dtheta/dt


@dataclass(frozen=True)
class Liquid:
    """Working liquid (HFE-7300): SI properties and the filled volume [m^3]."""

    density: float
    viscosity: float
    volume: float
    relative_permittivity: float
    conductivity: float


@dataclass(frozen=True)
class Channel:
    """Rectangular channel cross-section [m] and the dissipation multiplier xi."""

    width: float
    height: float
    dissipation_factor: float  # xi: multiplies the plane-Poiseuille slug resistance

    @property
    def area(self) -> float:
        """Cross-section A [m^2]."""
        return self.width * self.height


@dataclass(frozen=True)
class Electrodes:
    """Electrode pairs of the outer and inner pump and how they are laid out."""

    outer_pairs: int
    inner_pairs: int
    pair_pitch: float   # channel length per pair [m] (2 electrodes + 2 gaps)
    layout: str         # "uniform": spread round the ring; "arc": packed at pair_pitch

    @property
    def pairs(self) -> tuple:
        return (self.outer_pairs, self.inner_pairs)


@dataclass(frozen=True)
class Pump:
    """Pump curve, the pump's first-order response time [s] and internal resistance [Pa s/m^3].

    The pump is a pressure source (the curve's pressure, lagged by the
    response time) in series with ``internal_resistance``: it delivers
    p - R Q to the slug at a relative flow Q. R = 0 is the ideal source.
    """

    curve: PumpCurve = field(repr=False)
    response_time: float
    internal_resistance: float = 0.0
    fallback_response_time: float | None = None   # [s] pump.response_time_ms as given (None: not given)
    characteristic: str = "auto"                  # pump.characteristic as set (rom.pump_report: why this model)
    table_from: str = ""                          # where a pump-curve file came from: '--pump-table', 'pump.table'


@dataclass(frozen=True)
class Drive:
    """Square-wave drive and the drive circuit's limits (SI: V, Hz)."""

    voltage: float
    frequency: float
    duty: float
    max_frequency: float            # circuit limit (Fig. 8: 20 Hz ...)
    max_frequency_voltage: float    # ... at 5.2 kV
    max_voltage: float              # 1.2 mm gap withstands 10 kV (Fig. 6)
    strict_limits: bool             # raise instead of warn beyond the circuit limit


@dataclass(frozen=True)
class Simulation:
    """Integration settings."""

    duration: float
    rtol: float
    atol: float
    output_rate: float  # samples per second in results
    gravity: float


@dataclass(frozen=True)
class Mechanisms:
    """Optional mechanisms (SI), each off by default; see ehdflow.config.ring.MechanismsSection."""

    pump_decay: bool = False
    pump_decay_time: float = 1.0       # s
    pump_recovery_time: float = 1.0    # s
    pump_decay_floor: float = 0.5      # fraction of the output after a long DC drive
    electrode_arc_positions: bool = False
    arc_centres: tuple = (0.0, 0.0)    # rad, (outer, inner) arc centres from the ring's mark
    normal_force_acceleration: bool = False

    @property
    def any_on(self) -> bool:
        return self.pump_decay or self.electrode_arc_positions or self.normal_force_acceleration


@dataclass(frozen=True)
class Classifier:
    """Thresholds of rom.metrics.classify (SI: rad/s, rad) and the arrival-time target."""

    window_periods: float = 5.0
    roll_speed: float = 0.1           # rad/s: roll at or above
    creep_speed: float = 0.002        # rad/s: stuck below (without visible sway)
    visible_sway: float = math.radians(0.5)  # rad, peak to peak about the drift
    target_speed: float = 0.8         # rad/s


def _mechanisms(sec: MechanismsSection) -> Mechanisms:
    return Mechanisms(sec.pump_decay, sec.pump_decay_time_s, sec.pump_recovery_time_s, sec.pump_decay_floor,
                      sec.electrode_arc_positions,
                      (math.radians(sec.outer_arc_centre_deg), math.radians(sec.inner_arc_centre_deg)),
                      sec.normal_force_acceleration)


def _classifier(sec: ClassifierSection) -> Classifier:
    if sec.creep_speed_rad_s > sec.roll_speed_rad_s:
        raise CaseError("classifier.creep_speed_rad_s", sec.creep_speed_rad_s,
                        f"at most classifier.roll_speed_rad_s = {sec.roll_speed_rad_s:g}")
    return Classifier(sec.window_periods, sec.roll_speed_rad_s, sec.creep_speed_rad_s,
                      math.radians(sec.visible_sway_deg), sec.target_speed_rad_s)


@dataclass(frozen=True)
class RobotParams:
    """Everything the ring model needs, in SI."""

    ring: Ring
    liquid: Liquid
    channel: Channel
    electrodes: Electrodes
    pump: Pump
    drive: Drive
    simulation: Simulation
    source: str = ""
    mechanisms: Mechanisms = field(default_factory=Mechanisms)
    classifier: Classifier = field(default_factory=Classifier)

    @property
    def liquid_mass(self) -> float:
        """m2 = rho * volume [kg]."""
        return self.liquid.density * self.liquid.volume

    def with_volume(self, volume_m3: float) -> "RobotParams":
        return replace(self, liquid=replace(self.liquid, volume=volume_m3))

    def with_drive(self, **kw) -> "RobotParams":
        return replace(self, drive=replace(self.drive, **kw))

    def as_dict(self) -> dict:
        """Plain SI dictionary of all values (for output metadata)."""
        d = asdict(self)
        c = self.pump.curve
        from_file = getattr(c, "response", None) is not None
        d["pump"] = {"response_time": None if from_file else self.pump.response_time, "curve": c.source,
                     "curve_pairs": c.pairs, "internal_resistance": self.pump.internal_resistance}
        if isinstance(c, RingPumpCurve):
            d["pump"].update({"voltage_range_V": list(c.voltage_range), "extrapolation": c.extrapolation,
                              "pressure_scale": c.scale, "flow_limited": c.flow_limited,
                              "characteristic": "table" if c.characteristics else "linear (dp0, Q0)",
                              "calibration": c.scaling,
                              "response": (c.response.source if c.response is not None else
                                           "fallback pump.response_time_ms"),
                              "response_rows": [list(r) for r in c.response.rows] if c.response else None})
        return d


# ---------------------------------------------------------------- TOML case -> SI


def _pump_curve(pu, dr, base_dir, pump_table, options: dict) -> PumpCurve:
    """The pump curve of a [pump] section (or of ``pump_table``, the CLI's --pump-table), scaled.

    ``options`` override [pump] keys from the command line (``extrapolate``, ``response``).
    """
    extrapolate = options.get("extrapolate") or pu.extrapolate
    response = options.get("response") or pu.response
    if response and not Path(response).is_absolute() and base_dir is not None and not options.get("response"):
        response = str(Path(base_dir) / response)
    if pump_table is not None or pu.source == "table":
        if pump_table is not None:
            path = Path(pump_table)
        else:
            if not pu.table:
                raise CaseError("pump.table", pu.table or None, "a pump-curve path when pump.source = 'table'")
            path = Path(pu.table)
            if not path.is_absolute() and base_dir is not None:
                path = Path(base_dir) / path
        curve = load_pump_file(path, "--pump-table" if pump_table is not None else "pump.table", pu.curve_pairs,
                               extrapolate, 1.0, pu.characteristic, response or None,
                               check_pairs=pump_table is None)
    else:
        if not pu.curve_pairs:
            raise CaseError("pump.curve_pairs", pu.curve_pairs, "> 0 with pump.source = 'polynomial' (the pairs "
                            "eq. 8 is spread over; any positive number)")
        unit = FLOW_UNITS[pu.flow_coefficients_unit]
        q = tuple(c * unit for c in pu.flow_coefficients_mL_min)
        curve = polynomial_curve(pu.pressure_coefficients_Pa, q, pu.curve_pairs, max(11.0, dr.max_voltage_kV))
        if pu.flow_coefficients_unit != "mL/min":
            curve = replace(curve, source=f"{curve.source}, eq. 9 read in {pu.flow_coefficients_unit}")
        if response:
            raise CaseError("pump.response", response, "unset with pump.source = 'polynomial'",
                            hint="a response file belongs to an ehdflow pump curve (pump.source = 'table')")
    if pu.pressure_per_pair_Pa > 0:
        if pu.pressure_scale != 1.0:
            raise CaseError("pump.pressure_scale", pu.pressure_scale, "1 when pump.pressure_per_pair_Pa is given")
        curve = with_pressure_per_pair(curve, pu.pressure_per_pair_Pa, dr.voltage_kV * KV)
    else:
        curve = scaled(curve, pu.pressure_scale)
    flow_limited = (pu.characteristic == "characteristic"
                    or (pu.characteristic == "auto" and isinstance(curve, RingPumpCurve)))
    if flow_limited and not isinstance(curve, RingPumpCurve):
        # eq. 9 as Q0: the polynomial tabulated as a flow-limited pump over its own range
        v = np.asarray(curve.voltage_V)
        keep = v > 0
        curve = RingPumpCurve(curve.voltage_V, curve.pressure_Pa, curve.flow_rate_m3_s, curve.pairs, curve.source,
                              voltage_range=(float(v[keep][0]), float(v[-1])), extrapolation=extrapolate)
    return curve


def params_from_dict(raw: dict, base_dir=None, pump_table=None, source: str = "",
                     pump_options: dict | None = None) -> RobotParams:
    """Build RobotParams from a TOML-like dict (file-edge units in key names).

    ``pump_table``: a pump-curve file replacing the [pump] curve (CLI --pump-table); ``pump_options``:
    ``{"extrapolate": ..., "response": ...}`` overriding those [pump] keys.
    """
    unknown = [k for k in raw if k not in ROBOT_SECTIONS]
    if unknown:
        raise CaseError(unknown[0], raw[unknown[0]], "one of " + ", ".join(ROBOT_SECTIONS),
                        hint="unknown section")
    r, lq, ch, el, pu, dr, si, mech, cl = (build_section(cls, name, raw.get(name, {}))
                                           for name, cls in ROBOT_SECTIONS.items())
    if r.inner_radius_mm >= r.outer_radius_mm:
        raise CaseError("ring.inner_radius_mm", r.inner_radius_mm,
                        f"less than ring.outer_radius_mm = {r.outer_radius_mm}")
    if ch.height_mm / 2 >= r.inner_radius_mm:
        raise CaseError("channel.height_mm", ch.height_mm, "less than twice ring.inner_radius_mm")
    ring = Ring(r.outer_radius_mm * MM, r.inner_radius_mm * MM, r.mass_g * G, r.inertia_g_cm2 * G_CM2,
                r.rolling_resistance_coefficient, r.static_resistance_ratio,
                r.viscous_coefficient_uN_m_s * UN_M_S)
    liquid = Liquid(lq.density_kg_m3, lq.viscosity_mPa_s * MPA_S, lq.volume_mL * ML,
                    lq.relative_permittivity, lq.conductivity_S_m)
    channel = Channel(ch.width_mm * MM, ch.height_mm * MM, ch.dissipation_factor)
    electrodes = Electrodes(el.outer_pairs, el.inner_pairs, el.pair_pitch_mm * MM, el.layout)
    if electrodes.outer_pairs + electrodes.inner_pairs == 0:
        raise CaseError("electrodes.outer_pairs", 0, "at least one pair in total")
    curve = _pump_curve(pu, dr, base_dir, pump_table, pump_options or {})
    tau_fallback = pu.response_time_ms * MS if pu.response_time_ms >= 0 else None
    if getattr(curve, "response", None) is None and tau_fallback is None:
        raise CaseError("pump.response_time_ms", None, "a time >= 0 ms (the fallback response time)",
                        hint="no pump response file was given or found beside the pump curve "
                             "(pump.response, `ehdflow ring pump-response`)")
    table_from = "--pump-table" if pump_table is not None else ("pump.table" if pu.source == "table" else "")
    pump = Pump(curve, tau_fallback if tau_fallback is not None else 0.0, pu.internal_resistance_Pa_s_m3,
                tau_fallback, pu.characteristic, table_from)
    drive = Drive(dr.voltage_kV * KV, dr.frequency_Hz, dr.duty, dr.max_frequency_Hz,
                  dr.max_frequency_voltage_kV * KV, dr.max_voltage_kV * KV, dr.strict_limits)
    if dr.voltage_kV > dr.max_voltage_kV:
        raise CaseError("drive.voltage_kV", dr.voltage_kV, f"at most drive.max_voltage_kV = {dr.max_voltage_kV}")
    sim = Simulation(si.duration_s, si.rtol, si.atol, si.output_rate_Hz, si.gravity_m_s2)
    return RobotParams(ring, liquid, channel, electrodes, pump, drive, sim, source, _mechanisms(mech),
                       _classifier(cl))


def load_params(path=None, pump_table=None, pump_options: dict | None = None) -> RobotParams:
    """Load a ring-robot TOML case (default: the shipped paper robot); see ``params_from_dict``."""
    path = Path(path) if path is not None else PAPER_ROBOT
    raw = read_toml(path, "params")
    return params_from_dict(raw, base_dir=path.parent, pump_table=pump_table, source=str(path),
                            pump_options=pump_options)
