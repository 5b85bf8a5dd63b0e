"""The package layout: every module imports, no import cycles, the CLI on top.

The import graph is read from the source (every ``import`` statement, at module
level or inside a function, so a function-level import cannot hide a cycle) and
its strongly connected components are computed by Tarjan's algorithm; a
component with more than one module, or a module importing itself, is a cycle.
"""

from __future__ import annotations

import ast
import importlib
import io
import math
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the source folder of each top-level package (pyproject.toml's package-dir)
PACKAGE_DIRS = {"cagegrasp": ROOT / "cagegrasp", "cagegrasp.design": ROOT / "design",
                "cagegrasp.kinematics": ROOT / "kinematics", "cagegrasp.optimize": ROOT / "optimize"}


def _modules() -> dict[str, Path]:
    """Every module of the distribution: dotted name -> file."""
    out = {}
    for pkg, folder in PACKAGE_DIRS.items():
        for f in folder.rglob("*.py"):
            rel = f.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out[".".join([pkg, *parts])] = f
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The project modules ``name`` imports (anywhere in its source)."""
    is_pkg = path.name == "__init__.py"
    here = name if is_pkg else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = here.split(".")
                anchor = anchor[:len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base
                       for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in MODULES}
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of size > 1, or with a self-loop."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph[v]:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_cycle_finder_finds_a_planted_cycle():
    """The walk is able to fail: a graph with a known cycle is reported, a chain is not."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    assert _cycles({"a": {"a"}}) == [["a"]]


def test_graph_sees_function_level_imports():
    """``cagegrasp.cli.core`` imports the exact check inside a function; the graph has the edge."""
    assert "cagegrasp.kinematics.exact" in GRAPH["cagegrasp.cli.core"]


def test_no_import_cycles():
    assert _cycles(GRAPH) == []


#: entry points above the CLI (``python -m cagegrasp`` runs it): not below it
ENTRY_POINTS = ("cagegrasp.__main__",)


def test_nothing_below_the_cli_imports_it():
    offenders = sorted(m for m, deps in GRAPH.items() if not m.startswith("cagegrasp.cli")
                       and m not in ENTRY_POINTS
                       and any(d == "cagegrasp.cli" or d.startswith("cagegrasp.cli.") for d in deps))
    assert offenders == []


#: modules of the cagegrasp/ folder that every layer may use: not part of the studies layer
FOUNDATION = ("exceptions", "tolerances", "units")
#: the rooms of cagegrasp/ (docs/architecture.md): the foundation's modules and these packages
ROOMS = ("cli", "sim", "studies")


def _in(room: str) -> set[str]:
    return {m for m in MODULES if m == f"cagegrasp.{room}" or m.startswith(f"cagegrasp.{room}.")}


def test_the_cagegrasp_folder_holds_the_foundation_and_the_rooms():
    top = {m.split(".")[1] for m in MODULES if m.startswith("cagegrasp.") and m.count(".") >= 1}
    assert top - {"design", "kinematics", "optimize"} == set(FOUNDATION) | set(ROOMS) | {"__main__"}


def test_library_does_not_import_the_studies_layer():
    """design, kinematics and optimize import only each other and the foundation modules:
    neither the studies nor the physics check."""
    above = _in("studies") | _in("sim") | _in("cli")
    lib = [m for m in MODULES if m.split(".")[1:2] and m.split(".")[1] in ("design", "kinematics", "optimize")]
    offenders = sorted((m, d) for m in lib for d in GRAPH[m] if d in above)
    assert offenders == []


def test_sim_imports_nothing_from_the_studies():
    offenders = sorted((m, d) for m in _in("sim") for d in GRAPH[m] if d in _in("studies"))
    assert offenders == []


def _top_level_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.add(node.module.split(".")[0])
    return out


def test_mujoco_is_optional():
    """MuJoCo (the ``sim`` extra) is imported inside functions only: every module imports
    without it, and a command that does not simulate never loads it."""
    assert sorted(m for m, path in MODULES.items() if "mujoco" in _top_level_imports(path)) == []


def test_foundation_imports_no_other_project_module():
    assert {m: GRAPH[f"cagegrasp.{m}"] for m in FOUNDATION} == {m: set() for m in FOUNDATION}


@pytest.mark.parametrize("name", sorted(n for n in MODULES if not n.endswith("__main__")))
def test_every_module_imports(name):
    importlib.import_module(name)


def test_module_map_lists_the_tree():
    """docs/architecture.md's module map names every module of the distribution once, and only those."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    section = text[text.index("## Module map"):]
    rows = re.findall(r"^\| `([\w/]+\.py)` \|", section, re.M)  # in order, duplicates kept
    tree = {str(p.relative_to(ROOT)) for p in MODULES.values()
            if p.name not in ("__init__.py", "__main__.py")}
    twice = sorted({r for r in rows if rows.count(r) > 1})
    assert twice == [], f"rows listed more than once: {twice}"
    assert sorted(rows) == sorted(tree), (sorted(tree - set(rows)), sorted(set(rows) - tree))


def _private_imports(path: Path) -> list[str]:
    """``from cagegrasp... import _name`` anywhere in a module (function level too)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("cagegrasp"):
            found += [f"{node.module}.{a.name}" for a in node.names
                      if a.name.startswith("_") and not a.name.startswith("__")]
    return found


def test_private_import_finder_sees_one(tmp_path):
    planted = tmp_path / "m.py"
    planted.write_text("def f():\n    from cagegrasp.sim.simulation import _phase\n")
    assert _private_imports(planted) == ["cagegrasp.sim.simulation._phase"]


def test_no_private_names_cross_modules():
    """A module's ``_names`` are its own: no other module of the library imports one (the
    tests may, to test them)."""
    bad = {name: _private_imports(path) for name, path in MODULES.items()}
    assert not {k: v for k, v in bad.items() if v}


# ------------------------------------------------------------------ tolerances and annotations
#: the library's modules under the house rules (path relative to the repository)
LIBRARY = {str(p.relative_to(ROOT)): p for p in MODULES.values()}

#: a name that says "tolerance" (a keyword argument, a parameter's default, an assignment)
_TOL_NAME = re.compile(r"^[ar]?tol(erance)?$|^eps$|_(tol|tolerance|eps)$|^(tol|eps)_", re.I)
#: the same-line justification of a literal tolerance kept in place
_TOL_OK = re.compile(r"#.*\btol-ok:\s*\S")


def _tolerance_literals(path: Path) -> list[tuple[int, str]]:
    """``(line, literal)`` of every tolerance-like literal of a module without ``# tol-ok:``:
    a number with a negative exponent (``1e-9``; strings and comments are not numbers), a
    float of magnitude below 0.1 in a comparison (``< 0.02``), and a float given to a name
    that says tolerance (``tol=0.25``, ``eps: float = 1e-3``, ``GRID_TOLERANCE = 0.05``)."""
    src = path.read_text(encoding="utf-8")
    lines = src.splitlines()
    found = set()
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.NUMBER and re.search(r"[eE]-", tok.string):
            found.add((tok.start[0], tok.string))

    def floats(node, small):
        """Small floats anywhere in a comparison; a name's value only if it is a float literal."""
        if not small:
            node = node.operand if isinstance(node, ast.UnaryOp) else node
            nodes = [node] if isinstance(node, ast.Constant) else []
        else:
            nodes = ast.walk(node)
        return [(n.lineno, ast.get_source_segment(src, n)) for n in nodes
                if isinstance(n, ast.Constant) and type(n.value) is float
                and 0.0 < abs(n.value) < (0.1 if small else math.inf)]

    for node in ast.walk(ast.parse(src, str(path))):
        if isinstance(node, ast.Compare):
            for side in (node.left, *node.comparators):
                found.update(floats(side, small=True))
        elif isinstance(node, ast.keyword) and node.arg and _TOL_NAME.search(node.arg):
            found.update(floats(node.value, small=False))
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if node.value is not None and any(isinstance(t, ast.Name) and _TOL_NAME.search(t.id)
                                              for t in targets):
                found.update(floats(node.value, small=False))
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            a = node.args
            pos = a.posonlyargs + a.args
            pairs = list(zip(pos[len(pos) - len(a.defaults):], a.defaults))
            pairs += [(k, d) for k, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
            for arg, default in pairs:
                if _TOL_NAME.search(arg.arg):
                    found.update(floats(default, small=False))
    return sorted((line, text) for line, text in found if not _TOL_OK.search(lines[line - 1]))


def _unannotated(path: Path) -> list[str]:
    """The public functions of a module (module level, and the public methods of its public
    classes) with a parameter (but ``self``/``cls``) or the return not annotated."""
    out = []

    def check(fn, owner):
        a = fn.args
        args = a.posonlyargs + a.args + a.kwonlyargs + [x for x in (a.vararg, a.kwarg) if x]
        static = any(isinstance(d, ast.Name) and d.id == "staticmethod" for d in fn.decorator_list)
        if owner and not static and args and args[0].arg in ("self", "cls"):
            args = args[1:]
        missing = [x.arg for x in args if x.annotation is None] + (["return"] if fn.returns is None else [])
        if missing:
            out.append(f"{owner}{fn.name}({', '.join(missing)})")

    funcs = (ast.FunctionDef, ast.AsyncFunctionDef)
    for node in ast.parse(path.read_text(encoding="utf-8"), str(path)).body:
        if isinstance(node, funcs) and not node.name.startswith("_"):
            check(node, "")
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for sub in node.body:
                if isinstance(sub, funcs) and not sub.name.startswith("_"):
                    check(sub, f"{node.name}.")
    return out


def test_tolerance_finder_sees_a_planted_literal(tmp_path):
    planted = tmp_path / "m.py"
    planted.write_text('"""Docstring: 1e-9 in prose is no literal."""\n'
                       "x = 1.0  # nor is 1e-9 in a comment\n"
                       "def f(a, tol=0.25, *, eps: float = 2.0):\n"
                       "    if a < 0.02 or a > 1e-7:\n"
                       "        return a + 1e-6  # tol-ok: a documented reason\n"
                       "    b = 0.5 if a < 0.5 else 3e-3\n"
                       "    GRID_TOLERANCE = 0.05\n"
                       "    return g(a, atol=0.1, step=0.01, limit=1e2)\n")
    assert _tolerance_literals(planted) == [(3, "0.25"), (3, "2.0"), (4, "0.02"), (4, "1e-7"),
                                            (6, "3e-3"), (7, "0.05"), (8, "0.1")]


def test_no_literal_tolerance_outside_the_tolerances_module():
    """A numerical tolerance of the library is a named constant of cagegrasp/tolerances.py
    (with its meaning, unit and reason), or justified on its line with ``# tol-ok: <reason>``."""
    bad = {f: _tolerance_literals(p) for f, p in sorted(LIBRARY.items())
           if f != "cagegrasp/tolerances.py"}
    assert not {f: v for f, v in bad.items() if v}


def test_annotation_finder_sees_a_missing_one(tmp_path):
    planted = tmp_path / "m.py"
    planted.write_text("class A:\n"
                       "    def m(self, x: int) -> int: ...\n"
                       "    def n(self, y): ...\n"
                       "    @staticmethod\n"
                       "    def s(self: int) -> None: ...\n"
                       "    def _p(self, z): ...\n"
                       "class _B:\n"
                       "    def m(self, x): ...\n"
                       "def f(a: int, *args, k: str = '', **kw: int): ...\n"
                       "def _g(a): ...\n")
    assert _unannotated(planted) == ["A.n(y, return)", "f(args, return)"]


def test_every_public_function_is_annotated():
    """Every parameter (but self/cls) and the return of every public function and public
    method of a public class of the library and the cagegrasp package is annotated."""
    bad = {f: _unannotated(p) for f, p in sorted(LIBRARY.items())}
    assert not {f: v for f, v in bad.items() if v}


