"""Ray RLlib PPO (new API stack) on beltgrasp's Stage 1, on one machine or a Ray cluster.

    python3 examples/rllib_ppo.py --env-runners 2 --steps 600000 --curve rllib.csv
    python3 examples/rllib_ppo.py --address auto ...   # on a cluster started by tools/ray/ray_cluster.sh

The env is registered with ``register_env``; each env runner (a Ray actor, on
any node of the cluster) builds its own ``beltgrasp.ConveyorGraspEnv``s, each
wrapped in Gymnasium's NormalizeObservation and NormalizeReward (clipped at 10,
as beltgrasp's and SB3's VecNormalize). PPO with beltgrasp's settings
(configs/default.toml [ppo]) where RLlib has them: 2048 env steps per
iteration, minibatches of 256, 10 epochs, lr 3e-4, gamma 0.99, lambda 0.95,
clip 0.2, no KL penalty, no entropy bonus, value coefficient 0.5, gradient
norm 0.5, separate 2 x 64 ReLU actor and critic. The actions' log standard
deviation is RLlib's default, an output of the actor; `--log-std free` makes
it a parameter of its own, as beltgrasp's and SB3's are (`free_log_std`; on
Stage 1 it learned no better: results/README.md). `--init orthogonal` starts
the networks as SB3 and beltgrasp do (orthogonal weights, the policy's outputs
near zero) instead of torch's default.

An env runner is a process of its own: one that made the env by its Gymnasium
id would need the ``module:id`` form,
``gym.make("beltgrasp:beltgrasp/ConveyorGrasp-v0")``, since the plain id exists
only once ``import beltgrasp`` has run in that process (``NamespaceNotFound``
otherwise).

Prints one JSON line: env steps, wall-clock, env steps/s (sampling and
learning together), the success rate of the last 100 episodes (of each env
runner, averaged) and the env steps at which it first reached 0.8;
`--curve FILE.csv` writes, for every iteration, the last 100 episodes'
success, collision and time-limit rates, the gripper's mean distance to
the grasp point at their ends, and the entropy of the policy's actions (the
learner's mean over the iteration's batch).
"""
import argparse
import json
import os
import sys
import time

import numpy as np
import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.tune.registry import register_env


def make_env(env_config):
    import gymnasium as gym

    import beltgrasp  # imported in each env runner's process

    env = beltgrasp.ConveyorGraspEnv(env_config.get("config"))
    env = gym.wrappers.NormalizeObservation(env)
    env = gym.wrappers.TransformObservation(env, lambda o: np.clip(o, -10.0, 10.0).astype(np.float32), env.observation_space)
    env = gym.wrappers.NormalizeReward(env, gamma=0.99)
    return gym.wrappers.TransformReward(env, lambda r: float(np.clip(r, -10.0, 10.0)))


OUTCOMES = ("success", "collision", "timeout", "final_distance_m")
COLUMNS = ("success_rate_last_100", "collision_rate_last_100", "timeout_rate_last_100", "final_distance_m_last_100",
           "policy_entropy")


class Outcomes(RLlibCallback):
    """Logs how each episode ended, from the info at its last step: success,
    a collision, the time limit (a truncation), and the gripper's distance to
    the grasp point then. RLlib reports the mean of each env runner's last 100, averaged over
    the runners."""

    def on_episode_end(self, *, episode, metrics_logger=None, **kwargs):
        info = episode.get_infos(-1)
        success = bool(info.get("success", False))
        collision = info.get("collision") is not None
        values = (success, collision, episode.is_truncated, info.get("distance_m", float("nan")))
        for key, value in zip(OUTCOMES, values):
            metrics_logger.log_value(key, float(value), reduce="mean", window=100)


def orthogonal_init(*, algorithm, **kwargs):
    """SB3's and beltgrasp's initialization in place of torch's default: orthogonal
    weights, gain sqrt(2) in the hidden layers, 0.01 on the policy's outputs (its
    mean action starts near zero in every state), 1 on the value's; zero biases.
    Applied to the learner's module, then sent to the env runners."""
    import torch

    def init(learner):
        for name, layer in learner.module["default_policy"].named_modules():
            if isinstance(layer, torch.nn.Linear):
                gain = 0.01 if name.startswith("pi.") else 1.0 if name.startswith("vf.") else 2**0.5
                torch.nn.init.orthogonal_(layer.weight, gain)
                torch.nn.init.zeros_(layer.bias)

    algorithm.learner_group.foreach_learner(init)
    algorithm.env_runner_group.sync_weights(
        from_worker_or_learner_group=algorithm.learner_group, inference_only=True, timeout_seconds=60.0
    )


def finite_or_none(value):
    return float(value) if value is not None and np.isfinite(value) else None


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--address", default=None, help="a Ray cluster's address ('auto' for the local one); default: start Ray here")
    p.add_argument("--env-runners", type=int, default=2)
    p.add_argument("--envs-per-runner", type=int, default=4)
    p.add_argument("--steps", type=int, default=None, help="env steps to train for (default: --iterations iterations)")
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--batch", type=int, default=2048, help="env steps per training iteration")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--config", default=None, help="a beltgrasp TOML config (default: the embedded Stage 1)")
    p.add_argument("--log-std", choices=["observation", "free"], default="observation",
                   help="the actions' log standard deviation: an output of the actor (RLlib's default), "
                   "or a parameter of its own (beltgrasp's and SB3's)")
    p.add_argument("--init", choices=["torch", "orthogonal"], default="torch",
                   help="the networks' initial weights: torch's default (RLlib's), or SB3's and beltgrasp's orthogonal")
    p.add_argument("--curve", default=None, help="a CSV of the episodes' outcomes and the policy's entropy after every iteration")
    a = p.parse_args()
    if a.address:
        ray.init(address=a.address)
    else:
        # A Ray of its own, even where a cluster runs on this machine (which ray.init() would join).
        ray.init(address="local", num_cpus=max(2, a.env_runners + 1), include_dashboard=False)
    register_env("beltgrasp", make_env)
    config = (
        PPOConfig()
        .environment("beltgrasp", env_config={"config": a.config})
        .env_runners(num_env_runners=a.env_runners, num_envs_per_env_runner=a.envs_per_runner, num_cpus_per_env_runner=1)
        .training(
            train_batch_size_per_learner=a.batch, minibatch_size=min(256, a.batch), num_epochs=10, lr=3e-4, gamma=0.99,
            lambda_=0.95, clip_param=0.2, use_kl_loss=False, entropy_coeff=0.0, vf_loss_coeff=0.5, vf_clip_param=float("inf"),
            grad_clip=0.5, grad_clip_by="global_norm",
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[64, 64], fcnet_activation="relu", vf_share_layers=False,
                                                    free_log_std=a.log_std == "free"))
        .callbacks(Outcomes, on_algorithm_init=orthogonal_init if a.init == "orthogonal" else None)
        .debugging(seed=a.seed)
    )
    algo = config.build_algo()
    t0 = time.perf_counter()
    result, steps, curve, steps_to_80 = {}, 0, [], None
    iteration = 0
    while (steps < a.steps) if a.steps else (iteration < a.iterations):
        result = algo.train()
        iteration += 1
        env_runners = result.get("env_runners", {})
        steps = int(env_runners.get("num_env_steps_sampled_lifetime", 0))
        outcomes = [finite_or_none(env_runners.get(key)) for key in OUTCOMES]
        entropy = finite_or_none(result.get("learners", {}).get("default_policy", {}).get("entropy"))
        rate = outcomes[0]
        curve.append((steps, time.perf_counter() - t0, *outcomes, entropy))
        if steps_to_80 is None and rate is not None and rate >= 0.8:
            steps_to_80 = steps
        if iteration % 10 == 0:  # a line a log can read, every 10 iterations
            print(f"[progress] {steps} env steps, success (last 100) {rate}, {curve[-1][1]:.0f} s", file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0
    if a.curve:
        tmp = a.curve + ".tmp"
        with open(tmp, "w") as f:
            f.write(",".join(("env_steps", "wall_s", *COLUMNS)) + "\n")
            f.writelines(f"{s},{w:.2f}," + ",".join("" if v is None else str(v) for v in rest) + "\n" for s, w, *rest in curve)
        os.replace(tmp, a.curve)
    env_runners = result.get("env_runners", {})
    print(json.dumps({
        "algo": "rllib_ppo", "env_runners": a.env_runners, "envs_per_runner": a.envs_per_runner,
        "env_steps": steps, "wall_s": round(wall, 2), "env_steps_per_s": round(steps / wall, 1) if wall > 0 else None,
        "episode_return_mean": env_runners.get("episode_return_mean"),
        **dict(zip(COLUMNS, curve[-1][2:] if curve else [None] * len(COLUMNS))), "steps_to_80": steps_to_80,
        "nodes": len(ray.nodes()),
    }))
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
