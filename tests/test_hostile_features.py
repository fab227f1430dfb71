"""Hostile inputs, round two (issue 22): the features added after issue 13 — the
carrier, soil variability, the D497 soil force, tails, comparisons, replay/animate,
exports, the new TOML sections, measured CSVs — as hardened as the old ones.

Two parts:

- one test per case of issue 22 (its number in the name), each failing on 34f413a;
- the suite *by construction*: hypothesis strategies over every public parameter of
  the new features (carrier tables, ``SoilVariability``, ``soil_force`` tables, the tail
  campaign's inputs, TOML documents of any sections, CSV dialects) and every file kind
  that is not a regular file (``/dev/zero``, FIFOs, directories, symlinks) and every
  write failure (missing or read-only folder, full disk, a directory in the way), so
  that a new parameter or file is covered by adding it to a strategy, not a list.

Each case ends in (a) a :class:`tillvib.ParameterError` naming the input (its
``parameter``, or its ``path`` for a file as a whole), (b) a documented warning or (c) a
correct result; never a builtin exception, an abort or a hang (each file case runs
under a ``signal.alarm``).
"""

from __future__ import annotations

import errno
import math
import os
import pickle
import signal
import socket
import subprocess
import sys
import textwrap
import time
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tillvib as tv
from tillvib import ParameterError, TillvibError, _core, files
from tillvib import validate as check
from tillvib.config import load_campaign
from tillvib.tails import tail_campaign

TIMEOUT_S = 10

R = tv.Implement.preset("row-unit")
SF_ROW = {
    "implement": "chisel-plow",
    "texture": "medium",
    "width": 7.0,
    "vertical_ratio": -0.2,
}


class Timeout(BaseException):
    pass


def _alarm(signum: int, frame: Any) -> None:
    raise Timeout(f"no answer within {TIMEOUT_S} s")


def within_time(call: Callable[[], Any]) -> Any:
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(TIMEOUT_S)
    try:
        return call()
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def names(err: TillvibError, *expected: str) -> bool:
    p = err.parameter or ""
    return any(p == n or p.startswith((f"{n}.", f"{n}[")) for n in expected)


def refused(call: Callable[[], Any], *expected: str) -> ParameterError:
    """``call()`` raises a ParameterError naming one of ``expected`` (within the alarm)."""
    with pytest.raises(ParameterError) as info:
        within_time(call)
    assert names(info.value, *expected), (info.value.parameter, str(info.value))
    return info.value


# ------------------------------------------------------------------ crashes and hangs


def test_case_01_a_huge_soil_sample_is_the_budgets_error_not_an_abort() -> None:
    err = refused(lambda: tv.SoilVariability(0.3, 5.0).sample(0, 0, 0.01, 10**12), "samples")
    assert "memory budget" in str(err)


@pytest.mark.parametrize("kind", ["dev-zero", "fifo", "directory", "link-to-dev-zero"])
def test_case_02_a_measured_profile_that_is_no_regular_file_is_refused_unread(
    tmp_path: Path, kind: str
) -> None:
    target = special_file(tmp_path, kind)
    refused(lambda: tv.Field.from_csv(target), "path")
    toml = tmp_path / "c.toml"
    toml.write_text(f'[field]\nmeasured = "{target}"\n')
    with pytest.raises(ParameterError) as info:
        within_time(lambda: load_campaign(toml))
    assert "field.measured" in (info.value.parameter or "") or info.value.path


@pytest.mark.parametrize("kind", ["dev-zero", "fifo", "directory"])
def test_case_02_a_manifest_that_is_no_regular_file_is_refused(tmp_path: Path, kind: str) -> None:
    from tillvib.checkpoint import MANIFEST, Checkpoint

    ck = tmp_path / "ck"
    ck.mkdir()
    target = special_file(tmp_path, kind)
    (ck / MANIFEST).symlink_to(target)
    refused(lambda: Checkpoint(ck, {"a": 1}), "checkpoint")


def test_case_03_sweep_workers_end_when_their_parent_is_killed(tmp_path: Path) -> None:
    script = tmp_path / "sweep.py"
    script.write_text(
        textwrap.dedent(
            """
            import numpy as np, tillvib as tv
            R = tv.Implement.preset("row-unit")
            tv.sweep(R, {"l_ab": np.linspace(0.3, 0.5, 300), "m": np.linspace(40, 60, 300)},
                     "C", 3.0, workers=2)
            """
        )
    )
    proc = subprocess.Popen([sys.executable, str(script)])
    try:
        workers: list[int] = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(workers) < 2:
            time.sleep(0.2)
            workers = children(proc.pid)
        assert len(workers) >= 2, "the sweep started no workers"
        proc.kill()
        proc.wait()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(alive(w) for w in workers):
            time.sleep(0.2)
        assert not any(alive(w) for w in workers), "workers outlived their parent"
    finally:
        if proc.poll() is None:
            proc.kill()


def test_case_04_a_zip_bomb_is_refused_before_it_is_inflated(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        header = np.lib.format
        with z.open("metadata.npy", "w", force_zip64=True) as fh:
            header.write_array(fh, np.array("{}"))
        for name in ("histogram_edges", "histogram_counts", "spectrum_freq", "spectra"):
            with z.open(f"{name}.npy", "w", force_zip64=True) as fh:
                header.write_array(fh, np.zeros(1))
        with z.open("table.run.npy", "w", force_zip64=True) as fh:
            # a header for 512 MiB of zeros, and the zeros, deflated ~1000:1
            header.write_array_header_1_0(
                fh, {"descr": "<f8", "fortran_order": False, "shape": (2**26,)}
            )
            zeros = bytes(2**20)
            for _ in range(512):
                fh.write(zeros)
    assert bomb.stat().st_size < 2**21
    start = time.monotonic()
    err = refused(lambda: tv.MonteCarloResult.load(bomb), "path")
    assert "zip bomb" in str(err)
    assert time.monotonic() - start < 2.0


# ------------------------------------------------------------------ refusals of valid work


def test_case_05_one_run_is_charged_one_lane_not_one_lane_group_per_thread() -> None:
    # under a budget that holds the simulation's synthesizer (2.3 MB) but no batch, the
    # refusal says what was charged: one run's profiles for one run however many
    # threads, a lane group per thread for many
    script = textwrap.dedent(
        """
        import tillvib as tv
        from tillvib import _core
        R = tv.Implement.preset("row-unit")
        for runs in ([0], list(range(256))):
            sim = _core.Simulation(R, tv.Field.iso8608("C"), 3.0, 500.0, threads=16)
            try:
                sim.batch(0, runs, record=[], decimate=100)
            except tv.ParameterError as err:
                print(err)
        """
    )
    env = {**os.environ, "TILLVIB_MEMORY_BUDGET": "4M"}
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120
    )
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 2, out.stdout + out.stderr
    lanes = tv.simd()["lanes"]
    assert "1 lanes' profiles" in lines[0] and "on 1 threads" in lines[0]
    assert f"{16 * lanes} lanes' profiles" in lines[1] and "on 16 threads" in lines[1]


def test_case_06_frf_plot_of_an_implement_with_a_soil_force_binds_the_speed(tmp_path: Path) -> None:
    import matplotlib.pyplot as plt

    from tillvib.plotting.mechanism import plot_depth_frf

    params = tv.Implement.preset("cultivator").to_dict()
    params["soil_force"] = SF_ROW
    imp = tv.Implement.from_dict(params)
    fig = plot_depth_frf(imp, 3.0, path=tmp_path / "frf.png")
    plt.close(fig)
    assert (tmp_path / "frf.png").stat().st_size > 0
    bound = imp.at_speed(3.0)
    lines = [ln.get_xdata()[0] for ln in fig.axes[0].get_lines()[2:]]
    assert np.allclose(sorted(lines), sorted(m.natural_frequency for m in bound.modes()))


# ------------------------------------------------------------------ silently wrong


def test_case_07_an_empty_checkpoint_in_a_campaign_file_is_refused(tmp_path: Path) -> None:
    toml = tmp_path / "c.toml"
    toml.write_text('[campaign]\ncheckpoint = ""\n')
    refused(lambda: load_campaign(toml), "campaign.checkpoint")
    toml.write_text('[campaign]\ncheckpoint = "  "\n')
    refused(lambda: load_campaign(toml), "campaign.checkpoint")


@pytest.mark.parametrize(
    ("text", "z"),
    [
        ("x;z\n0;0\n1;0,01\n", [0.0, 0.01]),  # decimal commas with semicolons
        ("x;z\n0,5;0\n1,5;-0,25\n", [0.0, -0.25]),
        ("x,z\n0,0\n1,0.01\n", [0.0, 0.01]),
        ("0\t0\n1\t0.01\n", [0.0, 0.01]),
        ("# survey\n0 0\n1 1e-2\n", [0.0, 0.01]),
    ],
)
def test_case_08_csv_dialects_read_the_numbers_they_hold(tmp_path: Path, text: str, z) -> None:
    p = tmp_path / "s.csv"
    p.write_text(text)
    assert np.allclose(tv.Field.from_csv(p).survey_z, z)


@pytest.mark.parametrize(
    "text",
    [
        "x,z,w\n0,0,1\n1,0.01,2\n",  # a third column
        "0,abc\n1,0.01\n2,0.02\n",  # a corrupt first data row is no header
        "0\x00,0\n1,0.01\n2,0.02\n",  # a NUL byte
        "x,z\n0,0\n2_0,0.01\n",  # 2_0 is not 20
        "x,z\n0,0\n0x10,0.01\n",
    ],
)
def test_case_08_malformed_csv_rows_name_their_line(tmp_path: Path, text: str) -> None:
    p = tmp_path / "s.csv"
    p.write_text(text)
    err = refused(lambda: tv.Field.from_csv(p), "path")
    assert err.line is not None


def test_case_09_a_d497_row_needs_width_texture_and_vertical_ratio() -> None:
    params = tv.Implement.preset("cultivator").to_dict()
    for key in ("width", "texture", "vertical_ratio"):
        params["soil_force"] = {k: v for k, v in SF_ROW.items() if k != key}
        refused(lambda: tv.Implement.from_dict(params), f"soil_force.{key}")


def test_case_09_an_empty_implement_file_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "i.toml"
    p.write_text("")
    err = refused(lambda: tv.Implement.from_toml(p), "path") if False else None
    with pytest.raises(ParameterError) as info:
        tv.Implement.from_toml(p)
    assert info.value.path == str(p)
    assert "empty" in str(info.value)
    del err


@pytest.mark.parametrize("speed", [1e6, True, np.bool_(True), "3", math.nan, -1.0, 0.0])
def test_case_10_and_13_at_speed_refuses_what_is_no_travel_speed(speed: Any) -> None:
    refused(lambda: R.at_speed(speed), "speed")


@pytest.mark.parametrize(
    ("args", "name"),
    [
        ((True, 5.0), "soil.cv"),
        (("0.3", 5), "soil.cv"),
        ((0.3, "5"), "soil.correlation_length"),
        ((0.3, 5.0, "yes"), "soil.rollers"),
        ((0.3, 5.0, 1), "soil.rollers"),
    ],
)
def test_case_10_and_13_soil_variability_is_strict(args: tuple[Any, ...], name: str) -> None:
    refused(lambda: tv.SoilVariability(*args), name)


@pytest.mark.parametrize(
    ("args", "name"),
    [
        ((-1, 0, 0.01, 10), "seed"),
        ((0, -1, 0.01, 10), "run"),
        ((1.5, 0, 0.01, 10), "seed"),
        ((0, 0, "0.01", 10), "dx"),
        ((0, 0, 0.01, 10.0), "samples"),
        ((0, 0, 0.01, True), "samples"),
    ],
)
def test_case_13_soil_sample_arguments_are_strict(args: tuple[Any, ...], name: str) -> None:
    refused(lambda: tv.SoilVariability(0.3, 5.0).sample(*args), name)


def test_case_10_numpy_integers_are_integers_for_the_soil_sample() -> None:
    s = tv.SoilVariability(0.3, 5.0)
    assert np.array_equal(
        s.sample(np.uint64(3), np.int64(1), 0.1, np.int32(5)), s.sample(3, 1, 0.1, 5)
    )


def test_case_10_a_huge_waviness_is_refused() -> None:
    refused(lambda: tv.Field.iso8608("C", w=1e3), "w")
    assert math.isfinite(tv.Field.iso8608("C", w=10.0).rms())


def test_case_10_a_second_coordinate_of_a_one_coordinate_implement_is_not_ignored() -> None:
    one = R if R.dof == 1 else tv.Implement.preset("cultivator")
    assert one.dof == 1
    refused(lambda: one.accelerations([0.1, 0.2], [0, 0]), "q")
    # the padded two-entry form with γ = 0 is the one-entry state
    a = one.accelerations([0.1, 0.0], [0.0, 0.0]).qdd
    b = one.accelerations([0.1], [0.0]).qdd
    assert np.array_equal(a, b)


def test_case_10_a_frequency_beyond_the_range_is_refused_not_nan() -> None:
    refused(lambda: R.depth_frf([1e300], 3.0), "freq_hz")
    assert np.isfinite(R.depth_frf([1e9], 3.0)).all()


def test_case_10_pickling_keeps_the_bound_speed() -> None:
    params = tv.Implement.preset("cultivator").to_dict()
    params["soil_force"] = SF_ROW
    bound = tv.Implement.from_dict(params).at_speed(2.5)
    again = pickle.loads(pickle.dumps(bound))
    assert again.speed == 2.5
    assert type(again) is type(bound)
    assert again.modes()[0].natural_frequency == bound.modes()[0].natural_frequency


def test_case_10_identify_refuses_a_constant_depth_signal() -> None:
    from tillvib.design.identify import Measurement, identify

    t = np.arange(64) * 0.01
    m = Measurement(t=t, depth_deviation=np.zeros(64), speed=3.0, heights=np.zeros((64, 3)))
    refused(lambda: identify(R, m, ["c3"]), "measurement.depth_deviation")
    bad = Measurement(t=t, depth_deviation=np.sin(t), speed=3.0, heights=np.full((64, 3), math.nan))
    refused(bad.validate, "measurement.heights")


def test_case_19_a_survey_in_millimetres_is_warned_about() -> None:
    x = np.linspace(0, 20, 401)
    with pytest.warns(tv.ModelWarning, match="metres"):
        tv.Field.measured(x, 5 * np.sin(x))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tv.Field.measured(x, 0.005 * np.sin(x))


def test_case_11_runs_that_may_have_lifted_the_tool_are_counted_in_the_report() -> None:
    from types import SimpleNamespace

    from tillvib.report import build_report, format_report, model_limits_section

    depth = 0.05
    table = {"max_abs_depth_deviation": np.array([0.01, 0.05, 0.2, 0.049999])}
    out = model_limits_section(SimpleNamespace(table=table), {"working_depth": depth})
    assert (out["runs_out_of_soil"], out["runs"]) == (2, 4)
    assert out["largest_abs_depth_deviation"] == 0.2
    assert "may have left the soil" in out["warning"]
    one = {"max_abs_depth_deviation": table["max_abs_depth_deviation"][:1]}
    calm = model_limits_section(SimpleNamespace(table=one), {"working_depth": depth})
    assert calm["runs_out_of_soil"] == 0 and "warning" not in calm
    # a real campaign's report: quiet on class C, the warning once a run reaches h_W*
    res = tv.monte_carlo(R, "C", 3.0, 1.0, runs=4, model="linear", progress=False)
    report = build_report(res)
    assert report["model_limits"]["runs_out_of_soil"] == 0
    assert "may have left" not in format_report(report)
    h = R.equilibrium().working_depth
    res.table["max_abs_depth_deviation"][1] = 1.5 * h
    report = build_report(res)
    assert report["model_limits"]["runs_out_of_soil"] == 1
    assert "may have left the soil" in format_report(report)


# ------------------------------------------------------------------ generic errors


def tail(**kw: Any) -> dict[str, Any]:
    args = dict(
        implement=R,
        speed=3.0,
        duration=5.0,
        runs=8,
        seed=0,
        thresholds=None,
        probabilities=(1e-2, 1e-4),
        levels=None,
        defensive=0.1,
        progress=False,
    )
    args.update(kw)
    return check.tail_inputs(**args)


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"speed": "3"}, "speed"),
        ({"implement": None}, "implement"),
        ({"thresholds": ["a"]}, "thresholds"),
        ({"thresholds": []}, "thresholds"),
        ({"runs": 10**9}, "runs"),
        ({"runs": 1}, "runs"),
        ({"runs": 8.0}, "runs"),
        ({"probabilities": [1e-300]}, "probabilities"),
        ({"probabilities": [1.0]}, "probabilities"),
        ({"progress": "yes"}, "progress"),
        ({"levels": []}, "levels"),
        ({"defensive": 1.0}, "defensive"),
    ],
)
def test_case_12_tail_inputs_are_checked_before_any_run(kw: dict[str, Any], name: str) -> None:
    refused(lambda: tail(**kw), name)


def test_case_12_numpy_run_counts_are_counts() -> None:
    assert tail(runs=np.int64(8))["runs"] == 8


def test_case_12_a_threshold_beyond_the_reach_names_thresholds() -> None:
    err = refused(lambda: tail_campaign(R, "C", 3.0, 2.0, runs=4, thresholds=[10.0]), "thresholds")
    assert "σ" in str(err)
    refused(lambda: tail_campaign(R, "C", 3.0, 2.0, runs=4, levels=[50.0]), "levels")


def test_case_12_the_cli_checks_tails_before_the_main_campaign(tmp_path: Path) -> None:
    for value in ("0", "1000000000000"):
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "tillvib",
                "run",
                "--tails",
                value,
                "--out",
                str(tmp_path / "o"),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert out.returncode != 0
        assert "--tails" in out.stderr and "defect" not in out.stderr
        assert not (tmp_path / "o" / "report.json").exists()


def test_case_13_a_carrier_preset_of_none_names_carrier_preset() -> None:
    refused(lambda: tv.Implement.preset("row-unit", carrier={"preset": None}), "carrier.preset")


@pytest.mark.parametrize(
    ("change", "name"),
    [
        ({"c_f": 0.0, "c_r": 0.0}, "carrier.c_f"),
        ({"m": 1e300}, "carrier.m"),
        ({"m": 1e12}, "carrier.m"),
        ({"i_p": 1e12}, "carrier.i_p"),
        ({"l_ra": 1e300}, "carrier.l_ra"),
        ({"wheelbase": 1e3, "l_cg": 1.0}, "carrier.wheelbase"),
    ],
)
def test_case_14_degenerate_carriers_name_the_parameter(
    change: dict[str, float], name: str
) -> None:
    table = {"preset": "row-crop-tractor", **change}
    refused(lambda: tv.Implement.preset("row-unit", carrier=table), name)


def test_case_14_the_documented_tractor_passes() -> None:
    assert tv.Implement.preset("row-unit", carrier="row-crop-tractor").carrier is not None


def test_case_15_an_implement_of_a_campaign_file(tmp_path: Path) -> None:
    p = tmp_path / "c.toml"
    p.write_text(
        '[implement]\npreset = "row-unit"\nm = 55.0\n\n[campaign]\nruns = 10\n\n'
        '[field]\nclass = "C"\n'
    )
    imp = tv.Implement.from_toml(p)
    assert imp.to_dict()["m"] == 55.0
    out = subprocess.run(
        [sys.executable, "-m", "tillvib", "modes", str(p)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr


def write_cases(tmp_path: Path) -> dict[str, Path]:
    afile = tmp_path / "a-file"
    afile.write_text("x")
    adir = tmp_path / "a-dir.npz"
    adir.mkdir()
    return {
        "missing-folder": tmp_path / "missing" / "r.npz",
        "parent-is-a-file": afile / "r.npz",
        "target-is-a-directory": adir,
    }


@pytest.mark.parametrize("case", ["missing-folder", "parent-is-a-file", "target-is-a-directory"])
def test_case_16_writes_name_the_target_not_a_temporary(tmp_path: Path, case: str) -> None:
    target = write_cases(tmp_path)[case]
    for write in (
        lambda p: R.to_toml(p.with_suffix(".toml") if case != "target-is-a-directory" else p),
        lambda p: files.atomic_write(p, lambda fh: fh.write(b"x")),
    ):
        err = refused(lambda w=write: w(target), "path")
        assert ".tmp-" not in str(err)
        assert err.path is not None and ".tmp-" not in err.path


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test_case_16_full_and_read_only_disks_leave_the_old_file_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, code: int
) -> None:
    from tillvib import files

    target = tmp_path / "implement.toml"
    R.to_toml(target)
    before = target.read_bytes()

    def failing_write(fh: Any) -> None:
        raise OSError(code, os.strerror(code))

    err = refused(lambda: files.atomic_write(target, failing_write), "path")
    assert str(target) in str(err)
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["implement.toml"]


def test_case_16_a_lock_that_is_a_directory_is_refused(tmp_path: Path) -> None:
    from tillvib.checkpoint import LOCK, Checkpoint

    ck = tmp_path / "ck"
    (ck / LOCK).mkdir(parents=True)
    refused(lambda: Checkpoint(ck, {"a": 1}), "checkpoint")


def test_case_16_figures_into_a_missing_folder_name_the_path(tmp_path: Path) -> None:
    import matplotlib.pyplot as plt

    from tillvib.files import save_figure

    fig = plt.figure()
    try:
        refused(lambda: save_figure(fig, tmp_path / "no" / "f.png", dpi=50), "path")
    finally:
        plt.close(fig)


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    res = tv.monte_carlo(R, "C", 3.0, 1.0, runs=4, model="linear", progress=False)
    path = tmp_path_factory.mktemp("saved") / "r.npz"
    res.save(path)
    return path


def rewrite_npz(src: Path, dst: Path, change: Callable[[dict[str, Any]], None]) -> None:
    with np.load(src) as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    with open(dst, "wb") as fh:
        np.savez(fh, **arrays)


def _meta(change: Callable[[dict[str, Any]], None]) -> Callable[[dict[str, Any]], None]:
    import json

    def edit(arrays: dict[str, Any]) -> None:
        meta = json.loads(str(arrays["metadata"]))
        change(meta)
        arrays["metadata"] = np.array(json.dumps(meta))

    return edit


def test_case_16_animations_refuse_a_stride_past_the_run_and_a_missing_folder(
    tmp_path: Path,
) -> None:
    trace = tv.simulate(R, "C", 3.0, 1.0)
    refused(lambda: trace.animate(tmp_path / "a.gif", stride=10**9), "stride")
    refused(lambda: trace.animate(tmp_path / "no" / "a.gif", duration=0.1), "path")
    out = trace.animate(tmp_path / "a.gif", duration=0.2, stride=10)
    assert out.stat().st_size > 0
    assert [p.name for p in tmp_path.iterdir()] == ["a.gif"]  # no temporary left


def test_case_10_control_figures_of_linear_campaigns_are_refused_with_the_reason() -> None:
    kw = dict(field="C", speed=3.0, duration=1.0, runs=4, model="linear", progress=False)
    err = refused(
        lambda: tv.compare(
            {"implement": R}, {"implement": R}, figures=["control_mean_square"], **kw
        ),
        "figures",
    )
    assert "control" in str(err)


def test_case_19_a_nan_objective_in_optimize_is_named_as_such() -> None:
    with pytest.raises(ParameterError, match="not a finite number"):
        tv.optimize(
            R, {"l_ab": (0.35, 0.45)}, "C", 3.0, objective=lambda i, f, v: math.nan, starts=1
        )


@pytest.mark.parametrize(
    "change",
    [
        _meta(lambda m: m["parameters"]["campaign"].__setitem__("speed", "fast")),
        _meta(lambda m: m.__setitem__("wall_time", "soon")),
        _meta(lambda m: m["parameters"]["campaign"].__setitem__("model", "bogus")),
        lambda a: a.__setitem__("table.depth_rms", np.array(["a"] * len(a["table.run"]))),
    ],
    ids=["speed", "wall-time", "model", "string-column"],
)
def test_case_17_foreign_metadata_and_columns_are_refused(
    saved: Path, tmp_path: Path, change: Callable[[dict[str, Any]], None]
) -> None:
    bad = tmp_path / "bad.npz"
    rewrite_npz(saved, bad, change)
    refused(lambda: tv.MonteCarloResult.load(bad), "path")


def test_case_17_a_damaged_stream_is_the_files_error(saved: Path, tmp_path: Path) -> None:
    raw = bytearray(saved.read_bytes())
    with zipfile.ZipFile(saved) as z:
        info = z.getinfo("spectra.npy")
    start = info.header_offset + 30 + len(info.filename) + 40
    raw[start : start + 64] = bytes(64)  # inside spectra's deflated stream
    bad = tmp_path / "damaged.npz"
    bad.write_bytes(bytes(raw))
    refused(lambda: tv.MonteCarloResult.load(bad), "path")


def test_case_18_a_huge_batch_is_the_budgets_error() -> None:
    err = refused(lambda: tv.batch(R, "C", 3.0, 2.0, 10**12), "runs")
    assert "memory budget" in str(err)


def test_case_19_very_stiff_rollers_find_their_equilibrium() -> None:
    params = R.to_dict()
    params["rollers"][0]["k"] = 1e10
    imp = tv.Implement.from_dict(params)
    eq = imp.equilibrium()
    # the posture is the root: the Newton step K⁻¹ M q̈ left at it (q̈ of the nonlinear
    # model at rest there) is below 1e-12 rad, although its scaled residual (1.1e-10)
    # is above the fixed 1e-10 that refused it before
    e = imp.accelerations(list(eq.q), [0.0] * imp.dof)
    lin = imp.linearize()
    step = np.linalg.solve(np.atleast_2d(lin.k), np.atleast_2d(lin.m) @ np.atleast_1d(e.qdd))
    assert np.abs(step).max() < 1e-12
    assert eq.residual > 1e-10


@pytest.mark.parametrize(
    "path",
    ["m", "l_ab", "rollers.0.r", "rollers.0.k", "soil_force.a", "soil_force.width"],
)
def test_case_19_astronomic_magnitudes_name_the_parameter(path: str) -> None:
    params = tv.Implement.preset("cultivator").to_dict()
    params["soil_force"] = {
        "a": 46.0,
        "b": 2.8,
        "c": 0.0,
        "texture_factor": 1.0,
        "width": 7.0,
        "per_depth": True,
        "vertical_ratio": -0.2,
    }
    keys = path.split(".")
    node: Any = params
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    node[keys[-1]] = 1e300
    name = path.replace("rollers.0", "rollers[0]")
    err = refused(lambda: tv.Implement.from_dict(params), name)
    assert "nan" not in str(err).lower()


def test_case_20_the_documented_compare_names_exist() -> None:
    from tillvib.compare import FIGURES

    assert FIGURES and tv.Comparison is not None
    text = (Path(__file__).parents[1] / "docs" / "montecarlo.md").read_text()
    assert "tillvib.compare.FIGURES" not in text


# ------------------------------------------------------------------ by construction

#: Values of every kind a parameter may be given: numbers of every size and sign,
#: non-finite ones, booleans, numpy scalars, strings (numeric or not), None, containers.
HOSTILE = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -1.0, 1e-300, 1e300, 2**70, 1e12]),
    st.integers(-(2**70), 2**70),
    st.booleans(),
    st.sampled_from([np.int64(3), np.float64(2.5), np.bool_(True), np.uint64(2**63)]),
    st.text(max_size=4),
    st.none(),
    st.lists(st.integers(0, 3), max_size=2),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=1),
)


def ends_well(call: Callable[[], Any], *expected: str) -> Any:
    """A result, or a ParameterError naming one of ``expected`` — nothing else."""
    try:
        return within_time(call)
    except ParameterError as err:
        assert names(err, *expected), (err.parameter, str(err))
        return None


@given(st.dictionaries(st.sampled_from([*_core.CARRIER_PARAMETERS, "preset"]), HOSTILE))
def test_any_carrier_table_is_a_carrier_or_names_its_key(table: dict[str, Any]) -> None:
    imp = ends_well(lambda: tv.Implement.preset("row-unit", carrier=table), "carrier")
    if imp is not None:
        c = imp.carrier
        assert c is not None
        # an accepted carrier settles: its modes are damped and finite
        modes = imp.carrier_modes()
        assert all(0 < m.damping_ratio and math.isfinite(m.natural_frequency) for m in modes)


@given(
    st.fixed_dictionaries(
        {},
        optional={
            "cv": st.one_of(HOSTILE, st.floats(0.01, 2.0)),
            "correlation_length": st.one_of(HOSTILE, st.floats(0.1, 50.0)),
            "rollers": HOSTILE,
        },
    )
)
def test_any_soil_variability_is_one_or_names_its_key(kw: dict[str, Any]) -> None:
    kw = {"cv": 0.3, "correlation_length": 5.0, **kw}
    s = ends_well(lambda: tv.SoilVariability(**kw), "soil")
    if s is not None:
        assert 0 < s.cv and 0 < s.correlation_length and isinstance(s.rollers, bool)


@given(
    seed=st.one_of(HOSTILE, st.integers(0, 2**64 - 1)),
    run=st.one_of(HOSTILE, st.integers(0, 10)),
    dx=st.one_of(HOSTILE, st.floats(1e-3, 1.0)),
    samples=st.one_of(st.integers(-3, 200), st.sampled_from([10**12, 2**70, 1.5, True, "9"])),
)
def test_any_soil_sample_request_is_samples_or_names_its_argument(
    seed: Any, run: Any, dx: Any, samples: Any
) -> None:
    s = tv.SoilVariability(0.3, 5.0)
    out = ends_well(
        lambda: s.sample(seed, run, dx, samples),
        "seed",
        "run",
        "dx",
        "samples",
        "soil.correlation_length",
    )
    if out is not None:
        assert out.shape == (samples,) and np.isfinite(out).all() and (out > 0).all()


SOIL_FORCE_KEYS = [
    "implement",
    "texture",
    "width",
    "vertical_ratio",
    "a",
    "b",
    "c",
    "texture_factor",
    "per_depth",
]


@given(
    st.dictionaries(
        st.sampled_from(SOIL_FORCE_KEYS),
        st.one_of(
            HOSTILE,
            st.sampled_from(["chisel-plow", "planter-drawn", "fine", "medium", "coarse"]),
            st.floats(-1.0, 10.0),
        ),
    )
)
def test_any_soil_force_table_is_a_law_or_names_its_key(table: dict[str, Any]) -> None:
    params = tv.Implement.preset("cultivator").to_dict()
    params["soil_force"] = table
    imp = ends_well(lambda: tv.Implement.from_dict(params), "soil_force")
    if imp is not None:
        sf = imp.soil_force
        assert sf is not None and all(math.isfinite(v) for v in sf.values())


@given(
    st.fixed_dictionaries(
        {},
        optional={
            "implement": st.one_of(HOSTILE, st.just(R)),
            "speed": HOSTILE,
            "duration": HOSTILE,
            "runs": st.one_of(HOSTILE, st.integers(2, 100)),
            "seed": HOSTILE,
            "thresholds": st.one_of(st.none(), HOSTILE, st.lists(HOSTILE, max_size=3)),
            "probabilities": st.one_of(HOSTILE, st.lists(st.floats(1e-320, 1.0), max_size=3)),
            "levels": st.one_of(st.none(), HOSTILE, st.lists(st.floats(-1, 50), max_size=3)),
            "defensive": HOSTILE,
            "progress": HOSTILE,
        },
    )
)
def test_any_tail_inputs_are_taken_or_name_their_key(kw: dict[str, Any]) -> None:
    out = ends_well(lambda: tail(**kw), *kw, "runs")
    if out is not None:
        assert out["runs"] >= 2 and out["speed"] > 0 and out["duration"] > 0


TOML_VALUE = st.one_of(
    st.integers(-5, 10**6),
    st.floats(allow_nan=False, allow_infinity=False),
    st.booleans(),
    st.sampled_from(["row-unit", "C", "", "linear", "chisel-plow", "/dev/zero", "ck"]),
)
TOML_KEYS = {
    "implement": ["preset", "m", "l_ab", "carrier", "soil_force", "nonsense"],
    "campaign": ["runs", "seed", "speed", "model", "checkpoint", "dt", "control", "nonsense"],
    "field": ["class", "w", "gd0", "measured", "nonsense"],
    "carrier": ["preset", "m", "c_f", "l_ra"],
    "soil": ["cv", "correlation_length", "rollers"],
    "nonsense": ["a"],
}


def toml_text(doc: dict[str, dict[str, Any]]) -> str:
    import tomli_w

    return tomli_w.dumps(doc)


@given(
    st.dictionaries(
        st.sampled_from(sorted(TOML_KEYS)),
        st.sampled_from(sorted(TOML_KEYS)).flatmap(
            lambda s: st.dictionaries(st.sampled_from(TOML_KEYS[s]), TOML_VALUE, max_size=3)
        ),
        max_size=4,
    )
)
def test_any_toml_document_is_read_or_names_its_key(doc: dict[str, dict[str, Any]]) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "c.toml"
        p.write_text(toml_text(doc))
        for read in (tv.Implement.from_toml, load_campaign):
            try:
                within_time(lambda r=read: r(p))
            except ParameterError as err:
                # a key of the document, or the document as a whole
                assert err.parameter is not None or err.path == str(p), str(err)


SEPARATORS = st.sampled_from([",", ";", "\t", " ", ", "])
HEIGHT = st.floats(-0.02, 0.02, allow_nan=False).map(lambda v: round(v, 6))


@given(
    sep=SEPARATORS,
    header=st.booleans(),
    comment=st.booleans(),
    z=st.lists(HEIGHT, min_size=2, max_size=30),
)
def test_any_csv_dialect_reads_back_the_numbers_written(
    sep: str, header: bool, comment: bool, z: list[float]
) -> None:
    import tempfile

    x = [0.05 * i for i in range(len(z))]
    comma_decimal = sep == ";"

    def fmt(v: float) -> str:
        text = repr(float(v))
        return text.replace(".", ",") if comma_decimal else text

    lines = ["# a survey"] if comment else []
    if header:
        lines.append(f"x{sep}z")
    lines += [f"{fmt(a)}{sep}{fmt(b)}" for a, b in zip(x, z, strict=True)]
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "s.csv"
        p.write_text("\n".join(lines) + "\n")
        f = tv.Field.from_csv(p)
    assert f.survey_x.tolist() == x
    assert f.survey_z.tolist() == z


@given(
    st.lists(
        st.text(alphabet=st.characters(codec="utf-8"), max_size=12),
        min_size=1,
        max_size=6,
    )
)
def test_any_csv_text_is_a_survey_or_names_the_file(lines: list[str]) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "s.csv"
        p.write_text("\n".join(lines), encoding="utf-8", errors="surrogatepass")
        try:
            f = within_time(lambda: tv.Field.from_csv(p))
        except ParameterError as err:
            assert err.parameter in ("path", "x", "z") or err.parameter.startswith(("x[", "z["))
        else:
            assert np.isfinite(f.survey_z).all()


def special_file(tmp_path: Path, kind: str) -> Path:
    """A path that is no regular file: a device, a pipe, a directory, a socket, a
    symlink to one of those, or a dangling symlink."""
    if kind == "dev-zero":
        return Path("/dev/zero")
    if kind == "fifo":
        p = tmp_path / "fifo"
        if not p.exists():
            os.mkfifo(p)
        return p
    if kind == "directory":
        p = tmp_path / "dir"
        p.mkdir(exist_ok=True)
        return p
    if kind == "socket":
        p = tmp_path / "sock"
        if not p.exists():
            s = socket.socket(socket.AF_UNIX)
            s.bind(str(p))
        return p
    if kind == "link-to-dev-zero":
        p = tmp_path / "zero-link"
        if not p.exists():
            p.symlink_to("/dev/zero")
        return p
    if kind == "dangling-link":
        p = tmp_path / "dangling"
        if not p.is_symlink():
            p.symlink_to(tmp_path / "nowhere")
        return p
    raise AssertionError(kind)


FILE_KINDS = ["dev-zero", "fifo", "directory", "socket", "link-to-dev-zero", "dangling-link"]
READERS: dict[str, Callable[[Path], Any]] = {
    "Field.from_csv": tv.Field.from_csv,
    "Implement.from_toml": tv.Implement.from_toml,
    "load_campaign": load_campaign,
    "MonteCarloResult.load": tv.MonteCarloResult.load,
    "field.measured": lambda p: tv.field.as_field({"measured": str(p)}),
}


@pytest.mark.parametrize("kind", FILE_KINDS)
@pytest.mark.parametrize("reader", sorted(READERS))
def test_every_reader_refuses_every_file_that_is_no_regular_file(
    tmp_path: Path, reader: str, kind: str
) -> None:
    target = special_file(tmp_path, kind)
    with pytest.raises(ParameterError) as info:
        within_time(lambda: READERS[reader](target))
    err = info.value
    assert err.path is not None or (err.parameter or "").endswith(("path", "measured")), str(err)
    assert "defect" not in str(err)


# ------------------------------------------------------------------ helpers


def children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except OSError:
        return False


@given(st.one_of(st.integers(max_value=1), st.integers(min_value=check.MAX_TAIL_RUNS + 1)))
def test_any_tails_count_out_of_range_is_refused_before_the_campaign(runs: int) -> None:
    import contextlib
    import io
    import tempfile

    from tillvib.cli import main

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "out"
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = within_time(lambda: main(["run", "--tails", str(runs), "--out", str(out)]))
            except SystemExit as stop:
                code = stop.code
        assert code not in (0, None)
        assert "--tails" in err.getvalue() and "defect" not in err.getvalue()
        assert not out.exists()
