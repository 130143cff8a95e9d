"""Stable-Baselines3 on the native vector env, without SubprocVecEnv.

    from stable_baselines3 import PPO
    from beltgrasp.sb3 import BeltgraspVecEnv

    venv = BeltgraspVecEnv(num_envs=8, config="configs/stage1.toml", threads=2, seed=0)
    PPO("MlpPolicy", venv).learn(100_000)

SB3's conventions: ``reset()`` returns the observations only (reset infos in
``reset_infos``); at an episode's end the env has already reset, and
``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]``
carry the end.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv as Sb3VecEnv

from ._native import VecEnv
from .env import action_space, observation_space, plain_info


class BeltgraspVecEnv(Sb3VecEnv):
    """``num_envs`` beltgrasp envs stepped on ``threads`` Rust threads, as an SB3 ``VecEnv``."""

    def __init__(self, num_envs: int = 1, config: Any = None, threads: int = 1, seed: int = 0):
        self._native = VecEnv(config, num_envs, threads, seed, "same_step", False)
        self._seed = seed
        self.render_mode = None
        self._actions: np.ndarray | None = None
        super().__init__(num_envs, observation_space(self._native), action_space())

    def reset(self):
        seed = self._seeds[0]
        if seed is not None:
            self._seed = seed
        obs, infos = self._native.reset(seed)
        self.reset_infos = [plain_info(i) for i in infos]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        obs, rewards, terminated, truncated, infos, reset_infos, final_obs = self._native.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        out = []
        for i, info in enumerate(infos):
            info = plain_info(info)
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            if dones[i]:
                info["terminal_observation"] = final_obs[i]
                self.reset_infos[i] = plain_info(reset_infos[i])
            out.append(info)
        return obs, rewards.astype(np.float32), dones, out

    def seed(self, seed: int | None = None):
        """One seed for the vector (episode seeds derive from it per env): used at the next reset."""
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._seeds = [seed] + [None] * (self.num_envs - 1)
        return [seed] * self.num_envs

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        if attr_name == "render_mode":
            return [self.render_mode] * len(self._indices(indices))
        raise AttributeError(f"BeltgraspVecEnv has no per-env attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"BeltgraspVecEnv cannot set per-env attribute {attr_name!r}")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise AttributeError(f"BeltgraspVecEnv has no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)
