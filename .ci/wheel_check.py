"""The release check of tillvib's built distributions (run as ``.ci/wheel-check``).

``.ci/wheel-check DIST_DIR`` reads the one x86_64 wheel in ``DIST_DIR`` and fails unless
its ``WHEEL`` metadata says abi3 + manylinux x86_64, its version is the Cargo
workspace's, and its extension needs no newer glibc than its tag promises. Then, for
every Python version ``pyproject.toml`` declares (``Programming Language :: Python ::
3.X`` classifiers, found under ``pyenv root``), it installs the wheel with its ``[plot]``
extra into a fresh virtual environment **with no Rust toolchain visible** (no cargo or
rustc on ``PATH``, ``CARGO``/``RUSTC`` pointing nowhere, binary packages only) and runs
a smoke test there: import, ``tillvib --version``, a small campaign through ``tillvib
run`` and the plot it writes.

``--sdist`` checks the sdist instead: unpacked into a temporary directory outside the
repository, ``pip install``-ed into a fresh virtual environment (this one builds the
Rust, so it needs cargo) and imported. ``--tags-only`` stops after the metadata checks
(the tests use it on synthetic wheels). It needs only the standard library (and
``tomli`` under Python 3.10, as tillvib itself).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
import zipfile
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the same parser under its old name (a dependency of tillvib there)
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]

# A small campaign (8 runs of 2 s), shared with the forge's workflow.
SMOKE_CAMPAIGN = ROOT / ".ci" / "smoke-campaign.toml"
# report.png of the campaign above is ~100 kB; an empty or blank figure is far smaller.
MIN_PLOT_BYTES = 10_000
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# PEP 600 tags, and the legacy aliases of PEP 513/571/599 (manylinux1/2010/2014).
MANYLINUX = re.compile(r"^manylinux_(\d+)_(\d+)_(?P<arch>\w+)$")
LEGACY_MANYLINUX = {"manylinux1": (2, 5), "manylinux2010": (2, 12), "manylinux2014": (2, 17)}
LEGACY = re.compile(r"^(?P<name>manylinux1|manylinux2010|manylinux2014)_(?P<arch>\w+)$")


class CheckFailed(Exception):
    """One failed release check; the message says what was found and what was expected."""


# ---- what the repository declares -------------------------------------------------------


def cargo_version(root: Path = ROOT) -> str:
    """The one version: ``[workspace.package] version`` of the root ``Cargo.toml``."""
    cargo = tomllib.loads((root / "Cargo.toml").read_text(encoding="utf-8"))
    return str(cargo["workspace"]["package"]["version"])


def declared_pythons(root: Path = ROOT) -> list[str]:
    """The ``3.X`` versions of ``pyproject.toml``'s ``Programming Language :: Python ::
    3.X`` classifiers, oldest first."""
    project = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    found = []
    for classifier in project.get("classifiers", []):
        m = re.fullmatch(r"Programming Language :: Python :: (3\.\d+)", classifier)
        if m:
            found.append(m.group(1))
    return sorted(found, key=lambda v: int(v.split(".")[1]))


def oldest_python(root: Path = ROOT) -> str:
    """The lower bound of ``requires-python`` (``>=3.10`` → ``"3.10"``)."""
    project = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    m = re.fullmatch(r">=\s*(3\.\d+)", project["requires-python"].strip())
    if not m:
        raise CheckFailed(f"requires-python = {project['requires-python']!r}: expected '>=3.X'")
    return m.group(1)


# ---- the wheel's metadata ---------------------------------------------------------------


def read_wheel_metadata(wheel: Path) -> tuple[list[str], str]:
    """The ``Tag:`` lines of the wheel's ``*.dist-info/WHEEL`` and the ``Version:`` of
    its ``METADATA``."""
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        info = [n for n in names if re.fullmatch(r"[^/]+\.dist-info/WHEEL", n)]
        meta = [n for n in names if re.fullmatch(r"[^/]+\.dist-info/METADATA", n)]
        if len(info) != 1 or len(meta) != 1:
            raise CheckFailed(f"{wheel.name}: expected one .dist-info/WHEEL and METADATA")
        wheel_text = zf.read(info[0]).decode("utf-8")
        meta_text = zf.read(meta[0]).decode("utf-8")
    tags = [
        line.split(":", 1)[1].strip() for line in wheel_text.splitlines() if line.startswith("Tag:")
    ]
    versions = [
        line.split(":", 1)[1].strip()
        for line in meta_text.splitlines()
        if line.startswith("Version:")
    ]
    if len(versions) != 1:
        raise CheckFailed(f"{wheel.name}: METADATA has {len(versions)} Version lines, expected 1")
    return tags, versions[0]


def manylinux_glibc(platform: str) -> tuple[tuple[int, int], str] | None:
    """``(glibc (major, minor), arch)`` of a manylinux platform tag, ``None`` otherwise."""
    m = MANYLINUX.match(platform)
    if m:
        return (int(m.group(1)), int(m.group(2))), m.group("arch")
    m = LEGACY.match(platform)
    if m:
        return LEGACY_MANYLINUX[m.group("name")], m.group("arch")
    return None


def tag_problems(tags: list[str], arch: str = "x86_64", python: str = "3.10") -> list[str]:
    """What is wrong with a wheel's tags for a release: empty when every tag is
    ``cp3X-abi3-manylinux…_<arch>`` with ``3.X`` the oldest supported Python."""
    if not tags:
        return ["the WHEEL file has no Tag line"]
    want_interpreter = "cp" + python.replace(".", "")
    problems = []
    for tag in tags:
        parts = tag.split("-")
        if len(parts) != 3:
            problems.append(f"tag {tag!r} is not interpreter-abi-platform")
            continue
        interpreter, abi, platform = parts
        if abi != "abi3":
            problems.append(
                f"tag {tag!r}: ABI {abi!r}, expected 'abi3' (one wheel for all Pythons)"
            )
        if interpreter != want_interpreter:
            problems.append(
                f"tag {tag!r}: interpreter {interpreter!r}, expected {want_interpreter!r} "
                f"(requires-python >= {python})"
            )
        many = manylinux_glibc(platform)
        if many is None:
            problems.append(
                f"tag {tag!r}: platform {platform!r} is not manylinux (an index refuses "
                "plain linux_* wheels); build with .ci/release"
            )
        elif many[1] != arch:
            problems.append(f"tag {tag!r}: architecture {many[1]!r}, expected {arch!r}")
    return problems


def glibc_needed(wheel: Path) -> tuple[int, int] | None:
    """The newest ``GLIBC_x.y`` symbol version the wheel's extension modules need
    (read with ``readelf``); ``None`` when ``readelf`` is not installed."""
    readelf = shutil.which("readelf")
    if readelf is None:
        return None
    newest = (0, 0)
    with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(wheel) as zf:
        for name in zf.namelist():
            if not name.endswith(".so"):
                continue
            path = Path(zf.extract(name, tmp))
            out = subprocess.run(
                [readelf, "--dyn-syms", "--wide", str(path)],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
            for major, minor in re.findall(r"GLIBC_(\d+)\.(\d+)", out):
                newest = max(newest, (int(major), int(minor)))
    return newest


def check_metadata(wheel: Path, arch: str = "x86_64") -> list[str]:
    """Every metadata check of one wheel; returns the tags (raises on a problem)."""
    tags, version = read_wheel_metadata(wheel)
    problems = tag_problems(tags, arch=arch, python=oldest_python())
    want = cargo_version()
    if version != want:
        problems.append(f"METADATA Version {version!r}, expected the Cargo version {want!r}")
    if not wheel.name.startswith(f"tillvib-{want}-"):
        problems.append(f"file name {wheel.name!r} does not carry version {want!r}")
    if problems:
        raise CheckFailed(f"{wheel.name}:\n  " + "\n  ".join(problems))
    needed = glibc_needed(wheel)
    promised = min(
        glibc for glibc, _ in filter(None, (manylinux_glibc(t.split("-")[2]) for t in tags))
    )
    if needed is None:
        print("  (readelf not found: the glibc symbol versions are not checked)")
    elif needed > promised:
        raise CheckFailed(
            f"{wheel.name}: its extension needs GLIBC_{needed[0]}.{needed[1]}, newer than "
            f"the glibc {promised[0]}.{promised[1]} its manylinux tag promises"
        )
    else:
        print(
            f"  extension needs GLIBC_{needed[0]}.{needed[1]} ≤ tag's {promised[0]}.{promised[1]}"
        )
    return tags


# ---- installing and smoke-testing -------------------------------------------------------


def find_python(version: str) -> Path:
    """pyenv's newest ``version.*`` interpreter."""
    try:
        root = subprocess.run(
            ["pyenv", "root"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError) as e:
        raise CheckFailed(f"pyenv not found ({e}): it provides the declared Pythons") from e
    found = sorted(
        Path(root, "versions").glob(f"{version}.*/bin/python"),
        key=lambda p: [int(x) for x in re.findall(r"\d+", p.parent.parent.name)],
    )
    if not found:
        raise CheckFailed(
            f"Python {version} is declared in pyproject.toml but not installed under "
            f"{root}/versions: pyenv install {version}"
        )
    return found[-1]


def no_rust_env(venv: Path) -> dict[str, str]:
    """The environment of an install that must not compile: the venv first on ``PATH``,
    every directory holding cargo, rustc or rustup removed, ``CARGO``/``RUSTC`` nowhere."""
    keep = []
    for entry in os.environ.get("PATH", "").split(os.pathsep):
        if not entry or ".cargo" in entry or "rustup" in entry:
            continue
        if any(shutil.which(tool, path=entry) for tool in ("cargo", "rustc", "rustup")):
            continue
        keep.append(entry)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("CARGO_", "RUSTUP_"))}
    env.update(
        PATH=os.pathsep.join([str(venv / "bin"), *keep]),
        CARGO="/nonexistent",
        RUSTC="/nonexistent",
        CARGO_HOME="/nonexistent",
        RUSTUP_HOME="/nonexistent",
        VIRTUAL_ENV=str(venv),
    )
    env.pop("PYTHONPATH", None)
    for tool in ("cargo", "rustc", "rustup"):
        if shutil.which(tool, path=env["PATH"]):
            raise CheckFailed(f"{tool} is still on PATH: {shutil.which(tool, path=env['PATH'])}")
    return env


def run(cmd: list[str], env: dict[str, str] | None = None, cwd: Path | None = None) -> str:
    done = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise CheckFailed(
            f"`{' '.join(cmd)}` exited with {done.returncode}:\n{done.stdout}\n{done.stderr}"
        )
    return done.stdout


def smoke_test(venv: Path, work: Path, version: str) -> str:
    """Import, ``tillvib --version``, a small campaign and its plot, in ``venv``."""
    env = no_rust_env(venv)
    python = str(venv / "bin" / "python")
    probe = (
        "import importlib.metadata as m, json, tillvib, tillvib._core as c; print(json.dumps("
        "[tillvib.__version__, m.version('tillvib'), tillvib.__file__, c.__file__]))"
    )
    module_version, dist_version, module_file, core_file = json.loads(
        run([python, "-c", probe], env=env, cwd=work)
    )
    for what, got in (
        ("tillvib.__version__", module_version),
        ("the installed metadata", dist_version),
    ):
        if got != version:
            raise CheckFailed(f"{what} is {got!r}, expected {version!r}")
    for path in (module_file, core_file):
        if not Path(path).resolve().is_relative_to(venv.resolve()):
            raise CheckFailed(f"tillvib was imported from {path}, outside the fresh venv {venv}")
    said = run([str(venv / "bin" / "tillvib"), "--version"], env=env, cwd=work).strip()
    if said != f"tillvib {version}":
        raise CheckFailed(f"`tillvib --version` says {said!r}, expected 'tillvib {version}'")
    run(
        [
            str(venv / "bin" / "tillvib"),
            "run",
            str(SMOKE_CAMPAIGN),
            "--out",
            "out",
            "--no-progress",
        ],
        env=env,
        cwd=work,
    )
    report = json.loads((work / "out" / "report.json").read_text(encoding="utf-8"))
    if report["tillvib_version"] != version:
        raise CheckFailed(
            f"report.json says tillvib {report['tillvib_version']!r}, expected {version!r}"
        )
    runs = report["statistics"]["campaign"]["runs"]
    asked = tomllib.loads(SMOKE_CAMPAIGN.read_text(encoding="utf-8"))["campaign"]["runs"]
    if runs != asked:
        raise CheckFailed(f"report.json counts {runs} runs, {SMOKE_CAMPAIGN.name} asks {asked}")
    png = work / "out" / "report.png"
    if not png.is_file():
        raise CheckFailed(f"tillvib run wrote no plot ({png})")
    data = png.read_bytes()
    if not data.startswith(PNG_SIGNATURE) or len(data) < MIN_PLOT_BYTES:
        raise CheckFailed(f"{png}: {len(data)} bytes, not a PNG of at least {MIN_PLOT_BYTES} bytes")
    return f"import, --version, {runs}-run campaign, report.png {len(data) // 1000} kB"


def check_wheel_installs(wheel: Path, python_version: str, version: str) -> None:
    python = find_python(python_version)
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix=f"tillvib-wheel-{python_version}-") as tmp:
        venv, work = Path(tmp, "venv"), Path(tmp, "work")
        work.mkdir()
        run([str(python), "-m", "venv", str(venv)])
        env = no_rust_env(venv)
        # binary packages only: neither tillvib nor a dependency may be built from source
        run(
            [
                str(venv / "bin" / "python"),
                "-m",
                "pip",
                "install",
                "-q",
                "--no-compile",  # byte-compiling scipy and matplotlib is most of an install
                "--only-binary=:all:",
                f"{wheel.resolve()}[plot]",
            ],
            env=env,
            cwd=work,
        )
        installed = time.monotonic()
        said = smoke_test(venv, work, version)
    print(
        f"  Python {python_version} ({python}): {said} — install {installed - started:.0f} s, "
        f"smoke test {time.monotonic() - installed:.0f} s"
    )


def check_sdist(dist: Path) -> None:
    """The sdist, unpacked outside the repository, builds and installs into a fresh venv."""
    sdists = sorted(dist.glob("tillvib-*.tar.gz"))
    if len(sdists) != 1:
        raise CheckFailed(
            f"{dist}: expected one tillvib-*.tar.gz, found {[p.name for p in sdists]}"
        )
    sdist, version = sdists[0], cargo_version()
    if sdist.name != f"tillvib-{version}.tar.gz":
        raise CheckFailed(f"{sdist.name}: expected tillvib-{version}.tar.gz")
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="tillvib-sdist-") as tmp:
        if Path(tmp).resolve().is_relative_to(ROOT):
            raise CheckFailed(f"the temporary directory {tmp} is inside the repository")
        with tarfile.open(sdist) as tf:
            if sys.version_info >= (3, 12):
                tf.extractall(tmp, filter="data")
            else:
                tf.extractall(tmp)  # our own archive
        source = Path(tmp, f"tillvib-{version}")
        venv, work = Path(tmp, "venv"), Path(tmp, "work")
        work.mkdir()
        run([sys.executable, "-m", "venv", str(venv)])
        env = {k: v for k, v in os.environ.items() if k not in ("CARGO_TARGET_DIR", "PYTHONPATH")}
        run(
            [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", str(source)],
            env=env,
            cwd=work,
        )
        probe = "import tillvib, tillvib._core; print(tillvib.__version__, tillvib._core.__file__)"
        got, core = run([str(venv / "bin" / "python"), "-c", probe], cwd=work).split()
        if got != version or not Path(core).resolve().is_relative_to(venv.resolve()):
            raise CheckFailed(f"the sdist's install imports tillvib {got} from {core}")
    took = time.monotonic() - started
    print(f"  {sdist.name}: built from a clean directory and imported — {took:.0f} s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=".ci/wheel-check", description=__doc__.split("\n\n")[0])
    parser.add_argument("dist", type=Path, help="directory holding the built wheel (and sdist)")
    parser.add_argument("--arch", default="x86_64", help="the wheel's architecture (x86_64)")
    parser.add_argument("--tags-only", action="store_true", help="only check the metadata")
    parser.add_argument("--sdist", action="store_true", help="check the sdist instead")
    args = parser.parse_args(argv)
    started = time.monotonic()
    try:
        if args.sdist:
            check_sdist(args.dist)
            return 0
        wheels = sorted(args.dist.glob(f"tillvib-*{args.arch}*.whl"))
        if len(wheels) != 1:
            found = [w.name for w in wheels]
            raise CheckFailed(f"{args.dist}: expected one tillvib-*{args.arch}*.whl, found {found}")
        wheel = wheels[0]
        print(f"+ wheel check of {wheel.name}")
        tags = check_metadata(wheel, arch=args.arch)
        print(f"  tags {', '.join(tags)}; version {cargo_version()}")
        if not args.tags_only:
            pythons = declared_pythons()
            if not pythons:
                raise CheckFailed(
                    "pyproject.toml declares no 'Programming Language :: Python :: 3.X'"
                )
            for python_version in pythons:
                check_wheel_installs(wheel, python_version, cargo_version())
    except CheckFailed as e:
        print(f"wheel check FAILED: {e}", file=sys.stderr)
        return 1
    print(f"  wheel check passed in {time.monotonic() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
