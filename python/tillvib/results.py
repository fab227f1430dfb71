"""The one export protocol of tillvib's result tables: ``to_pandas`` and ``to_xarray``
written once.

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

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tillvib.export import require

__all__ = ["Tabular", "Variable", "Variables"]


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
