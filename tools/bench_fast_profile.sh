#!/bin/bash
# One interleaved window of the fast physics profile against parity and
# SB3 + PyBullet (issue: training past Bullet's parity cap): `bench ppo` with
# no config (parity), with 10 solver iterations at 1/240 s, with
# `[physics] profile = "fast"`, then tools/bench_sb3.py on PyBullet with 16
# and 1 envs, ROUNDS times (default 3); one line per run, "<round> <name>
# <JSON>", and the medians as a last JSON line. Needs pybullet==3.2.7
# (`pip install pybullet==3.2.7`). Run it on an otherwise idle machine.
#   bash tools/bench_fast_profile.sh [ROUNDS] > bench-ppo.txt
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-3}"
bin="${BELTGRASP_BIN:-target/release/beltgrasp}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
printf '[physics]\nsolver_iterations = 10\n' > "$tmp/it10.toml"
printf '[physics]\nprofile = "fast"\n' > "$tmp/fast.toml"
python3 -c "import pybullet" 2>/dev/null || { echo "tools/bench_fast_profile.sh: pybullet is not installed (pip install pybullet==3.2.7)" >&2; exit 1; }
for r in $(seq "$rounds"); do
  echo "$r parity $("$bin" bench ppo --json --updates 24 | tail -1)"
  echo "$r it10 $("$bin" --config "$tmp/it10.toml" bench ppo --json --updates 24 | tail -1)"
  echo "$r fast $("$bin" --config "$tmp/fast.toml" bench ppo --json --updates 24 | tail -1)"
  echo "$r sb3-16 $(python3 tools/bench_sb3.py --env pybullet --envs 16 --updates 3 | tail -1)"
  echo "$r sb3-1 $(python3 tools/bench_sb3.py --env pybullet --envs 1 --updates 3 | tail -1)"
done | tee "$tmp/lines"
python3 - "$tmp/lines" <<'PY'
import json, statistics, sys
runs = {}
for line in open(sys.argv[1]):
    _, name, js = line.split(" ", 2)
    runs.setdefault(name, []).append(json.loads(js)["env_steps_per_s"])
m = {k: statistics.median(v) for k, v in runs.items()}
print(json.dumps({"bench": "fast_profile_window", "median_env_steps_per_s": m,
                  "fast_over_parity": m["fast"] / m["parity"], "fast_over_sb3_16": m["fast"] / m["sb3-16"],
                  "fast_over_sb3_1": m["fast"] / m["sb3-1"]}))
PY
