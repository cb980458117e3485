"""The public protocol of a charge model, and of a two-way one (``convects_charge = True``).

Every charge model (``registry.register``) declares ``name`` (str) and
``convects_charge`` (bool) and implements
``solve(problem, case, voltage, state=None) -> ElectricResult``.

A model that convects its charge can be coupled two-way to the flow
(``ehdflow.coupled``). It implements besides:

- ``solve(problem, case, voltage, state=None, velocity=None)``: with
  ``velocity = (u_faces, v_faces)`` [m/s] the charge is convected by it;
- ``system(problem, case, voltage)``: its potential–charge system
  (``ehdflow.electric.charge.ChargeSystem`` or one with the same
  ``evaluate(x, voltage, un, velocity_jacobian=True)``, ``n``, ``ne``,
  ``nvar``, species and scales), configured for ``voltage`` [V]; the
  coupled solver adds the flow to it;
- ``cold(system, voltage)``: the cold start of that system (the Laplace
  potential, no charge);
- ``result(problem, case, voltage, system, x, un, diagnostics)``: the
  ``ElectricResult`` of a state ``x`` of that system under the face-normal
  velocity ``un`` [m/s].

``check_model`` lists what a class lacks; ``registry.register`` refuses a
model that does not implement its protocol.
"""

from __future__ import annotations

import inspect

#: methods every charge model implements
CHARGE_MODEL_METHODS = ("solve",)
#: methods a two-way (charge-convecting) model implements besides
TWO_WAY_METHODS = ("system", "cold", "result")


def check_model(cls) -> list[str]:
    """What the charge model class ``cls`` lacks of its protocol (empty when complete)."""
    missing = []
    for attr, kind in (("name", str), ("convects_charge", bool)):
        if not isinstance(getattr(cls, attr, None), kind):
            missing.append(f"{attr} ({kind.__name__}) as a class attribute")
    methods = CHARGE_MODEL_METHODS + (TWO_WAY_METHODS if getattr(cls, "convects_charge", False) is True else ())
    for name in methods:
        if not callable(getattr(cls, name, None)):
            missing.append(f"method {name}()")
    solve = getattr(cls, "solve", None)
    if getattr(cls, "convects_charge", False) is True and callable(solve):
        try:
            params = inspect.signature(solve).parameters
        except (TypeError, ValueError):
            params = {}
        takes_any = any(q.kind is inspect.Parameter.VAR_KEYWORD for q in params.values())
        if "velocity" not in params and not takes_any:
            missing.append("solve(..., velocity=None) (the convecting velocity)")
    return missing
