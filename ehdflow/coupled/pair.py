"""Two-way coupled states of one pair cell over a voltage sweep: the Δp(Q) characteristic.

For each voltage the states of the monolithic system are solved:

- ``free``: G = 0 (no pressure rise), the free flow Q₀;
- prescribed mean flows Q = f Q₀ between free and blocked, f = k/(n − 1) for
  ``n = [pump] characteristic_points`` (and f = ½ when n is even). The state
  at f = ½ is named ``loaded``: the matched load of a linear characteristic,
  whose pressure rise Δp_½ and current give the hydraulic power Q Δp_½ and the
  efficiency Q Δp_½ / (V I); the others are ``flow_<f>``;
- ``blocked``: Q = 0 at every instant, the blocked pressure rise Δp₀ = −G L.

A prescribed-flow state met for the first time is continued in Q: it starts
from the state of the next larger flow solved at the same voltage (the free
state for the largest).

Each branch is continued in voltage with a tangent (Euler–Newton) predictor
from its last solution, halving a step whose predictor is too far off (the
first voltage is reached by a geometric voltage ramp from a cold start).
After every steady solve the leading eigenvalues of the same Jacobian decide
its stability; a state with a growing mode, or a branch that
has no steady solution, is integrated in time (BDF2) from the steady state
plus its unstable eigenvector and reported as a time average with its RMS and
confidence interval. ``flow_state`` says which: ``steady_stable``,
``steady_unstable`` (eigenvalue found, averaging switched off) or
``time_averaged``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ehdflow.config.units import KV
from ehdflow.coupled.energy import averaged_power_balance, power_balance
from ehdflow.coupled.system import CoupledSystem
from ehdflow.domain.problem import per_pair
from ehdflow.errors import ConvergenceError
from ehdflow.numerics.solvers.bdf import time_average
from ehdflow.numerics.solvers.continuation import clipped, geometric_ramp, parameter_tangent, secant
from ehdflow.numerics.solvers.eigen import Stability, leading_eigenvalues, oscillation_Hz
from ehdflow.numerics.solvers.ensemble import EnsembleExecution, ensemble_average, perturbed_starts
from ehdflow.numerics.solvers.newton import NewtonInfo, newton_steady, scaled_norm
from ehdflow.numerics.solvers.sparse import ReusedFactorisation

RAMP_START_V = 250.0   # a cold start below this voltage is direct; above, a ramp from it
RAMP_FACTOR = 1.6
# A continuation step whose predictor's scaled residual exceeds this is halved first. It is large because
# that residual is dominated by the cells at a space-charge-limited emitter: the face field there is nearly
# zero, and the exponentially fitted flux changes regime over a potential drop of k_B T/e (25 mV), so the
# predictor's error there grows like ΔV rather than ΔV² while Newton still converges from it (1.2 mm pump,
# shipped grid: from 2.9e3 at a 500 V step, in 8–10 iterations).
PREDICTOR_RESIDUAL = 3.0e3
MAX_HALVINGS = 5      # of one continuation step, before pseudo-time stepping from the predictor
EASY_NEWTON, HARD_NEWTON = 9, 14   # Newton iterations after which the next continuation sub-step doubles / halves
MATCHED = "loaded"    # the branch at Q = Q0/2
Q_START_DTAU = 1.0    # first pseudo-time step (in transit times) of a state started from its neighbour in Q
# shifts of the stability search in units of 1/t_transit: about 0 (stationary and slow modes) and two
# near the imaginary axis, where the Hopf mode of the blocked 1.2 mm pump lies (2 kV: 0.05 + 0.53i)
STABILITY_SHIFTS = (0.0, 0.25 + 0.5j, 0.25 + 1.5j)
Q_PSEUDO_ITERATIONS = 30   # pseudo-time steps from the Q neighbour before a branch with a past continues in V
# largest time step of a time average: period/24. BDF2 damps an oscillation at ωΔt by about (ωΔt)⁴/4 a step,
# which lowers the limit cycle's amplitude, not its mean (blocked 1.2 mm pump at 2 kV: the RMS is 12 % low
# at period/16, 2 % at period/32; the mean agrees to 1e-5 at all three; docs/coupled.md)
STEPS_PER_PERIOD = 24
#: what to try when a coupled Newton solve fails (the case keys that change it)
NEWTON_HINT = ("a smaller [pump] voltage_step_kV (shorter continuation steps), a larger [solver] max_nonlinear, "
               "or a finer grid ([grid] h_min_mm, h_max_mm) if the cell Péclet number is large")


def flow_fractions(points: int) -> dict:
    """{branch: Q/Q₀} of the prescribed-flow states between free and blocked, largest flow first.

    ``points`` counts free and blocked: fractions k/(points − 1), k = 1 … points − 2,
    plus ½ (the matched load, branch ``loaded``) when ``points`` is even."""
    fr = {round(k / (points - 1), 12) for k in range(1, points - 1)} | {0.5}
    return {(MATCHED if f == 0.5 else f"flow_{f:.4g}"): f for f in sorted(fr, reverse=True)}


def state_text(branch: str) -> str:
    """How a message names ``branch``'s state: ``free state (G = 0)``, ``matched state (Q = Q0/2)``,
    ``blocked state (Q = 0)``, ``prescribed-flow state (Q = 0.75 Q0)``."""
    if branch == "free":
        return "free state (G = 0)"
    if branch == "blocked":
        return "blocked state (Q = 0)"
    if branch == MATCHED:
        return "matched state (Q = Q0/2)"
    return f"prescribed-flow state (Q = {branch.removeprefix('flow_')} Q0)"


def branches(points: int) -> tuple:
    """Solve order of the states at one voltage: free, prescribed flows (largest first), blocked."""
    return ("free", *flow_fractions(points), "blocked")


@dataclass(eq=False)
class CoupledState:
    """One solved state: closure, unknowns, Newton history, stability, time average and power balance."""

    branch: str
    voltage: float
    x: np.ndarray
    info: NewtonInfo
    flow_rate: float
    pressure_rise: float
    flow_state: str
    growth_rate: float = float("nan")
    frequency_Hz: float = 0.0
    average: object = None
    power: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


class CoupledPair:
    """The coupled pair cell of ``problem`` and ``case`` with the charge ``model`` (it must convect charge)."""

    def __init__(self, problem, case, model, solver: str | None = None, stability: bool = True, average: bool = True,
                 rel_ci: float | None = None, confidence: float | None = None, log=None, execution=None):
        self.problem, self.case, self.model = problem, case, model
        self.execution = execution        # where an ensemble's trajectories run (None: [pump] average_workers)
        solver = case.solver.direct_solver if solver is None else solver   # None: the case's [solver] direct_solver
        self.solver, self.check_stability, self.average, self.log = solver, stability, average, log
        self.rel_ci, self.confidence = rel_ci, confidence      # None: the case's [pump] average_* keys
        self.memory = {b: [] for b in self.branches}
        self.system = None
        s = case.solver
        self.tol, self.max_iter = min(s.nonlinear_tol, 1e-8), max(s.max_nonlinear, 40)

    # ---- pickling: a stored continuation state is the branches' memory, not the solver objects ----
    _KEEP = ("memory", "solver", "check_stability", "average", "rel_ci", "confidence", "tol", "max_iter", "_q0",
             "_dv")

    def __getstate__(self):
        return {k: self.__dict__[k] for k in self._KEEP if k in self.__dict__}

    def __setstate__(self, d):
        self.__dict__.update(d)
        self.problem = self.case = self.model = self.system = self.log = None

    def stored(self) -> dict:
        """The continuation state as a plain tree (the branches' memory and the solver settings: dicts, lists,
        tuples, arrays, numbers), for a store without pickle (``ehdflow.sweep.cache.PointCache.put_state``)."""
        return self.__getstate__()

    @classmethod
    def from_stored(cls, tree: dict) -> "CoupledPair":
        """The unattached pair of a ``stored()`` tree (``attach`` it to its problem before use)."""
        if not isinstance(tree, dict) or not isinstance(tree.get("memory"), dict) \
                or any(k not in cls._KEEP for k in tree):
            raise ValueError("not a stored coupled-pair state")
        pair = cls.__new__(cls)
        pair.__setstate__(dict(tree))
        return pair

    def attach(self, problem, case, model, log=None):
        """Re-attach an unpickled state to its problem (the next voltage continues from its memory)."""
        self.problem, self.case, self.model, self.log = problem, case, model, log
        self.system = None
        return self

    # ---- the states solved per voltage ---------------------------------------
    @property
    def points(self) -> int:
        """Points of the characteristic per voltage (``[pump] characteristic_points``; 3 without a case)."""
        pump = getattr(self.case, "pump", None)
        return int(getattr(pump, "characteristic_points", 3))

    @property
    def precision(self) -> tuple:
        """(relative half-width, confidence) a time average is run to: the constructor's, else the case's
        ``[pump] average_rel_interval`` and ``average_confidence`` (0.05 and 0.95 without a case)."""
        pump = getattr(self.case, "pump", None)
        rel = self.rel_ci if getattr(self, "rel_ci", None) is not None else getattr(pump, "average_rel_interval",
                                                                                    0.05)
        conf = self.confidence if getattr(self, "confidence", None) is not None \
            else getattr(pump, "average_confidence", 0.95)
        return float(rel), float(conf)

    @property
    def fractions(self) -> dict:
        """{branch: Q/Q₀} of the prescribed-flow branches."""
        return flow_fractions(self.points)

    @property
    def branches(self) -> tuple:
        return branches(self.points)

    def _mem(self, branch):
        """The branch's continuation memory (created for a branch a stored state does not have)."""
        return self.memory.setdefault(branch, [])

    # ---- set-up -----------------------------------------------------------
    def system_at(self, voltage) -> CoupledSystem:
        """The monolithic system of the pair cell at ``voltage`` [V] (built on first use, then the charge
        model's system configured for the voltage; a new charge system gives a new coupled system)."""
        ch = self.model.system(self.problem, self.case, voltage)
        if self.system is None or self.system.charge is not ch:
            liq = self.case.liquid
            rho = liq.density_kg_m3 if self.case.flow.inertia else 0.0
            self.system = CoupledSystem(ch, ~self.problem.tags.fluid, rho, liq.viscosity_Pa_s,
                                        backend=self.case.solver.backend)
            self._linear = {}                  # factors belong to the system they factorised
            self._tangents = {}
            self.system.flow.convection_scheme = self.case.flow.convection_scheme  # [flow] convection_scheme
        return self.system

    def _cold(self, voltage):
        sysm = self.system_at(voltage)
        electric = self.model.solve(self.problem, self.case, voltage)
        return sysm.pack(electric.state["x"])

    def _predict(self, branch, voltage):
        """Tangent predictor x₁ + (dx/dV) ΔV from the branch's last solution (Euler–Newton); if that
        solve fails, the secant from the last two (one: the potential scaled by V)."""
        mem = self._mem(branch)
        if not mem:
            return None
        ch = self.system.charge
        if mem[-1][0] != voltage:
            V1, x1 = mem[-1]
            t = self._tangent(branch, V1, x1)
            if t is not None:
                x = x1 + t * (voltage - V1)
                if np.all(np.isfinite(x)):
                    return clipped(x, self.system.nonnegative)
        if len(mem) == 1 or mem[-1][0] == mem[-2][0]:
            V1, x1 = mem[-1]
            x = x1.copy()
            x[:ch.n] *= voltage / V1 if V1 else 1.0
            return x
        (V0, x0), (V1, x1) = mem[-2], mem[-1]
        return clipped(secant(V0, x0, V1, x1, voltage), self.system.nonnegative)

    def _tangent(self, branch, V1, x1):
        """dx/dV at the branch's last solution (V₁, x₁), solved on fresh LU factors of J(x₁), which then
        precondition the next Newton steps. The tangent and those factors are kept until the branch
        moves on, so the predictors of shorter trial steps from the same point cost no factorisation;
        the arithmetic is the same whether or not a run was resumed from a stored state (factors are
        not stored, and a fresh factorisation of the same matrix gives the same factors)."""
        lin = self.linear(branch)
        cache = self.__dict__.setdefault("_tangents", {})
        hit = cache.get(branch)
        if hit is not None and hit[0] == V1 and hit[1] is x1:
            lin.lu = hit[3]
            return hit[2]
        sysm = self.system
        sysm.set_closure(*self.closure(branch, V1))
        lin.reset()
        try:
            t = parameter_tangent(sysm, x1, V1, lin)
        except (RuntimeError, ValueError):
            cache.pop(branch, None)
            return None
        cache[branch] = (V1, x1, t, lin.lu)
        return t

    def _remember(self, branch, voltage, x):
        mem = self._mem(branch)
        mem.append((voltage, x.copy()))
        del mem[:-2]

    def closure(self, branch, voltage) -> tuple:
        """The closure (``CoupledSystem.set_closure`` arguments) of ``branch`` at ``voltage``: G = 0 for the
        free state, Q = 0 blocked, Q = f Q₀ for a prescribed flow."""
        if branch == "free":
            return "gradient", 0.0
        if branch == "blocked":
            return "flow", 0.0
        return "flow", self.fractions[branch] * self._q0

    # ---- one branch at one voltage -----------------------------------------
    def _newton(self, branch, voltage, x0, info, start="pseudo", dtau0=None, fail_fast=False, max_iter=None):
        sysm = self.system_at(voltage)
        sysm.set_closure(*self.closure(branch, voltage))
        if dtau0 is None:
            dtau0 = 1.0 if self._mem(branch) else 0.01
        return newton_steady(sysm, voltage, x0, tol=self.tol, max_iter=max_iter or self.max_iter, solver=self.solver,
                             what=self._what(branch), info=info, start=start, dtau0=dtau0,
                             linear=self.linear(branch), fail_fast=fail_fast, hint=NEWTON_HINT)

    def linear(self, branch) -> ReusedFactorisation:
        """The branch's linear solver, whose LU factors carry over from one Newton step, and one voltage,
        to the next (not pickled: a stored state resumes with fresh factors)."""
        cache = self.__dict__.setdefault("_linear", {})
        if branch not in cache:
            cache[branch] = ReusedFactorisation(self.solver)
        return cache[branch]

    @staticmethod
    def _what(branch):
        return f"coupled Newton ({branch} state)"

    def steady(self, branch, voltage):
        """Steady state of ``branch`` at ``voltage`` [V] by continuation; returns (x, info).

        A prescribed-flow or blocked state whose neighbour in Q (``_q_neighbour_here``) is solved at this
        voltage is continued in Q from it; otherwise, and if that fails, the branch is continued in
        voltage from its own last solution (the first time: from its neighbour, or a ramp)."""
        info = NewtonInfo()
        mem = self._mem(branch)
        near = None if mem and mem[-1][0] == voltage else self._q_neighbour_here(branch, voltage)   # its state
        if near is not None:
            try:
                x, info = self._q_step(branch, voltage, near, info)
                self._remember(branch, voltage, x)
                return x, info
            except ConvergenceError:
                pass
        start = self._q_neighbour(branch, voltage) if not self._mem(branch) else None
        if start is not None:
            try:                                   # between free and blocked: continuation in Q
                x, info = self._newton(branch, voltage, start, info, dtau0=Q_START_DTAU)
                self._remember(branch, voltage, x)
                return x, info
            except ConvergenceError:
                pass
        if not self._mem(branch):
            start = min(voltage, RAMP_START_V)
            x, info = self._cold_solve(branch, start, info)
            self._remember(branch, start, x)
            for V in geometric_ramp(start, voltage, RAMP_FACTOR):
                x, info = self._step(branch, V, info)
            return x, info
        return self._step(branch, voltage, info)

    def _cold_solve(self, branch, voltage, info):
        """The first state of a branch, from the Laplace potential and no charge. With the limited (TVD)
        charge transport, whose Newton does not converge from a cold start on the pump grids, the
        exponentially fitted state is solved first and the TVD state by pseudo-time from it."""
        sysm = self.system_at(voltage)
        ch = sysm.charge
        if ch.scheme != "tvd":
            return self._newton(branch, voltage, self._cold(voltage), info)
        with ch.scheme_as("exponential_fitting"):
            x, info = self._newton(branch, voltage, self._cold(voltage), info)
        self.linear(branch).reset()              # those factors are of the other scheme's Jacobian
        return self._newton(branch, voltage, x, info, dtau0=1.0)

    @property
    def q_chain(self) -> tuple:
        """The states in order of decreasing flow: free, the prescribed flows, blocked."""
        return ("free", *self.fractions, "blocked")

    def _q_neighbour_here(self, branch, voltage):
        """The state of the nearest larger-flow branch solved at ``voltage`` (None for ``free``, or if none)."""
        chain = self.q_chain
        if branch == "free" or branch not in chain:
            return None
        for other in reversed(chain[:chain.index(branch)]):
            mem = self._mem(other)
            if mem and mem[-1][0] == voltage:
                return mem[-1][1]
        return None

    def _q_step(self, branch, voltage, xn, info):
        """Continuation in Q at fixed ``voltage`` from the neighbour state ``xn`` (flow Q'_n): the tangent
        dx/dQ', J t = e_closure on fresh factors of the prescribed-flow Jacobian, then plain Newton from
        xn + t (Q' − Q'_n) (giving up at once if it leaves its basin); if that fails, pseudo-time
        stepping from xn (at most ``Q_PSEUDO_ITERATIONS`` steps for a branch with a past, which then
        continues in voltage instead: ``steady``)."""
        sysm = self.system_at(voltage)
        Qn = sysm.flow_rate(xn)
        _, Q = self.closure(branch, voltage)
        sysm.set_closure("flow", Qn)
        lin = self.linear(branch)
        lin.reset()
        try:
            dR_dQ = np.zeros(sysm.n)
            dR_dQ[sysm.ig] = -1.0                      # ∂R/∂Q'* = −1 on the closure row
            t = parameter_tangent(sysm, xn, voltage, lin, rtol=1e-6, dR_dq=dR_dQ)
            x0 = xn + t * (Q - Qn)
            if np.all(np.isfinite(x0)):
                clipped(x0, sysm.nonnegative)
                return self._newton(branch, voltage, x0, info, start="newton", fail_fast=True)
        except (ConvergenceError, RuntimeError, ValueError):
            pass
        # a branch with a past may rather continue in voltage: pseudo-time from xn gets a few steps
        cap = Q_PSEUDO_ITERATIONS if self._mem(branch) else None
        return self._newton(branch, voltage, xn, info, dtau0=Q_START_DTAU, max_iter=cap)

    def _q_neighbour(self, branch, voltage):
        """Start of a new prescribed-flow branch: the state of the next larger flow solved at ``voltage``
        (the free state for the largest), else the free state's last solution; None for free and blocked."""
        if branch not in self.fractions:
            return None
        order = ["free", *self.fractions]
        for other in reversed(order[:order.index(branch)]):
            mem = self._mem(other)
            if mem and mem[-1][0] == voltage:
                return mem[-1][1]
        if self._mem(branch):
            return None      # no neighbour at this voltage: the branch's own voltage continuation
        mem = self._mem("free")
        return mem[-1][1] if mem else None

    def _predictor_residual(self, branch, voltage, x0):
        sysm = self.system
        sysm.set_closure(*self.closure(branch, voltage))
        R, _ = sysm.evaluate(sysm.project_closure(x0), voltage, jacobian=False)
        return scaled_norm(R, sysm.scales(voltage))

    def _step(self, branch, voltage, info):
        """Continue ``branch`` from its last solution to ``voltage`` [V] in adaptive sub-steps.

        Each sub-step is plain Newton from the tangent predictor. A sub-step is halved first while its
        predictor's scaled residual exceeds ``PREDICTOR_RESIDUAL``, and again when its Newton leaves its
        basin or stalls (it then gives up at once). The next sub-step doubles after an easy solve
        (≤ ``EASY_NEWTON`` iterations) and halves after a hard one (> ``HARD_NEWTON``); the branch keeps
        its step for the next voltage (stored with the continuation state, so a resumed sweep walks the
        same path). A sub-step of 1/2**``MAX_HALVINGS`` of the requested one that still fails is solved by
        pseudo-time stepping from its predictor, the last resort.
        """
        self.system_at(voltage)
        mem = self._mem(branch)
        span = voltage - mem[-1][0]
        steps = self.__dict__.setdefault("_dv", {})
        dv = min(abs(steps.get(branch, span)), abs(span))
        min_dv = abs(span) / 2 ** MAX_HALVINGS
        x = mem[-1][1]
        while abs(voltage - mem[-1][0]) > 1e-9 * abs(voltage):
            V1 = mem[-1][0]
            rest = voltage - V1
            step = rest if abs(rest) <= 1.25 * dv else np.copysign(dv, rest)   # no sliver of a last step
            V = V1 + step
            self.system_at(V)
            x0 = self._predict(branch, V)
            splittable = abs(step) > min_dv * (1 + 1e-9)
            if splittable and not self._predictor_residual(branch, V, x0) <= PREDICTOR_RESIDUAL:
                dv = 0.5 * abs(step)                 # too far for the predictor
                continue
            try:
                x, info = self._newton(branch, V, x0, info, start="newton", fail_fast=splittable)
            except ConvergenceError:
                if splittable:
                    dv = 0.5 * abs(step)             # Newton left its basin: halve the sub-step
                    continue
                x, info = self._newton(branch, V, self._predict(branch, V), info)
            self._remember(branch, V, x)
            its = info.iterations                    # of this sub-step's (last) Newton solve
            dv = abs(step) * (2.0 if its <= EASY_NEWTON else 0.5 if its > HARD_NEWTON else 1.0)
        steps[branch] = dv
        return x, info

    # ---- a whole point ------------------------------------------------------
    def observe(self, branch):
        sysm = self.system
        L = self.problem.pair_length  # Δp per pair: −G × the pair length (the cell may hold several pairs)
        if branch == "free":
            return lambda x: sysm.flow_rate(x)
        return lambda x: -float(x[sysm.ig]) * L

    def stability(self, branch, voltage, x) -> Stability:
        """The leading eigenvalues of the steady state ``x`` of ``branch`` at ``voltage`` [V]: the
        searches about the shifts ``STABILITY_SHIFTS`` (in units of 1/t_transit) on the equilibrated
        Jacobian (``numerics.solvers.eigen.leading_eigenvalues``)."""
        sysm = self.system_at(voltage)
        sysm.set_closure(*self.closure(branch, voltage))
        _, J = sysm.evaluate(x, voltage)
        tt = sysm.time_scale(voltage)
        return leading_eigenvalues(J, sysm.mass(), shifts=tuple(s / tt for s in STABILITY_SHIFTS), solver=self.solver,
                                   row_scale=1.0 / sysm.scales(voltage), col_scale=sysm.unknown_scales(voltage, x))

    def solve_state(self, branch, voltage) -> CoupledState:
        L = self.problem.pair_length
        notes = []
        try:
            x, info = self.steady(branch, voltage)
            steady_ok = True
            if info.round_off_limited:
                notes.append(f"{branch} state at {voltage / KV:.4g} kV: Newton stopped at its round-off floor, "
                             f"scaled residual {info.residuals[-1]:.2e} above the tolerance {self.tol:.1e}")
        except ConvergenceError as exc:
            if not self.average:
                raise
            info, steady_ok = NewtonInfo(residuals=list(exc.history)), False
            notes.append(f"no steady {branch} state found at {voltage / KV:.4g} kV (Newton did not converge); "
                         "time-averaged from the last converged state")
            # integrate in time from a sane state: this branch's last solution (scaled), else its neighbour in Q,
            # else the cold start
            self.system_at(voltage)
            x = self._predict(branch, voltage) if self._mem(branch) else self._q_neighbour(branch, voltage)
            if x is None:
                x = self._cold(voltage)
        sysm = self.system
        sysm.set_closure(*self.closure(branch, voltage))
        growth, freq, modes, fastest = float("nan"), 0.0, None, 0.0
        if self.check_stability and steady_ok:
            st = self.stability(branch, voltage, x)
            growth, freq, modes = st.growth_rate, st.frequency_Hz, st.growing_modes()
            fastest = max((oscillation_Hz(s) for s in st.eigenvalues if s.real > 0), default=0.0)
            if self.log:
                self.log(f"    {branch} {voltage / KV:.4g} kV: leading eigenvalues "
                         f"{np.round(st.eigenvalues[:3], 3)} 1/s")
        unstable = steady_ok and self.check_stability and growth > 0
        state = "steady_stable" if steady_ok and not unstable else "steady_unstable"
        average = None
        if self.average and (unstable or not steady_ok):
            average, x = self._average(branch, voltage, x, modes, freq, growth, fastest)
            state = "time_averaged"
            if not average.converged:
                rel, conf = self.precision
                notes.append(f"{branch} state at {voltage / KV:.4g} kV: time average {average.status} after "
                             f"{average.t_end:.3g} s ({average.windows} windows averaged): "
                             f"{average.mean:.5g} ± {average.ci:.3g} at {100 * conf:g} %, not within the "
                             f"stated {100 * rel:g} % ([pump] average_rel_interval)")
        q = average.mean if average is not None and branch == "free" else sysm.flow_rate(x)
        dp = average.mean if average is not None and branch != "free" else -float(x[sysm.ig]) * L
        if branch == "free" and average is None:
            dp = 0.0
        if branch == "blocked":
            q = 0.0
        # a time-averaged state: the balance of the mean power terms over its averaging window
        power = averaged_power_balance(average.extras) if average is not None and average.extras \
            else power_balance(sysm, x, voltage)
        return CoupledState(branch, voltage, x, info, q, dp, state, growth, freq, average,
                            per_pair(self.problem, power), notes)

    def _average(self, branch, voltage, x, modes, freq, growth=float("nan"), fastest=0.0):
        """Time average of ``branch`` at ``voltage`` [V] from ``x`` plus its growing ``modes`` (eigenvectors;
        all of them, so that an N-pair cell's pair-alternating modes are excited too), the leading one at
        ``freq`` [Hz] growing at ``growth`` [1/s]. A window lasts 2 periods or 4 transit times, whichever is
        longer; for a growing mode that does not oscillate (which drives the state away rather than into a
        limit cycle about it) also at least one growth time 1/growth, at most 40 transit times, so that the
        two burn-in windows (the least the burn-in is; MSER may find it longer) let it grow. The step is at
        most 1/24 of the period of the fastest growing mode (``fastest`` [Hz]; t_transit/4 when none
        oscillates). The run stops at the precision of ``precision`` (``numerics.solvers.bdf.time_average``)."""
        sysm = self.system
        ch = sysm.charge
        tt = ch.transit_time(voltage)
        x0 = np.array(x, float)
        xs = sysm.unknown_scales(voltage, x0)
        for vec in modes or ():                     # every growing mode, 1 % of its scale each
            v = np.real(vec) if np.any(np.real(vec)) else np.imag(vec)
            x0 = x0 + 1e-2 * v / (np.max(np.abs(v / xs)) or 1.0)
        clipped(x0, sysm.nonnegative)
        period = 1.0 / freq if freq > 0 else 4.0 * tt
        window = max(2.0 * period, 4.0 * tt)
        if freq <= 0 and growth > 0:
            window = max(window, min(1.0 / growth, 40.0 * tt))
        dt = min(period / 25.0, tt / 4.0)           # the first step; then from the local error, ≤ period/24
        unit = "Q [m²/s]" if branch == "free" else "Δp per pair [Pa]"
        log = (lambda m: self.log(f"    {branch} {voltage / KV:.4g} kV, time average of {unit}: {m.strip()}")) \
            if self.log else None
        rel, conf = self.precision
        dt_max = 1.0 / (STEPS_PER_PERIOD * fastest) if fastest > 0 else tt / 4.0
        n = getattr(getattr(self.case, "pump", None), "average_trajectories", 1)
        if n > 1:
            return self._ensemble(branch, voltage, x0, modes, n, dt, window, rel, conf, dt_max, log)
        avg, xe, _ = time_average(sysm, voltage, x0, self.observe(branch), dt, window, rel_ci=rel, confidence=conf,
                                  solver=self.solver, log=log, extras=lambda y: power_balance(sysm, y, voltage),
                                  dt_max=dt_max)
        return avg, xe

    def _ensemble(self, branch, voltage, x0, modes, n, dt, window, rel, conf, dt_max, log):
        """The time average pooled from ``n`` trajectories (``numerics.solvers.ensemble``): the first from
        ``x0``, the others with the growing ``modes`` at random phases and the charge perturbed by 1 %, run where
        ``self.execution`` says (default: the case's ``[pump] average_workers`` local processes)."""
        sysm = self.system
        starts = perturbed_starts(x0, n, sysm.unknown_scales(voltage, x0), sysm.nonnegative, modes,
                                  seed=int(round(voltage)))
        execution = getattr(self, "execution", None) or EnsembleExecution(workers=self.case.pump.average_workers)
        args = {"case": self.case, "refine_extra": self.problem.refine_extra, "voltage": voltage,
                "branch": branch, "closure": self.closure(branch, voltage)}
        avg, _, xe = ensemble_average(trajectory_system, args, starts, voltage, dt, window, rel_ci=rel,
                                      confidence=conf, dt_max=dt_max, solver=self.solver, execution=execution,
                                      key=self.case.input_hash() + branch, log=log)
        return avg, xe

    def steady_free_and_blocked(self, voltage) -> tuple:
        """Steady Q₀ [m²/s] and Δp₀ per pair [Pa] at ``voltage`` [V]: the free state, then the blocked one
        continued from it in Q (no stability check, no time average: a grid study's pair of numbers)."""
        try:
            x, _ = self.steady("free", voltage)
        except ConvergenceError as exc:
            raise exc.add_context(state_text("free")) from None
        self._q0 = q0 = self.observe("free")(x)
        try:
            x, _ = self.steady("blocked", voltage)
        except ConvergenceError as exc:
            raise exc.add_context(state_text("blocked")) from None
        return q0, self.observe("blocked")(x)

    def point(self, voltage):
        """The states at ``voltage`` [V] in solve order (``branches``): {branch: CoupledState}."""
        out = {}
        for branch in self.branches:
            if self.log:   # names the state that runs (a continuation prints nothing until its eigenvalues)
                self.log(f"    {branch} {voltage / KV:.4g} kV: solving")
            try:
                out[branch] = st = self.solve_state(branch, voltage)
            except ConvergenceError as exc:   # name the state; the pump curve adds the voltage
                raise exc.add_context(state_text(branch)) from None
            if branch == "free":
                self._q0 = st.flow_rate
        return out


def trajectory_system(case, refine_extra: int, voltage: float, branch: str, closure: tuple):
    """(system, observe, extras) of ``branch`` of the case's pair cell at ``voltage`` [V] with ``closure``:
    what a trajectory of an ensemble time average integrates in a worker process
    (``numerics.solvers.ensemble``)."""
    from ehdflow.domain.problem import build_problem
    from ehdflow.electric.registry import get_model

    pair = CoupledPair(build_problem(case, refine_extra), case, get_model(case.electric.model), stability=False)
    sysm = pair.system_at(voltage)
    sysm.set_closure(*closure)
    return sysm, pair.observe(branch), lambda y: power_balance(sysm, y, voltage)
