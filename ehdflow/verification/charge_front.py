"""A charge front carried by a prescribed vortical through-flow: an exact steady solution of pure advection.

On the box [0, L]² the stream function of a through-flow with a superposed vortex cell,

    ψ(x, y) = U (y − A L sin(πx/L) sin(πy/L) / π),
    u = ∂ψ/∂y = U (1 − A sin(πx/L) cos(πy/L)),      v = −∂ψ/∂x = U A cos(πx/L) sin(πy/L),

is divergence-free, has u ≥ U(1 − A) > 0 for A < 1 (no closed streamline: every streamline enters at
x = 0 and leaves at x = L), and ψ is constant on the walls y = 0 (ψ = 0) and y = L (ψ = UL), so they
carry no flux. ``A_VORTEX = 0.7``: u varies between 0.3 U and 1.7 U and a streamline entering at
y = 0.43 L rises to y = 0.64 L at x = L/2 and returns (the streamlines bend by about a fifth of the box
across the grid).

Without diffusion, ∇·(u q) = u·∇q = 0 and q = f(ψ) is the exact steady solution for inflow data
q(0, y) = f(ψ(0, y)) (u·∇ψ = 0). The front is

    f(ψ) = q₀ ½ (1 + tanh((ψ − ψ_c)/δ)),     ψ_c = ``PSI_FRONT`` U L,

sharp for δ = ``DELTA_SHARP`` (1e-6 UL: a width of at most 3e-6 L, a thousandth of the finest cell here,
so on every grid it is a contact discontinuity cutting obliquely through the cells) and smooth for
δ = ``DELTA_SMOOTH`` (UL/10).

The discrete problem (``front_problem``) uses the production face list and kernels: the faces of
``electric.charge.faces.build_faces`` (from a potential operator with Dirichlet "electrodes" on x = 0 and
x = L, insulating walls y = 0, L: interior faces, inflow faces at x = 0, outflow faces at x = L, no wall
faces), face-normal velocities from differences of ψ at each face's end nodes over its length (so the
discrete divergence of every cell vanishes to round-off: the sum telescopes), inflow faces holding the
exact face average of f(ψ) (ψ(0, y) = U y is linear there: the average is closed-form, ``Front.mean``),
and outflow faces the boundary value 0 of an absorbing electrode (never used: the flow leaves there).

Schemes (``SCHEMES``, or any callable of the same contract): ``scheme(problem, q, backend, jacobian=True)
-> (F, J)``, the face fluxes F (left → right, per unit depth) and the Jacobian J = ∂R/∂q (sparse; None
when ``jacobian`` is false) of the cell residual R = Σ_faces ±F. Built in: "upwind", the Scharfetter–Gummel kernel
(``numerics.kernels.charge_transport.face_coefficients``) at D = 0, which is pure upwind (also under its
``ChargeSystem`` name "exponential_fitting"); "tvd", the limited second-order kernel
(``numerics.kernels.charge_tvd``) through ``electric.charge.faces.tvd_face_fluxes``, the reconstruction
``ChargeSystem`` uses, with its limiter ε (``faces.limiter_epsilon4`` with q_s = q₀, d = L). A new scheme is
one function and one line in ``SCHEMES``.

``solve_front`` solves the steady discrete problem R(q) = 0 by damped Newton
(``numerics.solvers.newton.newton_damped``: backtracking, chord steps on kept factors, ``sparse.lu``): the
upwind problem is linear (one solve; the second residual is round-off), the TVD one is started from the
upwind solution. ``front_order_study`` returns the L1 errors against the cell averages of the exact q
(``FrontProblem.exact_cell_averages``) and the observed orders between successive grids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ehdflow.electric.charge.faces import build_faces, limiter_epsilon4, second_upwind_cells, tvd_face_fluxes
from ehdflow.numerics.diffusion import DirichletData, assemble_diffusion
from ehdflow.numerics.grid import StructuredGrid
from ehdflow.numerics.kernels import get_backend
from ehdflow.numerics.solvers.newton import newton_damped
from ehdflow.numerics.solvers.sparse import lu

#: vortex amplitude A of the stream function (u ≥ (1 − A) U)
A_VORTEX = 0.7
#: the front's stream-function value ψ_c in units of U L (it enters at y = 0.43 L)
PSI_FRONT = 0.43
#: front widths δ in units of U L: a contact discontinuity on every grid, and a smooth profile
DELTA_SHARP = 1e-6
DELTA_SMOOTH = 0.1
#: the breakpoints of the y quadrature about the front, in front widths δ/ψ_y
_FRONT_BREAKS = (-40.0, -12.0, -4.0, -1.0, 0.0, 1.0, 4.0, 12.0, 40.0)


@dataclass(frozen=True)
class VortexFlow:
    """ψ = U (y − A L sin(πx/L) sin(πy/L)/π) on [0, L]²: through-flow U plus a vortex cell of amplitude A."""

    U: float = 1.0
    L: float = 1.0
    A: float = A_VORTEX

    def __post_init__(self):
        if not (0.0 <= self.A < 1.0 and self.U > 0.0 and self.L > 0.0):
            raise ValueError(f"VortexFlow needs 0 <= A < 1 (u > 0 everywhere), U > 0, L > 0; got {self}")

    def psi(self, x, y):
        k = math.pi / self.L
        return self.U * (y - self.A * np.sin(k * x) * np.sin(k * y) / k)

    def velocity(self, x, y):
        """(u, v) = (∂ψ/∂y, −∂ψ/∂x)."""
        k = math.pi / self.L
        return (self.U * (1.0 - self.A * np.sin(k * x) * np.cos(k * y)),
                self.U * self.A * np.cos(k * x) * np.sin(k * y))

    def streamline_y(self, x, psi_value):
        """y(x) on the streamline ψ = ``psi_value`` (ψ is increasing in y: ∂ψ/∂y = u ≥ (1 − A) U)."""
        x = np.asarray(x, dtype=float)
        y = np.full(x.shape, psi_value / self.U)
        for _ in range(60):
            dy = (self.psi(x, y) - psi_value) / self.velocity(x, y)[0]
            y = np.clip(y - dy, 0.0, self.L)
            if np.max(np.abs(dy), initial=0.0) < 1e-15 * self.L:
                break
        return y


@dataclass(frozen=True)
class Front:
    """q = f(ψ) = q₀ ½ (1 + tanh((ψ − ψ_c)/δ))."""

    q0: float
    psi_c: float
    delta: float

    def __call__(self, psi):
        return 0.5 * self.q0 * (1.0 + np.tanh((np.asarray(psi, dtype=float) - self.psi_c) / self.delta))

    def _primitive(self, psi):
        """∫ f dψ up to a constant: q₀/2 (ψ + δ ln cosh((ψ − ψ_c)/δ)), ln cosh evaluated without overflow."""
        s = np.abs((np.asarray(psi, dtype=float) - self.psi_c) / self.delta)
        return 0.5 * self.q0 * (psi + self.delta * (s + np.log1p(np.exp(-2.0 * s)) - math.log(2.0)))

    def mean(self, psi_a, psi_b):
        """The mean of f over ψ in [psi_a, psi_b] (closed form; f at the point if they coincide)."""
        psi_a, psi_b = np.asarray(psi_a, dtype=float), np.asarray(psi_b, dtype=float)
        d = psi_b - psi_a
        safe = np.where(d != 0.0, d, 1.0)
        return np.where(d != 0.0, (self._primitive(psi_b) - self._primitive(psi_a)) / safe, self(psi_a))


@dataclass(frozen=True, eq=False)
class FrontProblem:
    """One grid of the front problem: ``grid``, the production ``faces``, the face-normal velocity ``w``
    [m/s] (left → right), the boundary density ``q_b`` per face (inflow: the face average of f; 0
    elsewhere), the limiter's ``e4`` per face, the ``flow`` and the ``front``."""

    grid: StructuredGrid
    faces: object
    w: np.ndarray
    q_b: np.ndarray
    e4: np.ndarray
    flow: VortexFlow
    front: Front

    @property
    def n(self) -> int:
        return self.grid.nx * self.grid.ny

    @property
    def flux_scale(self) -> float:
        """q₀ U h: the size of one face flux (the unit of the scaled residual)."""
        return self.front.q0 * self.flow.U * float(np.max(self.grid.dx))

    def face_values(self, q):
        """(q_L, q_R) per face: the cell densities either side, the boundary density on boundary sides."""
        f = self.faces
        qL = np.where(f.left >= 0, q[np.maximum(f.left, 0)], self.q_b)
        qR = np.where(f.right >= 0, q[np.maximum(f.right, 0)], self.q_b)
        return qL, qR

    def residual(self, F, backend: str = "numba"):
        """R per cell: the net outflow Σ_faces ±F (the charge kernel's ``face_divergence``)."""
        f = self.faces
        return get_backend(backend, "charge").face_divergence(f.left, f.right, F, np.zeros(self.n))

    def exact_cell_averages(self, sub: int = 4, points: int = 4) -> np.ndarray:
        """Cell averages (nx, ny) of q = f(ψ) by tensor Gauss–Legendre quadrature: in x, ``sub`` equal
        sub-intervals per cell of ``points`` nodes each; in y, at each x node, ``points`` nodes on every
        piece between the cell faces and breakpoints at the front, y_c(x) + t δ/ψ_y for t in
        ``_FRONT_BREAKS`` (y_c: the streamline ψ = ψ_c), so the y integral resolves the front at any δ.
        What remains are kinks of the y integral in x where the front crosses a cell face, which the
        composite x rule resolves to O((h/sub)²) per such cell (``tests/test_charge_front_mms.py`` checks
        the averages change by < 1e-4 of the smallest error when both counts are raised)."""
        g = self.grid
        flow, front = self.flow, self.front
        t, wt = np.polynomial.legendre.leggauss(points)
        s = (np.arange(sub)[:, None] + 0.5 * (1.0 + t[None, :])).ravel() / sub          # in (0, 1), per cell
        ws = np.tile(wt, sub) / (2.0 * sub)                                             # sums to 1
        out = np.zeros(g.shape)
        for i in range(g.nx):
            x = g.xf[i] + g.dx[i] * s                                                   # (nq,)
            yc = flow.streamline_y(x, front.psi_c)
            width = front.delta / flow.velocity(x, yc)[0]
            breaks = yc[:, None] + np.asarray(_FRONT_BREAKS)[None, :] * width[:, None]
            ends = np.sort(np.concatenate([np.broadcast_to(g.yf, (x.size, g.yf.size)),
                                           np.clip(breaks, g.yf[0], g.yf[-1])], axis=1), axis=1)
            lo, hi = ends[:, :-1], ends[:, 1:]                                          # pieces (nq, np)
            row = np.clip(np.searchsorted(g.yf, 0.5 * (lo + hi), side="right") - 1, 0, g.ny - 1)
            half = 0.5 * (hi - lo)
            y = 0.5 * (lo + hi)[:, :, None] + half[:, :, None] * t[None, None, :]
            piece = half * np.sum(wt * front(flow.psi(x[:, None, None], y)), axis=2)   # ∫ f dy per piece
            col = np.zeros((x.size, g.ny))
            np.add.at(col, (np.broadcast_to(np.arange(x.size)[:, None], row.shape), row), piece)
            out[i] = ws @ col / g.dy
        return out

    def l1_error(self, q, reference=None) -> float:
        """Σ |q_h − q̄| |Ω_c| / (q₀ L²), with q̄ the exact cell averages (``reference``, or computed)."""
        ref = self.exact_cell_averages() if reference is None else reference
        area = self.grid.cell_area
        return float(np.sum(np.abs(np.reshape(q, self.grid.shape) - ref) * area) / (self.front.q0 * area.sum()))


def front_problem(n: int, delta: float = DELTA_SHARP, flow: VortexFlow | None = None, psi_c: float = PSI_FRONT,
                  q0: float = 1.0) -> FrontProblem:
    """The front problem on n × n uniform cells of the box [0, L]²; ``delta`` and ``psi_c`` in units of U L."""
    flow = VortexFlow() if flow is None else flow
    front = Front(q0, psi_c * flow.U * flow.L, delta * flow.U * flow.L)
    grid = StructuredGrid.uniform(n, n, flow.L, flow.L)
    # Dirichlet "electrodes" on x = 0 (tag 1) and x = L (tag 2), insulating walls: the transport faces
    bc = DirichletData.insulated(grid, left=np.ones(n), right=np.zeros(n), left_tag=np.full(n, 1),
                                 right_tag=np.full(n, 2))
    faces = build_faces(grid, assemble_diffusion(grid, 1.0, bc), 1.0)
    i, j = faces.index
    xface = faces.axis == 0
    # ψ at the face's two end nodes, difference over the face length: exactly divergence-free
    x0 = grid.xf[i]
    y0 = grid.yf[j]
    x1 = np.where(xface, x0, grid.xf[np.minimum(i + 1, n)])
    y1 = np.where(xface, grid.yf[np.minimum(j + 1, n)], y0)
    dpsi = flow.psi(x1, y1) - flow.psi(x0, y0)
    w = np.where(xface, dpsi, -dpsi) / faces.area
    if np.any(w[faces.left < 0] <= 0.0) or np.any(w[faces.right < 0] <= 0.0):
        raise AssertionError("the flow must enter at x = 0 and leave at x = L")
    inflow = faces.left < 0
    q_b = np.where(inflow, front.mean(flow.psi(x0, y0), flow.psi(x1, y1)), 0.0)
    e4 = limiter_epsilon4(faces, q0, flow.L)
    return FrontProblem(grid, faces, w, q_b, e4, flow, front)


# ---- schemes: scheme(problem, q, backend, jacobian) -> (F, J) ------------------------------------------------------
def _jacobian(problem, rows, cols, vals):
    return sp.csc_matrix((vals, (rows, cols)), shape=(problem.n, problem.n))


def upwind_flux(problem: FrontProblem, q, backend: str = "numba", jacobian: bool = True):
    """The Scharfetter–Gummel flux at D = 0 (upwind): F = a_L q_L − a_R q_R (``face_coefficients``)."""
    k = get_backend(backend, "charge")
    f = problem.faces
    nf = f.left.size
    aL, aR, daL, daR = (np.empty(nf) for _ in range(4))
    k.face_coefficients(problem.w, 0.0, f.h, f.area, aL, aR, daL, daR)
    qL, qR = problem.face_values(q)
    F = aL * qL - aR * qR
    if not jacobian:
        return F, None
    cap = 8 * nf
    r, c, v = np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap)
    zero = np.zeros(nf)
    cnt = k.transport_triplets(f.left, f.right, aL, aR, zero, zero, 0, 0, r, c, v)   # no potential: dw/dφ = 0
    return F, _jacobian(problem, r[:cnt], c[:cnt], v[:cnt])


def tvd_flux(problem: FrontProblem, q, backend: str = "numba", jacobian: bool = True):
    """The limited second-order flux at D = 0 (``faces.tvd_face_fluxes``, the kernel's exact derivatives)."""
    kt = get_backend(backend, "charge_tvd")
    f = problem.faces
    nf = f.left.size
    qL, qR = problem.face_values(q)
    F, (dqL, dqR, dqLL, dqRR, _) = tvd_face_fluxes(kt, f, problem.w, 0.0, qL, qR, problem.e4)
    if not jacobian:
        return F, None
    cLL, cRR = second_upwind_cells(f)
    cap = 12 * nf
    r, c, v = np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap)
    zero = np.zeros(nf)
    cnt = kt.tvd_triplets(f.left, f.right, f.left, f.right, cLL, cRR, dqL, dqR, dqLL, dqRR, zero, zero, 0, 0,
                          r, c, v)
    return F, _jacobian(problem, r[:cnt], c[:cnt], v[:cnt])


#: scheme name -> flux callback ``(problem, q, backend, jacobian=True) -> (F, dR/dq or None)``;
#: "exponential_fitting" is ``ChargeSystem``'s name of the Scharfetter–Gummel flux, upwind at D = 0
SCHEMES = {"upwind": upwind_flux, "exponential_fitting": upwind_flux, "tvd": tvd_flux}
#: the scheme whose solution (and Jacobian, in the relaxation) starts the solve of the others
START_SCHEME = "upwind"


def _scheme(scheme):
    if callable(scheme):
        return scheme
    if scheme not in SCHEMES:
        raise ValueError(f"unknown front scheme {scheme!r}: allowed {' or '.join(repr(s) for s in SCHEMES)} "
                         "or a callable (problem, q, backend, jacobian=True) -> (F, J)")
    return SCHEMES[scheme]


@dataclass(frozen=True, eq=False)
class FrontSolution:
    """q per cell (flat, row-major), the face fluxes F, the number of relaxation steps, and the scaled
    residual history (RMS of R/(q₀Uh)) of the Newton phase (its first entry: the residual it started from)."""

    q: np.ndarray
    F: np.ndarray
    relaxation_steps: int
    newton_history: tuple


def solve_front(problem: FrontProblem, scheme="tvd", backend: str = "numba", q_start=None, tol: float = 1e-12,
                max_iter: int = 40, relaxation_cfl: float | None = 2.0, switch: float = 1e-7,
                max_relaxation: int = 5000, newton_cfl: float = 1e10) -> FrontSolution:
    """The steady discrete solution R(q) = 0 of ``scheme`` (a name of ``SCHEMES`` or a flux callback), in two
    phases, from ``q_start`` (default: zero for the upwind scheme, else the upwind solution):

    1. relaxation (schemes other than upwind, unless ``relaxation_cfl`` is None): implicit pseudo-time steps
       with the upwind Jacobian, (J_up + |Ω| U/(CFL h)) δq = −R(q), one LU for all steps (defect correction),
       until the RMS of R/(q₀Uh) is below ``switch``;
    2. Newton with the scheme's exact Jacobian (``newton_damped``: backtracking, chord steps on kept
       factors) until that RMS is at most ``tol``. The Jacobian carries the pseudo-time diagonal of CFL
       ``newton_cfl`` (1e10: a relative perturbation of 1e-10 per step): a cell whose only outflow is an
       outflow-electrode face with a falling slope has the one-sided face value q_U²/(q_U + δ|s|), whose
       derivative vanishes at q_U = 0 — its Jacobian column is zero where the density is 0 (seen at the
       corner x = L, y = 0 of the 256² sharp front, q there −8e-20 from round-off), and the unshifted
       Newton step there is 1e70.

    Newton straight from the upwind solution stalls for the TVD flux (measured: RMS 4e-5 on the sharp front,
    32²; 5e-6 on the smooth one, 64², the Jacobian nearly singular, steps refused): the limiter is only C¹ and
    its second derivatives grow like 1/ε where slopes change sign, so the basin of Newton is O(h²) wide, far
    below the O(h) error of the start; the relaxation brings it there (pseudo-time CFL above ~5 ends in a
    limit cycle). Raises ``ehdflow.errors.ConvergenceError`` if either phase does not converge."""
    from ehdflow.errors import ConvergenceError

    flux = _scheme(scheme)
    label = f"front problem ({scheme if isinstance(scheme, str) else 'callback'})"
    start = SCHEMES[START_SCHEME]
    if q_start is None:
        q_start = np.zeros(problem.n) if flux is start else solve_front(problem, START_SCHEME, backend, tol=tol).q
    q = np.array(q_start, dtype=float)
    scale = problem.flux_scale * math.sqrt(problem.n)

    def residual(q):
        return problem.residual(flux(problem, q, backend, jacobian=False)[0], backend)

    def norm(R):
        return float(np.linalg.norm(R)) / scale

    steps = 0
    # |Ω| U / h: the diagonal of a pseudo-time step of CFL number 1
    mass = problem.grid.cell_area.ravel() * problem.flow.U / float(np.max(problem.grid.dx))
    if flux is not start and relaxation_cfl is not None:
        factors = lu((start(problem, q, backend)[1] + sp.diags(mass / relaxation_cfl)).tocsc())
        history = []
        R = residual(q)
        while norm(R) > switch:
            history.append(norm(R))
            if steps >= max_relaxation or not np.isfinite(history[-1]):
                raise ConvergenceError(label + " relaxation", history, switch, state=q)
            q = q + factors.solve(-R)
            R = residual(q)
            steps += 1
    shift = sp.diags(mass / newton_cfl)
    q, history, ok = newton_damped(residual, lambda q: (flux(problem, q, backend)[1] + shift).tocsc(), norm, q, tol,
                                   max_iter)
    if not ok:
        raise ConvergenceError(label + " Newton", history, tol, state=q)
    return FrontSolution(q, flux(problem, q, backend, jacobian=False)[0], steps, tuple(history))


def observed_orders(n_list, errors) -> list:
    """log(e_k/e_{k+1}) / log(n_{k+1}/n_k) between successive grids."""
    return [math.log(errors[k] / errors[k + 1]) / math.log(n_list[k + 1] / n_list[k])
            for k in range(len(errors) - 1)]


def front_order_study(scheme="tvd", n_list=(32, 64, 128, 256), delta: float = DELTA_SHARP, backend: str = "numba",
                      flow: VortexFlow | None = None, psi_c: float = PSI_FRONT, quadrature=(4, 4)) -> dict:
    """The L1 errors of ``scheme`` (a name of ``SCHEMES`` or a flux callback) on n × n grids and the observed
    orders between successive ones: {"scheme", "delta", "n", "h", "l1", "order", "q_min", "q_max",
    "relaxation_steps", "newton_iterations"} (``delta`` in units of U L; q_min, q_max in units of q₀;
    ``quadrature``: the (sub, points) of ``exact_cell_averages``)."""
    out = {"scheme": scheme if isinstance(scheme, str) else getattr(scheme, "__name__", "callback"),
           "delta": delta, "n": list(n_list), "h": [], "l1": [], "q_min": [], "q_max": [], "relaxation_steps": [],
           "newton_iterations": []}
    for n in n_list:
        p = front_problem(n, delta, flow, psi_c)
        sol = solve_front(p, scheme, backend)
        out["h"].append(p.flow.L / n)
        out["l1"].append(p.l1_error(sol.q, p.exact_cell_averages(*quadrature)))
        out["q_min"].append(float(sol.q.min()) / p.front.q0)
        out["q_max"].append(float(sol.q.max()) / p.front.q0)
        out["relaxation_steps"].append(sol.relaxation_steps)
        out["newton_iterations"].append(len(sol.newton_history) - 1)
    out["order"] = observed_orders(out["n"], out["l1"])
    return out
