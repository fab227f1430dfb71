"""The API reference site (mkdocs.yml, docs/reference/): it builds under ``--strict``,
every public name of ``tillvib`` and ``tillvib.paper`` is in its index (the Sphinx
inventory ``objects.inv`` mkdocstrings writes) as what it is at run time, every page of
``docs/`` is in its navigation, and the typed stub's docstrings are the extension's.

mkdocs is in the ``test`` extra: without it these tests fail (they do not skip), so a CI
that forgot the extra cannot pass silently.
"""

from __future__ import annotations

import ast
import importlib.util
import inspect
import os
import re
import subprocess
import sys
import types
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

import tillvib
from tillvib import _core, paper

ROOT = Path(__file__).resolve().parents[1]
INSTALL_HINT = (
    "the API reference needs mkdocs, mkdocstrings[python] and mkdocs-material: "
    "pip install -e '.[docs]' (the 'test' extra includes them)"
)


def _require_mkdocs() -> None:
    try:
        import material  # noqa: F401  (the theme)
        import mkdocs  # noqa: F401
        import mkdocstrings_handlers.python  # noqa: F401
    except ImportError as err:
        pytest.fail(f"{err.name} is not installed: {INSTALL_HINT}", pytrace=False)


@dataclass(frozen=True)
class Site:
    returncode: int
    log: str
    path: Path


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Site:
    """The site built once, as .ci/run builds it."""
    _require_mkdocs()
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    return Site(proc.returncode, proc.stdout + proc.stderr, out)


def read_inventory(path: Path) -> dict[str, str]:
    """name → role (``py:class``, ``py:function`` …) of a Sphinx inventory, version 2:
    four header lines, then zlib-compressed ``name role priority uri dispname`` lines."""
    raw = path.read_bytes()
    head = raw.split(b"\n", 4)
    assert head[0] == b"# Sphinx inventory version 2", head[0]
    assert b"zlib" in head[3], head[3]
    entries: dict[str, str] = {}
    for line in zlib.decompress(head[4]).decode("utf-8").splitlines():
        name, role, _rest = line.split(" ", 2)
        entries[name] = role
    return entries


def expected_roles(obj: Any, aliased: bool) -> set[str]:
    """The inventory roles that document ``obj`` as what it is at run time."""
    if isinstance(obj, types.ModuleType):
        return {"py:module"}
    if inspect.isclass(obj):
        # a class exported a second time by assignment (paper.Point = CharacteristicPoint)
        return {"py:class", "py:data", "py:attribute"} if aliased else {"py:class"}
    if callable(obj):
        return {"py:function"}
    return {"py:data", "py:attribute"}


def missing_names(module: types.ModuleType, inventory: dict[str, str]) -> list[str]:
    """Names of ``module.__all__`` the inventory does not document as what they are: at
    ``module.name``, or, where a submodule of the same name takes that path in the site
    (``tillvib.simulate`` the function and the module), at its definition's path."""
    exported = {name: getattr(module, name) for name in module.__all__}
    missing = []
    for name, obj in exported.items():
        aliased = sum(other is obj for other in exported.values()) > 1
        roles = expected_roles(obj, aliased)
        paths = [f"{module.__name__}.{name}"]
        if hasattr(obj, "__qualname__") and hasattr(obj, "__module__"):
            paths.append(f"{obj.__module__}.{obj.__qualname__}")
        if not any(inventory.get(p) in roles for p in paths):
            found = {p: inventory.get(p) for p in paths}
            missing.append(f"{module.__name__}.{name} (want {sorted(roles)}, index has {found})")
    return missing


def test_site_builds_cleanly_under_strict(site: Site) -> None:
    assert site.returncode == 0, f"mkdocs build --strict failed:\n{site.log}"
    warnings = [line for line in site.log.splitlines() if re.match(r"\s*(WARNING|ERROR)\b", line)]
    assert not warnings, "\n".join(warnings)
    assert (site.path / "objects.inv").is_file(), "mkdocstrings wrote no objects.inv"


def test_every_public_name_is_in_the_reference(site: Site) -> None:
    assert site.returncode == 0, site.log
    inventory = read_inventory(site.path / "objects.inv")
    assert tillvib.__all__ and paper.__all__
    missing = missing_names(tillvib, inventory) + missing_names(paper, inventory)
    assert not missing, "not in the API reference (add them to docs/reference/):\n" + "\n".join(
        missing
    )


def test_the_inventory_check_sees_a_missing_name(site: Site) -> None:
    inventory = read_inventory(site.path / "objects.inv")
    del inventory["tillvib.Field"]
    del inventory["tillvib.field.Field"]
    inventory["tillvib.batch"] = "py:class"  # documented, but as the wrong kind
    inventory.pop("tillvib.simulate.batch", None)
    missing = missing_names(tillvib, inventory)
    assert [m.split(" ")[0] for m in missing] == ["tillvib.Field", "tillvib.batch"]


def test_roles_become_links(site: Site) -> None:
    """The docstrings' Sphinx roles are resolved from the object's scope: none is left
    raw, and one to a documented object is a link to it."""
    field_page = (site.path / "reference" / "field" / "index.html").read_text(encoding="utf-8")
    # Field's class docstring cites :meth:`iso8608`, resolved within the class
    assert re.search(r'<a [^>]*href="#tillvib\.(field\.)?Field\.iso8608"', field_page)
    for page in (site.path / "reference").rglob("*.html"):
        text = page.read_text(encoding="utf-8")
        left = re.findall(r":(?:class|func|meth|mod|data|attr|exc):`", text)
        assert not left, f"{page}: unresolved reST roles {left[:3]}"


def test_every_docs_page_is_in_the_nav() -> None:
    _require_mkdocs()
    import yaml  # a dependency of mkdocs

    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    listed: set[str] = set()

    def walk(node: Any) -> None:
        if isinstance(node, str):
            listed.add(node)
        elif isinstance(node, list):
            for item in node:
                walk(item)
        elif isinstance(node, dict):
            for value in node.values():
                walk(value)

    walk(config["nav"])
    docs = ROOT / config.get("docs_dir", "docs")
    pages = sorted(p.relative_to(docs).as_posix() for p in docs.rglob("*.md"))
    unlisted = [p for p in pages if p not in listed]
    assert not unlisted, (
        "pages under docs/ missing from the nav of mkdocs.yml (add e.g. "
        f"'- Title: {unlisted[0]}' where it belongs): {unlisted}"
    )
    assert not listed - set(pages), f"nav entries without a page: {sorted(listed - set(pages))}"


def _stub_tool() -> types.ModuleType:
    spec = importlib.util.spec_from_file_location(
        "stub_docstrings", ROOT / "tools" / "stub_docstrings.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_stub_docstrings_are_the_extension_s() -> None:
    """The reference reads the Rust classes' docstrings from _core.pyi; they are copies of
    the bindings' doc comments, which own them (tools/stub_docstrings.py rewrites them)."""
    tool = _stub_tool()
    stub = (ROOT / "python" / "tillvib" / "_core.pyi").read_text(encoding="utf-8")
    stale = tool.stale(stub, _core)
    assert not stale, (
        "docstrings of python/tillvib/_core.pyi differ from the built extension's; run "
        "`python tools/stub_docstrings.py`: " + ", ".join(s.qualname for s in stale)
    )
    definitions = tool.definitions(ast.parse(stub))
    documented = sum(tool.runtime_doc(_core, name) is not None for name, _ in definitions)
    assert documented > 200  # the check compares something


def test_stub_tool_detects_and_fixes_a_stale_docstring() -> None:
    tool = _stub_tool()
    stub = (ROOT / "python" / "tillvib" / "_core.pyi").read_text(encoding="utf-8")
    doc = inspect.cleandoc(_core.Equilibrium.residual.__doc__ or "")
    assert doc and doc in stub
    broken = stub.replace(doc, "Something else.", 1)
    assert [s.qualname for s in tool.stale(broken, _core)] == ["Equilibrium.residual"]
    assert tool.stale(tool.rewrite(broken, _core), _core) == []
