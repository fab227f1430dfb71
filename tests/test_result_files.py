"""The one result protocol (issue 20, part 3; :mod:`tillvib.results`): every result type
saves and loads bit for bit, a changed or damaged file is refused naming the file, and
each renders its HTML, exports its table, and plots (or says why it has no plot)."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

import tillvib
from tillvib import ParameterError
from tillvib.design import Measurement, identify, optimize, sensitivity, sweep
from tillvib.design.identify import linear_depth_response
from tillvib.results import CHECKSUM, METADATA, Result
from tillvib.tails import tail_campaign

ROW = tillvib.Implement.preset("row-unit")


def _measurement() -> Measurement:
    t = np.arange(0.0, 3.0, 0.01)
    z = np.asarray(tillvib.Field.iso8608("E").sample(30.0, 0.01, seed=1))
    x = np.arange(z.size) * 0.01 - 3.0
    m = {"t": t, "depth_deviation": t * 0, "speed": 2.0, "x": x, "z": z}
    dh = linear_depth_response(ROW, m)
    return Measurement.coerce({**m, "depth_deviation": dh + 1e-4 * np.sin(7 * t)})


def _make(kind: str) -> Result:
    if kind == "MonteCarloResult":
        return tillvib.monte_carlo(ROW, "C", 3.0, duration=2.0, runs=3, seed=1, progress=False)
    if kind == "Comparison":
        return tillvib.compare(
            {"speed": 2.0},
            {"speed": 3.0},
            implement=ROW,
            field="C",
            duration=2.0,
            runs=3,
            progress=False,
        )
    if kind == "TailResult":
        return tail_campaign(ROW, "C", 3.0, duration=2.0, runs=6, seed=3, thresholds=[0.003])
    if kind == "SweepTable":
        return sweep(ROW, {"rollers.0.k": [4e4, 6e4], "l_ab": [0.3, 0.4]}, "C", 2.0)
    if kind == "OptimizationResult":
        return optimize(ROW, {"rollers.1.k": (2e4, 1e5)}, "C", 2.0, starts=0)
    if kind == "SensitivityResult":
        return sensitivity(ROW, "C", 2.0, params=["rollers.0.k", "l_ab"])
    if kind == "IdentificationResult":
        return identify(ROW, _measurement(), ["rollers.0.k"], forward="filter")
    if kind == "BatchResult":
        return tillvib.batch(ROW, "C", 3.0, 2.0, 3, seed=2, record=[1])
    if kind == "Trace":
        return tillvib.simulate(ROW, "C", 3.0, 2.0, seed=2, run=1)
    raise AssertionError(kind)


KINDS = (
    "MonteCarloResult",
    "Comparison",
    "TailResult",
    "SweepTable",
    "OptimizationResult",
    "SensitivityResult",
    "IdentificationResult",
    "BatchResult",
    "Trace",
)


@pytest.fixture(scope="module", params=KINDS)
def result(request: pytest.FixtureRequest) -> Result:
    return _make(request.param)


def _bits(r: Result) -> tuple[str, dict[str, tuple[str, tuple[int, ...], bytes]]]:
    """Everything a result saves, as JSON text and each array's dtype, shape and bytes."""
    meta, arrays = r.saved()
    out = {k: (a.dtype.str, a.shape, np.ascontiguousarray(a).tobytes()) for k, a in arrays.items()}
    return json.dumps(meta, sort_keys=True), out


def test_every_result_type_uses_the_protocol(result):
    assert type(result).__name__ in KINDS and isinstance(result, Result)


def test_save_and_load_give_the_same_bits(result, tmp_path):
    path = result.save(tmp_path / "r.npz")
    again = type(result).load(path)
    assert type(again) is type(result)
    assert _bits(again) == _bits(result)
    # and a field read directly: the same floats, not merely close ones
    if hasattr(result, "table"):
        for k, v in result.table.items():
            assert (
                np.array_equal(again.table[k], v, equal_nan=True)
                and again.table[k].dtype == v.dtype
            )


def test_a_changed_member_is_refused_naming_the_file(result, tmp_path):
    path = result.save(tmp_path / "r.npz")
    with np.load(path) as data:
        members = {k: data[k] for k in data.files}
    meta = json.loads(str(members[METADATA]))
    meta["tillvib_version"] = "0.0.0-forged"  # a valid archive, a changed content
    members[METADATA] = np.array(json.dumps(meta, sort_keys=True))
    forged = tmp_path / "forged.npz"
    np.savez_compressed(forged, **members)
    with pytest.raises(ParameterError, match=r"forged\.npz.*checksum") as err:
        type(result).load(forged)
    assert err.value.path == str(forged)


def test_flipped_bits_and_a_missing_checksum_are_refused(result, tmp_path):
    path = result.save(tmp_path / "r.npz")
    raw = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:  # a byte inside the metadata member's data
        info = z.getinfo(f"{METADATA}.npy")
    at = info.header_offset + 30 + len(info.filename) + len(info.extra) + info.compress_size // 2
    raw[at] ^= 0xFF
    damaged = tmp_path / "damaged.npz"
    damaged.write_bytes(bytes(raw))
    with pytest.raises(ParameterError, match=r"damaged\.npz"):
        type(result).load(damaged)
    with np.load(path) as data:
        members = {k: data[k] for k in data.files if k != CHECKSUM}
    bare = tmp_path / "bare.npz"
    np.savez_compressed(bare, **members)
    if type(result).__name__ == "MonteCarloResult":  # files of tillvib before the checksum
        assert _bits(type(result).load(bare)) == _bits(result)
    else:
        with pytest.raises(ParameterError, match=r"bare\.npz.*no content_sha256"):
            type(result).load(bare)


def test_a_file_of_another_kind_is_refused(result, tmp_path):
    path = result.save(tmp_path / "r.npz")
    other = tillvib.Trace if type(result) is not tillvib.Trace else tillvib.BatchResult
    with pytest.raises(ParameterError, match=rf"r\.npz.*holds a {type(result).__name__}"):
        other.load(path)


def test_html_renders_every_table(result):
    html = result._repr_html_()
    assert html.startswith('<div class="tillvib">') and html.count("<table") == len(
        result.html_tables()
    )
    for table in result.html_tables():
        assert f">{table.caption}</caption>".replace("&", "&amp;") in html or table.caption in html


def test_the_table_or_why_there_is_none(result):
    pd = pytest.importorskip("pandas")
    frame = result.to_pandas()
    assert isinstance(frame, pd.DataFrame) and len(frame) > 0
    assert "tillvib_version" in frame.attrs
    xr = pytest.importorskip("xarray")
    assert isinstance(result.to_xarray(), xr.Dataset)


def test_plot_or_a_reason(result, tmp_path):
    if type(result).no_plot:
        with pytest.raises(ParameterError, match="has no plot: "):
            result.plot()
        return
    pytest.importorskip("matplotlib")
    out = tmp_path / "figure.png"
    result.plot(path=out)
    assert out.stat().st_size > 1000


@pytest.mark.parametrize(
    "entry",
    [
        {"$dataclass": "tillvib.plotting.animation:shutil.rmtree", "fields": {"path": "x"}},
        {"$dataclass": "os:system", "fields": {}},
        {"$object": "tillvib.files:Path", "dict": {"$dict": []}, "speed": None},
        {"$result": "tillvib.campaign_stats:Interval", "meta": {}, "arrays": []},
    ],
)
def test_a_file_naming_something_else_than_a_tillvib_class_is_refused(entry, tmp_path):
    """A forged file cannot make load() call anything: only tillvib's own classes, of
    the kind the entry says, are built (with a checksum that matches: the forger can
    compute one)."""
    from tillvib.npzfile import content_hash

    victim = tmp_path / "x"
    victim.mkdir()
    members = {
        METADATA: np.array(
            json.dumps(
                {"kind": "SensitivityResult", "format": 1, "fields": {"metric": entry}},
                sort_keys=True,
            )
        )
    }
    members[CHECKSUM] = np.array(content_hash(members))
    forged = tmp_path / "forged.npz"
    np.savez_compressed(forged, **members)
    with pytest.raises(ParameterError, match=r"forged\.npz.*not one of tillvib's classes"):
        tillvib.design.SensitivityResult.load(forged)
    assert victim.exists()
