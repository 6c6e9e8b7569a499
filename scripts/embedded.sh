#!/usr/bin/env bash
# The no_std filter step on a Cortex-M4F, in single precision (gfimu_core::ekf32, the FPU's):
# builds the firmware in embedded/ for thumbv7em-none-eabihf, runs it under QEMU's mps2-an386
# (Cortex-M4F) machine on a recorded 12-channel spin, and prints what it measured:
#   instructions per step: N              (mean over 2000 steps, counted with -icount)
#   max relative deviation from f64: X    (against the host's f64 filter on the same samples)
# then the flash and RAM the firmware and the filter take, and the double-precision soft-float
# calls left in the step. It fails when the deviation exceeds 1e-4, or the count is more than
# 10 % above benches/embedded_baseline.toml (or more than 30 % below it: record a speed-up with
# `scripts/embedded.sh --update`). qemu-system-arm is installed with apt-get where it is
# missing; the Rust target with rustup.
#
#     scripts/embedded.sh            check
#     scripts/embedded.sh --update   measure and write the count into the baseline
set -euo pipefail
cd "$(dirname "$0")/.."
baseline=benches/embedded_baseline.toml
max_growth=10  # per cent
max_drop=30    # per cent
update=0
if [[ "${1:-}" == "--update" ]]; then
  update=1
elif [[ -n "${1:-}" ]]; then
  echo "usage: $0 [--update]" >&2
  exit 2
fi
target=thumbv7em-none-eabihf
steps=${GFIMU_EMBEDDED_STEPS:-2000}

if ! command -v qemu-system-arm >/dev/null 2>&1; then
  echo "   installing qemu-system-arm (apt-get)"
  apt-get update -qq >/dev/null
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq qemu-system-arm >/dev/null
fi
rustup target list --installed | grep -qx "$target" || rustup target add "$target" >/dev/null

out="$PWD/target/embedded"
mkdir -p "$out"
# The fixture: samples, the filter's tables and the host's f64 rates. Built as test.sh's core
# tests build their examples (test profile, clippy-driver), so it reuses that build.
RUSTC_WORKSPACE_WRAPPER=clippy-driver CLIPPY_ARGS=-Dwarnings \
  cargo run --profile test --locked -q -p gfimu-core --example embedded_fixture -- \
  "$out/fixture.bin" "$steps"
# Formatted and linted like the workspace (clippy-driver as the compiler of the firmware crate).
(cd embedded && cargo fmt --check &&
  GFIMU_EMBEDDED_FIXTURE="$out/fixture.bin" RUSTC_WORKSPACE_WRAPPER=clippy-driver \
    CLIPPY_ARGS=-Dwarnings cargo build --release --locked -q)
elf=embedded/target/$target/release/gfimu-embedded

report=$(timeout 600 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 -nographic \
  -monitor none -serial none -semihosting-config enable=on,target=native \
  -icount shift=0 -kernel "$elf")
echo "$report"
# Flash: the code and constants of the firmware, less the embedded fixture.
section_size() { printf '%d' "0x$(readelf -S -W "$elf" | awk -v s="$1" '{ for (i = 1; i < NF; i++) if ($i == s) print $(i + 4) }')"; }
text=$(section_size .text)
rodata=$(section_size .rodata)
fixture=$(stat -c %s "$out/fixture.bin")
echo "flash: .text $text bytes, .rodata $((rodata - fixture)) bytes besides the $fixture-byte fixture"
# The flash the step needs: the code reachable from `Ekf::step` through direct branches
# (function sizes from llvm-nm, branches from llvm-objdump).
reach='
FNR == NR {
  if ($3 ~ /^[tT]$/) { name = $0; sub(/^[^ ]+ [^ ]+ [^ ]+ /, "", name); size[name] = $2 + 0 }
  next
}
/^[0-9a-f]+ <[^$].*>:$/ { fn = substr($0, index($0, "<") + 1); sub(/>:$/, "", fn); next }
/\tbl\t.*<__aeabi_(d[a-z0-9]+|f2d|[a-z0-9]*2d)>/ { soft[fn]++ }
/\t(bl|b|b\.w|blx)\t.*<[^$]/ {
  t = substr($0, index($0, "<") + 1); sub(/(\+0x[0-9a-f]+)?>.*$/, "", t)
  if (t != fn) edge[fn] = edge[fn] SUBSEP t
}
END {
  for (f in size) if (f ~ /ekf32::filter::Ekf.*::step/) todo[++n] = f
  while (n > 0) {
    f = todo[n--]
    if (f in seen) continue
    seen[f] = 1; total += size[f]; count++; calls += soft[f]
    k = split(edge[f], ts, SUBSEP)
    for (i = 1; i <= k; i++) if (ts[i] != "" && !(ts[i] in seen)) todo[++n] = ts[i]
  }
  printf "flash of the step: %d bytes of code in %d functions reachable from Ekf::step\n", total, count
  printf "double-precision soft-float calls in the step: %d\n", calls
}'
if command -v llvm-objdump >/dev/null 2>&1 && command -v llvm-nm >/dev/null 2>&1; then
  reached=$(awk "$reach" <(llvm-nm -S -C --defined-only --radix=d "$elf") \
    <(llvm-objdump -d -C --no-show-raw-insn "$elf"))
  echo "$reached"
  # The step computes in single precision only: a double-precision call in it fails.
  if ! grep -qx "double-precision soft-float calls in the step: 0" <<<"$reached"; then
    echo "FAIL: the f32 step calls double-precision soft-float routines" >&2
    exit 1
  fi
else
  echo "llvm-objdump or llvm-nm is missing: the flash of the step and the soft-float calls are not counted"
fi
# Calls of the double-precision soft-float routines, by the function that makes them (the
# step itself should make none; the firmware's own f64 bookkeeping and rare paths may).
if command -v llvm-objdump >/dev/null 2>&1; then
  calls=$(llvm-objdump -d -C --no-show-raw-insn "$elf" |
    awk '/^[0-9a-f]+ <[^$].*>:$/ { fn = substr($0, index($0, "<") + 1); sub(/(::h[0-9a-f]+)?>:$/, "", fn) }
         /\tbl\t.*<__aeabi_(d[a-z0-9]+|f2d|[a-z0-9]*2d)>/ { n[fn]++ }
         END { for (f in n) print n[f], f }' | sort -rn)
  echo "double-precision soft-float calls in the firmware: $(awk '{ s += $1 } END { print s + 0 }' <<<"$calls") (by function: $(
    awk '{ printf "%s%s %s", sep, $1, $2; sep = ", " }' <<<"$calls"))"
fi
deviation=$(sed -n 's/^max relative deviation from f64: //p' <<<"$report")
per_step=$(sed -n 's/^instructions per step: //p' <<<"$report")
awk -v d="$deviation" 'BEGIN { exit !(d <= 1e-4) }' || {
  echo "embedded.sh: the firmware's rates deviate from the host's by $deviation (> 1e-4)" >&2
  exit 1
}
kept=$(sed -n 's/^instructions_per_step *= *\([0-9]*\).*/\1/p' "$baseline")
if ((update)); then
  sed -i "s/^instructions_per_step *=.*/instructions_per_step = $per_step/" "$baseline"
  echo "   wrote $baseline ($per_step instructions per step)"
elif ((per_step * 100 > kept * (100 + max_growth))); then
  echo "embedded.sh: $per_step instructions per step, more than $max_growth % over $kept ($baseline)" >&2
  exit 1
elif ((per_step * 100 < kept * (100 - max_drop))); then
  echo "embedded.sh: $per_step instructions per step, more than $max_drop % below $kept ($baseline):" >&2
  echo "  if the speed-up is meant, record it with 'scripts/embedded.sh --update' and commit it" >&2
  exit 1
else
  echo "   $per_step instructions per step (baseline $kept in $baseline)"
fi
