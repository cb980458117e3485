"""The documentation builds, stays in step with the code, and its examples run.

- ``mkdocs build --strict`` over ``mkdocs.yml`` gives no warning (broken
  links, missing images, pages left out of the navigation);
- ``docs/case_reference.md`` is exactly ``ehdflow case-reference``'s output
  (regenerate: ``ehdflow case-reference > docs/case_reference.md``);
- every fenced ``bash`` block that follows an HTML comment
  ``<!-- runnable -->`` in README.md or docs/*.md runs without error. The
  blocks of one page run in order in one fresh directory holding a copy of
  ``cases/``, ``geometries/`` and ``data/`` (so later blocks see the files
  earlier ones wrote). ``<!-- runnable slow -->`` blocks run only with
  ``-m slow``.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC_FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
MARKER = re.compile(r"<!--\s*runnable(?P<opts>[^>]*?)\s*-->\s*\n```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)\n```",
                    re.DOTALL)
BLOCK_TIMEOUT_S = 300
COPIED = ("cases", "geometries", "data")


def runnable_blocks(path: Path) -> list[dict]:
    """The marked blocks of one Markdown file: ``{"line", "slow", "lang", "body"}`` each."""
    text = path.read_text(encoding="utf-8")
    blocks = []
    for m in MARKER.finditer(text):
        blocks.append({"line": text.count("\n", 0, m.start()) + 1, "slow": "slow" in m.group("opts").split(),
                       "lang": m.group("lang"), "body": m.group("body")})
    return blocks


def _doc_params():
    params = []
    for path in DOC_FILES:
        blocks = runnable_blocks(path)
        for slow in (False, True):
            chosen = [b for b in blocks if b["slow"] == slow]
            if chosen:
                marks = [pytest.mark.slow] if slow else []
                name = f"{path.relative_to(ROOT)}{'-slow' if slow else ''}"
                params.append(pytest.param(path, slow, marks=marks, id=name))
    return params


def _env() -> dict:
    env = dict(os.environ)
    # the ehdflow and python of this interpreter come first on PATH
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["MPLBACKEND"] = "Agg"
    env.setdefault("PYTHONHASHSEED", "0")
    return env


def test_marked_blocks_exist_and_are_bash():
    """The marker is in use in the README, running.md and the tutorial, and only on bash blocks."""
    counts = {p.name: len(runnable_blocks(p)) for p in DOC_FILES}
    for name in ("README.md", "running.md", "tutorial.md"):
        assert counts.get(name, 0) >= 1, f"{name} has no <!-- runnable --> block"
    for path in DOC_FILES:
        for b in runnable_blocks(path):
            assert b["lang"] in ("bash", "sh"), f"{path.name}:{b['line']}: runnable block is not bash"
    # a marker not directly followed by a fence is a mistake, not a skipped example
    for path in DOC_FILES:
        text = path.read_text(encoding="utf-8")
        assert len(re.findall(r"<!--\s*runnable", text)) == len(runnable_blocks(path)), path.name


@pytest.mark.parametrize("path,slow", _doc_params())
def test_doc_examples_run(path, slow, tmp_path):
    """Every marked block of the page exits 0 (blocks share one directory, in order)."""
    for name in COPIED:
        shutil.copytree(ROOT / name, tmp_path / name)
    blocks = [b for b in runnable_blocks(path) if b["slow"] == slow]
    for b in blocks:
        script = "set -euo pipefail\n" + b["body"] + "\n"
        # its own process group, killed whole on a timeout (killing bash alone left the command running)
        child = subprocess.Popen(["bash", "-c", script], cwd=tmp_path, env=_env(), stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            stdout, stderr = child.communicate(timeout=BLOCK_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(child.pid, signal.SIGKILL)
            child.communicate()
            pytest.fail(f"{path.name}:{b['line']}: block timed out after {BLOCK_TIMEOUT_S} s:\n{b['body']}")
        proc = subprocess.CompletedProcess(child.args, child.returncode, stdout, stderr)
        assert proc.returncode == 0, (
            f"{path.name}:{b['line']}: block exited {proc.returncode}:\n{b['body']}\n"
            f"--- stdout ---\n{proc.stdout[-3000:]}\n--- stderr ---\n{proc.stderr[-3000:]}")
        assert "Traceback" not in proc.stderr, f"{path.name}:{b['line']}: traceback:\n{proc.stderr[-3000:]}"


def test_case_reference_is_generated(capsys):
    """docs/case_reference.md == `ehdflow case-reference` (regenerate with that command)."""
    from ehdflow.cli.main import main

    assert main(["case-reference"]) == 0
    generated = capsys.readouterr().out
    on_disk = (ROOT / "docs" / "case_reference.md").read_text(encoding="utf-8")
    assert on_disk == generated, ("docs/case_reference.md is stale: regenerate it with "
                                  "`ehdflow case-reference > docs/case_reference.md`")


def test_mkdocs_build_strict(tmp_path):
    """`mkdocs build --strict` succeeds and logs no warning."""
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site"),
                           "--config-file", str(ROOT / "mkdocs.yml")],
                          cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=300)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log
    warnings = [ln for ln in log.splitlines() if re.match(r"\s*(WARNING|ERROR)\b", ln)]
    assert not warnings, "\n".join(warnings)
    for page in ("index", "tutorial", "case_reference"):
        target = tmp_path / "site" / ("index.html" if page == "index" else f"{page}/index.html")
        assert target.exists(), target


def test_mkdocs_nav_covers_the_pages():
    """Every docs/*.md page is in the mkdocs navigation or deliberately listed in not_in_nav."""
    text = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    listed = set(re.findall(r"([\w/]+\.md)", text))
    for page in (ROOT / "docs").glob("*.md"):
        assert page.name in listed or f"/{page.name}" in listed, f"{page.name} is not in mkdocs.yml"


def _subcommand_parsers():
    """(name, parser) for ``ehdflow`` and every sub-command, nested ones (``ring simulate``) included."""
    import argparse

    from ehdflow.cli.main import build_parser

    found = []

    def walk(name, parser):
        found.append((name, parser))
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub, p in action.choices.items():
                    walk(f"{name} {sub}", p)

    walk("ehdflow", build_parser())
    return found


NO_EXAMPLES_YET: set = set()


@pytest.mark.parametrize("name,parser", [
    pytest.param(n, p, id=n, marks=[pytest.mark.xfail(reason="no examples in cli.py yet", strict=False)]
                 if n in NO_EXAMPLES_YET else [])
    for n, p in _subcommand_parsers()])
def test_help_lists_examples(name, parser):
    """`ehdflow --help` and every sub-command's --help show at least one example command line."""
    text = parser.format_help()
    assert re.search(r"^examples?:", text, re.MULTILINE), f"{name} --help has no example"
    assert re.search(r"^(\s+|examples?: )ehdflow ", text, re.MULTILINE), \
        f"{name} --help has no example command"


def test_running_md_gives_the_readme_first_command():
    """docs/running.md's set-up block starts with the README's first command (the main job), not another one."""
    def first_command(path):
        text = (ROOT / path).read_text(encoding="utf-8")
        block = re.search(r"```bash\n(.*?)```", text, re.S).group(1)
        return next(ln for ln in block.splitlines() if ln.strip() and not ln.lstrip().startswith("#"))

    readme = first_command("README.md")
    assert "ehdflow pump-curve" in readme
    assert first_command("docs/running.md") == readme
