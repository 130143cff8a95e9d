"""The examples run as tests with small budgets (real runs take --steps)."""
import csv
import json
import pathlib
import subprocess
import sys

import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"


@pytest.mark.parametrize(
    "script, args",
    [
        ("sb3_ppo.py", ["--steps", "2048", "--envs", "4", "--threads", "2"]),
        ("cleanrl_ppo.py", ["--total-timesteps", "2048", "--num-envs", "4", "--num-steps", "64", "--num-minibatches", "4"]),
    ],
)
def test_an_example_trains_and_reports_json(script, args):
    out = subprocess.run([sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["env_steps"] >= 2048 and report["env_steps_per_s"] > 0


def test_rllib_ppo_trains_with_two_env_runners(tmp_path):
    # Two iterations of 128 steps per runner: each runner ends its first 200-step episode.
    curve = tmp_path / "curve.csv"
    args = ["--env-runners", "2", "--envs-per-runner", "1", "--iterations", "2", "--batch", "256", "--curve", str(curve)]
    out = subprocess.run([sys.executable, str(EXAMPLES / "rllib_ppo.py"), *args], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["env_runners"] == 2 and report["env_steps"] >= 512 and report["nodes"] == 1
    rows = list(csv.DictReader(curve.open()))
    assert len(rows) == 2 and not (tmp_path / "curve.csv.tmp").exists()
    ended = rows[-1]
    rates = [float(ended[k]) for k in ("success_rate_last_100", "collision_rate_last_100", "timeout_rate_last_100")]
    assert abs(sum(rates) - 1.0) < 1e-9, ended
    assert 0.0 < float(ended["final_distance_m_last_100"]) < 2.0
    assert report["timeout_rate_last_100"] == rates[2]


def test_rllib_ppo_orthogonal_init_reaches_the_env_runners():
    # The learner's module is initialized in place, then its weights are sent to the env runners:
    # both must hold the orthogonal policy head (gain 0.01: every weight far below torch's
    # default bound of 1/sqrt(64)).
    script = f"""
import sys; sys.path.insert(0, {str(EXAMPLES)!r})
import json, ray
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.tune.registry import register_env
import rllib_ppo
ray.init(address="local", num_cpus=2, include_dashboard=False, runtime_env={{"env_vars": {{"PYTHONPATH": {str(EXAMPLES)!r}}}}})
register_env("beltgrasp", rllib_ppo.make_env)
config = (PPOConfig().environment("beltgrasp", env_config={{"config": None}}).env_runners(num_env_runners=1)
    .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[64, 64], vf_share_layers=False))
    .callbacks(on_algorithm_init=rllib_ppo.orthogonal_init))
algo = config.build_algo()
head = lambda m: m.pi.net.mlp[0].weight.detach().abs().max().item()
runners = algo.env_runner_group.foreach_env_runner(lambda r: head(r.module), local_env_runner=False)
learners = [r.get() for r in algo.learner_group.foreach_learner(lambda l: head(l.module["default_policy"]))]
print(json.dumps({{"runners": runners, "learners": learners}}))
algo.stop(); ray.shutdown()
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert len(report["runners"]) == 1 and report["runners"] == report["learners"]
    assert 0.0 < report["learners"][0] < 0.05
