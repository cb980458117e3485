"""The one-thread BLAS limit holds whatever the import order (ehdflow.threads).

Each case runs in a fresh interpreter whose environment has none of the
thread variables (the test process sets them in conftest, and a child would
inherit them), so NumPy's OpenBLAS starts with as many threads as it likes.
"""

import json
import os
import subprocess
import sys

import pytest

from ehdflow.threads import THREAD_VARS, thread_limit

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

_REPORT = """
import json, os, threadpoolctl
print(json.dumps({"pools": [{k: p[k] for k in ("user_api", "internal_api", "num_threads", "filepath")}
                            for p in threadpoolctl.threadpool_info()],
                  "env": {v: os.environ.get(v) for v in %r}}))
""" % (THREAD_VARS,)


def run_fresh(code: str, **env_vars) -> dict:
    """Run ``code`` then the report in a fresh interpreter without the thread variables (plus ``env_vars``)."""
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    env["PYTHONPATH"] = os.pathsep.join([ROOT, env.get("PYTHONPATH", "")])
    env.update(env_vars)
    proc = subprocess.run([sys.executable, "-c", code + "\n" + _REPORT], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def blas_threads(report: dict) -> list[int]:
    return [p["num_threads"] for p in report["pools"] if p["user_api"] == "blas"]


def test_numpy_alone_may_use_several_threads():
    """The baseline the other tests are against: without ehdflow, NumPy's BLAS takes its own thread count."""
    report = run_fresh("import numpy")
    assert blas_threads(report), "no BLAS found by threadpoolctl: the tests below would prove nothing"
    if os.cpu_count() and os.cpu_count() > 1:
        assert max(blas_threads(report)) > 1, report


@pytest.mark.parametrize("code", [
    "import numpy\nimport ehdflow",
    "import numpy, scipy.sparse\nimport ehdflow",
    "import ehdflow\nimport numpy",
    "import numpy\nimport ehdflow.flow.discretisation",
], ids=["numpy-first", "numpy-scipy-first", "ehdflow-first", "numpy-then-submodule"])
def test_one_blas_thread_whatever_the_import_order(code):
    """Every loaded BLAS runs one thread, NumPy imported before ehdflow or after."""
    report = run_fresh(code)
    assert blas_threads(report) and set(blas_threads(report)) == {1}, report
    assert all(report["env"][v] == "1" for v in THREAD_VARS), report


def test_a_later_blas_starts_with_the_limit():
    """A BLAS loaded after ``import ehdflow`` (SciPy's own OpenBLAS, if its wheel has one) reads the environment."""
    report = run_fresh("import numpy\nimport ehdflow\nimport scipy.linalg\nscipy.linalg.lu_factor([[2.0, 1.0], "
                       "[1.0, 3.0]])")
    assert set(blas_threads(report)) == {1}, report


def test_the_users_setting_wins():
    """A thread count set in the environment is kept, at import and at run time."""
    report = run_fresh("import numpy\nimport ehdflow\nimport ehdflow.threads\nehdflow.threads.limit_threads()",
                       OPENBLAS_NUM_THREADS="2")
    openblas = [p["num_threads"] for p in report["pools"] if p["internal_api"] == "openblas"]
    if os.cpu_count() and os.cpu_count() > 1 and openblas:
        assert set(openblas) == {2}, report
    assert report["env"]["OPENBLAS_NUM_THREADS"] == "2"


def test_the_cli_limits_at_run_time():
    """``ehdflow.cli.main`` re-applies the limit, e.g. after the caller raised it."""
    code = ("import numpy, threadpoolctl\nimport ehdflow\nthreadpoolctl.threadpool_limits(2)\n"
            "from ehdflow.cli.main import main\nassert main(['models']) == 0")
    report = run_fresh(code)
    assert set(blas_threads(report)) == {1}, report


def test_sweep_workers_limit_at_run_time(tmp_path):
    """The sweep's worker-side ``execute`` applies the limit before it runs a task."""
    code = ("import numpy, threadpoolctl\nimport ehdflow\nthreadpoolctl.threadpool_limits(2)\n"
            "from ehdflow.sweep.execute import execute\n"
            f"out = execute(lambda payload, cache: {{'n': 1}}, {{}}, {str(tmp_path)!r}, 'k', mark=False)\n"
            "assert out['status'] == 'ok', out")
    report = run_fresh(code)
    assert set(blas_threads(report)) == {1}, report


@pytest.mark.parametrize("value, expected", [("1", 1), ("3", 3), ("0", None), ("many", None)])
def test_thread_limit_reads_the_variable(monkeypatch, value, expected):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", value)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert thread_limit("openblas") == expected
    assert thread_limit("openmp") == 1
    assert thread_limit("blis") == 1  # the others follow OMP_NUM_THREADS
