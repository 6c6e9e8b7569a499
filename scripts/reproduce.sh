#!/usr/bin/env bash
# The main job: set up, then reproduce the paper's tables side by side with gfimu's numbers.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
.venv/bin/gfimu reproduce table2
.venv/bin/gfimu reproduce table4
