"""Issue 40.4: a clean graph. The package's own imports, at module level and inside functions alike, form no
circle between modules and no arrow back up between its parts (a part: a top-level module or subpackage of
solvers, e.g. ensemble, report, mobility): a part that imports one which imports it back is a circle one
floor up."""
from __future__ import annotations

import ast
import functools
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "solvers"


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


@functools.lru_cache(maxsize=1)
def imports() -> dict[str, set[str]]:
    """{module: the solvers modules it imports}, every import statement counted wherever it stands."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(module, is_package, node)
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            for t in targets:
                while t and t not in modules:  # solvers.x.y where y is a name in module solvers.x
                    t = t.rpartition(".")[0]
                if t.startswith("solvers") and t != module:
                    graph[module].add(t)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one member (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _part(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) > 1 else module


def test_no_import_circle_between_modules():
    graph = imports()
    assert len(graph) > 50 and sum(map(len, graph.values())) > 100  # the package was read
    assert _cycles(graph) == []


def test_no_arrow_back_up_between_the_packages_parts():
    graph = imports()
    parts: dict[str, set[str]] = {}
    for module, targets in graph.items():
        if module == "solvers":  # the package's face imports its parts to re-export them
            continue
        parts.setdefault(_part(module), set()).update(
            _part(t) for t in targets if _part(t) != _part(module) and t != "solvers")
    assert _cycles(parts) == []


def test_the_graph_reader_sees_both_kinds_of_arrow():
    """The reader must count an import inside a function and resolve a relative one, or the tests above
    could pass on a graph it never saw."""
    graph = imports()
    assert "solvers.ensemble.store" in graph["solvers.ensemble.status"]  # module level, relative
    assert "solvers.ensemble.store_settings" in graph["solvers.ensemble.executors"]  # inside a function
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": set()}) == [["a", "b"]]


DEFERRED = {("solvers.mobility", "solvers.mobility.cuda"),  # the CUDA sums need numba-cuda and a GPU
            # the conformance suite needs hypothesis and the dense references: not at every command's start,
            # nor at every pytest start (the plugin is loaded by pytest11 wherever the package is installed)
            ("solvers.cli_check", "solvers.testing"), ("solvers.testing.plugin", "solvers.testing")}


def test_own_imports_stand_at_module_level_but_where_a_dependency_is_deferred():
    """An import of one of the package's own modules inside a function hides an arrow of the graph; with no
    circle left, the only reason for one is to defer an optional dependency (said beside it)."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    inside = set()
    for module, path in modules.items():
        for fn in ast.walk(ast.parse(path.read_text())):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for node in ast.walk(fn):
                    if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("solvers")):
                        inside.add((module, _resolve(module, path.name == "__init__.py", node)))
    assert inside == DEFERRED


MAX_MODULE_LINES = 400  # issue 40: a module longer than this is doing more than one job; split it by job


def test_no_module_is_over_the_line_limit():
    long = {str(p.relative_to(PACKAGE)): n for p in sorted(PACKAGE.rglob("*.py"))
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"
