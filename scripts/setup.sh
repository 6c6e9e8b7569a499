#!/usr/bin/env bash
# Set up everything on a fresh machine: a virtualenv in .venv with the pinned Python tools, and
# the gfimu package built from this checkout (Rust core in release mode) and installed into it.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-}
if [ -z "$PY" ]; then
  for cand in python3.11 python3; do command -v "$cand" >/dev/null 2>&1 && { PY=$cand; break; }; done
fi
[ -x .venv/bin/python ] || "$PY" -m venv .venv
export VIRTUAL_ENV="$PWD/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
python -m pip install -q --disable-pip-version-check -r requirements-dev.txt
# maturin installs the package's dependencies with pip; PIP_QUIET keeps pip from listing every
# optional dependency it skips.
PIP_QUIET=1 maturin develop --release --locked -q
