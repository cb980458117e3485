"""The space-charge models: ``unipolar_injection``, ``bipolar_conduction`` and ``injection_conduction``.

All solve the coupled system of ``system.ChargeSystem`` and return an
``ElectricResult`` (see ``ehdflow.electric.registry``). ``state`` carries the solution
of the previous voltage; a continuation step scales it by V_new/V_old
(exact for constant-C injection without diffusion, which is self-similar in V).
"""

from __future__ import annotations

import numpy as np
from scipy.constants import e as E_CHARGE
from scipy.constants import epsilon_0
from scipy.constants import k as K_B

from ehdflow.config.units import MM
from ehdflow.domain.geometry import COLLECTOR, ELECTRODE_NAMES, EMITTER
from ehdflow.electric.charge.injection import make_law
from ehdflow.electric.charge.system import ChargeSystem, Species
from ehdflow.electric.fields import electric_field, midgap_wall_field, peak_field
from ehdflow.electric.ohmic import ohmic_groups
from ehdflow.electric.onsager import onsager_factor
from ehdflow.electric.registry import register
from ehdflow.electric.result import ElectricResult, force_integrals
from ehdflow.errors import CaseError, ConvergenceError
from ehdflow.numerics.diffusion import assemble_diffusion


def _names(currents: dict) -> dict:
    return {ELECTRODE_NAMES.get(t, f"tag{t}"): v for t, v in currents.items()}


class _SpaceChargeModel:
    """Shared driver: build/cache the system, steady or transient solve, outputs. It implements the
    two-way protocol of ``ehdflow.electric.protocol`` (``system``, ``solve(velocity=)``, ``result``)."""

    convects_charge = True  # solve(..., velocity=(u_faces, v_faces)) adds u·∇q to the transport

    def __init__(self):
        self._cache = {}

    def system(self, problem, case, voltage):
        """The potential–charge system of ``problem`` and ``case`` configured for ``voltage`` [V] (cached).

        A CaseError (``check_solver_keys``) for a case that sets a ``[solver]`` key these models do not use."""
        check_solver_keys(case, self.name)
        key = (id(problem), case.input_hash())
        sysm = self._cache.get(key)
        if sysm is None:
            sysm = self.build(problem, case)
            self._cache = {key: sysm}      # one system at a time (a sweep reuses it)
        self.configure(sysm, problem, case, voltage)
        return sysm

    def cold(self, sysm, voltage):
        """Cold start: the Laplace potential and no charge."""
        return sysm.initial(voltage)

    def warm(self, sysm, voltage, state):
        """Continuation start from a previous result's ``state`` (None if unusable)."""
        if state is None or not isinstance(state, dict) or state.get("model") != self.name \
                or state["x"].size != sysm.nvar:
            return None
        return state["x"] * (voltage / state["voltage"])

    def solve(self, problem, case, voltage: float, state=None, velocity=None) -> ElectricResult:
        """Steady solve (or, if ``[charge] transient_time_s`` > 0, a transient from charge-free liquid)."""
        if case.charge.transient_time_s > 0:   # bounded before any work
            check_transient_steps(case, voltage, case.charge.transient_time_s, case.charge.transient_steps)
        sysm = self.system(problem, case, voltage)
        un = None if velocity is None else sysm.faces.normal_velocity(velocity, problem.grid)
        if case.charge.transient_time_s > 0:
            hist = self.transient(problem, case, voltage, case.charge.transient_time_s,
                                  case.charge.transient_steps, velocity=velocity)
            x, diag = hist["x"][-1], {"transient_times_s": hist["t"], "newton_iterations": hist["iterations"]}
        else:
            s = case.solver
            x0 = self.warm(sysm, voltage, state)
            try:
                x, info = sysm.solve_steady(voltage, self.cold(sysm, voltage) if x0 is None else x0, un,
                                            tol=s.nonlinear_tol, max_iter=s.max_nonlinear,
                                            dtau0=1e3 if x0 is not None else 0.1, what=f"{self.name} Newton")
            except ConvergenceError:
                if x0 is None:
                    raise
                x, info = sysm.solve_steady(voltage, self.cold(sysm, voltage), un, tol=s.nonlinear_tol,
                                            max_iter=s.max_nonlinear, what=f"{self.name} Newton (cold restart)")
            diag = {"newton_iterations": info.iterations, "newton_residuals": info.residuals,
                    "newton_steps": info.steps, "wall_time_s": info.wall_time, "continued": x0 is not None}
        return self.result(problem, case, voltage, sysm, x, un, diag)

    def transient(self, problem, case, voltage: float, t_end: float, n_steps: int, x0=None, velocity=None,
                  record_every: int = 1) -> dict:
        """Backward Euler from ``x0`` (default: Laplace potential, no charge) to ``t_end`` [s] in ``n_steps``
        steps (bounded by ``check_transient_steps`` before any work)."""
        check_transient_steps(case, voltage, t_end, n_steps)
        sysm = self.system(problem, case, voltage)
        un = None if velocity is None else sysm.faces.normal_velocity(velocity, problem.grid)
        x = self.cold(sysm, voltage) if x0 is None else np.array(x0, dtype=float)
        dt = t_end / n_steps
        ts, xs, its = [0.0], [x], []
        for step in range(1, n_steps + 1):
            x, info = sysm.step_transient(voltage, x, dt, un)
            its.append(info.iterations)
            if step % record_every == 0 or step == n_steps:
                ts.append(step * dt)
                xs.append(x)
        return {"t": np.array(ts), "x": xs, "iterations": its, "system": sysm}

    def result(self, problem, case, voltage, sysm, x, un, diag) -> ElectricResult:
        grid = problem.grid
        n = sysm.n
        phi = x[:n].reshape(grid.shape)
        op = assemble_diffusion(grid, sysm.eps, problem.electrode_bc(voltage))
        _, _, Ex, Ey = electric_field(op, phi)
        dens = {spc.name: x[(s + 1) * n:(s + 2) * n].reshape(grid.shape) for s, spc in enumerate(sysm.species)}
        q = sum(spc.sign * dens[spc.name] for spc in sysm.species)
        q = np.where(op.fixed, 0.0, q)
        fx, fy = q * Ex, q * Ey
        currents = _names(sysm.electrode_currents(x, voltage, un))
        if problem.geometry.electrodes:
            peak, loc, *rest = peak_field(problem, Ex, Ey, case.output.peak_field_distance_mm * MM)
            arc_max = rest[0] if rest else float("nan")
            mid = midgap_wall_field(problem, Ex, Ey)
        else:
            peak, loc, mid = float(np.max(np.hypot(Ex, Ey))), (np.nan, np.nan), float("nan")
            arc_max = peak
        scalars = {"charge_max_C_m3": float(np.max(np.abs(q))),
                   "charge_min_species_C_m3": float(min(np.min(d) for d in dens.values())),
                   "current_sum_A_m": float(sum(currents.values()))}
        scalars.update(force_integrals(problem, fx, fy))
        scalars.update({f"current_{k}_A_m": v for k, v in currents.items()})
        groups = ohmic_groups(case, voltage)
        groups["C0"] = case.liquid.conductivity_S_m * sysm.length ** 2 / (sysm.eps * case.liquid.mobility_m2_Vs
                                                                           * abs(voltage))
        if not case.charge.diffusion:
            groups["Fe"] = float("inf")
        groups.update(self.extra_groups(sysm, case, voltage, x))
        return ElectricResult(phi=phi, Ex=Ex, Ey=Ey, charge=q, fx=fx, fy=fy, currents=currents, peak_field=peak,
                              peak_field_location=loc, midgap_wall_field=mid, peak_field_arc_max=arc_max,
                              scalars=scalars, groups=groups,
                              diagnostics=diag, notes=self.notes(case),
                              extra_fields=dens if len(dens) > 1 else {},
                              state={"model": self.name, "voltage": voltage, "x": x})

    def extra_groups(self, sysm, case, voltage, x):
        return {}

    def notes(self, case):
        return []


#: backward-Euler steps allowed per fastest charge time scale (finer steps resolve nothing more; they only cost)
STEPS_PER_TIME_SCALE = 200
#: steps always allowed (the default ``charge.transient_steps``), however short the transient
MIN_STEP_LIMIT = 100


def check_transient_steps(case, voltage: float, t_end: float, n_steps: int) -> None:
    """Refuse a transient of ``n_steps`` backward-Euler steps to ``t_end`` [s] at ``voltage`` [V] whose step is
    shorter than 1/``STEPS_PER_TIME_SCALE`` of the fastest charge time scale, the ion transit time G²/(K V) or
    the charge relaxation time ε/σ (``MIN_STEP_LIMIT`` steps are always allowed): a CaseError naming
    ``charge.transient_steps``, the largest count allowed and both time scales [s]."""
    eps = case.liquid.permittivity_rel * epsilon_0
    drift = case.liquid.mobility_m2_Vs * abs(voltage)   # no drift at 0 V: relaxation alone
    transit = (case.geometry.gap_mm * MM) ** 2 / drift if drift > 0 else float("inf")
    relax = eps / case.liquid.conductivity_S_m
    fastest = min(transit, relax)
    limit = max(MIN_STEP_LIMIT, int(np.ceil(STEPS_PER_TIME_SCALE * t_end / fastest)))
    if n_steps > limit:
        raise CaseError("charge.transient_steps", int(n_steps),
                        f"at most {limit} for charge.transient_time_s = {t_end:g} s at {voltage / 1e3:g} kV "
                        f"({STEPS_PER_TIME_SCALE} steps per fastest charge time scale: transit G^2/(K V) = "
                        f"{transit:.3g} s, relaxation eps/sigma = {relax:.3g} s; at least {MIN_STEP_LIMIT})",
                        "each step is a Newton solve of the pair cell: finer steps only cost time")


#: the ``[solver]`` keys of the potential's linear solve, which the space-charge models do not use
LINEAR_SOLVER_KEYS = ("linear_solver", "tol", "max_iterations")


def check_solver_keys(case, model: str) -> None:
    """Refuse a case that sets ``solver.linear_solver``, ``solver.tol`` or ``solver.max_iterations`` away from
    its default for a space-charge ``model``: their coupled potential–charge system is solved by Newton with a
    sparse direct LU, so these keys would be ignored; a CaseError names the first such key, its value and
    every key set (``solver.nonlinear_tol``, ``solver.max_nonlinear`` and ``solver.backend`` do apply)."""
    from ehdflow.config.sections import SolverSection

    default = SolverSection()
    unused = [k for k in LINEAR_SOLVER_KEYS if getattr(case.solver, k) != getattr(default, k)]
    if not unused:
        return
    first = unused[0]
    raise CaseError(f"solver.{first}", getattr(case.solver, first),
                    f"the default {getattr(default, first)!r} with electric.model = {model!r}",
                    "solver." + ", solver.".join(unused) + f" {'is' if len(unused) == 1 else 'are'} not used by the "
                    "space-charge models (their coupled system is solved by Newton with a sparse direct LU): "
                    "remove " + ("it" if len(unused) == 1 else "them") + "; solver.nonlinear_tol, "
                    "solver.max_nonlinear and solver.backend apply")


def _eps_D(case):
    liq = case.liquid
    eps = liq.permittivity_rel * epsilon_0
    D = liq.mobility_m2_Vs * K_B * liq.temperature_K / E_CHARGE if case.charge.diffusion else 0.0
    return eps, D


@register
class UnipolarInjection(_SpaceChargeModel):
    """One positive species injected at the emitter; Poisson with space charge."""

    name = "unipolar_injection"

    def build(self, problem, case):
        eps, D = _eps_D(case)
        K = case.liquid.mobility_m2_Vs
        return ChargeSystem(problem.grid, problem.electrode_bc(1.0), eps, [Species("q", 1.0, K, D)],
                            problem.geometry.gap, backend=case.solver.backend,
                            scheme=case.charge.transport_scheme)

    def configure(self, sysm, problem, case, voltage):
        law = make_law(case.charge, sysm.eps, case.liquid.temperature_K, voltage, sysm.length)
        sysm.injection = {0: (EMITTER, law)}
        self.law = law

    def extra_groups(self, sysm, case, voltage, x):
        f = sysm.faces
        m = f.tag == EMITTER
        En = f.normal_field(x[:sysm.n], voltage)
        q0 = self.law(f.into_liquid[m] * En[m])[0]
        q0_mean = float(np.sum(q0 * f.area[m]) / np.sum(f.area[m])) if np.any(m) else 0.0
        return {"C": q0_mean * sysm.length ** 2 / (sysm.eps * abs(voltage))}

    def notes(self, case):
        return [f"unipolar injection ({case.charge.injection_law} law) at the emitter; collector absorbs; "
                "C is the emitter-averaged injected density in units of eps V/d^2 (d = gap)"]


@register
class BipolarConduction(_SpaceChargeModel):
    """EHD conduction: n+ and n- from field-enhanced dissociation, Langevin recombination."""

    name = "bipolar_conduction"

    def build(self, problem, case):
        eps, D = _eps_D(case)
        liq, ch = case.liquid, case.charge
        Kp, Km = liq.mobility_m2_Vs, liq.mobility_m2_Vs * ch.mobility_ratio
        rate = (Kp + Km) / eps                  # Langevin k_r / e  [m³/(C·s)] on charge densities
        p_eq = liq.conductivity_S_m / (Kp + Km)  # sigma0 = e (K+ + K-) n_eq
        T = liq.temperature_K
        enhanced = ch.field_enhanced_dissociation

        def source(qs, Emag):
            p, m = qs
            F = onsager_factor(Emag, eps, T) if enhanced else 1.0
            S = rate * (p_eq ** 2 * F - p * m)
            return [S, S], [[-rate * m, -rate * p], [-rate * m, -rate * p]]

        sysm = ChargeSystem(problem.grid, problem.electrode_bc(1.0), eps,
                            [Species("n_plus_C_m3", 1.0, Kp, D * 1.0), Species("n_minus_C_m3", -1.0, Km,
                                                                               D * ch.mobility_ratio)],
                            problem.geometry.gap, source=source, backend=case.solver.backend,
                            scheme=case.charge.transport_scheme)
        sysm.p_eq = p_eq
        sysm.time_scale = eps / liq.conductivity_S_m
        return sysm

    def configure(self, sysm, problem, case, voltage):
        sysm.injection = {}

    def cold(self, sysm, voltage):
        return self.equilibrium(sysm, voltage)

    def warm(self, sysm, voltage, state):
        if state is None or not isinstance(state, dict) or state.get("model") != self.name \
                or state["x"].size != sysm.nvar:
            return None
        x = state["x"].copy()                    # densities do not scale with V; the potential does
        x[:sysm.n] *= voltage / state["voltage"]
        return x

    def equilibrium(self, sysm, voltage):
        x = sysm.initial(voltage)
        x[sysm.n:] = np.tile(np.where(sysm.free, sysm.p_eq, 0.0), 2)
        return x

    def extra_groups(self, sysm, case, voltage, x):
        return {"n_eq_m3": sysm.p_eq / E_CHARGE}

    def notes(self, case):
        return ["bipolar EHD conduction: both electrodes non-injecting; dissociation "
                + ("k_d0 F(w) (Onsager)" if case.charge.field_enhanced_dissociation else "k_d0 (no field effect)")
                + ", Langevin recombination; densities in extra_fields as charge densities e n [C/m3]"]


@register
class InjectionConduction(_SpaceChargeModel):
    """Unipolar injection at the emitter into a conducting liquid (bipolar conduction + injected ions).

    Species: injected positive ions i (mobility K_i = ``injected_mobility_ratio`` K+, boundary
    density q0(E) at the emitter from the ``[charge]`` injection law), and the dissociation
    products p = e n+ (K+) and m = e n- (K- = ``mobility_ratio`` K+). Langevin recombination of
    m with both positive species, rate (K_a + K_-)/eps on charge densities; generation as in
    bipolar_conduction, (K+ + K-)/eps p_eq^2 F(E). Both electrodes absorb every species.
    """

    name = "injection_conduction"

    def build(self, problem, case):
        eps, D = _eps_D(case)
        liq, ch = case.liquid, case.charge
        Kp = liq.mobility_m2_Vs
        Km, Ki = Kp * ch.mobility_ratio, Kp * ch.injected_mobility_ratio
        rate_p, rate_i = (Kp + Km) / eps, (Ki + Km) / eps   # Langevin k_r / e [m³/(C·s)]
        p_eq = liq.conductivity_S_m / (Kp + Km)              # sigma0 = e (K+ + K-) n_eq (no injection)
        T = liq.temperature_K
        enhanced = ch.field_enhanced_dissociation

        def source(qs, Emag):
            i, p, m = qs
            F = onsager_factor(Emag, eps, T) if enhanced else 1.0
            gen = rate_p * p_eq ** 2 * F
            rec_p, rec_i = rate_p * p * m, rate_i * i * m
            zero = np.zeros_like(i)
            S = [-rec_i, gen - rec_p, gen - rec_p - rec_i]
            dS = [[-rate_i * m, zero, -rate_i * i],
                  [zero, -rate_p * m, -rate_p * p],
                  [-rate_i * m, -rate_p * m, -rate_p * p - rate_i * i]]
            return S, dS

        species = [Species("n_inj_C_m3", 1.0, Ki, D * ch.injected_mobility_ratio),
                   Species("n_plus_C_m3", 1.0, Kp, D),
                   Species("n_minus_C_m3", -1.0, Km, D * ch.mobility_ratio)]
        sysm = ChargeSystem(problem.grid, problem.electrode_bc(1.0), eps, species, problem.geometry.gap,
                            source=source, backend=case.solver.backend,
                            scheme=case.charge.transport_scheme)
        sysm.p_eq = p_eq
        sysm.time_scale = eps / liq.conductivity_S_m
        return sysm

    def configure(self, sysm, problem, case, voltage):
        law = make_law(case.charge, sysm.eps, case.liquid.temperature_K, voltage, sysm.length)
        sysm.injection = {0: (EMITTER, law)}
        self.law = law

    def cold(self, sysm, voltage):
        """Cold start: the Laplace potential, conduction equilibrium p = m = p_eq, no injected ions."""
        x = sysm.initial(voltage)
        n = sysm.n
        x[2 * n:] = np.tile(np.where(sysm.free, sysm.p_eq, 0.0), 2)
        return x

    def warm(self, sysm, voltage, state):
        """Continuation: potential and injected density scaled by V_new/V_old, n+ and n- kept."""
        if state is None or not isinstance(state, dict) or state.get("model") != self.name \
                or state["x"].size != sysm.nvar:
            return None
        x = state["x"].copy()
        x[:2 * sysm.n] *= voltage / state["voltage"]
        return x

    def extra_groups(self, sysm, case, voltage, x):
        out = UnipolarInjection.extra_groups(self, sysm, case, voltage, x)
        out["n_eq_m3"] = sysm.p_eq / E_CHARGE
        return out

    def notes(self, case):
        return [f"injection ({case.charge.injection_law} law) at the emitter into a conducting liquid: injected "
                "ions n_inj plus n+/n- from dissociation "
                + ("k_d0 F(w) (Onsager)" if case.charge.field_enhanced_dissociation else "k_d0 (no field effect)")
                + ", Langevin recombination of n- with both positive species; electrodes absorb; densities in "
                "extra_fields as charge densities [C/m3]; C is the emitter-averaged injected density in units "
                "of eps V/d^2"]


def equilibrium_density(case) -> float:
    """e n_eq = σ₀/(K₊ + K₋) [C/m³] of a bipolar case."""
    liq = case.liquid
    return liq.conductivity_S_m / (liq.mobility_m2_Vs * (1.0 + case.charge.mobility_ratio))


__all__ = ["UnipolarInjection", "BipolarConduction", "InjectionConduction", "equilibrium_density", "COLLECTOR"]
