"""Results that display themselves (issue 15, item 4): each result's ``_repr_html_`` is
valid HTML holding every figure beside its unit, hostile text is escaped, and the
pandas and xarray exports round-trip the values exactly with units and provenance.

The HTML is read back with :class:`html.parser.HTMLParser` (tags must balance, text is
compared after the parser has decoded it); the figures are formatted here with
``f"{x:.6g}"``, the six significant digits the tables promise, from the results'
own attributes; units are checked against their definitions (the engine's STATISTICS,
the docs/model.md §2.6 table, the getters' own docstrings).
"""

from __future__ import annotations

import hashlib
import json
import re
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import tillvib
from tillvib import Implement, ParameterError, _core
from tillvib.design.metrics import METRICS
from tillvib.design.paths import parameter_unit
from tillvib.montecarlo import CAMPAIGN_UNITS

ROOT = Path(__file__).resolve().parents[1]
HOSTILE = "<script>alert('x')</script>&amp;"


class Parsed(HTMLParser):
    """Tags (checked to balance), and the text of every cell grouped by table row."""

    def __init__(self, text: str) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.tags: list[str] = []
        self.rows: list[list[str]] = []
        self.text: list[str] = []
        self._cell: list[str] | None = None
        self.feed(text)
        self.close()
        assert not self.stack, f"unclosed tags {self.stack}"

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.stack.append(tag)
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_startendtag(self, tag, attrs):
        raise AssertionError(f"self-closing <{tag}/> in a table")

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"</{tag}> closes {self.stack[-1:]}"
        self.stack.pop()
        if tag in ("td", "th"):
            assert self._cell is not None
            self.rows[-1].append("".join(self._cell))
            self._cell = None

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)

    @property
    def cells(self) -> set[str]:
        return {c for row in self.rows for c in row}


def parse(obj) -> Parsed:
    html = obj._repr_html_()
    assert isinstance(html, str)
    page = Parsed(html)
    assert "table" in page.tags and "script" not in page.tags
    assert page.tags.count("table") == html.count("</table>")
    return page


def f6(x) -> str:
    return f"{float(x):.6g}"


ROW = Implement.preset("row-unit")  # parallelogram hitch: one mode
CULTIVATOR = Implement.preset("cultivator")  # pin hitch: two modes


# ---------------------------------------------------------------- the core's classes


@pytest.mark.parametrize("implement", [ROW, CULTIVATOR], ids=["row-unit", "cultivator"])
def test_equilibrium_shows_every_figure_with_its_unit(implement):
    eq = implement.equilibrium()
    units = dict(tillvib.implement.Equilibrium.UNITS)
    rows = parse(eq).rows
    for j, q in enumerate(eq.q):
        assert [f"q[{j}]", f6(q), units["q"]] in rows
    for name in ("roller_load", "penetration"):
        for roller, v in zip(("front", "rear"), getattr(eq, name), strict=True):
            assert [f"{name} ({roller})", f6(v), units[name]] in rows
    assert ["working_depth", f6(eq.working_depth), "m"] in rows
    assert ["residual", f6(eq.residual), units["residual"]] in rows
    for roller, touching in zip(("front", "rear"), eq.in_contact, strict=True):
        assert [f"in_contact ({roller})", "yes" if touching else "no", ""] in rows


def test_lifted_roller_warning_is_shown():
    params = ROW.to_dict()
    params["h_a"] = 0.6  # the hitch raised: both rollers clear the soil
    eq = Implement.from_dict(params).equilibrium()
    assert len(eq.warnings) == 3 and eq.in_contact == (False, False)
    text = "".join(parse(eq).text)
    for w in eq.warnings:
        assert w in text


@pytest.mark.parametrize(
    "cls",
    [
        tillvib.implement.Equilibrium,
        tillvib.implement.Mode,
        tillvib.paper.CharacteristicPoints,
        tillvib.paper.CharacteristicPoint,
    ],
)
def test_core_units_match_the_getters_docstrings(cls):
    # two statements of the unit in the core: the UNITS attribute and the getter's doc
    for name, unit in cls.UNITS:
        if unit != "1":
            doc = getattr(cls, name).__doc__
            assert re.search(rf"(^|[\s,(]){re.escape(unit)}([\s.,)]|$)", doc), (name, doc)


@pytest.mark.parametrize("implement", [ROW, CULTIVATOR], ids=["row-unit", "cultivator"])
def test_modes_show_each_natural_frequency(implement):
    modes = implement.modes()
    assert isinstance(modes, list) and len(modes) == implement.dof
    assert modes == list(implement.linearize().modes()) or all(
        a.natural_frequency == b.natural_frequency
        for a, b in zip(modes, implement.linearize().modes(), strict=True)
    )
    page = parse(modes)
    assert "natural_frequency [Hz]" in page.rows[0] and "eigenvalue [1/s]" in page.rows[0]
    for i, m in enumerate(modes):
        row = page.rows[i + 1]
        assert row[:4] == [
            str(i + 1),
            f6(m.natural_frequency),
            f6(m.damping_ratio),
            f6(m.damped_frequency),
        ]
        one = parse(m).rows
        assert ["natural_frequency", f6(m.natural_frequency), "Hz"] in one
        assert ["damping_ratio", f6(m.damping_ratio), "1"] in one
        assert ["damped_frequency", f6(m.damped_frequency), "Hz"] in one
        lam = complex(m.eigenvalue)
        sign = "+" if lam.imag >= 0 else "−"
        assert ["eigenvalue", f"{f6(lam.real)} {sign} {f6(abs(lam.imag))}j", "1/s"] in one
        assert len([r for r in one if r[0].startswith("shape[")]) == implement.dof


def test_characteristic_points_of_an_underdamped_response():
    # a φ̈ + b φ̇ + c φ = d with n = 0.1 < k = 2: underdamped, points A and B exist
    points = _core.paper_characteristic_points(1.0, 0.2, 4.0, 0.1, 0.5, 10.0)
    assert points.periodic
    units = dict(tillvib.paper.CharacteristicPoints.UNITS)
    page = parse(points)
    assert ["regime", points.regime, ""] in page.rows
    for name in ("phi_inf", "n", "k", "damped_frequency"):
        assert [name, f6(getattr(points, name)), units[name]] in page.rows
    header = ["point", "time [s]", "phi [rad]", "delta_z [m]", "height [m]"]
    assert header in page.rows
    for name in ("A", "B"):
        p = getattr(points, name)
        assert [name, f6(p.time), f6(p.phi), f6(p.delta_z), f6(p.height)] in page.rows
        assert ["time", f6(p.time), "s"] in parse(p).rows
    assert points.statement in "".join(page.text)
    # k = √(c/a) = 2 rad/s and n = b/(2a) = 0.1 1/s: the displayed figures are these
    assert ["k", "2", "rad/s"] in page.rows and ["n", "0.1", "1/s"] in page.rows


def test_characteristic_points_of_an_aperiodic_response():
    points = _core.paper_characteristic_points(1.0, 10.0, 1.0, 0.1, 0.5, 10.0)
    assert not points.periodic
    page = parse(points)
    assert page.tags.count("table") == 1  # no table of points
    assert ["damped_frequency", "—", "rad/s"] in page.rows
    assert points.statement in "".join(page.text)


# ---------------------------------------------------------------- the implement


def model_md_units() -> dict[str, str]:
    """The unit column of the docs/model.md §2.6 table, by parameter path."""
    text = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    section = text.split("### 2.6 Parameter names", 1)[1].split("\n\n**Presets**", 1)[0]
    out: dict[str, str] = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 5 or not cells[0].startswith("`"):
            continue
        unit = cells[2]
        for name in re.findall(r"`([^`]+)`", cells[0]):
            if name.startswith("."):
                name = "rollers[i]" + name
            out[name] = unit
    return out


def test_parameter_units_are_those_of_the_model_specification():
    documented = model_md_units()
    same = {"—": ("", "1")}
    for name, unit in _core.IMPLEMENT_PARAMETER_UNITS.items():
        assert unit in same.get(documented[name], (documented[name],)), name
    for name, unit in _core.ROLLER_PARAMETER_UNITS.items():
        doc = documented[f"rollers[i].{name}"]
        assert unit in same.get(doc, (doc,)), name
    assert set(_core.IMPLEMENT_PARAMETER_UNITS) == set(_core.IMPLEMENT_PARAMETERS)
    assert set(_core.ROLLER_PARAMETER_UNITS) == set(_core.ROLLER_PARAMETERS)
    assert parameter_unit("rollers.1.k") == "N/m^p" and parameter_unit("e.1") == "m"
    assert parameter_unit("l_ab") == "m" and parameter_unit("rollers") == ""


@pytest.mark.parametrize("implement", [ROW, CULTIVATOR], ids=["row-unit", "cultivator"])
def test_implement_shows_parameters_rollers_equilibrium_and_modes(implement):
    page = parse(implement)
    params = implement.to_dict()
    units = model_md_units()
    for name, value in params.items():
        if name == "rollers":
            continue
        if isinstance(value, list):
            for c, v in zip("xz", value, strict=True):
                assert [f"{name}.{c}", f6(v), units[name]] in page.rows
        elif isinstance(value, str):
            assert [name, value, ""] in page.rows
        else:
            assert [name, f6(value), units[name]] in page.rows
    for key in _core.ROLLER_PARAMETERS:
        front, rear = (r[key] for r in params["rollers"])
        unit = units[f"rollers[i].{key}"].replace("—", "1")
        assert [key, f6(front), f6(rear), unit] in page.rows
    for m in implement.modes():
        assert f6(m.natural_frequency) in page.cells
    eq = implement.equilibrium()
    assert ["working_depth", f6(eq.working_depth), "m"] in page.rows


def test_implement_without_equilibrium_still_displays():
    params = ROW.to_dict()
    params["tau_h"] = -5000.0  # the preload lifts the tool off the ground: no equilibrium
    implement = Implement.from_dict(params)
    with pytest.raises(tillvib.UnstableError) as err:
        implement.equilibrium()
    page = parse(implement)
    assert f"no equilibrium: UnstableError: {err.value}" in page.text
    assert ["tau_h", "-5000", "N·m"] in page.rows


# ---------------------------------------------------------------- campaigns


@pytest.fixture(scope="module")
def campaign():
    return tillvib.monte_carlo(ROW, "C", speed=3.0, duration=2.0, runs=5, seed=3, progress=False)


def test_campaign_shows_every_statistic_with_its_unit(campaign):
    page = parse(campaign)
    by_label = {row[0]: row for row in page.rows if row}
    for s in _core.STATISTICS:
        column = np.asarray(campaign.table[s.name], dtype=float)
        labels = [f"{s.name} (front)", f"{s.name} (rear)"] if s.per_roller else [s.name]
        for j, label in enumerate(labels):
            values = column[:, j] if s.per_roller else column
            row = by_label[label]
            assert row[-1] == s.unit
            assert row[1] == f6(np.mean(values))
            assert f6(np.min(values)) in row and f6(np.max(values)) in row
    settings = {
        "runs": "5",
        "seed": "3",
        "model": "nonlinear",
        "speed": "3",
        "duration": "2",
        "tolerance": "0.02",
    }
    for name, shown in settings.items():
        assert [name, shown, CAMPAIGN_UNITS.get(name, "")] in page.rows
    assert ["tillvib", tillvib.__version__, ""] in page.rows
    assert ["field", repr(campaign.field), ""] in page.rows
    # the pooled RMS: √(mean over runs of each run's mean square)
    pooled = np.sqrt(np.mean(campaign.table["rms_depth_deviation"] ** 2))
    assert by_label["pooled rms_depth_deviation"][1] == f6(pooled)
    assert repr(campaign).startswith("MonteCarloResult(runs=5, model='nonlinear'")


def test_hostile_text_is_escaped(campaign):
    import copy

    hostile = copy.copy(campaign)
    hostile.version = HOSTILE  # e.g. from the metadata of a file someone sent
    page = parse(hostile)
    assert ["tillvib", HOSTILE, ""] in page.rows

    def metric(implement, field, speed):
        if implement.to_dict()["l_ab"] > 0.45:
            raise ParameterError(f"<img src=x onerror=alert(1)> {HOSTILE}")
        return {HOSTILE: 1.0}

    table = tillvib.sweep(ROW, {"l_ab": [0.4, 0.5]}, "C", 2.0, metric=metric, workers=1)
    page = parse(table)
    assert "img" not in page.tags
    assert HOSTILE in page.rows[0]
    assert f"ParameterError: <img src=x onerror=alert(1)> {HOSTILE}" in page.cells


def sha256_of(params) -> str:
    text = json.dumps(params, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def check_campaign_provenance(attrs, result):
    assert attrs["runs"] == 5 and attrs["seed"] == 3 and attrs["model"] == "nonlinear"
    assert attrs["speed"] == 3.0 and attrs["duration"] == 2.0 and attrs["tolerance"] == 0.02
    assert attrs["dt"] == result.dt and attrs["warmup"] == result.warmup
    assert attrs["tillvib_version"] == tillvib.__version__
    assert attrs["format"] == "tillvib.MonteCarloResult/1"
    assert json.loads(attrs["implement"]) == json.loads(json.dumps(ROW.to_dict()))
    assert attrs["implement_sha256"] == sha256_of(json.loads(json.dumps(ROW.to_dict())))
    assert tillvib.Field.from_dict(json.loads(attrs["field"])) == tillvib.Field.iso8608("C")
    assert attrs["field_sha256"] == sha256_of(json.loads(attrs["field"]))
    assert json.loads(attrs["setting_units"])["speed"] == "m/s"
    for key in ("implement", "field", "format", "method", "tillvib_version"):
        assert isinstance(attrs[key], str)  # what netCDF and pandas keep as they are


def test_campaign_to_pandas_round_trips(campaign):
    pytest.importorskip("pandas")
    frame = campaign.to_pandas()
    assert np.array_equal(frame.index.to_numpy(), campaign.table["run"])
    for s in _core.STATISTICS:
        column = campaign.table[s.name]
        names = [f"{s.name}_front", f"{s.name}_rear"] if s.per_roller else [s.name]
        for j, name in enumerate(names):
            values = column[:, j] if s.per_roller else column
            assert frame[name].dtype == values.dtype
            assert np.array_equal(frame[name].to_numpy(), values)
            assert frame.attrs["units"][name] == s.unit
            assert frame.attrs["descriptions"][name] == s.description
    assert set(frame.attrs["units"]) == set(frame.columns)
    check_campaign_provenance(frame.attrs, campaign)


def test_campaign_to_xarray_round_trips(campaign):
    pytest.importorskip("xarray")
    ds = campaign.to_xarray()
    assert np.array_equal(ds["run"].values, campaign.table["run"])
    assert list(ds["roller"].values) == ["front", "rear"]
    for s in _core.STATISTICS:
        var = ds[s.name]
        assert var.dims == (("run", "roller") if s.per_roller else ("run",))
        assert var.dtype == campaign.table[s.name].dtype
        assert np.array_equal(var.values, campaign.table[s.name])
        assert var.attrs == {"units": s.unit, "description": s.description}
    rear = ds["liftoff_fraction"].sel(roller="rear").values
    assert np.array_equal(rear, campaign.table["liftoff_fraction"][:, 1])
    check_campaign_provenance(ds.attrs, campaign)
    assert all(isinstance(v, (str, int, float)) for v in ds.attrs.values())


def test_a_loaded_campaign_exports_the_same(campaign, tmp_path):
    pd = pytest.importorskip("pandas")
    back = tillvib.MonteCarloResult.load(campaign.save(tmp_path / "c.npz"))
    pd.testing.assert_frame_equal(back.to_pandas(), campaign.to_pandas(), check_exact=True)
    assert back.to_pandas().attrs == campaign.to_pandas().attrs


@pytest.mark.parametrize("module,extra", [("pandas", "pandas"), ("xarray", "xarray")])
def test_missing_optional_package_names_the_extra(campaign, monkeypatch, module, extra):
    monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    table = tillvib.sweep(ROW, {"l_ab": [0.4]}, "C", 2.0, workers=1)
    for obj in (campaign, table):
        with pytest.raises(ImportError, match=re.escape(f"pip install 'tillvib[{extra}]'")):
            getattr(obj, f"to_{module}")()


# ---------------------------------------------------------------- sweeps


@pytest.fixture(scope="module")
def sweep_table():
    grid = {"l_ab": [0.35, 0.4, 0.45], "speed": [2.0, 3.0]}
    return tillvib.sweep(ROW, grid, "C", 2.5, workers=1)


def test_sweep_shows_every_point_with_units(sweep_table):
    page = parse(sweep_table)
    units = sweep_table.units()
    header = page.rows[0]
    assert header[:3] == [
        "l_ab [m]",
        "speed [m/s]",
        f"rms_depth_deviation [{METRICS['rms_depth_deviation']}]",
    ]
    assert "natural_frequency_1 [Hz]" in header and "valid" in header
    assert units["speed"] == "m/s" and units["valid"] == "" and units["reason"] == ""
    names = sweep_table.keys()
    for i in range(len(sweep_table)):
        row = page.rows[i + 1]
        for name, cell in zip(names, row, strict=True):
            v = sweep_table[name][i]
            if isinstance(v, (bool, np.bool_)):
                assert cell == ("yes" if v else "no")
            elif isinstance(v, str):
                assert cell == v
            elif np.isnan(v):
                assert cell == "NaN"
            else:
                assert cell == f6(v)


def test_long_sweep_is_shortened():
    from tillvib.display import MAX_ROWS

    table = tillvib.sweep(ROW, {"l_ab": np.linspace(0.3, 0.5, 41)}, "C", 2.5, workers=1)
    page = parse(table)
    assert len(page.rows) == 1 + MAX_ROWS + 1
    assert page.rows[1][0] == f6(0.3) and page.rows[-1][0] == f6(0.5)
    assert "41 points" in "".join(page.text)


def check_sweep_provenance(attrs, table):
    assert attrs["method"] == "analytic" and json.loads(attrs["params"]) == ["l_ab", "speed"]
    assert json.loads(attrs["metrics"]) == table.metrics
    assert attrs["speed"] == 2.5 and attrs["tolerance"] == 0.02
    assert attrs["implement_sha256"] == sha256_of(json.loads(json.dumps(ROW.to_dict())))
    assert tillvib.Field.from_dict(json.loads(attrs["field"])) == tillvib.Field.iso8608("C")
    assert attrs["tillvib_version"] == tillvib.__version__


def test_sweep_to_pandas_round_trips(sweep_table):
    pytest.importorskip("pandas")
    frame = sweep_table.to_pandas()
    assert list(frame.columns) == sweep_table.keys()
    for name in sweep_table.keys():
        values = sweep_table[name]
        assert np.array_equal(frame[name].to_numpy(), values, equal_nan=values.dtype == float)
    assert frame.attrs["units"] == sweep_table.units()
    assert frame.attrs["units"]["l_ab"] == "m" and frame.attrs["units"]["load_share"] == "1"
    check_sweep_provenance(frame.attrs, sweep_table)


def test_sweep_to_xarray_round_trips(sweep_table):
    pytest.importorskip("xarray")
    ds = sweep_table.to_xarray()
    assert dict(ds.sizes) == {"l_ab": 3, "speed": 2}
    assert np.array_equal(ds["l_ab"].values, [0.35, 0.4, 0.45])
    assert ds["l_ab"].attrs["units"] == "m" and ds["speed"].attrs["units"] == "m/s"
    for name in sweep_table.metrics:
        var = ds[name]
        assert var.dims == ("l_ab", "speed") and var.attrs["units"] == METRICS[name]
        assert np.array_equal(var.values, sweep_table.grid(name), equal_nan=True)
        # each grid point found by its coordinates holds the table's row for it
        for i in range(len(sweep_table)):
            at = var.sel(l_ab=sweep_table["l_ab"][i], speed=sweep_table["speed"][i]).item()
            assert at == sweep_table[name][i] or (np.isnan(at) and np.isnan(sweep_table[name][i]))
    assert np.array_equal(ds["valid"].values, sweep_table.grid("valid"))
    check_sweep_provenance(ds.attrs, sweep_table)


def test_montecarlo_sweep_exports_its_campaign_options_and_interval_units():
    pytest.importorskip("pandas")
    table = tillvib.sweep(
        ROW,
        {"l_ab": [0.4]},
        "C",
        3.0,
        metric="rms_depth_deviation",
        method="montecarlo",
        runs=3,
        duration=2.0,
        seed=5,
    )
    frame = table.to_pandas()
    assert json.loads(frame.attrs["montecarlo"]) == {"runs": 3, "duration": 2.0, "seed": 5}
    assert frame.attrs["method"] == "montecarlo"
    for name in (
        "rms_depth_deviation",
        "rms_depth_deviation_ci_low",
        "rms_depth_deviation_ci_high",
    ):
        assert frame.attrs["units"][name] == "m"
        assert np.array_equal(frame[name].to_numpy(), table[name])
    assert frame.attrs["units"]["runs"] == ""
    page = parse(table)
    assert "rms_depth_deviation_ci_low [m]" in page.rows[0]
    assert f6(table["rms_depth_deviation"][0]) in page.rows[1]
