#!/usr/bin/env bash
# Set up, then run every check and test: formatting and lints, the Rust tests (including the
# no_std build of the core), and the Python tests.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
export PATH="$PWD/.venv/bin:$PATH"
echo "== lint"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -q -- -D warnings
ruff check python tests benches
ruff format --check python tests benches
echo "== rust"
cargo build -p gfimu-core --no-default-features --locked -q
cargo test --workspace --exclude gfimu-py --locked -q
echo "== python"
GFIMU_HYPOTHESIS_PROFILE=${GFIMU_HYPOTHESIS_PROFILE:-ci} python -m pytest -q
