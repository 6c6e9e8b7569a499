#!/usr/bin/env bash
# The no_std filter step on a Cortex-M4F: builds the firmware in embedded/ for
# thumbv7em-none-eabihf, runs it under QEMU's mps2-an386 (Cortex-M4F) machine on a recorded
# 12-channel spin, and prints what it measured:
#   instructions per step: N              (mean over 2000 steps, counted with -icount)
#   max relative deviation from f64: X    (against the host's f64 filter on the same samples)
# then the flash and RAM the firmware and the filter take. qemu-system-arm is installed with
# apt-get where it is missing; the Rust target with rustup.
set -euo pipefail
cd "$(dirname "$0")/.."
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
deviation=$(sed -n 's/^max relative deviation from f64: //p' <<<"$report")
awk -v d="$deviation" 'BEGIN { exit !(d <= 1e-4) }' || {
  echo "embedded.sh: the firmware's rates deviate from the host's by $deviation (> 1e-4)" >&2
  exit 1
}
