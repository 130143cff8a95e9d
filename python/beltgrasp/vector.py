"""The native vector env: N Rust envs stepped on Rust threads, the GIL released."""
from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ._native import VecEnv
from .env import action_space, observation_space

_MODES = {AutoresetMode.NEXT_STEP: "next_step", AutoresetMode.SAME_STEP: "same_step"}


class ConveyorGraspVectorEnv(VectorEnv):
    """``num_envs`` conveyor-grasping envs as one ``gymnasium.vector.VectorEnv``.

    Episode seeds derive from (seed, env index, episode count), so a seed and
    ``num_envs`` give the same episodes whatever ``threads``. Autoreset is
    Gymnasium's NEXT_STEP by default; SAME_STEP puts the ended episodes' last
    observations and infos in ``info["final_obs"]`` and ``info["final_info"]``.
    Observations come back as new numpy arrays that own the buffers Rust
    wrote (no copy).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 60, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        config: Any = None,
        threads: int = 1,
        seed: int = 0,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
    ):
        mode = AutoresetMode(autoreset_mode)
        if mode not in _MODES:
            raise ValueError(f"autoreset_mode {mode} is not NEXT_STEP or SAME_STEP")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r} is not None or 'rgb_array'")
        self._native = VecEnv(config, num_envs, threads, seed, _MODES[mode], render_mode == "rgb_array")
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "autoreset_mode": mode, "render_fps": round(1.0 / self._native.control_dt_s)}
        self.single_observation_space = observation_space(self._native)
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._mode = mode

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)  # refuses a negative seed
        return self._native.reset_batched(seed)

    def step(self, actions):
        # The infos come batched from Rust (Gymnasium's _add_info layout, with
        # final_obs / final_info under SAME_STEP): no per-key work in Python.
        a = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        return self._native.step_batched(a)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._native.render())
