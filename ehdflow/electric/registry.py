"""Charge models, selected by name in ``[electric] model`` through a registry.

Each model is a class with a ``name`` attribute, registered with
``@register``; ``get_model(name)`` returns an instance and raises a
CaseError listing the valid names for an unknown one. The CLI's list of
models comes from ``MODELS`` too. The registry imports no model: the
package ``ehdflow.electric`` imports the built-in ones, which register
themselves (so importing this module through the package fills it).

A model declares what it can do as class attributes: ``convects_charge``
(its ``solve`` takes ``velocity=``, needed by two-way coupling, and it
implements the two-way protocol of ``ehdflow.electric.protocol``: ``system``,
``cold`` and ``result``). ``register`` checks the protocol.
Every model's ``solve(problem, case, voltage, state=None)`` returns an
``ElectricResult``; ``state`` is the ``result.state`` of a previous solve
(voltage continuation: each voltage of a sweep starts from the last).
"""

from __future__ import annotations

from ehdflow.electric.protocol import check_model
from ehdflow.errors import CaseError

MODELS: dict[str, type] = {}


def register(cls):
    """Class decorator: add a charge model to the registry under ``cls.name``."""
    missing = check_model(cls)
    if missing:
        raise TypeError(f"charge model {cls.__name__} must declare " + "; ".join(missing))
    MODELS[cls.name] = cls
    return cls


def get_model(name: str):
    """An instance of the charge model called ``name``."""
    try:
        return MODELS[name]()
    except KeyError:
        raise CaseError("electric.model", name, "one of " + ", ".join(repr(m) for m in sorted(MODELS))) from None


def model_names() -> list[str]:
    """The registered model names, sorted."""
    return sorted(MODELS)
