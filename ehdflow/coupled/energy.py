"""The electric power balance of a coupled state, exact at the discrete level.

For each species k and transport face f the flux splits as

    F = |f| w q̄ + (F − |f| w q̄),      w = s_k K_k E_n + u_n,

a drift-and-convection part on the face mean q̄ and an (effective, including
the scheme's own) diffusion part; for the two-point Scharfetter–Gummel flux
F = a_L q_L − a_R q_R the latter is −½ (a_L + a_R)(q_R − q_L). Multiplying by
s_k E_n h = s_k (φ_L − φ_R) and summing over faces and species gives, term by term,

    V·I = Σ q̄ K E_n² |f| h  +  Σ s_k q̄ u_n E_n |f| h  +  Σ s_k (F − |f| w q̄) E_n h
        =       P_ohmic      +        P_convective      +            P_diffusive

where V·I, with I the current leaving the emitter, follows from summation by
parts once the net-charge equation holds. The continuous identity is
V·I = ∫ q K E² + ∫ q u·E − ∫ D ∇q·E. ``residual`` is the relative
mismatch, which closes to the solver tolerance. P_convective equals the work
of the Coulomb force on the flow, Σ f·u |V| over the MAC faces (the force is
q̄ E_n on the same faces), which is returned as ``coulomb_work_W_m``.
"""

from __future__ import annotations

import numpy as np

from ehdflow.domain.geometry import EMITTER


def power_balance(system, x, voltage: float) -> dict:
    """Electric power and its three parts [W/m per unit depth] of the coupled state ``x``."""
    ch, fl = system.charge, system.flow
    f = ch.faces
    xe, xf, _ = system.split(x)
    un = system.normal_velocity(xf)
    p_ohm = p_conv = p_diff = 0.0
    i_emitter = 0.0
    em = f.tag == EMITTER
    for _, spc, En, w, F, qL, qR in ch.face_fluxes(xe, voltage, un):
        qm = 0.5 * (qL + qR)
        dphi = En * f.h
        p_ohm += float(np.sum(f.area * spc.mobility * En * qm * dphi))
        p_conv += float(np.sum(spc.sign * f.area * un * qm * dphi))
        # the rest of the flux, F − |f| w q̄ (= −½(a_L + a_R)(q_R − q_L) for a two-point flux)
        p_diff += float(np.sum(spc.sign * (F - f.area * w * qm) * dphi))
        i_emitter += spc.sign * float(np.sum((F * f.into_liquid)[em]))
    fu, fv = system.coulomb_force(xe)
    u, v = xf[:fl.n_u], xf[fl.n_u:fl.n_u + fl.n_v]
    work = float(np.sum(fu * u * fl.u_volume) + np.sum(fv * v * fl.v_volume))
    p_el = voltage * i_emitter
    total = p_ohm + p_conv + p_diff
    scale = max(abs(p_el), abs(p_ohm), 1e-300)
    return {"electric_power_W_m": p_el, "emitter_current_A_m": i_emitter, "ohmic_power_W_m": p_ohm,
            "convective_power_W_m": p_conv, "diffusive_power_W_m": p_diff, "coulomb_work_W_m": work,
            "energy_identity_residual": abs(p_el - total) / scale}


def averaged_power_balance(mean_terms: dict) -> dict:
    """The power balance of time-averaged terms (``power_balance`` entries averaged over a window).

    In an unsteady state V·I and the three parts differ at each instant by the rate of change of
    the stored electric energy; over a long window that averages out, so the identity of the
    means closes to O(ΔW/T)."""
    out = dict(mean_terms)
    total = out["ohmic_power_W_m"] + out["convective_power_W_m"] + out["diffusive_power_W_m"]
    p_el = out["electric_power_W_m"]
    scale = max(abs(p_el), abs(out["ohmic_power_W_m"]), 1e-300)
    out["energy_identity_residual"] = abs(p_el - total) / scale
    return out
