#!/usr/bin/env bash
# Instructions per filter step, counted by valgrind's callgrind (deterministic, unlike wall time
# on a busy machine), against the counts kept in benches/icount_baseline.toml.
#
# For each case of the baseline (a layout and a mode of benches/src/bin/ekf_steps.rs, or, in
# the [tracking_board24] table, a mode of benches/src/bin/tracking_steps.rs: the rate tracker
# on the MIMU4444-like board) the step binary runs twice, STEPS_A and STEPS_B steps; the
# difference of the two counts over STEPS_B - STEPS_A is the cost of one step without the
# set-up. The check fails when a count
# is more than 10 % above its baseline (a slowdown), and when it is more than 30 % below it
# (a speed-up the baseline does not record yet: update it so that the next slowdown shows).
#
#     scripts/icount.sh            check
#     scripts/icount.sh --update   measure and write the counts into the baseline
#
# The filter step runs the copy of itself compiled for the widest SIMD the CPU offers (pulp's
# runtime dispatch: AVX2 and FMA, as on the machines the counts were taken on); on a CPU without
# them the step runs the portable copy, which does about 20 % more instructions, and the check is
# skipped (its counts would not compare).
#
# valgrind is installed with apt-get when it is missing. The step binary is a [[bin]] of
# gfimu-benches, not an example, so that building it does not build criterion and its
# dependencies (dev-dependencies, which every example gets). gfimu-py is in the same build, so
# that the dependencies resolve with the features the extension's build gives them (numpy
# turns some on): after ./scripts/setup.sh, with the same RUSTC_WORKSPACE_WRAPPER, only the two
# binaries compile (and link with fat LTO, about 25 s of CPU), then 5 s for the counts.
set -euo pipefail
cd "$(dirname "$0")/.."
baseline=benches/icount_baseline.toml
steps_a=1000
steps_b=3000
max_growth=10  # per cent
max_drop=30    # per cent

update=0
if [[ "${1:-}" == "--update" ]]; then
  update=1
elif [[ -n "${1:-}" ]]; then
  echo "usage: $0 [--update]" >&2
  exit 2
fi

for flag in avx2 fma; do
  if ! grep -qw "$flag" /proc/cpuinfo; then
    echo "icount: skipped, this CPU has no $flag (the baseline counts are of the AVX2 copy)"
    exit 0
  fi
done

if ! command -v valgrind >/dev/null 2>&1; then
  echo "valgrind is missing: installing it with apt-get"
  sudo=""
  [[ $(id -u) -ne 0 ]] && sudo=sudo
  $sudo apt-get update -qq && $sudo apt-get install -y -qq valgrind >/dev/null
fi

cargo build --release --locked -q -p gfimu-benches -p gfimu-py --bin ekf_steps --bin tracking_steps

# Instructions of one run of `ekf_steps LAYOUT MODE STEPS` (`tracking_steps MODE STEPS` for the
# layout tracking_board24).
count() {
  local run
  if [[ "$1" == tracking_board24 ]]; then
    run=(target/release/tracking_steps "$2" "$3")
  else
    run=(target/release/ekf_steps "$1" "$2" "$3")
  fi
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "${run[@]}" 2>&1 >/dev/null |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}

# The cases: "layout mode count" per line, from the [layout] tables of the baseline.
cases=$(awk '
  /^\[/ { gsub(/[][]/, ""); layout = $0; next }
  /^[a-z_]+ *= *[0-9]+/ { gsub(/ /, ""); split($0, kv, "="); print layout, kv[1], kv[2] }
' "$baseline")
if [[ -z "$cases" ]]; then
  echo "no cases in $baseline" >&2
  exit 1
fi

failed=0
new=$(mktemp)
trap 'rm -f "$new"' EXIT
cp "$baseline" "$new"
while read -r layout mode kept; do
  a=$(count "$layout" "$mode" "$steps_a")
  b=$(count "$layout" "$mode" "$steps_b")
  per_step=$(((b - a) / (steps_b - steps_a)))
  change=$(awk -v n="$per_step" -v k="$kept" 'BEGIN { if (k > 0) printf "%+.1f %%", 100 * (n - k) / k; else printf "new" }')
  printf '   %-16s %-9s %6d instructions per step (baseline %d, %s)\n' \
    "$layout" "$mode" "$per_step" "$kept" "$change"
  if ((update)); then
    # Replace the count of this mode inside the table of this layout.
    awk -v layout="$layout" -v mode="$mode" -v n="$per_step" '
      /^\[/ { inside = ($0 == "[" layout "]") }
      inside && $1 == mode { print mode " = " n; next }
      { print }
    ' "$new" >"$new.tmp" && mv "$new.tmp" "$new"
  elif ((per_step * 100 > kept * (100 + max_growth))); then
    echo "FAIL: $layout/$mode grew by more than $max_growth % over $baseline" >&2
    failed=1
  elif ((per_step * 100 < kept * (100 - max_drop))); then
    echo "FAIL: $layout/$mode dropped by more than $max_drop % below $baseline: if the speed-up" >&2
    echo "      is meant, record it with 'scripts/icount.sh --update' and commit the baseline" >&2
    failed=1
  fi
done <<<"$cases"
if ((update)); then
  cp "$new" "$baseline"
  echo "   wrote $baseline"
fi
exit "$failed"
