#!/usr/bin/env bash
# Runs the simulator without libtorch (examples/simulate: URDF import, the
# conveyor cell, Bullet through the C shim, the env) under valgrind memcheck
# and fails on any memory error or definite leak. Installs valgrind (apt) if
# it is missing. Usage: bash tools/ci/memcheck.sh [EPISODES]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
command -v valgrind >/dev/null || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq valgrind >/dev/null; }
cargo build --release --no-default-features --example simulate
log="$(mktemp)"
valgrind --tool=memcheck --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite \
    target/release/examples/simulate "${1:-1}" 2> "$log" || { cat "$log" >&2; rm -f "$log"; echo "memcheck: errors (above)" >&2; exit 1; }
grep -E "ERROR SUMMARY|definitely lost|indirectly lost" "$log"
rm -f "$log"
