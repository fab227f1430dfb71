"""Plots of design sweeps (:func:`tillvib.sweep`): a metric against one parameter (one
line per value of a second one) or a heat map over two parameters."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from tillvib._core import ParameterError
from tillvib.files import save_figure
from tillvib.names import column_name

__all__ = ["plot_sweep"]


def _label(name: str, units: dict[str, str]) -> str:
    """An axis label: the column's name and its unit (the table's :meth:`units`)."""
    unit = units.get(name, "")
    return f"{name} ({unit})" if unit and unit != "1" else name


def plot_sweep(
    table: Any,
    metric: str | None = None,
    path: str | os.PathLike[str] | None = None,
    kind: str | None = None,
    ax: Any = None,
) -> Any:
    """Plots ``metric`` (the table's first metric by default) of a :class:`SweepTable`.

    One parameter: a line. Two: a heat map (``kind="heatmap"``, the default) or lines of
    the first parameter, one per value of the second (``kind="lines"``). Invalid points
    are gaps (NaN). Saves a PNG to ``path`` with the Agg backend if given; returns the
    figure."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    name = column_name(metric, table.columns) if metric else table.metrics[0]
    units = table.units()
    values = table.grid(name).astype(float)
    params = table.params
    if len(params) > 2:
        raise ParameterError(
            f"plot_sweep draws one or two parameters; this sweep has {params}: slice it first"
        )
    kind = kind or ("heatmap" if len(params) == 2 else "lines")
    if kind not in ("heatmap", "lines"):
        raise ParameterError(f"parameter `kind` = {kind!r} is invalid: use 'heatmap' or 'lines'")
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    else:
        fig = ax.figure
    x = table.axes[params[0]]
    if len(params) == 1:
        ax.plot(x, values, marker="o", ms=3)
    elif kind == "lines":
        for j, v in enumerate(table.axes[params[1]]):
            ax.plot(x, values[:, j], marker="o", ms=3, label=f"{params[1]} = {v:.4g}")
        ax.legend(fontsize="small")
    else:
        y = table.axes[params[1]]
        mesh = ax.pcolormesh(x, y, values.T, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=_label(name, units))
        finite = np.where(np.isfinite(values), values, np.inf)
        if np.isfinite(finite).any():
            best = np.unravel_index(int(np.argmin(finite)), finite.shape)
            ax.plot(
                x[best[0]],
                y[best[1]],
                marker="*",
                ms=14,
                color="white",
                mec="black",
                label="minimum",
            )
            ax.legend(fontsize="small", loc="best")
        ax.set_ylabel(_label(params[1], units))
    ax.set_xlabel(_label(params[0], units))
    if len(params) == 1 or kind == "lines":
        ax.set_ylabel(_label(name, units))
        ax.grid(True, alpha=0.3)
    title = f"{name} ({table.method})"
    if not np.all(np.isfinite(values)):
        title += " — gaps: invalid implement"
    ax.set_title(title, fontsize="medium")
    if path is not None:
        save_figure(fig, path, dpi=110)
        plt.close(fig)
    return fig
