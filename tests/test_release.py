"""The release: one version everywhere, the release checks, the forge's workflow.

The version is defined once, in the Cargo workspace (``[workspace.package] version``);
``tillvib.__version__``, ``tillvib --version``, the installed wheel's metadata and
``report.json`` must all say it. ``.ci/wheel-check`` is exercised on synthetic wheels
(good and bad tags); the real wheels are checked by ``.ci/run`` and ``.ci/release``.
"""

from __future__ import annotations

import importlib.metadata
import json
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import tillvib
from tillvib.montecarlo import monte_carlo
from tillvib.report import write_report

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the same parser under its old name, a dependency of tillvib there
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
WHEEL_CHECK = ROOT / ".ci" / "wheel-check"
WORKFLOW = ROOT / ".github" / "workflows" / "release.yml"


def cargo_version() -> str:
    cargo = tomllib.loads((ROOT / "Cargo.toml").read_text(encoding="utf-8"))
    return str(cargo["workspace"]["package"]["version"])


def project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def declared_pythons() -> list[str]:
    return [
        m.group(1)
        for c in project()["classifiers"]
        if (m := re.fullmatch(r"Programming Language :: Python :: (3\.\d+)", c))
    ]


# ---- one version ------------------------------------------------------------------------


def test_the_version_is_defined_once_in_the_cargo_workspace():
    assert re.fullmatch(r"\d+\.\d+\.\d+", cargo_version())
    assert "version" in project()["dynamic"] and "version" not in project()
    for manifest in [*sorted(ROOT.glob("crates/*/Cargo.toml")), ROOT / "benches/Cargo.toml"]:
        package = tomllib.loads(manifest.read_text(encoding="utf-8"))["package"]
        assert package["version"] == {"workspace": True}, manifest


def test_every_place_says_the_cargo_version(tmp_path):
    version = cargo_version()
    # 1. the module (the extension's CARGO_PKG_VERSION)
    assert tillvib.__version__ == version
    assert tillvib._core.__version__ == version
    # 2. the console script, in a fresh process
    script = Path(sys.executable).with_name("tillvib")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "tillvib"]
    said = subprocess.run(
        [*cmd, "--version"], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert said == f"tillvib {version}"
    # 3. the installed distribution's metadata: the METADATA of the wheel it came from
    assert importlib.metadata.version("tillvib") == version
    # 4. report.json of a campaign
    result = monte_carlo(
        tillvib.Implement.preset("row-unit"), "C", 3.0, 1.0, runs=2, progress=False
    )
    write_report(result, tmp_path, plot=False)
    report = json.loads((tmp_path / "report.json").read_text(encoding="utf-8"))
    assert report["tillvib_version"] == version


def test_the_changelog_has_a_released_section_for_the_version():
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    headings = re.findall(r"^## \[([^\]]+)\](.*)$", text, re.M)
    assert headings[0][0] == "Unreleased", "an [Unreleased] section comes first"
    released = dict(headings[1:])
    assert cargo_version() in released, f"no '## [{cargo_version()}]' section"
    assert re.fullmatch(r" — \d{4}-\d{2}-\d{2}", released[cargo_version()])
    assert headings[1][0] == cargo_version(), "the newest release is the Cargo version"


# ---- what the package declares ---------------------------------------------------------


def test_the_declared_pythons_start_at_requires_python():
    pythons = declared_pythons()
    assert pythons == ["3.10", "3.11", "3.12", "3.13"]
    assert project()["requires-python"] == f">={pythons[0]}"


def test_license_and_urls():
    assert project()["license"] == "MIT OR Apache-2.0"
    for name in project()["license-files"]:
        assert (ROOT / name).is_file(), name
    cargo = tomllib.loads((ROOT / "Cargo.toml").read_text(encoding="utf-8"))
    assert cargo["workspace"]["package"]["license"] == project()["license"]
    repository = cargo["workspace"]["package"]["repository"]
    assert project()["urls"]["Repository"] == repository
    assert all(url.startswith(repository) for url in project()["urls"].values())


# ---- the wheel check's metadata check, on synthetic wheels --------------------------


def synthetic_wheel(
    dist: Path,
    tags: list[str],
    version: str | None = None,
    name: str | None = None,
    extension: Path | None = None,
) -> Path:
    """A wheel holding ``WHEEL``, ``METADATA`` and, if given, an extension module."""
    version = version or cargo_version()
    dist.mkdir(parents=True, exist_ok=True)
    wheel = dist / (name or f"tillvib-{cargo_version()}-cp310-abi3-test_x86_64.whl")
    info = f"tillvib-{version}.dist-info"
    with zipfile.ZipFile(wheel, "w") as zf:
        zf.writestr(
            f"{info}/WHEEL",
            "Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: false\n"
            + "".join(f"Tag: {tag}\n" for tag in tags),
        )
        zf.writestr(
            f"{info}/METADATA", f"Metadata-Version: 2.4\nName: tillvib\nVersion: {version}\n"
        )
        if extension is not None:
            zf.write(extension, f"tillvib/{extension.name}")
    return wheel


def wheel_check(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["bash", str(WHEEL_CHECK), *args, "--tags-only"], capture_output=True, text=True
    )


@pytest.mark.parametrize(
    "tags",
    [
        ["cp310-abi3-manylinux_2_17_x86_64", "cp310-abi3-manylinux2014_x86_64"],  # maturin's
        ["cp310-abi3-manylinux_2_28_x86_64"],
        ["cp310-abi3-manylinux2010_x86_64"],
    ],
    ids=["manylinux2014", "manylinux_2_28", "manylinux2010"],
)
def test_wheel_check_accepts_abi3_manylinux_x86_64(tmp_path, tags):
    synthetic_wheel(tmp_path, tags)
    done = wheel_check(str(tmp_path))
    assert done.returncode == 0, done.stderr
    assert ", ".join(tags) in done.stdout


@pytest.mark.parametrize(
    ("tags", "complaint"),
    [
        (["cp310-abi3-linux_x86_64"], "is not manylinux"),  # what `pip wheel` builds
        (["cp310-cp310-manylinux_2_17_x86_64"], "expected 'abi3'"),
        (["cp311-abi3-manylinux_2_17_x86_64"], "expected 'cp310'"),
        (["cp310-abi3-manylinux_2_17_aarch64"], "architecture 'aarch64'"),
        (["cp310-abi3-musllinux_1_2_x86_64"], "is not manylinux"),
        (["cp310-abi3-macosx_11_0_x86_64"], "is not manylinux"),
        (["cp310-abi3-manylinux_2_17_x86_64", "cp310-abi3-linux_x86_64"], "is not manylinux"),
        (["py3-none-any"], "expected 'abi3'"),
        ([], "no Tag line"),
    ],
)
def test_wheel_check_refuses_other_tags(tmp_path, tags, complaint):
    synthetic_wheel(tmp_path, tags)
    done = wheel_check(str(tmp_path))
    assert done.returncode == 1
    assert "wheel check FAILED" in done.stderr and complaint in done.stderr


def test_wheel_check_refuses_another_version(tmp_path):
    synthetic_wheel(tmp_path, ["cp310-abi3-manylinux_2_17_x86_64"], version="0.0.1")
    done = wheel_check(str(tmp_path))
    assert done.returncode == 1
    assert f"expected the Cargo version '{cargo_version()}'" in done.stderr


def test_wheel_check_needs_exactly_one_wheel(tmp_path):
    assert "found []" in wheel_check(str(tmp_path)).stderr
    synthetic_wheel(tmp_path, ["cp310-abi3-manylinux_2_17_x86_64"])
    synthetic_wheel(
        tmp_path,
        ["cp310-abi3-manylinux_2_17_x86_64"],
        name=f"tillvib-{cargo_version()}-cp310-abi3-other_x86_64.whl",
    )
    done = wheel_check(str(tmp_path))
    assert done.returncode == 1 and "expected one" in done.stderr


@pytest.mark.skipif(shutil.which("readelf") is None, reason="readelf (binutils) is not installed")
def test_wheel_check_refuses_a_tag_older_than_the_glibc_the_extension_needs(tmp_path):
    # The extension this test runs with, whatever built it: Rust's std needs glibc 2.17,
    # so no build can honour manylinux1 (glibc 2.5), and every build fits glibc 2.99.
    extension = Path(tillvib._core.__file__)
    synthetic_wheel(tmp_path / "old", ["cp310-abi3-manylinux1_x86_64"], extension=extension)
    done = wheel_check(str(tmp_path / "old"))
    assert done.returncode == 1
    assert "newer than the glibc 2.5 its manylinux tag promises" in done.stderr
    synthetic_wheel(tmp_path / "new", ["cp310-abi3-manylinux_2_99_x86_64"], extension=extension)
    done = wheel_check(str(tmp_path / "new"))
    assert done.returncode == 0, done.stderr
    assert re.search(r"extension needs GLIBC_2\.\d+ ≤ tag's 2\.99", done.stdout)


def test_wheel_check_aarch64(tmp_path):
    synthetic_wheel(tmp_path, ["cp310-abi3-manylinux_2_17_aarch64"], name="tillvib-x-aarch64.whl")
    assert wheel_check(str(tmp_path), "--arch", "aarch64").returncode == 1  # the file name
    synthetic_wheel(
        tmp_path / "ok",
        ["cp310-abi3-manylinux_2_17_aarch64"],
        name=f"tillvib-{cargo_version()}-cp310-abi3-manylinux_2_17_aarch64.whl",
    )
    assert wheel_check(str(tmp_path / "ok"), "--arch", "aarch64").returncode == 0


# ---- the forge's workflow ---------------------------------------------------------------


def test_the_release_workflow_parses_and_publishes_on_tags():
    yaml = pytest.importorskip("yaml", reason="PyYAML is not installed: the workflow is not parsed")
    workflow = yaml.safe_load(WORKFLOW.read_text(encoding="utf-8"))
    triggers = workflow.get("on", workflow.get(True))  # YAML 1.1 reads a bare `on` as True
    assert triggers["push"]["tags"] == ["v*"]
    jobs = workflow["jobs"]
    assert {"linux", "macos", "windows", "sdist", "test", "publish"} <= set(jobs)
    assert jobs["linux"]["strategy"]["matrix"]["target"] == ["x86_64", "aarch64"]
    assert jobs["macos"]["strategy"]["matrix"]["target"] == ["x86_64", "aarch64"]
    for name in ("linux", "macos", "windows", "sdist"):
        uses = [step.get("uses", "") for step in jobs[name]["steps"]]
        assert any(u.startswith("PyO3/maturin-action@") for u in uses), name
    linux_build = next(s for s in jobs["linux"]["steps"] if "maturin-action" in s.get("uses", ""))
    assert linux_build["with"]["manylinux"] == "2014"  # the policy .ci/release builds
    assert jobs["test"]["strategy"]["matrix"]["python"] == declared_pythons()
    publish = jobs["publish"]
    assert publish["if"] == "startsWith(github.ref, 'refs/tags/v')"
    assert set(publish["needs"]) == {"linux", "macos", "windows", "sdist", "test"}
    assert publish["permissions"] == {"id-token": "write"}  # trusted publishing, no token
    assert any(
        s.get("uses", "").startswith("pypa/gh-action-pypi-publish@") for s in publish["steps"]
    )
