"""The ``[charge]`` case section: parameters of the space-charge models."""

from __future__ import annotations

from dataclasses import dataclass

from ehdflow.config.schema import meta

INJECTION_LAWS = ("constant", "schottky", "linear_onset")
TRANSPORT_SCHEMES = ("exponential_fitting", "tvd")


@dataclass(frozen=True)
class ChargeSection:
    """Space-charge model parameters (used by unipolar_injection, bipolar_conduction and injection_conduction)."""

    diffusion: bool = meta(True, doc="include ionic diffusion D = K k_B T / e (Einstein)")
    injection_law: str = meta("constant", choices=INJECTION_LAWS,
                              doc="injection at the emitter (unipolar_injection, injection_conduction): constant q0; "
                                  "Schottky-type "
                                  "q0 = q_ref [exp(b(sqrt E - sqrt E_ref)) - exp(b(sqrt E_on - sqrt E_ref))]+ "
                                  "with b = sqrt(e^3/(4 pi eps))/(k_B T); or linear_onset "
                                  "q0 = q_ref (E - E_on)+ / E_ref (E: normal field at the emitter surface)")
    injection_strength_C: float = meta(10.0, "", "constant law: injection strength C = q0 d^2/(eps V), "
                                       "d = electrode gap (C >> 1: space-charge-limited)", lo=0.0, hi=1e9)
    q0_C_m3: float = meta(0.0, "C/m³", "constant law: injected charge density q0; 0 = take it from "
                          "injection_strength_C at the applied voltage", lo=0.0, hi=1e6)
    injection_q_ref_C_m3: float = meta(0.4, "C/m³", "schottky / linear_onset: charge density q_ref at the "
                                       "reference field", lo=0.0, hi=1e6, lo_open=True)
    injection_E_ref_V_m: float = meta(1e7, "V/m", "schottky / linear_onset: reference field E_ref",
                                      lo=0.0, hi=1e10, lo_open=True)
    injection_onset_V_m: float = meta(0.0, "V/m", "schottky / linear_onset: onset field E_on below which "
                                      "nothing is injected", lo=0.0, hi=1e10)
    mobility_ratio: float = meta(1.0, "", "bipolar / injection_conduction: K-/K+ (K+ = liquid.mobility_m2_Vs)",
                                 lo=0.01, hi=100.0)
    injected_mobility_ratio: float = meta(1.0, "", "injection_conduction: K_inj/K+ of the injected ions "
                                          "(1: they share the mobility of the dissociation-born positives)",
                                          lo=0.01, hi=100.0)
    field_enhanced_dissociation: bool = meta(True, doc="bipolar / injection_conduction: k_d(E) = k_d0 F(w(|E|)) "
                                             "(Onsager); false: k_d = k_d0")
    transport_scheme: str = meta("exponential_fitting", choices=TRANSPORT_SCHEMES,
                                 doc="face flux of the charge transport (docs/charge_transport.md): "
                                     "exponential_fitting = Scharfetter-Gummel (exact for 1-D constant-field "
                                     "drift-diffusion; first order where drift dominates); tvd = limited "
                                     "second-order upwind drift (C1 product van Albada limiter, "
                                     "positivity-preserving) plus central diffusion")
    transient_time_s: float = meta(0.0, "s", "0: steady solve; > 0: backward-Euler transient from "
                                   "charge-free liquid to this time", lo=0.0, hi=1e6)
    transient_steps: int = meta(100, "", "transient: number of equal time steps (each a Newton solve; at most "
                                "200 per fastest charge time scale, the transit G²/(KV) or the relaxation ε/σ, "
                                "and at least 100 allowed)", lo=1, hi=10000)
