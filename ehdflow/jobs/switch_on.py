"""Branch selection: does a pump switched on at full voltage reach the state the pump curve reports?

For each voltage (ascending) and branch (``free``, ``blocked``) the job

1. continues the pump curve's states in voltage from rest and in Q, as the
   pump curve does (``CoupledPair.steady`` for every state of the
   characteristic, in its order, through the curve's own voltages below the
   one asked for; stability and averaging off);
2. integrates the pair cell from rest with the voltage applied at t = 0
   (``ehdflow.coupled.switch_on``), then runs Newton from the end state;
3. compares the two: ``settled`` (the run ended near a steady state),
   ``same_state`` (that steady state is the continued one, to 1e-6 of the
   unknown scales), the observed quantity of both (Δp per pair [Pa] blocked,
   Q per pair [mL/min] free, at the 2D section times the depth), and the
   leading eigenvalue of the state it settled on (a growing mode means the
   pump oscillates about it: the curve time-averages that state).

Writes ``switch_on.csv`` (one row per voltage and branch), ``switch_on_history.csv``
(time_s and the observed value of every run), ``switch_on.json`` (the rows, the full
configuration, version and input hash) and ``switch_on.png`` (each run's history
against its continued value). All four are rewritten after every voltage; a voltage whose
continuation or run does not converge gets a row with its ``error`` and the study goes on.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

COLUMNS = ["voltage_kV", "branch", "quantity", "continued", "switched_on_end", "switched_on_steady", "settled",
           "same_state", "state_difference", "end_distance", "growth_rate_1_s", "frequency_Hz", "t_end_s", "steps",
           "continuation_time_s", "wall_time_s", "error"]
BRANCHES = ("free", "blocked")


def _units(branch):
    return ("flow_rate_per_pair_mL_min", "mL/min") if branch == "free" else ("pressure_per_pair_Pa", "Pa")


def switch_on_study(case_path, voltages_kV, out, branches=BRANCHES, overrides=(), log=None,
                    allow_breakdown: bool = False) -> dict:
    """Switch-on runs at ``voltages_kV`` of ``case_path`` (with ``overrides``) for ``branches``; writes the
    files of the module docstring into ``out`` and returns the JSON's content. A voltage the breakdown law
    says the gap cannot hold is refused (``CaseError``) unless ``allow_breakdown``."""
    from ehdflow.config.case import load_case
    from ehdflow.config.units import KV, ML_PER_MIN, MM
    from ehdflow.coupled.pair import CoupledPair
    from ehdflow.coupled.switch_on import switch_on
    from ehdflow.domain.problem import build_problem
    from ehdflow.electric.registry import get_model
    from ehdflow.errors import CaseError, ConvergenceError

    for v in voltages_kV:
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise CaseError("--voltages-kV", v, "voltages > 0 kV")
    for b in branches:
        if b not in BRANCHES:
            raise CaseError("--branches", b, f"one of {', '.join(BRANCHES)}")
    case = load_case(case_path, list(overrides))
    from ehdflow.breakdown import check_breakdown

    for v in voltages_kV:
        verdict, _, message = check_breakdown(case, float(v) * KV)
        if verdict == "fails" and not allow_breakdown:
            raise CaseError("--voltages-kV", v, "below the breakdown voltage of the smallest electrode separation "
                            "(margin >= 1)", f"{message}; pass --allow-breakdown to solve anyway")
    problem = build_problem(case)
    model = get_model(case.electric.model)
    depth = case.geometry.depth_mm * MM
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pair = CoupledPair(problem, case, model, stability=False, average=False)
    sweep = [float(u) for u in case.pump.voltages()]           # the curve's voltages [V], walked through below
    config = {"case": str(case_path), "overrides": list(overrides), "voltages_kV": list(voltages_kV),
              "branches": list(branches), "case_config": case.to_dict()}
    rows, hist_rows = [], []
    done = 0.0                                                  # the highest voltage continued to [V]
    for v in sorted(float(v) for v in voltages_kV):
        V = v * KV
        t0 = time.perf_counter()
        try:
            continued = _continue_curve(pair, [u for u in sweep if done < u < V] + [V])
            done = V
        except ConvergenceError as exc:              # this voltage is lost, the ones before it are kept
            rows += [_failed_row(v, b, f"continuation: {exc}") for b in branches]
            _write(out, rows, hist_rows, config, case)
            continue
        t_cont = time.perf_counter() - t0
        for b in branches:
            t0 = time.perf_counter()
            x = continued[b]
            obs = pair.observe(b)
            scale = depth / ML_PER_MIN if b == "free" else 1.0     # Q' [m²/s] × depth → mL/min per pair
            try:
                sw = switch_on(pair, b, V, log=log)
            except ConvergenceError as exc:
                rows.append(_failed_row(v, b, f"switch-on run: {exc}"))
                continue
            growth, freq = _stability(pair, b, V, sw.steady) if sw.steady is not None else (None, None)
            name, _ = _units(b)
            rows.append({"voltage_kV": v, "branch": b, "quantity": name, "continued": obs(x) * scale,
                         "switched_on_end": sw.history.values[-1] * scale,
                         "switched_on_steady": obs(sw.steady) * scale if sw.steady is not None else None,
                         "settled": sw.steady is not None, "same_state": sw.matches(x),
                         "state_difference": sw.difference(x), "end_distance": sw.distance,
                         "growth_rate_1_s": growth, "frequency_Hz": freq, "t_end_s": sw.t_end,
                         "steps": len(sw.history.times), "continuation_time_s": t_cont,
                         "wall_time_s": time.perf_counter() - t0, "error": None})
            hist_rows += [{"voltage_kV": v, "branch": b, "time_s": t, "value": val * scale}
                          for t, val in zip(sw.history.times, sw.history.values)]
            if log:
                r = rows[-1]
                log(f"  {v:g} kV {b}: continued {r['continued']:.5g}, switched on {r['switched_on_end']:.5g} "
                    f"({'same state' if r['same_state'] else 'settled elsewhere' if r['settled'] else 'not settled'})")
        _write(out, rows, hist_rows, config, case)             # after every voltage: nothing finished is lost
    return _write(out, rows, hist_rows, config, case)


def _continue_curve(pair, path):
    """The curve's states continued through the voltages ``path`` [V] (ascending, the last the one wanted),
    as ``CoupledPair.point`` solves them (``pair`` has stability and averaging off, so the reference flow Q₀
    of the prescribed-flow states is the steady free flow; the curve, which averages an unstable free state
    in time, uses that mean instead). Returns {branch: x} at the last voltage."""
    for V in path:
        states = pair.point(V)
    return {b: st.x for b, st in states.items()}


def _failed_row(v, branch, message):
    name, _ = _units(branch)
    return {"voltage_kV": v, "branch": branch, "quantity": name, "settled": False, "same_state": False,
            "error": message}


def _write(out, rows, hist_rows, config, case):
    """All four files, each atomically; returns the JSON's content."""
    from ehdflow.io.atomic import write_json_atomic, write_text_atomic
    from ehdflow.io.metadata import with_metadata
    from ehdflow.io.tables import rows_csv_text

    write_text_atomic(out / "switch_on.csv", rows_csv_text(rows, COLUMNS))
    write_text_atomic(out / "switch_on_history.csv",
                      rows_csv_text(hist_rows, ["voltage_kV", "branch", "time_s", "value"]))
    if hist_rows:
        _plot([r for r in rows if r.get("error") is None], hist_rows, out / "switch_on.png")
    data = {"rows": rows, "units": {"flow_rate_per_pair_mL_min": "mL/min", "pressure_per_pair_Pa": "Pa",
                                    "state_difference": "max |x − x_cont| / unknown scale"}}
    full = with_metadata(data, config, case.input_hash(), tool="ehdflow switch-on")
    write_json_atomic(out / "switch_on.json", full)
    return full


def _stability(pair, branch, voltage, x):
    """(growth rate [1/s], frequency [Hz]) of the leading mode of the steady state ``x`` (the curve's search)."""
    st = pair.stability(branch, voltage, x)
    return st.growth_rate, st.frequency_Hz


def _plot(rows, hist_rows, path):
    from ehdflow.io.figures import new_figure, outside_legend, save_figure

    branches = [b for b in BRANCHES if any(r["branch"] == b for r in rows)]
    fig, axes = new_figure(1, len(branches), figsize=(5.5 * len(branches), 4.0), squeeze=False)
    for ax, b in zip(axes[0], branches):
        for i, r in enumerate(x for x in rows if x["branch"] == b):
            h = [x for x in hist_rows if x["branch"] == b and x["voltage_kV"] == r["voltage_kV"]]
            line, = ax.plot([x["time_s"] for x in h], [x["value"] for x in h], label=f"{r['voltage_kV']:g} kV")
            ax.axhline(r["continued"], ls="--", lw=0.8, color=line.get_color())
        name, unit = _units(b)
        ax.set_xlabel("time after switch-on [s]")
        ax.set_ylabel(f"{'Q per pair' if b == 'free' else 'Δp per pair'} [{unit}]")
        ax.set_title(f"{b}: switched on from rest (dashed: continued state)")
        outside_legend(ax)
    return save_figure(fig, path)
