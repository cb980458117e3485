"""Discrete incompressible Navier–Stokes system on a MAC grid: residual and Jacobian.

Momentum (per unit volume, N/m³), divided form on each velocity control volume::

    rho * div(u u) - mu * lap(u) + grad(p) - G e_x - f = 0
    div(u) = 0

Convection is the conservative second-order central (Harlow–Welch) form with
linear interpolation weights (``convection_scheme = "central"``, the default),
or that flux with an upwind correction, F = U φ_c − c(U) Δφ, that bounds it
at high cell Reynolds number (``"upwind"``: first order; ``"hybrid"``: central
where the cell Reynolds number is below 2, upwind above; see
``flow.convection``). Every face flux is corrected on the face where the
central flux lives: u·u at cell centres and u·v at corners. Viscous terms are second-order central with a
quadratic no-slip closure at walls and solid surfaces, the body force ``f`` is
given at cell centres and interpolated linearly to the faces (or given directly
on the faces). The pressure level is fixed by setting p = 0 in one reference
fluid cell and dropping that cell's continuity equation (implied by the others:
the net flux out of a closed or periodic domain vanishes); output pressures are
shifted to zero volume mean. (A Lagrange multiplier would add a dense row and
column, which makes sparse LU about four times slower.)
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ehdflow.flow.convection import WIDE, check_scheme, flux_correction
from ehdflow.flow.staggered import Axis, wall_flux_operator
from ehdflow.numerics.kernels import get_backend
from ehdflow.numerics.sparse_pattern import PatternBuilder

#: the Jacobian's assembly: values written into a fixed pattern (the default), or sparse products and ``bmat``
JACOBIAN_ASSEMBLIES = ("pattern", "products")


def _shift(shape, axis: int, step: int, periodic: bool) -> sp.csr_matrix:
    """(S z)[i] = z[i + step] along ``axis`` of a C-ordered ``shape`` array; 0 beyond a non-periodic end."""
    idx = np.arange(int(np.prod(shape))).reshape(shape)
    n = shape[axis]
    k = np.arange(n)
    src = (k + step) % n
    ok = np.ones(n, bool) if periodic else (k + step >= 0) & (k + step < n)
    rows = np.take(idx, k[ok], axis=axis).ravel()
    cols = np.take(idx, src[ok], axis=axis).ravel()
    return sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(idx.size, idx.size))


def _restrict_rows(A, mask):
    return A.tocsr()[np.flatnonzero(mask.ravel())]


def _restrict_cols(A, mask):
    return A.tocsc()[:, np.flatnonzero(mask.ravel())].tocsr()


class MACSystem:
    """Operators and bookkeeping for one grid + solid mask + wall setup.

    Unknown vector ``x = [u_free, v_free, p_fluid_except_reference]``.
    ``convection_scheme`` (an attribute, read at every residual and Jacobian
    evaluation): one of ``flow.convection.SCHEMES``. ``backend`` ("numba" or
    "numpy"): the kernels that write the Jacobian's values into its fixed
    pattern (:meth:`jacobian_pattern`).
    """

    def __init__(self, grid, solid=None, lid_velocity: float = 0.0, periodic_y: bool = False,
                 convection_scheme: str = "central", backend: str = "numba"):
        self.grid = grid
        self.convection_scheme = check_scheme(convection_scheme)
        get_backend(backend, "scatter")  # a ValueError naming an unknown backend, here rather than at first use
        self.backend = backend
        self._patterns = {}
        ax = Axis(np.asarray(grid.xf), bool(grid.periodic_x))
        ay = Axis(np.asarray(grid.yf), bool(periodic_y))
        self.ax, self.ay = ax, ay
        nx, ny, nfx, nfy = ax.n, ay.n, ax.nf, ay.nf
        self.nx, self.ny, self.nfx, self.nfy = nx, ny, nfx, nfy
        solid = np.zeros((nx, ny), bool) if solid is None else np.asarray(solid, bool)
        self.solid = solid
        self.fluid = ~solid
        self.p_unknown = self.fluid.copy()
        self.p_unknown.flat[int(np.flatnonzero(self.fluid.ravel())[0])] = False
        self.lid_velocity = float(lid_velocity)

        # --- node classification --------------------------------------------------------
        left = np.ones((nfx, ny), bool)   # cell to the left of u-face solid (or wall)
        right = np.ones((nfx, ny), bool)
        i = np.arange(nfx)
        has_l = (i > 0) | ax.periodic
        has_r = i < nx
        left[has_l] = solid[(i[has_l] - 1) % nx]
        right[has_r] = solid[i[has_r]]
        self.u_free = ~left & ~right
        self.u_inside = left & right
        below = np.ones((nx, nfy), bool)
        above = np.ones((nx, nfy), bool)
        j = np.arange(nfy)
        has_b = (j > 0) | ay.periodic
        has_a = j < ny
        below[:, has_b] = solid[:, (j[has_b] - 1) % ny]
        above[:, has_a] = solid[:, j[has_a]]
        self.v_free = ~below & ~above
        self.v_inside = below & above

        nu_full, nv_full, nc_full = nfx * ny, nx * nfy, nfx * nfy
        Ix, Iy = sp.identity(nx, format="csr"), sp.identity(ny, format="csr")
        Ifx, Ify = sp.identity(nfx, format="csr"), sp.identity(nfy, format="csr")
        def kron(a, b):
            return sp.kron(a, b, format="csr")

        # --- full-space operators -------------------------------------------------------
        Gx = kron(ax.gradient(), Iy)            # p -> u
        Gy = kron(Ix, ay.gradient())            # p -> v
        Dx = kron(ax.divergence(), Iy)          # u -> p
        Dy = kron(Ix, ay.divergence())          # v -> p
        u_to_cells = kron(ax.to_cells(), Iy)    # u -> cells
        v_to_cells = kron(Ix, ay.to_cells())    # v -> cells
        u_to_corners = kron(Ifx, ay.to_faces())  # u -> corners (linear in y)
        v_to_corners = kron(ax.to_faces(), Ify)  # v -> corners (linear in x)
        cells_diff_u = Gx                        # d/dx of a cell quantity, on u faces
        cells_diff_v = Gy
        corners_diff_u = kron(Ifx, ay.divergence())  # corners -> u
        corners_diff_v = kron(ax.divergence(), Ify)  # corners -> v

        # lid value at the top-wall corners for the u interpolation
        b_ucorner = np.zeros((nfx, nfy))
        if not ay.periodic and self.lid_velocity != 0.0:
            b_ucorner[:, ny] = self.lid_velocity
        # viscous operators
        lap_u_x = kron(ax.face_lap(), Iy)
        node_u = np.arange(nu_full).reshape(nfx, ny)
        corner = np.arange(nc_full).reshape(nfx, nfy)
        Fu, bFu = wall_flux_operator(ay, node_u, corner, self.u_free, self.u_inside, nu_full, nc_full,
                                     hi_wall_value=0.0 if ay.periodic else self.lid_velocity)
        lap_u = lap_u_x + corners_diff_u @ Fu
        b_lap_u = corners_diff_u @ bFu
        lap_v_y = kron(Ix, ay.face_lap())
        node_v = np.arange(nv_full).reshape(nx, nfy)
        Fv, bFv = wall_flux_operator(ax, node_v.T, corner.T, self.v_free.T, self.v_inside.T, nv_full, nc_full)
        lap_v = lap_v_y + corners_diff_v @ Fv
        b_lap_v = corners_diff_v @ bFv
        u_yy, b_u_yy = corners_diff_u @ Fu, corners_diff_u @ bFu

        # --- restriction ----------------------------------------------------------------
        uf, vf, pf = self.u_free, self.v_free, self.p_unknown
        self.n_u, self.n_v, self.n_p = int(uf.sum()), int(vf.sum()), int(pf.sum())
        R, C = _restrict_rows, _restrict_cols
        self.lap_u = R(C(lap_u, uf), uf)
        self.b_lap_u = b_lap_u[uf.ravel()]
        self.u_yy = R(C(u_yy, uf), uf)  # d²u/dy² on the free u nodes (flow-rate quadrature)
        self.b_u_yy = b_u_yy[uf.ravel()]
        self.lap_v = R(C(lap_v, vf), vf)
        self.b_lap_v = b_lap_v[vf.ravel()]
        self.grad_x = R(C(Gx, pf), uf)
        self.grad_y = R(C(Gy, pf), vf)
        self.div_x = R(C(Dx, uf), pf)
        self.div_y = R(C(Dy, vf), pf)
        # convection pieces
        self.u_cells = C(u_to_cells, uf)
        self.v_cells = C(v_to_cells, vf)
        self.u_corners = C(u_to_corners, uf)
        self.b_ucorner = b_ucorner.ravel()
        self.v_corners = C(v_to_corners, vf)
        self.cdu = R(cells_diff_u, uf)       # cell field -> u rows
        self.cdv = R(cells_diff_v, vf)
        self.kdu = R(corners_diff_u, uf)     # corner field -> u rows
        self.kdv = R(corners_diff_v, vf)
        # upwind corrections: jumps of the advected component across each flux face, interpolation
        # weights and node distances (``flow.convection``)
        self.ju_cells = C(kron(ax.jump_to_cells(), Iy), uf)       # u_{i+1} - u_i at cells
        self.jv_cells = C(kron(Ix, ay.jump_to_cells()), vf)       # v_{j+1} - v_j at cells
        self.ju_corners = C(kron(Ifx, ay.jump_to_faces()), uf)    # u_j - u_{j-1} at corners (0 on walls)
        self.jv_corners = C(kron(ax.jump_to_faces(), Ify), vf)    # v_i - v_{i-1} at corners
        half_u = np.full(nx * ny, 0.5)
        wb_y, wa_y = (np.broadcast_to(w[None, :], (nfx, nfy)).ravel() for w in ay.face_weights())
        wb_x, wa_x = (np.broadcast_to(w[:, None], (nfx, nfy)).ravel() for w in ax.face_weights())
        self._w = {"cu": (half_u, half_u), "cv": (half_u, half_u), "ku": (wb_y, wa_y), "kv": (wb_x, wa_x)}
        # the jumps one node further on (wide schemes): the jump of the neighbouring face along the flux direction
        wide = {"cu": ((nx, ny), 0, ax.periodic), "cv": ((nx, ny), 1, ay.periodic),
                "ku": ((nfx, nfy), 1, ay.periodic), "kv": ((nfx, nfy), 0, ax.periodic)}
        jumps = {"cu": self.ju_cells, "cv": self.jv_cells, "ku": self.ju_corners, "kv": self.jv_corners}
        self._jump_op = jumps
        self._jump_lo = {k: (_shift(*wide[k][:2], -1, wide[k][2]) @ J).tocsr() for k, J in jumps.items()}
        self._jump_hi = {k: (_shift(*wide[k][:2], +1, wide[k][2]) @ J).tocsr() for k, J in jumps.items()}
        with np.errstate(divide="ignore"):
            self._inv_delta = {
                "cu": 1.0 / np.broadcast_to(ax.widths[:, None], (nx, ny)).ravel(),
                "cv": 1.0 / np.broadcast_to(ay.widths[None, :], (nx, ny)).ravel(),
                "ku": 1.0 / np.broadcast_to(ay.centre_distance()[None, :], (nfx, nfy)).ravel(),
                "kv": 1.0 / np.broadcast_to(ax.centre_distance()[:, None], (nfx, nfy)).ravel()}
        # body force interpolation cell -> faces
        self.force_to_u = R(kron(ax.to_faces(), Iy), uf)
        self.force_to_v = R(kron(Ix, ay.to_faces()), vf)
        self.cell_volume = np.outer(ax.widths, ay.widths)
        self.gauge = self.cell_volume[self.fluid] / self.cell_volume[self.fluid].sum()
        h = min(ax.widths.min(), ay.widths.min())
        self.h_min = float(h)
        self.u_volume = np.outer(ax.centre_distance(), ay.widths)[uf]
        self.v_volume = np.outer(ax.widths, ay.centre_distance())[vf]
        self.n_unknowns = self.n_u + self.n_v + self.n_p
        self._su = slice(0, self.n_u)
        self._sv = slice(self.n_u, self.n_u + self.n_v)
        self._sp = slice(self.n_u + self.n_v, self.n_u + self.n_v + self.n_p)

    # --- vector helpers --------------------------------------------------------------------
    def split(self, x):
        return x[self._su], x[self._sv], x[self._sp], None

    def forcing(self, body_force=None, face_force=None, pressure_gradient: float = 0.0):
        """Momentum source on the free faces [N/m³]: interpolated cell force + face force + G."""
        fu = np.full(self.n_u, float(pressure_gradient))
        fv = np.zeros(self.n_v)
        if body_force is not None:
            fx, fy = body_force
            fu += self.force_to_u @ np.asarray(fx, float).ravel()
            fv += self.force_to_v @ np.asarray(fy, float).ravel()
        if face_force is not None:
            gx, gy = face_force
            fu += np.asarray(gx, float)[: self.nfx].ravel()[self.u_free.ravel()]
            fv += np.asarray(gy, float)[:, : self.nfy].ravel()[self.v_free.ravel()]
        return fu, fv

    def residual(self, x, rho, mu, fu, fv):
        """Residual vector [momentum u, momentum v, continuity, gauge]."""
        u, v, p, _ = self.split(x)
        cu, cv = self._convection(u, v, mu / rho) if rho != 0.0 else (0.0, 0.0)
        ru = rho * cu - mu * (self.lap_u @ u + self.b_lap_u) + self.grad_x @ p - fu
        rv = rho * cv - mu * (self.lap_v @ v + self.b_lap_v) + self.grad_y @ p - fv
        rc = self.div_x @ u + self.div_y @ v
        return np.concatenate([ru, rv, rc])

    def _corrections(self, u, v, nu):
        """{face set: (K, ∂K/∂U, ∂K/∂Δ, ∂K/∂Δ₋, ∂K/∂Δ₊)} of the flux corrections (empty for central).

        Face sets: ``cu`` u·u at cells (advecting u_c), ``cv`` v·v at cells
        (v_c), ``ku`` u·v at corners advecting u with v_k, ``kv`` advecting v
        with u_k. The convective flux of each face is the central one minus K.
        """
        scheme = check_scheme(self.convection_scheme)
        if scheme == "central":
            return {}
        uc, vc, uk, vk = self._parts(u, v)
        adv = {"cu": uc, "cv": vc, "ku": vk, "kv": uk}
        comp = {"cu": u, "cv": v, "ku": u, "kv": v}
        out = {}
        for k, U in adv.items():
            phi = comp[k]
            d = self._jump_op[k] @ phi
            lo, hi = (self._jump_lo[k] @ phi, self._jump_hi[k] @ phi) if scheme in WIDE else (d, d)
            wb, wa = self._w[k]
            out[k] = flux_correction(U, d, lo, hi, wb, wa, nu * self._inv_delta[k], scheme)
        return out

    def _convection(self, u, v, nu):
        """(∇·(u u))_x on the u rows and (∇·(u v))_y on the v rows, with the scheme's corrections."""
        cu, cv = self._conv_u(u, v), self._conv_v(u, v)
        corr = self._corrections(u, v, nu)
        if corr:
            cu = cu - self.cdu @ corr["cu"][0] - self.kdu @ corr["ku"][0]
            cv = cv - self.kdv @ corr["kv"][0] - self.cdv @ corr["cv"][0]
        return cu, cv

    def _correction_jacobian(self, u, v, nu):
        """{(row, column) component: ∂(Σ D K)/∂(u or v)} of the corrections, components "u"/"v"."""
        corr = self._corrections(u, v, nu)
        if not corr:
            return {}
        dg = sp.diags
        div = {"cu": ("u", self.cdu), "ku": ("u", self.kdu), "kv": ("v", self.kdv), "cv": ("v", self.cdv)}
        adv = {"cu": ("u", self.u_cells), "cv": ("v", self.v_cells), "ku": ("v", self.v_corners),
               "kv": ("u", self.u_corners)}
        advected = {"cu": "u", "cv": "v", "ku": "u", "kv": "v"}
        out = {}
        for k, (K, dU, dd, dlo, dhi) in corr.items():
            row, D = div[k]
            col, A = adv[k]
            parts = [((row, col), D @ dg(dU) @ A)]
            J = dg(dd) @ self._jump_op[k]
            if np.any(dlo) or np.any(dhi):
                J = J + dg(dlo) @ self._jump_lo[k] + dg(dhi) @ self._jump_hi[k]
            parts.append(((row, advected[k]), D @ J))
            for key, M in parts:
                out[key] = M if key not in out else out[key] + M
        return out

    def _parts(self, u, v):
        uc = self.u_cells @ u
        vc = self.v_cells @ v
        uk = self.u_corners @ u + self.b_ucorner
        vk = self.v_corners @ v
        return uc, vc, uk, vk

    def _conv_u(self, u, v):
        uc, vc, uk, vk = self._parts(u, v)
        return self.cdu @ (uc * uc) + self.kdu @ (uk * vk)

    def _conv_v(self, u, v):
        uc, vc, uk, vk = self._parts(u, v)
        return self.kdv @ (uk * vk) + self.cdv @ (vc * vc)

    def _scheme_family(self) -> str:
        """The Jacobian pattern's scheme family: "central" (no correction), "narrow" (Δ only) or "wide" (Δ±)."""
        scheme = check_scheme(self.convection_scheme)
        return "central" if scheme == "central" else ("wide" if scheme in WIDE else "narrow")

    def _correction_terms(self):
        """(face set, row component, divergence, column component, advecting interpolation, advected component)
        of each flux correction (the order of ``_correction_jacobian``)."""
        return (("cu", "u", self.cdu, "u", self.u_cells, "u"), ("cv", "v", self.cdv, "v", self.v_cells, "v"),
                ("ku", "u", self.kdu, "v", self.v_corners, "u"), ("kv", "v", self.kdv, "u", self.u_corners, "v"))

    def jacobian_pattern(self, rho: float):
        """The fixed CSC pattern of :meth:`jacobian` and its index map (``numerics.sparse_pattern``), built once
        per structure: inertial (ρ ≠ 0) or not, and the convection scheme's family."""
        key = (rho != 0.0, self._scheme_family() if rho != 0.0 else "central")
        pattern = self._patterns.get(key)
        if pattern is not None:
            return pattern
        nu, nv = self.n_u, self.n_v
        at = {"u": 0, "v": nu, "p": nu + nv}
        b = PatternBuilder((self.n_unknowns, self.n_unknowns))
        # each entry sums its contributions in the order added: the convection terms first, the viscous and
        # mass terms (larger, on the same entries) last, as the sparse products did (less round-off)
        if key[0]:
            b.product("uu_cells", self.cdu, self.u_cells, 0, 0)
            b.product("uu_corners", self.kdu, self.u_corners, 0, 0)
            b.product("uv_corners", self.kdu, self.v_corners, 0, nu)
            b.product("vu_corners", self.kdv, self.u_corners, nu, 0)
            b.product("vv_corners", self.kdv, self.v_corners, nu, nu)
            b.product("vv_cells", self.cdv, self.v_cells, nu, nu)
            if key[1] != "central":
                for k, row, D, col, A, advected in self._correction_terms():
                    b.product(f"{k}_U", D, A, at[row], at[col])
                    b.product(f"{k}_d", D, self._jump_op[k], at[row], at[advected])
                    if key[1] == "wide":
                        b.product(f"{k}_lo", D, self._jump_lo[k], at[row], at[advected])
                        b.product(f"{k}_hi", D, self._jump_hi[k], at[row], at[advected])
        b.constant("lap_u", self.lap_u, 0, 0)
        b.constant("lap_v", self.lap_v, nu, nu)
        b.constant("mass", sp.identity(nu + nv, format="csr"), 0, 0)
        b.constant("grad_x", self.grad_x, 0, at["p"])
        b.constant("grad_y", self.grad_y, nu, at["p"])
        b.constant("div_x", self.div_x, at["p"], 0)
        b.constant("div_y", self.div_y, at["p"], nu)
        pattern = self._patterns[key] = b.build()
        return pattern

    def jacobian_data(self, x, rho, mu, mass_coefficient: float = 0.0):
        """(pattern, data): :meth:`jacobian_pattern` and the Jacobian's values in its CSC order."""
        pattern = self.jacobian_pattern(rho)
        s, w = pattern.slots, pattern.weights()
        w[s["lap_u"]] = w[s["lap_v"]] = -mu
        w[s["mass"]] = mass_coefficient
        w[s["grad_x"]] = w[s["grad_y"]] = w[s["div_x"]] = w[s["div_y"]] = 1.0
        if rho != 0.0:
            u, v, _, _ = self.split(x)
            uc, vc, uk, vk = self._parts(u, v)
            w[s["uu_cells"]] = 2.0 * rho * uc
            w[s["uu_corners"]] = rho * vk
            w[s["uv_corners"]] = rho * uk
            w[s["vu_corners"]] = rho * vk
            w[s["vv_corners"]] = rho * uk
            w[s["vv_cells"]] = 2.0 * rho * vc
            corr = self._corrections(u, v, mu / rho)
            for k, (_, dU, dd, dlo, dhi) in corr.items():  # the corrections enter with a minus sign
                w[s[f"{k}_U"]] = -rho * dU
                w[s[f"{k}_d"]] = -rho * dd
                if f"{k}_lo" in s:
                    w[s[f"{k}_lo"]] = -rho * dlo
                    w[s[f"{k}_hi"]] = -rho * dhi
        return pattern, pattern.data(w, self.backend)

    def jacobian(self, x, rho, mu, mass_coefficient: float = 0.0, assembly: str = "pattern"):
        """Exact Jacobian of :meth:`residual` (plus ``mass_coefficient`` on velocity rows), CSC.

        ``assembly`` "pattern": the values written into the fixed pattern of
        :meth:`jacobian_pattern` (explicit zeros where a term vanishes at this
        state); "products": the sparse products and ``bmat`` of
        :meth:`assembled_jacobian` (the reference; about ten times slower).
        """
        if assembly == "products":
            return self.assembled_jacobian(x, rho, mu, mass_coefficient)
        if assembly != "pattern":
            raise ValueError(f"Jacobian assembly must be one of {JACOBIAN_ASSEMBLIES}, not {assembly!r}")
        pattern, data = self.jacobian_data(x, rho, mu, mass_coefficient)
        return pattern.matrix(data)

    def assembled_jacobian(self, x, rho, mu, mass_coefficient: float = 0.0):
        """:meth:`jacobian` by sparse products and ``bmat`` (no fixed pattern: exact zeros are dropped)."""
        u, v, _, _ = self.split(x)
        uc, vc, uk, vk = self._parts(u, v)
        dg = sp.diags
        Juu = -mu * self.lap_u
        Jvv = -mu * self.lap_v
        Juv = Jvu = None
        if rho != 0.0:
            Juu = Juu + rho * (self.cdu @ dg(2 * uc) @ self.u_cells + self.kdu @ dg(vk) @ self.u_corners)
            Juv = rho * (self.kdu @ dg(uk) @ self.v_corners)
            Jvu = rho * (self.kdv @ dg(vk) @ self.u_corners)
            Jvv = Jvv + rho * (self.kdv @ dg(uk) @ self.v_corners + self.cdv @ dg(2 * vc) @ self.v_cells)
            dK = self._correction_jacobian(u, v, mu / rho)
            if dK:  # the corrections enter with a minus sign: F = central − K
                Juu = Juu - rho * dK[("u", "u")]
                Juv = Juv - rho * dK[("u", "v")]
                Jvu = Jvu - rho * dK[("v", "u")]
                Jvv = Jvv - rho * dK[("v", "v")]
        if mass_coefficient:
            Juu = Juu + mass_coefficient * sp.identity(self.n_u)
            Jvv = Jvv + mass_coefficient * sp.identity(self.n_v)
        blocks = [
            [Juu, Juv, self.grad_x],
            [Jvu, Jvv, self.grad_y],
            [self.div_x, self.div_y, None],
        ]
        return sp.bmat(blocks, format="csc")

    # --- field reconstruction ----------------------------------------------------------------
    def full_fields(self, x):
        """(u on all x-faces (nx+1, ny), v on all y-faces (nx, ny+1), p (nx, ny), NaN in solids)."""
        u, v, p, _ = self.split(x)
        uf = np.zeros(self.nfx * self.ny)
        uf[self.u_free.ravel()] = u
        vf = np.zeros(self.nx * self.nfy)
        vf[self.v_free.ravel()] = v
        pf = np.zeros(self.nx * self.ny)
        pf[self.p_unknown.ravel()] = p
        pf[self.fluid.ravel()] -= self.gauge @ pf[self.fluid.ravel()]
        pf[self.solid.ravel()] = np.nan
        uf = uf.reshape(self.nfx, self.ny)
        vf = vf.reshape(self.nx, self.nfy)
        if self.ax.periodic:
            uf = np.vstack([uf, uf[:1]])
        if self.ay.periodic:
            vf = np.hstack([vf, vf[:, :1]])
        return uf, vf, pf.reshape(self.nx, self.ny)

    def pack(self, u_faces, v_faces, p=None):
        """Inverse of :meth:`full_fields` (velocity on full face arrays, p optional)."""
        u = np.asarray(u_faces, float)[: self.nfx].ravel()[self.u_free.ravel()]
        v = np.asarray(v_faces, float)[:, : self.nfy].ravel()[self.v_free.ravel()]
        if p is None:
            pp = np.zeros(self.n_p)
        else:
            pp = np.asarray(p, float).ravel()
            pp = (pp - pp[self.fluid.ravel() & ~self.p_unknown.ravel()][0])[self.p_unknown.ravel()]
        return np.concatenate([u, v, pp])

    def flow_rate(self, x) -> float:
        """Q' [m²/s]: (1/L) ∫∫ u dA over the u control volumes.

        Each u value is turned into its y-cell average, u + dy²/24 ∂²u/∂y²
        (the discrete second derivative, including the wall closure), so the
        quadrature is exact for parabolic profiles.
        """
        u = self.split(x)[0]
        dy = np.broadcast_to(self.ay.widths, (self.nfx, self.ny))[self.u_free]
        mean_u = u + dy ** 2 / 24.0 * (self.u_yy @ u + self.b_u_yy)
        return float(np.sum(self.u_volume * mean_u) / self.ax.span)

    def kinetic_energy(self, x, rho):
        """Kinetic energy per unit depth [J/m] with MAC control volumes."""
        u, v, _, _ = self.split(x)
        return 0.5 * rho * (np.sum(self.u_volume * u * u) + np.sum(self.v_volume * v * v))

    def residual_norm(self, r, mu):
        """Infinity norm with continuity rows scaled to momentum units (mu / h_min)."""
        scale = np.ones_like(r)
        scale[self._sp] = mu / self.h_min
        return float(np.max(np.abs(r * scale)))
