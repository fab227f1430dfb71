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
