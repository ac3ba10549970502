"""The import-layer contract: each package imports only the layers below it.

Layers (low to high): errors, spatial, table -> _toml, _checks -> model, trajectory ->
mechanisms | solver -> dynamics -> sim -> io | report -> studies -> cli and the package root ->
__main__ (python -m pkmdyn).
Siblings on one layer (mechanisms and solver; io and report) do not import each other. Checked
on the source (every import statement, including those inside functions), so a violation fails
CI.

And no import cycle, not even inside one layer: the module graph of the same statements has no
strongly connected component of more than one module (an import inside a function only hides a
cycle; hoisted to module level it fails with "partially initialized module").
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "pkmdyn"
LAYER = {
    "errors": 0,
    "_version": 0,
    "_jit": 0,
    "_toml": 0.5,  # reads TOML files; imports errors only
    "_checks": 0.5,  # the API edge's argument checks; imports errors only
    "_linalg": 0.5,  # dense LU and condition estimate of the kernels; imports _jit only
    "spatial": 0,
    "table": 0,
    "model": 1,
    "trajectory": 1,
    "mechanisms": 2,
    "solver": 2,
    "dynamics": 3,
    "sim": 4,
    "io": 5,
    "report": 5,
    "studies": 6,
    "cli": 7,
    "__init__": 7,
    "__main__": 8,  # python -m pkmdyn: runs the cli
}


def _top(path: Path, root: Path = SRC) -> str:
    rel = path.relative_to(root)
    return rel.parts[0].removesuffix(".py")


def _imports(path: Path, root: Path = SRC):
    tree = ast.parse(path.read_text())
    pkg = path.relative_to(root).parent.parts
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - node.level + 1]
                target = (*base, *node.module.split(".")) if node.module else base
                if target:
                    yield node.lineno, target[0]
                else:  # "from . import x" at the top: x is a package or module of the root
                    for a in node.names:
                        yield node.lineno, a.name
            elif node.module and node.module.split(".")[0] == "pkmdyn":
                parts = node.module.split(".")
                yield node.lineno, parts[1] if len(parts) > 1 else "__init__"
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "pkmdyn":
                    yield node.lineno, parts[1] if len(parts) > 1 else "__init__"


FILES = sorted(p for p in SRC.rglob("*.py"))


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_imports_only_go_down(path):
    me = _top(path)
    assert me in LAYER, f"{me}: package not in the layer table (add it to the contract)"
    for line, other in _imports(path):
        if other == me:
            continue
        assert other in LAYER, f"{path.name}:{line}: unknown package '{other}'"
        assert LAYER[other] < LAYER[me], (
            f"{path.relative_to(SRC)}:{line}: '{me}' (layer {LAYER[me]}) imports '{other}' "
            f"(layer {LAYER[other]}): imports must go to lower layers only"
        )


def test_contract_catches_a_violation(tmp_path):
    # a probe in a copy of the layout, never in src/ (other test processes hash src/ meanwhile)
    bad = tmp_path / "solver" / "_contract_probe.py"
    bad.parent.mkdir()
    bad.write_text("from ..mechanisms import mechanism_for\n")
    me = _top(bad, tmp_path)
    found = [o for _, o in _imports(bad, tmp_path)]
    assert me == "solver" and found == ["mechanisms"] and LAYER["mechanisms"] >= LAYER[me]


def test_solver_imports_no_mechanism():
    code = (
        "import sys, pkmdyn.solver; "
        "bad = [m for m in sys.modules if m.startswith(('pkmdyn.mechanisms', 'pkmdyn.io', "
        "'pkmdyn.report', 'pkmdyn.cli', 'pkmdyn.studies', 'pkmdyn.sim', 'pkmdyn.dynamics'))]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_numba_loads_on_first_use_only():
    # the compiled Solver and the compiled closed loop are behind lazy imports: importing the
    # packages (and the numpy entry points) does not import numba
    code = (
        "import sys, pkmdyn, pkmdyn.dynamics, pkmdyn.sim, pkmdyn.studies, pkmdyn.cli; "
        "from pkmdyn.dynamics import inverse_dynamics; from pkmdyn.sim import simulate; "
        "print(sorted(m for m in sys.modules if m.startswith('numba'))[:3]); "
        "sys.exit(1 if 'numba' in sys.modules else 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


# ---- no import cycles -------------------------------------------------------------------------


def _module(path: Path, root: Path = SRC) -> str:
    parts = (root.name, *path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _graph(root: Path = SRC) -> dict[str, dict[str, list[int]]]:
    """module -> {imported module: [lines]} over every pkmdyn import under ``root``, module
    level and inside functions. ``from P import x`` is an edge to the submodule P.x where that
    is a module, else to P (for a package: its ``__init__``, from which a name is taken).
    ``importlib.import_module`` calls (the root's lazy names, the mechanisms' folder discovery)
    are not statements and are not seen."""
    modules = {_module(p, root): p for p in sorted(root.rglob("*.py"))}
    graph: dict[str, dict[str, list[int]]] = {m: {} for m in modules}
    for me, path in modules.items():
        pkg = (me if path.name == "__init__.py" else me.rpartition(".")[0]).split(".")
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg[: len(pkg) - node.level + 1]
                    mod = ".".join(base + (node.module.split(".") if node.module else []))
                else:
                    mod = node.module or ""
                for a in node.names:
                    sub = f"{mod}.{a.name}"
                    targets.append(sub if sub in modules else mod)
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            for t in targets:
                if t.split(".")[0] == root.name:
                    graph[me].setdefault(t, []).append(node.lineno)
    return graph


def _cycles(graph: dict[str, dict[str, list[int]]]) -> list[list[str]]:
    """Strongly connected components of more than one module, or with a self-edge (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while not comp or comp[-1] != v:
                comp.append(stack.pop())
                on.discard(comp[-1])
            if len(comp) > 1 or v in graph.get(v, {}):
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def _describe(graph, comp) -> str:
    return "\n".join(
        f"    {a} -> {b} (line {', '.join(map(str, sorted(set(lines))))})"
        for a in comp
        for b, lines in sorted(graph[a].items())
        if b in comp
    )


def test_no_import_cycles():
    graph = _graph()
    unknown = sorted({t for edges in graph.values() for t in edges if t not in graph})
    assert not unknown, f"imports of modules that do not exist: {unknown}"
    assert sum(map(len, graph.values())) > 100  # the graph was read (a sanity floor)
    cycles = _cycles(graph)
    assert not cycles, (
        "import cycles (break them; an import inside a function only hides one):\n"
        + ("\n".join(f"  {' <-> '.join(c)}:\n{_describe(graph, c)}" for c in cycles))
    )


def test_cycle_check_catches_a_cycle(tmp_path):
    # p: a -> b at module level, b -> a inside a function; and p.__init__ -> b -> d -> p, the
    # last edge because d takes a name from the package. q: the package imports e, which takes
    # the submodule f from the package: an edge e -> f, not e -> q, so no cycle.
    files = {
        "__init__.py": "",
        "p/__init__.py": "from .b import g\n",
        "p/a.py": "from .b import g\n",
        "p/b.py": "def g():\n    from . import a\n    from pkmdyn.p.d import h\n",
        "p/c.py": "from . import a\n",
        "p/d.py": "from . import g as h\n",
        "q/__init__.py": "from .e import k\n",
        "q/e.py": "from . import f\n\nk = 1\n",
        "q/f.py": "",
    }
    root = tmp_path / "pkmdyn"
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    graph = _graph(root)
    assert graph["pkmdyn.p.b"] == {"pkmdyn.p.a": [2], "pkmdyn.p.d": [3]}
    assert graph["pkmdyn.q.e"] == {"pkmdyn.q.f": [1]}
    assert _cycles(graph) == [["pkmdyn.p", "pkmdyn.p.a", "pkmdyn.p.b", "pkmdyn.p.d"]]
    assert "pkmdyn.p.b -> pkmdyn.p.a (line 2)" in _describe(graph, _cycles(graph)[0])
    assert _cycles({"x": {"x": [1]}, "y": {"x": [1]}}) == [["x"]]
