"""The coupled potential–charge system and its Newton solver.

Unknowns, cell-centred: the potential φ and the density (charge per volume,
≥ 0, [C/m³]) of each ionic species k of sign s_k, mobility K_k, diffusivity
D_k. Residuals per cell (per unit depth):

    Poisson   R_φ = (A φ − b_bc) − |Ω| Σ_k s_k q_k              (A: −∇·ε∇, from ``numerics.diffusion``)
    species   R_k = Σ_faces F_k − |Ω| S_k(q, |E|) + |Ω| (q_k − q_k^old)/Δt

with the face flux F_k of the drift velocity w = s_k K_k E·n + u·n chosen by
``scheme`` (``[charge] transport_scheme``): the Scharfetter–Gummel flux of
``numerics.kernels.charge_transport`` ("exponential_fitting"), or the limited
second-order upwind flux with central diffusion of
``numerics.kernels.charge_tvd`` ("tvd", docs/charge_transport.md). Electrode faces hold a boundary
density: the injection law q₀(E) for the injected species at the emitter,
0 elsewhere (ions reaching an electrode leave; none enter). The full
Jacobian (transport, Poisson coupling, injection law, source terms in q)
is assembled in COO form and solved with scipy's sparse LU. The steady
solver is Newton with pseudo-transient continuation (a mass term |Ω|/Δτ
whose Δτ grows as the residual falls, switched evolution relaxation) and
clipping of q at 0; the transient solver takes backward-Euler steps, each
solved by Newton.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

#: face-flux schemes of the species transport (``[charge] transport_scheme``)
from ehdflow.config.charge import TRANSPORT_SCHEMES as SCHEMES
from ehdflow.electric.charge.faces import build_faces, limiter_epsilon4, second_upwind_cells, tvd_face_fluxes
from ehdflow.numerics.diffusion import assemble_diffusion
from ehdflow.numerics.kernels import get_backend
from ehdflow.numerics.solvers.newton import newton_plain, newton_pseudo_transient
from ehdflow.numerics.solvers.sparse import lu


@dataclass(frozen=True)
class Species:
    """One ionic species: name, sign (+1/−1), mobility K [m²/(V·s)], diffusivity D [m²/s]."""

    name: str
    sign: float
    mobility: float
    diffusivity: float


class ChargeSystem:
    """Potential + species on one grid, for any applied voltage.

    ``bc_unit``: potential Dirichlet data at 1 V (emitter 1, collector 0);
    ``injection``: {species index: (tag, law)} with ``law.at(E, V) -> (q0, dq0/dE)``
    for the normal field E [V/m] into the liquid; ``source``: None or
    ``source(qs, Emag) -> (S list, dS/dq nested list)`` per cell [C/(m³·s)].
    ``length``: the reference length d [m] (electrode gap) of the scales.
    """

    def __init__(self, grid, bc_unit, permittivity: float, species, length: float,
                 injection=None, source=None, backend: str = "numba", scheme: str = "exponential_fitting"):
        if scheme not in SCHEMES:
            from ehdflow.errors import CaseError

            raise CaseError("charge.transport_scheme", scheme, " or ".join(repr(s) for s in SCHEMES))
        self.grid, self.eps, self.species, self.length = grid, permittivity, tuple(species), length
        self.injection, self.source, self.k = dict(injection or {}), source, get_backend(backend, "charge")
        self.scheme = scheme
        self.kt = get_backend(backend, "charge_tvd") if scheme == "tvd" else None
        op = assemble_diffusion(grid, permittivity, bc_unit)
        self.A = op.to_sparse().tocsr()
        self.rhs1 = op.rhs_bc.ravel().copy()
        self.faces = build_faces(grid, op, 1.0)
        self.n = grid.nx * grid.ny
        self.free = ~op.fixed.ravel()
        self.area = grid.cell_area.ravel()
        self.nvar = (1 + len(self.species)) * self.n
        A = self.A.tocoo()
        self._A_coo = (A.row, A.col, A.data)
        self._laplace = None
        f = self.faces
        self._xface = f.axis == 0

    # ---- fields -------------------------------------------------------
    def cell_field(self, En):
        """Cell (Ex, Ey) averaging the normal fields of each cell's faces (0 on insulating walls)."""
        f = self.faces
        Ex = np.zeros(self.n)
        Ey = np.zeros(self.n)
        for tgt, m in ((Ex, self._xface), (Ey, ~self._xface)):
            for side in (f.left, f.right):
                ok = m & (side >= 0)
                np.add.at(tgt, side[ok], 0.5 * En[ok])
        return Ex, Ey

    @contextmanager
    def scheme_as(self, scheme: str):
        """Within the block, the species fluxes use ``scheme`` (one of ``SCHEMES``); e.g. a start for the
        limited scheme from the exponentially fitted solution."""
        if scheme not in SCHEMES:
            raise ValueError(f"transport scheme must be one of {SCHEMES}, not {scheme!r}")
        old = self.scheme
        self.scheme = scheme
        if scheme == "tvd" and self.kt is None:
            self.kt = get_backend("numba", "charge_tvd")
        try:
            yield self
        finally:
            self.scheme = old

    def laplace(self, voltage: float) -> np.ndarray:
        if self._laplace is None:
            self._laplace = lu(self.A).solve(self.rhs1)
        return voltage * self._laplace

    def charge_scale(self, voltage: float) -> float:
        return self.eps * abs(voltage) / self.length ** 2

    def transit_time(self, voltage: float) -> float:
        """Time scale of the residual and the pseudo-time: ion transit d²/(K V), or a shorter
        ``self.time_scale`` (e.g. the charge relaxation time ε/σ of a conduction model)."""
        t = self.length ** 2 / (max(s.mobility for s in self.species) * abs(voltage))
        return min(t, getattr(self, "time_scale", np.inf))

    # ---- residual and Jacobian ----------------------------------------
    def evaluate(self, x, voltage, un=None, dt=None, q_old=None, jacobian=True, velocity_jacobian=False):
        """Residual R(x) and (optionally) its Jacobian (CSC) at applied ``voltage`` [V].

        With ``velocity_jacobian`` a third item is returned: ∂R/∂(u·n), a sparse
        matrix (nvar × faces) of the residual's dependence on the face-normal
        velocity ``un`` [m/s] (the coupling block of a monolithic flow solve).
        """
        n, f, k = self.n, self.faces, self.k
        phi = x[:n]
        En = f.normal_field(phi, voltage)
        nf = En.size
        R = np.zeros(self.nvar)
        net = np.zeros(n)
        qs = [x[(s + 1) * n:(s + 2) * n] for s in range(len(self.species))]
        for s, spc in enumerate(self.species):
            net += spc.sign * qs[s]
        R[:n] = self.A @ phi - voltage * self.rhs1 - np.where(self.free, self.area * net, 0.0)
        rows, cols, vals = [self._A_coo[0]], [self._A_coo[1]], [self._A_coo[2]]
        fr = np.nonzero(self.free)[0]
        aL, aR, daL, daR = (np.empty(nf) for _ in range(4))
        Emag = None
        w_rows, w_cols, w_vals = [], [], []
        if self.source is not None:
            Emag = np.hypot(*self.cell_field(En))
            S, dS = self.source(qs, Emag)
        for s, spc in enumerate(self.species):
            off = (s + 1) * n
            rows.append(fr)
            cols.append(off + fr)
            vals.append(-spc.sign * self.area[fr])
            w = spc.sign * spc.mobility * En
            if un is not None:
                w = w + un
            qb, dqb = self._boundary_density(s, En, voltage)
            qL = np.where(f.left >= 0, qs[s][np.maximum(f.left, 0)], qb)
            qR = np.where(f.right >= 0, qs[s][np.maximum(f.right, 0)], qb)
            if self.scheme == "tvd":
                F, tvd = self._tvd_fluxes(w, spc.diffusivity, qL, qR, voltage)
            else:
                k.face_coefficients(w, spc.diffusivity, f.h, f.area, aL, aR, daL, daR)
                F = aL * qL - aR * qR
            div = k.face_divergence(f.left, f.right, F, np.zeros(n))
            Rq = div
            diag_extra = np.zeros(n)
            if self.source is not None:
                Rq = Rq - self.area * S[s]
                for t in range(len(self.species)):
                    rows.append(off + fr)
                    cols.append((t + 1) * n + fr)
                    vals.append(-self.area[fr] * dS[s][t][fr])
            if dt is not None:
                Rq = Rq + self.area / dt * (qs[s] - q_old[s])
                diag_extra += self.area / dt
            R[off:off + n] = np.where(self.free, Rq, qs[s])
            if not jacobian:
                continue
            dFdw = tvd[4] if self.scheme == "tvd" else daL * qL - daR * qR
            if velocity_jacobian:
                for side, sgn in ((f.left, 1.0), (f.right, -1.0)):
                    ok = side >= 0
                    w_rows.append(off + side[ok])
                    w_cols.append(np.nonzero(ok)[0])
                    w_vals.append(sgn * dFdw[ok])
            dwdphi = spc.sign * spc.mobility / f.h
            if self.scheme == "tvd":
                self._tvd_jacobian(tvd, dFdw, dwdphi, dqb, off, rows, cols, vals)
            else:
                cap = 8 * nf
                r_, c_, v_ = np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap)
                cnt = k.transport_triplets(f.left, f.right, aL, aR, dFdw, dwdphi, off, 0, r_, c_, v_)
                rows.append(r_[:cnt])
                cols.append(c_[:cnt])
                vals.append(v_[:cnt])
            # injection law: q_b depends on the normal field at the emitter face
            inj = np.nonzero(dqb != 0.0)[0] if self.scheme != "tvd" else np.zeros(0, np.int64)
            if inj.size:
                lb = f.left[inj] < 0
                cell = np.where(lb, f.right[inj], f.left[inj])
                # left boundary: F = aL qb - aR qR, row R with sign -1, dE_in/dphi_R = -1/h
                # right boundary: F = aL qL - aR qb, row L with sign +1, dE_in/dphi_L = -1/h
                dF = np.where(lb, aL[inj], -aR[inj]) * dqb[inj] * (-1.0 / f.h[inj])
                rows.append(off + cell)
                cols.append(cell)
                vals.append(np.where(lb, -dF, dF))
            rows.append(np.arange(n) + off)
            cols.append(np.arange(n) + off)
            vals.append(np.where(self.free, diag_extra, 1.0))
        if not jacobian:
            return R, None
        # solid cells: identity rows for q (their face entries are absent: no faces touch them)
        J = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(self.nvar, self.nvar))
        if velocity_jacobian:
            Jw = sp.csr_matrix((np.concatenate(w_vals), (np.concatenate(w_rows), np.concatenate(w_cols))),
                               shape=(self.nvar, nf))
            return R, J, Jw
        return R, J

    def _boundary_density(self, s, En, voltage):
        """(q_b, dq_b/dE_in) on every face: the injection law on the injecting electrode of species ``s``
        at the applied ``voltage`` [V] (``law.at(E, V)``: a law may depend on V itself, not only through E)."""
        f = self.faces
        nf = En.size
        qb = np.zeros(nf)
        dqb = np.zeros(nf)
        if s in self.injection:
            tag, law = self.injection[s]
            m = f.tag == tag
            E_in = f.into_liquid[m] * En[m]
            qb[m], dqb[m] = law.at(E_in, voltage)
        return qb, dqb

    def _tvd_fluxes(self, w, D, qL, qR, voltage):
        """TVD face fluxes F and (dF/dq_L, dF/dq_R, dF/dq_LL, dF/dq_RR, dF/dw) of one species.

        The limiter's ε (a slope below which the reconstruction fades out) is ``faces.TVD_EPSILON`` q_s h/d²
        per face (q_s = εV/d², h the face's centre distance; ``faces.limiter_epsilon4``): O(h), so a flat region
        loses at most O(h²). The reconstruction is ``faces.tvd_face_fluxes``."""
        e4 = limiter_epsilon4(self.faces, self.charge_scale(voltage), self.length)
        return tvd_face_fluxes(self.kt, self.faces, w, D, qL, qR, e4)

    def _tvd_jacobian(self, tvd, dFdw, dwdphi, dqb, off, rows, cols, vals):
        """COO entries of the TVD fluxes of the species at offset ``off`` (densities, potentials, and the
        injection law: a boundary value in any of the four stencil slots depends on its face's field)."""
        f = self.faces
        nf = f.left.size
        dqL, dqR, dqLL, dqRR, _ = tvd
        cLL, cRR = second_upwind_cells(f)
        cap = 12 * nf
        r_, c_, v_ = np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap)
        cnt = self.kt.tvd_triplets(f.left, f.right, f.left, f.right, cLL, cRR, dqL, dqR, dqLL, dqRR, dFdw,
                                   dwdphi, off, 0, r_, c_, v_)
        rows.append(r_[:cnt])
        cols.append(c_[:cnt])
        vals.append(v_[:cnt])
        if not np.any(dqb != 0.0):
            return
        # slot -> (boundary face whose value it holds, or -1); q_b(g) = law(E_in(g)), dE_in/dφ_cell = −1/h_g
        cell_of = np.where(f.left >= 0, f.left, f.right)   # the liquid cell beside each boundary face
        for slot_face, dF in ((np.where(f.left < 0, np.arange(nf), -1), dqL),
                              (np.where(f.right < 0, np.arange(nf), -1), dqR),
                              (np.where((f.up_l >= 0) & (cLL < 0), f.up_l, -1), dqLL),
                              (np.where((f.up_r >= 0) & (cRR < 0), f.up_r, -1), dqRR)):
            g = np.maximum(slot_face, 0)
            m = (slot_face >= 0) & (dqb[g] != 0.0)
            if not np.any(m):
                continue
            val = dF[m] * dqb[g[m]] * (-1.0 / f.h[g[m]])
            col = cell_of[g[m]]
            for side, sgn in ((f.left, 1.0), (f.right, -1.0)):
                ok = side[m] >= 0
                rows.append(off + side[m][ok])
                cols.append(col[ok])
                vals.append(sgn * val[ok])

    def scaled(self, R, voltage):
        """Residual per cell in units of q_s |Ω| (Poisson) and q_s |Ω| / t_transit (species)."""
        qs, tt = self.charge_scale(voltage), self.transit_time(voltage)
        n = self.n
        out = R.copy()
        out[:n] /= qs * self.area
        for s in range(len(self.species)):
            out[(s + 1) * n:(s + 2) * n] /= qs * self.area / tt
        return out

    # ---- solvers --------------------------------------------------------
    def initial(self, voltage):
        x = np.zeros(self.nvar)
        x[:self.n] = self.laplace(voltage)
        return x

    def solve_steady(self, voltage, x0=None, un=None, tol=1e-8, max_iter=60, dtau0=0.1,
                     what="space-charge Newton"):
        """Newton with pseudo-transient continuation (``numerics.solvers.newton.newton_pseudo_transient``);
        returns (x, StepInfo).

        With the TVD scheme each step is backtracked until the scaled residual's 2-norm falls (see
        ``_backtrack``)."""
        x = self.initial(voltage) if x0 is None else np.array(x0, dtype=float)
        n = self.n
        mass = np.zeros(self.nvar)
        mass[n:] = np.tile(np.where(self.free, self.area, 0.0), len(self.species))

        def step_size(x, xn, dx):
            qref = max(self.charge_scale(voltage), float(np.max(xn[n:])) if xn.size > n else 0.0)
            return max(float(np.max(np.abs(dx[:n]))) / abs(voltage), float(np.max(np.abs(xn[n:] - x[n:]))) / qref)

        line_search = None
        if self.scheme == "tvd":
            def line_search(x, dx, R, xn):
                return self._backtrack(x, dx, R, xn, voltage, un)
        return newton_pseudo_transient(lambda y: self.evaluate(y, voltage, un),
                                       lambda R: float(np.max(np.abs(self.scaled(R, voltage)))), step_size, x,
                                       mass, self.transit_time(voltage), slice(n, None), tol=tol, max_iter=max_iter,
                                       dtau0=dtau0, line_search=line_search, what=what)

    def _backtrack(self, x, dx, R, xn, voltage, un, halvings=10):
        """The step x + λ dx (λ = 1, ½, ¼, …; q clipped at 0) whose scaled residual 2-norm first falls below
        that at x; the full step if none does. The limited flux is only C¹: from a non-monotone iterate a
        full Newton step can land on another limiter state and Newton can cycle between the two."""
        r0 = float(np.linalg.norm(self.scaled(R, voltage)))
        lam, trial = 1.0, xn
        for _ in range(halvings):
            rt = float(np.linalg.norm(self.scaled(self.evaluate(trial, voltage, un, jacobian=False)[0], voltage)))
            if np.isfinite(rt) and rt < r0:
                return trial
            lam *= 0.5
            trial = x + lam * dx
            trial[self.n:] = np.maximum(trial[self.n:], 0.0)
        return xn

    def step_transient(self, voltage, x_old, dt, un=None, tol=1e-10, max_iter=30):
        """One backward-Euler step of length ``dt`` [s] (``numerics.solvers.newton.newton_plain``);
        returns (x, StepInfo)."""
        n = self.n
        q_old = [x_old[(s + 1) * n:(s + 2) * n] for s in range(len(self.species))]

        def step_size(x, dx):
            qref = max(self.charge_scale(voltage) if voltage else 0.0, float(np.max(np.abs(x[n:]))), 1e-300)
            vref = max(abs(voltage), float(np.max(np.abs(x[:n]))), 1e-300)
            return max(float(np.max(np.abs(dx[:n]))) / vref, float(np.max(np.abs(dx[n:]))) / qref)

        return newton_plain(lambda y: self.evaluate(y, voltage, un, dt=dt, q_old=q_old), step_size, x_old, tol=tol,
                            max_iter=max_iter, what="space-charge transient Newton",
                            residual_norm=lambda R: float(np.max(np.abs(self.scaled(R, voltage)))) if voltage
                            else 0.0)

    # ---- outputs ------------------------------------------------------
    def face_fluxes(self, x, voltage, un=None):
        """Per species: (index, species, E·n, w, F, q_L, q_R) on every transport face, for either scheme.

        w = s K E·n + u·n is the drift velocity, F the face flux of the residual (left → right) and q_L,
        q_R the densities either side (the injection density on the emitter faces, 0 on other electrodes).
        """
        n, f, k = self.n, self.faces, self.k
        En = f.normal_field(x[:n], voltage)
        nf = En.size
        for s, spc in enumerate(self.species):
            q = x[(s + 1) * n:(s + 2) * n]
            w = spc.sign * spc.mobility * En + (0.0 if un is None else un)
            qb = self._boundary_density(s, En, voltage)[0]
            qL = np.where(f.left >= 0, q[np.maximum(f.left, 0)], qb)
            qR = np.where(f.right >= 0, q[np.maximum(f.right, 0)], qb)
            if self.scheme == "tvd":
                F = self._tvd_fluxes(w, spc.diffusivity, qL, qR, voltage)[0]
            else:
                aL, aR, daL, daR = (np.empty(nf) for _ in range(4))
                k.face_coefficients(w, spc.diffusivity, f.h, f.area, aL, aR, daL, daR)
                F = aL * qL - aR * qR
            yield s, spc, En, w, F, qL, qR

    def electrode_currents(self, x, voltage, un=None) -> dict:
        """Current from the liquid into each electrode tag [A/m] (Σ_k s_k F_k on its faces)."""
        f = self.faces
        out: dict[int, float] = {}
        bnd = f.boundary
        for _, spc, _, _, F, _, _ in self.face_fluxes(x, voltage, un):
            into_electrode = -F * f.into_liquid
            for tag in np.unique(f.tag[bnd]):
                m = bnd & (f.tag == tag)
                out[int(tag)] = out.get(int(tag), 0.0) + spc.sign * float(np.sum(into_electrode[m]))
        return out
