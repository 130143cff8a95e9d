"""The native vector env: Gymnasium's vector API, autoreset modes,
determinism, and SB3's VecEnv conventions."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import beltgrasp

SHORT = {"env": {"max_steps": 6}}


def make(n=3, threads=2, **kw):
    return gym.make_vec(beltgrasp.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", config=SHORT, threads=threads, **kw)


def run(envs, steps=20, seed=5):
    rng = np.random.default_rng(1)
    obs, _ = envs.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, rewards, terminated, truncated, _ = envs.step(rng.uniform(-1, 1, (envs.num_envs, 7)).astype(np.float32))
        out += [obs, rewards[:, None], terminated[:, None], truncated[:, None]]
    return np.concatenate(out, axis=1)


def test_make_vec_gives_the_native_vector_env_with_its_metadata():
    envs = make()
    assert isinstance(envs.unwrapped, beltgrasp.ConveyorGraspVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.observation_space.shape == (3, 15) and envs.action_space.shape == (3, 7)
    assert envs.single_observation_space.dtype == np.float32
    obs, info = envs.reset(seed=0)
    assert obs.shape == (3, 15) and obs.dtype == np.float32
    assert obs.base is not None, "a view of the buffer Rust wrote, not a copy"
    assert list(info["object"]) == ["can"] * 3 and info["_object"].all()


def test_the_same_seed_and_n_give_the_same_episodes_whatever_the_threads():
    a, b = run(make(threads=1)), run(make(threads=2))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, run(make(threads=2), seed=6))


def test_next_step_resets_at_the_step_after_the_end_with_reward_zero():
    envs = make()
    envs.reset(seed=1)
    zeros = np.zeros((3, 7), np.float32)
    for _ in range(6):
        obs, rewards, terminated, truncated, info = envs.step(zeros)
    assert truncated.all() and not terminated.any(), "max_steps 6 truncates every env"
    last = obs.copy()
    obs, rewards, terminated, truncated, info = envs.step(np.ones((3, 7), np.float32))
    assert (rewards == 0).all() and not terminated.any() and not truncated.any()
    assert "seed" in info and info["_seed"].all(), "the reset step reports the reset infos"
    assert not np.array_equal(obs, last)


def test_same_step_puts_the_end_in_final_obs_and_final_info():
    envs = make(autoreset_mode=AutoresetMode.SAME_STEP)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    envs.reset(seed=1)
    zeros = np.zeros((3, 7), np.float32)
    for k in range(6):
        obs, rewards, terminated, truncated, info = envs.step(zeros)
        if k < 5:
            assert "final_obs" not in info
    assert truncated.all() and info["_final_obs"].all()
    final = np.stack(info["final_obs"])
    assert final.shape == (3, 15) and not np.array_equal(final, obs), "obs is the new episode's first"
    assert (info["final_info"]["steps"] == 6).all() and info["final_info"]["offset_m"].shape == (3, 3)


def test_bad_vector_arguments_raise():
    with pytest.raises(ValueError, match="autoreset_mode"):
        make(autoreset_mode=AutoresetMode.DISABLED)
    with pytest.raises(ValueError, match="at least 1"):
        make(threads=0)
    envs = make()
    envs.reset(seed=0)
    with pytest.raises(ValueError):
        envs.step(np.zeros((2, 7), np.float32))
    with pytest.raises(beltgrasp.ConfigError, match="max_steps"):
        gym.make_vec(beltgrasp.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", config={"env": {"max_steps": -3}})


def test_the_vector_renders_each_envs_frame():
    envs = gym.make_vec(
        beltgrasp.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
        config={"render": {"width_px": 160, "height_px": 120}}, render_mode="rgb_array",
    )
    envs.reset(seed=0)
    frames = envs.render()
    assert len(frames) == 2 and frames[0].shape == (120, 160, 3)


def test_sb3_vecenv_follows_sb3_conventions_and_trains():
    from stable_baselines3 import PPO
    from beltgrasp.sb3 import BeltgraspVecEnv

    venv = BeltgraspVecEnv(num_envs=2, config=SHORT, threads=2, seed=3)
    obs = venv.reset()
    assert obs.shape == (2, 15) and len(venv.reset_infos) == 2
    zeros = np.zeros((2, 7), np.float32)
    for _ in range(6):
        obs, rewards, dones, infos = venv.step(zeros)
    assert dones.all() and rewards.dtype == np.float32
    assert all(i["TimeLimit.truncated"] for i in infos)
    assert all(i["terminal_observation"].shape == (15,) for i in infos)
    assert not np.array_equal(infos[0]["terminal_observation"], obs[0]), "the env has already reset"
    venv.seed(9)
    a = venv.reset()
    venv.seed(9)
    assert np.array_equal(a, venv.reset())
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    assert model.num_timesteps >= 64
