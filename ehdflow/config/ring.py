"""Ring-robot case files (``cases/ring/*.toml``): ``[ring] [liquid] [channel] [electrodes] [pump] [drive]
[simulation] [mechanisms] [classifier]``.

The same ``meta()`` schema as the EHD case files: units in the key names,
``build_section`` rejects unknown keys, wrong types, out-of-range values and
missing required keys (a ``meta()`` without a default; the reference
prints "required" as their default). ``rom.params`` converts the sections to its SI
dataclasses.
"""

from __future__ import annotations

from dataclasses import dataclass

from ehdflow.config.paper import PAPER_EQ8, PAPER_EQ9
from ehdflow.config.schema import check_key as _check_key
from ehdflow.config.schema import meta

#: the shipped paper robot (``ehdflow ring --params`` default), relative to ``ehdflow.config.files.shipped_root()``
PAPER_ROBOT_FILE = "cases/ring/paper_robot.toml"

LAYOUTS = ("uniform", "arc")
PUMP_SOURCES = ("polynomial", "table")
EXTRAPOLATIONS = ("none", "constant", "linear", "fit")
CHARACTERISTICS = ("auto", "characteristic", "ideal")
#: units eq. 9 may be read in, as multiples of mL/min
FLOW_UNITS = {"mL/min": 1.0, "uL/min": 1e-3, "mL/s": 60.0, "uL/s": 0.06}


@dataclass(frozen=True)
class RingSection:
    """The rolling ring without its liquid."""

    outer_radius_mm: float = meta(unit="mm", doc="R1, rolling radius", lo=0.0, lo_open=True)
    inner_radius_mm: float = meta(unit="mm", doc="R2, radius of the channel centre-line on which the slug's "
                                  "mass sits (< outer_radius_mm)", lo=0.0, lo_open=True)
    mass_g: float = meta(unit="g", doc="m1, ring mass without the liquid", lo=0.0, lo_open=True)
    inertia_g_cm2: float = meta(unit="g·cm²", doc="J1, moment of inertia about the ring centre", lo=0.0,
                                lo_open=True)
    rolling_resistance_coefficient: float = meta(doc="k1: rolling-resistance lever arm k1·R1", lo=0.0, hi=1.0)
    static_resistance_ratio: float = meta(1.0, doc="break-away torque / rolling-resistance torque", lo=1.0,
                                          hi=10.0)
    viscous_coefficient_uN_m_s: float = meta(0.0, "µN·m·s", "ξ_m1: viscous torque −ξ_m1·dθ/dt on the ring",
                                             lo=0.0)


@dataclass(frozen=True)
class RingLiquidSection:
    """The working liquid and the filled volume."""

    density_kg_m3: float = meta(unit="kg/m³", doc="density ρ", lo=0.0, lo_open=True)
    viscosity_mPa_s: float = meta(unit="mPa·s", doc="dynamic viscosity η", lo=0.0, lo_open=True)
    volume_mL: float = meta(unit="mL", doc="filled volume (the slug)", lo=0.0, lo_open=True)
    relative_permittivity: float = meta(doc="relative permittivity ε_r", lo=1.0)
    conductivity_S_m: float = meta(unit="S/m", doc="ohmic conductivity σ", lo=0.0, lo_open=True)


@dataclass(frozen=True)
class ChannelSection:
    """Rectangular channel cross-section and its dissipation multiplier."""

    width_mm: float = meta(unit="mm", doc="channel width", lo=0.0, lo_open=True)
    height_mm: float = meta(unit="mm", doc="channel height (< 2 × ring.inner_radius_mm)", lo=0.0, lo_open=True)
    dissipation_factor: float = meta(1.0, doc="ξ: multiplies the plane-Poiseuille slug resistance 12ηL/h²",
                                     lo=0.0)


@dataclass(frozen=True)
class ElectrodesSection:
    """Electrode pairs of the outer and inner pump and their layout."""

    outer_pairs: int = meta(doc="pairs of the outer pump", lo=0, hi=1000)
    inner_pairs: int = meta(doc="pairs of the inner pump (at least one pair in total)", lo=0, hi=1000)
    pair_pitch_mm: float = meta(unit="mm", doc="channel length per pair (2 electrodes + 2 gaps)", lo=0.0,
                                lo_open=True)
    layout: str = meta(choices=LAYOUTS, doc="'uniform' spreads each pump's pairs round the ring; 'arc' packs "
                       "them at pair_pitch_mm about the bottom mark")


@dataclass(frozen=True)
class RingPumpSection:
    """The pump: the paper's polynomials or an ehdflow pump-curve file, its scaling, characteristic and response."""

    source: str = meta("polynomial", choices=PUMP_SOURCES,
                       doc="'polynomial' (eqs. 8–9 with the coefficients below) or 'table' (an ehdflow pump curve: "
                       "pump_curve.json, its pump_curve.csv or their folder; or a plain CSV with curve_pairs)")
    table: str = meta("", doc="pump-curve file or folder (path relative to the case file); needed when source = "
                      "'table'. Pairs, calibration (C_p, C_q) and voltage range come from its pump_curve.json")
    pressure_coefficients_Pa: tuple = meta(PAPER_EQ8, "Pa", "[a, b] of P = a V² + b V, V in kV")
    flow_coefficients_mL_min: tuple = meta(PAPER_EQ9, "",
                                           "[a, b] of Q = a V² + b V, V in kV, in flow_coefficients_unit")
    flow_coefficients_unit: str = meta("mL/min", choices=tuple(FLOW_UNITS),
                                       doc="unit in which eq. 9 (flow_coefficients_mL_min) is read; the paper "
                                       "prints none")
    curve_pairs: float = meta(0.0, doc="electrode pairs the polynomial (or a plain CSV without pump_curve.json) "
                              "belongs to: p_pair = P(V) / curve_pairs, any positive number; 0 = not given (a "
                              "pump-curve file gives its own pairs)", lo=0.0, hi=1000.0)
    pressure_scale: float = meta(1.0, doc="factor on the curve's pressure (continuous scaling of the pressure per "
                                 "pair)", lo=0.0, lo_open=True, hi=1e6)
    pressure_per_pair_Pa: float = meta(0.0, "Pa", "if > 0: the pressure per pair at drive.voltage_kV; the curve is "
                                       "scaled to it (instead of pressure_scale)", lo=0.0, hi=1e9)
    extrapolate: str = meta("none", choices=EXTRAPOLATIONS,
                            doc="a drive outside the pump curve's voltage range: 'none' is an error, 'constant' "
                            "holds the nearest row, 'linear' extends the end segment, 'fit' the least-squares "
                            "a V² + b V through the origin on the curve's rows (pressure and flow)")
    characteristic: str = meta("auto", choices=CHARACTERISTICS,
                               doc="'auto': a pump-curve file's Δp–Q characteristic (its Δp(Q) table, else the "
                               "line through Δp₀ and Q₀) limits the flow, the polynomial is an ideal source; "
                               "'characteristic': flow-limited for both (eq. 9 as Q₀); 'ideal': pressure source")
    response: str = meta("", doc="pump_response.json of `ehdflow ring pump-response` (path relative to the case "
                         "file); default: the one beside the pump-curve file, if any")
    response_time_ms: float = meta(-1.0, "ms", "FALLBACK first-order response time of the pump, used only "
                                   "without a pump response file (e.g. ε₀ε_r/σ); −1 = not given", lo=-1.0)
    internal_resistance_Pa_s_m3: float = meta(0.0, "Pa·s/m³", "extra hydraulic resistance of the pump in series "
                                              "with the slug (delivered p = source p − R·Q); 0 = none", lo=0.0)


@dataclass(frozen=True)
class DriveSection:
    """Square-wave drive and the drive circuit's limits."""

    voltage_kV: float = meta(unit="kV", doc="drive amplitude (at most max_voltage_kV)", lo=0.0)
    frequency_Hz: float = meta(unit="Hz", doc="drive frequency", lo=0.0, lo_open=True)
    duty: float = meta(doc="fraction of each period the pumps are on", lo=0.0, hi=1.0)
    max_frequency_Hz: float = meta(unit="Hz", doc="highest switching frequency of the circuit ...", lo=0.0,
                                   lo_open=True)
    max_frequency_voltage_kV: float = meta(unit="kV", doc="... reached at this voltage", lo=0.0, lo_open=True)
    max_voltage_kV: float = meta(unit="kV", doc="highest voltage the electrode gap withstands", lo=0.0,
                                 lo_open=True)
    strict_limits: bool = meta(False, doc="beyond the circuit limit: true raises, false warns")


@dataclass(frozen=True)
class SimulationSection:
    """Integration settings."""

    duration_s: float = meta(10.0, "s", "simulated time", lo=0.0, lo_open=True)
    rtol: float = meta(1e-7, doc="relative tolerance of the ODE integrator", lo=1e-13, hi=1e-2)
    atol: float = meta(1e-10, doc="absolute tolerance of the ODE integrator", lo=1e-15, hi=1e-2)
    output_rate_Hz: float = meta(200.0, "Hz", "samples per second in the results", lo=1.0, hi=1e5)
    gravity_m_s2: float = meta(9.81, "m/s²", "gravitational acceleration g", lo=0.0)


@dataclass(frozen=True)
class MechanismsSection:
    """Optional mechanisms, each off by default (docs/ring_model.md: each is a hypothesis to test)."""

    pump_decay: bool = meta(False, doc="HYPOTHESIS: the pump's output decays while it delivers and recovers "
                            "while it is off (first-order, the times and floor below)")
    pump_decay_time_s: float = meta(1.0, "s", "time constant of the decay while the pump delivers", lo=0.0,
                                    lo_open=True)
    pump_recovery_time_s: float = meta(1.0, "s", "time constant of the recovery while the pump is off", lo=0.0,
                                       lo_open=True)
    pump_decay_floor: float = meta(0.5, doc="fraction of the output left after a long DC drive", lo=0.0, hi=1.0)
    electrode_arc_positions: bool = meta(False, doc="place each pump's electrode arc at its own centre below "
                                         "(layout = 'arc'); off: both arcs centred on the ring's mark")
    outer_arc_centre_deg: float = meta(0.0, "deg", "centre of the outer pump's arc from the ring's mark",
                                       lo=-360.0, hi=360.0)
    inner_arc_centre_deg: float = meta(0.0, "deg", "centre of the inner pump's arc from the ring's mark",
                                       lo=-360.0, hi=360.0)
    normal_force_acceleration: bool = meta(False, doc="rolling resistance from the normal force including the "
                                           "slug's vertical acceleration (off: the weight (m1 + m2) g)")


@dataclass(frozen=True)
class ClassifierSection:
    """Thresholds of the motion classifier and the target of the arrival time (every study's JSON)."""

    window_periods: float = meta(5.0, doc="drive periods at the end of a run that are classified", lo=1.0,
                                 hi=1000.0)
    roll_speed_rad_s: float = meta(0.1, "rad/s", "net speed from which the ring rolls (below: creep or sway)",
                                   lo=0.0, lo_open=True)
    creep_speed_rad_s: float = meta(0.002, "rad/s", "net speed below which a ring without visible sway is "
                                    "stuck (at most roll_speed_rad_s)", lo=0.0)
    visible_sway_deg: float = meta(0.5, "deg", "peak-to-peak ring rocking about its drift that counts as a "
                                   "visible sway", lo=0.0, lo_open=True)
    target_speed_rad_s: float = meta(0.8, "rad/s", "speed whose first arrival is reported (Fig. 9c: 0.8 rad/s)",
                                     lo=0.0, lo_open=True)


ROBOT_SECTIONS = {
    "ring": RingSection,
    "liquid": RingLiquidSection,
    "channel": ChannelSection,
    "electrodes": ElectrodesSection,
    "pump": RingPumpSection,
    "drive": DriveSection,
    "simulation": SimulationSection,
    "mechanisms": MechanismsSection,
    "classifier": ClassifierSection,
}


@dataclass(frozen=True)
class IdentifySection:
    """``ehdflow ring identify``: the robot to start from, the sampled search and its runs."""

    robot: str = meta("paper_robot.toml", doc="robot case file the unknowns are sampled around (path relative "
                      "to the identify file)")
    samples: int = meta(1000, doc="parameter sets drawn (Latin hypercube over [unknowns])", lo=1, hi=1_000_000)
    seed: int = meta(1, doc="seed of the sampler", lo=0)
    duration_s: float = meta(6.0, "s", "simulated time of each drive", lo=0.1, hi=1000.0)
    rtol: float = meta(1e-5, doc="relative tolerance of the integrator in the search", lo=1e-12, hi=1e-2)
    output_rate_Hz: float = meta(100.0, "Hz", "samples per second of each run", lo=10.0, hi=1e4)
    method: str = meta("auto", choices=("auto", "fast", "RK45", "LSODA"),
                       doc="integrator: 'fast' (rom.integrate, RK45's method on plain floats), SciPy's 'RK45' or "
                           "'LSODA', or 'auto' (LSODA where a flow-limited pump makes the ODE stiff, else 'fast')")


@dataclass(frozen=True)
class ClaimsSection:
    """The paper's claims about the robot, each with its tolerance; ``check_*`` leaves one out."""

    voltage_kV: float = meta(4.5, "kV", "drive of the duty sweep, sway and steady-speed claims (Fig. 9)", lo=0.0,
                             lo_open=True)
    frequency_Hz: float = meta(5.0, "Hz", "drive frequency of every claim", lo=0.0, lo_open=True)
    duty_first: float = meta(0.5, doc="first duty of the sweep that finds the peak", lo=0.0, hi=1.0)
    duty_last: float = meta(0.9, doc="last duty of the sweep", lo=0.0, hi=1.0)
    duty_points: int = meta(5, doc="duties of the sweep", lo=2, hi=101)
    check_peak: bool = meta(True, doc="Fig. 9a: the fastest duty and the fall after it")
    peak_duty: float = meta(0.7, doc="duty of the fastest rolling", lo=0.0, hi=1.0)
    peak_duty_tolerance: float = meta(0.1, doc="accepted distance from peak_duty", lo=0.0, hi=1.0)
    fall_after_peak_min: float = meta(0.1, doc="the last duty's speed at least this fraction below the peak",
                                      lo=0.0, hi=1.0)
    peak_speed_fraction: float = meta(0.5, doc="the fastest duty must roll (regime 'roll') at least this fraction "
                                      "of steady_speed_rad_s (the paper's 0.8 rad/s at the 70 % peak, Fig. 9c): "
                                      "0.5 asks 0.4 rad/s", lo=0.0, hi=1.0)
    check_sway: bool = meta(True, doc="Fig. 9b: visible sway (regime 'sway') at sway_duty")
    sway_duty: float = meta(0.5, doc="duty of the sway claim", lo=0.0, hi=1.0)
    sway_min_deg: float = meta(0.5, "deg", "smallest peak-to-peak ring rocking accepted as the visible sway",
                               lo=0.0, lo_open=True)
    check_steady: bool = meta(True, doc="Fig. 9c: settled speed at steady_duty")
    steady_duty: float = meta(0.7, doc="duty of the steady-speed and response claims", lo=0.0, hi=1.0)
    steady_speed_rad_s: float = meta(0.8, "rad/s", "claimed steady angular velocity", lo=0.0, lo_open=True)
    steady_speed_tolerance_rad_s: float = meta(0.2, "rad/s", "accepted distance from the claimed speed", lo=0.0)
    check_response: bool = meta(True, doc="Fig. 9c: time to 90 % of the steady speed")
    time_to_90pct_max_s: float = meta(1.0, "s", "claimed response time (90 % of the steady speed)", lo=0.0,
                                      lo_open=True)
    check_continuous: bool = meta(True, doc="video S3: continuous forward rolling")
    continuous_voltage_kV: float = meta(5.5, "kV", "drive of the continuous-rolling claim", lo=0.0, lo_open=True)
    continuous_duty: float = meta(0.7, doc="duty of the continuous-rolling claim", lo=0.0, hi=1.0)
    check_fill: bool = meta(True, doc="Fig. 7 (a separate static set-up): the best fill volume")
    fill_voltage_kV: float = meta(5.0, "kV", "voltage of the static fill comparison", lo=0.0, lo_open=True)
    fill_best_mL: float = meta(1.2, "mL", "the volume that must lift the slug's centre of mass highest", lo=0.0,
                               lo_open=True)
    fill_others_mL: tuple = meta((0.9, 1.5), "mL", "the volumes it must beat")


IDENTIFY_SECTIONS = {"identify": IdentifySection, "claims": ClaimsSection}


def check_key(section: str, key: str, value):
    """Check ``value`` as ``section.key`` of a robot case file; return it coerced (file units)."""
    return _check_key(ROBOT_SECTIONS[section], section, key, value)
