"""tillvib.Field as users call it (docs/model.md §3): spectra, synthesis statistics,
reproducibility, measured profiles, envelopes, I/O and errors."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import integrate, signal

import tillvib
from tillvib import Field, ParameterError

# ---- the class table and the Φ conversion (docs/model.md §3) ----------------------------

# G_d(n0) in 1e-6 m³, typed from docs/model.md §3 (16·4^k) — not computed by the code.
CLASS_TABLE = {
    "A": 16,
    "B": 64,
    "C": 256,
    "D": 1024,
    "E": 4096,
    "F": 16384,
    "G": 65536,
    "H": 262144,
}


@pytest.mark.parametrize("cls", list(CLASS_TABLE))
def test_class_table(cls):
    f = Field.iso8608(cls)
    assert f.psd_at(0.1) == pytest.approx(CLASS_TABLE[cls] * 1e-6, rel=1e-12)
    assert f.iso_class == cls
    # w = 2 power law: a decade up is a factor 100 down
    assert f.psd_at(1.0) == pytest.approx(CLASS_TABLE[cls] * 1e-8, rel=1e-12)


def test_phi_conversion_class_a():
    # Φ(Ω) = G_d(Ω/2π)/(2π): at Ω0 = 1 rad/m, n = 1/(2π) = 0.159 cycles/m, and
    # 16e-6 (0.1·2π)² / (2π) = 16e-6·0.02π = 1.005e-6 m³: docs/model.md's "1.0e-6" to the two
    # figures it quotes (it is not exactly 1e-6).
    f = Field.iso8608("A")
    phi = f.phi_at(1.0)
    assert phi == pytest.approx(16e-6 * 0.02 * math.pi, rel=1e-12)
    assert phi == pytest.approx(1.0e-6, abs=0.01e-6)
    assert tillvib.field.phi_from_gd(16e-6, 2.0, 1.0) == pytest.approx(phi, rel=1e-12)


def test_psd_at_is_vectorised_and_zero_outside_band():
    f = Field.psd(1e-4, 2.0, (0.1, 2.0))
    n = np.array([[0.05, 0.1], [1.0, 3.0]])
    g = f.psd_at(n)
    assert g.shape == (2, 2)
    np.testing.assert_allclose(g, [[0.0, 1e-4], [1e-6, 0.0]], rtol=1e-12)
    assert isinstance(f.psd_at(0.5), float)


@given(
    gd0=st.floats(1e-7, 1e-2),
    w=st.floats(0.0, 4.0),
    n_min=st.floats(0.005, 1.0),
    ratio=st.floats(1.5, 500.0),
)
def test_variance_is_the_integral_of_psd_at(gd0, w, n_min, ratio):
    f = Field.psd(gd0, w, (n_min, n_min * ratio))
    # independent quadrature of psd_at in log n
    val, _ = integrate.quad(
        lambda u: f.psd_at(math.exp(u)) * math.exp(u),
        math.log(n_min),
        math.log(n_min * ratio),
        epsabs=0,
        epsrel=1e-11,
    )
    assert f.variance() == pytest.approx(val, rel=1e-8)
    assert f.rms() == pytest.approx(math.sqrt(val), rel=1e-8)


# ---- synthesis statistics -----------------------------------------------------------

DX = 1.0 / 16.0  # Nyquist 8 cycles/m = n_max
BAND = (0.5, 8.0)
RUNS = 96
N_SAMPLES = 4096  # 256 m per run
NPERSEG = 1024  # Welch resolution 1/64 cycles/m = n_min/32


WELCH_CASES = {
    # name: (band, dx, w, samples per run, Welch segment, runs)
    "w1.5": (BAND, DX, 1.5, N_SAMPLES, NPERSEG, RUNS),
    "w2": (BAND, DX, 2.0, N_SAMPLES, NPERSEG, RUNS),
    "w3": (BAND, DX, 3.0, N_SAMPLES, NPERSEG, RUNS),
    "default-band": ((0.05, 10.0), 0.05, 2.0, 16384, 4096, 48),
    "iso-band": ((0.011, 2.83), 0.1, 2.0, 32768, 8192, 24),
    # the engine's spacing: synthesised at d_c = 1/(4 n_max) = 25 mm and interpolated
    "fine-dx-3mm": ((0.5, 10.0), 0.003, 2.0, 32768, 8192, 48),
}


@pytest.mark.parametrize("case", list(WELCH_CASES))
def test_welch_psd_matches_target_per_octave_and_slope(case):
    # Bias budget: the synthesis filter leaks <= 4 % of the lowest octave below n_min
    # (kernel >= 8/(n_min dx)); Hann leakage at a resolution of n_min/10 or finer adds
    # ~1-3 % there; noise: >= 300 Welch segments and >= 20 bins per octave put the
    # octave mean within ~1-2 %. Together well inside the ±10 % the issue asks for.
    band, dx, w, n, nperseg, runs = WELCH_CASES[case]
    f = Field.psd(1e-4, w, band)
    profiles = f.sample_runs((n - 1) * dx, dx, seed=2024, runs=list(range(runs)))
    freq, pxx = signal.welch(profiles, fs=1.0 / dx, nperseg=nperseg, axis=-1)
    mean_pxx = pxx.mean(axis=0)
    lo = band[0]
    while lo * 2 <= band[1] * (1 + 1e-12):
        inside = (freq >= lo) & (freq < 2 * lo)
        measured = mean_pxx[inside].sum()
        target = f.psd_at(freq[inside]).sum()
        assert measured == pytest.approx(target, rel=0.10), f"octave {lo}"
        lo *= 2
    # slope: least squares of log G on log n inside the band, clear of the edges
    inner = (freq > 1.2 * band[0]) & (freq < band[1] / 1.2)
    slope = np.polyfit(np.log(freq[inner]), np.log(mean_pxx[inner]), 1)[0]
    assert -slope == pytest.approx(w, abs=0.05)


def test_fine_spacing_images_are_suppressed():
    # the surface is made at d_c = 1/(4 n_max) = 25 mm and interpolated to dx = 3 mm:
    # above 1/d_c - n_max (the images of the band about multiples of the coarse rate)
    # the Welch PSD is >= 60 dB below the smallest in-band level G_d(n_max)
    f = Field.iso8608("C")  # default band 0.05-10 cycles/m
    dx, n_max = 0.003, f.band[1]
    d_c = 1 / (4 * n_max)
    profiles = f.sample_runs(((1 << 15) - 1) * dx, dx, seed=3, runs=list(range(16)))
    freq, pxx = signal.welch(profiles, fs=1.0 / dx, nperseg=4096, axis=-1)
    mean_pxx = pxx.mean(axis=0)
    images = freq >= 1 / d_c - n_max
    assert mean_pxx[images].max() < 1e-6 * f.psd_at(n_max)
    # while the top of the band is there (the octave below n_max to 10 %)
    top = (freq >= n_max / 2) & (freq < n_max)
    assert mean_pxx[top].sum() == pytest.approx(f.psd_at(freq[top]).sum(), rel=0.10)


def test_fine_spacing_extends_the_same_profile_whatever_the_threads():
    f = Field.iso8608("C")
    dx = 0.003  # synthesised at 25 mm with an 8192-tap kernel, interpolated
    runs = list(range(6))
    one = f.sample_runs(30.0, dx, 5, runs, threads=1)
    np.testing.assert_array_equal(f.sample_runs(30.0, dx, 5, runs, threads=2), one)
    np.testing.assert_array_equal(f.sample_runs(30.0, dx, 5, runs[::-1])[::-1], one)
    np.testing.assert_array_equal(f.sample(30.0, dx, 5, run=3), one[3])
    # a longer profile extends the same one: to rounding across coarse layouts, bit for
    # bit when both reach past K*d_c = 205 m (the same layout)
    longer = f.sample(120.0, dx, 5, run=3)
    np.testing.assert_allclose(
        longer[: one.shape[1]], one[3], rtol=0, atol=1e-13 * np.abs(one[3]).max()
    )
    long = f.sample(250.0, dx, 5, run=3)
    np.testing.assert_array_equal(f.sample(300.0, dx, 5, run=3)[: long.size], long)
    np.testing.assert_allclose(long[: longer.size], longer, rtol=0, atol=1e-13 * np.abs(long).max())


def test_variance_within_three_standard_errors():
    # each run's mean square has expectation ∫ G_d dn exactly (every sample has that
    # variance); the runs are independent, so their mean is within 3 SE of it
    f = Field.psd(1e-4, 2.0, BAND)
    profiles = f.sample_runs((N_SAMPLES - 1) * DX, DX, seed=99, runs=list(range(RUNS)))
    ms = (profiles**2).mean(axis=1)
    se = ms.std(ddof=1) / math.sqrt(len(ms))
    assert abs(ms.mean() - f.variance()) < 3 * se


def test_different_runs_are_uncorrelated():
    # heights at one position in runs 2i and 2i+1: N independent pairs, so the sample
    # correlation is ~N(0, 1/N) if the runs are independent
    f = Field.psd(1e-4, 2.0, BAND)
    n_pairs = 2000
    p = f.sample_runs(2.0, DX, seed=5, runs=list(range(2 * n_pairs)))
    for j in (0, 16, 32):
        rho = np.corrcoef(p[0::2, j], p[1::2, j])[0, 1]
        assert abs(rho) < 3 / math.sqrt(n_pairs)


# ---- reproducibility ----------------------------------------------------------------


def test_same_profile_whatever_threads_batches_order():
    f = Field.iso8608("D", band=(0.5, 8.0))
    runs = list(range(20))
    one = f.sample_runs(40.0, DX, 77, runs, threads=1)
    two = f.sample_runs(40.0, DX, 77, runs, threads=2)
    np.testing.assert_array_equal(one, two)
    # in batches of 3 and in reverse order
    batches = [f.sample_runs(40.0, DX, 77, runs[i : i + 3], threads=2) for i in range(0, 20, 3)]
    np.testing.assert_array_equal(np.vstack(batches), one)
    rev = f.sample_runs(40.0, DX, 77, runs[::-1])
    np.testing.assert_array_equal(rev[::-1], one)
    # any run alone, and a longer profile extends the same one
    np.testing.assert_array_equal(f.sample(40.0, DX, 77, run=13), one[13])
    np.testing.assert_array_equal(f.sample(80.0, DX, 77, run=13)[: one.shape[1]], one[13])
    # another seed or run differs
    assert not np.array_equal(f.sample(40.0, DX, 78, run=13), one[13])
    assert not np.array_equal(one[12], one[13])


# ---- measured profiles and envelopes -----------------------------------------------


def test_measured_resampling_is_linear_interpolation(tmp_path):
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.uniform(0.01, 0.05, 200))
    x -= x[0]
    z = 0.01 * np.sin(2 * np.pi * x / 1.3)
    path = tmp_path / "survey.csv"
    path.write_text("# surveyed\nx,z\n" + "".join(f"{a},{b}\n" for a, b in zip(x, z, strict=True)))
    f = Field.from_csv(path)
    assert f.kind == "measured"
    length = float(x[-1])
    got = f.sample(length, 0.02, seed=1)
    want = np.interp(np.arange(len(got)) * 0.02, x, z)
    np.testing.assert_allclose(got, want, atol=1e-15)
    # seed and run do not change a measured field
    np.testing.assert_array_equal(got, f.sample(length, 0.02, seed=9, run=4))
    with pytest.raises(ParameterError, match="longer than the measured"):
        f.sample(length + 1.0, 0.02, seed=0)


def test_csv_errors_name_the_line(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("x,z\n0,0\n1,zero\n")
    with pytest.raises(ParameterError, match="line 3"):
        Field.from_csv(path)


def test_envelope_of_a_step():
    dx, r, h = 0.001, 0.2, 0.05
    x = np.arange(-500, 501) * dx
    f = Field.measured(x - x[0], np.where(x >= 0, h, 0.0))
    z = f.envelope(r)
    climb = np.maximum(0.0, h - r + np.sqrt(np.clip(r * r - x * x, 0, None)))
    ramp = np.where(x >= 0, h, np.where(-x <= r, climb, 0.0))
    np.testing.assert_allclose(z, ramp, atol=1e-12)


def test_envelope_bridges_a_short_sine():
    # λ = 0.02 m ≪ r = 0.2 m: the roller stays within λ²/(8r) of the crests
    dx, r, a, lam = 0.0005, 0.2, 0.01, 0.02
    x = np.arange(4000) * dx
    z = tillvib.field.roller_envelope(a * np.sin(2 * np.pi * x / lam), dx, r)
    inner = z[400:-400]
    assert inner.max() <= a + 1e-15
    assert inner.min() >= a - lam**2 / (8 * r) * 1.01


def test_random_field_envelope_lies_above_profile():
    f = Field.iso8608("E", band=(0.5, 8.0))
    xi = f.sample(20.0, DX, seed=1)
    z = f.envelope(0.25, 20.0, DX, seed=1)
    assert np.all(z >= xi)
    with pytest.raises(ParameterError, match="length"):
        f.envelope(0.25)


# ---- I/O ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "field",
    [
        Field.iso8608("C"),
        Field.iso8608("b", w=2.5, band=(0.02, 5.0)),
        Field.psd(3e-5, 1.8, (0.1, 4.0)),
        Field.measured([0.0, 0.5, 1.25], [0.0, 0.01, -0.02]),
    ],
    ids=["iso", "iso-custom", "psd", "measured"],
)
def test_dict_and_pickle_round_trip(field):
    d = field.to_dict()
    back = Field.from_dict(d)
    assert back == field and back.to_dict() == d
    p = pickle.loads(pickle.dumps(field))
    assert type(p) is Field and p == field
    if field.kind != "measured":
        np.testing.assert_array_equal(p.sample(60.0, 0.05, 1), field.sample(60.0, 0.05, 1))


# ---- bad input --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Field.psd(-1e-4, 2.0, (0.1, 1.0)), "gd0"),
        (lambda: Field.psd(1e-4, float("nan"), (0.1, 1.0)), "`w`"),
        (lambda: Field.psd(1e-4, -1.0, (0.1, 1.0)), "`w`"),
        (lambda: Field.psd(1e-4, 2.0, (1.0, 0.5)), "empty"),
        (lambda: Field.psd(1e-4, 2.0, (-0.1, 1.0)), "n_min"),
        (lambda: Field.psd(1e-4, 2.0, (0.1,)), "band"),
        (lambda: Field.iso8608("Z"), "class"),
        (lambda: Field.measured([0.0], [0.0]), "at least two"),
        (lambda: Field.measured([0.0, 1.0, 0.5], [0.0, 0.0, 0.0]), "strictly increasing"),
        (lambda: Field.measured([0.0, 1.0], [0.0]), "one height"),
        (lambda: Field.from_dict({"kind": "psd", "gd0": 1e-4, "colour": 3}), "colour"),
        (lambda: Field.from_dict({"kind": "spline"}), "kind"),
        (lambda: Field.iso8608("C", band=(0.05, 10.0)).sample(40.0, 0.1, 0), "dx"),
        (lambda: Field.iso8608("C", band=(0.05, 10.0)).sample(10.0, 0.05, 0), "length"),
        (lambda: Field.iso8608("C").sample(40.0, 0.05, -1), "seed"),
        (lambda: Field.iso8608("C").sample(40.0, 0.05, 0, run=1.5), "run"),
        (lambda: Field.iso8608("C").sample_runs(40.0, 0.05, 0, [0, -2]), "runs"),
        (lambda: Field.iso8608("C").sample_runs(40.0, 0.05, 0, [0], threads=0), "threads"),
    ],
)
def test_bad_input_raises_parameter_error(make, match):
    with pytest.raises(ParameterError, match=match):
        make()


def test_sampling_error_says_what_to_use():
    f = Field.iso8608("C")  # default band (0.05, 10)
    with pytest.raises(ParameterError, match=r"dx <= 1/\(2 n_max\) = 0.05 m"):
        f.sample(40.0, 0.1, 0)
    with pytest.raises(ParameterError, match="length >= 20 m"):
        f.sample(10.0, 0.05, 0)


@given(
    heights=st.lists(st.floats(-0.1, 0.1), min_size=2, max_size=200),
    r1=st.floats(0.0, 0.3),
    dr=st.floats(0.0, 0.3),
)
def test_envelope_properties(heights, r1, dr):
    # z ≥ ξ (u = 0), z ≤ the highest sample in the footprint (the rim sag is ≤ 0), and z
    # grows with the radius (a wider footprint and a flatter rim)
    h = np.array(heights)
    dx = 0.01
    z1 = tillvib.field.roller_envelope(h, dx, r1)
    z2 = tillvib.field.roller_envelope(h, dx, r1 + dr)
    reach = int(np.floor(r1 / dx * (1 + 1e-12)))
    upper = np.array([h[max(0, i - reach) : i + reach + 1].max() for i in range(h.size)])
    assert np.all(z1 >= h)
    assert np.all(z1 <= upper)
    assert np.all(z2 >= z1 - 1e-15)


def test_docs_class_table_matches_the_library():
    # docs/profiles.md's table: G_d(n0), Φ(1 rad/m) and the RMS over the default and
    # the ISO band, against the closed form σ² = G_d(n0) n0² (1/n_min − 1/n_max) (w = 2)
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "profiles.md").read_text("utf-8")
    rows = [
        line.split("|")[1:-1]
        for line in text.splitlines()
        if line[:4] in {f"| {c} " for c in CLASS_TABLE}
    ]
    assert [r[0].strip() for r in rows] == list(CLASS_TABLE)
    for cells in rows:
        cls, _k, gd0, phi, rms_default, rms_iso = (c.strip() for c in cells)
        assert float(gd0) == CLASS_TABLE[cls]
        assert float(phi) * 1e-6 == pytest.approx(Field.iso8608(cls).phi_at(1.0), rel=5e-4)
        for band, shown in (((0.05, 10.0), rms_default), ((0.011, 2.83), rms_iso)):
            closed = math.sqrt(CLASS_TABLE[cls] * 1e-6 * 0.01 * (1 / band[0] - 1 / band[1]))
            assert float(shown) * 1e-3 == pytest.approx(closed, rel=5e-3)
            assert Field.iso8608(cls, band=band).rms() == pytest.approx(closed, rel=1e-12)
