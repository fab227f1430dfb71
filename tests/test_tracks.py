"""A field across the row (issue 23, item 1): one surface read along tracks at any
lateral positions. Each track's spectrum is the field's, the cross-spectrum of two
tracks is the chosen coherence (3 standard errors over runs, per octave), the coherence
is the published form (against scipy), and a track is the same surface whatever the
other positions and dx."""

from __future__ import annotations

import math
import tempfile

import numpy as np
import pytest
from scipy import signal, special

import tillvib as tv

# the per-class parameters of Project Chrono's RandomSurfaceTerrain (omega_p, p), for
# the coherence [1 + (Omega b / omega_p)^w]^-p with w = 2, Omega = 2 pi n, b the spacing
CHRONO = {"A": (8.5, 3.5), "B": (5.3, 2.2), "C": (3.0, 1.3), "D": (1.6, 0.8), "E": (0.8, 0.5)}


def matern(w: float, s: np.ndarray) -> np.ndarray:
    """The coherence of an isotropic surface with tracks of PSD ~ n^-w at s = 2 pi n dy:
    the characteristic function of Student's t with w degrees of freedom over sqrt(w)."""
    nu = w / 2.0
    return 2.0 ** (1.0 - nu) / special.gamma(nu) * s**nu * special.kv(nu, s)


@pytest.mark.parametrize("w", [1.0, 1.5, 2.0, 3.0])
def test_the_isotropic_coherence_is_the_matern_form(w: float) -> None:
    field = tv.Field.psd(1e-4, w=w)
    n = np.geomspace(0.05, 10.0, 40)
    for dy in (0.01, 0.3, 0.76, 3.0):
        got = field.coherence_at(n, np.full_like(n, dy))
        want = matern(w, 2 * np.pi * n * dy)
        assert np.allclose(got, want, rtol=1e-11, atol=1e-14), (w, dy)
    if w == 2.0:  # s K1(s), and 1 at no distance
        s = 2 * np.pi * 0.5 * 0.4
        assert field.coherence_at(0.5, 0.4) == pytest.approx(s * special.k1(s), rel=1e-12)
        assert field.coherence_at(0.5, 0.0) == 1.0


@pytest.mark.parametrize("cls", sorted(CHRONO))
def test_the_chrono_coherence_is_the_published_form_with_its_class_parameters(cls: str) -> None:
    field = tv.Field.iso8608(cls)
    omega_p, p = CHRONO[cls]
    n, dy = np.meshgrid(np.geomspace(0.05, 10.0, 25), [0.05, 0.76, 1.8])
    want = (1.0 + (2 * np.pi * n * dy / omega_p) ** 2) ** -p
    assert np.allclose(field.coherence_at(n, dy, "chrono"), want, rtol=1e-13)
    mine = {"omega_p": omega_p, "p": p, "alpha": 2.0}
    assert np.allclose(field.coherence_at(n, dy, mine), want, rtol=1e-13)
    assert np.all(field.coherence_at(n, dy, "identical") == 1.0)
    assert np.all(field.coherence_at(n, dy, "independent") == 0.0)


LENGTH, DX = 300.0, 0.05
POSITIONS = [0.0, 0.3, 0.76]
BANDS = [(0.4, 0.8), (0.8, 1.6), (1.6, 3.2), (3.2, 6.4)]
NPERSEG = 2048


def band_means(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per band: each track's Welch PSD and each pair's real cross-spectrum, averaged
    over the band's bins (one-sided, m^3), and the bins."""
    f, pxx = signal.welch(rows, fs=1.0 / DX, nperseg=NPERSEG, axis=-1)
    pairs = [(0, 1), (0, 2), (1, 2)]
    pxy = np.array(
        [signal.csd(rows[a], rows[b], fs=1.0 / DX, nperseg=NPERSEG)[1].real for a, b in pairs]
    )
    masks = [(f >= lo) & (f < hi) for lo, hi in BANDS]
    return (
        np.array([[p[m].mean() for m in masks] for p in pxx]),
        np.array([[p[m].mean() for m in masks] for p in pxy]),
        f,
    )


@pytest.mark.parametrize("coherence", ["isotropic", "chrono"])
def test_each_track_has_the_fields_spectrum_and_each_pair_the_coherence(coherence: str) -> None:
    field = tv.Field.iso8608("C")
    runs = 160
    auto, cross = [], []
    for run in range(runs):
        rows = field.sample_tracks(LENGTH, DX, 11, POSITIONS, run=run, coherence=coherence)
        a, c, f = band_means(rows)
        auto.append(a)
        cross.append(c)
    auto, cross = np.array(auto), np.array(cross)  # runs x tracks|pairs x bands
    masks = [(f >= lo) & (f < hi) for lo, hi in BANDS]
    psd = field.sampled_psd(DX, f)
    pairs = [(0, 1), (0, 2), (1, 2)]
    for b, m in enumerate(masks):
        want = psd[m].mean()
        for t in range(len(POSITIONS)):
            mean = auto[:, t, b].mean()
            se = auto[:, t, b].std(ddof=1) / math.sqrt(runs)
            assert abs(mean - want) < 3 * se, (coherence, BANDS[b], t, mean / want, se / want)
        for k, (i, j) in enumerate(pairs):
            dy = POSITIONS[j] - POSITIONS[i]
            want = (psd[m] * field.coherence_at(f[m], np.full(m.sum(), dy), coherence)).mean()
            mean = cross[:, k, b].mean()
            se = cross[:, k, b].std(ddof=1) / math.sqrt(runs)
            assert abs(mean - want) < 3 * se, (coherence, BANDS[b], dy, mean, want, se)
            # and the test can tell the model from its limits in the bands where they differ
            if 0.15 < want / psd[m].mean() < 0.85:
                assert abs(mean - psd[m].mean()) > 3 * se and abs(mean) > 3 * se


def test_a_track_is_the_same_whatever_the_other_positions_and_dx() -> None:
    field = tv.Field.iso8608("C")
    for coherence in (
        "isotropic",
        "chrono",
        "independent",
        {"omega_p": 2.0, "p": 1.0, "alpha": 1.5},
    ):
        alone = field.sample_tracks(40.0, 0.04, 5, [0.76], run=2, coherence=coherence)
        many = field.sample_tracks(40.0, 0.04, 5, [-3.0, 0.76, 12.5], run=2, coherence=coherence)
        fine = field.sample_tracks(40.0, 0.01, 5, [0.76], run=2, coherence=coherence)
        assert np.array_equal(alone[0], many[1]), coherence
        assert np.array_equal(fine[0, ::4][: alone.shape[1]], alone[0]), coherence
        assert not np.array_equal(many[0], many[1])


def test_identical_tracks_are_the_sample_and_independent_ones_are_uncorrelated() -> None:
    field = tv.Field.iso8608("C")
    rows = field.sample_tracks(40.0, 0.05, 5, [0.0, 2.0], run=3, coherence="identical")
    one = field.sample(40.0, 0.05, 5, run=3)
    assert np.array_equal(rows[0], one) and np.array_equal(rows[1], one)
    # zero-lag correlation of two independent tracks over runs: ~N(0, 1/runs)
    x = np.array(
        [
            field.sample_tracks(40.0, 0.05, 5, [0.0, 0.001], run=r, coherence="independent")[:, 400]
            for r in range(400)
        ]
    )
    r = np.corrcoef(x[:, 0], x[:, 1])[0, 1]
    assert abs(r) < 3 / math.sqrt(400)


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"coherence": "sideways"}, "coherence"),
        ({"coherence": {"omega_p": 3.0, "p": 1.0, "alpha": 2.5}}, "alpha"),
        ({"coherence": {"omega_p": 3.0, "p": 1.0, "alpha": 0.5}}, "alpha"),
        ({"coherence": {"omega_p": 3.0, "p": 1.0}}, "alpha"),
        ({"coherence": {"omega_p": 3.0, "p": 1.0, "alpha": 2.0, "b": 1.0}}, "coherence.b"),
        ({"coherence": 7}, "coherence"),
        ({"positions": [0.0, 60.0]}, "positions[1]"),
        ({"positions": [float("nan")]}, "positions[0]"),
        ({"positions": []}, "positions"),
        ({"positions": "0.76"}, "positions"),
        ({"directions": 0}, "directions"),
        ({"directions": 10**6}, "directions"),
    ],
)
def test_bad_inputs_name_the_parameter(kwargs: dict, parameter: str) -> None:
    args = {"length": 40.0, "dx": 0.05, "seed": 1, "positions": [0.0, 0.76], **kwargs}
    with pytest.raises(tv.ParameterError) as err:
        tv.Field.iso8608("C").sample_tracks(**args)
    assert err.value.parameter == parameter


def test_fields_a_coherence_does_not_fit_are_refused_by_name() -> None:
    measured = tv.Field.measured(np.linspace(0.0, 50.0, 501), np.zeros(501))
    with pytest.raises(tv.ParameterError) as err:
        measured.sample_tracks(40.0, 0.1, 1, [0.0, 1.0])
    assert err.value.parameter == "coherence"
    with pytest.raises(tv.ParameterError) as err:  # the coherence of what it cannot read
        measured.coherence_at(1.0, 0.76)
    assert err.value.parameter == "coherence"
    assert measured.coherence_at(1.0, 0.76, "identical") == 1.0
    assert measured.sample_tracks(40.0, 0.1, 1, [0.0, 1.0], coherence="identical").shape == (2, 401)
    with pytest.raises(tv.ParameterError) as err:
        tv.Field.psd(1e-4, w=0.8).sample_tracks(40.0, 0.05, 1, [0.0])
    assert err.value.parameter == "coherence" and "w >= 1" in str(err.value)
    with pytest.raises(tv.ParameterError) as err:
        tv.Field.psd(1e-4).sample_tracks(40.0, 0.05, 1, [0.0], coherence="chrono")
    assert err.value.parameter == "coherence"
    with pytest.raises(tv.ParameterError) as err:
        tv.Field.iso8608("F").sample_tracks(40.0, 0.05, 1, [0.0], coherence="chrono")
    assert err.value.parameter == "coherence"


# ---- the soil across the row (docs/model.md §3.9) ----

SOIL = tv.SoilVariability(0.3, 5.0, lateral_correlation_length=2.0)


def test_the_soil_on_each_track_is_the_soils_and_neighbours_correlate_by_the_lateral_length() -> (
    None
):
    # at the grid nodes (dx = d) the factor is exp(g - s2/2) exactly: each track's g has
    # variance s2 and two tracks' g the correlation exp(-dy/L_y), pooled over X and runs
    positions = [0.0, 0.76, 3.0]
    d, s2 = SOIL.spacing, SOIL.log_variance
    runs, n = 200, 641
    g = np.stack(
        [np.log(SOIL.sample_tracks(5, run, d, n, positions)) + s2 / 2 for run in range(runs)]
    )  # (runs, tracks, n)
    f = np.exp(g - s2 / 2)
    # per run, then over runs: the standard errors count each run once
    mean_f = f.mean(axis=2)
    for t in range(3):
        m, se = mean_f[:, t].mean(), mean_f[:, t].std(ddof=1) / math.sqrt(runs)
        assert abs(m - 1.0) < 4 * se, (t, m, se)
        var = (g[:, t] ** 2).mean(axis=1)
        assert abs(var.mean() - s2) < 4 * var.std(ddof=1) / math.sqrt(runs), t
    for p, q in [(0, 1), (1, 2), (0, 2)]:
        prod = (g[:, p] * g[:, q]).mean(axis=1) / s2
        want = math.exp(-abs(positions[p] - positions[q]) / 2.0)
        se = prod.std(ddof=1) / math.sqrt(runs)
        assert abs(prod.mean() - want) < 4 * se, (p, q, prod.mean(), want, se)
        # and it tells the lateral length from the limits
        assert abs(prod.mean() - 1.0) > 4 * se and abs(prod.mean()) > 4 * se


def test_the_soils_limits_and_its_bits() -> None:
    along = tv.SoilVariability(0.3, 5.0)
    same = tv.SoilVariability(0.3, 5.0, lateral_correlation_length=math.inf)
    one = along.sample(3, 1, 0.1, 500)
    assert all(np.array_equal(row, one) for row in same.sample_tracks(3, 1, 0.1, 500, [0.0, 2.0]))
    # a track's soil does not depend on the other positions, nor factor on modes' default
    rows = SOIL.sample_tracks(3, 1, 0.1, 500, [-1.0, 0.76, 9.0], factor=False)
    alone = SOIL.sample_tracks(3, 1, 0.1, 500, [0.76], factor=False, modes=16)
    assert np.array_equal(rows[1], alone[0])
    # and it is the same soil at every dx: at X = 0.1 i from a read at dx = 0.05
    fine = SOIL.sample_tracks(3, 1, 0.05, 999, [-1.0, 0.76, 9.0], factor=False)
    assert np.allclose(fine[:, ::2], rows, rtol=0, atol=1e-15)
    assert along.lateral_correlation_length == 5.0
    assert tv.SoilVariability(0.3, 5.0, lateral_correlation_length=5.0) == along
    assert SOIL != along


def test_the_lateral_length_travels_through_tables_and_reprs() -> None:
    from tillvib.field import as_soil, soil_to_dict

    table = {"cv": 0.3, "correlation_length": 5.0, "lateral_correlation_length": 2.0}
    assert as_soil(table) == SOIL
    assert as_soil(soil_to_dict(SOIL)) == SOIL
    assert "lateral_correlation_length" not in soil_to_dict(tv.SoilVariability(0.3, 5.0))
    assert (
        as_soil({**table, "lateral_correlation_length": math.inf}).lateral_correlation_length
        == math.inf
    )
    field = tv.Field.iso8608("C", soil=SOIL)
    assert tv.Field.from_dict(field.to_dict()) == field
    assert "lateral_correlation_length=2" in repr(field) and "lateral_correlation_length=2" in repr(
        SOIL
    )


@pytest.mark.parametrize(
    ("make", "parameter"),
    [
        (
            lambda: tv.SoilVariability(0.3, 5.0, lateral_correlation_length=-1.0),
            "soil.lateral_correlation_length",
        ),
        (
            lambda: tv.SoilVariability(0.3, 5.0, lateral_correlation_length=math.nan),
            "soil.lateral_correlation_length",
        ),
        (
            lambda: tv.SoilVariability(0.3, 5.0, lateral_correlation_length="2"),
            "soil.lateral_correlation_length",
        ),
        (
            lambda: tv.Field.iso8608(
                "C", soil={"cv": 0.3, "correlation_length": 5.0, "lateral_correlation_length": True}
            ),
            "soil.lateral_correlation_length",
        ),
        (lambda: SOIL.sample_tracks(0, 0, 0.1, 10, [0.0], modes=0), "modes"),
        (lambda: SOIL.sample_tracks(0, 0, 0.1, 10, [60.0]), "positions[0]"),
        (lambda: SOIL.sample_tracks(0, 0, 0.1, 10, []), "positions"),
        (lambda: SOIL.sample_tracks(0, 0, -0.1, 10, [0.0]), "dx"),
    ],
)
def test_bad_soil_inputs_name_the_parameter(make, parameter: str) -> None:
    with pytest.raises(tv.ParameterError) as err:
        make()
    assert err.value.parameter == parameter


# ---- a survey of parallel lines (docs/model.md §3.9) ----


def survey_lines() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Four lines at y = -0.76, 0, 0.76, 1.52 m on an uneven x (0 to 60 m), each its own
    sum of sines."""
    rng = np.random.default_rng(3)
    x = np.sort(np.concatenate([[0.0, 60.0], rng.uniform(0.0, 60.0, 1198)]))
    y = np.array([-0.76, 0.0, 0.76, 1.52])
    z = np.stack([0.01 * np.sin((j + 1.3) * x) + 0.004 * np.cos(0.7 * x + j) for j in range(4)])
    return x, y, z


def test_a_survey_across_the_row_reads_its_lines_and_interpolates_between_them() -> None:
    x, y, z = survey_lines()
    field = tv.Field.measured(x, z, y=y)
    length, dx = 50.0, 0.05
    # at a line's position, that line resampled, bit for bit (the default coherence)
    rows = field.sample_tracks(length, dx, 0, list(y))
    for j in range(4):
        alone = tv.Field.measured(x, z[j]).sample(length, dx, 0)
        assert np.array_equal(rows[j], alone), j
    # one track (sample, a simulation) is the line at y = 0, whatever the seed
    assert np.array_equal(field.sample(length, dx, 7, run=3), rows[1])
    assert np.array_equal(field.survey_z, z[1])
    # between the lines, linear in y then in x (numpy's interp, independently)
    xs = np.arange(rows.shape[1]) * dx + x[0]
    for pos in (-0.5, 0.2, 1.0, 1.52):
        j = min(int(np.searchsorted(y, pos, side="right")) - 1, 2)
        t = (pos - y[j]) / (y[j + 1] - y[j])
        want = np.interp(xs, x, (1 - t) * z[j] + t * z[j + 1])
        got = field.sample_tracks(length, dx, 0, [pos])[0]
        assert np.allclose(got, want, rtol=0, atol=1e-16), pos
    # the track at 0.2 m is the same whatever the other positions, and so is "identical"
    among = field.sample_tracks(length, dx, 0, [1.0, 0.2, -0.76], coherence="surveyed")
    assert np.array_equal(among[1], field.sample_tracks(length, dx, 0, [0.2])[0])
    same = field.sample_tracks(length, dx, 0, [-0.5, 1.0], coherence="identical")
    assert np.array_equal(same[0], rows[1]) and np.array_equal(same[1], rows[1])


def test_a_survey_across_the_row_travels_through_tables_pickles_and_csv(tmp_path) -> None:
    import pickle

    x, y, z = survey_lines()
    field = tv.Field.measured(x[:50], z[:, :50], y=y)
    d = field.to_dict()
    assert d["y"] == y.tolist() and np.array_equal(np.array(d["z"]), z[:, :50])
    assert tv.Field.from_dict(d) == field
    assert pickle.loads(pickle.dumps(field)) == field
    assert np.array_equal(field.survey_y, y) and np.array_equal(field.survey_lines, z[:, :50])
    assert "4 lines from -0.76 to 1.52 m" in repr(field)
    one = tv.Field.measured(x[:50], z[1, :50])
    assert one.survey_y is None and one.survey_lines is None
    assert one != field and "y" not in one.to_dict()
    # a CSV of x and one column per line, the header giving each line's y
    path = tmp_path / "lines.csv"
    body = "\n".join(
        ",".join(repr(float(v)) for v in row) for row in np.vstack([x[:50], z[:, :50]]).T
    )
    path.write_text("# four lines\nx,-0.76,0,0.76,1.52\n" + body + "\n")
    read = tv.Field.from_csv(path)
    assert read == field
    # and as a TOML field, relative to its file
    from tillvib.field import as_field

    assert as_field({"measured": "lines.csv"}, base_dir=tmp_path) == field
    bad = tmp_path / "short.csv"
    bad.write_text("x,-0.76,0\n0,0,0\n1,0.01\n")
    with pytest.raises(tv.ParameterError) as err:
        tv.Field.from_csv(bad)
    assert err.value.parameter == "path" and "line 3" in str(err.value)
    assert "3, x and one per line" in str(err.value)


@pytest.mark.parametrize(
    ("make", "parameter"),
    [
        (lambda x, y, z: tv.Field.measured(x, z[:, :-1], y=y), "z"),
        (lambda x, y, z: tv.Field.measured(x, z[0], y=y), "z"),
        (lambda x, y, z: tv.Field.measured(x, z[:1], y=y[:1]), "y"),
        (lambda x, y, z: tv.Field.measured(x, z, y=y + 1.0), "y"),
        (lambda x, y, z: tv.Field.measured(x, z, y=y[::-1]), "y[1]"),
        (lambda x, y, z: tv.Field.measured(x, z, y=[-0.76, 0.0, np.nan, 1.52]), "y[2]"),
        (lambda x, y, z: tv.Field.measured(x, z, y="0,1"), "y"),
        (lambda x, y, z: tv.Field.measured(x, np.where(z == z[2, 7], np.inf, z), y=y), "z[2][7]"),
        (
            lambda x, y, z: tv.Field.measured(x, z, y=y).sample_tracks(50.0, 0.1, 0, [1.6]),
            "positions[0]",
        ),
        (
            lambda x, y, z: tv.Field.measured(x, z, y=y).sample_tracks(
                50.0, 0.1, 0, [0.0], coherence="isotropic"
            ),
            "coherence",
        ),
        (
            lambda x, y, z: tv.Field.measured(x, z, y=y).coherence_at(1.0, 0.5, "surveyed"),
            "coherence",
        ),
        (
            lambda x, y, z: tv.Field.measured(x, z[0]).sample_tracks(
                50.0, 0.1, 0, [0.0], coherence="surveyed"
            ),
            "coherence",
        ),
        (
            lambda x, y, z: tv.Field.iso8608("C").sample_tracks(
                50.0, 0.05, 0, [0.0], coherence="surveyed"
            ),
            "coherence",
        ),
    ],
)
def test_bad_surveys_across_the_row_name_the_parameter(make, parameter: str) -> None:
    x, y, z = survey_lines()
    with pytest.raises(tv.ParameterError) as err:
        make(x, y, z)
    assert err.value.parameter == parameter, str(err.value)


# ---- a field read along one track across the row (docs/model.md §3.9) ----


@pytest.mark.parametrize("coherence", ["isotropic", "chrono", "independent"])
def test_a_track_of_a_field_is_that_row_for_every_reader(coherence: str) -> None:
    from tillvib.montecarlo import monte_carlo

    field = tv.Field.iso8608("C", soil=SOIL)
    track = field.track(0.76, coherence=coherence, directions=8)
    rows = field.sample_tracks(
        30.0, 0.05, 4, [-1.52, 0.76], run=2, coherence=coherence, directions=8
    )
    assert np.array_equal(track.sample(30.0, 0.05, 4, run=2), rows[1])
    assert np.array_equal(track.sample_runs(30.0, 0.05, 4, [0, 2])[1], rows[1])
    # a simulation rides on it: the run's profile is the track, its soil the soil's track
    imp = tv.Implement.preset("row-unit")
    speed, dt = 3.0, 2e-3
    tr = tv.simulate(imp, track, speed, 8.0, dt=dt, seed=4, run=2)
    dx = tr.surface_dx
    ref = track.sample((tr.surface.size - 1) * dx, dx, 4, run=2)
    assert ref.size == tr.surface.size
    assert np.allclose(tr.surface, ref, rtol=0, atol=1e-13 * np.abs(ref).max())
    assert not np.allclose(tr.surface, field.sample((ref.size - 1) * dx, dx, 4, run=2))
    plain = tv.simulate(imp, field, speed, 8.0, dt=dt, seed=4, run=2)
    assert not np.array_equal(tr.depth_deviation, plain.depth_deviation)
    # the track's law is the field's: the same analytic figures
    assert imp.depth_variance(speed, track) == imp.depth_variance(speed, field)
    if coherence == "isotropic":
        # and batches and campaigns on it keep their bits across threads and shards
        a = tv.batch(imp, track, speed, 6.0, runs=12, seed=5, threads=1).stats
        b = tv.batch(imp, track, speed, 6.0, runs=12, seed=5, threads=2).stats
        assert np.array_equal(a["rms_depth_deviation"], b["rms_depth_deviation"])
        c = monte_carlo(imp, track, speed, 6.0, 12, seed=5, shard_size=5, progress=False)
        assert np.array_equal(c.table["rms_depth_deviation"], a["rms_depth_deviation"])
        # a checkpointed campaign stores the track with its shards and resumes onto it
        with tempfile.TemporaryDirectory() as tmp:
            kw = {"seed": 5, "shard_size": 5, "checkpoint": tmp, "progress": False}
            first = monte_carlo(imp, track, speed, 6.0, 12, **kw)
            again = monte_carlo(imp, track, speed, 6.0, 12, **kw)
            assert np.array_equal(first.table["rms_depth_deviation"], a["rms_depth_deviation"])
            assert np.array_equal(again.table["rms_depth_deviation"], a["rms_depth_deviation"])
            with pytest.raises(tv.ParameterError, match=r"field\.track\.y"):  # another campaign
                monte_carlo(imp, field.track(0.5), speed, 6.0, 12, **kw)


def test_a_linear_campaign_on_a_track_matches_the_fields_analytic_sigma() -> None:
    from tillvib import campaign_stats
    from tillvib.montecarlo import monte_carlo

    imp = tv.Implement.preset("row-unit")
    field = tv.Field.iso8608("C", soil=SOIL)
    track = field.track(2.28)
    r = monte_carlo(imp, track, 3.0, 20.0, 48, seed=31, model="linear", progress=False)
    rms = campaign_stats.rms_interval(r.table["rms_depth_deviation"])
    assert (
        r.analytic_sigma()
        == monte_carlo(
            imp, field, 3.0, 20.0, 2, seed=31, model="linear", progress=False
        ).analytic_sigma()
    )
    assert abs(rms.estimate - r.analytic_sigma()) <= 3 * rms.stderr, rms


def test_a_track_travels_through_tables_pickles_reprs_and_toml() -> None:
    import pickle

    from tillvib.field import as_field

    field = tv.Field.iso8608("C", soil=SOIL)
    for coherence in ("isotropic", "chrono", {"omega_p": 2.0, "p": 0.9, "alpha": 1.5}):
        track = field.track(-0.76, coherence=coherence, directions=12)
        d = track.to_dict()
        assert d["track"]["y"] == -0.76 and d["track"]["directions"] == 12
        assert tv.Field.from_dict(d) == track
        assert pickle.loads(pickle.dumps(track)) == track
        assert track != field and track != field.track(0.76, coherence=coherence, directions=12)
        assert ".track(-0.76" in repr(track)
    assert field.track(0.5).track_spec == {"y": 0.5, "coherence": "isotropic", "directions": 16}
    assert field.track_spec is None and "track" not in field.to_dict()
    spec = {"class": "C", "track": {"y": 1.52, "coherence": "chrono"}}
    assert as_field(spec) == tv.Field.iso8608("C").track(1.52, coherence="chrono")
    # with soil set afterwards, the track stays
    assert field.track(0.5).with_soil(None) == tv.Field.iso8608("C").track(0.5)


@pytest.mark.parametrize(
    ("make", "parameter"),
    [
        (lambda f: f.track(math.nan), "track.y"),
        (lambda f: f.track(60.0), "track.y"),
        (lambda f: f.track("0.76"), "track.y"),
        (lambda f: f.track(0.0, directions=0), "track.directions"),
        (lambda f: f.track(0.0, coherence="surveyed"), "coherence"),
        (lambda f: f.track(0.0, coherence="sideways"), "coherence"),
        (lambda f: f.track(0.0).track(0.5), "track"),
        (lambda f: f.track(0.0).sample_tracks(30.0, 0.05, 0, [0.0]), "track"),
        (lambda f: tv.Field.measured([0.0, 1.0], [0.0, 0.0]).track(0.0), "field"),
        (
            lambda f: __import__("tillvib.field").field.as_field({"class": "C", "track": {"z": 1}}),
            "field.track.z",
        ),
        (
            lambda f: __import__("tillvib.field").field.as_field({"class": "C", "track": {}}),
            "field.track.y",
        ),
        (
            lambda f: __import__("tillvib.field").field.as_field(
                {"class": "C", "track": {"y": 99.0}}
            ),
            "field.track.y",
        ),
    ],
)
def test_bad_tracks_name_the_parameter(make, parameter: str) -> None:
    with pytest.raises(tv.ParameterError) as err:
        make(tv.Field.iso8608("C"))
    assert err.value.parameter == parameter, str(err.value)


def test_importance_sampling_on_a_track_agrees_with_the_exact_linear_probability() -> None:
    from tillvib import _core
    from tillvib.tails import _z

    row = tv.Implement.preset("row-unit")
    field = tv.Field.iso8608("C")
    track = field.track(0.76)

    def sim(f: tv.Field, **kw: object) -> _core.Simulation:
        return _core.Simulation(row, f, 3.33, 10.0, model="linear", **kw)

    probe = sim(track, importance_levels=[1.0])
    # the proposal is the field's: the track has its law
    assert probe.importance_sigma == sim(field, importance_levels=[1.0]).importance_sigma
    a = probe.importance_sigma * _z(1e-4)
    exact = sim(track, warmup=probe.warmup, tolerance=a).control_expectations()
    b = sim(track, tolerance=a, importance_levels=[a / probe.importance_sigma]).batch(
        7, list(range(400))
    )
    terms = np.exp(np.asarray(b.log_weights)) * np.asarray(b.statistics["exceedance_fraction"])
    se = terms.std(ddof=1) / math.sqrt(terms.size)
    assert abs(terms.mean() - exact.exceedance_fraction) <= 3 * se, (terms.mean(), se, exact)
    assert se < 0.3 * exact.exceedance_fraction  # and it saw the tail
