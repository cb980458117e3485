"""The package layering of docs/architecture.md holds (checked on the source, not by importing it).

Every module under ``ehdflow/`` and ``rom/`` is parsed with ``ast``; every
import of ``ehdflow.*`` or ``rom.*`` (module level and inside functions,
relative imports resolved) is collected, and each module is given the layer
of its longest package prefix in ``LAYERS``. Then:

- no import goes from a lower layer to a higher one, and none crosses
  between two packages of the same layer (unless in ``SAME_LAYER_ALLOWED``);
- every module has a layer and every imported module exists;
- the graph of module-level imports has no cycle (importing ``a.b.c`` also
  runs ``a/__init__.py`` and ``a/b/__init__.py``, so those are edges too);
- reading a case file (``ehdflow.config.load_case``) loads no solver, no
  numba, no scipy.sparse, no matplotlib and no meshio, and ``import ehdflow``
  loads only layer 0;
- only tests/, docs/, examples/ and benchmarks/ import ``ehdflow.verification``;
- scipy's sparse direct, Krylov and eigen solvers are called only in
  ``ehdflow/numerics/solvers/`` (two numerics modules exempt, ``SOLVER_EXEMPT``);
- no module uses a private name (``_name``) that only another top-level
  package defines.

Each checker also runs on planted violations, so a checker that silently
finds nothing fails.

A new package or top-level module must be added to ``LAYERS`` (and to the
table in docs/architecture.md).
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import textwrap
from collections import defaultdict, deque
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ehdflow", "rom")

#: package (or module) -> layer; a module belongs to its longest matching prefix
LAYERS = {
    "ehdflow._version": 0,
    "ehdflow.errors": 0,
    "ehdflow.threads": 0,
    "ehdflow.config": 1,
    "ehdflow.io": 1,
    "ehdflow.sweep": 1,
    "ehdflow.numerics": 2,          # includes ehdflow.numerics.solvers
    "ehdflow.domain": 3,
    "ehdflow.electric": 4,
    "ehdflow.flow": 4,
    "ehdflow.coupled": 5,
    "ehdflow.pump": 6,
    "ehdflow.verification": 6,      # verification problems: imported only by tests, docs, examples, benchmarks
    "ehdflow.breakdown": 7,
    "rom": 7,
    "ehdflow.jobs": 8,
    "ehdflow.cli": 9,
    "ehdflow.api": 9,
}
LAYER_NAMES = {0: "version/errors/threads", 1: "foundations", 2: "numerics", 3: "domain", 4: "physics",
               5: "coupled physics", 6: "pump/verification", 7: "breakdown/ring", 8: "jobs", 9: "cli/api",
               10: "entry point"}
#: the facade ehdflow/__init__.py (exactly this module, not a prefix): eager imports of layer 0 only
FACADE = "ehdflow"
FACADE_LAYER = 0
#: ``python -m`` entry points: above every layer, and imported by nothing
ENTRY_POINTS = {"ehdflow.__main__": 10}
#: (importing package, imported package) pairs of one layer that may import each other's modules
#: the sweep engine writes its cache records atomically through ehdflow.io
SAME_LAYER_ALLOWED: set[tuple[str, str]] = {("ehdflow.sweep", "ehdflow.io")}

#: loaded by nothing that only reads a case file
HEAVY = ("numba", "scipy.sparse", "matplotlib", "meshio", "ehdflow.electric", "ehdflow.numerics", "ehdflow.flow")
CASE_FILE = "cases/paper_pump_curve.toml"


@dataclass(frozen=True)
class Import:
    source: str       # importing module
    target: str       # imported module (resolved to the deepest module that exists on disk)
    path: str         # file of the importing module, relative to ROOT
    line: int
    function: str     # enclosing function ("" at module level)
    lazy: bool        # not executed when the module is imported (in a function, or under TYPE_CHECKING)

    @property
    def where(self) -> str:
        return f"{self.path}:{self.line}" + (f" in {self.function}()" if self.function else "")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def source_files() -> dict[str, Path]:
    files = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if "__pycache__" not in path.parts:
                files[module_name(path)] = path
    return files


FILES = source_files()
MODULES = set(FILES)


def is_package(module: str) -> bool:
    return FILES[module].name == "__init__.py"


def facade_lazy_names() -> dict[str, str]:
    """The facade's ``_LAZY`` table (public name -> defining module), read from its source."""
    tree = ast.parse(FILES[FACADE].read_text(encoding="utf-8"))
    for node in tree.body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        if any(isinstance(t, ast.Name) and t.id == "_LAZY" for t in targets) and node.value is not None:
            return ast.literal_eval(node.value)
    return {}


LAZY = facade_lazy_names()


def _ours(name: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in PACKAGES)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def resolve_from(module: str, node: ast.ImportFrom) -> str:
    """The absolute module a ``from ... import`` names (relative imports resolved)."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package(module):
        base = base[:-1]                  # a module's own package
    if node.level > 1:
        base = base[:-(node.level - 1)]   # one level up per extra dot
    return ".".join(base + ([node.module] if node.module else []))


class _Collector(ast.NodeVisitor):
    def __init__(self, module: str, path: Path):
        self.module, self.path = module, str(path.relative_to(ROOT))
        self.functions: list[str] = []
        self.type_checking = 0
        self.found: list[Import] = []

    def _add(self, target: str, node: ast.AST):
        if _ours(target):
            self.found.append(Import(self.module, target, self.path, node.lineno, ".".join(self.functions),
                                     bool(self.functions) or self.type_checking > 0))

    def _function(self, node):
        self.functions.append(node.name)
        self.generic_visit(node)
        self.functions.pop()

    visit_FunctionDef = visit_AsyncFunctionDef = _function

    def visit_Lambda(self, node):
        self.functions.append("<lambda>")
        self.generic_visit(node)
        self.functions.pop()

    def visit_If(self, node):
        if _is_type_checking(node.test):
            self.type_checking += 1
            for child in node.body:
                self.visit(child)
            self.type_checking -= 1
            for child in node.orelse:
                self.visit(child)
        else:
            self.generic_visit(node)

    def visit_Import(self, node):
        for alias in node.names:
            self._add(alias.name, node)

    def visit_ImportFrom(self, node):
        base = resolve_from(self.module, node)
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            if alias.name != "*" and sub in MODULES:
                self._add(sub, node)                    # a submodule: from a.b import c
            elif base == FACADE and alias.name in LAZY:
                self._add(LAZY[alias.name], node)       # a public name of the facade, loaded from its module
            else:
                self._add(base, node)                   # a name defined in module base


def collect_imports() -> list[Import]:
    found = []
    for module, path in FILES.items():
        collector = _Collector(module, path)
        collector.visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
        found.extend(collector.found)
    return found


IMPORTS = collect_imports()


def owner(module: str) -> str | None:
    """The ``LAYERS`` key a module belongs to (longest prefix), its entry-point or facade name, or None."""
    if module in ENTRY_POINTS or module == FACADE:
        return module
    keys = [k for k in LAYERS if module == k or module.startswith(k + ".")]
    return max(keys, key=len) if keys else None


def layer(module: str) -> int | None:
    key = owner(module)
    if key is None:
        return None
    if key == FACADE:
        return FACADE_LAYER
    return ENTRY_POINTS.get(key, LAYERS.get(key))


def _fmt(imp: Import, a: int, b: int, why: str) -> str:
    return f"{imp.source} -> {imp.target} (layer {a} -> layer {b})  [{why}; {imp.where}]"


def layer_violations(imports: list[Import]) -> list[str]:
    out = []
    for imp in imports:
        if imp.source == FACADE:
            continue   # the facade has its own rule: test_facade_imports_only_layer_0
        a, b = layer(imp.source), layer(imp.target)
        if a is None or b is None:
            continue   # reported by test_every_module_has_a_layer / test_imported_modules_exist
        pa, pb = owner(imp.source), owner(imp.target)
        if imp.target in ENTRY_POINTS:
            out.append(_fmt(imp, a, b, "imports a `python -m` entry point"))
        elif a < b:
            out.append(_fmt(imp, a, b, f"upward: {LAYER_NAMES[a]} imports {LAYER_NAMES[b]}"))
        elif a == b and pa != pb and (pa, pb) not in SAME_LAYER_ALLOWED:
            out.append(_fmt(imp, a, b, f"same layer, other package: {pa} imports {pb}"))
    return sorted(set(out))


def test_every_module_has_a_layer():
    """Each module under ehdflow/ and rom/ belongs to a package of LAYERS (add a new one there and to the docs)."""
    missing = sorted(m for m in MODULES if layer(m) is None)
    assert not missing, ("modules not assigned to a layer (add their package to LAYERS in "
                         "tests/test_architecture.py and to docs/architecture.md):\n  " + "\n  ".join(missing))


def test_imported_modules_exist():
    """Every ehdflow.*/rom.* import, and every name of the facade's _LAZY table, names a module on disk."""
    bad = sorted({f"{imp.source} -> {imp.target}  [no such module; {imp.where}]"
                  for imp in IMPORTS if imp.target not in MODULES})
    bad += sorted(f"ehdflow._LAZY[{name!r}] -> {mod}  [no such module; ehdflow/__init__.py]"
                  for name, mod in LAZY.items() if mod not in MODULES)
    assert not bad, f"{len(bad)} import(s) of modules that do not exist:\n  " + "\n  ".join(bad)


def test_collector_sees_the_imports():
    """Guard against a checker that silently finds nothing: known imports are seen, relative ones resolved."""
    seen = {(i.source, i.target, i.lazy) for i in IMPORTS}
    assert ("ehdflow.config.case", "ehdflow.config.schema", False) in seen
    assert ("ehdflow.jobs.pump_curve", "ehdflow.pump.curve", True) in seen
    assert ("ehdflow.cli.main", "ehdflow.jobs.run", True) in seen
    assert len(MODULES) > 50 and len(IMPORTS) > 100

    def imports_of(module, code):
        c = _Collector(module, FILES[module])
        c.visit(ast.parse(textwrap.dedent(code)))
        return [(i.target, i.lazy) for i in c.found]

    assert imports_of("ehdflow.electric.ohmic", """
        from .registry import register
        from ..numerics import grid
        from .. import errors
        from ..domain.problem import build_problem
        def f():
            from . import space_charge
        """) == [("ehdflow.electric.registry", False), ("ehdflow.numerics.grid", False),
                 ("ehdflow.errors", False), ("ehdflow.domain.problem", False),
                 ("ehdflow.electric.space_charge", True)]
    assert imports_of("ehdflow.electric", "from . import registry\nfrom .registry import MODELS") == [
        ("ehdflow.electric.registry", False), ("ehdflow.electric.registry", False)]
    assert imports_of("ehdflow.cli.main", "import ehdflow.flow.steady\nfrom ehdflow import load_case, errors") == [
        ("ehdflow.flow.steady", False), (LAZY["load_case"], False), ("ehdflow.errors", False)]
    assert imports_of("rom.studies", "if TYPE_CHECKING:\n    from rom.dynamics import RingModel") == [
        ("rom.dynamics", True)]
    # layer rules on made-up imports
    fake = [Import("ehdflow.electric.ohmic", "ehdflow.flow.steady", "x.py", 1, "", False),
            Import("ehdflow.numerics.grid", "ehdflow.domain.geometry", "x.py", 2, "f", True),
            Import("ehdflow.pump.pair", "ehdflow.flow", "x.py", 3, "", False)]
    assert [v.split("  [")[0] for v in layer_violations(fake)] == [
        "ehdflow.electric.ohmic -> ehdflow.flow.steady (layer 4 -> layer 4)",
        "ehdflow.numerics.grid -> ehdflow.domain.geometry (layer 2 -> layer 3)"]


def test_cycle_finder_finds_cycles():
    """The cycle finder on made-up imports: a -> b.c runs b/__init__, which imports a."""
    def imp(source, target):
        return Import(source, target, "x.py", 1, "", False)

    graph = {"ehdflow.config.case": {"ehdflow.domain": imp("ehdflow.config.case", "ehdflow.domain.problem"),
                                     "ehdflow.domain.problem": imp("ehdflow.config.case", "ehdflow.domain.problem")},
             "ehdflow.domain": {"ehdflow.config.case": imp("ehdflow.domain", "ehdflow.config.case")}}
    comps = strongly_connected(graph)
    assert comps == [["ehdflow.config.case", "ehdflow.domain"]]
    assert shortest_cycle(graph, comps[0]) == ["ehdflow.config.case", "ehdflow.domain", "ehdflow.config.case"]
    edges = module_graph([imp("ehdflow.electric.ohmic", "ehdflow.numerics.kernels.stencil"),
                          imp("ehdflow.electric.ohmic", "ehdflow.electric.registry")])
    assert set(edges["ehdflow.electric.ohmic"]) == {"ehdflow.numerics.kernels.stencil", "ehdflow.numerics.kernels",
                                                    "ehdflow.numerics", "ehdflow.electric.registry"}


def test_imports_respect_the_layers():
    """No import from a lower layer to a higher one; none between two packages of the same layer."""
    bad = layer_violations(IMPORTS)
    assert not bad, (f"{len(bad)} layering violation(s) (see docs/architecture.md; a module may import its own "
                     f"package and lower layers only):\n  " + "\n  ".join(bad))


def test_facade_imports_only_layer_0():
    """ehdflow/__init__.py imports only layer 0 eagerly; the rest of its names come through __getattr__."""
    bad = [f"{i.target}  [{i.where}]" for i in IMPORTS if i.source == FACADE and layer(i.target) != 0]
    assert not bad, "ehdflow/__init__.py imports above layer 0:\n  " + "\n  ".join(bad)


def module_graph(imports: list[Import]) -> dict[str, dict[str, Import]]:
    """Module-level import edges, with an edge to each parent package ``__init__`` the import executes.

    The importer's own ancestor packages are left out of the implicit parent
    edges: Python has initialised them before the importer runs at all.
    """
    graph: dict[str, dict[str, Import]] = defaultdict(dict)
    for imp in imports:
        if imp.lazy or imp.target not in MODULES:
            continue
        parts = imp.target.split(".")
        ancestors_of_source = {".".join(imp.source.split(".")[:k]) for k in range(1, imp.source.count(".") + 1)}
        executed = [imp.target] + [".".join(parts[:k]) for k in range(len(parts) - 1, 0, -1)]
        for i, node in enumerate(executed):
            if node == imp.source or (i > 0 and node in ancestors_of_source):
                continue
            graph[imp.source].setdefault(node, imp)
    return graph


def strongly_connected(graph: dict[str, dict[str, Import]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one module (or a self-loop)."""
    index, low, stack, on_stack, comps, counter = {}, {}, [], set(), [], [0]
    nodes = sorted(set(graph) | {t for edges in graph.values() for t in edges})
    sys.setrecursionlimit(max(10000, sys.getrecursionlimit()))

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, {})):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph.get(v, {}):
                comps.append(sorted(comp))

    for v in nodes:
        if v not in index:
            visit(v)
    return sorted(comps)


def shortest_cycle(graph: dict[str, dict[str, Import]], comp: list[str]) -> list[str]:
    """A shortest cycle through the first module of a strongly connected component."""
    start, members = comp[0], set(comp)
    prev, queue = {start: None}, deque([start])
    while queue:
        v = queue.popleft()
        for w in sorted(graph.get(v, {})):
            if w == start:
                path = [v]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                return path[::-1] + [start]
            if w in members and w not in prev:
                prev[w] = v
                queue.append(w)
    return [start, start]


def describe_cycle(graph: dict[str, dict[str, Import]], cycle: list[str]) -> str:
    lines = [cycle[0]]
    for a, b in zip(cycle, cycle[1:]):
        imp = graph[a][b]
        how = f"imports {b}" if imp.target == b else f"runs package {b}/__init__ by importing {imp.target}"
        lines.append(f"  -> {b}    ({a} {how}; {imp.where})")
    return "\n    ".join(lines)


def test_no_import_cycles():
    """The module-level import graph (parent package __init__s included) is acyclic."""
    graph = module_graph(IMPORTS)
    comps = strongly_connected(graph)
    report = []
    for comp in comps:
        cycle = shortest_cycle(graph, comp)
        report.append(f"cycle among {len(comp)} module(s) {', '.join(comp)}:\n    " + describe_cycle(graph, cycle))
    assert not comps, f"{len(comps)} import cycle(s) at module level:\n  " + "\n  ".join(report)


# -- ehdflow.verification is for tests, docs, examples and benchmarks only ----------------------------------

VERIFICATION = "ehdflow.verification"
#: the top-level folders whose Python files may import ehdflow.verification (besides the package itself)
VERIFICATION_USERS = ("tests", "docs", "examples", "benchmarks")
#: folders never scanned (not the project's source)
_NOT_SOURCE = {".git", "build", "dist", "__pycache__", ".venv", "venv", "node_modules"}


def _under(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def _absolute_from(module: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    """``resolve_from`` for a module that need not be on disk (``is_pkg``: it is a package ``__init__``)."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    if node.level > 1:
        base = base[:-(node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def verification_imports(tree: ast.AST, module: str, is_pkg: bool = False) -> list[tuple[int, str]]:
    """(line, text) of each import of ehdflow.verification in ``tree`` (relative imports resolved against
    ``module``; ``importlib.import_module("ehdflow.verification…")`` too)."""
    hits = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            hits += [(node.lineno, f"import {a.name}") for a in node.names if _under(a.name, VERIFICATION)]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute_from(module, is_pkg, node)
            names = [a.name for a in node.names if _under(base, VERIFICATION) or _under(f"{base}.{a.name}",
                                                                                     VERIFICATION)]
            if names:
                hits.append((node.lineno, f"from {base} import {', '.join(names)}"))
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str) and _under(node.args[0].value, VERIFICATION)
              and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module"):
            hits.append((node.lineno, f"import_module({node.args[0].value!r})"))
    return hits


def verification_violations(root: Path, lazy: dict[str, str] | None = None) -> list[str]:
    """Python files under ``root`` outside ``VERIFICATION_USERS`` and the package itself that import
    ehdflow.verification; and names of the facade's ``_LAZY`` table that it would load."""
    out = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root)
        if _NOT_SOURCE & set(rel.parts) or any(p.startswith(".") for p in rel.parts[:-1]):
            continue
        if rel.parts[0] in VERIFICATION_USERS:
            continue
        parts = list(rel.with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        module = ".".join(parts[:-1] if is_pkg else parts)
        if _under(module, VERIFICATION):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        out += [f"{rel}:{line}: {text}" for line, text in verification_imports(tree, module, is_pkg)]
    out += [f"ehdflow/__init__.py: _LAZY[{name!r}] -> {mod}" for name, mod in (lazy or {}).items()
            if _under(mod, VERIFICATION)]
    return out


def test_verification_checker_finds_planted_imports(tmp_path):
    """The checker on a made-up tree: a production import is caught; tests, docs, examples, benchmarks and
    the package's own imports are not."""
    files = {
        "ehdflow/cli/bad.py": "from ehdflow.verification.plates import plate_problem\n",
        "ehdflow/jobs/bad.py": "def f():\n    from ..verification import exact\n",
        "ehdflow/api.py": "import ehdflow.verification\nfrom ehdflow import verification\n",
        "rom/bad.py": "import importlib\nimportlib.import_module('ehdflow.verification.plates')\n",
        "ehdflow/flow/good.py": "from ehdflow.numerics import grid\n",
        "ehdflow/verification/__init__.py": "from . import plates\n",
        "ehdflow/verification/plates.py": "from ehdflow.verification import exact\n",
        "tests/test_x.py": "from ehdflow.verification.plates import plate_problem\n",
        "docs/scripts/figure.py": "import ehdflow.verification.exact\n",
        "examples/demo.py": "from ehdflow.verification import plates\n",
        "benchmarks/bench.py": "from ehdflow.verification import plates\n",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    assert verification_violations(tmp_path, {"plate_problem": "ehdflow.verification.plates",
                                              "load_case": "ehdflow.config.case"}) == [
        "ehdflow/api.py:1: import ehdflow.verification",
        "ehdflow/api.py:2: from ehdflow import verification",
        "ehdflow/cli/bad.py:1: from ehdflow.verification.plates import plate_problem",
        "ehdflow/jobs/bad.py:2: from ehdflow.verification import exact",
        "rom/bad.py:2: import_module('ehdflow.verification.plates')",
        "ehdflow/__init__.py: _LAZY['plate_problem'] -> ehdflow.verification.plates"]


def test_only_tests_docs_examples_benchmarks_import_verification():
    """ehdflow.verification (layer 6; it may itself import layers 0-5) holds verification problems: no
    production module imports it, only tests/, docs/ (docs/scripts), examples/ and benchmarks/. (The package
    may not exist yet; then there is nothing to import.)"""
    bad = verification_violations(ROOT, LAZY)
    assert not bad, (f"{len(bad)} production import(s) of {VERIFICATION} (only tests/, docs/, examples/ and "
                     f"benchmarks/ may import it):\n  " + "\n  ".join(bad))


# -- one home for each solver concept: scipy's sparse solvers are called in ehdflow/numerics/solvers/ only ---

#: scipy.sparse.linalg's direct, incomplete-LU, Krylov and eigen solvers
SCIPY_SOLVERS = ("splu", "spilu", "spsolve", "spsolve_triangular", "factorized", "eigs", "eigsh", "svds", "lobpcg",
                 "gmres", "lgmres", "gcrotmk", "bicgstab", "cg", "cgs", "minres", "qmr")
#: direct-solver packages that only the registry (solvers/sparse.py) imports
SOLVER_PACKAGES = ("pypardiso",)
SPARSE_LINALG = "scipy.sparse.linalg"
SOLVERS_HOME = "ehdflow/numerics/solvers/"
#: the only modules outside SOLVERS_HOME that may call them (add none: register a solver in solvers/sparse.py)
SOLVER_EXEMPT: dict[str, str] = {}


def _dotted(expr: ast.expr, aliases: dict[str, str]) -> str:
    if isinstance(expr, ast.Name):
        return aliases.get(expr.id, SPARSE_LINALG if expr.id == "spla" else expr.id)
    if isinstance(expr, ast.Attribute):
        return f"{_dotted(expr.value, aliases)}.{expr.attr}"
    return ""


def direct_solver_calls(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, text) of each use of a ``SCIPY_SOLVERS`` name of scipy.sparse.linalg: ``from
    scipy.sparse.linalg import splu``, ``scipy.sparse.linalg.splu``, ``spla.splu`` (any alias)."""
    aliases: dict[str, str] = {}
    hits = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] in SOLVER_PACKAGES:
                    hits.append((node.lineno, f"import {a.name}"))
                if a.asname:
                    aliases[a.asname] = a.name
                else:
                    aliases[a.name.split(".")[0]] = a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] in SOLVER_PACKAGES:
                hits.append((node.lineno, f"from {node.module} import ..."))
            for a in node.names:
                aliases[a.asname or a.name] = f"{node.module}.{a.name}"
                if node.module == SPARSE_LINALG and (a.name in SCIPY_SOLVERS or a.name == "*"):
                    hits.append((node.lineno, f"from {SPARSE_LINALG} import {a.name}"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in SCIPY_SOLVERS \
                and _dotted(node.value, aliases) == SPARSE_LINALG:
            hits.append((node.lineno, f"{ast.unparse(node)}"))
    return sorted(hits)


def solver_violations(files: dict[str, str]) -> list[str]:
    """``path:line: text`` for each scipy solver call in ``files`` (path relative to ROOT -> source) outside
    ``SOLVERS_HOME`` and ``SOLVER_EXEMPT``."""
    out = []
    for rel, text in sorted(files.items()):
        if rel.startswith(SOLVERS_HOME) or rel in SOLVER_EXEMPT:
            continue
        out += [f"{rel}:{line}: {what}" for line, what in direct_solver_calls(ast.parse(text))]
    return out


def test_solver_checker_finds_planted_calls():
    """The checker on made-up sources: every spelling of a scipy solver call is caught outside the home."""
    planted = textwrap.dedent("""
        import scipy.sparse.linalg as spla
        import scipy.sparse.linalg
        import scipy.sparse as sp
        from scipy.sparse import linalg as la
        from scipy.sparse.linalg import splu, LinearOperator
        from scipy.sparse.linalg import eigsh as eigen
        def f(A, b):
            lu = spla.splu(A)
            x = scipy.sparse.linalg.spsolve(A, b)
            w = sp.linalg.eigs(A)
            y = la.gmres(A, b)
            op = spla.LinearOperator(A.shape, matvec=lu.solve)
            return lu.solve(b), np.linalg.solve(A, b)
        """)
    assert direct_solver_calls(ast.parse(planted)) == [
        (6, "from scipy.sparse.linalg import splu"), (7, "from scipy.sparse.linalg import eigsh"),
        (9, "spla.splu"), (10, "scipy.sparse.linalg.spsolve"), (11, "sp.linalg.eigs"), (12, "la.gmres")]
    assert direct_solver_calls(ast.parse("def f(A):\n    return spla.bicgstab(A)\n")) == [(2, "spla.bicgstab")]
    assert direct_solver_calls(ast.parse("import numpy.linalg as la\nla.eigs = 1\nx.splu(A)\n")) == []
    assert direct_solver_calls(ast.parse("from scipy.sparse.linalg import *\nimport pypardiso\n"
                                         "from pypardiso import spsolve\nx = spla.cg(A, b)\n")) == [
        (1, "from scipy.sparse.linalg import *"), (2, "import pypardiso"), (3, "from pypardiso import ..."),
        (4, "spla.cg")]
    files = {"ehdflow/flow/steady.py": planted, SOLVERS_HOME + "sparse.py": planted,
             "ehdflow/numerics/multigrid.py": planted}
    bad = solver_violations(files)
    # the home is exempt; every other module is not (the multigrid's coarse LU goes through sparse.lu too)
    assert len(bad) == 12 and not any(v.startswith(SOLVERS_HOME) for v in bad), bad


def test_scipy_solvers_are_called_only_in_numerics_solvers():
    """One home for each solver concept: a sparse direct, incomplete-LU, Krylov or eigen solve of scipy is
    called only in ehdflow/numerics/solvers/ (besides the two exempt numerics modules); the rest go through
    its registry (solvers/sparse.py), eigen.py, newton.py, bdf.py."""
    files = {str(path.relative_to(ROOT)): path.read_text(encoding="utf-8") for path in FILES.values()}
    bad = solver_violations(files)
    assert not bad, (f"{len(bad)} direct call(s) of scipy.sparse.linalg solvers outside {SOLVERS_HOME} (use "
                     f"ehdflow.numerics.solvers: sparse.py for LU/GMRES, eigen.py for eigenvalues; exempt only: "
                     f"{', '.join(SOLVER_EXEMPT)}):\n  " + "\n  ".join(bad))


# -- no cross-package private calls ----------------------------------------------------------------------------

def package_of(module: str) -> str:
    """The top-level package a module belongs to: ``ehdflow.coupled.pair`` -> ``ehdflow.coupled``; ``rom.x``
    -> ``rom``; ``ehdflow`` (the facade) and ``ehdflow.api`` are their own."""
    parts = module.split(".")
    return parts[0] if parts[0] != "ehdflow" else ".".join(parts[:2])


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def private_definitions(tree: ast.AST) -> set[str]:
    """Private names a module defines: functions, classes, methods, module and class attributes, and
    attributes assigned on ``self``/``cls``."""
    names = set()
    body_targets = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        if isinstance(node, (ast.Module, ast.ClassDef)):
            for stmt in node.body:
                if isinstance(stmt, ast.Assign):
                    body_targets += stmt.targets
                elif isinstance(stmt, (ast.AnnAssign, ast.AugAssign)):
                    body_targets.append(stmt.target)
        if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) \
                and isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
            names.add(node.attr)
    for t in body_targets:
        for n in ast.walk(t):
            if isinstance(n, ast.Name):
                names.add(n.id)
    return {n for n in names if _private(n)}


def private_callables(tree: ast.AST) -> set[str]:
    """Private functions, methods and classes a module defines (``def``/``class``; no attributes)."""
    return {node.name for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and _private(node.name)}


#: marks a use that is called, ``x._name(...)``: judged against the packages' private callables
CALLED = "called"


def private_uses(tree: ast.AST, module: str, is_pkg: bool = False) -> list[tuple[int, str, str, str | None]]:
    """(line, name, text, package imported from, or None, or ``CALLED`` for ``x._name(...)``) of each
    ``x._name`` (x not self/cls) and each ``from M import _name`` in ``tree``."""
    uses = []
    called = {id(node.func) for node in ast.walk(tree) if isinstance(node, ast.Call)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr) and not (
                isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
            uses.append((node.lineno, node.attr, ast.unparse(node), CALLED if id(node) in called else None))
        elif isinstance(node, ast.ImportFrom):
            base = _absolute_from(module, is_pkg, node)
            if _ours(base):
                uses += [(node.lineno, a.name, f"from {base} import {a.name}", package_of(base))
                         for a in node.names if _private(a.name)]
    return uses


def private_violations(definitions: dict[str, set[str]],
                       uses: dict[str, tuple[str, list[tuple[int, str, str, str | None]]]],
                       callables: dict[str, set[str]] | None = None) -> list[str]:
    """``definitions``: package -> private names defined in it; ``uses``: module -> (path, private_uses);
    ``callables``: package -> its private functions, methods and classes. A use in package P of a name that
    P does not define but another package Q does is a violation; a call ``x._name(...)`` is judged on the
    callables alone (P assigning ``self._name = …`` does not make another package's method its own)."""
    out = []
    for module, (path, found) in sorted(uses.items()):
        P = package_of(module)
        for line, name, text, source in found:
            if source == CALLED and callables is not None:
                if name in callables.get(P, set()):
                    continue
                homes = sorted(Q for Q, defs in callables.items() if Q != P and name in defs)
                if homes:
                    out.append(f"{path}:{line}: {text}  [{P} calls a private method of {', '.join(homes)}]")
                continue
            source = None if source == CALLED else source
            if name in definitions.get(P, set()):
                continue
            homes = ([source] if source is not None and source != P and name in definitions.get(source, ())
                     else [] if source is not None
                     else sorted(Q for Q, defs in definitions.items() if Q != P and name in defs))
            if homes:
                out.append(f"{path}:{line}: {text}  [{P} uses a private name of {', '.join(homes)}]")
    return out


def test_private_checker_finds_planted_calls():
    """The checker on made-up sources: another package's private method or import is caught; self/cls, the
    package's own private names and names no package of ours defines are not."""
    electric = ast.parse(textwrap.dedent("""
        _TABLE = {}
        class Model:
            _cache = None
            def _system(self, problem):
                self._lu = None
        def _helper():
            pass
        """))
    coupled = ast.parse(textwrap.dedent("""
        from ehdflow.electric.space_charge import _helper, solve
        from ..electric import _TABLE
        from .linear import _own
        def _own():
            pass
        class Pair:
            def step(self, model):
                ch = model._system(self.problem)
                self._system = ch
                other._own()
                model._lu.solve(cls._cache)
                return np.linalg._umath_linalg, x._own
        """))
    definitions = {"ehdflow.electric": private_definitions(electric), "ehdflow.coupled": private_definitions(coupled)}
    assert definitions == {"ehdflow.electric": {"_TABLE", "_cache", "_system", "_lu", "_helper"},
                           "ehdflow.coupled": {"_own", "_system"}}
    callables = {"ehdflow.electric": private_callables(electric), "ehdflow.coupled": private_callables(coupled)}
    assert callables == {"ehdflow.electric": {"_system", "_helper"}, "ehdflow.coupled": {"_own"}}
    uses = {"ehdflow.coupled.pair": ("ehdflow/coupled/pair.py", private_uses(coupled, "ehdflow.coupled.pair"))}
    # ``model._system(...)`` calls electric's private method although coupled assigns ``self._system``: caught
    assert private_violations(definitions, uses, callables) == [
        "ehdflow/coupled/pair.py:2: from ehdflow.electric.space_charge import _helper  "
        "[ehdflow.coupled uses a private name of ehdflow.electric]",
        "ehdflow/coupled/pair.py:3: from ehdflow.electric import _TABLE  "
        "[ehdflow.coupled uses a private name of ehdflow.electric]",
        "ehdflow/coupled/pair.py:9: model._system  "
        "[ehdflow.coupled calls a private method of ehdflow.electric]",
        "ehdflow/coupled/pair.py:12: model._lu  [ehdflow.coupled uses a private name of ehdflow.electric]"]


def test_no_cross_package_private_calls():
    """A module does not reach into another package's private names (``x._name`` or ``from … import _name``
    where only another top-level package defines ``_name``): make the name public there, or move the code."""
    trees = {m: ast.parse(p.read_text(encoding="utf-8"), filename=str(p)) for m, p in FILES.items()}
    definitions: dict[str, set[str]] = defaultdict(set)
    callables: dict[str, set[str]] = defaultdict(set)
    for m, tree in trees.items():
        definitions[package_of(m)] |= private_definitions(tree)
        callables[package_of(m)] |= private_callables(tree)
    uses = {m: (str(FILES[m].relative_to(ROOT)), private_uses(tree, m, is_package(m))) for m, tree in trees.items()}
    bad = private_violations(definitions, uses, callables)
    assert not bad, (f"{len(bad)} use(s) of another package's private name (make it public in its package, "
                     f"e.g. a protocol method, or move the caller):\n  " + "\n  ".join(bad))


# -- what importing actually loads (fresh interpreter) ---------------------------------------------------------

_PROBE = textwrap.dedent("""
    import json, sys, traceback
    from importlib.abc import MetaPathFinder

    ROOT, HEAVY = sys.argv[1], json.loads(sys.argv[2])
    first = {}

    class Spy(MetaPathFinder):
        # records who first imports a watched module; finds nothing itself
        def find_spec(self, name, path=None, target=None):
            if any(name == h or name.startswith(h + ".") for h in HEAVY) and name not in first:
                frames = [f"{f.filename[len(ROOT) + 1:]}:{f.lineno}" for f in traceback.extract_stack()
                          if f.filename.startswith(ROOT + "/")]
                first[name] = " <- ".join(list(reversed(frames)) + ["the -c code"])
            return None

    sys.meta_path.insert(0, Spy())
    exec(sys.argv[3])
    print(json.dumps({
        "loaded": sorted(m for m in sys.modules if any(m == h or m.startswith(h + ".") for h in HEAVY)),
        "first": first,
        "ehdflow": sorted(m for m in sys.modules if m == "ehdflow" or m.startswith("ehdflow.")),
    }))
""")


def probe(code: str, watched=HEAVY) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    env.setdefault("MPLBACKEND", "Agg")
    proc = subprocess.run([sys.executable, "-c", _PROBE, str(ROOT), json.dumps(list(watched)), code], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"probe {code!r} failed:\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _loaded_report(result: dict) -> str:
    tops = sorted({h for h in HEAVY for m in result["loaded"] if m == h or m.startswith(h + ".")})
    lines = []
    for h in tops:
        who = next((chain for name, chain in sorted(result["first"].items())
                    if name == h or name.startswith(h + ".")), "?")
        lines.append(f"{h}  (first imported at {who})")
    return "\n  ".join(lines)


@pytest.mark.parametrize("code", [
    f"import ehdflow.config; ehdflow.config.load_case({CASE_FILE!r})",
    f"import ehdflow; ehdflow.load_case({CASE_FILE!r})",
], ids=["config.load_case", "facade.load_case"])
def test_reading_a_case_loads_no_solver(code):
    """Reading a case file loads no numba, scipy.sparse, matplotlib, meshio or solver package."""
    result = probe(code)
    assert not result["loaded"], (f"`{code}` loaded modules it must not (import chain: innermost "
                                  f"file:line first):\n  " + _loaded_report(result))


def test_import_ehdflow_loads_only_layer_0():
    """`import ehdflow` loads no numba and no ehdflow module beyond the facade and layer 0."""
    result = probe("import ehdflow")
    allowed = {FACADE} | {m for m in MODULES if layer(m) == 0 and m != FACADE}
    extra = sorted(set(result["ehdflow"]) - allowed)
    numba = [m for m in result["loaded"] if m == "numba" or m.startswith("numba.")]
    assert not numba, "`import ehdflow` loaded numba:\n  " + _loaded_report(result)
    assert not extra, ("`import ehdflow` loaded more than layer 0 (the facade must load these lazily):\n  "
                       + "\n  ".join(extra))
