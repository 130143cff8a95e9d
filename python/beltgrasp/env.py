"""The single Gymnasium env over the Rust ``GraspEnv``."""
from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from ._native import Env


def plain_info(info: dict) -> dict:
    """The Rust info with its vectors as float64 arrays and its episode seed
    as a uint64, which Gymnasium's vector envs batch. No value is a dict: a
    tagged value (``collision``, ``blowup``) is its kind, None when absent,
    with its fields beside it (``collision_link``)."""
    out = {}
    for k, v in info.items():
        if isinstance(v, (tuple, list)):
            v = np.asarray(v, dtype=np.float64)
        elif k == "seed":
            v = np.uint64(v)
        out[k] = v
    return out


def action_space() -> spaces.Box:
    """Seven joint-angle increments in [-1, 1] (scaled by ``[env] action_scale_rad``)."""
    return spaces.Box(-1.0, 1.0, shape=(7,), dtype=np.float32)


def observation_space(native: Any) -> spaces.Box:
    low, high = native.observation_bounds()
    return spaces.Box(low, high, dtype=np.float32)


class ConveyorGraspEnv(gymnasium.Env):
    """A Franka Panda reaching for an object on a moving conveyor.

    Observation: PAPER.md's 15 float32 (7 joint angles, gripper xyz, class
    id, object xyz, object yaw), 16 with ``[env] observation = "speed"``.
    Action: 7 float32 in [-1, 1]. An episode ends at the pre-grasp zone
    (terminated, success), at a collision (terminated) or at the time limit
    (truncated). ``info`` holds the Rust ``StepInfo`` as plain values.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(self, config: Any = None, render_mode: str | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r} is not None or 'rgb_array'")
        self.render_mode = render_mode
        self._native = Env(config, render=render_mode == "rgb_array")
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self._native.control_dt_s)}
        self.observation_space = observation_space(self._native)
        self.action_space = action_space()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)  # refuses a negative seed
        obs, info = self._native.reset(seed)
        return obs, plain_info(info)

    def step(self, action):
        a = np.ascontiguousarray(action, dtype=np.float32).reshape(-1)
        obs, reward, terminated, truncated, info = self._native.step(a)
        return obs, reward, terminated, truncated, plain_info(info)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self._native.render()
