"""Each ``ehdflow ring`` sub-command writes into its own default folder.

A run into a folder removes the files the previous run wrote there
(``ehdflow.io.outputs``): with one shared default, ``ring fill-sweep`` then
``ring simulate`` left only the simulation. Both are run here with their
default ``--out`` in a fresh working directory (the cheapest settings: three
fills, half a second of motion); the first one's files must still be there,
byte for byte.
"""

import argparse
import hashlib

from ehdflow.cli.main import main
from ehdflow.cli.ring import DEFAULT_OUT, add_ring_parser

FILL = ["ring", "fill-sweep", "--volumes-mL", "0.4", "1.4", "3"]
SIMULATE = ["ring", "simulate", "--duration-s", "0.5"]


def digests(folder):
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and not p.name.startswith(".")}


def ring_subparsers():
    parser = argparse.ArgumentParser()
    add_ring_parser(parser.add_subparsers(dest="command"))
    ring = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices["ring"]
    return next(a for a in ring._actions if isinstance(a, argparse._SubParsersAction)).choices


def test_every_ring_subcommand_has_its_own_default_out():
    subs = ring_subparsers()
    outs = {cmd: p.parse_args([] if cmd != "pump-response" else ["case.toml", "--voltages-kV", "1"]).out
            for cmd, p in subs.items()}
    assert set(subs) >= {"simulate", "duty-sweep", "regime-map", "fill-sweep", "identify", "pump-response"}
    distinct = {id(p): outs[cmd] for cmd, p in subs.items()}   # an alias (optimize) is the same parser
    assert len(set(distinct.values())) == len(distinct), outs
    for cmd, out in DEFAULT_OUT.items():
        assert outs[cmd] == out == f"out/ring/{cmd}"
    # no default is inside another's (a run's clean-up of its folder would reach the other's files)
    for a in outs.values():
        for b in outs.values():
            assert a == b or not b.startswith(a.rstrip("/") + "/"), (a, b)


def test_two_studies_with_default_outputs_keep_each_others_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(FILL + ["--quiet"]) == 0
    fill = tmp_path / DEFAULT_OUT["fill-sweep"]
    before = digests(fill)
    assert {"fill_sweep.csv", "fill_sweep.json", "fill_sweep.png"} <= set(before)
    assert main(SIMULATE + ["--quiet"]) == 0
    sim = tmp_path / DEFAULT_OUT["simulate"]
    assert {"time_response.csv", "time_response.json"} <= set(digests(sim))
    assert digests(fill) == before
    assert not (set(digests(sim)) & set(before))


def test_an_explicit_out_is_used_as_before(tmp_path, monkeypatch):
    """--out DIR writes into DIR itself (no sub-folder), and a second study into the same DIR still replaces the
    first one's files there: the shared folder, not the defaults, is what removes them."""
    monkeypatch.chdir(tmp_path)
    assert main(FILL + ["--quiet", "--out", "mine"]) == 0
    assert (tmp_path / "mine" / "fill_sweep.csv").is_file()
    assert not (tmp_path / "out").exists()
    assert main(SIMULATE + ["--quiet", "--out", "mine"]) == 0
    assert (tmp_path / "mine" / "time_response.csv").is_file()
    assert not (tmp_path / "mine" / "fill_sweep.csv").exists(), "clean-up rule changed: see docs/ring_model.md §7"
