#!/usr/bin/env bash
# Build the distributions for PyPI into dist/: the sdist and a release wheel for Linux x86_64
# tagged manylinux2014 (manylinux_2_17: glibc 2.17 or newer, e.g. RHEL 7/8, Ubuntu 18.04/20.04),
# then show what auditwheel finds in the wheel.
#
# The extension module is linked by zig (the `ziglang` package from PyPI) against the symbols of
# glibc 2.17, Rust's minimum for x86_64 Linux, so the wheel does not depend on the glibc of the
# machine that builds it; maturin strips it (`strip = true` in pyproject.toml). The build has its
# own target directory (target/wheel): a different linker would otherwise rebuild target/release.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/python ] || ./scripts/setup.sh
export PATH="$PWD/.venv/bin:$PATH"
python -m pip install -q --disable-pip-version-check "ziglang~=0.17.1" "auditwheel~=6.8.2"
rm -f dist/gfimu-*.whl dist/gfimu-*.tar.gz
maturin sdist -o dist
CARGO_TARGET_DIR=target/wheel maturin build --release --locked --zig --compatibility manylinux2014 -o dist
auditwheel show dist/gfimu-*manylinux*.whl
