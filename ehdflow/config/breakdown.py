"""The name lists of the breakdown study (``ehdflow breakdown --criterion``, ``--fit``) and its default margin.

Defined here, without physics, so that the command line offers them without importing
``ehdflow.breakdown`` (NumPy, SciPy); ``ehdflow.breakdown.criterion`` and ``ehdflow.breakdown.law`` use them.
"""

from __future__ import annotations

#: breakdown criteria by name, with what each margin means
CRITERIA = {
    "voltage": "margin = V_bd(G)/V with the fitted breakdown-voltage law",
    "field": "margin = E_bd(G)/E_peak with the breakdown field calibrated on the converged peak field",
    "both": "the smaller of the voltage and field margins",
}
#: the required margin M_req (dimensionless): ``safe`` at or above it
DEFAULT_MARGIN = 1.2
#: how the breakdown law is fitted to the observations
FIT_METHODS = {
    "failures": "weighted least squares on the failures; withstood points checked against the fit",
    "censored": "maximum likelihood with withstood points as lower bounds (Tobit)",
}
