"""A TOML file as tillvib reads it: its data, where it is and the line of each key
(:class:`Document`), and the checks of a value at a key that every file of tillvib
shares (:func:`number`, :func:`integer`, :func:`string`). The one reader below the
implement's schema (:func:`tillvib.implement.implement_from_table`), the campaign files
(:mod:`tillvib.config`) and the study files (:mod:`tillvib.design.config`); its errors
are :class:`tillvib.ParameterError` located at the file, line and key."""

from __future__ import annotations

import math
import os
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from tillvib import _core
from tillvib.errors import ParameterError, TillvibError, invalid, located, missing, unknown
from tillvib.files import read_regular
from tillvib.paths import canonical_path, indexed_path
from tillvib.validate import path as file_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: tomli is the same parser (a dependency of tillvib there)
    import tomli as tomllib

__all__ = [
    "Document",
    "check_sections",
    "file_error",
    "integer",
    "number",
    "parse_document",
    "read_document",
    "string",
    "too_deep",
]

E = TypeVar("E", bound=TillvibError)

#: How the core names the components of the pairs ``e`` and ``w``: ``e.x``, ``e.z``.
PAIR_COMPONENTS: tuple[str, ...] = tuple(_core.PAIR_COMPONENTS)


class Document:
    """A TOML file as read: its data, where it is, and the line of each key.

    ``error(err, key)`` is ``err`` located at ``key`` (a full key such as
    ``"implement.rollers[1].k"``) in this file."""

    def __init__(self, data: dict[str, Any], text: str, path: str, base_dir: Path):
        self.data = data
        self.path = path
        self.base_dir = base_dir
        self._lines = _key_lines(text)

    def line(self, key: str | None) -> int | None:
        """The line where ``key`` (or, failing that, its nearest enclosing key or table)
        is written; ``None`` when none of them is."""
        while key:
            for candidate in _spellings(key):
                if candidate in self._lines:
                    return self._lines[candidate]
            key = _parent(key)
        return None

    def error(self, err: E, key: str) -> E:
        """``err`` with this file, the line of ``key`` and ``key`` as its parameter."""
        return located(err, self.path, self.line(key), key=key)

    def invalid(self, key: str, value: Any, fix: str) -> ParameterError:
        return located(invalid(key, value, fix), self.path, self.line(key), key=key)

    def unknown(self, key: str, known: Any) -> ParameterError:
        return located(unknown(key, known), self.path, self.line(key), key=key)

    def missing(self, key: str, hint: str) -> ParameterError:
        return located(missing(key, hint), self.path, self.line(key), key=key)


def read_document(path: str | os.PathLike[str]) -> Document:
    """Reads a TOML file. An unreadable, binary, non-UTF-8, malformed or too deeply
    nested file is a :class:`tillvib.ParameterError` whose ``path`` is the file."""

    file = Path(file_path("path", path))
    if not os.path.lexists(file):
        raise file_error(file, None, "no such file", "check the path")
    try:
        raw = read_regular("path", file, "a TOML file")
    except ParameterError as err:
        raise file_error(
            file, None, f"cannot read the file ({err.fix})", "check the path"
        ) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw.count(b"\n", 0, err.start) + 1
        raise file_error(
            file,
            line,
            f"not a UTF-8 text file (byte {err.start} is {raw[err.start]:#04x})",
            "a TOML file is UTF-8 text; is this the right file?",
        ) from None
    return parse_document(text, str(file), file.parent)


def file_error(
    path: str | os.PathLike[str], line: int | None, problem: str, fix: str
) -> ParameterError:
    """The error of a file as a whole (unreadable, not TOML): ``parameter`` is ``None``,
    since no key is at fault."""
    err = ParameterError(f"{problem}: {fix}")
    err.fix = fix
    return located(err, path, line)


def parse_document(
    text: str, source: str = "<string>", base_dir: str | os.PathLike[str] = "."
) -> Document:
    """Parses TOML text; ``source`` names it in errors (their ``path``)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        line = getattr(err, "lineno", None) or _decode_error_line(str(err))
        raise file_error(source, line, f"not valid TOML ({err})", "see toml.io") from None
    except RecursionError:
        raise too_deep(source) from None
    return Document(data, text, source, Path(base_dir))


def _decode_error_line(message: str) -> int | None:
    # tomllib (before Python 3.14) and tomli < 2.1 give the position only in the text
    m = re.search(r"line (\d+)", message)
    return int(m.group(1)) if m else None


def _key_lines(text: str) -> dict[str, int]:
    """Line numbers of tables and ``key = …`` lines, as full keys (``"implement.m"``;
    array tables get an index, ``"implement.rollers[1].k"``; a quoted dotted key stays
    one key, ``"implement.rollers.0.k"``). tomllib gives positions only for syntax
    errors, so this light scan finds the line of a key whose value is wrong."""
    lines: dict[str, int] = {}
    table = ""
    counts: dict[str, int] = {}
    header = re.compile(r"^\s*(\[\[?)\s*(.+?)\s*\]\]?\s*(#.*)?$")
    part = r"(?:[A-Za-z0-9_\-]+|\"[^\"]*\"|'[^']*')"  # a bare or quoted key
    assign = re.compile(rf"^\s*({part}(?:\s*\.\s*{part})*)\s*=")
    for number, line in enumerate(text.splitlines(), start=1):
        m = header.match(line)
        if m and not assign.match(line):
            name = _plain_key(m.group(2))
            if m.group(1) == "[[":
                index = counts.get(name, -1) + 1
                counts[name] = index
                table = f"{name}[{index}]"
            else:
                table = name
            lines.setdefault(table, number)
            continue
        m = assign.match(line)
        if m:
            key = _plain_key(m.group(1))
            lines.setdefault(f"{table}.{key}" if table else key, number)
    return lines


def _plain_key(written: str) -> str:
    """A TOML key as one string: quotes and the spaces around dots removed."""
    parts = re.findall(r"\"([^\"]*)\"|'([^']*)'|([^.\s\"']+)", written)
    return ".".join(next(p for p in groups if p) if any(groups) else "" for groups in parts)


def _spellings(key: str) -> list[str]:
    """The ways a full key may be written in a file: ``implement.rollers[1].k`` in a
    ``[[implement.rollers]]`` table or as the dotted path ``"rollers.1.k"``;
    ``implement.e.x`` (as the core names a component) as ``"e.0"``."""
    out = [key]
    dotted = canonical_path(key)
    pair, _, component = dotted.rpartition(".")
    if pair in ("implement.e", "implement.w") and component in PAIR_COMPONENTS:
        dotted = f"{pair}.{PAIR_COMPONENTS.index(component)}"  # as a file's index
    if dotted != key:
        out.append(dotted)
    indexed = indexed_path(key)
    if indexed != key:
        out.append(indexed)
    out.append(f"{key}[0]")  # an array of tables: where its first table starts
    return out


def _parent(key: str) -> str:
    if key.endswith("]"):
        return key[: key.rindex("[")]
    return key.rsplit(".", 1)[0] if "." in key else ""


def check_sections(doc: Document, allowed: tuple[str, ...], what: str) -> None:
    """Every top-level key of the document is one of ``allowed`` tables."""
    for name, value in doc.data.items():
        if name not in allowed:
            raise doc.unknown(name, [f"[{s}]" for s in allowed])
        if not isinstance(value, Mapping):
            raise doc.invalid(name, value, f"must be a table [{name}] in a {what}")


def number(doc: Document, key: str, v: Any, *, positive: bool = False) -> float:
    """A finite number (``positive``: > 0) at ``key``, or a located error."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise doc.invalid(key, v, "must be a number")
    x = float(v)
    if not math.isfinite(x):
        raise doc.invalid(key, v, "must be finite")
    if positive and x <= 0:
        raise doc.invalid(key, v, "must be > 0")
    return x


def integer(doc: Document, key: str, v: Any, minimum: int) -> int:
    """An integer >= ``minimum`` at ``key``, or a located error."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise doc.invalid(key, v, f"must be an integer >= {minimum}")
    if v < minimum:
        raise doc.invalid(key, v, f"must be >= {minimum}")
    return v


def string(doc: Document, key: str, v: Any, choices: tuple[str, ...] | None = None) -> str:
    """A string (one of ``choices``) at ``key``, or a located error."""
    if not isinstance(v, str):
        raise doc.invalid(key, v, "must be a string")
    if choices is not None and v not in choices:
        raise doc.invalid(key, v, f"must be one of {', '.join(map(repr, choices))}")
    return v


def too_deep(source: str) -> ParameterError:
    """The error of a document whose values nest deeper than Python can walk."""
    return file_error(
        source, None, "its arrays or tables nest too deeply", "a tillvib file nests a few levels"
    )
