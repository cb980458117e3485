"""The sweep job: several case files run as ``ehdflow run`` would, in parallel, cached and resumable.

Each case runs into ``DIR/<case-stem>-<hash8>/``
(hash8: the first 8 hex digits of the case's input hash, so changed inputs
never overwrite older results). The cache records live in ``DIR/.cache/``;
``DIR/sweep.json`` lists every case with its status, output directory, key and
error. Two files with the same inputs under different names are computed once; each gets its folder
(a copy of the files; ``same_inputs_as`` names the first).
"""

from __future__ import annotations

from pathlib import Path

from ehdflow.io.atomic import write_json_atomic, write_text_atomic
from ehdflow.sweep import Task, failure_text, record_path, run_sweep, task_key
from ehdflow.sweep.cache import copy_outputs


def run_case_worker(payload: dict, cache_dir: str) -> dict:
    """Sweep worker: load ``payload["case"]`` with ``payload["overrides"]`` and ``run_case`` it.

    The run's log goes to ``<out_dir>/run.log``; returns the summary dictionary.
    """
    from ehdflow.config.case import load_case
    from ehdflow.jobs.run import run_case

    case = load_case(payload["case"], payload.get("overrides", ()))
    out = Path(payload["out_dir"])
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "run.log", "w", encoding="utf-8") as fh:
        def log(*args):
            print(*args, file=fh, flush=True)

        return run_case(case, out, log=log, allow_breakdown=bool(payload.get("allow_breakdown", False)))


def parse_vary(text: str) -> tuple[str, list]:
    """``--vary SECTION.KEY=V1,V2,...`` or ``SECTION.KEY=FIRST:LAST:STEP`` (LAST included) → (key, values).

    Values are in TOML syntax like ``--set`` (bare words are strings); a range gives numbers. CaseError
    naming ``--vary`` on a malformed text; each value is checked against the key's range when the case is
    loaded, exactly like ``--set``.
    """
    import tomllib

    from ehdflow.config.ranges import inclusive_range
    from ehdflow.errors import CaseError

    allowed = "SECTION.KEY=V1,V2,... or SECTION.KEY=FIRST:LAST:STEP, e.g. geometry.gap_mm=0.3,0.6,0.9"
    if "=" not in text:
        raise CaseError("--vary", text, allowed)
    key, spec = (x.strip() for x in text.split("=", 1))
    if key.count(".") != 1 or not all(key.split(".")) or not spec:
        raise CaseError("--vary", text, allowed)
    if spec.count(":") == 2 and "," not in spec:
        try:
            first, last, step = (float(x) for x in spec.split(":"))
        except ValueError:
            raise CaseError(f"--vary {key}", spec, "FIRST:LAST:STEP with numbers, e.g. 1:11:1") from None
        return key, list(inclusive_range(first, last, step, key=f"--vary {key}", max_count=1000))
    values = []
    for item in (x.strip() for x in spec.split(",")):
        if not item:
            raise CaseError(f"--vary {key}", spec, "a comma list without empty items")
        try:
            values.append(tomllib.loads(f"v = {item}")["v"])
        except tomllib.TOMLDecodeError:
            values.append(item)
    return key, values


def vary_points(varies) -> list[dict]:
    """The Cartesian product of ``--vary`` texts: a list of ``{key: value}`` (the first key varies slowest);
    empty without any ``--vary``."""
    import itertools

    from ehdflow.errors import CaseError

    parsed = [parse_vary(t) for t in varies or ()]
    if not parsed:
        return []
    keys = [k for k, _ in parsed]
    dup = {k for k in keys if keys.count(k) > 1}
    if dup:
        raise CaseError("--vary", sorted(dup)[0], "each key varied once")
    points = [dict(zip(keys, combo)) for combo in itertools.product(*(v for _, v in parsed))]
    if len(points) > 10000:
        raise CaseError("--vary", f"{len(points)} points", "at most 10000 points in the product")
    return points


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(v) if isinstance(v, float) else str(v)


def point_overrides(point: dict) -> list[str]:
    """``--set`` texts of one point of the product."""
    return [f"{k}={toml_value(v)}" for k, v in point.items()]


def point_label(point: dict) -> str:
    """A file-name-safe label of one point, from the effective values: ``gap_mm=0.3,voltage_kV=1``."""
    parts = []
    for k, v in point.items():
        text = f"{v:g}" if isinstance(v, float) else str(v)
        parts.append(f"{k.split('.', 1)[1]}={text}")
    return ",".join(parts).replace("/", "_").replace("\\", "_") or "base"


def case_tasks(paths, out_dir, overrides=(), allow_breakdown: bool = False, points=None) -> list[Task]:
    """One task per case and output folder (a case given twice is dropped; two files with the same inputs under
    different names share a key, so the sweep computes them once, but keep their folders); checks every case
    first.

    ``points`` (from ``vary_points``): every case is run at each point of the product as well.
    """
    from ehdflow.config.case import load_case

    tasks, seen = [], set()
    for path in paths:
        for point in (points or [{}]):
            ov = list(overrides) + point_overrides(point)
            case = load_case(path, ov)
            h = case.input_hash()
            key = task_key(h, "run", bool(allow_breakdown))
            stem = Path(path).stem
            out = Path(out_dir) / f"{stem}-{h[:8]}"
            if (key, str(out)) in seen:
                continue
            seen.add((key, str(out)))
            label = stem + (f" [{point_label(point)}]" if point else "")
            tasks.append(Task(key=key, label=label,
                              payload={"case": str(Path(path).resolve()), "overrides": ov,
                                       "out_dir": str(out.resolve()), "allow_breakdown": bool(allow_breakdown),
                                       "point": point, "input_hash": h}))
    return tasks


#: the result columns of sweep_table.csv, after case, the varied keys and status: (column, summary.json path)
TABLE_COLUMNS = (("voltage_kV", ("voltage_kV",)),
                 ("peak_field_V_m", ("fields", "peak_field_V_m")),
                 ("mean_field_V_over_G_V_m", ("fields", "mean_field_V_over_G_V_m")),
                 ("blocked_pressure_rise_per_pair_Pa", ("pump", "blocked_pressure_rise_Pa")),
                 ("free_flow_rate_per_pair_mL_min", ("pump", "free_flow_rate_per_pair_mL_min")),
                 ("breakdown_margin", ("breakdown", "margin")),
                 ("breakdown_verdict", ("breakdown", "verdict")),
                 ("wall_time_s", ("wall_time_s",)))


def _dig(d, path):
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def sweep_table_rows(tasks, result) -> tuple[list[dict], list[str]]:
    """One row per task: case, the varied keys, status, then ``TABLE_COLUMNS`` (None where not computed)."""
    keys = []
    for t in tasks:
        keys += [k for k in t.payload.get("point", {}) if k not in keys]
    rows = []
    for t in tasks:
        res = result.results.get(t.key) or {}
        row = {"case": Path(t.payload["case"]).stem, **{k: t.payload.get("point", {}).get(k) for k in keys},
               "status": "ok" if t.key in result.results else "failed"}
        for col, path in TABLE_COLUMNS:
            row[col] = _dig(res, path)
        rows.append(row)
    cols = ["case", *keys, "status"] + [c for c, _ in TABLE_COLUMNS if any(r[c] is not None for r in rows)]
    return rows, cols


def plot_sweep(path, rows, keys) -> None:
    """Peak field (and the blocked pressure rise, when the flow was solved) against the first varied key;
    one line per value of the second varied key and per case."""
    from ehdflow.io.figures import new_figure, outside_legend, quantity_label, save_figure, series_label

    x_key = keys[0]
    others = keys[1:2]
    metrics = [("peak_field_V_m", "peak field [V/m]")]
    if any(r.get("blocked_pressure_rise_per_pair_Pa") is not None for r in rows):
        metrics.append(("blocked_pressure_rise_per_pair_Pa", "blocked pressure rise per pair [Pa]"))
    fig, axes = new_figure(1, len(metrics), figsize=(5.5 * len(metrics), 4), squeeze=False)
    groups = {}
    for r in rows:
        if r["status"] == "ok" and isinstance(r[x_key], (int, float)):
            groups.setdefault((r["case"], *(r[k] for k in others)), []).append(r)
    for ax, (col, label) in zip(axes[0], metrics):
        for g, rs in groups.items():
            rs = sorted(rs, key=lambda r: r[x_key])
            name = ", ".join([series_label(g[0])] + [f"{k.split('.')[1]} = {v:g}" if isinstance(v, float)
                                                       else f"{k.split('.')[1]} = {v}" for k, v in zip(others, g[1:])])
            ax.plot([r[x_key] for r in rs], [r[col] for r in rs], "o-", label=name)
        ax.set(xlabel=quantity_label(x_key), ylabel=label)
        if len(groups) > 1:
            outside_legend(ax)
    save_figure(fig, path)


def sweep_cases(paths, out_dir, overrides=(), workers=None, scheduler=None, progress=True,
                allow_breakdown: bool = False, stream=None, vary=()):
    """Run the cases (at every point of the ``vary`` product); write ``out_dir/sweep.json`` and, with
    ``vary``, ``out_dir/sweep_table.csv`` and ``out_dir/sweep_summary.png``; return ``(SweepResult, report)``."""
    from ehdflow.io.metadata import hash_inputs, with_metadata

    out_dir = Path(out_dir)
    cache = out_dir / ".cache"
    points = vary_points(vary)
    tasks = case_tasks(paths, out_dir, overrides, allow_breakdown, points)
    folders: dict = {}   # key -> the output folders of its tasks (several: the same inputs under other names)
    for task in tasks:
        folders.setdefault(task.key, []).append(task.payload["out_dir"])
    for key, dirs in folders.items():  # a cached result whose output directory was deleted is recomputed
        if not any((Path(d) / "summary.json").exists() for d in dirs):
            try:
                record_path(cache, key).unlink()
            except OSError:
                pass
    result = run_sweep(tasks, run_case_worker, cache, workers=workers, scheduler=scheduler, progress=progress,
                       stream=stream)
    cases, first = [], {}
    for task in tasks:
        rec = result.records.get(task.key, {})
        err = rec.get("error")
        entry = {"case": task.payload["case"], "label": task.label, "key": task.key,
                 "point": task.payload["point"], "input_hash": task.payload["input_hash"],
                 "status": rec.get("status", "not run"), "output_dir": task.payload["out_dir"],
                 "cached": task.key in result.cached, "wall_time_s": rec.get("wall_time_s"),
                 "error": None if err is None else failure_text(err)}
        if rec.get("status") == "ok":   # each folder of the same inputs gets the files
            copy_outputs(rec, out_dir, folders[task.key], task.payload["out_dir"])
        if task.key in first:
            entry["same_inputs_as"] = first[task.key]
        first.setdefault(task.key, task.label)
        cases.append(entry)
    config = {"cases": [str(Path(p).resolve()) for p in paths], "overrides": list(overrides), "vary": list(vary),
              "allow_breakdown": bool(allow_breakdown), "scheduler": None if scheduler is None else str(scheduler),
              "points": [{"label": c["label"], "input_hash": c["input_hash"]} for c in cases]}
    report = with_metadata({"overrides": list(overrides), "vary": list(vary),
                            "scheduler": None if scheduler is None else str(scheduler),
                            "total": len(cases), "ok": sum(c["status"] == "ok" for c in cases),
                            "failed": sum(c["status"] != "ok" for c in cases), "cases": cases},
                           config, hash_inputs([c["input_hash"] for c in cases]), tool="ehdflow sweep")
    if points:
        from ehdflow.io.tables import rows_csv_text

        rows, cols = sweep_table_rows(tasks, result)
        write_text_atomic(out_dir / "sweep_table.csv", rows_csv_text(rows, cols))
        report["table"] = {"file": "sweep_table.csv", "columns": cols}
        keys = list(points[0])
        if any(isinstance(r[keys[0]], (int, float)) and r["status"] == "ok" for r in rows):
            plot_sweep(out_dir / "sweep_summary.png", rows, keys)
            report["figure"] = "sweep_summary.png"
    write_json_atomic(out_dir / "sweep.json", report)
    result.raise_if_aborted()  # a record could not be written: one clear error, after sweep.json
    return result, report
