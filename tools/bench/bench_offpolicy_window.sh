#!/bin/bash
# One interleaved window of beltgrasp's off-policy learners against
# Stable-Baselines3's (issue: the paper's learning experiments): `beltgrasp
# bench offpolicy --algos X` and `tools/reference/bench_sb3.py --algo X` (SB3 on the
# PyBullet env) for X = sac, td3, ddpg, one env and one gradient step per env
# step, each on 1 and on 2 threads (ours: env and torch threads; SB3's: torch's),
# STEPS timed after 600 warm-up steps, ROUNDS times (default 3); one line per
# run, "<round> <name> <JSON>", and the medians with ours over SB3's at the
# same threads as a last JSON line. Needs pybullet==3.2.7. Run it on an
# otherwise idle machine.
#   bash tools/bench/bench_offpolicy_window.sh [ROUNDS] [STEPS] > bench-offpolicy.txt
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds="${1:-3}"
steps="${2:-1000}"
bin="${BELTGRASP_BIN:-target/release/beltgrasp}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
python3 -c "import pybullet" 2>/dev/null || { echo "tools/bench/bench_offpolicy_window.sh: pybullet is not installed (pip install pybullet==3.2.7)" >&2; exit 1; }
ratios=()
for t in 1 2; do
  for a in sac td3 ddpg; do ratios+=(--ratio "$a-t${t}_over_sb3=$a-t$t/sb3-$a-t$t"); done
done
for r in $(seq "$rounds"); do
  for t in 1 2; do
    for a in sac td3 ddpg; do
      echo "$r $a-t$t $("$bin" bench offpolicy --json --algos "$a" --threads "$t" --steps "$steps" --warmup 600 | tail -1)"
      echo "$r sb3-$a-t$t $(python3 tools/reference/bench_sb3.py --algo "$a" --torch-threads "$t" --steps "$steps" --warmup 600 | tail -1)"
    done
  done
done | tee "$tmp/lines"
python3 tools/bench/window_medians.py "$tmp/lines" --bench offpolicy_window "${ratios[@]}"
