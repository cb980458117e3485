"""Each list of scheme, backend, solver and mode names is defined once, in ehdflow.config (layer 1), and the
physics, numerics and CLI use that very tuple."""

import argparse

import pytest

from ehdflow.config import charge as config_charge
from ehdflow.config import flow as config_flow
from ehdflow.config import pump as config_pump
from ehdflow.config import ring as config_ring
from ehdflow.config import sections as config_sections
from ehdflow.config.case import SECTIONS


def _choices(section: str, key: str):
    import dataclasses

    cls = SECTIONS[section]
    return next(f for f in dataclasses.fields(cls) if f.name == key).metadata["choices"]


def test_config_is_the_one_source():
    from ehdflow.electric.charge import system
    from ehdflow.flow import convection
    from ehdflow.numerics import kernels, linear_solvers
    from rom import pump

    assert convection.SCHEMES is config_flow.CONVECTION_SCHEMES
    assert system.SCHEMES is config_charge.TRANSPORT_SCHEMES
    assert kernels.BACKENDS is config_sections.BACKENDS
    assert linear_solvers.LINEAR_SOLVERS is config_sections.LINEAR_SOLVERS
    assert pump.EXTRAPOLATIONS is config_ring.EXTRAPOLATIONS


@pytest.mark.parametrize("section, key, names", [
    ("flow", "convection_scheme", config_flow.CONVECTION_SCHEMES),
    ("flow", "coupling", config_flow.COUPLINGS),
    ("charge", "transport_scheme", config_charge.TRANSPORT_SCHEMES),
    ("solver", "backend", config_sections.BACKENDS),
    ("solver", "linear_solver", config_sections.LINEAR_SOLVERS),
    ("pump", "factor_mode", config_pump.FACTOR_MODES),
])
def test_case_keys_offer_the_config_lists(section, key, names):
    assert tuple(_choices(section, key)) == names


def _option(parser: argparse.ArgumentParser, argv: list[str], dest: str):
    action = parser
    for word in argv:
        sub = next(a for a in action._actions if isinstance(a, argparse._SubParsersAction))
        action = sub.choices[word]
    return next(a for a in action._actions if a.dest == dest)


def test_cli_choices_are_the_config_lists():
    from ehdflow.cli.main import build_parser

    p = build_parser()
    assert tuple(_option(p, ["calibrate"], "mode").choices) == config_pump.CALIBRATION_MODES
    assert set(config_pump.CALIBRATION_MODES) <= set(config_pump.FACTOR_MODES)
    assert tuple(_option(p, ["ring", "simulate"], "extrapolate").choices) == config_ring.EXTRAPOLATIONS
