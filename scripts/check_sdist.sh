#!/usr/bin/env bash
# Check the source distribution as a user without a matching wheel gets it: build the sdist,
# install it with pip into a new virtualenv outside the checkout, import gfimu there and run a
# small computation; and check that the licence files are in the sdist, the installed wheel and
# the gfimu-core crate package.
#
# The build shares this checkout's target/ (CARGO_TARGET_DIR), so the release artifacts of
# ./scripts/setup.sh are reused: cargo still resolves the sdist's Cargo.lock with --locked and
# checks every source file the build depends on, and rebuilds (and fails) if one is missing.
# The sdist holds the files git tracks (`sdist-generator = "git"`): `git add` a new file first.
# Needs .venv (./scripts/setup.sh) and network access to PyPI (or its local cache).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
export PATH="$root/.venv/bin:$PATH"
work=$(mktemp -d "${TMPDIR:-/tmp}/gfimu-sdist.XXXXXX")
trap 'rm -rf "$work"' EXIT

maturin sdist -o "$work/dist" >"$work/sdist.log" 2>&1 || { cat "$work/sdist.log" >&2; exit 1; }
sdist=$(ls "$work"/dist/gfimu-*.tar.gz)
tar -tzf "$sdist" >"$work/sdist-files"
for f in LICENSE-MIT LICENSE-APACHE Cargo.lock; do
  grep -qx "gfimu-[^/]*/$f" "$work/sdist-files" || { echo "sdist lacks $f" >&2; exit 1; }
done

python -m venv "$work/venv"
CARGO_TARGET_DIR="$root/target" "$work/venv/bin/python" -m pip install -q "$sdist"

cd "$work"
"$work/venv/bin/python" - "$root" <<'EOF'
import importlib.metadata as md
import sys

import numpy as np

import gfimu

assert not gfimu.__file__.startswith(sys.argv[1]), gfimu.__file__
licences = {p.name for p in md.files("gfimu") if "licenses" in p.parts}
assert licences == {"LICENSE-MIT", "LICENSE-APACHE"}, licences
lay = gfimu.presets.get("son2026_fig6", l=0.05)
ix = gfimu.indices(lay)
sim = gfimu.simulate(lay, gfimu.trajectories.spin(10.0, (1, 2, 3)), fs=1000.0, duration=0.1, noise=None)
x = gfimu.estimate_ls(lay, sim.y)
# Noise-free outputs: least squares recovers every identifiable variable exactly.
err = np.abs(x[:, ix.identifiable] - sim.truth[:, ix.identifiable]).max()
assert ix.rank == 9 and err < 1e-9, (ix.rank, err)
print(f"sdist: installed {gfimu.__version__} outside the checkout; rank {ix.rank}, LS error {err:.1e}")
EOF
cd "$root"

cargo package -p gfimu-core --list --locked --allow-dirty >"$work/crate-files"
for f in LICENSE-MIT LICENSE-APACHE README.md; do
  grep -qx "$f" "$work/crate-files" || { echo "crate package of gfimu-core lacks $f" >&2; exit 1; }
done
