"""Ray RLlib PPO (new API stack) on beltgrasp's Stage 1, on one machine or a Ray cluster.

    python3 examples/rllib_ppo.py --env-runners 2 --iterations 50
    python3 examples/rllib_ppo.py --address auto ...   # on a cluster started by tools/ray_cluster.sh

The env is registered with ``register_env``; each env runner (a Ray actor, on
any node of the cluster) builds its own ``beltgrasp.ConveyorGraspEnv``s.
Prints one JSON line: env steps, wall-clock, env steps/s (sampling and
learning together) and the last iteration's mean episode return.
"""
import argparse
import json
import time

import ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.tune.registry import register_env


def make_env(env_config):
    import beltgrasp  # imported in each env runner's process

    return beltgrasp.ConveyorGraspEnv(env_config.get("config"))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--address", default=None, help="a Ray cluster's address ('auto' for the local one); default: start Ray here")
    p.add_argument("--env-runners", type=int, default=2)
    p.add_argument("--envs-per-runner", type=int, default=4)
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--batch", type=int, default=2048, help="env steps per training iteration")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--config", default=None, help="a beltgrasp TOML config (default: the embedded Stage 1)")
    a = p.parse_args()
    if a.address:
        ray.init(address=a.address)
    else:
        ray.init(num_cpus=max(2, a.env_runners + 1), include_dashboard=False)
    register_env("beltgrasp", make_env)
    config = (
        PPOConfig()
        .environment("beltgrasp", env_config={"config": a.config})
        .env_runners(num_env_runners=a.env_runners, num_envs_per_env_runner=a.envs_per_runner, num_cpus_per_env_runner=1)
        .training(train_batch_size_per_learner=a.batch, minibatch_size=min(256, a.batch), num_epochs=10, lr=3e-4, gamma=0.99, lambda_=0.95)
        .debugging(seed=a.seed)
    )
    algo = config.build_algo()
    t0 = time.perf_counter()
    result = {}
    for _ in range(a.iterations):
        result = algo.train()
    wall = time.perf_counter() - t0
    env_runners = result.get("env_runners", {})
    steps = int(env_runners.get("num_env_steps_sampled_lifetime", 0))
    print(json.dumps({
        "algo": "rllib_ppo", "env_runners": a.env_runners, "envs_per_runner": a.envs_per_runner,
        "env_steps": steps, "wall_s": round(wall, 2), "env_steps_per_s": round(steps / wall, 1) if wall > 0 else None,
        "episode_return_mean": env_runners.get("episode_return_mean"),
        "nodes": len(ray.nodes()),
    }))
    algo.stop()
    ray.shutdown()


if __name__ == "__main__":
    main()
