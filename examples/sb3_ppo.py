"""Stable-Baselines3 PPO on beltgrasp's Stage 1, on the native vector env.

    python3 examples/sb3_ppo.py --steps 1000000 --envs 16 --threads 2

(SB3's PPO with the hyperparameters of beltgrasp's own configs/default.toml
[ppo] where SB3 has them.) Prints one JSON line: env steps, wall-clock, env
steps/s and the success rate of the last 100 episodes.
"""
import argparse
import json
import time
from collections import deque

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from beltgrasp.sb3 import BeltgraspVecEnv


class Successes(BaseCallback):
    """Success of the episodes that ended (info["success"] at their last step)."""

    def __init__(self):
        super().__init__()
        self.last = deque(maxlen=100)
        self.episodes = 0

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done:
                self.last.append(bool(info["success"]))
                self.episodes += 1
        return True


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--config", default=None, help="a TOML file (default: the embedded Stage 1 config)")
    p.add_argument("--save", default=None, help="where to save the SB3 model (.zip)")
    a = p.parse_args()
    venv = BeltgraspVecEnv(num_envs=a.envs, config=a.config, threads=a.threads, seed=a.seed)
    n_steps = max(8, 2048 // a.envs)
    model = PPO(
        "MlpPolicy", venv, n_steps=n_steps, batch_size=min(512, n_steps * a.envs), n_epochs=10,
        learning_rate=3e-4, gamma=0.99, gae_lambda=0.95, clip_range=0.2, seed=a.seed, device="cpu", verbose=0,
    )
    cb = Successes()
    t0 = time.perf_counter()
    model.learn(a.steps, callback=cb)
    wall = time.perf_counter() - t0
    if a.save:
        model.save(a.save)
    print(json.dumps({
        "algo": "sb3_ppo", "env_steps": int(model.num_timesteps), "wall_s": round(wall, 2),
        "env_steps_per_s": round(model.num_timesteps / wall, 1), "episodes": cb.episodes,
        "success_rate_last_100": float(np.mean(cb.last)) if cb.last else None,
    }))


if __name__ == "__main__":
    main()
