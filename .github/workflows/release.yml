# The route to a release (docs/release.md): wheels for every platform, the sdist, a test
# of the wheels, and the upload to PyPI when a tag v* is pushed. It mirrors
# .ci/release (maturin, abi3, manylinux2014) on the forge's runners; it cannot run on
# the development machine.
name: release

on:
  push:
    tags: ["v*"]
  pull_request:
  workflow_dispatch:

permissions:
  contents: read

jobs:
  linux:
    runs-on: ubuntu-latest
    strategy:
      matrix:
        target: [x86_64, aarch64]
    steps:
      - uses: actions/checkout@v4
      - uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          manylinux: "2014"
          args: --release --locked --out dist
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-linux-${{ matrix.target }}
          path: dist

  # both macOS wheels on the arm64 runner (Apple's toolchain cross-compiles x86_64)
  macos:
    runs-on: macos-14
    strategy:
      matrix:
        target: [x86_64, aarch64]
    steps:
      - uses: actions/checkout@v4
      - uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --locked --out dist
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-macos-${{ matrix.target }}
          path: dist

  windows:
    runs-on: windows-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.10"
          architecture: x64
      - uses: PyO3/maturin-action@v1
        with:
          target: x64
          args: --release --locked --out dist
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-windows-x64
          path: dist

  sdist:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: PyO3/maturin-action@v1
        with:
          command: sdist
          args: --out dist
      - name: the sdist builds and imports from a clean directory
        run: |
          python3 -m venv "$RUNNER_TEMP/venv"
          cd "$RUNNER_TEMP"
          tar xzf "$GITHUB_WORKSPACE"/dist/tillvib-*.tar.gz
          "$RUNNER_TEMP/venv/bin/python" -m pip install ./tillvib-*/
          "$RUNNER_TEMP/venv/bin/python" -c "import tillvib; print(tillvib.__version__)"
      - uses: actions/upload-artifact@v4
        with:
          name: sdist
          path: dist

  # The wheels of Linux x86_64 and aarch64, macOS arm64 and Windows x86_64 (the macOS
  # x86_64 wheel is built, not run), under every Python pyproject.toml declares, without
  # a Rust toolchain: install, `tillvib --version`, the smoke campaign and its plot; the
  # whole test suite on Linux.
  test:
    needs: [linux, macos, windows]
    runs-on: ${{ matrix.os }}
    strategy:
      fail-fast: false
      matrix:
        os: [ubuntu-latest, ubuntu-24.04-arm, macos-14, windows-latest]
        python: ["3.10", "3.11", "3.12", "3.13"]
    defaults:
      run:
        shell: bash
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: ${{ matrix.python }}
      - uses: actions/download-artifact@v4
        with:
          pattern: wheels-*
          merge-multiple: true
          path: dist
      - name: install the wheel (binary only)
        run: |
          python -m pip install --only-binary=:all: --no-index --find-links dist --no-deps tillvib
          python -m pip install --only-binary=:all: "tillvib[plot]"
      - name: smoke test
        run: |
          cd "$RUNNER_TEMP"
          tillvib --version
          tillvib run "$GITHUB_WORKSPACE/.ci/smoke-campaign.toml" --out smoke --no-progress
          test -s smoke/report.png
      - name: test suite
        if: runner.os == 'Linux'
        run: |
          python -m pip install "tillvib[test]" pyyaml
          python -m pytest -q -p no:cacheprovider

  publish:
    if: startsWith(github.ref, 'refs/tags/v')
    needs: [linux, macos, windows, sdist, test]
    runs-on: ubuntu-latest
    environment:
      name: pypi
      url: https://pypi.org/p/tillvib
    permissions:
      id-token: write  # trusted publishing: no token is stored in the repository
    steps:
      - uses: actions/download-artifact@v4
        with:
          merge-multiple: true
          path: dist
      - uses: pypa/gh-action-pypi-publish@release/v1
        with:
          packages-dir: dist
