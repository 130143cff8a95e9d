#!/usr/bin/env bash
# A Ray cluster on this machine, and RLlib PPO on it with 1 and 2 env runners.
#
#   bash tools/ray/ray_cluster.sh [ITERATIONS]   # start the head, run both, stop it; one JSON line per run
#   bash tools/ray/ray_cluster.sh start          # start the head and leave it running
#   bash tools/ray/ray_cluster.sh stop
#
# With a head running, any run joins it:
#   RAY_AUTH_MODE=token python3 examples/rllib_ppo.py --address 127.0.0.1:6379 --env-runners 2 --steps 400000
#
# Token authentication is on (RAY_AUTH_MODE=token, the token in ~/.ray/auth_token,
# generated on the first start): Ray 2.60's GCS listens on every interface
# whatever --node-ip-address says, and refuses whoever lacks the token. To train
# on more machines, start the head on an address the others reach:
#   RAY_AUTH_MODE=token ray start --head --node-ip-address=HEAD_IP --port=6379
# and on each worker machine (with beltgrasp installed by tools/setup.sh, and the
# head's ~/.ray/auth_token copied to the same place, or RAY_AUTH_TOKEN set to it):
#   RAY_AUTH_MODE=token ray start --address=HEAD_IP:6379
# then run examples/rllib_ppo.py --address auto --env-runners N on the head:
# RLlib places the env runners on every node's CPUs.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
PORT="${BELTGRASP_RAY_PORT:-6379}"
export RAY_AUTH_MODE=token

start() {
    ray stop --force >/dev/null 2>&1 || true
    ray get-auth-token --generate >/dev/null
    ray start --head --node-ip-address=127.0.0.1 --port="$PORT" --num-cpus="$(nproc)" --include-dashboard=false \
        --disable-usage-stats >&2
}
stop() { ray stop --force >/dev/null 2>&1 || true; }

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    *)
        ITERATIONS="${1:-5}"
        trap stop EXIT
        start
        for runners in 1 2; do
            python3 "$ROOT/examples/rllib_ppo.py" --address 127.0.0.1:"$PORT" --env-runners "$runners" --envs-per-runner 4 \
                --iterations "$ITERATIONS" --batch 2048 2>/dev/null | tail -n 1
        done
        ;;
esac
