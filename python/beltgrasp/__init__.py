"""beltgrasp from Python: the conveyor-grasping simulator as a Gymnasium env.

``import beltgrasp`` registers ``beltgrasp/ConveyorGrasp-v0``::

    import gymnasium as gym
    import beltgrasp  # noqa: F401

    env = gym.make("beltgrasp/ConveyorGrasp-v0", config="configs/stage1.toml")
    envs = gym.make_vec("beltgrasp/ConveyorGrasp-v0", num_envs=8,
                        vectorization_mode="vector_entry_point", threads=2)

The id exists once the package is imported. A process that makes the env by
its id without importing beltgrasp (a worker process: RLlib's env runners,
SubprocVecEnv, multiprocessing) gets ``NamespaceNotFound: Namespace beltgrasp
not found``; Gymnasium's ``module:id`` form imports the package first::

    env = gym.make("beltgrasp:beltgrasp/ConveyorGrasp-v0")

``config`` is a TOML file's path or a dict with the fields of configs/*.toml
(for example ``{"scene": {"objects": ["carton"]}}``); a bad field raises
:class:`ConfigError` naming it. The simulator runs in Rust (Bullet, OSMesa)
and loads no libtorch.
"""
import gymnasium

from ._native import ConfigError, EnvError
from .env import ConveyorGraspEnv
from .vector import ConveyorGraspVectorEnv

ENV_ID = "beltgrasp/ConveyorGrasp-v0"

__all__ = ["ConfigError", "ConveyorGraspEnv", "ConveyorGraspVectorEnv", "EnvError", "ENV_ID"]

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="beltgrasp.env:ConveyorGraspEnv",
        vector_entry_point="beltgrasp.vector:ConveyorGraspVectorEnv",
        # The env ends its episodes itself ([env] max_steps), reported as truncated.
        max_episode_steps=None,
        disable_env_checker=False,
    )
