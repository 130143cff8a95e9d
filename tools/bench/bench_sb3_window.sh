#!/bin/bash
# One interleaved window of SB3 PPO on beltgrasp's native vector env against
# SB3 PPO on the PyBullet env of tools/reference/bench_sb3.py (issue: beltgrasp from
# Python): the same learner and settings (16 envs, torch on 1 and on 2
# threads), beltgrasp's env under parity physics and under `[physics] profile =
# "fast"`, and SB3 on an env that does nothing (SB3's own cost: the ceiling of
# any env), ROUNDS times (default 3); one line per run, "<round> <name>
# <JSON>", and the medians and ratios to PyBullet as a last JSON line. Needs
# pybullet==3.2.7 (`pip install pybullet==3.2.7`). Run it on an otherwise idle
# machine.
#   bash tools/bench/bench_sb3_window.sh [ROUNDS] > bench-sb3.txt
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds="${1:-3}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
printf '[physics]\nprofile = "fast"\n' > "$tmp/fast.toml"
python3 -c "import pybullet" 2>/dev/null || { echo "tools/bench/bench_sb3_window.sh: pybullet is not installed (pip install pybullet==3.2.7)" >&2; exit 1; }
bench() { python3 tools/reference/bench_sb3.py --envs 16 --updates 3 "$@" | tail -1; }
for r in $(seq "$rounds"); do
  for t in 1 2; do
    echo "$r pybullet-t$t $(bench --env pybullet --torch-threads $t)"
    echo "$r beltgrasp-t$t $(bench --env beltgrasp --threads 2 --torch-threads $t)"
    echo "$r beltgrasp-fast-t$t $(bench --env beltgrasp --threads 2 --torch-threads $t --config "$tmp/fast.toml")"
    echo "$r null-t$t $(bench --env null --torch-threads $t)"
  done
done | tee "$tmp/lines"
ratios=()
for t in 1 2; do
  for name in beltgrasp beltgrasp-fast null; do ratios+=(--ratio "$name-t${t}_over_pybullet=$name-t$t/pybullet-t$t"); done
done
python3 tools/bench/window_medians.py "$tmp/lines" --bench sb3_window "${ratios[@]}"
