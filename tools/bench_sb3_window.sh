#!/bin/bash
# One interleaved window of SB3 PPO on beltgrasp's native vector env against
# SB3 PPO on the PyBullet env of tools/bench_sb3.py (issue: beltgrasp from
# Python): the same learner and settings (16 envs, torch on 1 and on 2
# threads), beltgrasp's env under parity physics and under `[physics] profile =
# "fast"`, and SB3 on an env that does nothing (SB3's own cost: the ceiling of
# any env), ROUNDS times (default 3); one line per run, "<round> <name>
# <JSON>", and the medians and ratios to PyBullet as a last JSON line. Needs
# pybullet==3.2.7 (`pip install pybullet==3.2.7`). Run it on an otherwise idle
# machine.
#   bash tools/bench_sb3_window.sh [ROUNDS] > bench-sb3.txt
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-3}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
printf '[physics]\nprofile = "fast"\n' > "$tmp/fast.toml"
python3 -c "import pybullet" 2>/dev/null || { echo "tools/bench_sb3_window.sh: pybullet is not installed (pip install pybullet==3.2.7)" >&2; exit 1; }
bench() { python3 tools/bench_sb3.py --envs 16 --updates 3 "$@" | tail -1; }
for r in $(seq "$rounds"); do
  for t in 1 2; do
    echo "$r pybullet-t$t $(bench --env pybullet --torch-threads $t)"
    echo "$r beltgrasp-t$t $(bench --env beltgrasp --threads 2 --torch-threads $t)"
    echo "$r beltgrasp-fast-t$t $(bench --env beltgrasp --threads 2 --torch-threads $t --config "$tmp/fast.toml")"
    echo "$r null-t$t $(bench --env null --torch-threads $t)"
  done
done | tee "$tmp/lines"
python3 - "$tmp/lines" <<'PY'
import json, statistics, sys
runs = {}
for line in open(sys.argv[1]):
    _, name, js = line.split(" ", 2)
    runs.setdefault(name, []).append(json.loads(js)["env_steps_per_s"])
m = {k: statistics.median(v) for k, v in runs.items()}
over = {k: v / m["pybullet-" + k.rsplit("-", 1)[1]] for k, v in m.items() if not k.startswith("pybullet")}
print(json.dumps({"bench": "sb3_window", "median_env_steps_per_s": m, "over_pybullet_same_torch_threads": over}))
PY
