"""The package's shape (DESIGN.md): stage packages in one direction, no import cycles.

The graph is read from the source (``ast``), so lazy imports inside functions count too.
Run ``python -m pytest tests/test_architecture.py -q`` to check it alone.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "twin"

#: Packages from the bottom up: a package may import only those listed before it.
#: The first entry is the foundation (errors, fileio, backend, allocator, data, the
#: version).
LAYERS = [
    {"__init__", "errors", "fileio", "backend", "allocator", "data"},
    {"scene"},
    {"structure"},
    {"optics"},
    {"render"},
    {"tracking"},
    {"analysis"},
    {"traffic"},
    {"validate"},
    {"plan"},
    {"report"},
    {"jobs"},
    {"dataset", "sweep"},
    {"cli"},
    {"__main__"},
]
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}
FOUNDATION = LAYERS[0]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, module: str, modules: set[str]) -> set[str]:
    """The twin modules ``path`` imports (at top level or inside functions)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "twin"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative import
                base = module.split(".")[: len(module.split(".")) - node.level + is_pkg]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            if name.split(".")[0] != "twin":
                continue
            subs = {f"{name}.{a.name}" for a in node.names} & modules
            # `from twin.x import module` imports that module; `from twin.x import name`, x
            out |= subs if len(subs) == len(node.names) else {name, *subs}
    return out


def _graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for p in ROOT.rglob("*.py")}
    graph = {}
    for mod, path in files.items():
        graph[mod] = {m for m in _imports(path, mod, set(files)) if m in files and m != mod}
    return graph


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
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
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_checker_finds_a_cycle_and_an_upward_import():
    """The checks below can fail: a planted cycle is found, a planted upward edge ranked."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert RANK[_package("twin.scene.models")] < RANK[_package("twin.optics.view")]


def test_every_package_has_a_layer():
    packages = {_package(m) for m in _graph()}
    assert packages <= set(RANK), f"packages without a layer: {packages - set(RANK)}"


def test_top_level_holds_only_packages_and_the_foundation():
    loose = {p.stem for p in ROOT.glob("*.py")} - {"__init__", "__main__"}
    assert loose == {"errors", "fileio", "backend", "allocator"}


def test_no_import_cycle():
    assert _cycles(_graph()) == []


def test_no_upward_or_sideways_import():
    bad = []
    for mod, deps in _graph().items():
        src = _package(mod)
        for dep in deps:
            dst = _package(dep)
            if dst == src or (src in FOUNDATION and dst in FOUNDATION):
                continue
            if RANK[dst] >= RANK[src]:
                bad.append(f"{mod} -> {dep}")
    assert bad == [], "\n".join(sorted(bad))


def test_scene_imports_only_the_foundation():
    deps = {_package(d) for m, ds in _graph().items() if _package(m) == "scene" for d in ds}
    assert deps - {"scene"} <= {"data", "errors", "fileio"}


#: The longest function a reader should have to hold in their head (lines, docstring in).
MAX_FUNCTION_LINES = 80


def test_no_function_over_80_lines():
    long = []
    for path in ROOT.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                doc = node.body[0]  # a docstring is documentation, not code: not counted
                if isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant):
                    n -= doc.end_lineno - doc.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT.parent)}:{node.lineno} {node.name} {n}")
    assert long == []


def test_no_closure_state_backend_switch_or_bare_catch_all():
    """``nonlocal`` state, ``matplotlib.use`` in a library function and ``except
    Exception`` are gone; the catch-alls left say why on their line: a sweep case's
    failure is its result, and pyuff (the UFF reader) raises bare ``Exception`` on a
    malformed file."""
    found = []
    for path in ROOT.rglob("*.py"):
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            code = line.split("#")[0]
            if "nonlocal " in code or "matplotlib.use(" in code:
                found.append(f"{path.name}:{i}")
            allowed = "result to record" in line or "pyuff raises bare Exception" in line
            if "except Exception" in code and not allowed:
                found.append(f"{path.name}:{i}")
    assert found == []
