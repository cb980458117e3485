"""Faults a user met (output paths, locks, BOMs, messages, bounds, caches), each checked on the values and
messages a user sees (fast: no coupled solves)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ehdflow.errors import CaseError

ROOT = Path(__file__).resolve().parents[1]
BOM = b"\xef\xbb\xbf"


# ---- a UTF-8 byte-order mark at the start of a case file or a CSV is accepted ----

def test_case_file_with_a_bom_loads_like_without(tmp_path):
    from ehdflow.config.case import load_case

    text = (ROOT / "cases" / "paper_pump_ohmic.toml").read_bytes()
    (tmp_path / "cases").mkdir()
    (tmp_path / "geometries").mkdir()
    for geo in (ROOT / "geometries").glob("*.toml"):   # the case names its geometry file relative to itself
        (tmp_path / "geometries" / geo.name).write_bytes(BOM + geo.read_bytes())
    bom = tmp_path / "cases" / "bom.toml"
    bom.write_bytes(BOM + text)
    case = load_case(bom)
    assert case.input_hash() == load_case(ROOT / "cases" / "paper_pump_ohmic.toml").input_hash()
    assert case.case.name == load_case(ROOT / "cases" / "paper_pump_ohmic.toml").case.name


def test_measured_csv_and_pump_table_with_a_bom_keep_their_first_column(tmp_path):
    from ehdflow.breakdown.data import read_breakdown_csv
    from ehdflow.pump.table import load_pump_table, read_measured_curve

    csv = tmp_path / "measured.csv"
    csv.write_bytes(BOM + (ROOT / "data" / "paper_eq8_eq9.csv").read_bytes())
    V, P, Q = read_measured_curve(csv)
    assert V[0] == 1.0 and P[0] == pytest.approx(0.121) and Q[1] == pytest.approx(0.0638)
    curve = load_pump_table(csv)
    assert curve.voltage_V[1] == pytest.approx(1000.0) and curve.pressure_Pa[1] == pytest.approx(0.121)
    bd = tmp_path / "bd.csv"
    bd.write_bytes(BOM + (ROOT / "data" / "breakdown_paper_fig6.csv").read_bytes())
    obs = read_breakdown_csv(bd)
    assert len(obs) == len(read_breakdown_csv(ROOT / "data" / "breakdown_paper_fig6.csv")) > 0


# ---- --out "" (the working directory), --out / and the home directory are refused before any work ----

@pytest.mark.parametrize("out, why", [("", "empty path"), ("  ", "empty path"), ("/", "root of the file system"),
                                      ("~home~", "home directory")])
def test_out_empty_root_or_home_is_refused_before_any_work(tmp_path, monkeypatch, capsys, out, why):
    from ehdflow.cli.main import main

    monkeypatch.chdir(tmp_path)
    if out == "~home~":
        monkeypatch.setenv("HOME", str(tmp_path / "home"))
        (tmp_path / "home").mkdir()
        out = str(tmp_path / "home" / ".." / "home")
    case = ROOT / "cases" / "paper_pump_ohmic.toml"
    assert main(["run", str(case), "--out", out, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ehdflow: error: --out = {out!r} is invalid") and why in err[0]
    assert sorted(p.name for p in tmp_path.rglob("*")) == (["home"] if "home" in out else [])


# ---- a locked --out is reported before any heavy import ----

def test_locked_out_is_reported_before_numpy_or_scipy_is_imported(tmp_path):
    import json
    import os
    import subprocess
    import sys

    from ehdflow.io.outputs import output_lock

    out = tmp_path / "busy"
    code = ("import json, sys\nfrom ehdflow.cli.main import main\n"
            "rc = main(['run', sys.argv[1], '--out', sys.argv[2], '--quiet'])\n"
            "print(json.dumps([rc, sorted(m for m in ('numpy', 'scipy', 'numba', 'matplotlib', 'rom') "
            "if m in sys.modules)]))\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    with output_lock(out, "ehdflow pump-curve"):
        proc = subprocess.run([sys.executable, "-c", code, str(ROOT / "cases" / "paper_pump_ohmic.toml"), str(out)],
                              capture_output=True, text=True, env=env, timeout=60)
    assert json.loads(proc.stdout) == [2, []]
    assert "is in use by another ehdflow run" in proc.stderr and f"pid {os.getpid()}" in proc.stderr


# ---- an electrode too thick for any peak-field distance names the thickness and a non-empty range ----

@pytest.mark.parametrize("overrides, t_max", [
    (["geometry.thickness_mm=0.99", "grid.h_min_mm=0.05"], "<= 0.95 mm"),
    (["geometry.arrangement='sandwich'", "geometry.channel_height_mm=0.65", "geometry.thickness_mm=0.3",
      "grid.h_min_mm=0.06"], "<= 0.295 mm")])
def test_too_thick_electrodes_name_the_thickness_and_a_non_empty_range(overrides, t_max):
    from ehdflow.config.case import load_case
    from ehdflow.domain.problem import build_problem

    case = load_case(ROOT / "cases" / "paper_pump_ohmic.toml", overrides + ["grid.h_max_mm=0.1"])
    with pytest.raises(CaseError) as exc:
        build_problem(case)
    msg = str(exc.value)
    assert exc.value.key == "geometry.thickness_mm" and f"allowed {t_max}" in msg
    assert "is thinner than grid.h_min_mm" in msg and "[0.05, 0.01]" not in msg


# ---- numbers in messages are plain (3.0, not np.float64(3.0)); warnings are one line without source ----

def test_messages_write_numpy_numbers_as_plain_numbers():
    import numpy as np

    from ehdflow.io.atomic import NonFiniteError
    from ehdflow.numerics.grid import graded_faces

    assert str(CaseError("drive.voltage_kV", np.float64(3.0), "at most 2 kV")) == \
        "drive.voltage_kV = 3.0 is invalid: allowed at most 2 kV"
    assert str(CaseError("--volumes-mL", [np.float64(1.5), np.int64(2)], "finite volumes")) == \
        "--volumes-mL = [1.5, 2] is invalid: allowed finite volumes"
    assert "= nan is not a finite number" in str(NonFiniteError("points[0].Q", np.float64("nan")))
    with pytest.raises(ValueError) as exc:
        graded_faces([0.0, 1.0], [], np.float64(0.5), np.float64(0.25))
    assert str(exc.value) == "graded faces: h_min = 0.5 is invalid: allowed 0 < h_min <= h_max = 0.25"
    assert "np." not in str(exc.value)


def test_cli_shows_a_warning_as_one_line_without_its_source(monkeypatch, capsys):
    import importlib
    import warnings

    cli_main = importlib.import_module("ehdflow.cli.main")   # (ehdflow.cli.main is also the function's name)

    def command(args):
        warnings.warn("30 Hz exceeds the drive circuit's demonstrated 20 Hz (a test warning)", RuntimeWarning,
                      stacklevel=2)
        return 0

    monkeypatch.setattr(cli_main, "_cmd_models", command)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        assert cli_main.main(["models"]) == 0
    assert capsys.readouterr().err == "WARNING: 30 Hz exceeds the drive circuit's demonstrated 20 Hz (a test warning)\n"


# ---- two case files with the same inputs under different names: computed once, both get their outputs ----

def _fake_curve_worker(payload, cache_dir):
    """A pump-curve worker without the solve: writes the files a curve has (so the test stays fast)."""
    from ehdflow.io.atomic import write_json_atomic, write_text_atomic

    out = Path(payload["out"])
    points = [{"voltage_kV": v, "pressure_Pa": 2.0 * v, "flow_rate_mL_min": 0.1 * v} for v in (1.0, 2.0)]
    write_text_atomic(out / "pump_curve.csv", "voltage_kV,pressure_Pa,flow_rate_mL_min\n1,2,0.1\n2,4,0.2\n")
    write_json_atomic(out / "pump_curve.json", {"points": points, "config": {"geometry": {"gap_mm": 1.2}}})
    fit = {"a": 1.0, "b": 0.0}
    return {"out": payload["out"], "fits": {"pressure_Pa": fit, "flow_rate_mL_min": fit}, "breakdown_marked": [],
            "points": 2, "validity_warnings": []}


def _twin_cases(tmp_path):
    """Two case files with identical inputs (the shipped ohmic case) under the names first and second."""
    text = (ROOT / "cases" / "paper_pump_ohmic.toml").read_text().replace('file = "../geometries/',
                                                                          f'file = "{ROOT}/geometries/')
    a, b = tmp_path / "first.toml", tmp_path / "second.toml"
    a.write_text(text)
    b.write_text(text)
    return a, b


def test_identical_cases_under_two_names_both_get_their_outputs(tmp_path, monkeypatch, capsys):
    import json

    from ehdflow.cli.main import main
    from ehdflow.jobs import pump_curve as job

    a, b = _twin_cases(tmp_path)
    calls = []
    monkeypatch.setattr(job, "curve_worker", lambda p, c: calls.append(p["label"]) or _fake_curve_worker(p, c))
    out = tmp_path / "pc"
    for run in range(2):   # computed, then cached: both folders every time
        assert main(["pump-curve", str(a), str(b), "--out", str(out), "--workers", "0", "--quiet"]) == 0
        record = json.loads((out / "pump_curves.json").read_text())["curves"]
        assert {k: (v["status"], Path(v["out"]).name) for k, v in record.items()} == \
            {"first": ("ok", "first"), "second": ("ok", "second")}
        assert record["second"]["same_inputs_as"] == "first" and "same_inputs_as" not in record["first"]
        for name in ("first", "second"):
            assert json.loads((out / name / "pump_curve.json").read_text())["points"][1]["pressure_Pa"] == 4.0
            assert (out / name / "pump_curve.csv").read_text().startswith("voltage_kV,")
        manifest = json.loads((out / ".ehdflow-manifest.json").read_text())["files"]
        assert {"first/pump_curve.json", "second/pump_curve.json", "pump_curves_combined.png"} <= set(manifest)
    assert calls == ["first"]
    assert "computed once" in capsys.readouterr().err


# ---- a convergence error inside a pump curve names the curve, the voltage and the state ----

def test_convergence_error_in_a_pump_curve_names_voltage_and_state(monkeypatch):
    import types

    from ehdflow.config.case import load_case
    from ehdflow.coupled.pair import CoupledPair
    from ehdflow.errors import ConvergenceError
    from ehdflow.pump import curve

    case = load_case(ROOT / "cases" / "paper_pump_injection.toml",
                     ["case.name='injection pump'", "pump.voltage_min_kV=2", "pump.voltage_max_kV=3",
                      "pump.voltage_step_kV=1", "grid.h_min_mm=0.05", "grid.h_max_mm=0.2"])

    def point(problem, case, voltage, model, state=None, log=None, execution=None):
        pair = CoupledPair(problem, case, model)

        def solve_state(branch, V):
            if branch == "blocked":
                raise ConvergenceError("coupled Newton (blocked state)", [1.0, 0.5], 1e-8)
            return types.SimpleNamespace(flow_rate=1e-6)

        pair.solve_state = solve_state
        return pair.point(voltage)

    monkeypatch.setattr(curve, "pair_pump_point", point)
    with pytest.raises(ConvergenceError) as exc:
        curve.compute_levels(case, [0])
    assert str(exc.value).startswith("pump curve 'injection pump' at 2 kV (case grid): blocked state "
                                     "(Q = 0): coupled Newton (blocked state) did not converge: residual 5.000e-01 "
                                     "after 2 iterations")
    assert exc.value.context[1] == "blocked state (Q = 0)" and exc.value.history == [1.0, 0.5]


def test_state_names_of_the_characteristic():
    from ehdflow.coupled.pair import branches, state_text

    assert [state_text(b) for b in branches(4)] == [
        "free state (G = 0)", "prescribed-flow state (Q = 0.6667 Q0)", "matched state (Q = Q0/2)",
        "prescribed-flow state (Q = 0.3333 Q0)", "blocked state (Q = 0)"]


def test_one_way_convergence_error_names_the_electric_solve():
    import types

    from ehdflow.coupled.one_way import one_way_coupling
    from ehdflow.errors import ConvergenceError

    def solve(problem, case, voltage, state=None):
        raise ConvergenceError("unipolar_injection Newton", [2.0], 1e-8)

    with pytest.raises(ConvergenceError) as exc:
        one_way_coupling(None, None, 2e3, types.SimpleNamespace(solve=solve))
    assert str(exc.value).startswith("electric solve (before the flow states): unipolar_injection Newton did not "
                                     "converge: residual 2.000e+00 after 1 iterations")


# ---- solver states are stored as npz whose digest covers their key and voltage ----

def test_stored_state_round_trips_exactly_without_pickle(tmp_path):
    import zipfile

    import numpy as np

    from ehdflow.sweep.cache import PointCache

    x = np.linspace(0.0, 1.0, 5) / 3.0
    state = {"memory": {"free": [(1000.0, x), (1500.0, 2 * x)], "blocked": []}, "solver": "auto",
             "check_stability": True, "max_iter": 40, "_q0": 1.234e-7, "_dv": {"free": 250.0}, "none": None,
             "scalar": np.float64(0.1), "ints": np.arange(3)}
    pc = PointCache(tmp_path)
    path = pc.put_state("k1", state, 1500.0)
    assert path.name == "k1.state.npz" and zipfile.is_zipfile(path)
    with np.load(path, allow_pickle=False) as z:   # no pickled object inside
        assert sorted(z.files) == ["a0", "a1", "a2", "a3", "meta"]
    found, back = pc.get_state("k1", 1500.0)
    assert found and back["memory"]["free"][1][0] == 1500.0 and isinstance(back["memory"]["free"][0], tuple)
    assert back["memory"]["free"][1][1].tobytes() == (2 * x).tobytes() and back["memory"]["blocked"] == []
    assert (back["solver"], back["check_stability"], back["max_iter"], back["_q0"], back["none"]) == \
        ("auto", True, 40, 1.234e-7, None)
    assert back["scalar"] == 0.1 and back["ints"].dtype == np.arange(3).dtype
    assert pc.put_state("k2", {"f": lambda: 0}, 1.0) is None and not pc.state_path("k2").exists()


def test_stored_state_of_another_key_or_voltage_or_edited_is_refused(tmp_path):
    import io

    import numpy as np

    from ehdflow.sweep.cache import PointCache

    pc = PointCache(tmp_path)
    pc.put_state("k1", {"x": np.ones(4)}, 1000.0)
    pc.put_state("k2", {"x": np.zeros(4)}, 2000.0)
    swapped = pc.state_path("k1").read_bytes()
    pc.state_path("k2").write_bytes(swapped)                  # k1's state under k2's name
    with pytest.warns(RuntimeWarning, match="refused"):
        assert pc.get_state("k2", 2000.0) == (False, None) and pc.get_state("k2", 1000.0) == (False, None)
        assert pc.get_state("k1", 2000.0) == (False, None)     # the right key, another voltage
    assert pc.get_state("k1", 1000.0)[0]
    with np.load(io.BytesIO(swapped), allow_pickle=False) as z:   # an edited array under the original digest
        arrays = {n: z[n] for n in z.files}
    arrays["a0"] = arrays["a0"] * 2.0
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    pc.state_path("k1").write_bytes(buf.getvalue())
    with pytest.warns(RuntimeWarning, match="digest does not match"):
        assert pc.get_state("k1", 1000.0) == (False, None)


def test_a_refused_state_file_is_named_in_a_warning_with_its_reason(tmp_path):
    import numpy as np

    from ehdflow.sweep.cache import PointCache

    pc = PointCache(tmp_path)
    pc.put_state("k1", {"x": np.ones(4)}, 1000.0)
    pc.put_state("k2", {"x": np.zeros(4)}, 2000.0)
    pc.state_path("k2").write_bytes(pc.state_path("k1").read_bytes())      # k1's state under k2's name
    why = r"k2\.state\.npz refused \(stored for another point: its key differs\): the point at 2 kV is recomputed"
    with pytest.warns(RuntimeWarning, match=why):
        assert pc.get_state("k2", 2000.0) == (False, None)
    with pytest.warns(RuntimeWarning, match="refused \\(stored for another voltage"):
        assert pc.get_state("k1", 2000.0) == (False, None)
    pc.state_path("k1").write_bytes(b"not an npz")
    with pytest.warns(RuntimeWarning, match="refused \\(unreadable"):
        assert pc.get_state("k1", 1000.0) == (False, None)
    assert pc.get_state("missing", 1000.0) == (False, None)                 # no file: nothing to warn about


def test_a_resumed_curve_recomputes_the_points_whose_states_were_swapped(tmp_path, monkeypatch):
    """Two voltages' stored states exchanged on disk: the resumed curve refuses both (with a warning each) and
    recomputes those points instead of continuing from another point's state; its rows equal the first run's."""
    import ehdflow.pump.curve as curve
    from ehdflow.config.case import load_case
    from ehdflow.pump.curve import point_inputs_hash
    from ehdflow.sweep.cache import PointCache
    from ehdflow.sweep.task import task_key

    case = load_case(ROOT / "cases" / "paper_pump_curve.toml",
                     ["pump.voltage_max_kV=2", "flow.coupling='one_way'", "flow.inertia=false",
                      "grid.h_min_mm=0.05", "grid.h_max_mm=0.2"])
    first = curve.compute_levels(case, [0], tmp_path)[0]
    pc, base = PointCache(tmp_path), point_inputs_hash(case)
    k1, k2 = (task_key(base, "pump-point", 0, v) for v in (1000.0, 2000.0))
    a, b = pc.state_path(k1).read_bytes(), pc.state_path(k2).read_bytes()
    pc.state_path(k1).write_bytes(b)
    pc.state_path(k2).write_bytes(a)
    calls = []
    real = curve.pair_pump_point
    monkeypatch.setattr(curve, "pair_pump_point", lambda *args, **kw: calls.append(args[2]) or real(*args, **kw))
    with pytest.warns(RuntimeWarning, match="refused") as seen:
        again = curve.compute_levels(case, [0], tmp_path)[0]
    assert calls == [1000.0, 2000.0] and len([w for w in seen if "refused" in str(w.message)]) == 2
    strip = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in first]
    assert [{k: v for k, v in r.items() if k != "wall_time_s"} for r in again] == strip
    assert pc.get_state(k1, 1000.0)[0] and pc.get_state(k2, 2000.0)[0]      # stored again, each its own


def test_coupled_pair_state_survives_the_store(tmp_path):
    import numpy as np

    from ehdflow.config.case import load_case
    from ehdflow.coupled.pair import CoupledPair
    from ehdflow.pump.pair import restored_state, stored_state
    from ehdflow.sweep.cache import PointCache

    case = load_case(ROOT / "cases" / "paper_pump_injection.toml")
    pair = CoupledPair(None, case, None)
    pair.memory["free"] = [(2000.0, np.arange(6.0)), (3000.0, np.arange(6.0) * 1.5)]
    pair._q0, pair._dv = 3.5e-8, {"free": 500.0}
    pc = PointCache(tmp_path)
    pc.put_state("k", stored_state(pair), 3000.0)
    found, tree = pc.get_state("k", 3000.0)
    back = restored_state(tree)
    assert found and isinstance(back, CoupledPair) and back.problem is None and back._q0 == 3.5e-8
    V, x = back.memory["free"][1]
    assert V == 3000.0 and x.tobytes() == (np.arange(6.0) * 1.5).tobytes()
    assert back._dv == {"free": 500.0} and back.tol == pair.tol and back.memory.keys() == pair.memory.keys()
    assert restored_state(stored_state({"x": np.ones(2)}))["x"].tolist() == [1.0, 1.0]


# ---- a drive frequency or a transient step count without bound is refused before any work ----

def test_ring_simulate_refuses_more_drive_periods_than_it_can_integrate(tmp_path, capsys):
    from ehdflow.cli.main import main

    out = tmp_path / "ring"
    assert main(["ring", "simulate", "--frequency-Hz", "1e9", "--duration-s", "2", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["ehdflow: error: --frequency-Hz = 1000000000.0 is invalid: allowed at most 50000 Hz for a 2 s "
                   "simulation (at most 100,000 drive periods, each integrated piece by piece) (2e+09 periods "
                   "requested: shorten the duration or lower the frequency; the drive circuit demonstrated 20 Hz)"]
    assert not any(out.rglob("*.json"))


def test_drive_periods_bound_applies_to_square_waves_only():
    from rom.drive import MAX_DRIVE_PERIODS, check_drive_periods

    check_drive_periods(1e9, 10.0, 1.0)           # a constant drive has no period
    check_drive_periods(MAX_DRIVE_PERIODS / 10.0, 10.0, 0.5)
    with pytest.raises(CaseError) as exc:
        check_drive_periods(2 * MAX_DRIVE_PERIODS / 10.0, 10.0, 0.5)
    assert exc.value.key == "drive.frequency_Hz" and "at most 10000 Hz for a 10 s simulation" in str(exc.value)


def test_transient_steps_are_bounded_by_the_charge_time_scales():
    from ehdflow.config.case import load_case
    from ehdflow.electric.registry import get_model

    case_file = ROOT / "cases" / "paper_pump_injection.toml"
    with pytest.raises(CaseError) as exc:   # the case file's own range: at most 10000 steps
        load_case(case_file, ["charge.transient_time_s=0.1", "charge.transient_steps=1000000"])
    assert str(exc.value).startswith("charge.transient_steps = 1000000 is invalid: allowed int in [1, 10000]")
    case = load_case(case_file, ["charge.transient_time_s=1e-4", "charge.transient_steps=5000"])
    with pytest.raises(CaseError) as exc:   # 1.2 mm gap at 10 kV: transit 8.47e-3 s; 200 per transit in 1e-4 s
        get_model("unipolar_injection").solve(None, case, 10e3)   # refused before the system is built
    msg = str(exc.value)
    assert msg.startswith("charge.transient_steps = 5000 is invalid: allowed at most 100 for "
                          "charge.transient_time_s = 0.0001 s at 10 kV (200 steps per fastest charge time scale: "
                          "transit G^2/(K V) = 0.00847 s, relaxation eps/sigma = 0.0257 s")


# ---- the temporary files a killed write left are removed when the next run into the folder starts ----

def test_output_run_removes_stale_temporary_files_of_killed_writes(tmp_path):
    import json
    import os
    import subprocess
    import sys
    import time

    from ehdflow.io.atomic import atomic_path, is_temp_name
    from ehdflow.io.outputs import output_run

    out = tmp_path / "out"
    old = time.time() - 3600
    stale = [out / ".fields.abcd1234.ehdflow-tmp.vtu", out / ".summary.json.k3j9x_2a.tmp",
             out / "a_case" / ".fields.8fj2kq0z.vtu", out / ".cache" / ".rec.json.q1w2e3r4.ehdflow-tmp"]
    kept = [out / ".young.abcdefgh.ehdflow-tmp.png", out / ".notes.txt", out / "fields.vtu",
            out / "busy" / ".fields.zzzz9999.ehdflow-tmp.vtu"]
    for path in stale + kept:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("partial")
        if path.name != ".young.abcdefgh.ehdflow-tmp.png":
            os.utime(path, (old, old))
    code = ("import sys, time\nfrom ehdflow.io.outputs import output_lock\n"
            "with output_lock(sys.argv[1], 'other run'):\n    print('held', flush=True)\n    time.sleep(60)\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-c", code, str(out / "busy")], stdout=subprocess.PIPE, text=True,
                            env=env)
    try:
        assert proc.stdout.readline().strip() == "held"   # another run writes into out/busy: its files are its own
        with output_run(out, "test"):
            pass
    finally:
        proc.kill()
        proc.wait()
    assert [p for p in stale if p.exists()] == [] and all(p.exists() for p in kept)
    manifest = json.loads((out / ".ehdflow-manifest.json").read_text())
    assert sorted(manifest["temporary_files_removed"]) == sorted(p.relative_to(out).as_posix() for p in stale)
    with atomic_path(out / "fields.vtu") as tmp:   # the writer's own temporary names are recognised
        assert is_temp_name(tmp.name) and tmp.suffix == ".vtu"


def test_sweep_of_identical_cases_under_two_names_gives_both_their_folder(tmp_path, monkeypatch):
    import json

    from ehdflow.cli.main import main
    from ehdflow.io.atomic import write_json_atomic
    from ehdflow.jobs import sweep_cases as job

    a, b = _twin_cases(tmp_path)
    calls = []

    def worker(payload, cache_dir):
        calls.append(payload["out_dir"])
        write_json_atomic(Path(payload["out_dir"]) / "summary.json", {"voltage_kV": 10.0})
        return {"voltage_kV": 10.0}

    monkeypatch.setattr(job, "run_case_worker", worker)
    out = tmp_path / "sw"
    for run in range(2):
        assert main(["sweep", str(a), str(b), "--out", str(out), "--workers", "0", "--quiet"]) == 0
        report = json.loads((out / "sweep.json").read_text())
        cases = {Path(c["case"]).stem: c for c in report["cases"]}
        assert sorted(cases) == ["first", "second"] and report["ok"] == 2
        assert cases["second"]["same_inputs_as"] == "first" and "same_inputs_as" not in cases["first"]
        for c in cases.values():
            assert json.loads((Path(c["output_dir"]) / "summary.json").read_text()) == {"voltage_kV": 10.0}
        assert Path(cases["first"]["output_dir"]).name.startswith("first-")
        assert Path(cases["second"]["output_dir"]).name.startswith("second-")
    assert len(calls) == 1


def _warning_worker(payload, cache_dir):
    import warnings

    warnings.warn("a worker's warning (a test warning)", RuntimeWarning, stacklevel=2)
    return {}


def test_sweep_worker_shows_a_warning_as_one_line(tmp_path, capsys):
    import warnings

    from ehdflow.sweep.execute import execute

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        assert execute(_warning_worker, {}, str(tmp_path), "k", mark=True)["status"] == "ok"
    assert capsys.readouterr().err == "WARNING: a worker's warning (a test warning)\n"


# ---- a disk that fills while a file is written: the message names the file ----

def _fail_writes_under(monkeypatch, folder: str):
    """``os.fsync`` fails with ENOSPC and no file name (as a full disk fails) for files written under ``folder``."""
    import errno
    import os

    import ehdflow.io.atomic as atomic

    real_fsync, real_mkstemp = os.fsync, atomic.tempfile.mkstemp
    full: set = set()

    def mkstemp(*args, **kw):
        fd, name = real_mkstemp(*args, **kw)
        (full.add if folder in str(name) else full.discard)(fd)   # a descriptor number is reused once closed
        return fd, name

    def fsync(fd):
        if fd in full:
            full.discard(fd)
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_fsync(fd)

    monkeypatch.setattr(atomic.tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(atomic.os, "fsync", fsync)


def test_a_full_disk_while_writing_names_the_file(tmp_path, monkeypatch):
    import errno

    from ehdflow.io.atomic import write_bytes_atomic, write_json_atomic, write_text_atomic

    _fail_writes_under(monkeypatch, str(tmp_path / "full"))
    for write, target, data in ((write_text_atomic, "a.csv", "x"), (write_json_atomic, "b.json", {"x": 1})):
        with pytest.raises(OSError) as exc:
            write(tmp_path / "full" / target, data)
        assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(tmp_path / "full" / target)
        assert str(tmp_path / "full" / target) in str(exc.value)
    assert write_text_atomic(tmp_path / "ok" / "c.csv", "y").read_text() == "y"          # elsewhere: written
    assert not [p for p in (tmp_path / "full").iterdir()]                                 # no temporary left
    import os

    real_replace = os.replace

    def replace(src, dst):   # the rename fails too (and, like a write, names no file)
        if str(tmp_path / "full") in str(dst):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr("ehdflow.io.atomic.os.replace", replace)
    with pytest.raises(OSError, match="No space left on device: .*full/d.png"):
        write_bytes_atomic(tmp_path / "full" / "d.png", b"\x89PNG")


def test_pump_curve_on_a_disk_that_fills_names_the_file_it_could_not_write(tmp_path, monkeypatch, capsys):
    """The second of two curves cannot write its files: exit 1, and the one line on it names a file of its
    folder (it used to say only "OSError: [Errno 28] No space left on device")."""
    from ehdflow.cli.main import main
    from ehdflow.jobs import pump_curve as job

    a, b = _twin_cases(tmp_path)
    text = b.read_text().replace("voltage_kV = 10.0", "voltage_kV = 3.0", 1)
    b.write_text(text)                           # different inputs: two computations
    monkeypatch.setattr(job, "curve_worker", _fake_curve_worker)
    _fail_writes_under(monkeypatch, str(tmp_path / "pc" / "second"))
    assert main(["pump-curve", str(a), str(b), "--out", str(tmp_path / "pc"), "--workers", "0", "--quiet"]) == 1
    err = [ln for ln in capsys.readouterr().err.splitlines() if "second" in ln]
    assert err and "No space left on device" in err[0] and str(tmp_path / "pc" / "second" / "pump_curve.csv") in err[0]


# ---- SIGINT stops a command started with SIGINT ignored (a background job of a script) ----

def test_sigint_stops_a_pump_curve_started_with_sigint_ignored(tmp_path):
    """A background job of a non-interactive shell inherits SIGINT ignored; the pump curve then ran to its end
    (exit 0) whatever SIGINT it got. Now it stops: exit 130 within seconds, "interrupted" on stderr."""
    import os
    import signal
    import subprocess
    import sys
    import time

    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               OPENBLAS_NUM_THREADS="1")
    argv = [sys.executable, "-m", "ehdflow", "pump-curve", str(ROOT / "cases" / "gap_family" / "gap1.2.toml"),
            "--out", str(tmp_path / "pc"), "--workers", "0", "--set", "pump.voltage_min_kV=1",
            "--set", "pump.voltage_max_kV=3", "--set", "grid.h_min_mm=0.05", "--set", "grid.h_max_mm=0.4"]
    proc = subprocess.Popen(argv, cwd=tmp_path, env=env, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN), start_new_session=True)
    try:
        for line in proc.stderr:   # the first progress line: the solve is under way
            if "done" in line or "eigenvalues" in line:
                break
        os.killpg(proc.pid, signal.SIGINT)
        t0 = time.monotonic()
        rc = proc.wait(timeout=60)
        waited = time.monotonic() - t0
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert rc == 130 and waited < 20 and "ehdflow: interrupted" in err, (rc, waited, err[-500:])
