"""One grammar for every list option of the command line (``--voltages-kV``, ``--gaps-mm``): space-separated
values, comma lists and FIRST:LAST:STEP ranges (LAST included), mixed; errors name the option, the value and
the allowed form."""

import pytest

from ehdflow.breakdown.study import parse_voltages
from ehdflow.cli.main import build_parser, main
from ehdflow.cli.options import parse_values
from ehdflow.config.units import KV
from ehdflow.errors import CaseError

CASE = "cases/paper_pump_curve.toml"


@pytest.mark.parametrize("words, values", [
    (["1", "2"], (1.0, 2.0)),
    (["1,2"], (1.0, 2.0)),
    ("1,2", (1.0, 2.0)),
    (["1 2"], (1.0, 2.0)),
    (["1:3:1"], (1.0, 2.0, 3.0)),
    (["1:11:3"], (1.0, 4.0, 7.0, 10.0, 11.0)),
    (["1:5:2,8", "10", "0.5"], (1.0, 3.0, 5.0, 8.0, 10.0, 0.5)),
    (["6,8,10,"], (6.0, 8.0, 10.0)),
])
def test_every_form_and_their_mix(words, values):
    assert parse_values("--voltages-kV", words, "kV") == values


@pytest.mark.parametrize("words, shown", [
    (["x"], "'x'"), (["1", "a"], "'a'"), (["0"], "'0'"), (["-1"], "'-1'"), (["nan"], "'nan'"),
    (["inf"], "'inf'"), (["1:2"], "'1:2'"), (["1:2:3:4"], "'1:2:3:4'"), (["1,,x"], "'x'"), ([""], "''"), ([], "''"),
])
def test_errors_name_the_option_the_value_and_the_form(words, shown):
    with pytest.raises(CaseError) as exc:
        parse_values("--gaps-mm", words, "mm")
    msg = str(exc.value)
    assert exc.value.key == "--gaps-mm" and msg.startswith(f"--gaps-mm = {shown} is invalid"), msg
    assert "numbers in mm > 0" in msg and "FIRST:LAST:STEP" in msg and "comma lists" in msg


def test_bad_ranges_keep_their_own_message():
    with pytest.raises(CaseError, match=r"--voltages-kV = '1.0:0.0:1.0' is invalid: allowed FIRST:LAST:STEP"):
        parse_values("--voltages-kV", ["1:0:1"], "kV")


def test_a_swallowed_file_says_where_it_belongs():
    with pytest.raises(CaseError, match="put the files before --voltages-kV"):
        parse_values("--voltages-kV", ["1", "cases/x.toml"], "kV")


def test_the_library_parser_is_the_same_grammar():
    for spec in ("1:11:1", "6,8,10", "1:5:2,8 10", ["1", "2"]):
        assert parse_voltages(spec) == tuple(v * KV for v in parse_values("--voltages-kV", spec, "kV"))


@pytest.mark.parametrize("argv, dest", [
    (["breakdown", CASE, "--out", "o", "--voltages-kV"], "voltages_kV"),
    (["breakdown", CASE, "--out", "o", "--gaps-mm"], "gaps_mm"),
    (["switch-on", CASE, "--out", "o", "--voltages-kV"], "voltages_kV"),
    (["ring", "pump-response", CASE, "--voltages-kV"], "voltages_kV"),
])
@pytest.mark.parametrize("words", [["1", "2"], ["1,2"], ["1:2:1"]])
def test_every_list_option_takes_every_form(argv, dest, words):
    ns = build_parser().parse_args(argv + words)
    option = argv[-1]
    assert parse_values(option, getattr(ns, dest)) == (1.0, 2.0)


def test_breakdown_default_voltages():
    ns = build_parser().parse_args(["breakdown", CASE, "--out", "o"])
    assert parse_values("--voltages-kV", ns.voltages_kV) == tuple(float(v) for v in range(1, 12))


@pytest.mark.parametrize("argv", [
    ["switch-on", CASE, "--out", "{out}", "--voltages-kV", "x"],
    ["ring", "pump-response", CASE, "--out", "{out}", "--voltages-kV", "1,-2"],
    ["breakdown", CASE, "--out", "{out}", "--voltages-kV", "1:x:1"],
    ["breakdown", CASE, "--out", "{out}", "--gaps-mm", "0.3", "0"],
])
def test_cli_exits_2_naming_the_option(tmp_path, capsys, argv):
    argv = [a.replace("{out}", str(tmp_path / "out")) for a in argv]
    option = next(a for a in argv if a.startswith("--") and a not in ("--out",))
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert option in err and "FIRST:LAST:STEP" in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
