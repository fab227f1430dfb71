"""One export protocol (issue 20, part 3): every result table's to_pandas/to_xarray is
:class:`tillvib.results.Tabular`'s, from the one description of its variables."""

from __future__ import annotations

import numpy as np
import pytest

import tillvib
from tillvib.design.identify import IdentificationResult
from tillvib.design.optimize import OptimizationResult
from tillvib.design.sensitivity import SensitivityResult
from tillvib.design.sweep import SweepTable
from tillvib.montecarlo import MonteCarloResult
from tillvib.results import Result, Tabular
from tillvib.tails import TailResult

ROW = tillvib.Implement.preset("row-unit")
FIELD = tillvib.Field.iso8608("C")


RESULTS = [
    MonteCarloResult,
    SweepTable,
    tillvib.Comparison,
    tillvib.BatchResult,
    tillvib.Trace,
    TailResult,
    OptimizationResult,
    SensitivityResult,
    IdentificationResult,
]


@pytest.mark.parametrize("cls", RESULTS, ids=lambda c: c.__name__)
def test_every_result_table_exports_through_the_one_protocol(cls):
    assert issubclass(cls, Tabular) and issubclass(cls, Result)
    for name in ("to_pandas", "to_xarray", "save", "load", "_repr_html_"):
        own, shared = getattr(cls, name), getattr(Result, name)
        assert getattr(own, "__func__", own) is getattr(shared, "__func__", shared), (cls, name)
    # a result without a figure or a table says why, in its documentation too
    if cls.no_plot:
        assert "no plot" in (cls.__doc__ or ""), cls


def test_pandas_and_xarray_hold_the_same_numbers():
    pytest.importorskip("pandas")
    pytest.importorskip("xarray")
    r = tillvib.monte_carlo(ROW, FIELD, 3.0, 3.0, 5, seed=2, progress=False)
    frame, ds = r.to_pandas(), r.to_xarray()
    assert list(frame.index) == list(ds["run"].values) == list(range(5))
    for s in tillvib._core.STATISTICS:
        if s.per_roller:
            for j, roller in enumerate(("front", "rear")):
                col = frame[f"{s.name}_{roller}"].to_numpy()
                assert np.array_equal(col, ds[s.name].values[:, j], equal_nan=True)
                assert np.array_equal(col, r.table[s.name][:, j], equal_nan=True)
        else:
            assert np.array_equal(frame[s.name].to_numpy(), r.table[s.name], equal_nan=True)
        assert ds[s.name].attrs["units"] == s.unit
    assert frame.attrs["parameters_sha256"] == ds.attrs["parameters_sha256"]
    table = tillvib.sweep(ROW, {"h_a": [0.45, 0.5], "l_ab": [0.4, 0.42]}, FIELD, 3.0)
    frame, ds = table.to_pandas(), table.to_xarray()
    assert len(frame) == 4 and ds["rms_depth_deviation"].shape == (2, 2)
    assert np.array_equal(
        frame["rms_depth_deviation"].to_numpy().reshape(2, 2), ds["rms_depth_deviation"].values
    )
    assert frame.attrs["units"]["rms_depth_deviation"] == "m"
    assert ds["h_a"].attrs["units"] == "m"
