#!/bin/bash
# One interleaved window of the fast physics profile against parity and
# SB3 + PyBullet (issue: training past Bullet's parity cap): `bench ppo` with
# no config (parity), with 10 solver iterations at 1/240 s, with
# `[physics] profile = "fast"`, then tools/reference/bench_sb3.py on PyBullet with 16
# and 1 envs, ROUNDS times (default 3); one line per run, "<round> <name>
# <JSON>", and the medians as a last JSON line. Needs pybullet==3.2.7
# (`pip install pybullet==3.2.7`). Run it on an otherwise idle machine.
#   bash tools/bench/bench_fast_profile.sh [ROUNDS] > bench-ppo.txt
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds="${1:-3}"
bin="${BELTGRASP_BIN:-target/release/beltgrasp}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
printf '[physics]\nsolver_iterations = 10\n' > "$tmp/it10.toml"
printf '[physics]\nprofile = "fast"\n' > "$tmp/fast.toml"
python3 -c "import pybullet" 2>/dev/null || { echo "tools/bench/bench_fast_profile.sh: pybullet is not installed (pip install pybullet==3.2.7)" >&2; exit 1; }
for r in $(seq "$rounds"); do
  echo "$r parity $("$bin" bench ppo --json --updates 24 | tail -1)"
  echo "$r it10 $("$bin" --config "$tmp/it10.toml" bench ppo --json --updates 24 | tail -1)"
  echo "$r fast $("$bin" --config "$tmp/fast.toml" bench ppo --json --updates 24 | tail -1)"
  echo "$r sb3-16 $(python3 tools/reference/bench_sb3.py --env pybullet --envs 16 --updates 3 | tail -1)"
  echo "$r sb3-1 $(python3 tools/reference/bench_sb3.py --env pybullet --envs 1 --updates 3 | tail -1)"
done | tee "$tmp/lines"
python3 tools/bench/window_medians.py "$tmp/lines" --bench fast_profile_window --ratio fast_over_parity=fast/parity \
    --ratio fast_over_sb3_16=fast/sb3-16 --ratio fast_over_sb3_1=fast/sb3-1
