#!/usr/bin/env bash
# Build the API reference and the walk-throughs (their code runs) into docs/_build/html, with
# every Sphinx warning an error; always from scratch (-E), so the pages' code runs each time. Needs
# .venv (./scripts/setup.sh). About 1 min on a busy 2-core machine (20 s of CPU time, half of it the
# calibration on the real-data page).
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$PWD/.venv/bin:$PATH"
python -m sphinx -E -W --keep-going -q -b html docs docs/_build/html
echo "docs: docs/_build/html/index.html"
