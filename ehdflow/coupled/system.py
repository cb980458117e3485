"""The monolithic EHD system of one pair cell: potential, charge, velocity, pressure and the mean gradient.

Unknowns ``x = [φ, q_1 … q_m | u, v, p | G]``: the charge system's potential
and species densities (``electric.charge.system.ChargeSystem``), the MAC
velocity and pressure of ``flow.discretisation.MACSystem``, and the mean
pressure gradient G [Pa/m] of the periodic cell. Residuals:

    charge    R_e(φ, q; u·n)                       Poisson + species with the flow in the drift
    momentum  ρ∇·(uu) − μ∇²u + ∇p − G e_x − f(φ, q) on each free MAC face
    mass      ∇·u
    closure   G − G* = 0          (``mode = "gradient"``: free flow at G* = 0)
              Q(u) − Q* = 0       (``mode = "flow"``: blocked at Q* = 0, or a prescribed load)

The Coulomb force lives on the MAC faces, f = q̄ E_n with q̄ the mean of the
two cells' net charge and E_n = (φ_L − φ_R)/h the same face field as the
charge fluxes. With that choice the work of the force on the flow, Σ f u
|V_face|, is exactly the convective part of the electric power Σ_k s_k F_k E h
(see ``coupled.energy``), so the discrete energy balance closes.

The two coupling blocks of the Jacobian are ∂R_e/∂u (the drift velocity
w = s K E·n + u·n of every face flux) and ∂f/∂(φ, q); the diagonal blocks are
the charge system's and the Navier–Stokes Jacobians. The monolithic Jacobian
is written into a fixed CSC pattern (``numerics.sparse_pattern``), built once
per closure mode and block structure; ``evaluate(..., assembly="products")``
assembles it with ``bmat`` instead (the reference). ``mass`` is the
diagonal of the time-derivative term (|Ω| on species rows, ρ on velocity rows,
0 on the algebraic rows: Poisson, continuity, closure).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ehdflow.config.units import KV
from ehdflow.flow.discretisation import JACOBIAN_ASSEMBLIES, MACSystem
from ehdflow.numerics.sparse_pattern import PatternBuilder

__all__ = ["CoupledSystem"]


class CoupledSystem:
    """Residual, Jacobian, scales and mass of the coupled pair cell.

    ``charge``: a configured ``ChargeSystem``; ``solid``: the electrode mask of
    the flow; ``rho`` [kg/m³] (0: Stokes), ``mu`` [Pa·s]; ``backend`` ("numba"
    or "numpy"): the kernels that write the Jacobian into its fixed pattern.
    """

    def __init__(self, charge, solid, rho: float, mu: float, backend: str = "numba"):
        self.charge, self.rho, self.mu = charge, float(rho), float(mu)
        grid = charge.grid
        self.grid = grid
        self.flow = fl = MACSystem(grid, solid, backend=backend)
        self.backend = backend
        self._patterns = {}                   # closure mode -> (structure key, FixedPattern) of the Jacobian
        self.ne = charge.nvar
        self.nf = fl.n_unknowns
        self.n = self.ne + self.nf + 1
        self.sl_e = slice(0, self.ne)
        self.sl_f = slice(self.ne, self.ne + self.nf)
        self.ig = self.n - 1
        nx, ny = grid.shape
        self._u_index = self._free_index(fl.u_free)
        self._v_index = self._free_index(fl.v_free)
        self.P = self._face_velocity_map()
        self._force_faces(nx, ny)
        # flow rate Q' = c · u  (MACSystem.flow_rate without its wall constant, which is 0 here)
        dy = np.broadcast_to(fl.ay.widths, (fl.nfx, fl.ny))[fl.u_free]
        c = fl.u_volume.copy()
        c = c + fl.u_yy.T @ (fl.u_volume * dy ** 2 / 24.0)
        self.q_row = c / fl.ax.span
        self.mode, self.target = "gradient", 0.0
        #: optional vector subtracted from the residual (a manufactured solution's source terms)
        self.source = None

    @staticmethod
    def _free_index(mask):
        idx = np.full(mask.size, -1, dtype=np.int64)
        idx[np.flatnonzero(mask.ravel())] = np.arange(int(mask.sum()))
        return idx.reshape(mask.shape)

    def _face_velocity_map(self):
        """Sparse map from the flow unknowns to u·n on every charge-transport face."""
        f, fl = self.charge.faces, self.flow
        i, j = f.index
        rows, cols = [], []
        for axis, index, offset, shape in ((0, self._u_index, 0, (fl.nfx, fl.ny)),
                                           (1, self._v_index, fl.n_u, (fl.nx, fl.nfy))):
            m = f.axis == axis
            ii = np.minimum(i[m] % shape[0] if axis == 0 else i[m], shape[0] - 1)
            jj = np.minimum(j[m], shape[1] - 1)
            node = index[ii, jj]
            ok = node >= 0
            rows.append(np.nonzero(m)[0][ok])
            cols.append(offset + node[ok])
        r, c = np.concatenate(rows), np.concatenate(cols)
        return sp.csr_matrix((np.ones(r.size), (r, c)), shape=(f.left.size, self.nf))

    def _force_faces(self, nx, ny):
        """Cells either side of each free u and v node, and the centre distance between them."""
        fl, g = self.flow, self.grid
        I, J = np.meshgrid(np.arange(fl.nfx), np.arange(ny), indexing="ij")
        m = fl.u_free
        self.fu_lo = ((I[m] - 1) % nx) * ny + J[m]
        self.fu_hi = (I[m] % nx) * ny + J[m]
        self.fu_h = np.asarray(g.dxf)[I[m]]
        I, J = np.meshgrid(np.arange(nx), np.arange(fl.nfy), indexing="ij")
        m = fl.v_free
        self.fv_lo = I[m] * ny + (J[m] - 1)
        self.fv_hi = I[m] * ny + J[m]
        self.fv_h = np.asarray(g.dyf)[J[m]]

    # ---- pieces -----------------------------------------------------------
    def split(self, x):
        return x[self.sl_e], x[self.sl_f], float(x[self.ig])

    def net_charge(self, xe):
        n, ch = self.charge.n, self.charge
        q = np.zeros(n)
        for s, spc in enumerate(ch.species):
            q += spc.sign * xe[(s + 1) * n:(s + 2) * n]
        return q

    def coulomb_force(self, xe):
        """(f_u, f_v) on the free MAC faces [N/m³]: mean net charge × face-normal field."""
        phi, q = xe[:self.charge.n], self.net_charge(xe)
        fu = 0.5 * (q[self.fu_lo] + q[self.fu_hi]) * (phi[self.fu_lo] - phi[self.fu_hi]) / self.fu_h
        fv = 0.5 * (q[self.fv_lo] + q[self.fv_hi]) * (phi[self.fv_lo] - phi[self.fv_hi]) / self.fv_h
        return fu, fv

    def _force_jacobian(self, xe):
        """∂(f_u, f_v)/∂(φ, q) as a sparse (n_u + n_v) × ne matrix."""
        rows, cols, vals, n_rows = self._force_entries(xe)
        return sp.csr_matrix((vals, (rows, cols)), shape=(n_rows, self.ne))

    def _force_entries(self, xe):
        """(rows, cols, values, n_u + n_v): the COO entries of ``_force_jacobian`` (rows and cols fixed)."""
        ch = self.charge
        n = ch.n
        phi, q = xe[:n], self.net_charge(xe)
        rows, cols, vals = [], [], []
        off = 0
        for lo, hi, h in ((self.fu_lo, self.fu_hi, self.fu_h), (self.fv_lo, self.fv_hi, self.fv_h)):
            r = off + np.arange(lo.size)
            E = (phi[lo] - phi[hi]) / h
            qm = 0.5 * (q[lo] + q[hi])
            rows += [r, r]
            cols += [lo, hi]
            vals += [qm / h, -qm / h]
            for s, spc in enumerate(ch.species):
                o = (s + 1) * n
                rows += [r, r]
                cols += [o + lo, o + hi]
                vals += [0.5 * spc.sign * E, 0.5 * spc.sign * E]
            off += lo.size
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), off

    def normal_velocity(self, xf):
        return self.P @ xf

    def flow_rate(self, x) -> float:
        """Q' [m²/s] of the state ``x``."""
        xf = x[self.sl_f]
        return float(self.q_row @ xf[:self.flow.n_u])

    def set_closure(self, mode: str, target: float = 0.0):
        """``"gradient"``: G = target [Pa/m]; ``"flow"``: Q' = target [m²/s]."""
        if mode not in ("gradient", "flow"):
            raise ValueError(f"closure mode must be 'gradient' or 'flow', not {mode!r}")
        self.mode, self.target = mode, float(target)

    def project_closure(self, x):
        """``x`` with its u velocities corrected (least-norm) to satisfy a prescribed-flow closure.

        The closure row is algebraic: a start that violates it forces a jump in G of order ρ|ΔU|/Δτ
        in pseudo-time. Newton keeps a satisfied linear constraint satisfied."""
        if self.mode != "flow":
            out = np.array(x, float)
            out[self.ig] = self.target
            return out
        out = np.array(x, float)
        o = self.ne
        c = self.q_row
        dq = self.target - float(c @ out[o:o + self.flow.n_u])
        out[o:o + self.flow.n_u] += dq * c / float(c @ c)
        return out

    # ---- residual and Jacobian ----------------------------------------------
    def evaluate(self, x, voltage, jacobian=True, assembly: str = "pattern"):
        """(R, J): the residual and (if ``jacobian``) its exact Jacobian (CSC).

        ``assembly`` "pattern": the Jacobian's values written into its fixed
        pattern (:meth:`jacobian_pattern`); "products": the blocks assembled by
        sparse products and ``bmat`` (the reference, several times slower).
        """
        if assembly not in JACOBIAN_ASSEMBLIES:
            raise ValueError(f"Jacobian assembly must be one of {JACOBIAN_ASSEMBLIES}, not {assembly!r}")
        fl, ch = self.flow, self.charge
        xe, xf, G = self.split(x)
        un = self.normal_velocity(xf)
        if jacobian:
            Re, Jee, Jew = ch.evaluate(xe, voltage, un, velocity_jacobian=True)
        else:
            Re, _ = ch.evaluate(xe, voltage, un, jacobian=False)
        fu, fv = self.coulomb_force(xe)
        Rf = fl.residual(xf, self.rho, self.mu, fu + G, fv)
        if self.mode == "gradient":
            Rc = G - self.target
        else:
            Rc = float(self.q_row @ xf[:fl.n_u]) - self.target
        R = np.concatenate([Re, Rf, [Rc]])
        if self.source is not None:
            R = R - self.source
        if not jacobian:
            return R, None
        if assembly == "pattern":
            return R, self._pattern_jacobian(xe, xf, Jee, Jew)
        Jff = fl.jacobian(xf, self.rho, self.mu, assembly="products")
        Jfe = self._force_jacobian(xe)
        Jfe = sp.vstack([-Jfe, sp.csr_matrix((fl.n_p, self.ne))], format="csr")
        g_col = sp.csr_matrix((-np.ones(fl.n_u), (np.arange(fl.n_u), np.zeros(fl.n_u, dtype=int))),
                              shape=(self.nf, 1))
        if self.mode == "gradient":
            last = [None, sp.csr_matrix((1, self.nf)), sp.csr_matrix(np.ones((1, 1)))]
        else:
            row = np.zeros(self.nf)
            row[:fl.n_u] = self.q_row
            last = [None, sp.csr_matrix(row[None, :]), sp.csr_matrix((1, 1))]
        Jef = Jew @ self.P
        J = sp.bmat([[Jee, Jef, None], [Jfe, Jff, g_col], last], format="csc")
        return R, J

    def jacobian_pattern(self, Jee, Jew):
        """The fixed pattern of the monolithic Jacobian (``numerics.sparse_pattern.FixedPattern``) for the charge
        blocks' structure (``Jee`` CSC, ``Jew`` CSR: only their index arrays are read) and the closure mode.

        One per closure mode, built on first use and again only when that structure changes (the
        charge system's pattern is fixed on a grid; the check costs four array comparisons)."""
        fl = self.flow
        flow = fl.jacobian_pattern(self.rho)
        key = (flow, Jee.indptr, Jee.indices, Jew.indptr, Jew.indices)
        cached = self._patterns.get(self.mode)
        if cached is not None and cached[0][0] is flow \
                and all(np.array_equal(a, b) for a, b in zip(cached[0][1:], key[1:])):
            return cached[1]
        ne, nf, n = self.ne, self.nf, self.n
        b = PatternBuilder((n, n))
        b.values("ee", Jee.indices, np.repeat(np.arange(Jee.shape[1]), np.diff(Jee.indptr)))
        b.values("ef", np.repeat(np.arange(Jew.shape[0]), np.diff(Jew.indptr)), Jew.indices, 0, ne, right=self.P)
        rows, cols, _, _ = self._force_entries(np.zeros(ne))
        b.values("fe", rows, cols, ne, 0)
        b.values("ff", flow.indices, np.repeat(np.arange(nf), np.diff(flow.indptr)), ne, ne)
        b.constant("g", sp.csr_matrix((-np.ones(fl.n_u), (np.arange(fl.n_u), np.zeros(fl.n_u, int))),
                                      shape=(fl.n_u, 1)), ne, n - 1)
        if self.mode == "gradient":
            b.constant("closure", sp.csr_matrix(np.ones((1, 1))), n - 1, n - 1)
        else:
            b.constant("closure", sp.csr_matrix(self.q_row[None, :]), n - 1, ne)
        pattern = b.build()
        self._patterns[self.mode] = ((flow, *(a.copy() for a in key[1:])), pattern)
        return pattern

    def _pattern_jacobian(self, xe, xf, Jee, Jew):
        """The monolithic Jacobian written into :meth:`jacobian_pattern`: the blocks' values only."""
        pattern = self.jacobian_pattern(Jee, Jew)
        s, w = pattern.slots, pattern.weights()
        w[s["ee"]] = Jee.data
        w[s["ef"]] = Jew.data
        w[s["fe"]] = -self._force_entries(xe)[2]
        w[s["ff"]] = self.flow.jacobian_data(xf, self.rho, self.mu)[1]
        w[s["g"]] = w[s["closure"]] = 1.0
        return pattern.matrix(pattern.data(w, self.backend))

    # ---- scales and mass ----------------------------------------------------
    def scales(self, voltage):
        """Residual scales: charge rows as ``ChargeSystem.scaled``; momentum by the force scale
        εV²/d³; continuity by that scale over μ/h_min; the closure row by G or Q scales."""
        ch, fl = self.charge, self.flow
        n = ch.n
        qs, tt = ch.charge_scale(voltage), ch.transit_time(voltage)
        s = np.empty(self.n)
        s[:n] = qs * ch.area
        for k in range(len(ch.species)):
            s[(k + 1) * n:(k + 2) * n] = qs * ch.area / tt
        fs = qs * abs(voltage) / ch.length
        o = self.ne
        s[o:o + fl.n_u + fl.n_v] = fs
        s[o + fl.n_u + fl.n_v:o + self.nf] = fs * fl.h_min / self.mu
        h = self.grid.height
        s[self.ig] = fs if self.mode == "gradient" else fs * h ** 3 / self.mu
        return s

    def unknown_scales(self, voltage, x):
        """Typical size of each unknown: V for φ, εV/d² for densities, the state's largest speed (or the
        viscous speed f_s h²/μ) for velocities, f_s h for pressure and f_s for G."""
        ch, fl = self.charge, self.flow
        n, o = ch.n, self.ne
        qs = ch.charge_scale(voltage)
        fs = qs * abs(voltage) / ch.length
        h = self.grid.height
        uv = x[o:o + fl.n_u + fl.n_v]
        us = max(float(np.max(np.abs(uv))) if uv.size else 0.0, 1e-3 * fs * h ** 2 / self.mu)
        s = np.empty(self.n)
        s[:n] = abs(voltage)
        s[n:o] = qs
        s[o:o + fl.n_u + fl.n_v] = us
        s[o + fl.n_u + fl.n_v:o + self.nf] = fs * h
        s[self.ig] = fs
        return s

    def mass(self, pseudo_density: float | None = None):
        """Diagonal of the time-derivative term: |Ω| on species rows, ρ (or ``pseudo_density``) on velocities."""
        ch, fl = self.charge, self.flow
        n = ch.n
        m = np.zeros(self.n)
        m[n:self.ne] = np.tile(np.where(ch.free, ch.area, 0.0), len(ch.species))
        rho = self.rho if pseudo_density is None else pseudo_density
        m[self.ne:self.ne + fl.n_u + fl.n_v] = rho
        return m

    # ---- the solver protocol (``numerics.solvers.system``) ---------------------
    @property
    def nonnegative(self) -> slice:
        """The ion densities, clipped at zero by the solvers."""
        return slice(self.charge.n, self.ne)

    def time_scale(self, voltage) -> float:
        """The ion transit time d²/(KV) [s]: the unit of the pseudo-time steps."""
        return self.charge.transit_time(voltage)

    def pseudo_mass(self, voltage):
        """The pseudo-time mass: ``mass`` with ρ, or for Stokes flow the pseudo-density μ t_transit/h²."""
        tt = self.time_scale(voltage)
        pseudo_rho = self.rho if self.rho > 0 else self.mu * tt / self.grid.height ** 2
        return self.mass(pseudo_rho)

    def project(self, x):
        """``project_closure``: a start projected onto the closure constraint."""
        return self.project_closure(x)

    #: what to try when a time step fails (the solver's ``ConvergenceError`` hint)
    time_step_hint = "a finer grid ([grid] h_min_mm, h_max_mm), or a lower voltage"

    @staticmethod
    def parameter_label(voltage) -> str:
        return f"{voltage / KV:.4g} kV"

    def block_norms(self, R, scales) -> dict:
        """Scaled ∞-norm of each block of a residual (diagnostics)."""
        r = np.abs(R / scales)
        ch, fl = self.charge, self.flow
        n, ne = ch.n, self.ne
        return {"poisson": float(r[:n].max()), "charge": float(r[n:ne].max()) if ne > n else 0.0,
                "momentum": float(r[ne:ne + fl.n_u + fl.n_v].max()),
                "continuity": float(r[ne + fl.n_u + fl.n_v:ne + self.nf].max()), "closure": float(r[-1])}

    def pack(self, xe, xf=None, G=0.0):
        x = np.zeros(self.n)
        x[self.sl_e] = xe
        if xf is not None:
            x[self.sl_f] = xf
        x[self.ig] = G
        return x
