#!/usr/bin/env python3
"""Stable-Baselines3 PPO on a PyBullet version of beltgrasp's Stage 1 env: the baseline
of `beltgrasp bench ppo` (training env steps per second, updates included); with
`--algo sac|td3|ddpg`, SB3's off-policy learner on it, the baseline of `beltgrasp bench
offpolicy` (one env, one gradient step per env step).

    pip install pybullet==3.2.7     # SB3 and Gymnasium at the versions tools/setup.sh pins
    python3 tools/reference/bench_sb3.py [--envs 16] [--vec dummy|subproc] [--updates 5] [--substeps 4]
    python3 tools/reference/bench_sb3.py --env beltgrasp [--envs 16] [--threads 2] [--config FILE.toml]
    python3 tools/reference/bench_sb3.py --algo sac|td3|ddpg [--steps 2000] [--warmup 1000] [--torch-threads 1]

`--env null` times it on an env that does nothing (SB3's own cost per step, the
ceiling of any env). `--env beltgrasp` times the same SB3 PPO on beltgrasp's native vector env
(python/beltgrasp/sb3.py, Stage 1 from the embedded config, the envs stepped on
`--threads` Rust threads): the comparison of issue 17, SB3 on ours against SB3
on PyBullet, each with the same learner and settings.

Run it interleaved with `beltgrasp bench ppo` on the same machine: this VM's speed drifts by
10-25 % over hours, so only runs taken together compare.

The environment (one PyBullet DIRECT client per env), as close to beltgrasp's as PyBullet
allows:
  - world: 1/240 s steps, gravity -9.81, PyBullet's default engine parameters;
  - table: a static slab 3 x 3 m, top at z = 0; belt: a static box 0.40 x 2 m, top at
    z = 0.10, x in [0.30, 0.70]; five bins (floor + four walls, one compound each) on a
    0.45 m circle, as src/scene/bins.rs;
  - the Panda (franka_panda/panda.urdf from pybullet_data, fixed base, flags 0) at the origin,
    reset to the ready pose each episode;
  - Stage 1's can (cylinder r 0.0225 m, h 0.107 m, 0.30 kg) spawned on the belt, carried at
    0.05 m/s: PyBullet has no kinematic belt, so the can's base velocity is set to the belt's
    before every physics step while it rides (what PyBullet conveyor examples do);
  - action: 7 values in [-1, 1] clipped; joint targets = q + 0.03 rad x action within the
    limits, POSITION_CONTROL with the URDF efforts and PyBullet's gains; fingers held open;
    4 physics steps per action (60 Hz control); 200 actions per episode;
  - observation: beltgrasp's 15 floats (7 joint angles, grasp-target xyz, class id, the can's
    grasp point, its yaw); reward: PAPER.md Eq. 14's distance (+1000 x distance closed),
    success (within 0.03 m: +3000 and +0.5 per step left, terminal) and collision (-100,
    terminal: a contact of the arm with anything, or with the can outside the zone), checked
    after every physics step as beltgrasp does.
PPO: beltgrasp's [ppo] defaults in SB3 terms: MlpPolicy with separate 2 x 64 ReLU pi / vf,
n_steps 2048 / envs, batch 256, 10 epochs, lr 3e-4, gamma 0.99, gae_lambda 0.95, clip 0.2,
ent_coef 0, vf_coef 0.5, max_grad_norm 0.5, VecNormalize (obs and reward, clip 10), CPU,
torch single-threaded unless `--torch-threads` says otherwise (beltgrasp's rollout forward
runs on one thread; its update on two).

Timing: one update of warm-up, then `--updates` updates timed. Prints one JSON line:
{"bench": "sb3_ppo", "env_steps_per_s": ..., ...}.
"""

import argparse
import json
import math
import os
import sys
import time

INSTALL = "pip install stable-baselines3==2.7.0 gymnasium==1.2.3 pybullet==3.2.7"
try:
    import gymnasium as gym
    import numpy as np
    import torch
    from stable_baselines3 import DDPG, PPO, SAC, TD3
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize
except ImportError as e:
    sys.exit(f"bench_sb3: {e}; install with: {INSTALL}")
try:  # only --env pybullet needs it
    import pybullet as p
    import pybullet_data
except ImportError as e:
    p = pybullet_data = None
    PYBULLET_MISSING = e

Q_READY = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
ARM = list(range(7))
FINGERS = [9, 10]
GRASP_LINK = 11  # panda_grasptarget
BELT_TOP_Z = 0.10
CAN_R, CAN_H, CAN_MASS = 0.0225, 0.107, 0.30
SPEED = 0.05
ACTION_SCALE = 0.03
ZONE_M = 0.03
MAX_STEPS = 200
GRASP_BELOW_TOP_M = 0.02
BIN_ANGLES_DEG = [70.0, -70.0, 115.0, -115.0, 160.0]
BIN_INNER, BIN_WALL_H, BIN_T, BIN_RADIUS = 0.16, 0.08, 0.006, 0.45


class NullEnv(gym.Env):
    """No physics: zeros, reward 0, an episode of MAX_STEPS. SB3's own cost per env step
    (rollout loop, policy forward, VecNormalize, buffer, update): the ceiling of any env."""

    def __init__(self):
        super().__init__()
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (15,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (7,), np.float32)
        self.t = 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(15, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.zeros(15, np.float32), 0.0, False, self.t >= MAX_STEPS, {}


class PybulletBeltEnv(gym.Env):
    def __init__(self, substeps=4):
        super().__init__()
        self.substeps = substeps
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (15,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (7,), np.float32)
        self.c = p.connect(p.DIRECT)
        c = self.c
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.createMultiBody(0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[1.5, 1.5, 0.05], physicsClientId=c),
                          -1, [0, 0, -0.05], physicsClientId=c)
        self.belt = p.createMultiBody(0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.2, 1.0, 0.05], physicsClientId=c),
                                      -1, [0.5, 0, BELT_TOP_Z - 0.05], physicsClientId=c)
        p.changeDynamics(self.belt, -1, lateralFriction=0.8, physicsClientId=c)
        half_in, t = BIN_INNER / 2, BIN_T
        off, h = half_in + t / 2, BIN_WALL_H / 2
        shapes = [([half_in + t, half_in + t, t / 2], [0, 0, t / 2]), ([t / 2, half_in + t, h], [off, 0, h]),
                  ([t / 2, half_in + t, h], [-off, 0, h]), ([half_in + t, t / 2, h], [0, off, h]),
                  ([half_in + t, t / 2, h], [0, -off, h])]
        for a in BIN_ANGLES_DEG:
            col = p.createCollisionShapeArray([p.GEOM_BOX] * 5, halfExtents=[s[0] for s in shapes],
                                              collisionFramePositions=[s[1] for s in shapes], physicsClientId=c)
            r = math.radians(a)
            p.createMultiBody(0, col, -1, [BIN_RADIUS * math.cos(r), BIN_RADIUS * math.sin(r), 0], physicsClientId=c)
        self.panda = p.loadURDF(os.path.join(pybullet_data.getDataPath(), "franka_panda/panda.urdf"), [0, 0, 0],
                                useFixedBase=True, flags=0, physicsClientId=c)
        info = [p.getJointInfo(self.panda, j, physicsClientId=c) for j in ARM]
        self.low = np.array([i[8] for i in info])
        self.high = np.array([i[9] for i in info])
        self.effort = [i[10] for i in info]
        self.can_shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=CAN_R, height=CAN_H, physicsClientId=c)
        self.can = None
        self.rng = np.random.default_rng(0)

    def _q(self):
        return np.array([s[0] for s in p.getJointStates(self.panda, ARM, physicsClientId=self.c)])

    def _gripper(self):
        return np.array(p.getLinkState(self.panda, GRASP_LINK, computeForwardKinematics=True, physicsClientId=self.c)[4])

    def _target(self):
        pos, orn = p.getBasePositionAndOrientation(self.can, physicsClientId=self.c)
        yaw = p.getEulerFromQuaternion(orn)[2]
        return np.array([pos[0], pos[1], pos[2] + CAN_H / 2 - GRASP_BELOW_TOP_M]), yaw

    def _obs(self, q):
        g = self._gripper()
        tgt, yaw = self._target()
        return np.concatenate([q, g, [3.0], tgt, [yaw]]).astype(np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        c = self.c
        for j, q in zip(ARM, Q_READY):
            p.resetJointState(self.panda, j, q, 0.0, physicsClientId=c)
        for j in FINGERS:
            p.resetJointState(self.panda, j, 0.04, 0.0, physicsClientId=c)
        if self.can is not None:
            p.removeBody(self.can, physicsClientId=c)
        x = 0.5 + self.rng.uniform(-0.05, 0.05)
        y = self.rng.uniform(-0.35, -0.25)
        self.can = p.createMultiBody(CAN_MASS, self.can_shape, -1, [x, y, BELT_TOP_Z + CAN_H / 2 + 0.0005],
                                     p.getQuaternionFromEuler([0, 0, self.rng.uniform(-math.pi, math.pi)]), physicsClientId=c)
        p.changeDynamics(self.can, -1, lateralFriction=0.5, physicsClientId=c)
        self.steps = 0
        q = self._q()
        self.last_d = float(np.linalg.norm(self._gripper() - self._target()[0]))
        return self._obs(q), {}

    def step(self, action):
        c = self.c
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        q = self._q()
        targets = np.clip(q + ACTION_SCALE * a, self.low, self.high)
        allowed = self.last_d < ZONE_M
        collision = False
        for _ in range(self.substeps):
            p.setJointMotorControlArray(self.panda, ARM, p.POSITION_CONTROL, targetPositions=targets.tolist(),
                                        forces=self.effort, physicsClientId=c)
            p.setJointMotorControlArray(self.panda, FINGERS, p.POSITION_CONTROL, targetPositions=[0.04, 0.04],
                                        forces=[20.0, 20.0], physicsClientId=c)
            pos, _ = p.getBasePositionAndOrientation(self.can, physicsClientId=c)
            if pos[2] > BELT_TOP_Z and 0.3 < pos[0] < 0.7:
                v, w = p.getBaseVelocity(self.can, physicsClientId=c)
                p.resetBaseVelocity(self.can, [v[0], SPEED, v[2]], w, physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
            for cp in p.getContactPoints(bodyA=self.panda, physicsClientId=c):
                if cp[8] <= 0.0 and not (cp[2] == self.can and allowed):
                    collision = True
            if collision:
                break
        self.steps += 1
        q = self._q()
        d = float(np.linalg.norm(self._gripper() - self._target()[0]))
        success = not collision and d < ZONE_M
        reward = 1000.0 * (self.last_d - d)
        if success:
            reward += 3000.0 + 0.5 * (MAX_STEPS - self.steps)
        if collision:
            reward -= 100.0
        self.last_d = d
        terminated = success or collision
        truncated = not terminated and self.steps >= MAX_STEPS
        return self._obs(q), reward, terminated, truncated, {"success": success}


def make(i, substeps):
    def f():
        env = PybulletBeltEnv(substeps)
        env.reset(seed=i)
        return env
    return f


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", choices=["pybullet", "beltgrasp", "null"], default="pybullet",
                    help="null: no physics at all, SB3's own cost (the ceiling of any env)")
    ap.add_argument("--envs", type=int, default=None, help="default 16 for ppo, 1 (the only choice) for sac|td3|ddpg")
    ap.add_argument("--vec", choices=["dummy", "subproc"], default="dummy", help="PyBullet's vector env")
    ap.add_argument("--threads", type=int, default=2, help="beltgrasp's env worker threads")
    ap.add_argument("--updates", type=int, default=5)
    ap.add_argument("--substeps", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--algo", choices=["ppo", "sac", "td3", "ddpg"], default="ppo",
                    help="sac|td3|ddpg: the baseline of `beltgrasp bench offpolicy` (one env, one gradient step per env step)")
    ap.add_argument("--steps", type=int, default=2000, help="sac|td3|ddpg: env steps timed once learning runs")
    ap.add_argument("--warmup", type=int, default=1000, help="sac|td3|ddpg: random env steps before learning starts (untimed)")
    ap.add_argument("--config", default=None, help="beltgrasp's env only: a TOML config (e.g. [physics] profile = \"fast\")")
    ap.add_argument("--torch-threads", type=int, default=1, help="torch's intra-op threads (SB3's rollout forward and update)")
    args = ap.parse_args()
    if args.envs is None:
        args.envs = 16 if args.algo == "ppo" else 1
    if args.algo != "ppo" and args.envs != 1:
        sys.exit("bench_sb3: sac|td3|ddpg run one env, as `beltgrasp bench offpolicy` by default")
    if args.steps < 1 or args.warmup < 1:
        sys.exit("bench_sb3: --steps and --warmup must be positive")
    if args.envs < 1 or args.updates < 1 or args.substeps < 1 or args.torch_threads < 1 or 2048 % args.envs:
        sys.exit("bench_sb3: --envs must divide 2048; --updates, --substeps and --torch-threads must be positive")
    if args.config is not None and args.env != "beltgrasp":
        sys.exit("bench_sb3: --config is beltgrasp's env's; PyBullet's and the null env have theirs built in")
    torch.set_num_threads(args.torch_threads)
    if args.env == "pybullet" and p is None:
        sys.exit(f"bench_sb3: {PYBULLET_MISSING}; install with: {INSTALL}")
    if args.env == "beltgrasp":
        try:
            from beltgrasp.sb3 import BeltgraspVecEnv
        except ImportError as e:
            sys.exit(f"bench_sb3: {e}; bash tools/setup.sh installs the beltgrasp package")
        if args.substeps != 4:
            sys.exit("bench_sb3: --substeps is PyBullet's; beltgrasp's env takes its control rate from its config")
        venv = BeltgraspVecEnv(num_envs=args.envs, config=args.config, threads=args.threads, seed=args.seed)
    elif args.env == "null":
        venv = DummyVecEnv([NullEnv for _ in range(args.envs)])
    else:
        fns = [make(args.seed + i, args.substeps) for i in range(args.envs)]
        venv = SubprocVecEnv(fns) if args.vec == "subproc" else DummyVecEnv(fns)
    if args.algo != "ppo":
        return bench_offpolicy(args, venv)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0, clip_reward=10.0, gamma=0.99)
    n_steps = 2048 // args.envs
    model = PPO("MlpPolicy", venv, learning_rate=3e-4, n_steps=n_steps, batch_size=256, n_epochs=10, gamma=0.99,
                gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5,
                policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.ReLU),
                device="cpu", seed=args.seed, verbose=0)
    wall = timed_learn(model, untimed=2048, timed=args.updates * 2048)  # warm-up: one rollout and one update
    steps = args.updates * 2048
    venv.close()
    print(json.dumps({
        "bench": "sb3_ppo", "env": args.env, "env_steps_per_s": steps / wall, "env_steps_timed": steps,
        "updates_timed": args.updates, "wall_s": wall, "envs": args.envs,
        **env_fields(args),
    }, separators=(",", ":")))


def timed_learn(model, untimed: int, timed: int) -> float:
    """Trains `untimed` env steps, then `timed` more; returns the seconds of the second stretch."""
    model.learn(total_timesteps=untimed)
    t0 = time.perf_counter()
    model.learn(total_timesteps=timed, reset_num_timesteps=False)
    return time.perf_counter() - t0


def env_fields(args):
    return {
        "vec": "beltgrasp native" if args.env == "beltgrasp" else args.vec,
        "env_threads": args.threads if args.env == "beltgrasp" else 1, "config": args.config, "substeps": args.substeps,
        "control_hz": 240.0 / args.substeps, "torch_threads": torch.get_num_threads(),
        "versions": {"stable_baselines3": __import__("stable_baselines3").__version__,
                     "pybullet": p.getAPIVersion() if p else None, "torch": torch.__version__},
    }


def bench_offpolicy(args, venv):
    """SB3's SAC, TD3 or DDPG with beltgrasp's [offpolicy] settings (configs/default.toml):
    buffer 1e6, batch 256, lr 3e-4, gamma 0.99, tau 0.005, 2 x 256 ReLU networks, one
    gradient step per env step (train_freq 1, gradient_steps 1), observations normalized
    (VecNormalize, rewards not: beltgrasp scales them, which costs nothing); SAC's temperature
    tuned towards -7; TD3's exploration noise 0.1, policy delay 2, target noise 0.2 clipped at
    0.5; DDPG is SB3's (TD3 with one critic, no delay, no target noise) with the same
    exploration noise. `--warmup` random steps, a first stretch of learning untimed (as
    `bench offpolicy` leaves its first metrics row out), then `--steps` timed."""
    venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=10.0, gamma=0.99)
    common = dict(learning_rate=3e-4, buffer_size=1_000_000, learning_starts=args.warmup, batch_size=256, tau=0.005,
                  gamma=0.99, train_freq=1, gradient_steps=1, policy_kwargs=dict(net_arch=[256, 256]), device="cpu",
                  seed=args.seed, verbose=0)
    noise = NormalActionNoise(np.zeros(7), 0.1 * np.ones(7))
    if args.algo == "sac":
        model = SAC("MlpPolicy", venv, ent_coef="auto", target_entropy=-7.0, **common)
    elif args.algo == "td3":
        model = TD3("MlpPolicy", venv, action_noise=noise, policy_delay=2, target_policy_noise=0.2,
                    target_noise_clip=0.5, **common)
    else:
        model = DDPG("MlpPolicy", venv, action_noise=noise, **common)
    untimed = args.warmup + max(args.steps // 10, 1)  # `bench offpolicy`: warm-up plus one metrics row
    wall = timed_learn(model, untimed, args.steps)
    venv.close()
    print(json.dumps({
        "bench": "sb3_offpolicy", "algo": args.algo, "env": args.env, "env_steps_per_s": args.steps / wall,
        "ms_per_gradient_step_and_env_step": wall * 1e3 / args.steps, "env_steps_timed": args.steps,
        "warmup": args.warmup, "wall_s": wall, "envs": 1, "replay_ratio": 1.0, "batch_size": 256, "hidden": 256,
        **env_fields(args),
    }, separators=(",", ":")))


if __name__ == "__main__":
    main()
