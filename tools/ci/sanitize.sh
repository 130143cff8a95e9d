#!/usr/bin/env bash
# Runs the simulator without libtorch (examples/simulate: URDF import, the
# conveyor cell, Bullet through the C shim, the env, EPISODES episodes) with
# the C++ shim built under gcc's AddressSanitizer and UndefinedBehaviorSanitizer
# (BELTGRASP_SANITIZE, read by bullet-sys/build.rs; a target folder of its own,
# target/sanitize) and fails on any report. Debian's Bullet itself is not
# instrumented: what is checked is every shim call and what it does with
# Bullet's memory. Usage: bash tools/ci/sanitize.sh [EPISODES]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
export BELTGRASP_SANITIZE=address,undefined
export CARGO_TARGET_DIR=target/sanitize
cargo build --release --no-default-features --example simulate
log="$(mktemp)"
# The ASan runtime first in the process (the Rust binary itself is not instrumented).
if ! LD_PRELOAD="$(gcc -print-file-name=libasan.so) $(gcc -print-file-name=libubsan.so)" \
    ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:exitcode=99 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:exitcode=98 \
    "$CARGO_TARGET_DIR/release/examples/simulate" "${1:-1}" > "$log" 2>&1; then
    cat "$log" >&2
    rm -f "$log"
    echo "sanitize: AddressSanitizer / UndefinedBehaviorSanitizer reported errors (above)" >&2
    exit 1
fi
if grep -Eq "runtime error|AddressSanitizer|LeakSanitizer" "$log"; then
    cat "$log" >&2
    rm -f "$log"
    echo "sanitize: a sanitizer report (above)" >&2
    exit 1
fi
tail -n 1 "$log"
echo "sanitize: 0 AddressSanitizer, 0 UndefinedBehaviorSanitizer reports"
rm -f "$log"
