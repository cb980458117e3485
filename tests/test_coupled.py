"""The monolithic two-way solve of one pair cell: Jacobian, Newton, energy balance, limits, Picard, stability.

A coarse grid of the shipped 1.2 mm pair (h_min 0.05 mm, h_max 0.4 mm) keeps
each solve to a few seconds; the physics checked does not depend on the grid.
"""

import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.constants import epsilon_0

from ehdflow.config.case import case_from_dict, load_case
from ehdflow.coupled.pair import CoupledPair
from ehdflow.coupled.system import CoupledSystem
from ehdflow.domain.problem import build_problem
from ehdflow.electric.registry import get_model
from ehdflow.errors import ConvergenceError
from ehdflow.numerics.solvers.bdf import batch_interval, bdf2
from ehdflow.numerics.solvers.newton import attained, newton_steady
from ehdflow.pump.pair import pair_pump_point
from ehdflow.verification.plates import plate_problem

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "paper_pump_curve.toml"
COARSE = ["grid.h_min_mm=0.05", "grid.h_max_mm=0.4"]


def _system(overrides=(), voltage=1000.0):
    case = load_case(CASE, [*COARSE, *overrides])
    problem = build_problem(case)
    model = get_model(case.electric.model)
    electric = model.solve(problem, case, voltage)
    ch = model.system(problem, case, voltage)
    rho = case.liquid.density_kg_m3 if case.flow.inertia else 0.0
    cs = CoupledSystem(ch, ~problem.tags.fluid, rho, case.liquid.viscosity_Pa_s)
    return case, problem, model, cs, cs.pack(electric.state["x"])


@pytest.fixture(scope="module")
def point():
    case = load_case(CASE, COARSE)
    problem = build_problem(case)
    model = get_model(case.electric.model)
    pair = CoupledPair(problem, case, model, solver="superlu")
    return case, problem, pair, pair.point(1000.0)


@pytest.mark.parametrize("mode", ["gradient", "flow"])
@pytest.mark.parametrize("inertia", [True, False])
def test_jacobian_matches_central_differences(mode, inertia):
    _, _, _, cs, x = _system([f"flow.inertia={str(inertia).lower()}"])
    rng = np.random.default_rng(1)
    ch = cs.charge
    x = x.copy()
    x[ch.n:ch.nvar] += np.where(np.tile(ch.free, len(ch.species)), 1e-3 * rng.random(ch.n * len(ch.species)), 0)
    x[cs.sl_f] = 1e-3 * rng.standard_normal(cs.nf)
    x[cs.ig] = 5.0
    cs.set_closure(mode, 1e-7)
    V = 1000.0
    R, J = cs.evaluate(x, V)
    s = cs.scales(V)
    # perturb each block separately so no coupling block hides behind a diagonal one
    blocks = {"potential": slice(0, ch.n), "charge": slice(ch.n, ch.nvar), "flow": cs.sl_f, "G": slice(cs.ig, cs.n)}
    size = {"potential": 1.0, "charge": 1e-4, "flow": 1e-3, "G": 1.0}
    for name, sl in blocks.items():
        d = np.zeros(cs.n)
        d[sl] = size[name] * rng.standard_normal(d[sl].size)
        eps = 1e-5
        Rp, _ = cs.evaluate(x + eps * d, V, jacobian=False)
        Rm, _ = cs.evaluate(x - eps * d, V, jacobian=False)
        fd, an = (Rp - Rm) / (2 * eps), J @ d
        ref = np.max(np.abs(an / s))
        assert ref > 0, name
        assert np.max(np.abs((fd - an) / s)) <= 1e-7 * ref, name


def test_coupling_blocks_are_not_empty():
    _, _, _, cs, x = _system()
    x = x.copy()
    x[cs.sl_f] = 1e-3
    _, J = cs.evaluate(x, 1000.0)
    J = J.tocsr()
    assert abs(J[:cs.ne, cs.ne:cs.ig]).sum() > 0       # u·∇q in the charge transport
    assert abs(J[cs.ne:cs.ig, :cs.ne]).sum() > 0       # qE in the momentum equation


def test_newton_converges_quadratically():
    _, _, _, cs, x0 = _system()
    cs.set_closure("gradient", 0.0)
    x, info = newton_steady(cs, 1000.0, x0, tol=1e-12, solver="superlu", max_iter=80,
                            newton_switch=1e-2)
    r = np.array(info.residuals)
    newton = [k for k, dt in enumerate(info.pseudo_steps, start=1) if np.isinf(dt)]
    tail = [k for k in newton if r[k - 1] < 1e-3 and r[k] > 1e-14]
    assert len(tail) >= 2, r
    # quadratic: log r_k / log r_{k-1} approaches 2 (1.6 allows for the constant)
    orders = [np.log(r[k]) / np.log(r[k - 1]) for k in tail]
    assert max(orders) > 1.6, (orders, r)
    assert r[-1] <= 1e-12


def test_energy_identity_closes_and_efficiency_is_below_one(point):
    _, _, _, states = point
    for st in states.values():
        pw = st.power
        assert pw["energy_identity_residual"] < 1e-8, st.branch
        assert pw["electric_power_W_m"] > 0
        assert pw["ohmic_power_W_m"] > 0
        assert pw["coulomb_work_W_m"] == pytest.approx(pw["convective_power_W_m"], rel=1e-10, abs=1e-30)
    loaded = states["loaded"]
    hydraulic = loaded.flow_rate * loaded.pressure_rise
    assert 0 < hydraulic < loaded.power["coulomb_work_W_m"] < loaded.power["electric_power_W_m"]
    assert states["free"].power["coulomb_work_W_m"] > 0


def test_states_bracket_the_characteristic(point):
    _, _, _, states = point
    free, loaded, blocked = states["free"], states["loaded"], states["blocked"]
    assert free.flow_rate > 0 and blocked.pressure_rise > 0
    assert loaded.flow_rate == pytest.approx(0.5 * free.flow_rate, rel=1e-10)
    assert 0 < loaded.pressure_rise < blocked.pressure_rise
    assert abs(blocked.flow_rate) == 0.0
    for st in states.values():
        assert st.flow_state in ("steady_stable", "steady_unstable", "time_averaged")


def test_steady_free_and_blocked_are_the_point_s_states(point):
    """The grid study's pair of numbers (free, then blocked continued from it in Q, no stability check)
    are the pump point's Q₀ and Δp₀, reached through its prescribed-flow states, to 1e-6."""
    case, problem, _, states = point
    fresh = CoupledPair(problem, case, get_model(case.electric.model), solver="superlu", stability=False,
                        average=False)
    q0, dp0 = fresh.steady_free_and_blocked(1000.0)
    assert q0 == pytest.approx(states["free"].flow_rate, rel=1e-6)
    assert dp0 == pytest.approx(states["blocked"].pressure_rise, rel=1e-6)


def test_two_way_changes_the_one_way_numbers(point):
    """The flow convects the charge: at 1 kV on HFE-7300 one-way Stokes overstates Q0 and dp0."""
    case, problem, _, states = point
    c1 = load_case(CASE, [*COARSE, "flow.coupling='one_way'", "flow.inertia=false"])
    one = pair_pump_point(build_problem(c1), c1, 1000.0, get_model(c1.electric.model))
    assert one.scalars["free_flow_rate_m2_s"] > 2 * states["free"].flow_rate
    assert one.scalars["blocked_pressure_rise_Pa"] > 1.2 * states["blocked"].pressure_rise
    assert one.scalars["validity_warnings"], "one-way beyond its range must warn"
    assert any("flow.coupling" in w for w in one.scalars["validity_warnings"])


def test_blocked_plates_hold_the_space_charge_limited_pressure():
    """Plates with strong injection, no diffusion, two-way: the force is a gradient, the liquid stays at
    rest, and the pressure rise across the gap is the electric pressure (9/8) εV²/d² (first order in h)."""
    d, V = 1e-3, 1000.0
    case = case_from_dict({"charge": {"diffusion": False, "injection_strength_C": 1e4},
                           "solver": {"max_nonlinear": 200}})
    eps = case.liquid.permittivity_rel * epsilon_0
    problem = plate_problem(800, d, nx=4)
    model = get_model("unipolar_injection")
    r = model.solve(problem, case, V)
    ch = model.system(problem, case, V)
    cs = CoupledSystem(ch, None, case.liquid.density_kg_m3, case.liquid.viscosity_Pa_s)
    cs.set_closure("flow", 0.0)
    # C = 1e4: the injected density is 1e4 charge scales, so the scaled charge residual has a round-off
    # floor near 4e-7 on 800 cells (measured); 1e-6 is well inside the discretisation error
    x, _ = newton_steady(cs, V, cs.pack(r.state["x"]), tol=1e-6, solver="superlu")
    fl = cs.flow
    u = x[cs.sl_f][:fl.n_u + fl.n_v]
    fs = eps * V ** 2 / d ** 3
    assert np.max(np.abs(u)) < 1e-9 * fs * d ** 2 / case.liquid.viscosity_Pa_s
    _, fv = cs.coulomb_force(x[cs.sl_e])
    from ehdflow.flow.parameters import FlowParameters, make_solution

    sol = make_solution(fl, x[cs.sl_f], FlowParameters(case.liquid.density_kg_m3, case.liquid.viscosity_Pa_s))
    prof = sol.p.mean(axis=0)
    dyf = np.asarray(problem.grid.dyf)
    # force on the y-faces between the centres: the centre-to-centre pressure difference balances it exactly
    fy_faces = fv.reshape(problem.grid.nx, -1).mean(axis=0)
    assert prof[-1] - prof[0] == pytest.approx(float(np.sum(fy_faces * dyf[1:-1])), rel=1e-8)
    q = cs.net_charge(x[cs.sl_e]).reshape(problem.grid.shape).mean(axis=0)
    phi = x[:ch.n].reshape(problem.grid.shape).mean(axis=0)
    # the half cells at the walls: the field there from the wall potentials
    dy = problem.grid.dy
    half = q[0] * (V - phi[0]) / (dy[0] / 2) * dy[0] / 2 + q[-1] * (phi[-1] - 0.0) / (dy[-1] / 2) * dy[-1] / 2
    exact = 9.0 / 8.0 * eps * V ** 2 / d ** 2
    assert prof[-1] - prof[0] + half == pytest.approx(exact, rel=1e-2)


@pytest.mark.slow
def test_two_way_agrees_with_a_tightly_converged_picard_run():
    """Same grid, same liquid (ten times the viscosity, where alternating solves converge), 1 kV."""
    over = [*COARSE, "liquid.viscosity_Pa_s=1.18e-2", "flow.inertia=false"]
    cp = load_case(CASE, [*over, "flow.coupling='picard'", "flow.coupling_tol=1e-7", "flow.max_coupling=300",
                          "flow.coupling_relaxation=0.5"])
    picard = pair_pump_point(build_problem(cp), cp, 1000.0, get_model(cp.electric.model))
    cm = load_case(CASE, over)
    mono = pair_pump_point(build_problem(cm), cm, 1000.0, get_model(cm.electric.model))
    assert picard.coupling_history[-1] <= 1e-7
    assert mono.scalars["free_flow_rate_m2_s"] == pytest.approx(picard.scalars["free_flow_rate_m2_s"], rel=1e-4)
    assert mono.scalars["blocked_pressure_rise_Pa"] == pytest.approx(picard.scalars["blocked_pressure_rise_Pa"],
                                                                     rel=1e-4)


def test_leading_eigenvalue_is_the_decay_rate_of_a_perturbation(point):
    """Start BDF2 from the steady blocked state plus its leading eigenvector: the perturbation decays at the
    eigenvalue's rate (real leading eigenvalue, stable state)."""
    case, problem, pair, states = point
    from ehdflow.numerics.solvers.eigen import leading_eigenvalues

    st = states["blocked"]
    cs = pair.system
    cs.set_closure("flow", 0.0)
    _, J = cs.evaluate(st.x, 1000.0)
    lead = leading_eigenvalues(J, cs.mass(), k=6)
    sigma = lead.eigenvalues[0]
    assert sigma.real < 0
    if abs(sigma.imag) > 1e-6 * abs(sigma.real):
        pytest.skip("leading mode oscillates on this grid; the decay test needs a real eigenvalue")
    v = np.real(lead.vector)
    xs = cs.unknown_scales(1000.0, st.x)
    amp = 1e-4
    x0 = st.x + amp * v / np.max(np.abs(v / xs))
    T = 0.5 / abs(sigma.real)
    n = 200
    dist = []

    def observe(x):
        dist.append(float(np.max(np.abs((x - st.x) / xs))))
        return 0.0

    bdf2(cs, 1000.0, x0, T / n, n, observe, solver="superlu", tol=1e-12)
    rate = np.log(dist[-1] / dist[n // 2]) / (T / 2)
    assert rate == pytest.approx(sigma.real, rel=0.03)


def test_batch_interval_covers_the_mean_of_independent_windows():
    rng = np.random.default_rng(3)
    hits = 0
    for _ in range(400):
        w = rng.normal(1.0, 0.1, size=8)
        hits += abs(w.mean() - 1.0) <= batch_interval(w)
    assert 0.92 <= hits / 400 <= 0.98                  # a 95 % interval


def test_physical_defaults_in_schema_and_shipped_cases():
    from ehdflow.config.flow import FlowSection

    assert FlowSection().coupling == "two_way" and FlowSection().inertia is True
    for path in [CASE, *sorted((ROOT / "cases" / "gap_family").glob("*.toml"))]:
        flow = tomllib.loads(path.read_text()).get("flow", {})
        assert flow.get("coupling", "two_way") == "two_way", path
        assert flow.get("inertia", True) is True, path


def test_time_average_of_a_perturbed_stable_state_returns_its_steady_value(point):
    """The whole averaging protocol (BDF2 windows, burn-in, batch means) on the blocked state: started off
    the steady state, the mean pressure rise is the steady one and its interval is tight."""
    case, problem, pair, states = point
    st = states["blocked"]
    cs = pair.system
    cs.set_closure("flow", 0.0)
    avg, x = pair._average("blocked", 1000.0, st.x, None, 0.0)
    assert avg.converged and avg.windows >= 4
    assert avg.mean == pytest.approx(st.pressure_rise, rel=1e-3)
    assert avg.ci95 < 0.02 * abs(avg.mean)
    assert abs(cs.flow_rate(x)) < 1e-9 * abs(states["free"].flow_rate)   # blocked at every instant


def test_unsteady_energy_identity_is_the_stored_energy_rate(point):
    """Off a steady state, V·I − (P_ohm + P_conv + P_diff) is exactly Σ_k s_k Σ_i φ_i |Ω_i| ∂q_k/∂t
    (the discrete rate of change of the stored electric energy), with ∂q/∂t the backward-Euler
    difference of one time step; so its time average over a window is ΔW/T and vanishes for long
    windows (``energy.averaged_power_balance``)."""
    from ehdflow.coupled.energy import averaged_power_balance, power_balance

    _, _, pair, states = point
    cs = pair.system
    cs.set_closure("gradient", 0.0)
    V = 1000.0
    ch = cs.charge
    n = ch.n
    rng = np.random.default_rng(0)
    x0 = states["free"].x.copy()
    x0[n:cs.ne] *= 1 + 0.2 * rng.random(cs.ne - n) * np.tile(ch.free, len(ch.species))
    for dt in (ch.transit_time(V) / 10, ch.transit_time(V) / 100):
        xn, _, _ = bdf2(cs, V, x0, dt, 1, lambda y: 0.0, solver="superlu", tol=1e-12)
        pw = power_balance(cs, xn, V)
        gap = pw["electric_power_W_m"] - (pw["ohmic_power_W_m"] + pw["convective_power_W_m"]
                                          + pw["diffusive_power_W_m"])
        stored = sum(spc.sign * np.sum(np.where(ch.free, xn[:n] * ch.area * (xn[(k + 1) * n:(k + 2) * n]
                                                                            - x0[(k + 1) * n:(k + 2) * n]) / dt, 0))
                     for k, spc in enumerate(ch.species))
        assert abs(gap) > 1e-2 * pw["electric_power_W_m"]          # the state is far from steady
        assert gap == pytest.approx(stored, rel=1e-7)
        assert averaged_power_balance(pw)["energy_identity_residual"] == pytest.approx(
            abs(gap) / max(abs(pw["electric_power_W_m"]), abs(pw["ohmic_power_W_m"])), rel=1e-12)


@pytest.mark.parametrize("branch", ["free"])
def test_continuation_does_not_depend_on_the_voltage_step(branch):
    """The free branch followed up from rest is the same whether 1 → 2 kV is taken in one step or
    four: the predictor's step halving keeps the continuation on its branch. (The blocked state is
    not unique here: the two paths reach two stable steady states whose G differs by 2.4e-4 and
    whose fields differ by 8.5 % of their scales; docs/coupled.md, "Uniqueness".)"""
    case = load_case(CASE, COARSE)
    problem = build_problem(case)
    model = get_model(case.electric.model)
    out = []
    for path in ([1000.0, 2000.0], [1000.0, 1250.0, 1500.0, 1750.0, 2000.0]):
        pair = CoupledPair(problem, case, model, solver="superlu", stability=False, average=False)
        for V in path:
            x, _ = pair.steady(branch, V)
        cs = pair.system
        out.append(cs.flow_rate(x) if branch == "free" else float(x[cs.ig]))
    assert out[1] == pytest.approx(out[0], rel=1e-6)


def test_residual_depends_on_the_voltage_it_is_evaluated_at_not_the_configured_one():
    """The constant injection law q₀ = C ε V/d² enters the residual at the voltage of the evaluation:
    a system configured at 1 kV and evaluated at 1.5 kV gives the residual of one configured at
    1.5 kV. (Before, q₀ was frozen at the configured voltage, so the continuation tangent
    J dx/dV = −∂R/∂V lacked dq₀/dV and the predictor's error grew linearly in ΔV.)"""
    case, problem, model, cs, x = _system()
    ch = model.system(problem, case, 1000.0)
    R_configured_low = ch.evaluate(x[cs.sl_e], 1500.0, jacobian=False)[0]
    ch = model.system(problem, case, 1500.0)
    R_configured_here = ch.evaluate(x[cs.sl_e], 1500.0, jacobian=False)[0]
    assert np.array_equal(R_configured_low, R_configured_here)
    # and the injected density is C ε V/d² at the evaluated voltage
    qb = ch._boundary_density(0, ch.faces.normal_field(x[:ch.n], 1500.0), 1500.0)[0]
    C, eps, d = case.charge.injection_strength_C, ch.eps, ch.length
    assert qb.max() == pytest.approx(C * eps * 1500.0 / d ** 2, rel=1e-14)


def test_stability_search_finds_a_hopf_mode_behind_slower_stable_modes():
    """A real system with 20 stable real modes in [−6, −1] s⁻¹, stable pairs, algebraic rows and one
    growing pair σ = 1.15 ± 12.6i s⁻¹ (the blocked 1.2 mm pump's mode at 2 kV): the search about 0 alone
    returns only stable modes (the miss this test pins); with complex shifts near the imaginary axis the
    leading eigenvalue is the growing one, to 1e-8, with its frequency 12.6/(2π) Hz."""
    import scipy.sparse as sp

    from ehdflow.numerics.solvers.eigen import leading_eigenvalues

    blocks, mass = [], []
    for lam in np.linspace(-1.0, -6.0, 20):
        blocks.append(sp.csr_matrix([[-lam]]))
        mass.append(1.0)
    for a, w in [(-3.0, 2.0), (-4.0, 5.0), (1.15, 12.6), (-8.0, 30.0)]:
        blocks.append(sp.csr_matrix([[-a, -w], [w, -a]]))
        mass += [1.0, 1.0]
    for _ in range(5):
        blocks.append(sp.csr_matrix([[2.0]]))
        mass.append(0.0)
    J, m = sp.block_diag(blocks).tocsc(), np.array(mass)
    assert leading_eigenvalues(J, m, shifts=(0.0,), k=6).growth_rate < 0
    st = leading_eigenvalues(J, m, shifts=(0.0, 6 + 12j, 6 + 36j), k=6)
    assert st.eigenvalues[0] == pytest.approx(1.15 + 12.6j, abs=1e-8)
    assert st.frequency_Hz == pytest.approx(12.6 / (2 * np.pi), rel=1e-9)
    assert np.sum(np.isclose(st.eigenvalues, 1.15 + 12.6j)) == 1       # found from two shifts, kept once


def test_a_real_mode_found_from_a_complex_shift_does_not_oscillate():
    """A real growing eigenvalue returned by a complex-shift search carries an imaginary part of round-off
    size (the coarse blocked pump at 2 kV: 2.367 − 1.1e-13i s⁻¹). Its frequency is 0, not 1.8e-14 Hz:
    a time average would otherwise size its windows by a period of 10¹³ s (it did; the run never ended)."""
    from ehdflow.numerics.solvers.eigen import Stability, oscillation_Hz

    st = Stability(np.array([2.367 - 1.119e-13j, -3.0 + 0.0j]), np.zeros(3))
    assert st.frequency_Hz == 0.0 and oscillation_Hz(2.367 - 1.119e-13j) == 0.0
    assert oscillation_Hz(1.148 + 12.61j) == pytest.approx(12.61 / (2 * np.pi), rel=1e-12)
    assert oscillation_Hz(0.5 + 1e-6j) == pytest.approx(1e-6 / (2 * np.pi))      # slow, but a real oscillation


def test_growing_modes_are_every_unstable_mode_once():
    """Two growing modes, a real one and a complex pair (listed once), behind stable ones: ``growing_modes``
    returns both, leading first, and nothing of the stable modes."""
    import scipy.sparse as sp

    from ehdflow.numerics.solvers.eigen import leading_eigenvalues

    blocks = [sp.csr_matrix([[-lam]]) for lam in (0.4, *np.linspace(-1.0, -6.0, 12))]
    blocks += [sp.csr_matrix([[-a, -w], [w, -a]]) for a, w in [(0.9, 5.0), (-1.5, 3.0), (-2.0, 8.0)]]
    J = sp.block_diag(blocks).tocsc()
    st = leading_eigenvalues(J, np.ones(J.shape[0]), shifts=(0.0, 0.5 + 5.0j), k=6)
    assert st.eigenvalues[0] == pytest.approx(0.9 + 5.0j, abs=1e-8) or st.eigenvalues[0] == pytest.approx(
        0.9 - 5.0j, abs=1e-8)
    modes = st.growing_modes()
    assert len(modes) == 2
    for y, sig in zip(modes, (0.9 + 5.0j, 0.4)):
        assert np.linalg.norm(J @ y + sig * y) < 1e-8 * np.linalg.norm(y) or \
            np.linalg.norm(J @ y + np.conj(sig) * y) < 1e-8 * np.linalg.norm(y)


def test_growing_modes_list_a_complex_pair_once():
    """A real-arithmetic search about 0 returns both members σ, σ̄ of a growing pair; ``growing_modes``
    lists the pair once (with the real growing mode beside it: two modes, not three)."""
    import scipy.sparse as sp

    from ehdflow.numerics.solvers.eigen import leading_eigenvalues

    blocks = [sp.csr_matrix([[-lam]]) for lam in (0.2, -3.0, -4.0, -5.0, -6.0, -7.0, -8.0, -9.0, -10.0)]
    blocks += [sp.csr_matrix([[-0.3, -0.5], [0.5, -0.3]])]
    J = sp.block_diag(blocks).tocsc()
    st = leading_eigenvalues(J, np.ones(J.shape[0]), shifts=(0.0,), k=6)
    growing = [s for s in st.eigenvalues if s.real > 0]
    assert len(growing) == 3                              # 0.3 ± 0.5i and 0.2, as the search returns them
    assert len(st.growing_modes()) == 2


def test_newton_stops_at_its_round_off_floor():
    """A tolerance below what the arithmetic can resolve: Newton stops where every residual component
    is at its round-off floor ε(|J||x|)_i (flagged), at the state a reachable tolerance gives; a state
    that is merely close is not accepted (a component at 50x its floor; three iterations from the cold
    start raise)."""
    _, _, _, cs, x0 = _system()
    cs.set_closure("gradient", 0.0)
    x_ref, info_ref = newton_steady(cs, 1000.0, x0, tol=1e-12, solver="superlu", max_iter=80, newton_switch=1e-2)
    assert not info_ref.round_off_limited
    x, info = newton_steady(cs, 1000.0, x0, tol=1e-14, solver="superlu", max_iter=80, newton_switch=1e-2)
    assert info.round_off_limited and 1e-14 < info.residuals[-1] <= 1e-12
    scale = cs.unknown_scales(1000.0, x_ref)
    assert np.max(np.abs(x - x_ref) / scale) < 1e-9
    R, J = cs.evaluate(x, 1000.0)
    scales = cs.scales(1000.0)
    assert attained(R, J, x, scales, 1e-14)
    # one residual component pushed to 50x its floor, still inside the tolerance window: not attained
    J = J.tocsr()
    floor = 4.0 * np.finfo(float).eps * (abs(J) @ np.abs(x))
    i = int(np.argmax(floor / scales))
    row = J.getrow(i)
    j = int(row.indices[np.argmax(np.abs(row.data))])
    x_bad = x.copy()
    x_bad[j] += 50.0 * floor[i] / J[i, j]
    R_bad, J_bad = cs.evaluate(x_bad, 1000.0)
    assert not attained(R_bad, J_bad, x_bad, scales, 1e-14)
    with pytest.raises(ConvergenceError):
        newton_steady(cs, 1000.0, x0, tol=1e-14, solver="superlu", max_iter=3, newton_switch=1e-2)
