"""Write a pump curve: pump_curve.csv, pump_curve.json and pump_curve.png (all atomic)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ehdflow._version import __version__
from ehdflow.config.paper import PAPER_EQ8, PAPER_EQ9
from ehdflow.config.schema import section_dict
from ehdflow.io.atomic import write_json_atomic, write_text_atomic
from ehdflow.io.figures import new_figure, outside_legend, save_figure, series_label
from ehdflow.pump.fit import NO_FIT_NOTE, fit_summary
from ehdflow.pump.grid_band import (
    BEYOND,
    DP0_COLUMN,
    GRID_DIFFERS,
    NOT_ESTIMATED,
    OWN_STUDY,
    Q0_COLUMN,
    SOURCE_COLUMN,
    stored_grid_study,
    uncertainty_summary,
)
from ehdflow.pump.scaling import PumpScaling
from ehdflow.pump.table import INTERVAL_COLUMNS, paper_flow_rate_mL_min, paper_pressure_Pa, pump_curve_csv_text

#: efficiency above this is outside the model's validity (energy is not conserved by the one-way estimate)
EFFICIENCY_LIMIT = 1.0


def validity_warnings(rows) -> list[dict]:
    """Rows outside the model's validity, one warning per kind, naming the voltages and the key to change.

    Kinds: ``one_way_coupling`` (``coupling_adequate`` false: one-way coupling solved where Re_E >= 0.05; a row
    without that column: ``one_way_adequate`` false), ``multiple_operating_points`` (the characteristic cuts the
    load more than once: every intersection is in the row), ``efficiency_above_1`` (``efficiency`` > 1),
    the pump point's own ``validity_warnings`` (one kind per message), ``extrapolated`` (a row with
    ``extrapolated`` true, e.g. a pump table used beyond its range).
    """
    def at(sel):
        v = [r.get("voltage_kV") for r in sel if r.get("voltage_kV") is not None]
        return f" at {', '.join(f'{x:g}' for x in v)} kV" if v else ""

    out = []
    bad = [r for r in rows if _coupling_inadequate(r)]
    if bad:
        out.append({"kind": "one_way_coupling", "key": "flow.coupling",
                    "voltages_kV": [r.get("voltage_kV") for r in bad],
                    "message": f"one-way coupling beyond its range{at(bad)} (electric Reynolds number >= 0.05: "
                               "the flow outruns the ion drift, so the flow rate is an upper estimate); "
                               "set flow.coupling = 'two_way'"})
    bad = [r for r in rows if isinstance(r.get("efficiency"), (int, float)) and r["efficiency"] > EFFICIENCY_LIMIT]
    if bad:
        out.append({"kind": "efficiency_above_1", "key": "flow.coupling",
                    "voltages_kV": [r.get("voltage_kV") for r in bad],
                    "message": f"hydraulic efficiency above 1{at(bad)}: outside the model's validity; "
                               "set flow.coupling = 'two_way' (or limit the flow with a load)"})
    bad = [r for r in rows if isinstance(r.get("operating_efficiency"), (int, float))
           and r["operating_efficiency"] > EFFICIENCY_LIMIT]
    if bad:
        out.append({"kind": "operating_efficiency_above_1", "key": "flow.coupling",
                    "voltages_kV": [r.get("voltage_kV") for r in bad],
                    "message": f"efficiency at the operating point on the load above 1{at(bad)}: outside the "
                               "model's validity; set flow.coupling = 'two_way'"})
    own = {}  # the pump point's own warnings (a list per row; a record without it: the "; "-joined text), by message
    for r in rows:
        text = r.get("validity_warning_list") or r.get("validity_warnings")
        for msg in (text.split("; ") if isinstance(text, str) else text or []):
            if msg and "one-way" not in msg:  # one-way coupling is reported above, once
                own.setdefault(msg, []).append(r)
    for msg, sel in own.items():
        out.append({"kind": f"pump_point: {msg}", "key": None, "voltages_kV": [r.get("voltage_kV") for r in sel],
                    "message": f"{msg}{at(sel)}"})
    def crossings(r):
        return max((r.get(k) for k in ("operating_points_count", "operating_points_unfactored_count")
                    if isinstance(r.get(k), int)), default=0)

    bad = [r for r in rows if crossings(r) > 1]
    if bad:
        where = "; ".join(f"{r.get('voltage_kV'):g} kV: Q = {r.get('operating_flow_rates_mL_min')} mL/min"
                          + (f" (unfactored {r.get('operating_flow_rates_unfactored_mL_min')})"
                             if r.get("operating_points_unfactored_count") != r.get("operating_points_count")
                             else "") for r in bad)
        out.append({"kind": "multiple_operating_points", "key": "load",
                    "voltages_kV": [r.get("voltage_kV") for r in bad],
                    "message": f"the characteristic is not monotone and cuts the load more than once ({where}; "
                               "pump_curve.csv operating_flow_rates_mL_min, operating_points_stable): the row "
                               "reports the largest flow, and which one the pump runs at depends on how it "
                               "starts"})
    bad = [r for r in rows if r.get("extrapolated")]
    if bad:
        out.append({"kind": "extrapolated", "key": "pump.voltage_max_kV",
                    "voltages_kV": [r.get("voltage_kV") for r in bad],
                    "message": f"values extrapolated beyond their table{at(bad)}; extend the table or lower "
                               "pump.voltage_max_kV"})
    return out


def _coupling_inadequate(row) -> bool:
    """True for a row whose solved coupling does not hold (``coupling_adequate`` false; a row without that column,
    e.g. of an older record: ``one_way_adequate`` false)."""
    if "coupling_adequate" in row and row["coupling_adequate"] is not None:
        return row["coupling_adequate"] is False
    return row.get("one_way_adequate") is False


def is_paper_pump(case) -> bool:
    """True when the case's geometry is the paper's pump (every key of the shipped 1.2 mm geometry file but
    its name): only then are the paper's eqs. 8-9 drawn beside the curve."""
    from ehdflow.config.files import read_toml, shipped

    try:
        ref = read_toml(shipped("geometries/paper_pump_gap1.2.toml"))["geometry"]
    except Exception:  # noqa: BLE001 - a copy without the shipped files draws no paper curve
        return False
    for key, value in ref.items():
        if key == "name":
            continue
        mine = getattr(case.geometry, key, None)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not isinstance(mine, (int, float)) or abs(mine - value) > 1e-9 * max(1.0, abs(value)):
                return False
        elif mine != value:
            return False
    return True


def curve_summary(case, rows, wall_time: float, study=None) -> dict:
    """pump_curve.json: metadata, scaling, fits, the numerical uncertainty (``grid_band.uncertainty_summary``; the
    stored grid study ``study``, None: the one the case names), warnings and every row."""
    if study is None:
        study = stored_grid_study(case)
    V = np.array([r["voltage_kV"] for r in rows])
    P = np.array([r["pressure_Pa"] for r in rows])
    Q = np.array([r["flow_rate_mL_min"] for r in rows])
    fits = {"pressure_Pa": fit_summary(V, P), "flow_rate_mL_min": fit_summary(V, Q), "voltage_unit": "kV"}
    return {
        "ehdflow_version": __version__, "input_hash": case.input_hash(), "case_file": case.source,
        "config": case.to_dict(), "scaling": PumpScaling.from_case(case).describe(), "fits": fits,
        "paper_fits": {"pressure_Pa": {"a": PAPER_EQ8[0], "b": PAPER_EQ8[1], "source": "eq. 8"},
                       "flow_rate_mL_min": {"a": PAPER_EQ9[0], "b": PAPER_EQ9[1], "source": "eq. 9"}},
        "numerical_uncertainty": uncertainty_summary(rows, study, section_dict(case.grid), INTERVAL_COLUMNS),
        "breakdown_marked": [r["voltage_kV"] for r in rows if r.get("breakdown_verdict") not in (None, "safe")],
        "one_way_coupling_inadequate_at_kV": [r["voltage_kV"] for r in rows if _coupling_inadequate(r)],
        "validity_warnings": validity_warnings(rows),
        "coupling_note": "one_way_adequate is false where the electric Reynolds number Re_E = U0/(K V/G) >= 0.05 "
                         "(whatever coupling was solved): there the flow outruns the ion drift, and a one-way "
                         "solve, which does not convect the charge, makes Q0 (and the efficiency, which can then "
                         "exceed 1) upper estimates. coupling_adequate says whether the coupling that was solved "
                         "holds: always for two_way and picard, for one_way only where one_way_adequate; use "
                         "flow.coupling = 'two_way' or a load that limits the flow where it is false",
        "paper_pump": is_paper_pump(case),
        "points": rows, "wall_time_s": wall_time,
    }


#: legend text of the statistical interval in pump_curve.png
INTERVAL_LABEL = "95 % interval of the time average (statistical)"


def grid_band_label(rows) -> str:
    """Legend text of the grid band in pump_curve.png: its source (``grid_band_source`` of the rows)."""
    sources = {r.get(SOURCE_COLUMN) for r in rows}
    if OWN_STUDY in sources:
        return "grid band (GCI, this run's grid study)"
    if sources <= {NOT_ESTIMATED, GRID_DIFFERS, None}:
        return "grid band: " + (GRID_DIFFERS if GRID_DIFFERS in sources else NOT_ESTIMATED)
    held = any(BEYOND in (s or "") for s in sources)
    return "grid band (stored grid study" + ("; end value held beyond its range)" if held else ")")


def scaling_text(case=None, scaling=None) -> str:
    """The one scaling of pump_curve.png and pump_characteristic.png, as their titles state it: ``per pump: N
    pairs in series, Δp / C_p, Q / C_q (C_p = …, C_q = …)`` or ``…, unfactored`` (of ``case``, or of a
    ``PumpScaling``)."""
    s = PumpScaling.from_case(case) if scaling is None else scaling
    op = {"divide": "/", "multiply": "×"}.get(s.factor_mode)
    factors = "unfactored" if op is None else f"Δp {op} C_p, Q {op} C_q (C_p = {s.Cp:g}, C_q = {s.Cq:g})"
    return f"per pump: {s.pairs} pairs in {s.arrangement}, {factors}"


def _meta(title: str, drawn: dict) -> dict:
    """PNG text chunks of a figure: its ``Title`` and what it drew (``ehdflow``: JSON, non-finite values null)."""
    import json

    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, (float, np.floating)):
            return float(v) if np.isfinite(v) else None
        if isinstance(v, (np.integer,)):
            return int(v)
        if isinstance(v, np.bool_):
            return bool(v)
        return v

    return {"Title": title, "Software": f"ehdflow {__version__}", "ehdflow": json.dumps(clean(drawn))}


#: legend text of the fitted curve in pump_curve.png
FIT_LABEL = "least-squares fit a V² + b V"


def plot_curve(path, case, rows, title=None) -> None:
    """P(V) and Q(V) of one curve: the computed rows as markers, the least-squares fit aV² + bV through them
    (V in kV, as pump_curve.json's ``fits``), the grid band shaded (``dp0_grid_band_Pa``,
    ``Q0_grid_band_mL_min``, its source in the legend), the statistical interval of time-averaged rows as
    error bars (``dp0_ci95_Pa``, ``Q0_ci95_mL_min``), breakdown markers; the paper's eqs. 8-9 on the paper's
    pump only. One row (one operating point) is a single marker with its band as a bar, and the legend says no
    curve was fitted. The title states the scaling (``scaling_text``); the PNG's ``ehdflow`` text chunk says
    what was drawn (the values, intervals, bands and fit)."""
    from ehdflow.pump.fit import fit_quadratic

    def values(col):
        return np.array([np.nan if r.get(col) is None else float(r[col]) for r in rows])

    V = np.array([r["voltage_kV"] for r in rows])
    fig, axes = new_figure(2, 1, figsize=(7.5, 6), sharex=True)
    Vf = np.linspace(0, max(V.max(), 11), 200)
    paper_pump = is_paper_pump(case)
    name = f"ehdflow, gap {case.geometry.gap_mm:g} mm"
    band_label = grid_band_label(rows)
    drawn = {"scaling": scaling_text(case), "voltage_kV": V.tolist(), "band_source": band_label}
    for ax, col, band, ci, paper, label in (
            (axes[0], "pressure_Pa", DP0_COLUMN, INTERVAL_COLUMNS[0], PAPER_EQ8, "pressure P [Pa]"),
            (axes[1], "flow_rate_mL_min", Q0_COLUMN, INTERVAL_COLUMNS[1], PAPER_EQ9, "flow rate Q [mL/min]")):
        y = values(col)
        line, = ax.plot(V, y, "o", label=name)
        b = values(band)
        shown = np.isfinite(b)
        if shown.any() and V.size == 1:  # one operating point: its band as a bar (a fill needs two voltages)
            ax.errorbar(V, y, yerr=np.where(shown, b, 0.0), fmt="none", ecolor=line.get_color(), alpha=0.5,
                        elinewidth=6, label=band_label)
        elif shown.any():
            ax.fill_between(V, y - np.where(shown, b, 0.0), y + np.where(shown, b, 0.0), where=shown,
                            color=line.get_color(), alpha=0.25, lw=0, label=band_label)
        else:
            ax.plot([], [], " ", label=band_label)
        e = values(ci)
        timed = np.isfinite(e)
        if timed.any():
            ax.errorbar(V[timed], y[timed], yerr=e[timed], fmt="none", ecolor="k", elinewidth=1.2, capsize=4,
                        label=INTERVAL_LABEL)
        fit = None
        if V.size >= 2 and np.all(np.isfinite(y)):
            fit = fit_quadratic(V, y)
            vf = np.linspace(0.0, V.max(), 200)
            ax.plot(vf, fit(vf), "-", color=line.get_color(), lw=1.2,
                    label=f"{FIT_LABEL}: a = {fit.a:.4g}, b = {fit.b:.4g} (R² = {fit.r_squared:.4f})")
        if paper_pump:
            ax.plot(Vf, paper_pressure_Pa(Vf, *paper), "k--", label="paper eq. 8" if col == "pressure_Pa"
                    else "paper eq. 9")
        for verdict, style, text in (("marginal", "^", "below the breakdown margin"),
                                     ("fails", "x", "beyond breakdown")):
            bad = [i for i, r in enumerate(rows) if r.get("breakdown_verdict") == verdict]
            if bad:
                ax.plot(V[bad], y[bad], style, color="tab:orange" if verdict == "marginal" else "red", ms=10,
                        mew=2, fillstyle="none", label=text)
        if V.size == 1:  # one operating point is a marker, not a curve: say so on the figure
            ax.plot([], [], " ", label=NO_FIT_NOTE.format(n=1).replace(", and", ",\nand"))
        ax.set_ylabel(label)
        outside_legend(ax)
        drawn[col] = {"values": y.tolist(), "interval_95": [x if np.isfinite(x) else None for x in e],
                      "grid_band": [x if np.isfinite(x) else None for x in b],
                      "fit": None if fit is None else {"a": fit.a, "b": fit.b, "r_squared": fit.r_squared,
                                                       "form": "a*V^2 + b*V, V in kV"},
                      "paper": bool(paper_pump)}
    axes[1].set_xlabel("voltage V [kV]")
    what = f"one operating point at {V[0]:g} kV" if V.size == 1 else "pump curve"
    heading = title or f"{what}, {scaling_text(case)}"
    fig.suptitle(heading, fontsize=10)
    save_figure(fig, path, metadata=_meta(heading, drawn))


def plot_characteristic(path, case, rows) -> None:
    """Δp(Q) of the pump in the scaling of pump_curve.png (ideal staging, the factors C_p, C_q applied as there;
    the title says which: ``scaling_text``), one line per voltage: the computed states as markers joined by
    straight segments (nothing was computed between them, and the operating point is found on the same
    segments), time-averaged states as open squares with their 95 % interval as error bars (Δp, or Q for the
    free state), the load and every operating point on it (the reported one a star, the others, where a
    characteristic that is not monotone cuts the load more than once, open diamonds). The PNG's ``ehdflow``
    text chunk says what was drawn."""
    import textwrap

    from ehdflow.pump.operating import characteristic_rows, load_curve_mL_min

    s = PumpScaling.from_case(case)
    n_p, n_q = (s.pairs, 1) if s.arrangement == "series" else (1, s.pairs)
    fp, fq = n_p * s.factor("pressure"), n_q * s.factor("flow")
    table = characteristic_rows(case, rows)
    fig, ax = new_figure(figsize=(7.5, 5))
    q_max = 0.0
    drawn = {"scaling": scaling_text(case), "segments": "straight", "voltages": []}
    multiple = False
    for r in rows:
        pts = sorted((t for t in table if t["voltage_kV"] == r["voltage_kV"]),
                     key=lambda t: t["flow_rate_factored_mL_min"])
        if not pts:
            continue
        q = [t["flow_rate_factored_mL_min"] for t in pts]
        dp = [t["pressure_rise_factored_Pa"] for t in pts]
        q_max = max(q_max, max(q))
        line, = ax.plot(q, dp, "o-", ms=4, lw=1.2, label=f"{r['voltage_kV']:g} kV")
        avg = [t for t in pts if t["flow_state"] == "time_averaged"]
        for t in avg:
            ci = t.get("average_ci95")
            ci = float(ci) if isinstance(ci, (int, float)) else float("nan")
            free = t["state"] == "free"
            ax.errorbar(t["flow_rate_factored_mL_min"], t["pressure_rise_factored_Pa"],
                        xerr=ci * fq if free and np.isfinite(ci) else None,
                        yerr=ci * fp if not free and np.isfinite(ci) else None,
                        fmt="s", mfc="none", color=line.get_color(), capsize=3)
        crossings = r.get("operating_intersections") or []
        multiple = multiple or len(crossings) > 1
        for c in crossings:
            if c.get("flow_rate_mL_min") is None:
                continue
            ax.plot(c["flow_rate_mL_min"], c["pressure_Pa"], "k*" if c.get("reported") else "kD",
                    ms=8 if c.get("reported") else 6, mfc=None if c.get("reported") else "none")
        drawn["voltages"].append({"voltage_kV": r["voltage_kV"], "flow_rate_mL_min": q, "pressure_rise_Pa": dp,
                                  "flow_states": [t["flow_state"] for t in pts],
                                  "operating_points": [{"flow_rate_mL_min": c.get("flow_rate_mL_min"),
                                                        "pressure_Pa": c.get("pressure_Pa"),
                                                        "stable": c.get("stable"), "reported": c.get("reported")}
                                                       for c in crossings]})
    lc = load_curve_mL_min(case, q_max) if q_max > 0 else None
    if lc is not None:
        text = textwrap.fill(f"load: {case.load.description}", 40) if case.load.description else "load"
        ax.plot(lc[0], lc[1], "k--", label=text)
        ax.plot([], [], "k*", label="operating point (largest flow)")
        if multiple:
            ax.plot([], [], "kD", mfc="none", label="another intersection with the load")
    if any(t["flow_state"] == "time_averaged" for t in table):
        ax.plot([], [], "ks", mfc="none", label="time-averaged state (95 % interval)")
    top = max((t["pressure_rise_factored_Pa"] for t in table), default=1.0)
    ax.set_ylim(-0.02 * top if top > 0 else 0.0, 1.05 * top if top > 0 else 1.0)   # the blocked and free
    ax.set_xlim(-0.02 * q_max if q_max > 0 else 0.0, 1.02 * q_max if q_max > 0 else 1.0)  # markers whole
    ax.set_xlabel("flow rate Q [mL/min]")
    ax.set_ylabel("pressure rise Δp [Pa]")
    ax.grid(alpha=0.3)
    outside_legend(ax)
    heading = f"pump characteristic, {scaling_text(case)}; ideal staging, computed states joined by straight lines"
    ax.set_title(textwrap.fill(heading, 80), fontsize=10)
    save_figure(fig, path, metadata=_meta(heading, drawn))


def write_curve(out_dir, case, rows, wall_time, study=None) -> dict:
    """Write pump_curve.csv, pump_curve.png, pump_characteristic.csv and .png and, last (the completion
    marker), pump_curve.json (``study``: the stored grid study, as ``curve_summary`` takes it)."""
    from ehdflow.io.tables import rows_csv_text
    from ehdflow.pump.operating import characteristic_rows, characteristic_summary

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = curve_summary(case, rows, wall_time, study)
    write_text_atomic(out / "pump_curve.csv", pump_curve_csv_text(rows))
    plot_curve(out / "pump_curve.png", case, rows)
    table = characteristic_rows(case, rows)
    if table:
        write_text_atomic(out / "pump_characteristic.csv", rows_csv_text(table, list(table[0])))
        plot_characteristic(out / "pump_characteristic.png", case, rows)
        summary["characteristic"] = characteristic_summary(case, rows)
    write_json_atomic(out / "pump_curve.json", summary)
    return summary


def plot_combined(out: Path, results: list[tuple[str, dict]]) -> None:
    """``out/pump_curves_combined.png``: P(V) and Q(V) of several curves (``results``: (label, {"out": dir}))."""
    import json


    fig, axes = new_figure(2, 1, figsize=(7.5, 6), sharex=True)
    Vf = np.linspace(0, 11, 100)
    paper = False
    scalings = []
    for label, res in results:
        data = json.loads((Path(res["out"]) / "pump_curve.json").read_text())
        sc = data.get("scaling") or {}
        try:
            scalings.append(scaling_text(scaling=PumpScaling(sc["pairs"], sc["arrangement"], sc["Cp"], sc["Cq"],
                                                             sc["factor_mode"])))
        except (KeyError, TypeError):
            scalings.append("scaling not recorded")
        V = [p["voltage_kV"] for p in data["points"]]
        gap = data["config"]["geometry"]["gap_mm"]
        paper = paper or bool(data.get("paper_pump"))
        name = f"gap {gap:g} mm" if len({r[0].split('/')[0] for r in results}) <= 1 or label.startswith("gap") \
            else f"{series_label(label)}, gap {gap:g} mm"
        axes[0].plot(V, [p["pressure_Pa"] for p in data["points"]], "o-", label=name)
        axes[1].plot(V, [p["flow_rate_mL_min"] for p in data["points"]], "o-", label=name)
    if paper:
        axes[0].plot(Vf, paper_pressure_Pa(Vf), "k--", label="paper eq. 8 (1.2 mm)")
        axes[1].plot(Vf, paper_flow_rate_mL_min(Vf), "k--", label="paper eq. 9 (1.2 mm)")
    axes[0].set_ylabel("pressure P [Pa]")
    axes[1].set_ylabel("flow rate Q [mL/min]")
    axes[1].set_xlabel("voltage V [kV]")
    for ax in axes:
        outside_legend(ax)
    # one scaling per figure, stated in its title: curves of different scalings are not drawn as comparable
    heading = ("pump curves, " + scalings[0]) if len(set(scalings)) == 1 else \
        "pump curves of different scalings (" + "; ".join(sorted(set(scalings))) + ")"
    fig.suptitle(heading, fontsize=10)
    save_figure(fig, out / "pump_curves_combined.png",
                metadata=_meta(heading, {"curves": [label for label, _ in results], "scalings": scalings}))
