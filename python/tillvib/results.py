"""The one protocol of tillvib's results: ``save``/``load``, ``_repr_html_``, ``plot``,
``to_pandas`` and ``to_xarray`` written once (:class:`Result`), for every result type.

A result class declares only what is its own: its data as variables (:meth:`variables`,
the table ``to_pandas``/``to_xarray`` give), its HTML tables (:meth:`Result.html_tables`),
the function that draws it (:meth:`Result._figure`) and, where its fields are not what it
saves, its file's contents (:meth:`Result.saved`, :meth:`Result.from_saved`). The file
format, its version and checksum, the HTML rendering and the export live here.

**Files.** One NPZ archive (:mod:`tillvib.npzfile` reads it, refusing foreign, damaged,
oversized or pickled members): a JSON ``metadata`` member (the result's ``kind``, the
file ``format`` and the tillvib version, and the result's fields; a float is written
as its shortest repr, so it reads back to the same bits), every array and numpy scalar
as its own member, exactly, and a ``content_sha256`` member, the
:func:`tillvib.npzfile.content_hash` of all the others, verified by :meth:`Result.load`:
a file whose contents were changed (a member rewritten, bits flipped, a member removed)
is refused with a :class:`tillvib.ParameterError` naming the file. The fields of a
dataclass result are saved generically: numbers, strings, lists, tuples, dicts,
arrays, tillvib dataclasses (an :class:`~tillvib.campaign_stats.Interval`, a
:class:`~tillvib.summary.Estimate`), tillvib objects with ``to_dict``/``from_dict``
(an :class:`~tillvib.Implement`, a :class:`~tillvib.Field`) and other results.

A result class (:class:`tillvib.MonteCarloResult`, :class:`tillvib.design.SweepTable`)
describes its data once, as variables over named dimensions with their units and
definitions (:class:`Variables`), and its provenance (``provenance()``, flat strings and
numbers); :class:`Tabular` turns that into a :class:`pandas.DataFrame` (one column per
variable, a variable over a second dimension as ``<name>_<label>`` columns, indexed by
the first dimension's coordinate where there is one) and an :class:`xarray.Dataset`
(the variables as they are, ``units`` and ``description`` in their attrs), the
provenance in the attrs of both. pandas and xarray stay optional
(:func:`tillvib.export.require`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np

from tillvib._core import ParameterError, __version__
from tillvib.display import Table, tables_html
from tillvib.export import require
from tillvib.files import atomic_write
from tillvib.npzfile import NpzError, content_hash, read_npz, refuse

__all__ = ["FORMAT", "Result", "Table", "Tabular", "Variable", "Variables"]

#: The version of the file format :meth:`Result.save` writes (its ``metadata.format``).
FORMAT = 1
#: The archive member holding the SHA-256 of every other member.
CHECKSUM = "content_sha256"
#: The archive member holding the JSON metadata.
METADATA = "metadata"

R = TypeVar("R", bound="Result")


@dataclass(frozen=True)
class Variable:
    """One variable: its dimensions, values, unit and definition."""

    dims: tuple[str, ...]
    values: Any
    unit: str = ""
    description: str = ""

    def attrs(self) -> dict[str, str]:
        out = {"units": self.unit}
        if self.description:
            out["description"] = self.description
        return out


@dataclass(frozen=True)
class Variables:
    """A result's data: variables by name and the coordinates of their dimensions
    (``name → values``, or ``name → (dims, values, attrs)`` as xarray takes them)."""

    data: Mapping[str, Variable]
    coords: Mapping[str, Any] = field(default_factory=dict)


def _values(coord: Any) -> Any:
    return coord[1] if isinstance(coord, tuple) else coord


class Tabular:
    """``to_pandas`` and ``to_xarray`` of a result from its :meth:`variables` (and, for
    xarray, :meth:`grid_variables`, the same by default) and its ``provenance()``."""

    def variables(self) -> Variables:
        """The result's data as variables (one row per first-dimension entry)."""
        raise NotImplementedError

    def grid_variables(self) -> Variables:
        """The data as the xarray Dataset has it (default: :meth:`variables`)."""
        return self.variables()

    def provenance(self) -> dict[str, str | int | float]:
        raise NotImplementedError

    def to_pandas(self) -> Any:
        """A :class:`pandas.DataFrame`: one column per variable (a variable over a second
        dimension as ``<name>_<label>`` columns), indexed by the first dimension's
        coordinate where there is one, the values and dtypes unchanged.
        ``attrs["units"]`` maps each column to its unit, ``attrs["descriptions"]`` to
        its definition (where the variables have one), the other attrs are the
        provenance. Needs pandas (``tillvib[pandas]``)."""
        pd = require("pandas", f"{type(self).__name__}.to_pandas()", "pandas")
        v = self.variables()
        columns: dict[str, Any] = {}
        units: dict[str, str] = {}
        descriptions: dict[str, str] = {}
        for name, var in v.data.items():
            values = var.values
            if len(var.dims) == 2:
                labels = list(_values(v.coords[var.dims[1]]))
                parts = {f"{name}_{label}": values[:, j] for j, label in enumerate(labels)}
            else:
                parts = {name: values}
            for column, data in parts.items():
                columns[column] = data
                units[column] = var.unit
                if var.description:
                    descriptions[column] = var.description
        first = next(iter(v.data.values())).dims[0] if v.data else None
        index = None
        if first is not None and first in v.coords:
            index = pd.Index(np.asarray(_values(v.coords[first])), name=first)
        frame = pd.DataFrame(columns, index=index)
        extra: dict[str, Any] = {"units": units}
        if descriptions:
            extra["descriptions"] = descriptions
        frame.attrs.update(self.provenance(), **extra)
        return frame

    def to_xarray(self) -> Any:
        """An :class:`xarray.Dataset` of the variables over their dimensions, each with
        ``units`` (and ``description``) in its attrs, the provenance in the Dataset's.
        Needs xarray (``tillvib[xarray]``)."""
        xr = require("xarray", f"{type(self).__name__}.to_xarray()", "xarray")
        v = self.grid_variables()
        data_vars = {name: (var.dims, var.values, var.attrs()) for name, var in v.data.items()}
        return xr.Dataset(data_vars, coords=dict(v.coords), attrs=self.provenance())


# ---------------------------------------------------------------- the result protocol


class Result(Tabular):
    """save/load, ``_repr_html_``, ``plot``, ``to_pandas``/``to_xarray`` of a result.

    A subclass declares its :meth:`variables` (and :meth:`provenance`, by default its
    kind and the tillvib version), its :meth:`html_tables`, and its :meth:`_figure`; a
    result with no meaningful table or figure says why in ``no_table`` / ``no_plot``,
    and ``to_pandas``/``plot`` then raise a :class:`tillvib.ParameterError` saying it."""

    #: The format its files are written in (``metadata.format``) and the one it reads.
    file_format: ClassVar[int | str] = FORMAT
    #: Why the result has no table (``to_pandas``/``to_xarray``), where it has none.
    no_table: ClassVar[str] = ""
    #: Why the result has no figure (``plot``), where it has none.
    no_plot: ClassVar[str] = ""

    # --- what a result declares
    def html_tables(self) -> list[Table]:
        """The tables a notebook shows for the result (:meth:`_repr_html_`)."""
        raise NotImplementedError

    def _figure(self, path: str | os.PathLike[str] | None, **options: Any) -> Any:
        """Draws the result (:meth:`plot`)."""
        raise NotImplementedError

    def saved_fields(self) -> dict[str, Any]:
        """What the result is made of: the arguments that build it again (default: a
        dataclass's fields)."""
        return {f.name: getattr(self, f.name) for f in _init_fields(self)}

    def saved(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """What the file holds: the JSON metadata (without ``kind`` and the checksum,
        which :meth:`save` adds) and the arrays by member name. Default: the
        :meth:`saved_fields`, encoded generically (see the module's documentation)."""
        arrays: dict[str, np.ndarray] = {}
        fields = {k: encode(v, arrays) for k, v in self.saved_fields().items()}
        meta = {"format": self.file_format, "tillvib_version": __version__, "fields": fields}
        return meta, arrays

    @classmethod
    def from_saved(
        cls: type[R], meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray], path: Path
    ) -> R:
        """The result a file's metadata and arrays describe (the inverse of :meth:`saved`)."""
        try:
            fields = {k: decode(v, arrays) for k, v in meta["fields"].items()}
            return cls(**fields)
        except NpzError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise refuse(
                path, f"its metadata is not a saved {cls.__name__}'s ({type(err).__name__}: {err})"
            ) from None

    # --- what the protocol owns
    def provenance(self) -> dict[str, str | int | float]:
        return {"kind": type(self).__name__, "tillvib_version": __version__}

    def variables(self) -> Variables:
        raise ParameterError(f"a {type(self).__name__} has no table: {self.no_table}")

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Writes the result to one NPZ file (written beside and renamed into place, so
        a crash never leaves half a file); :meth:`load` reads it back bit for bit."""
        path = Path(path)
        meta, arrays = self.saved()
        meta = {**meta, "kind": type(self).__name__}
        members: dict[str, Any] = {**arrays, METADATA: np.array(json.dumps(meta, sort_keys=True))}
        members[CHECKSUM] = np.array(content_hash(members))
        atomic_write(path, lambda fh: np.savez_compressed(fh, **members))
        return path

    @classmethod
    def load(cls: type[R], path: str | os.PathLike[str]) -> R:
        """Reads a file :meth:`save` wrote. A file of another kind, an unknown format, a
        checksum that does not match its contents, or a damaged archive is a
        :class:`tillvib.ParameterError` naming the file."""
        what = f"a saved {cls.__name__}"
        arrays = read_npz(path, (METADATA,), what)
        p = Path(path)
        stored = arrays.pop(CHECKSUM, None)
        if stored is None and not cls._unchecked_files:
            raise refuse(p, f"it has no {CHECKSUM} member, so not {what}")
        changed = stored is not None and str(stored) != content_hash(arrays)
        try:
            meta = json.loads(str(arrays.pop(METADATA)))
            kind = meta.get("kind", cls.__name__) if isinstance(meta, dict) else None
        except ValueError as err:
            raise refuse(p, f"its metadata is not JSON ({err})") from None
        if kind != cls.__name__:
            raise refuse(p, f"it holds a {kind}, not {what}: use tillvib.{kind}.load")
        cls._check_format(p, meta)
        # what is wrong in a changed file, where the result's own checks can say it;
        # else the checksum does: a change no check of the contents would see
        result = cls.from_saved(meta, arrays, p)
        if changed:
            raise refuse(
                p, "its contents do not match its checksum: the file was changed or damaged"
            )
        return result

    #: Whether files without a checksum (written before tillvib had one) are read.
    _unchecked_files: ClassVar[bool] = False

    @classmethod
    def _check_format(cls, path: Path, meta: Mapping[str, Any]) -> None:
        if meta.get("format") != cls.file_format:
            raise refuse(path, f"unknown format {meta.get('format')!r}, expected {cls.file_format}")

    def _repr_html_(self) -> str:
        return tables_html(self.html_tables())

    def plot(self, path: str | os.PathLike[str] | None = None, **options: Any) -> Any:
        """Draws the result; with ``path``, saves it as a PNG there (the Agg backend).
        Returns the figure."""
        if self.no_plot:
            raise ParameterError(f"a {type(self).__name__} has no plot: {self.no_plot}")
        return self._figure(path, **options)


def _init_fields(value: Any) -> list[dataclasses.Field[Any]]:
    return [f for f in dataclasses.fields(value) if f.init]


def _qualname(value: Any) -> str:
    cls = type(value)
    return f"{cls.__module__}:{cls.__qualname__}"


def _resolve(name: str, kind: str) -> Any:
    """The tillvib class a file names (``module:qualname``): a class defined in a loaded
    tillvib module (a result's field types are imported by its module) and of the kind
    its entry says (``$dataclass``, ``$result``, ``$object``: with ``from_dict``). Nothing
    else a file names is ever called."""
    module, _, qualname = name.partition(":")
    out: Any = sys.modules.get(module) if module.split(".")[0] == "tillvib" else None
    for part in qualname.split("."):
        out = getattr(out, part, None)
    ok = isinstance(out, type) and (out.__module__, out.__qualname__) == (module, qualname)
    if ok and kind == "$dataclass":
        ok = dataclasses.is_dataclass(out)
    elif ok and kind == "$result":
        ok = issubclass(out, Result)
    elif ok:
        ok = callable(getattr(out, "from_dict", None))
    if not ok:
        raise ValueError(f"{name!r} is not one of tillvib's classes ({kind})")
    return out


def encode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """``value`` as JSON, its arrays and numpy scalars put in ``arrays`` (by member name).
    Exact: :func:`decode` gives the same types and bits."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.ndarray) and value.dtype == object:  # e.g. strings of any length
        return {"$objects": [encode(v, arrays) for v in value.ravel()], "shape": value.shape}
    if isinstance(value, (np.ndarray, np.generic)):
        name = f"field{len(arrays)}"
        arrays[name] = np.asarray(value)
        return {"$array": name, "scalar": isinstance(value, np.generic)}
    if isinstance(value, (int, float)):
        return value
    if isinstance(value, tuple):
        return {"$tuple": [encode(v, arrays) for v in value]}
    if isinstance(value, list):
        return [encode(v, arrays) for v in value]
    if isinstance(value, Mapping):
        return {"$dict": [[encode(k, arrays), encode(v, arrays)] for k, v in value.items()]}
    if isinstance(value, Result):
        meta, inner = value.saved()
        names = []  # in order: the result's own dicts keep theirs
        for key, array in inner.items():
            names.append([key, f"field{len(arrays)}"])
            arrays[names[-1][1]] = array
        return {"$result": _qualname(value), "meta": meta, "arrays": names}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {f.name: encode(getattr(value, f.name), arrays) for f in _init_fields(value)}
        return {"$dataclass": _qualname(value), "fields": fields}
    if hasattr(value, "to_dict") and hasattr(type(value), "from_dict"):
        speed = getattr(value, "speed", None) if hasattr(value, "at_speed") else None
        return {
            "$object": _qualname(value),
            "dict": encode(value.to_dict(), arrays),
            "speed": speed,
        }
    raise TypeError(f"a result cannot save a {type(value).__name__}")


def decode(tree: Any, arrays: Mapping[str, np.ndarray]) -> Any:
    """The value :func:`encode` wrote as ``tree``."""
    if isinstance(tree, list):
        return [decode(v, arrays) for v in tree]
    if not isinstance(tree, dict):
        return tree
    if "$array" in tree:
        array = arrays[tree["$array"]]
        return array[()] if tree["scalar"] else array
    if "$objects" in tree:
        out = np.empty(len(tree["$objects"]), dtype=object)
        out[:] = [decode(v, arrays) for v in tree["$objects"]]
        return out.reshape(tuple(tree["shape"]))
    if "$tuple" in tree:
        return tuple(decode(v, arrays) for v in tree["$tuple"])
    if "$dict" in tree:
        return {decode(k, arrays): decode(v, arrays) for k, v in tree["$dict"]}
    if "$result" in tree:
        inner = {key: arrays[name] for key, name in tree["arrays"]}
        cls = _resolve(tree["$result"], "$result")
        cls._check_format(Path("<nested>"), tree["meta"])
        return cls.from_saved(tree["meta"], inner, Path("<nested>"))
    if "$dataclass" in tree:
        cls = _resolve(tree["$dataclass"], "$dataclass")
        return cls(**{k: decode(v, arrays) for k, v in tree["fields"].items()})
    if "$object" in tree:
        obj = _resolve(tree["$object"], "$object").from_dict(decode(tree["dict"], arrays))
        speed = tree.get("speed")
        if speed is not None and getattr(obj, "soil_force", None) is not None:
            obj = obj.at_speed(speed)
        return obj
    raise ValueError(f"an unknown entry {sorted(tree)!r}")


def facts(caption: str, rows: Sequence[Any]) -> Table:
    """A table of settings: name, value, unit."""
    return Table(caption, ["setting", "value", "unit"], rows)
