"""No module of the package imports the package root (issue 20, part 3): each takes its
names from the module that owns them, so the modules form layers, not a circle held
together by imports inside functions."""

from __future__ import annotations

import ast
import pathlib

import tillvib

PACKAGE = pathlib.Path(tillvib.__file__).parent


def _submodules() -> set[str]:
    out = {p.stem for p in PACKAGE.glob("*.py")} | {p.name for p in PACKAGE.iterdir() if p.is_dir()}
    return out | {"_core"}


def test_no_module_imports_the_package_root():
    submodules = _submodules()
    found = []
    for path in PACKAGE.rglob("*.py"):
        if path == PACKAGE / "__init__.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            where = f"{path.relative_to(PACKAGE)}:{getattr(node, 'lineno', 0)}"
            if isinstance(node, ast.Import):
                found += [where for a in node.names if a.name == "tillvib"]
            elif isinstance(node, ast.ImportFrom) and node.module == "tillvib" and not node.level:
                found += [f"{where} {a.name}" for a in node.names if a.name not in submodules]
    assert not found, found


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(module: str, is_package: bool, node: ast.Import | ast.ImportFrom) -> list[str]:
    """The tillvib modules an import statement names (a ``from`` import of a submodule
    names the submodule)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "tillvib"]
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        source = ".".join([*base, *([node.module] if node.module else [])])
    else:
        source = node.module or ""
    if source.split(".")[0] != "tillvib":
        return []
    return [source, *(f"{source}.{a.name}" for a in node.names)]


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _module_level_imports(body: list[ast.stmt]) -> list[ast.Import | ast.ImportFrom]:
    """The imports a module runs when it is imported: its top level and the branches of
    its top-level ``if``/``try`` (not ``if TYPE_CHECKING:``, which never runs)."""
    out: list[ast.Import | ast.ImportFrom] = []
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            out.append(node)
        elif isinstance(node, ast.If) and not _is_type_checking(node):
            out += _module_level_imports(node.body) + _module_level_imports(node.orelse)
        elif isinstance(node, ast.Try):
            out += _module_level_imports(node.body + node.orelse + node.finalbody)
            for handler in node.handlers:
                out += _module_level_imports(handler.body)
    return out


def _graph() -> dict[str, set[str]]:
    """Each tillvib module's imports of other tillvib modules, as Python runs them:
    importing ``a.b.c`` runs the packages ``a.b`` and ``a`` first, so an import of a
    module is also an import of each package above it (but a module's own packages,
    already running when it is imported through them, are not counted)."""
    paths = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    modules = set(paths) | {"tillvib._core"}
    graph: dict[str, set[str]] = {}
    for name, path in paths.items():
        own = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
        if path.name == "__init__.py":
            own.add(name)
        edges: set[str] = set()
        tree = ast.parse(path.read_text())
        for node in _module_level_imports(tree.body):
            for target in _imported(name, path.name == "__init__.py", node):
                if target not in modules:
                    continue
                parts = target.split(".")
                chain = {".".join(parts[:i]) for i in range(1, len(parts) + 1)}
                edges |= {m for m in chain if m in modules and m not in own and m != name}
        graph[name] = edges
    return graph


def test_no_function_level_import_of_tillvib():
    """Imports inside functions only for optional dependencies (matplotlib, pandas,
    xarray, dask, tqdm, scipy): a tillvib module is imported at the top of the module
    that uses it, so the layers show in each file's first lines."""
    found = []
    for path in PACKAGE.rglob("*.py"):
        module = _module_name(path)
        for fn in ast.walk(ast.parse(path.read_text())):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                continue
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)) and (
                    (isinstance(node, ast.ImportFrom) and node.level)
                    or _imported(module, path.name == "__init__.py", node)
                ):
                    found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
            for node in ast.walk(fn):  # importlib.import_module("tillvib…") is one too
                if (
                    isinstance(node, ast.Call)
                    and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "import_module"
                    and node.args
                    and "tillvib" in ast.unparse(node.args[0])
                ):
                    found.append(f"{path.relative_to(PACKAGE)}:{node.lineno} import_module")
    assert not found, sorted(set(found))


def _cycles(graph: dict[str, set[str]]) -> list[str]:
    """Every cycle a depth-first walk of ``graph`` meets, as ``a -> b -> a``."""
    state: dict[str, int] = {}
    cycles: list[str] = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join([*stack[stack.index(nxt) :], nxt]))
            elif nxt not in state:
                visit(nxt, [*stack, nxt])
        state[node] = 2

    for start in sorted(graph):
        if start not in state:
            visit(start, [start])
    return cycles


def test_no_import_cycle_among_tillvib_modules():
    """The modules form layers: no chain of module-level imports leads back to where
    it started (a cycle works only in the order Python happens to meet it, and breaks
    when a user imports another module first)."""
    graph = _graph()
    assert {"tillvib.implement", "tillvib.document"} <= graph["tillvib.config"]
    cycles = _cycles(graph)
    assert not cycles, cycles


def test_the_cycle_finder_sees_a_cycle_through_a_package():
    """The check above can fail: importing ``tillvib.design.paths`` runs the package
    ``tillvib.design`` (whose ``__init__`` imports design.sweep → design.montecarlo →
    compare), so compare importing it, as it once did, is a cycle; an import under
    ``if TYPE_CHECKING:`` never runs and is no edge."""
    graph = _graph()
    assert "tillvib.design" in graph["tillvib"]  # the root imports the design package
    assert "tillvib.design" not in graph["tillvib.design.sweep"]  # its own package
    tree = ast.parse("from tillvib.design.paths import flatten")
    (node,) = _module_level_imports(tree.body)
    assert _imported("tillvib.compare", False, node)[0] == "tillvib.design.paths"
    old = {**graph, "tillvib.compare": graph["tillvib.compare"] | {"tillvib.design"}}
    assert any(c.startswith("tillvib.compare -> ") for c in _cycles(old)), _cycles(old)
    tree = ast.parse("if TYPE_CHECKING:\n    from tillvib.simulate import Trace\n")
    assert _module_level_imports(tree.body) == []
