"""Feasibility of the paper's robot claims: cheap screens, then a sampled search over the unknowns.

An identify file (``cases/ring/identify_paper.toml``) names a robot case,
the claims with their tolerances (``[claims]``, ehdflow.config.ring.ClaimsSection)
and the unknowns with their ranges (``[unknowns]``)::

    [unknowns]
    "ring.rolling_resistance_coefficient" = {range = [3e-4, 1e-2], log = true}
    "electrodes.layout" = {choices = ["uniform", "arc"]}
    "pump.pressure_scale" = {range = [0.5, 20], log = true}

An unknown is any number (or choice) of the robot case file, in its file
units, plus two derived ones: ``pump.pressure_scale`` multiplies both
coefficients of eq. 8 (a continuous pressure per pair), and
``ring.radius_scale`` multiplies both radii by s and J1 by s^2 (applied after
the other unknowns). Samples are a Latin hypercube (log-uniform where
``log = true``). Each sample is checked like a case file; one that fails
(e.g. a channel taller than the ring) is counted as invalid.

Per sample, first the analytic screens (no simulation):

* break-away: the slug lifted to 90 deg, m2 g r, must beat the break-away
  torque, else the ring never moves and the dynamic claims fail unsimulated;
* momentum bound (response claim): reaching 90 % of the slowest accepted
  steady speed w within t needs a net torque T with T t >= 0.9 w I_min,
  I_min = J1 + (m1 + m2) R1^2 - m2 R1 r (the held-slug inertia at psi = 0);
  T <= min(D p_max A R2, m2 g r) - k1 R1 (m1 + m2) g (the mean pump torque
  over a period, or the slug at 90 deg). An estimate for a quasi-steady slug:
  the search reports how often the simulation contradicts it;
* kinematic flow bound: rolling at w with the slug held needs the relative
  flow A R2 w; the ratio to the pump curve's free flow at the drive voltage;
* over-the-top ratio: DC pump pressure / the largest head 2 rho g R2 sin(beta)
  (> 1: the pump can push the slug over the top).

Then the runs (rom.dynamics.simulate, classified by rom.metrics): the duty
sweep at the claims' voltage (which holds the sway and steady duties when
they lie on its grid), the continuous-rolling drive, and the static fill
comparison. Each claim gives ok, its value and a violation (0 when met,
else the distance past its tolerance in units of the tolerance).

``run_identify`` runs the samples through ehdflow.sweep (parallel, cached
per sample, resumable, with progress; a sample's cache key holds the sha256
of every pump file it reads, so a pump curve rewritten at the same path is
recomputed, not reused) and writes ``identify.json`` (per-claim
feasible fraction, the joint fraction, the best compromise, the conflicting
pairs of claims and the unknowns that separate them), ``samples.csv`` (every
sample, unknowns in file units, each claim's verdict and value) and
``accepted.csv`` (the samples that meet every checked claim).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ehdflow.config.files import read_toml
from ehdflow.config.ring import IDENTIFY_SECTIONS, ROBOT_SECTIONS, ClaimsSection, check_key
from ehdflow.config.schema import build_section, section_dict
from ehdflow.config.units import KV, ML, ML_PER_MIN
from ehdflow.errors import CaseError

CLAIMS = ("peak", "sway", "steady", "response", "continuous", "fill")
DERIVED = {"pump.pressure_scale", "ring.radius_scale"}
DERIVED_RANGE = (1e-3, 1e3)
#: two claims conflict when they are met together this much less often than if they were independent ...
CONFLICT_RATIO = 0.25
#: the fallback response time of the pump, used only where no pump response file is read (rom.pump)
RESPONSE_TIME = "pump.response_time_ms"
#: ... and independence would have them together at least this many times (else too few samples to tell)
MIN_EXPECTED = 3.0


@dataclass(frozen=True)
class Unknown:
    """One sampled unknown: a case-file key (file units) and its range, log-scaled or a list of choices."""

    key: str
    lo: float = math.nan
    hi: float = math.nan
    log: bool = False
    choices: tuple = ()

    def value(self, u: float):
        """The value at the unit-interval coordinate u."""
        if self.choices:
            return self.choices[min(int(u * len(self.choices)), len(self.choices) - 1)]
        if self.log:
            return float(math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + u * (self.hi - self.lo))


@dataclass(frozen=True)
class IdentifySpec:
    """A parsed identify file: the robot (raw TOML and its folder), the search settings, claims, unknowns."""

    robot_raw: dict
    robot_dir: str
    search: object          # IdentifySection
    claims: ClaimsSection
    unknowns: tuple
    source: str = ""


def _check_value(key: str, value, where: str):
    if key in DERIVED:
        if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                and DERIVED_RANGE[0] <= value <= DERIVED_RANGE[1]):
            raise CaseError(where, value, f"a number in [{DERIVED_RANGE[0]:g}, {DERIVED_RANGE[1]:g}]")
        return value
    section, name = key.split(".", 1)
    try:
        return check_key(section, name, value)
    except CaseError as exc:
        raise CaseError(where, value, exc.allowed, hint=f"as {key}") from None


def parse_unknown(key: str, table) -> Unknown:
    """``[unknowns]`` entry -> Unknown (each bound checked like the case-file key)."""
    where = f"unknowns.{key}"
    if key not in DERIVED:
        parts = key.split(".")
        if len(parts) != 2 or parts[0] not in ROBOT_SECTIONS or \
                parts[1] not in {f.name for f in fields(ROBOT_SECTIONS[parts[0]])}:
            raise CaseError(where, table, "a robot case key 'section.key' or one of " + ", ".join(sorted(DERIVED)))
    if not isinstance(table, dict) or set(table) - {"range", "log", "choices"} or \
            (("range" in table) == ("choices" in table)):
        raise CaseError(where, table, "{range = [lo, hi], log = false} or {choices = [...]}")
    if "choices" in table:
        choices = table["choices"]
        if not isinstance(choices, list) or not choices:
            raise CaseError(where + ".choices", choices, "a non-empty list")
        return Unknown(key, choices=tuple(_check_value(key, c, where + ".choices") for c in choices))
    rng, log = table["range"], table.get("log", False)
    if not (isinstance(rng, list) and len(rng) == 2):
        raise CaseError(where + ".range", rng, "a list [lo, hi]")
    lo, hi = (_check_value(key, x, where + ".range") for x in rng)
    if isinstance(lo, bool) or not isinstance(lo, (int, float)) or not lo <= hi:
        raise CaseError(where + ".range", rng, "two numbers, lo <= hi")
    if not isinstance(log, bool) or (log and lo <= 0):
        raise CaseError(where + ".log", log, "true or false (true needs lo > 0)")
    return Unknown(key, float(lo), float(hi), log)


def spec_from_dict(raw: dict, base_dir=".", source: str = "") -> IdentifySpec:
    """IdentifySpec from a TOML-like dict (``[identify] [claims] [unknowns]``)."""
    unknown = [k for k in raw if k not in (*IDENTIFY_SECTIONS, "unknowns")]
    if unknown:
        raise CaseError(unknown[0], raw[unknown[0]], "one of identify, claims, unknowns", hint="unknown section")
    search = build_section(IDENTIFY_SECTIONS["identify"], "identify", raw.get("identify", {}))
    claims = build_section(ClaimsSection, "claims", raw.get("claims", {}))
    if claims.duty_first > claims.duty_last:
        raise CaseError("claims.duty_first", claims.duty_first, f"at most claims.duty_last = {claims.duty_last}")
    table = raw.get("unknowns", {})
    if not isinstance(table, dict):
        raise CaseError("unknowns", table, "a TOML table [unknowns]")
    unknowns = tuple(parse_unknown(k, v) for k, v in table.items())
    robot = Path(search.robot)
    if not robot.is_absolute():
        robot = Path(base_dir) / robot
    robot = robot.resolve()   # the cache key holds the folder: the same wherever the command runs from
    robot_raw = read_toml(robot, "identify.robot")
    named = (robot_raw.get("pump") or {}).get("response") or ("pump.response" in table and "(sampled)")
    if RESPONSE_TIME in table and named:
        raise CaseError(f"unknowns.{RESPONSE_TIME}", table[RESPONSE_TIME],
                        f"unset when the robot names a pump response file (pump.response = {named!r})",
                        hint="the file's τ_on, τ_off replace the fallback response time in every sample: "
                             "sample the one or the other")
    return IdentifySpec(robot_raw, str(robot.parent), search, claims, unknowns, source)


def load_spec(path) -> IdentifySpec:
    """Read an identify file."""
    path = Path(path)
    return spec_from_dict(read_toml(path, "identify"), base_dir=path.parent, source=str(path))


# ---------------------------------------------------------------- samples


def draw(spec: IdentifySpec, n: int | None = None) -> list:
    """``n`` samples {unknown key: value (file units)} from a Latin hypercube of seed ``spec.search.seed``."""
    from scipy.stats import qmc

    n = spec.search.samples if n is None else n
    if not spec.unknowns:
        return [{} for _ in range(n)]
    u = qmc.LatinHypercube(d=len(spec.unknowns), seed=spec.search.seed).random(n)
    return [{k.key: k.value(float(x)) for k, x in zip(spec.unknowns, row)} for row in u]


def robot_dict(base: dict, values: dict) -> dict:
    """The robot's raw case dict with the sample's values put in (derived unknowns applied last)."""
    raw = copy.deepcopy(base)
    for key, v in values.items():
        if key in DERIVED:
            continue
        section, name = key.split(".", 1)
        raw.setdefault(section, {})[name] = v
    scale = values.get("pump.pressure_scale")
    if scale is not None:
        pump = raw.setdefault("pump", {})
        if pump.get("source", "polynomial") != "polynomial":   # a pump-curve file: the [pump] key scales it
            if pump.get("pressure_per_pair_Pa", 0):
                raise CaseError("unknowns.pump.pressure_scale", scale, "a robot without pump.pressure_per_pair_Pa")
            pump["pressure_scale"] = pump.get("pressure_scale", 1.0) * scale
        else:
            from ehdflow.config.paper import PAPER_EQ8

            a, b = pump.get("pressure_coefficients_Pa", PAPER_EQ8)
            pump["pressure_coefficients_Pa"] = [a * scale, b * scale]
    s = values.get("ring.radius_scale")
    if s is not None:
        ring = raw.setdefault("ring", {})
        for k in ("outer_radius_mm", "inner_radius_mm"):
            if k in ring:
                ring[k] = ring[k] * s
        if "inertia_g_cm2" in ring:
            ring["inertia_g_cm2"] = ring["inertia_g_cm2"] * s * s
    return raw


# ---------------------------------------------------------------- one sample


def screens(params, claims) -> dict:
    """The analytic screens of one parameter set (module docstring)."""
    from rom.dynamics import RingModel
    from rom.slug import slug_geometry

    m = RingModel.from_params(params)
    slug = slug_geometry(params)
    v = claims.voltage_kV * KV
    n_max = max(m.wetted_pairs(x) for x in np.linspace(-math.pi, math.pi, 73))
    p_max = params.pump.curve.pressure_per_pair(v) * n_max
    m2gr = m.slug_mass * m.gravity * m.com_radius
    torque = min(claims.steady_duty * p_max * m.area * m.channel_radius, m2gr) - m.rolling_torque
    w = max(claims.steady_speed_rad_s - claims.steady_speed_tolerance_rad_s, 1e-3)
    i_min = m.ring_inertia_contact + m.slug_mass * m.outer_radius**2 - m.a
    needed = 0.9 * w * i_min / claims.time_to_90pct_max_s
    try:
        q_pump = params.pump.curve.flow_rate(v)
    except CaseError:
        q_pump = math.nan
    q_needed = m.area * m.channel_radius * claims.steady_speed_rad_s
    head = params.liquid.density * m.gravity * slug.head_factor
    return {"breakaway_possible": bool(m2gr > m.breakaway_torque),
            "momentum_ratio": float(torque / needed), "momentum_ok": bool(torque >= needed),
            "flow_needed_mL_min": q_needed / ML_PER_MIN,
            "pump_flow_mL_min": q_pump / ML_PER_MIN if math.isfinite(q_pump) else None,
            "flow_ratio": float(q_needed / q_pump) if q_pump and math.isfinite(q_pump) else None,
            "over_the_top_ratio": float(p_max / head) if head > 0 else math.inf}


def _duties(claims) -> list:
    return [float(x) for x in np.round(np.linspace(claims.duty_first, claims.duty_last, claims.duty_points), 12)]


def _runs_needed(claims) -> list:
    """(label, voltage [V], duty) of every simulation the checked claims need."""
    v = claims.voltage_kV * KV
    runs = []
    if claims.check_peak:
        runs += [(f"duty_{d:g}", v, d) for d in _duties(claims)]
    if claims.check_sway:
        runs.append((f"duty_{claims.sway_duty:g}", v, claims.sway_duty))
    if claims.check_steady or claims.check_response:
        runs.append((f"duty_{claims.steady_duty:g}", v, claims.steady_duty))
    if claims.check_continuous:
        runs.append(("continuous", claims.continuous_voltage_kV * KV, claims.continuous_duty))
    out, seen = [], set()
    for r in runs:
        if r[0] not in seen:
            seen.add(r[0])
            out.append(r)
    return out


def claim_voltages(claims) -> dict:
    """{claims key: (voltage [kV], what needs it)} of every drive voltage the checked claims and the screens use."""
    c = claims
    uses = ["screens"] + [n for n in ("peak", "sway", "steady", "response") if getattr(c, f"check_{n}")]
    out = {"claims.voltage_kV": (c.voltage_kV, ", ".join(uses))}
    if c.check_continuous:
        out["claims.continuous_voltage_kV"] = (c.continuous_voltage_kV, "continuous")
    if c.check_fill:
        out["claims.fill_voltage_kV"] = (c.fill_voltage_kV, "fill")
    return out


def check_claim_voltages(params, claims) -> None:
    """CaseError naming the claims' voltages a pump curve cannot give (above its last row without
    ``pump.extrapolate``), the curve's range and what needs each voltage; nothing for a curve without a range
    (eq. 8) or one that may be extrapolated."""
    curve = params.pump.curve
    check = getattr(curve, "check_voltage", None)
    if check is None:
        return
    bad = []
    for key, (v, what) in claim_voltages(claims).items():
        try:
            check(v * KV)
        except CaseError:
            bad.append(f"{key} = {v:g} kV ({what})")
    if bad:
        lo, hi = curve.voltage_range
        raise CaseError("identify claim voltages", "; ".join(bad),
                        f"voltages within the pump curve's range 0-{hi / KV:g} kV (rows {lo / KV:g}-{hi / KV:g} kV, "
                        f"{curve.source})",
                        hint="extend the pump curve, set pump.extrapolate = 'constant', 'linear' or 'fit' in the "
                             "robot, lower those claims' voltages or leave the claims out (claims.check_*)")


def _verdict(ok: bool, value, violation: float) -> dict:
    return {"ok": bool(ok), "value": value, "violation": 0.0 if ok else float(max(violation, 1e-12))}


def fill_claim(params, claims) -> dict:
    """Fig. 7: the static lift of fill_best_mL beats fill_others_mL at fill_voltage_kV."""
    from rom.statics import static_lift

    v = claims.fill_voltage_kV * KV
    lifts = {}
    for vol in (claims.fill_best_mL, *claims.fill_others_mL):
        try:
            s = static_lift(params.with_volume(vol * ML), v)
            lifts[vol] = s.lift_height if math.isfinite(s.lift_height) else math.inf
        except CaseError:   # the slug would fill the ring
            lifts[vol] = -math.inf
    best = max(lifts, key=lambda k: lifts[k])
    lb = lifts[claims.fill_best_mL]
    other = max(lifts[k] for k in claims.fill_others_mL)
    ok = best == claims.fill_best_mL and lb > other
    violation = 1.0 if not (math.isfinite(lb) and math.isfinite(other) and other > 0) else (other - lb) / other
    return _verdict(ok, best, violation)


def peak_claim(sweep: list, claims) -> dict:
    """Fig. 9a on the duty sweep's run summaries ``sweep`` (one per ``_duties(claims)``): the fastest duty within
    peak_duty ± peak_duty_tolerance, the last duty at least fall_after_peak_min slower, and the fastest duty
    rolling (regime 'roll') at no less than peak_speed_fraction × steady_speed_rad_s (a creep of a few 0.01 rad/s
    with a maximum at 70 % is no peak of rolling)."""
    c = claims
    duties = _duties(c)
    speeds = [r["steady_angular_velocity_rad_s"] for r in sweep]
    k = int(np.argmax(speeds))
    fall = (speeds[k] - speeds[-1]) / speeds[k] if speeds[k] > 0 else 0.0
    off = abs(duties[k] - c.peak_duty)
    need = c.peak_speed_fraction * c.steady_speed_rad_s
    rolls = sweep[k]["regime"] == "roll" and speeds[k] >= need
    ok = speeds[k] > 0 and off <= c.peak_duty_tolerance + 1e-9 and fall >= c.fall_after_peak_min and rolls
    viol = (max(0.0, off - c.peak_duty_tolerance) / max(c.peak_duty_tolerance, 1e-3)
            + max(0.0, c.fall_after_peak_min - fall) / max(c.fall_after_peak_min, 1e-3)
            + (0.0 if rolls else max(0.0, need - speeds[k]) / max(need, 1e-3) + (sweep[k]["regime"] != "roll")))
    return _verdict(ok, {"best_duty": duties[k], "fall_after_peak_fraction": fall, "speed_rad_s": speeds[k],
                         "regime": sweep[k]["regime"], "speed_min_rad_s": need}, viol)


def evaluate(raw: dict, base_dir: str, claims: ClaimsSection, duration: float, rtol: float,
             output_rate: float = 100.0, method: str = "auto") -> dict:
    """Screens, runs and claim verdicts of one robot (raw case dict)."""
    import warnings

    from rom.drive import DriveLimitWarning
    from rom.dynamics import PumpFlowWarning, RingModel, simulate
    from rom.metrics import classify
    from rom.params import params_from_dict

    try:
        params = params_from_dict(raw, base_dir=base_dir)
        check_claim_voltages(params, claims)
        scr = screens(params, claims)
    except CaseError as exc:
        return {"valid": False, "error": str(exc), "claims": {c: _verdict(False, None, 1.0) for c in CLAIMS}}
    verdicts, runs = {}, {}
    if scr["breakaway_possible"]:
        m = RingModel.from_params(params)
        for label, v, d in _runs_needed(claims):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", DriveLimitWarning)
                    warnings.simplefilter("ignore", PumpFlowWarning)   # the kinematic flow screen reports it
                    res = simulate(m, v, claims.frequency_Hz, d, duration, rtol=rtol,
                                   atol=params.simulation.atol, output_rate=output_rate, method=method,
                                   drive=params.with_drive(voltage=v, frequency=claims.frequency_Hz, duty=d).drive)
            except CaseError as exc:   # a drive the robot's circuit or electrodes cannot take
                return {"valid": False, "error": str(exc), "screens": scr,
                        "claims": {c: _verdict(False, None, 1.0) for c in CLAIMS}}
            runs[label] = classify(res, params.classifier).summary()
    c = claims
    stuck = {"regime": "stuck", "steady_angular_velocity_rad_s": 0.0, "sway_peak_to_peak_deg": 0.0,
             "time_to_90pct_s": None, "settled": True}

    def run(label):
        return runs.get(label, stuck)

    if c.check_peak:
        verdicts["peak"] = peak_claim([run(f"duty_{d:g}") for d in _duties(c)], c)
    if c.check_sway:
        r = run(f"duty_{c.sway_duty:g}")
        sway = r["sway_peak_to_peak_deg"]
        ok = r["regime"] == "sway" and sway >= c.sway_min_deg
        viol = max(0.0, (c.sway_min_deg - sway) / c.sway_min_deg)
        if r["regime"] == "roll":
            viol += abs(r["steady_angular_velocity_rad_s"]) / params.classifier.roll_speed
        verdicts["sway"] = _verdict(ok, {"regime": r["regime"], "sway_deg": sway}, viol)
    if c.check_steady:
        r = run(f"duty_{c.steady_duty:g}")
        w = r["steady_angular_velocity_rad_s"]
        off = abs(w - c.steady_speed_rad_s)
        ok = off <= c.steady_speed_tolerance_rad_s and r["settled"]
        viol = max(0.0, off - c.steady_speed_tolerance_rad_s) / max(c.steady_speed_tolerance_rad_s, 1e-3) \
            + (0.0 if r["settled"] else 0.1)
        verdicts["steady"] = _verdict(ok, {"angular_velocity_rad_s": w, "settled": r["settled"]}, viol)
    if c.check_response:
        r = run(f"duty_{c.steady_duty:g}")
        t90 = r["time_to_90pct_s"]
        ok = r["regime"] == "roll" and r["settled"] and t90 is not None and t90 <= c.time_to_90pct_max_s
        viol = ((duration if t90 is None else t90) - c.time_to_90pct_max_s) / c.time_to_90pct_max_s
        if r["regime"] != "roll" or not r["settled"]:
            viol = max(viol, 0.0) + 1.0
        verdicts["response"] = _verdict(ok, {"time_to_90pct_s": t90}, viol)
    if c.check_continuous:
        r = run("continuous")
        w = r["steady_angular_velocity_rad_s"]
        ok = r["regime"] == "roll" and w > 0
        verdicts["continuous"] = _verdict(ok, {"regime": r["regime"], "angular_velocity_rad_s": w},
                                          max(0.0, 1.0 - w / params.classifier.roll_speed))
    if c.check_fill:
        verdicts["fill"] = fill_claim(params, c)
    from rom.pump_report import response_summary

    return {"valid": True, "screens": scr, "claims": verdicts, "runs": runs,
            "pump_response": response_summary(params)["pump_response"]}


def pump_files(raw: dict, base_dir: str, memo: dict | None = None) -> dict:
    """{file: sha256 or None (absent)} of every pump file the robot ``raw`` reads (``rom.pump.pump_inputs``:
    the curve of ``pump.table``, the files beside it, ``pump.response``; relative paths from ``base_dir`` as
    ``rom.params`` resolves them); {} for a polynomial pump, which reads none."""
    from rom.pump import pump_input_digests

    pump = raw.get("pump") or {}
    if pump.get("source", "polynomial") != "table" or not pump.get("table"):
        return {}

    def at(p):
        p = Path(p)
        return p if p.is_absolute() else Path(base_dir) / p

    return pump_input_digests(at(pump["table"]), at(pump["response"]) if pump.get("response") else None, memo)


def identify_worker(payload: dict, cache_dir: str) -> dict:
    """ehdflow.sweep worker: one sample (payload: raw, base_dir, claims, duration_s, rtol, output_rate_Hz,
    pump_files). A pump file whose content is not the one the task was keyed by (it changed after the tasks
    were made) fails the sample rather than storing a result under the wrong key."""
    claims = build_section(ClaimsSection, "claims", payload["claims"])
    out = evaluate(payload["raw"], payload["base_dir"], claims, payload["duration_s"], payload["rtol"],
                   payload["output_rate_Hz"], payload.get("method", "auto"))
    expected = payload.get("pump_files", {})
    now = pump_files(payload["raw"], payload["base_dir"])
    if now != expected:
        changed = sorted(f for f in set(now) | set(expected) if now.get(f) != expected.get(f))
        raise CaseError("pump file", ", ".join(changed), "unchanged while identify runs",
                        hint="it was rewritten during the run; run identify again")
    out["values"] = payload["values"]
    return out


# ---------------------------------------------------------------- the search


def _claims_dict(claims) -> dict:
    d = section_dict(claims)
    d["fill_others_mL"] = list(d["fill_others_mL"])
    return d


def tasks_for(spec: IdentifySpec, samples: list):
    """One ehdflow.sweep Task per sample, keyed by the robot dict, the content (sha256) of every pump file it
    reads (``pump_files``: the dict names a file by its path only, so a curve rewritten in place must change
    the key of exactly the samples that read it), the claims and the run settings."""
    from ehdflow._version import __version__
    from ehdflow.sweep import Task, task_key

    s = spec.search
    claims = _claims_dict(spec.claims)
    tasks, memo = [], {}
    for i, values in enumerate(samples):
        raw = robot_dict(spec.robot_raw, values)
        files = pump_files(raw, spec.robot_dir, memo)
        payload = {"raw": raw, "base_dir": spec.robot_dir, "claims": claims, "duration_s": s.duration_s,
                   "rtol": s.rtol, "output_rate_Hz": s.output_rate_Hz, "method": s.method, "values": values,
                   "pump_files": files}
        key = task_key("ring-identify", __version__, raw, spec.robot_dir, claims, s.duration_s, s.rtol,
                       s.output_rate_Hz, s.method, *((files,) if files else ()))  # polynomial: keys as before
        tasks.append(Task(key, f"sample {i}", payload))
    return tasks


def checked_claims(claims) -> list:
    return [c for c in CLAIMS if getattr(claims, f"check_{c}")]


def analyse(results: list, spec: IdentifySpec) -> dict:
    """Feasible fractions, joint fraction, best compromise and conflicts of evaluated samples."""
    names = checked_claims(spec.claims)
    valid = [r for r in results if r.get("valid")]
    n = len(valid)
    ok = {c: np.array([bool(r["claims"][c]["ok"]) for r in valid], dtype=bool) for c in names}
    joint = np.ones(n, dtype=bool)
    for c in names:
        joint &= ok[c]
    frac = {c: (float(ok[c].mean()) if n else 0.0) for c in names}
    out = {"samples": len(results), "valid_samples": n, "invalid_samples": len(results) - n,
           "invalid_reasons": invalid_reasons(results),
           "claims_checked": names, "feasible_fraction": frac,
           "feasible_count": {c: int(ok[c].sum()) for c in names},
           "joint_fraction": float(joint.mean()) if n else 0.0, "joint_count": int(joint.sum())}
    if n:
        met = np.array([sum(r["claims"][c]["ok"] for c in names) for r in valid])
        viol = np.array([sum(r["claims"][c]["violation"] for c in names) for r in valid])
        best = int(np.lexsort((viol, -met))[0])
        b = valid[best]
        out["best_compromise"] = {"values": b["values"], "claims_met": int(met[best]),
                                  "total_violation": float(viol[best]),
                                  "claims": b["claims"], "screens": b.get("screens")}
    if any(u.key == RESPONSE_TIME for u in spec.unknowns):
        unused = sum(1 for r in valid if str(r.get("pump_response", "")).startswith("file "))
        out["sampled_response_time_unused"] = {
            "samples": unused,
            "note": f"{RESPONSE_TIME} is sampled but {unused} of {n} valid samples read a pump response file "
                    "(beside the pump curve), whose times replace it" if unused else None}
    out["conflicts"] = conflicts(valid, ok, names, spec.unknowns)
    out["never_met_together"] = [[a, b] for i, a in enumerate(names) for b in names[i + 1:]
                                 if ok[a].any() and ok[b].any() and not (ok[a] & ok[b]).any()]
    scr = [r.get("screens", {}) for r in valid]
    if "response" in names and "steady" in names and n:
        contradicted = sum(1 for r, s in zip(valid, scr) if r["claims"]["response"]["ok"]
                           and r["claims"]["steady"]["ok"] and not s["momentum_ok"])
        out["screens"] = {"breakaway_impossible": sum(1 for s in scr if not s["breakaway_possible"]),
                          "momentum_bound_fails": sum(1 for s in scr if not s["momentum_ok"]),
                          "momentum_bound_contradicted_by_simulation": contradicted,   # steady and response met
                          "median_flow_ratio": _median([s.get("flow_ratio") for s in scr]),
                          "median_over_the_top_ratio": _median([s.get("over_the_top_ratio") for s in scr])}
    return out


#: the most frequent reasons for invalid samples reported in the summary
MAX_REASONS = 5


def invalid_reasons(results: list) -> list:
    """[{"reason": error text, "samples": count}, ...] of the invalid samples, most frequent first (at most
    MAX_REASONS)."""
    from collections import Counter

    counts = Counter(str(r.get("error") or "unknown") for r in results if not r.get("valid"))
    return [{"reason": k, "samples": c} for k, c in counts.most_common(MAX_REASONS)]


def require_valid(summary: dict) -> None:
    """CaseError when no sample is valid (``analyse``'s summary): the search has nothing to say, and the reason
    (the most frequent sample error, e.g. the claims' voltages beyond the pump curve) belongs on the screen, not
    only in the per-sample records."""
    if summary["samples"] and not summary["valid_samples"]:
        top = summary["invalid_reasons"][0]
        raise CaseError("ring identify", f"0 of {summary['samples']} samples valid",
                        "at least one valid sample",
                        hint=f"{top['samples']} of {summary['samples']}: {top['reason']}; every sample's error is "
                             "in samples.csv (column error)")


def _median(xs):
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return float(np.median(xs)) if xs else None


def _coordinate(unknown: Unknown, value) -> float:
    """A sample's value mapped back to [0, 1] (choices: index / (count - 1))."""
    if unknown.choices:
        return unknown.choices.index(value) / max(len(unknown.choices) - 1, 1)
    if unknown.hi == unknown.lo:
        return 0.5
    if unknown.log:
        return (math.log(value) - math.log(unknown.lo)) / (math.log(unknown.hi) - math.log(unknown.lo))
    return (value - unknown.lo) / (unknown.hi - unknown.lo)


def conflicts(valid, ok, names, unknowns) -> list:
    """Pairs of claims met together far less often than independence predicts (or never), and what separates them.

    ``significant`` when independence would have put at least MIN_EXPECTED samples in both.
    """
    n = len(valid)
    out = []
    if not n:
        return out
    coords = {u.key: np.array([_coordinate(u, r["values"][u.key]) for r in valid]) for u in unknowns}
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            na, nb, nab = int(ok[a].sum()), int(ok[b].sum()), int((ok[a] & ok[b]).sum())
            expected = na * nb / n
            if na == 0 or nb == 0 or (nab > 0 and nab >= CONFLICT_RATIO * expected):
                continue
            why = []
            for u in unknowns:
                ca, cb = coords[u.key][ok[a]], coords[u.key][ok[b]]
                sep = float(np.median(ca) - np.median(cb))
                why.append((abs(sep), u, float(np.median(ca)), float(np.median(cb))))
            why.sort(key=lambda x: -x[0])
            out.append({"claims": [a, b], "met_a": na, "met_b": nb, "met_both": nab,
                        "expected_if_independent": expected, "significant": expected >= MIN_EXPECTED,
                        "separated_by": [{"unknown": u.key, "median_for_" + a: _value_at(u, ma),
                                          "median_for_" + b: _value_at(u, mb),
                                          "separation_of_range": s} for s, u, ma, mb in why[:3]]})
    return out


def _value_at(u: Unknown, x: float):
    if u.choices:
        return u.choices[int(round(x * (len(u.choices) - 1)))]
    return u.value(min(max(x, 0.0), 1.0))


def sample_rows(results: list, spec: IdentifySpec) -> list:
    """One CSV row per sample: unknowns (file units), each claim's ok and value, and the screens."""
    names = checked_claims(spec.claims)
    rows = []
    for i, r in enumerate(results):
        row = {"sample": i, "valid": r.get("valid", False), "error": r.get("error") or ""}
        row.update(r.get("values", {}))
        for c in names:
            v = r["claims"][c]
            row[f"{c}_ok"] = v["ok"]
            row[f"{c}_violation"] = v["violation"]
            val = v["value"]
            if isinstance(val, dict):
                for k, x in val.items():
                    row[f"{c}_{k}"] = x
            else:
                row[f"{c}_value"] = val
        for k, x in (r.get("screens") or {}).items():
            row[f"screen_{k}"] = x
        row["all_ok"] = all(r["claims"][c]["ok"] for c in names) and r.get("valid", False)
        rows.append(row)
    return rows


def _csv_text(rows: list, columns=None) -> str:
    from ehdflow.io.tables import rows_csv_text

    if columns is None:
        columns = []
        for r in rows:
            for k in r:
                if k not in columns:
                    columns.append(k)
    return rows_csv_text(rows, columns)


def _toml_value(v) -> str:
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    return json.dumps(str(v))


def robot_toml(raw: dict, base_dir: str, header: str = "") -> str:
    """A robot case file (TOML text) of a raw robot dict; a relative pump table made absolute."""
    lines = [f"# {line}" for line in header.splitlines()]
    for section, table in raw.items():
        lines += ["", f"[{section}]"]
        for key, v in table.items():
            if section == "pump" and key == "table" and v and not Path(v).is_absolute():
                v = str((Path(base_dir) / v).resolve())
            lines.append(f"{key} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


def robot_pump_model(spec: IdentifySpec) -> dict | None:
    """``rom.pump_report.pump_model_summary`` of the robot before sampling (unknowns such as pump.table or
    pump.characteristic may change it per sample); None when that robot does not load on its own."""
    from rom.params import params_from_dict
    from rom.pump_report import pump_model_summary

    try:
        params = params_from_dict(spec.robot_raw, base_dir=spec.robot_dir)
    except CaseError:
        return None
    return {**pump_model_summary(params), "of": "the robot before sampling"}


#: at most this many accepted samples are also written as robot case files
MAX_CASE_FILES = 100


def run_identify(spec: IdentifySpec, out_dir, samples: int | None = None, workers: int | None = None,
                 scheduler=None, progress: bool = True, stream=None, need_valid: bool = True) -> dict:
    """Screens and the sampled search through ehdflow.sweep; writes identify.json, samples.csv, accepted.csv.

    ``need_valid``: after writing them, a CaseError when no sample is valid (``require_valid``)."""
    from ehdflow.io.atomic import write_json_atomic, write_text_atomic
    from ehdflow.sweep import failure_text, run_sweep

    out = Path(out_dir)
    values = draw(spec, samples)
    tasks = tasks_for(spec, values)
    sweep = run_sweep(tasks, identify_worker, out / ".cache", workers=workers, scheduler=scheduler,
                      progress=progress, stream=stream)
    results = []
    for t in tasks:
        if t.key in sweep.results:
            results.append(sweep.results[t.key])
        else:
            err = failure_text(sweep.failures.get(t.key))
            results.append({"valid": False, "error": err, "values": t.payload["values"],
                            "claims": {c: _verdict(False, None, 1.0) for c in CLAIMS}})
    summary = analyse(results, spec)
    summary["pump"] = robot_pump_model(spec)
    unused = summary.get("sampled_response_time_unused") or {}
    if unused.get("samples"):
        import warnings

        warnings.warn(f"ring identify: {unused['note']}", UserWarning, stacklevel=2)
    summary["computed"] = len(sweep.computed)
    summary["cached"] = len(sweep.cached)
    summary["failed"] = len(sweep.failures)
    rows = sample_rows(results, spec)
    columns = list(dict.fromkeys(k for r in rows for k in r))
    write_text_atomic(out / "samples.csv", _csv_text(rows, columns))
    write_text_atomic(out / "accepted.csv", _csv_text([r for r in rows if r["all_ok"]], columns))
    if "best_compromise" in summary:
        b = summary["best_compromise"]
        write_text_atomic(out / "best_compromise.toml", robot_toml(
            robot_dict(spec.robot_raw, b["values"]), spec.robot_dir,
            f"ehdflow ring identify: best compromise ({b['claims_met']} of {len(summary['claims_checked'])} claims)"))
    for r in [r for r in rows if r["all_ok"]][:MAX_CASE_FILES]:
        write_text_atomic(out / "accepted" / f"sample_{r['sample']}.toml", robot_toml(
            robot_dict(spec.robot_raw, results[r["sample"]]["values"]), spec.robot_dir,
            f"ehdflow ring identify: accepted sample {r['sample']} (meets every checked claim)"))
    doc = {"study": "identify", "source": spec.source, "robot_dir": spec.robot_dir,
           "search": section_dict(spec.search), "claims": _claims_dict(spec.claims),
           "unknowns": [u.__dict__ | {"choices": list(u.choices)} for u in spec.unknowns],
           "summary": summary}
    from ehdflow.io.metadata import with_metadata

    config = {k: doc[k] for k in ("source", "robot_dir", "search", "claims", "unknowns")}
    config["samples"] = len(values)
    write_json_atomic(out / "identify.json", with_metadata(doc, config, tool="ehdflow ring identify"))
    if need_valid:
        require_valid(summary)
    return summary
