"""Stable-Baselines3 PPO on beltgrasp's Stage 1, on the native vector env.

    python3 examples/sb3_ppo.py --steps 1000000 --envs 16 --threads 2

SB3's PPO with beltgrasp's own PPO settings (configs/default.toml [ppo]):
16 envs, 2048 steps per update (128 per env), minibatches of 256, 10 epochs,
lr 3e-4, gamma 0.99, GAE lambda 0.95, clip 0.2, no entropy bonus, value
coefficient 0.5, gradient norm 0.5, separate 2 x 64 ReLU actor and critic,
log-std 0, observations and rewards normalized and clipped at 10
(VecNormalize). One difference stays: beltgrasp squashes the actor's mean with
tanh, SB3's MlpPolicy does not (SB3 clips the sampled action to [-1, 1]).

Prints one JSON line: env steps, wall-clock, env steps/s, the success rate of
the last 100 episodes and the env steps at which it first reached 0.8;
`--curve FILE.csv` writes that success rate after every rollout.
"""
import argparse
import json
import sys
import time
from collections import deque

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from beltgrasp.sb3 import BeltgraspVecEnv


class Successes(BaseCallback):
    """Success of the episodes that ended (info["success"] at their last step)."""

    def __init__(self, target=0.8):
        super().__init__()
        self.last = deque(maxlen=100)
        self.episodes = 0
        self.target = target
        self.steps_to_target = None
        self.curve = []  # (env steps, wall-clock s, success rate of the last 100 episodes)
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done:
                self.last.append(bool(info["success"]))
                self.episodes += 1
        return True

    def rate(self):
        return float(np.mean(self.last)) if self.last else None

    def _on_rollout_end(self) -> None:
        rate = self.rate()
        self.curve.append((self.num_timesteps, time.perf_counter() - self.t0, rate))
        if len(self.curve) % 10 == 0:  # a line a log can read, every 10 updates
            print(f"[progress] {self.num_timesteps} env steps, success (last 100) {rate}, {self.curve[-1][1]:.0f} s",
                  file=sys.stderr, flush=True)
        if self.steps_to_target is None and rate is not None and len(self.last) == self.last.maxlen and rate >= self.target:
            self.steps_to_target = self.num_timesteps


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1_000_000)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--threads", type=int, default=2, help="env worker threads (Rust), and torch's threads")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--config", default=None, help="a TOML file (default: the embedded Stage 1 config)")
    p.add_argument("--save", default=None, help="where to save the SB3 model (.zip; the VecNormalize statistics beside it, .pkl)")
    p.add_argument("--curve", default=None, help="a CSV of the success rate after every rollout")
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    venv = BeltgraspVecEnv(num_envs=a.envs, config=a.config, threads=a.threads, seed=a.seed)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0, clip_reward=10.0, gamma=0.99)
    n_steps = max(8, 2048 // a.envs)
    model = PPO(
        "MlpPolicy", venv, n_steps=n_steps, batch_size=min(256, n_steps * a.envs), n_epochs=10,
        learning_rate=3e-4, gamma=0.99, gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, vf_coef=0.5,
        max_grad_norm=0.5, policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.ReLU),
        seed=a.seed, device="cpu", verbose=0,
    )
    cb = Successes()
    t0 = time.perf_counter()
    model.learn(a.steps, callback=cb)
    wall = time.perf_counter() - t0
    if a.save:
        model.save(a.save)
        venv.save(a.save.removesuffix(".zip") + ".vecnormalize.pkl")
    if a.curve:
        with open(a.curve, "w") as f:
            f.write("env_steps,wall_s,success_rate_last_100\n")
            f.writelines(f"{s},{w:.2f},{'' if r is None else r}\n" for s, w, r in cb.curve)
    print(json.dumps({
        "algo": "sb3_ppo", "env_steps": int(model.num_timesteps), "wall_s": round(wall, 2),
        "env_steps_per_s": round(model.num_timesteps / wall, 1), "episodes": cb.episodes,
        "success_rate_last_100": cb.rate(), "steps_to_80": cb.steps_to_target,
    }))


if __name__ == "__main__":
    main()
