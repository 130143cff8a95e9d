"""Env steps/s of beltgrasp from Python, beside the same vector stepped in Rust.

    python3 -m beltgrasp.bench [--envs 16] [--threads 2] [--steps 1000] [--rounds 3]

Interleaved round by round (this VM drifts 10-25 % over hours, so only
interleaved figures compare), each setting with random actions:
- rust: the vector stepped from Rust with actions drawn in Rust, no Python
  per step (what `beltgrasp bench env` measures);
- native_vector_env: gymnasium.make_vec(..., vectorization_mode="vector_entry_point"),
  actions drawn by numpy, infos batched;
- sync_vector_env: Gymnasium's SyncVectorEnv over the single env (the
  baseline a Python-only binding gives).
Prints one JSON line: each setting's median env steps/s and the binding's
share of the Rust rate.
"""
import argparse
import json
import statistics
import time

import gymnasium as gym
import numpy as np

import beltgrasp


def python_rate(envs, n, steps, rng):
    envs.reset(seed=0)
    actions = rng.uniform(-1, 1, (steps + 50, n, 7)).astype(np.float32)
    for a in actions[:50]:
        envs.step(a)
    t0 = time.perf_counter()
    for a in actions[50:]:
        envs.step(a)
    return steps * n / (time.perf_counter() - t0)


def main():
    p = argparse.ArgumentParser(prog="python3 -m beltgrasp.bench", description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--steps", type=int, default=1000, help="vector steps per measurement")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--config", default=None)
    a = p.parse_args()
    rng = np.random.default_rng(0)
    native = gym.make_vec(beltgrasp.ENV_ID, num_envs=a.envs, vectorization_mode="vector_entry_point", threads=a.threads, config=a.config)
    sync = gym.vector.SyncVectorEnv([lambda: beltgrasp.ConveyorGraspEnv(a.config) for _ in range(a.envs)])
    raw = native.unwrapped._native
    runs = {"rust": [], "native_vector_env": [], "sync_vector_env": []}
    for r in range(a.rounds):
        raw.reset(0)
        runs["rust"].append(raw.rust_rate(a.steps, r)[0])
        runs["native_vector_env"].append(python_rate(native, a.envs, a.steps, rng))
        runs["sync_vector_env"].append(python_rate(sync, a.envs, a.steps, rng))
    med = {k: statistics.median(v) for k, v in runs.items()}
    print(json.dumps({
        "bench": "python", "envs": a.envs, "threads": a.threads, "vector_steps": a.steps, "rounds": a.rounds,
        **{f"{k}_env_steps_per_s": round(v, 1) for k, v in med.items()},
        "native_share_of_rust": round(med["native_vector_env"] / med["rust"], 3),
        "native_over_sync": round(med["native_vector_env"] / med["sync_vector_env"], 2),
    }))


if __name__ == "__main__":
    main()
