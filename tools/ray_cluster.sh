#!/usr/bin/env bash
# A Ray cluster on this machine, and RLlib PPO on it with 1 and 2 env runners.
#
#   bash tools/ray_cluster.sh [ITERATIONS]       # start the head, run both, stop it
#
# The head binds to 127.0.0.1 (nothing outside this machine can join). To
# train on more machines, start the head on an address the others reach:
#   ray start --head --node-ip-address=HEAD_IP --port=6379
# and on each worker machine (with beltgrasp installed by tools/setup.sh):
#   ray start --address=HEAD_IP:6379
# then run examples/rllib_ppo.py --address auto --env-runners N on the head:
# RLlib places the env runners on every node's CPUs.
# Prints one JSON line per run (examples/rllib_ppo.py's report).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ITERATIONS="${1:-5}"
PORT="${BELTGRASP_RAY_PORT:-6379}"
cleanup() { ray stop --force >/dev/null 2>&1 || true; }
trap cleanup EXIT
ray stop --force >/dev/null 2>&1 || true
ray start --head --node-ip-address=127.0.0.1 --port="$PORT" --num-cpus="$(nproc)" --include-dashboard=false --disable-usage-stats >&2
for runners in 1 2; do
    python3 "$ROOT/examples/rllib_ppo.py" --address 127.0.0.1:"$PORT" --env-runners "$runners" --envs-per-runner 4 \
        --iterations "$ITERATIONS" --batch 2048 2>/dev/null | tail -n 1
done
