"""No import cycle between pidac's modules (issue 20, point 5).

The graph is read from the source with ``ast``: an edge a → b for every ``import b`` /
``from b import x`` / ``from . import b`` in module a, at the top or inside a function (a lazy
import is an edge too), relative imports resolved; ``if TYPE_CHECKING:`` blocks are not run and
give no edge. ``from p import x`` is an edge to the package p's ``__init__`` and, if x is a
submodule, to p.x. Any strongly connected set of two or more modules is a cycle.
"""
from __future__ import annotations

import ast
import textwrap
from pathlib import Path

import pidac

ROOT = Path(pidac.__file__).resolve().parent


def _modules(root: Path) -> dict[str, tuple[Path, bool]]:
    out = {}
    for p in sorted(root.rglob("*.py")):
        parts = list(p.relative_to(root.parent).with_suffix("").parts)
        pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if pkg else parts)] = (p, pkg)
    return out


def _type_checking_nodes(tree) -> set[int]:
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            t = node.test
            if (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
                    isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"):
                for n in node.body:
                    skip.update(id(m) for m in ast.walk(n))
    return skip


def import_graph(root: Path) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (module docstring)."""
    mods = _modules(root)
    graph = {}
    for name, (path, is_pkg) in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        skip = _type_checking_nodes(tree)
        here = name if is_pkg else name.rpartition(".")[0]
        out = set()
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            if isinstance(node, ast.Import):
                out.update(a.name for a in node.names if a.name in mods)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here.split(".")[:len(here.split(".")) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if target in mods:
                    out.add(target)
                out.update(f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in mods)
        out.discard(name)
        graph[name] = out
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected sets of two or more modules (Tarjan's algorithm, iterative)."""
    index, low, on, stack, found = {}, {}, set(), [], []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return found


def test_pidac_has_no_import_cycle():
    graph = import_graph(ROOT)
    assert len(graph) > 100 and "pidac.control.controller" in graph
    assert "pidac.sim.controller_inputs" in graph["pidac.control.controller"]    # a lazy edge is seen
    assert cycles(graph) == []


def test_the_checker_finds_cycles_of_every_import_form(tmp_path):
    pkg = tmp_path / "fake"
    (pkg / "sub").mkdir(parents=True)
    files = {
        "__init__.py": "",
        "a.py": "from .sub import b\n",                                  # a → sub.b
        "sub/__init__.py": "",
        "sub/b.py": "def f():\n    from ..c import g\n",               # lazy: sub.b → c
        "c.py": "import fake.a\ng = 1\n",                                # absolute: c → a
        "d.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from . import e\n",
        "e.py": "from . import d\n",                                     # d → e only when type checking
    }
    for name, text in files.items():
        (pkg / name).write_text(textwrap.dedent(text))
    graph = import_graph(pkg)
    assert graph["fake.a"] == {"fake.sub", "fake.sub.b"} and graph["fake.sub.b"] == {"fake.c"}
    assert cycles(graph) == [["fake.a", "fake.c", "fake.sub.b"]]
    (pkg / "c.py").write_text("g = 1\n")
    assert cycles(import_graph(pkg)) == []


def test_from_scenario_finds_the_baselines_whatever_is_imported_first():
    """Controller.from_scenario builds the subclass registered for a kind (the loop it replaced
    imported law_controller from controller); a fresh interpreter that imports only
    pidac.control.controller gets a LawController for a baseline and a Controller for PID-DAC."""
    import subprocess
    import sys
    code = ("from pidac.control.controller import Controller\n"
            "print(type(Controller.from_scenario('compare-tdc')).__name__,"
            " type(Controller.from_scenario('fig7-pidac-vertical')).__name__)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["LawController", "Controller"]
