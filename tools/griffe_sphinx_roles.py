"""A griffe extension for the API reference (mkdocs.yml): reads the Sphinx conventions of
the docstrings — ``#:`` comments documenting an attribute, and roles such as
:class:`Field`, :func:`tillvib.field.as_field`, :meth:`sample` — as mkdocstrings needs
them: the comments become the attribute's docstring, the roles mkdocs-autorefs
cross-references.

The docstrings are written for ``help()`` and IDEs as much as for the site, so they keep
their reST roles; this extension resolves each target the way Sphinx would — the
object's own scope first (its class, its module), then the package root — and emits an
*optional* autoref: a link where the target has a reference entry, plain code where it
has none (a private helper, a name of numpy), so that ``mkdocs build --strict`` does not
fail on a reference to something deliberately left out of the site.
"""

from __future__ import annotations

import html
import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:mod|class|func|meth|attr|data|exc|obj|const):`(~?)([^`<>]+)`")
PACKAGE = "tillvib"


def _lookup(package: griffe.Module, path: str) -> str | None:
    """The path under which the object ``path`` names is documented: an imported name
    is followed to its definition (``tillvib.montecarlo.Trace`` → ``tillvib.simulate.Trace``)."""
    if path == PACKAGE:
        return path
    if not path.startswith(PACKAGE + "."):
        return None
    try:
        obj = package[path[len(PACKAGE) + 1 :]]
        if obj.is_alias:
            return str(obj.final_target.path)
    except (KeyError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None
    return path


def _resolve(package: griffe.Module, obj: griffe.Object | griffe.Alias, target: str) -> str:
    """The full path of ``target`` as seen from ``obj``, or ``target`` itself."""
    scopes: list[str] = []
    scope: Any = obj
    while scope is not None:
        scopes.append(scope.path)
        scope = scope.parent
    for base in [*scopes, PACKAGE]:
        found = _lookup(package, f"{base}.{target}")
        if found is not None:
            return found
    return target


def _rewrite(package: griffe.Module, obj: griffe.Object | griffe.Alias, text: str) -> str:
    def replace(match: re.Match[str]) -> str:
        short, target = match.group(1), match.group(2).strip()
        shown = target.rsplit(".", 1)[-1] if short else target
        identifier = _resolve(package, obj, target)
        return (
            f'<autoref identifier="{html.escape(identifier)}" optional>'
            f"<code>{html.escape(shown)}</code></autoref>"
        )

    return ROLE.sub(replace, text)


def _walk(obj: griffe.Object, seen: set[str]) -> Any:
    if obj.path in seen:
        return
    seen.add(obj.path)
    yield obj
    for member in obj.members.values():
        if member.is_alias:
            continue
        yield from _walk(member, seen)  # type: ignore[arg-type]


def _comment_docstring(obj: griffe.Object) -> str | None:
    """The ``#:`` lines right above an attribute's assignment, as Sphinx reads them."""
    if obj.lineno is None:
        return None
    lines = obj.module.lines
    found: list[str] = []
    i = obj.lineno - 2  # the line above the assignment, 0-based
    while i >= 0 and lines[i].strip().startswith("#:"):
        found.insert(0, lines[i].strip()[2:].strip())
        i -= 1
    return "\n".join(found) if found else None


class SphinxRoles(griffe.Extension):
    """Reads the ``#:`` comments and rewrites the roles of every docstring of the
    ``tillvib`` package once it is loaded."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        if pkg.name != PACKAGE:
            return
        for obj in _walk(pkg, set()):
            if obj.is_attribute and obj.docstring is None:
                comment = _comment_docstring(obj)
                if comment is not None:
                    obj.docstring = griffe.Docstring(comment, lineno=obj.lineno, parent=obj)
            if obj.docstring is not None and ":" in obj.docstring.value:
                obj.docstring.value = _rewrite(pkg, obj, obj.docstring.value)
