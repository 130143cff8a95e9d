"""Env steps/s of beltgrasp from Python: the native vector env (Rust threads,
GIL released) against Gymnasium's SyncVectorEnv over the single env, and the
bare Rust VecEnv under them, interleaved round by round (this VM drifts).

    python3 tools/bench_python.py [--envs 16] [--threads 2] [--steps 2000] [--rounds 3]

Prints one JSON line: per setting, the median env steps/s over the rounds.
"""
import argparse
import json
import statistics
import time

import gymnasium as gym
import numpy as np

import beltgrasp
from beltgrasp._native import VecEnv


def rate(step, reset, n, steps, rng):
    reset()
    actions = rng.uniform(-1, 1, (steps, n, 7)).astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        step(a)
    return steps * n / (time.perf_counter() - t0)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--steps", type=int, default=1000, help="vector steps per measurement")
    p.add_argument("--rounds", type=int, default=3)
    a = p.parse_args()
    rng = np.random.default_rng(0)
    native = gym.make_vec(beltgrasp.ENV_ID, num_envs=a.envs, vectorization_mode="vector_entry_point", threads=a.threads)
    raw = VecEnv(None, a.envs, a.threads, 0, "same_step", False)
    sync = gym.vector.SyncVectorEnv([lambda: beltgrasp.ConveyorGraspEnv() for _ in range(a.envs)])
    settings = {
        "native_vector_env": (native.step, lambda: native.reset(seed=0)),
        "native_binding_only": (raw.step, lambda: raw.reset(0)),
        "gymnasium_sync_vector_env": (sync.step, lambda: sync.reset(seed=0)),
    }
    runs = {k: [] for k in settings}
    for _ in range(a.rounds):
        for k, (step, reset) in settings.items():
            runs[k].append(rate(step, reset, a.envs, a.steps, rng))
    out = {"envs": a.envs, "threads": a.threads, "steps_per_measurement": a.steps * a.envs, "rounds": a.rounds}
    out.update({f"{k}_env_steps_per_s": round(statistics.median(v), 1) for k, v in runs.items()})
    out["native_over_sync"] = round(out["native_vector_env_env_steps_per_s"] / out["gymnasium_sync_vector_env_env_steps_per_s"], 2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
