"""A time average from N independent trajectories, run as tasks of the sweep engine and pooled.

One unsteady state's mean is estimated from N trajectories started from perturbed copies of one state
(``perturbed_starts``), each run by ``bdf.time_average`` to the relative half-width ``rel_ci``·√N (so that
the pooled half-width comes out near ``rel_ci``), as tasks of ``ehdflow.sweep.run_sweep``: in this process
one after another (``workers`` 0), on local processes, or on a Dask scheduler, each trajectory cached in
``cache_dir`` as it finishes (a rerun with the same start and settings reuses it: resume per trajectory).
The estimates are pooled by ``output_analysis.pool_estimates`` (length weights, Welch's test for trajectories
that disagree). Each trajectory pays its own burn-in: on one core an ensemble costs more than one long run;
it pays when the trajectories run side by side.

A worker process rebuilds the system from ``factory(**factory_args)`` (a picklable top-level function
returning (system, observe, extras)), the start from its ``.npy`` file.
"""

from __future__ import annotations

import hashlib
import io
import math
import shutil
import tempfile
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from ehdflow.errors import ConvergenceError
from ehdflow.io.atomic import write_bytes_atomic
from ehdflow.numerics.output_analysis import pool_estimates
from ehdflow.numerics.solvers.bdf import TimeAverage, time_average
from ehdflow.numerics.solvers.continuation import clipped
from ehdflow.sweep.engine import run_sweep
from ehdflow.sweep.task import Task, task_key

#: relative size of the perturbations of trajectories 1 … N−1 (of each growing mode's scale, and of the
#: nonnegative unknowns: the charge)
PERTURBATION = 1e-2


@dataclass(frozen=True)
class EnsembleExecution:
    """Where the trajectories of an ensemble run: ``workers`` local processes (0: this process, one after
    another), or the Dask ``scheduler`` (an address or client; ``workers`` then ignored); ``cache_dir``
    keeps each finished trajectory (None: a temporary directory, removed after)."""

    workers: int = 0
    scheduler: object = None
    cache_dir: str | None = None


def perturbed_starts(x0, n: int, scales, nonnegative, modes=(), seed: int = 0) -> list:
    """``n`` starts: ``x0`` itself first, then copies with every growing mode (complex eigenvectors) added
    at a random phase and amplitude (0.5–1.5 × ``PERTURBATION`` of its largest scaled entry) and the
    ``nonnegative`` unknowns multiplied by 1 + ``PERTURBATION``·ξ (ξ standard normal, clipped to ±3) and
    clipped at zero, from a generator seeded by ``seed``."""
    x0 = np.asarray(x0, float)
    rng = np.random.default_rng(seed)
    out = [x0.copy()]
    for _ in range(1, n):
        x = x0.copy()
        for vec in modes or ():
            v = np.asarray(vec)
            v = np.real(np.exp(1j * rng.uniform(0.0, 2.0 * np.pi)) * v)
            big = np.max(np.abs(v / scales)) if v.size else 0.0
            if big > 0:
                x += rng.uniform(0.5, 1.5) * PERTURBATION * v / big
        xi = np.clip(rng.standard_normal(x[nonnegative].shape), -3.0, 3.0)
        x[nonnegative] *= 1.0 + PERTURBATION * xi
        out.append(clipped(x, nonnegative))
    return out


def trajectory_worker(payload: dict, cache_dir: str) -> dict:
    """One trajectory (a sweep worker): the system from its factory, the start from its file, the time
    average to its precision; the end state saved beside the cache record."""
    system, observe, extras = payload["factory"](**payload["factory_args"])
    x0 = np.load(payload["start_file"])
    avg, x_end, _ = time_average(system, payload["voltage"], x0, observe, payload["dt"], payload["window"],
                                 rel_ci=payload["rel_ci"], confidence=payload["confidence"], solver=payload["solver"],
                                 extras=extras, dt_max=payload["dt_max"], rtol_time=payload["rtol_time"])
    end = Path(cache_dir) / "ends" / f"{payload['key']}.npy"
    _save(end, x_end)
    return {"average": asdict(avg), "end_state_file": str(end)}


def _save(path: Path, x) -> None:
    buf = io.BytesIO()
    np.save(buf, np.asarray(x, float))
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, buf.getvalue())


def _time_average(d: dict) -> TimeAverage:
    """The TimeAverage of a cached record (strict JSON wrote its non-finite numbers as null)."""
    kinds = {f.name: f.type for f in fields(TimeAverage)}

    def value(k, v):
        if v is None and kinds[k] in ("float", float):
            return float("nan")
        return tuple(v) if isinstance(v, list) else v

    return TimeAverage(**{k: value(k, v) for k, v in d.items() if k in kinds})


def _finite(v) -> float:
    return float("nan") if v is None else float(v)


def pooled_average(parts: list, confidence: float, rel_ci: float) -> TimeAverage:
    """One TimeAverage from the trajectories' (``parts``): the pooled mean, interval and status
    (``output_analysis.pool_estimates``, weights the averaged durations), sums of windows, steps,
    factorisations, batches and effective samples, the RMS about the pooled mean (Σ wᵢ (rmsᵢ² + (mᵢ − m)²))^½,
    duration-weighted extras and burn-in."""
    lengths = np.array([max(p.t_end - p.t_start, 0.0) for p in parts])
    w = lengths / lengths.sum() if lengths.sum() > 0 else np.full(len(parts), 1.0 / len(parts))
    pe = pool_estimates([p.mean for p in parts], [p.ci for p in parts], [p.batches for p in parts],
                        [p.status for p in parts], confidence, rel_ci, [p.interval_method for p in parts],
                        lengths=w)
    extras = {}
    if all(p.extras for p in parts):
        extras = {k: float(sum(wi * _finite(p.extras.get(k)) for wi, p in zip(w, parts))) for k in parts[0].extras}
    # the fluctuation about the pooled mean: each trajectory's RMS and its mean's distance from the pool
    means, rms = np.array([p.mean for p in parts]), np.array([p.rms for p in parts])
    return TimeAverage(pe.mean, float(np.sqrt(np.sum(w * (rms ** 2 + (means - pe.mean) ** 2)))),
                       pe.half_width_95, min(p.t_start for p in parts), max(p.t_end for p in parts),
                       sum(p.windows for p in parts), pe.converged, sum(p.steps for p in parts),
                       sum(p.factorisations for p in parts), extras, pe.half_width, confidence, pe.status,
                       float(np.sum(w * np.array([p.burn_in_s for p in parts]))),
                       float(sum(p.effective_samples for p in parts)), sum(p.batches for p in parts), rel_ci,
                       pe.method, len(parts), tuple(float(p.mean) for p in parts), pe.consistency_p)


def ensemble_average(factory, factory_args: dict, starts, voltage: float, dt: float, window: float,
                     rel_ci: float = 0.05, confidence: float = 0.95, dt_max=None, solver: str = "superlu",
                     rtol_time: float = 1e-3, execution: EnsembleExecution | None = None, key: str = "",
                     log=None) -> tuple:
    """(pooled TimeAverage, [each trajectory's TimeAverage], the first trajectory's end state) of the
    trajectories from ``starts`` (module docstring). ``key`` names what the trajectories average; their cache
    keys hold it, the factory and its arguments (a case by its input hash), the start's bytes and the
    settings. Trajectories that fail are left out of the
    pool (``log`` says so); if all fail, the first failure is raised as a ConvergenceError."""
    execution = execution or EnsembleExecution()
    n = len(starts)
    rel_each = min(0.5, rel_ci * math.sqrt(n))
    tmp = None
    cache = execution.cache_dir
    if cache is None:
        cache = tmp = tempfile.mkdtemp(prefix="ehdflow-ensemble-")
    # what the trajectories integrate besides their start: the factory and its arguments (a Case by its hash)
    what = hashlib.sha256(repr((getattr(factory, "__module__", ""), getattr(factory, "__qualname__", repr(factory)),
                                sorted((k, v.input_hash() if hasattr(v, "input_hash") else repr(v))
                                       for k, v in factory_args.items()))).encode()).hexdigest()[:20]
    try:
        tasks = []
        for k, x in enumerate(starts):
            x = np.asarray(x, float)
            digest = hashlib.sha256(x.tobytes()).hexdigest()[:20]
            tkey = task_key("trajectory", key, what, k, n, digest, voltage, dt, window, rel_each, confidence,
                            dt_max, solver, rtol_time)
            start_file = Path(cache) / "starts" / f"{tkey}.npy"
            if not start_file.exists():
                _save(start_file, x)
            tasks.append(Task(tkey, f"trajectory {k + 1}/{n}", {
                "factory": factory, "factory_args": factory_args, "start_file": str(start_file), "key": tkey,
                "voltage": voltage, "dt": dt, "window": window, "rel_ci": rel_each, "confidence": confidence,
                "solver": solver, "dt_max": dt_max, "rtol_time": rtol_time}))
        res = run_sweep(tasks, trajectory_worker, cache, workers=execution.workers, scheduler=execution.scheduler,
                        progress=False)
        res.raise_if_aborted()
        parts, x_end = [], None
        for k, t in enumerate(tasks):
            if t.key in res.failures:
                err = res.failures[t.key]
                if log:
                    log(f"trajectory {k + 1}/{n} failed: {err.get('type')}: {err.get('message')}")
                continue
            r = res.results[t.key]
            parts.append(_time_average(r["average"]))
            if x_end is None:
                try:
                    x_end = np.load(r["end_state_file"])
                except OSError:
                    x_end = np.asarray(starts[k], float)
            if log:
                p = parts[-1]
                log(f"trajectory {k + 1}/{n}{' (cached)' if t.key in res.cached else ''}: mean {p.mean:.5g} ± "
                    f"{p.ci:.2g} ({p.status}, {p.windows} windows, {p.steps} steps)")
        if not parts:
            first = res.failures[tasks[0].key]
            raise ConvergenceError(f"every trajectory of the ensemble time average failed; the first: "
                                   f"{first.get('type')}: {first.get('message')}")
        pooled = pooled_average(parts, confidence, rel_ci)
        if log:
            log(f"pooled over {len(parts)} trajectories: mean {pooled.mean:.5g} ± {pooled.ci:.2g} "
                f"({100 * confidence:g} %, {pooled.status}, {pooled.interval_method})")
        return pooled, parts, x_end
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
