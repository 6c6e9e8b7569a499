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
# Each step says what it does; pip and cargo show their own progress (cargo's bar on a terminal,
# a line per crate compiled otherwise), so no step is silent for long.
echo "setup: the pinned Python tools into .venv (pip; about 1 min the first time, seconds after)"
python -m pip install --disable-pip-version-check --progress-bar on -r requirements-dev.txt |
  { grep -v '^Requirement already satisfied' || true; }
echo "setup: gfimu built in release and installed into .venv (cargo inside maturin; about 3 min on"
echo "       2 cores from a cold cache, seconds when nothing changed)"
# maturin installs the package's dependencies with pip; PIP_QUIET keeps pip from listing every
# optional dependency it skips.
PIP_QUIET=1 maturin develop --release --locked
