"""Copies the docstrings of the built extension ``tillvib._core`` into its typed stub
``python/tillvib/_core.pyi``, so that the API reference (which reads the stub, not the
compiled module) documents the Rust classes with the text ``help()`` shows.

The Rust ``///`` comments of the bindings own these docstrings; the stub holds a copy,
checked by ``tests/test_api_reference.py`` (``--check`` here), as ``mypy.stubtest``
checks its signatures. After changing a binding's doc comment, rebuild and run::

    python tools/stub_docstrings.py          # rewrite the stub's docstrings
    python tools/stub_docstrings.py --check  # exit 1 and list the stale ones

Module-level constants and instance attributes have no runtime docstring; the stub
documents those itself (a string literal under the annotation), and this tool leaves
them alone.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import inspect
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

STUB = Path(__file__).resolve().parents[1] / "python" / "tillvib" / "_core.pyi"
MODULE = "tillvib._core"

Definition = ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef


@dataclass(frozen=True)
class Stale:
    """One definition of the stub whose docstring differs from the module's."""

    qualname: str
    lineno: int
    stub: str | None
    runtime: str


def runtime_doc(module: Any, qualname: str) -> str | None:
    """The cleaned runtime docstring of ``qualname``, or None if it has none of its own
    (a class whose doc is only pyo3's generated signature, a property without one)."""
    obj: Any = module
    owner: Any = None
    for part in qualname.split("."):
        owner = obj
        try:
            obj = inspect.getattr_static(obj, part)
        except AttributeError:
            return None
    if isinstance(obj, classmethod | staticmethod):
        obj = obj.__func__
    doc = getattr(obj, "__doc__", None)
    if not isinstance(doc, str) or not doc.strip():
        return None
    if not inspect.isclass(obj) and doc == getattr(type(obj), "__doc__", None):
        return None  # the descriptor type's own doc, not this member's
    if inspect.isclass(obj) and owner is not None and doc == getattr(obj.__base__, "__doc__", None):
        return None  # inherited from its base (an exception class without its own)
    return inspect.cleandoc(doc)


def definitions(tree: ast.Module) -> list[tuple[str, Definition]]:
    """Every public class, function and method of the stub with its qualified name."""
    found: list[tuple[str, Definition]] = []

    def visit(body: list[ast.stmt], prefix: str) -> None:
        for node in body:
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{node.name}"
                found.append((name, node))
                if isinstance(node, ast.ClassDef):
                    visit(node.body, f"{name}.")

    visit(tree.body, "")
    # private and special methods are not in the reference, and a slot's runtime doc is
    # Python's generic one ("Return len(self).")
    return [
        (name, node) for name, node in found if not any(p.startswith("_") for p in name.split("."))
    ]


def stale(source: str, module: Any) -> list[Stale]:
    """The definitions whose stub docstring is not the runtime one."""
    out = []
    for qualname, node in definitions(ast.parse(source)):
        doc = runtime_doc(module, qualname)
        if doc is None:
            continue
        current = ast.get_docstring(node, clean=True)
        if current != doc:
            out.append(Stale(qualname, node.lineno, current, doc))
    return out


def _literal(doc: str, indent: str) -> str:
    text = doc.replace("\\", "\\\\").replace('"""', '\\"\\"\\"')
    lines = text.split("\n")
    if len(lines) == 1:
        return f'{indent}"""{text}"""'
    body = "\n".join(f"{indent}{line}" if line else "" for line in lines[1:])
    return f'{indent}"""{lines[0]}\n{body}\n{indent}"""'


def rewrite(source: str, module: Any) -> str:
    """The stub with every runtime docstring put in (replacing a different one)."""
    lines = source.split("\n")
    edits: list[tuple[int, Definition, str]] = []
    for qualname, node in definitions(ast.parse(source)):
        doc = runtime_doc(module, qualname)
        if doc is not None and ast.get_docstring(node, clean=True) != doc:
            edits.append((node.lineno, node, doc))
    # bottom-up, so the line numbers of the edits still to make stay valid
    for _, node, doc in sorted(edits, key=lambda e: e[0], reverse=True):
        first = node.body[0]
        indent = " " * (node.col_offset + 4)
        literal = _literal(doc, indent)
        has_doc = ast.get_docstring(node, clean=False) is not None
        if has_doc:
            assert first.end_lineno is not None
            start, end = first.lineno - 1, first.end_lineno
            if start == node.lineno - 1 or first.col_offset != node.col_offset + 4:
                raise SystemExit(f"{qualname}: put its docstring on a line of its own first")
            lines[start:end] = literal.split("\n")
        elif (
            isinstance(first, ast.Expr)
            and isinstance(first.value, ast.Constant)
            and first.value.value is Ellipsis
            and first.lineno == first.end_lineno
        ):
            # `def f(...) -> T: ...` or `class E(Base): ...`: the docstring replaces the `...`
            row = first.lineno - 1
            line = lines[row]
            head = line[: first.col_offset].rstrip()
            tail = line[first.end_col_offset :]
            if first.lineno == getattr(node.body[-1], "end_lineno", None) and len(node.body) == 1:
                if head.endswith(":") and not tail.strip():
                    lines[row : row + 1] = [head, *literal.split("\n")]
                    continue
                if not head.strip():  # `...` alone on its line
                    lines[row : row + 1] = literal.split("\n")
                    continue
            raise SystemExit(f"line {first.lineno}: cannot place the docstring of {node.name}")
        else:
            decorators = getattr(first, "decorator_list", [])
            top = min([first.lineno, *(d.lineno for d in decorators)])
            lines[top - 1 : top - 1] = literal.split("\n")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--check", action="store_true", help="report stale docstrings, change nothing"
    )
    args = parser.parse_args(argv)
    module = importlib.import_module(MODULE)
    source = STUB.read_text(encoding="utf-8")
    if args.check:
        found = stale(source, module)
        for s in found:
            print(f"{STUB.name}:{s.lineno}: {s.qualname}: the stub's docstring is not the module's")
        return 1 if found else 0
    new = rewrite(source, module)
    if new != source:
        STUB.write_text(new, encoding="utf-8")
    left = stale(new, module)
    print(f"{STUB}: {len(stale(source, module))} docstrings updated, {len(left)} left")
    return 1 if left else 0


if __name__ == "__main__":
    sys.exit(main())
