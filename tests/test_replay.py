"""A run you can watch: the core's pose of a recorded state (against the geometry written
out here and the static equilibrium), the animation's artists (they draw exactly that
pose), the GIF written, and ``tillvib replay`` (its statistics equal the campaign's row
bit for bit; a bad run is refused naming ``--run``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

import tillvib
from tillvib import ParameterError
from tillvib.cli import main
from tillvib.plotting.animation import build, frame_indices

PRESETS = ("row-unit", "cultivator")
SPEED, DURATION = 3.0, 3.0


@pytest.fixture(scope="module")
def traces():
    """One short run of each preset over class C, recorded at every step."""
    return {
        name: tillvib.simulate(
            tillvib.Implement.preset(name), "C", SPEED, DURATION, seed=4, run=2, warmup=1.0
        )
        for name in PRESETS
    }


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    r = tillvib.monte_carlo(
        tillvib.Implement.preset("row-unit"), "C", SPEED, DURATION, 5, seed=2, progress=False
    )
    return r, r.save(tmp_path_factory.mktemp("replay") / "result.npz")


def written_out(params, q):
    """docs/model.md §2.1 by hand: B, and a body point of offset p, in A's frame."""
    pin = params["hitch"] == "pin"
    alpha, gamma = params["phi0"] + q[0], (q[1] if pin else 0.0)
    l_ab, h_a = params["l_ab"], params["h_a"]
    b = np.array([-l_ab * math.cos(alpha), h_a - l_ab * math.sin(alpha)])

    def at(p):
        c, s = math.cos(gamma), math.sin(gamma)
        return b + np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])

    return b, at


# ---------------------------------------------------------------- the pose


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize(
    ("q", "heights"), [((0.0, 0.0), (0.0, 0.0, 0.0)), ((0.05, -0.04), (0.02, -0.01, 0.004))]
)
def test_pose_is_the_geometry_written_out(name, q, heights):
    imp = tillvib.Implement.preset(name)
    params = imp.to_dict()
    q = q[: imp.dof]
    pose = imp.pose(list(q), list(heights))
    b, at = written_out(params, (*q, 0.0))
    close = dict(rtol=0, atol=1e-14)
    assert pose.hitch == (0.0, params["h_a"])
    np.testing.assert_allclose(pose.joint, b, **close)
    np.testing.assert_allclose(pose.centre_of_mass, at(params["e"]), **close)
    np.testing.assert_allclose(pose.tip, at(params["w"]), **close)
    for i, roller in enumerate(params["rollers"]):
        axle = at((roller["x"], roller["z"]))
        np.testing.assert_allclose(pose.axles[i], axle, **close)
        assert pose.radius[i] == roller["r"]
        delta = heights[i] - (axle[1] - roller["r"])
        assert pose.penetration[i] == pytest.approx(delta, abs=1e-14)
        assert pose.in_contact[i] == (pose.penetration[i] > 0)
        assert pose.contact[i] == (pose.axles[i][0], heights[i])
    assert pose.depth == pytest.approx(heights[2] - at(params["w"])[1], abs=1e-14)
    assert pose.soil == tuple(heights)


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("heights", [[0.003, 0.003, 0.002], [0.01, -0.004, 0.002]])
def test_pose_at_equilibrium_sets_the_rollers_into_the_soil_by_their_load(name, heights):
    # a linear contact (p = 1) carries F = k δ at rest: the bottom of a loaded roller
    # lies F/k below the soil under it, a lifted one above it; W at the equilibrium's
    # working depth (the row-unit's rear roller lifts over the second soil)
    imp = tillvib.Implement.preset(name)
    eq = imp.equilibrium(heights)
    pose = imp.pose(list(eq.q), heights)
    for i, roller in enumerate(imp.to_dict()["rollers"]):
        assert roller["p"] == 1.0
        bottom = pose.axles[i][1] - roller["r"]
        if eq.roller_load[i] > 0:
            assert bottom == pytest.approx(heights[i] - eq.roller_load[i] / roller["k"], abs=1e-9)
            assert pose.in_contact[i]
        else:
            assert bottom >= heights[i] and not pose.in_contact[i]
    assert pose.depth == pytest.approx(eq.working_depth, abs=1e-12)


def test_pose_refuses_bad_states():
    imp = tillvib.Implement.preset("cultivator")
    with pytest.raises(ParameterError) as err:
        imp.pose([0.0, float("nan")])
    assert err.value.parameter == "q"
    with pytest.raises(ParameterError) as err:
        imp.pose([0.0, 0.0], [0.0, 0.0])
    assert err.value.parameter == "heights"


# ---------------------------------------------------------------- the recorded soil


@pytest.mark.parametrize("name", PRESETS)
def test_recorded_soil_is_the_surface_under_each_point(name, traces):
    # sample i of the profile lies at X = origin + i dx - V t; point P reads it at its
    # reference X (docs/model.md §2.5), so the soil recorded is the surface there, as the
    # nonlinear integrators read it (the cubic through the four samples around it)
    tr = traces[name]
    assert tr.implement.to_dict() == tillvib.Implement.preset(name).to_dict()
    assert tr.speed == SPEED and tr.field == tillvib.field.as_field("C")
    offsets = tr.implement.track_offsets()
    scale = np.max(np.abs(tr.surface))
    for n in range(0, tr.t.size, 97):
        x = tr.surface_origin + tr.surface_dx * np.arange(tr.surface.size) - SPEED * tr.t[n]
        expected = [_cubic_through_four(offsets[p], x, tr.surface) for p in range(3)]
        np.testing.assert_allclose(tr.soil[n], expected, rtol=0, atol=1e-12 * scale)


def _cubic_through_four(at, x, y):
    """The nonlinear integrators' reading of the surface at ``at`` (docs/model.md §4.2):
    the cubic through the four samples around it (before the first sample, the quadratic
    through the next three extrapolated one sample back), by numpy's polynomial fit."""
    i = int(np.floor((at - x[0]) / (x[1] - x[0])))
    s = (at - x[i]) / (x[1] - x[0])
    b, c, d = y[i], y[i + 1], y[i + 2]
    a = np.polyval(np.polyfit([0.0, 1.0, 2.0], [b, c, d], 2), -1.0) if i == 0 else y[i - 1]
    return float(np.polyval(np.polyfit([-1.0, 0.0, 1.0, 2.0], [a, b, c, d], 3), s))


@pytest.mark.parametrize("name", PRESETS)
def test_a_roller_carrying_load_is_pressed_into_the_soil(name, traces):
    tr = traces[name]
    for n in range(0, tr.t.size, 13):
        pose = tr.pose(n)
        for i in range(2):
            if tr.in_contact[n, i]:
                assert pose.in_contact[i], (n, i)
        assert 1e3 * (pose.depth - tr.implement.equilibrium().working_depth) == pytest.approx(
            1e3 * tr.depth_deviation[n], abs=1e-9
        )


# ---------------------------------------------------------------- the animation


def assert_same(drawn, expected):
    drawn, expected = np.asarray(drawn, float), np.asarray(expected, float)
    np.testing.assert_allclose(drawn, expected, rtol=1e-12, atol=0)


@pytest.mark.parametrize("name", PRESETS)
def test_drawn_positions_are_the_pose_of_the_recorded_state(name, traces):
    tr = traces[name]
    anim = build(tr, stride=250, start=0.0, duration=None, figsize=(4, 3))
    assert anim.frames.tolist() == list(range(0, tr.t.size, 250))
    a = anim.artists
    for k in (0, 3, anim.frames.size - 1):
        anim.draw(k)
        i = int(anim.frames[k])
        pose = tr.implement.pose(tr.q[i].tolist(), tr.soil[i].tolist())
        for j, circle in enumerate(a["rollers"]):
            assert_same(circle.center, pose.axles[j])
            assert circle.radius == pose.radius[j]
            loaded = circle.get_facecolor()[3] > 0
            assert loaded == bool(tr.in_contact[i, j])
        assert_same(a["body"].get_xy()[:3], [pose.joint, *pose.axles])
        assert_same(np.column_stack(a["hitch"].get_data()), [pose.hitch, pose.joint])
        assert_same(np.column_stack(a["working_body"].get_data()), [pose.centre_of_mass, pose.tip])
        assert_same(np.column_stack(a["tip"].get_data()), [pose.tip])
        assert_same(np.column_stack(a["contacts"].get_data()), pose.contact)
        sx, sz = a["soil"].get_data()
        first = round((sx[0] - tr.surface_origin + SPEED * tr.t[i]) / tr.surface_dx)
        assert_same(sz, tr.surface[first : first + len(sz)])
        # the line spans the view wherever the run's profile reaches (it begins under
        # the rearmost point at t = 0 and ends under the front one at the last step)
        lo, hi = a["scene"].get_xlim()
        x = tr.surface_origin + tr.surface_dx * np.arange(tr.surface.size) - SPEED * tr.t[i]
        assert sx[0] <= max(lo, x[0]) and sx[-1] >= min(hi, x[-1])
        assert a["cursor"].get_xdata()[0] == tr.t[i]
        for j, bar in enumerate(a["force_bars"]):
            assert bar.get_height() == pytest.approx(1e-3 * tr.roller_force[i, j], rel=1e-15)
    anim.figure.clf()


def test_default_frames_are_20_per_second_of_real_time_over_10_s(traces):
    tr = traces["row-unit"]
    spacing = tr.t[1] - tr.t[0]
    frames, fps = frame_indices(tr)
    stride = round(1 / (20 * spacing))
    first = int(np.searchsorted(tr.t, tr.warmup - 1e-9 * spacing))
    assert frames[0] == first and np.all(np.diff(frames) == stride)
    assert tr.t[frames[-1]] <= tr.t[-1]  # the 3 s run ends before the 10 s window
    assert frames[-1] + stride >= tr.t.size
    assert fps == pytest.approx(1 / (stride * spacing), rel=1e-12)
    with pytest.raises(ParameterError) as err:
        frame_indices(tr, start=DURATION + 1.0)
    assert err.value.parameter == "start"


def test_a_gif_has_one_frame_per_frame_asked(traces, tmp_path):
    tr = traces["cultivator"]
    kw = dict(fps=5.0, start=1.0, duration=1.0)
    frames, fps = frame_indices(tr, **kw)
    path = tr.animate(tmp_path / "run.gif", dpi=50, figsize=(6, 4), **kw)
    with Image.open(path) as gif:
        assert gif.n_frames == frames.size == 6
        assert gif.info["duration"] == pytest.approx(1000 / fps, abs=10)
        assert gif.size == (300, 200)  # 6 x 4 in at 50 dpi
        pixels = []
        for k in (0, 5):
            gif.seek(k)
            pixels.append(np.asarray(gif.convert("RGB")))
        assert (pixels[0] != pixels[1]).any()  # the frames move


def test_mp4_without_ffmpeg_and_other_suffixes_are_refused(traces, tmp_path, monkeypatch):
    tr = traces["row-unit"]
    monkeypatch.setattr("shutil.which", lambda name: None)
    with pytest.raises(ParameterError) as err:
        tr.animate(tmp_path / "run.mp4")
    assert err.value.parameter == "path" and "ffmpeg" in err.value.fix
    with pytest.raises(ParameterError) as err:
        tr.animate(tmp_path / "run.avi")
    assert err.value.parameter == "path" and ".gif" in err.value.fix
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------- replay


def test_replayed_statistics_equal_the_campaign_row_bit_for_bit(campaign):
    r, _ = campaign
    for i in range(r.runs):
        stats, row = r.replay(i).stats(), r.row(i)
        assert stats.keys() == row.keys()
        for key in row:
            assert np.asarray(stats[key]).tobytes() == np.asarray(row[key]).tobytes(), (i, key)


def test_cli_replays_the_worst_run_of_a_saved_result(campaign, tmp_path, capsys):
    r, npz = campaign
    worst = int(np.argmax(r["rms_depth_deviation"]))
    gif, png = tmp_path / "worst.gif", tmp_path / "worst.png"
    argv = ["replay", str(npz), "--worst", "rms", "--animate", str(gif), "--plot", str(png)]
    assert main([*argv, "--fps", "4", "--window", "0.5"]) == 0
    out = capsys.readouterr().out
    assert f"run {worst} of 5 (seed 2)" in out
    assert "equal the campaign's row bit for bit" in out
    assert repr(float(r["rms_depth_deviation"][worst])) in out
    with Image.open(gif) as g:
        assert g.n_frames == frame_indices(r.replay(worst), fps=4.0, duration=0.5)[0].size
    assert png.stat().st_size > 0


def test_cli_replays_a_run_of_a_campaign_file(tmp_path, capsys):
    toml = tmp_path / "campaign.toml"
    toml.write_text(
        '[implement]\npreset = "cultivator"\n[field]\nclass = "C"\n'
        "[campaign]\nspeed = 3.0\nduration = 2.0\nruns = 3\nseed = 5\n",
        encoding="utf-8",
    )
    assert main(["replay", str(toml), "--run", "2", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "run 2 of 3 (seed 5)" in out and "bit for bit" in out


@pytest.mark.parametrize("run", ["5", "-1"])
def test_cli_with_a_bad_run_names_the_parameter_and_the_range(campaign, run, capsys, tmp_path):
    _, npz = campaign
    gif = tmp_path / "never.gif"
    assert main(["replay", str(npz), "--run", run, "--animate", str(gif)]) == 1
    err = capsys.readouterr().err
    assert f"`--run` = {run}" in err and "from 0 to 4" in err
    assert not gif.exists()


def test_cli_refuses_a_source_that_is_no_campaign(tmp_path, capsys):
    other = tmp_path / "notes.txt"
    other.write_text("x", encoding="utf-8")
    assert main(["replay", str(other), "--run", "0"]) == 1
    assert "`source`" in capsys.readouterr().err
