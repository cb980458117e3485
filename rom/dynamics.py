"""Two-degree-of-freedom Lagrangian model of the rolling ring and its slug.

Generalised coordinates (the paper's theta_1, theta_2):

* ``theta`` [rad], the ring's rotation; rolling without slip, the ring centre
  moves x = R1 theta (theta > 0 rolls forward, +x);
* ``phi`` [rad], the slug centre's angle relative to a mark on the ring.

The slug's absolute angle from the downward vertical (positive on the forward
side) is psi = phi - theta. With the slug a thin arc (CoM radius r, inertia
m2 R2^2 about the ring centre) the Lagrangian is

    T = 1/2 (J1 + m1 R1^2) theta'^2
        + 1/2 m2 [R1^2 theta'^2 + 2 R1 r cos(psi) theta' psi' + R2^2 psi'^2]
    U = -m2 g r cos(psi)        (ring centre at constant height)

so that, with a = m2 R1 r and b = m2 R2^2,

    M = [[J1 + m1 R1^2 + m2 R1^2 + b - 2 a cos psi,  a cos psi - b],
         [a cos psi - b,                             b           ]]

    M q'' = [ a sin(psi) psi'^2 + m2 g r sin psi + Q_theta,
             -m2 g r sin psi + Q_phi ]

with the generalised forces

    Q_theta = -k1 R1 (m1 + m2) g sign(theta') - xi_m1 theta'   (rolling resistance)
    Q_phi   =  p A R2 - c_ch phi'                              (pump, channel flow)

The pump is an internal torque p A R2 between slug and ring (it does work on
the relative coordinate phi only); c_ch phi'^2/2 is the Rayleigh function of
the slug's Poiseuille flow, c_ch = xi 12 eta L A R2^2 / h^2. The pump pressure
p [Pa] lags its target N_wet(phi) p_pair(V) with the response time tau_p.
Rolling resistance is Coulomb-like: the ring sticks when the torque needed to
hold it is below the break-away torque; events catch theta' = 0 and break-away.

Optional mechanisms (``RobotParams.mechanisms`` and ``pump.internal_resistance``),
each off by default; when all are off the right-hand side is the one above,
operation for operation:

* internal pump resistance R: the pump delivers p - R Q, Q = A R2 phi', so
  Q_phi = p A R2 - (c_ch + R (A R2)^2) phi' (a flow-limited source);
* pump decay (a hypothesis): a sixth state h multiplies the pump's target,
  h' = -(h - floor)/tau_decay while the pump delivers, (1 - h)/tau_recovery
  while it is off;
* electrode-arc positions: each pump's arc centred at its own angle;
* normal force with the slug's acceleration: the rolling-resistance torque is
  k1 R1 N with N = (m1 + m2) g + m2 r (sin psi psi'' + cos psi psi'^2) (the
  slug's centre of mass at height -r cos psi), which puts psi'' into the
  theta row; the break-away torque scales with N too.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.integrate import solve_ivp

from ehdflow.config.units import KV, ML_PER_MIN
from rom.drive import check_drive_limits, check_drive_periods, delayed_segments, segments, square_wave
from rom.slug import electrode_half_extents, slug_geometry, wetted_pairs

STUCK = 0
KICK_TIME = 1e-6  # s, event-free step after break-away
#: below this flow relaxation time [s] ``simulate(method="auto")`` integrates with LSODA (stiff), else 'fast'
STIFF_TIME = 1e-5


@dataclass(frozen=True)
class RingModel:
    """SI coefficients of the 2-DOF model, precomputed from RobotParams."""

    outer_radius: float          # R1 [m]
    channel_radius: float        # R2 [m]
    com_radius: float            # r [m]
    slug_mass: float             # m2 [kg]
    ring_inertia_contact: float  # J1 + m1 R1^2 [kg m^2]
    gravity: float               # g [m/s^2]
    rolling_torque: float        # k1 R1 (m1 + m2) g [N m]
    breakaway_torque: float      # static ratio * rolling torque [N m]
    ring_viscous: float          # xi_m1 [N m s]
    channel_damping: float       # c_ch [N m s]
    area: float                  # A [m^2]
    pump_time: float             # tau_p [s]
    half_angle: float            # slug half-angle beta [rad]
    pairs: tuple                 # (outer, inner) pair counts
    half_extents: tuple          # electrode arc half-angles [rad]
    curve: object = field(repr=False, default=None)
    pump_resistance: float = 0.0  # R [Pa s/m^3], pump internal resistance (0: ideal pressure source)
    decay: tuple = ()            # (tau_decay [s], tau_recovery [s], floor) of the pump decay; () = off
    arc_centres: tuple = None    # (outer, inner) electrode-arc centres [rad]; None = both on the mark
    normal_force: bool = False   # rolling resistance from N including the slug's vertical acceleration
    total_mass: float = 0.0      # m1 + m2 [kg] (for the normal force)
    pair_resistance: float = 0.0  # r [Pa s/m^3] per wetted pair: the pump's linear characteristic at this voltage
    pair_loss: object = field(repr=False, default=None)  # Q [m^3/s] -> loss [Pa] per wetted pair (Δp(Q) table)
    pump_delays: tuple = (0.0, 0.0)  # dead times [s] of the pump after a switch-on and a switch-off

    @classmethod
    def from_params(cls, params, **overrides) -> "RingModel":
        """Build the model from RobotParams; keyword overrides replace fields."""
        slug = slug_geometry(params)
        ring, g = params.ring, params.simulation.gravity
        r2 = ring.inner_radius
        tau_roll = ring.rolling_resistance * ring.outer_radius * (ring.mass + slug.mass) * g
        c_ch = (params.channel.dissipation_factor * 12.0 * params.liquid.viscosity * slug.length
                * params.channel.area * r2**2 / params.channel.height**2)
        model = cls(ring.outer_radius, r2, slug.com_radius, slug.mass,
                    ring.inertia + ring.mass * ring.outer_radius**2, g, tau_roll,
                    tau_roll * ring.static_resistance_ratio, ring.viscous_coefficient, c_ch,
                    params.channel.area, params.pump.response_time, slug.half_angle,
                    params.electrodes.pairs, electrode_half_extents(params), params.pump.curve)
        mech = params.mechanisms
        model = replace(model, pump_resistance=params.pump.internal_resistance,
                        decay=((mech.pump_decay_time, mech.pump_recovery_time, mech.pump_decay_floor)
                               if mech.pump_decay else ()),
                        arc_centres=tuple(mech.arc_centres) if mech.electrode_arc_positions else None,
                        normal_force=mech.normal_force_acceleration, total_mass=ring.mass + slug.mass)
        resp = getattr(params.pump.curve, "response", None)
        if resp is not None:
            _, d_on, _, d_off = params.pump.curve.response_at(params.drive.voltage)
            model = replace(model, pump_delays=(d_on, d_off))
        return replace(model, **overrides) if overrides else model

    @property
    def flow_limited(self) -> bool:
        """True when the pump curve carries a Δp–Q characteristic (rom.pump.RingPumpCurve, flow-limited)."""
        return bool(getattr(self.curve, "flow_limited", False))

    def at_voltage(self, voltage: float, drive_voltage: float | None = None):
        """(model, pressure per pair [Pa]) for a drive piece at ``voltage`` [V] of a drive ``drive_voltage``.

        The pump's characteristic (``pair_resistance`` or ``pair_loss``) is that of ``drive_voltage`` in the
        on and the off pieces: its hydraulic resistance does not switch with the voltage (exact for a Stokes
        pump, whose Δp(Q) lines are parallel), so the flow the lagged source pressure p ≤ N Δp₀(V) drives
        through it stays within the pump's Q₀(V). The response time is τ_on while on and τ_off while off
        (both at ``drive_voltage``) from the curve's response; else the fallback ``pump_time``."""
        curve = self.curve
        if curve is None:
            return self, 0.0
        ppp = curve.pressure_per_pair(voltage)
        kw = {}
        if self.flow_limited:   # the characteristic of the drive voltage, on and off (see the docstring)
            v_char = drive_voltage if drive_voltage else voltage
            loss = curve.pair_loss(v_char)
            if loss is not None:
                kw["pair_loss"] = loss
            else:
                kw["pair_resistance"] = curve.pair_resistance(v_char)
        if getattr(curve, "response", None) is not None:
            tau_on, _, tau_off, _ = curve.response_at(voltage or drive_voltage or 0.0)
            kw["pump_time"] = tau_on if voltage else tau_off
        return (replace(self, **kw) if kw else self), ppp

    def loss_pressure(self, phi: float, phi_rate: float) -> float:
        """Pressure [Pa] the pump loses at the slug's relative flow Q = A R2 phi' (its characteristic)."""
        q = self.area * self.channel_radius * phi_rate
        if self.pair_loss is None and not self.pair_resistance:
            return 0.0
        n = self.wetted_pairs(phi)
        return n * (self.pair_loss(q) if self.pair_loss is not None else self.pair_resistance * q)

    @property
    def plain(self) -> bool:
        """True when every optional mechanism is off (the model of the module docstring)."""
        return (self.pump_resistance == 0.0 and not self.decay and self.arc_centres is None
                and not self.normal_force and not self.pair_resistance and self.pair_loss is None)

    @property
    def state_size(self) -> int:
        """5 (theta, phi, theta', phi', p), plus the pump's health h with the decay on."""
        return 6 if self.decay else 5

    # ------------------------------------------------------------ structure
    @property
    def a(self) -> float:
        return self.slug_mass * self.outer_radius * self.com_radius

    @property
    def b(self) -> float:
        return self.slug_mass * self.channel_radius**2

    def mass_matrix(self, psi: float) -> np.ndarray:
        """M(psi) [kg m^2] in the coordinates (theta, phi)."""
        ac = self.a * math.cos(psi)
        i0 = self.ring_inertia_contact + self.slug_mass * self.outer_radius**2 + self.b
        return np.array([[i0 - 2.0 * ac, ac - self.b], [ac - self.b, self.b]])

    def stiffness_matrix(self) -> np.ndarray:
        """Linearised gravity stiffness K [N m/rad] about psi = 0, coordinates (theta, phi)."""
        k = self.slug_mass * self.gravity * self.com_radius
        return np.array([[k, -k], [-k, k]])

    def energy(self, y) -> float:
        """Kinetic + potential energy [J] of a state (theta, phi, theta', phi', p)."""
        psi = y[1] - y[0]
        qd = np.array([y[2], y[3]])
        return float(0.5 * qd @ self.mass_matrix(psi) @ qd
                     - self.slug_mass * self.gravity * self.com_radius * math.cos(psi))

    def wetted_pairs(self, phi: float) -> float:
        """Electrode pairs wetted by the slug at ring angle phi."""
        return wetted_pairs(phi, self.half_angle, self.pairs, self.half_extents, self.arc_centres)

    def flow_relaxation_time(self) -> float:
        """b / c [s]: the time in which the channel, the pump's internal resistance and its pairs' hydraulic
        resistance (all pairs wetted; a Δp(Q) table by its slope near Q = 0) damp the slug's rate φ'.
        An explicit integrator needs steps of this order, so a flow-limited pump makes the ODE stiff."""
        ar2 = (self.area * self.channel_radius) ** 2
        r_pair = self.pair_resistance
        if self.pair_loss is not None:
            dq = 1e-12
            r_pair = abs(self.pair_loss(dq) - self.pair_loss(-dq)) / (2 * dq)
        c = self.channel_damping + (self.pump_resistance + sum(self.pairs) * r_pair) * ar2
        return self.b / c if c > 0 else math.inf

    def pump_torque_per_pascal(self) -> float:
        """A R2 [m^3]: internal torque per pascal of pump pressure."""
        return self.area * self.channel_radius

    def holding_torque(self, y, pressure: float) -> float:
        """Ground torque [N m] needed to keep the ring still (theta'' = 0) in state y."""
        psi = y[1] - y[0]
        c, s = math.cos(psi), math.sin(psi)
        grav = self.slug_mass * self.gravity * self.com_radius * s
        cch = self.channel_damping
        if self.pump_resistance:
            cch = cch + self.pump_resistance * (self.area * self.channel_radius) ** 2
        f_phi = (pressure - self.loss_pressure(y[1], y[3])) * self.area * self.channel_radius - cch * y[3] - grav
        phi_dd = f_phi / self.b
        psi_d = y[3] - y[2]
        return (self.a * c - self.b) * phi_dd - (self.a * s * psi_d**2 + grav
                                                   - self.ring_viscous * y[2])

    def breakaway_at(self, y, pressure: float) -> float:
        """Break-away torque [N m] in state y (with the normal force: scaled by N / (m1 + m2) g)."""
        if not self.normal_force:
            return self.breakaway_torque
        psi = y[1] - y[0]
        c, s = math.cos(psi), math.sin(psi)
        cch = self.channel_damping + self.pump_resistance * (self.area * self.channel_radius) ** 2
        f_phi = ((pressure - self.loss_pressure(y[1], y[3])) * self.area * self.channel_radius - cch * y[3]
                 - self.slug_mass * self.gravity * self.com_radius * s)
        psi_d = y[3] - y[2]
        w = self.total_mass * self.gravity
        n = w + self.slug_mass * self.com_radius * (s * f_phi / self.b + c * psi_d * psi_d)
        return self.breakaway_torque * n / w

    # -------------------------------------------------------- right-hand side
    def rhs_factory(self, mode: int, pressure_per_pair: float):
        """f(t, y) for rolling forward (+1), backward (-1) or stuck (0)."""
        if not self.plain:
            return self._rhs_mechanisms(mode, pressure_per_pair)
        a, b, m2gr = self.a, self.b, self.slug_mass * self.gravity * self.com_radius
        i0 = self.ring_inertia_contact + self.slug_mass * self.outer_radius**2 + b
        ar2, cch, xi = self.area * self.channel_radius, self.channel_damping, self.ring_viscous
        tau = mode * self.rolling_torque
        tp = self.pump_time
        uniform = all(e >= math.pi for e in self.half_extents)
        n_uniform = self.wetted_pairs(0.0)
        wet = self.wetted_pairs
        cos, sin = math.cos, math.sin

        def rhs(t, y):
            th, ph, w1, w2, p = y
            target = pressure_per_pair * (n_uniform if uniform else wet(ph))
            if tp > 0.0:
                pdot = (target - p) / tp
            else:
                p, pdot = target, 0.0
            psi = ph - th
            c, s = cos(psi), sin(psi)
            grav = m2gr * s
            f_phi = p * ar2 - cch * w2 - grav
            if mode == STUCK:
                return [0.0, w2, 0.0, f_phi / b, pdot]
            psid = w2 - w1
            f_th = a * s * psid * psid + grav - tau - xi * w1
            ac = a * c
            mtt, mtp = i0 - 2.0 * ac, ac - b
            det = mtt * b - mtp * mtp
            return [w1, w2, (b * f_th - mtp * f_phi) / det, (mtt * f_phi - mtp * f_th) / det,
                    pdot]

        return rhs

    def _rhs_mechanisms(self, mode: int, pressure_per_pair: float):
        """The right-hand side with the optional mechanisms (see the module docstring)."""
        a, b, m2gr = self.a, self.b, self.slug_mass * self.gravity * self.com_radius
        i0 = self.ring_inertia_contact + self.slug_mass * self.outer_radius**2 + b
        ar2, xi = self.area * self.channel_radius, self.ring_viscous
        cch = self.channel_damping + self.pump_resistance * ar2 * ar2
        tau = mode * self.rolling_torque
        tp = self.pump_time
        uniform = all(e >= math.pi for e in self.half_extents)
        n_uniform = self.wetted_pairs(0.0)
        wet = self.wetted_pairs
        cos, sin = math.cos, math.sin
        decay = bool(self.decay)
        t_decay, t_recover, floor = self.decay if decay else (1.0, 1.0, 1.0)
        delivering = pressure_per_pair > 0.0
        r_pair, loss = self.pair_resistance, self.pair_loss
        limited = loss is not None or r_pair != 0.0
        # c_n = k1 R1 m2 r (signed by the rolling direction): the slug's share of N in the resistance
        c_n = (mode * self.rolling_torque / (self.total_mass * self.gravity) * self.slug_mass * self.com_radius
               if self.normal_force and mode != STUCK else 0.0)

        def rhs(t, y):
            th, ph, w1, w2, p = y[0], y[1], y[2], y[3], y[4]
            n_wet = n_uniform if uniform else wet(ph)
            target = pressure_per_pair * n_wet
            if decay:
                h = y[5]
                target *= h
                hdot = -(h - floor) / t_decay if delivering else (1.0 - h) / t_recover
            if tp > 0.0:
                pdot = (target - p) / tp
            else:
                p, pdot = target, 0.0
            psi = ph - th
            c, s = cos(psi), sin(psi)
            grav = m2gr * s
            f_phi = p * ar2 - cch * w2 - grav
            if limited:   # the pump's characteristic: it loses n_wet * loss(Q) at the relative flow Q
                f_phi -= n_wet * (loss(ar2 * w2) if loss is not None else r_pair * ar2 * w2) * ar2
            if mode == STUCK:
                out = [0.0, w2, 0.0, f_phi / b, pdot]
            else:
                psid = w2 - w1
                f_th = a * s * psid * psid + grav - tau - xi * w1 - c_n * c * psid * psid
                ac = a * c
                mtt, mtp = i0 - 2.0 * ac, ac - b
                m11, m12 = mtt - c_n * s, mtp + c_n * s
                det = m11 * b - m12 * mtp
                out = [w1, w2, (b * f_th - m12 * f_phi) / det, (m11 * f_phi - mtp * f_th) / det, pdot]
            if decay:
                out.append(hdot)
            return out

        return rhs

    def pressure_in(self, y, pressure_per_pair: float) -> float:
        """The pump's source pressure in state y (the lagged state, or the target)."""
        if self.pump_time > 0.0:
            return y[4]
        if self.decay:
            return pressure_per_pair * self.wetted_pairs(y[1]) * y[5]
        return pressure_per_pair * self.wetted_pairs(y[1])

    def events_for(self, mode: int, pressure_per_pair: float):
        """Terminal event: theta' = 0 when rolling, break-away when stuck."""
        if mode == STUCK:
            def breakaway(t, y):
                p = self.pressure_in(y, pressure_per_pair)
                return abs(self.holding_torque(y, p)) - self.breakaway_at(y, p)
            breakaway.terminal, breakaway.direction = True, 1.0
            return breakaway

        def stops(t, y):
            return y[2]
        stops.terminal, stops.direction = True, -float(mode)
        return stops

    def next_mode(self, y, pressure_per_pair: float) -> int:
        """Mode after the ring's speed reached zero (or at the start of a piece)."""
        p = self.pressure_in(y, pressure_per_pair)
        lam = self.holding_torque(y, p)
        if abs(lam) <= self.breakaway_at(y, p):
            return STUCK
        return -1 if lam > 0 else 1


@dataclass
class SimulationResult:
    """Sampled trajectory: time [s], angles [rad], rates [rad/s], pressure [Pa], V [V]."""

    t: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    omega: np.ndarray
    phi_rate: np.ndarray
    pressure: np.ndarray
    voltage: np.ndarray
    mode: np.ndarray
    final_state: np.ndarray
    switches: int
    frequency: float
    pump_health: np.ndarray = None   # h(t) with the pump decay on, else None
    flow_ratio: float = None         # max |Q_rel| / Q0(V) while on (rom.dynamics.pump_flow_ratio), or None

    @property
    def psi(self) -> np.ndarray:
        """Slug angle from the downward vertical [rad]."""
        return self.phi - self.theta

    def mean_angular_velocity(self, periods: float = 5.0) -> float:
        """Net rotation rate [rad/s] over the last ``periods`` drive periods."""
        window = periods / self.frequency if self.frequency > 0 else self.t[-1] / 2
        i0 = int(np.searchsorted(self.t, self.t[-1] - window))
        dt = self.t[-1] - self.t[i0]
        return float((self.theta[-1] - self.theta[i0]) / dt) if dt > 0 else 0.0


def _fast_ivp(rhs, span, y, t_eval=None, events=None, rtol=1e-7, atol=1e-10):
    """rom.integrate.dopri5 with solve_ivp's result attributes (as NumPy arrays)."""
    from types import SimpleNamespace

    from rom.integrate import dopri5

    sol = dopri5(rhs, span, y, t_eval=t_eval, event=events, rtol=rtol, atol=atol)
    n = len(y)
    yy = np.array(sol.y, dtype=float).reshape(n, -1)
    return SimpleNamespace(t=np.array(sol.t, dtype=float), y=yy, status=sol.status,
                           t_events=[np.array(sol.t_events[0], dtype=float)],
                           y_events=[np.array(sol.y_events[0], dtype=float).reshape(-1, n)])


def simulate(model: RingModel, voltage: float, frequency: float, duty: float,
             duration: float, y0=None, rtol: float = 1e-7, atol: float = 1e-10,
             output_rate: float = 200.0, method: str = "RK45", drive=None) -> SimulationResult:
    """Integrate the hybrid model under a square-wave drive (SI: V, Hz, s).

    ``drive`` (a params.Drive) is checked against the circuit limits when given.
    The drive's edges split the integration into constant-voltage pieces;
    inside each piece solve_ivp stops on rolling-direction and stick events.
    ``method="fast"`` integrates with rom.integrate.dopri5 (RK45's method on
    plain floats, about twice as fast; agrees with RK45 to the tolerance);
    ``"auto"`` takes SciPy's LSODA when the pump's resistance damps the slug's
    flow faster than ``STIFF_TIME`` (``RingModel.flow_relaxation_time``; a
    weak flow-limited pump: 30-140x faster there) and ``"fast"`` otherwise.
    """
    if drive is not None:
        check_drive_limits(drive)
    check_drive_periods(frequency, duration, duty, circuit_limit=getattr(drive, "max_frequency", None))
    if method == "auto":      # stiff (flow-limited pump): LSODA; else the explicit 'fast' integrator
        method = "LSODA" if model.at_voltage(voltage, voltage)[0].flow_relaxation_time() < STIFF_TIME else "fast"
    n = model.state_size
    y = np.zeros(5) if y0 is None else np.array(y0, dtype=float)
    if n > y.size:   # the pump's health starts full
        y = np.append(y, np.ones(n - y.size))
    grid = np.arange(0.0, duration + 0.5 / output_rate, 1.0 / output_rate)
    ts, ys, modes = [], [], []
    mode = 1 if y[2] > 0 else (-1 if y[2] < 0 else STUCK)
    switches = 0
    delays = model.pump_delays
    if getattr(model.curve, "response", None) is not None and voltage:   # the dead times at this drive
        _, d_on, _, d_off = model.curve.response_at(voltage)
        delays = (d_on, d_off)
    pieces = (segments(voltage, frequency, duty, duration) if delays == (0.0, 0.0) else
              delayed_segments(voltage, frequency, duty, duration, *delays))
    base = model
    lag_mixed = getattr(base.curve, "response", None) is not None   # τ_on, τ_off per piece (one may be 0)
    for t0, t1, v in pieces:
        model, ppp = base.at_voltage(v, voltage)
        t = t0
        if mode == STUCK or y[2] == 0.0:
            mode = model.next_mode(y, ppp) if y[2] == 0.0 else mode
        guard, kick = 0, mode != STUCK and y[2] == 0.0
        while t < t1:
            rhs = model.rhs_factory(mode, ppp)
            ev = model.events_for(mode, ppp)
            lo, hi = np.searchsorted(grid, [t, t1])
            t_eval = np.concatenate([grid[lo:hi], [t1]]) if hi > lo else np.array([t1])
            if t_eval[0] < t:
                t_eval[0] = t
            if mode == STUCK:
                y[2] = 0.0
            if kick and mode != STUCK:
                # leave the stick state by a short event-free step, so that a
                # grazing break-away (|holding torque| = break-away torque)
                # cannot chatter at one instant
                t_k = min(t + KICK_TIME, t1)
                if method == "fast":
                    yk = _fast_ivp(rhs, (t, t_k), y, rtol=rtol, atol=atol).y[:, -1]
                else:
                    yk = solve_ivp(rhs, (t, t_k), y, method=method, rtol=rtol, atol=atol).y[:, -1]
                lo_k, hi_k = np.searchsorted(grid, [t, t_k])
                if hi_k > lo_k:  # (rare) output samples inside the kick: linear fill
                    ts.append(grid[lo_k:hi_k])
                    ys.append(np.outer(y, np.ones(hi_k - lo_k)))
                    modes.append(np.full(hi_k - lo_k, mode))
                t, y, kick = t_k, yk.copy(), False
                if mode * y[2] <= 0.0:
                    y[2], mode = 0.0, STUCK
                continue
            if method == "fast":
                sol = _fast_ivp(rhs, (t, t1), y, t_eval=t_eval, events=ev, rtol=rtol, atol=atol)
            else:
                sol = solve_ivp(rhs, (t, t1), y, method=method, t_eval=t_eval, events=ev,
                                rtol=rtol, atol=atol)
            st = np.asarray(sol.t, dtype=float)
            sy = np.asarray(sol.y, dtype=float).reshape(n, -1)
            if lag_mixed and model.pump_time == 0.0 and sy.shape[1]:   # an instant pump: p is its target
                sy[4] = [model.pressure_in(sy[:, k], ppp) for k in range(sy.shape[1])]
            keep = st < t1
            ts.append(st[keep])
            ys.append(sy[:, keep])
            modes.append(np.full(int(keep.sum()), mode))
            if sol.status == 1 and sol.t_events[0].size:
                t, y = float(sol.t_events[0][0]), sol.y_events[0][0].copy()
                y[2] = 0.0
                new = model.next_mode(y, ppp)
                if mode == STUCK and new == STUCK:   # grazing break-away
                    new = 1 if model.holding_torque(y, model.pressure_in(y, ppp)) < 0 else -1
                kick = new != STUCK
                mode = new
                switches += 1
                guard += 1
                if guard > 10000:
                    raise RuntimeError("mode chattering: >10000 switches in one drive piece")
            else:
                t, y = t1, sol.y[:, -1].copy()
        if lag_mixed and model.pump_time == 0.0:   # the next (lagged) piece starts from the delivered pressure
            y[4] = model.pressure_in(y, ppp)
    ts.append(np.array([duration]))
    ys.append(y.reshape(n, 1))
    modes.append(np.array([mode]))
    t = np.concatenate(ts)
    yy = np.concatenate(ys, axis=1)
    v_t = square_wave(t, voltage, frequency, duty)
    res = SimulationResult(t, yy[0], yy[1], yy[2], yy[3], yy[4], v_t, np.concatenate(modes),
                           y, switches, frequency, yy[5] if n > 5 else None)
    res.flow_ratio = pump_flow_ratio(base, res, voltage)
    if res.flow_ratio is not None and res.flow_ratio > 1.0 + 1e-6:
        warnings.warn(f"the slug's relative flow reaches {res.flow_ratio:.3g} x the pump's free flow Q0 = "
                      f"{base.curve.flow_rate(voltage) / ML_PER_MIN:.4g} mL/min at {voltage / KV:g} kV "
                      f"({base.curve.source}): the pump cannot pass it"
                      + ("" if base.flow_limited else "; the pressure-source model ignores this (pump."
                         "characteristic = 'characteristic' limits the flow)"), PumpFlowWarning, stacklevel=2)
    return res


class PumpFlowWarning(RuntimeWarning):
    """The slug's relative flow exceeds what the pump can pass (its free flow Q0 at the drive voltage)."""


def pump_flow_ratio(model: RingModel, result, voltage: float):
    """max |Q_rel| / Q0(V) while the drive is on (Q_rel = A R2 phi'), or None without a free flow."""
    curve = model.curve
    if curve is None or not getattr(curve, "flow_rate_m3_s", ()) or not voltage:
        return None
    try:
        q0 = curve.flow_rate(voltage)
    except Exception:  # noqa: BLE001 - no flow column / outside range: no check possible
        return None
    on = result.voltage > 0
    if q0 <= 0 or not np.any(on):
        return None
    q = np.abs(model.area * model.channel_radius * result.phi_rate[on])
    return float(q.max() / q0)


def simulate_held_slug(model: RingModel, psi_held: float, omega0: float, duration: float,
                       rtol: float = 1e-10, atol: float = 1e-12):
    """Ring motion with the slug held at absolute angle ``psi_held`` by the pump.

    The constraint phi - theta = psi_held makes phi'' = theta''; the pump torque
    acts on phi only, so the theta row of M q'' = F gives
    theta'' = F_theta / (M_tt + M_tp). Returns (t, omega, pump_torque).
    """
    if omega0 <= 0:
        raise ValueError("omega0 must be > 0 (forward rolling)")
    s = math.sin(psi_held)
    m = model.mass_matrix(psi_held)
    grav = model.slug_mass * model.gravity * model.com_radius * s

    def rhs(t, y):
        f_th = grav - model.rolling_torque * (1.0 if y[1] > 0 else 0.0) - model.ring_viscous * y[1]
        return [y[1], f_th / (m[0, 0] + m[0, 1])]

    sol = solve_ivp(rhs, (0.0, duration), [0.0, omega0], rtol=rtol, atol=atol,
                    dense_output=True)
    t = np.linspace(0.0, duration, 201)
    theta, omega = sol.sol(t)
    theta_dd = np.array([rhs(0.0, [0.0, w])[1] for w in omega])
    # phi row: M_pt theta'' + M_pp phi'' = -m2 g r sin psi + torque - c_ch phi'
    torque = (m[1, 0] + m[1, 1]) * theta_dd + grav + model.channel_damping * omega
    return t, omega, torque
