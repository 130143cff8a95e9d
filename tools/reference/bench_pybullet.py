#!/usr/bin/env python3
"""Time PyBullet's stepSimulation() on the beltgrasp reference scene.

Usage:
    pip install pybullet==3.2.7 numpy
    python3 tools/reference/bench_pybullet.py                       # motors set once before timing
    python3 tools/reference/bench_pybullet.py --control-every-step  # setJointMotorControlArray before every step

Scene (same as tests/golden/panda_track.json): p.connect(p.DIRECT), gravity
(0, 0, -9.81), default 1/240 s step and engine parameters; plane; Panda
(franka_panda/panda.urdf, fixed base, flags=0) at q_ready with fingers 0.04
under POSITION_CONTROL hold (arm forces [87]*4+[12]*3, finger force 20,
positionGains 0.1, velocityGains 1.0); belt box (half [0.2,1,0.05] at
[0.5,0,0.05]); can (cylinder r 0.0225, h 0.107, mass 0.3) standing on the
belt centre. All non-Panda bodies use useMaximalCoordinates=True.

Single thread (DIRECT mode steps in the calling thread).  1000 warm-up steps,
then --runs runs (default 5) of --steps steps (default 5000); prints one JSON
line with the median microseconds per step.
"""

import argparse
import json
import os
import statistics
import time

import pybullet as p
import pybullet_data

Q_READY = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
ARM = list(range(7))
FINGERS = [9, 10]


def control(panda):
    p.setJointMotorControlArray(panda, ARM, p.POSITION_CONTROL, targetPositions=Q_READY,
                                forces=[87.0] * 4 + [12.0] * 3, positionGains=[0.1] * 7,
                                velocityGains=[1.0] * 7)
    p.setJointMotorControlArray(panda, FINGERS, p.POSITION_CONTROL, targetPositions=[0.04, 0.04],
                                forces=[20.0, 20.0], positionGains=[0.1] * 2, velocityGains=[1.0] * 2)


def build():
    p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81)
    p.createMultiBody(0.0, p.createCollisionShape(p.GEOM_PLANE), -1, [0, 0, 0], [0, 0, 0, 1],
                      useMaximalCoordinates=True)
    panda = p.loadURDF(os.path.join(pybullet_data.getDataPath(), "franka_panda/panda.urdf"),
                       [0, 0, 0], [0, 0, 0, 1], useFixedBase=True, flags=0)
    for j, q in zip(ARM, Q_READY):
        p.resetJointState(panda, j, q, 0.0)
    for j in FINGERS:
        p.resetJointState(panda, j, 0.04, 0.0)
    p.createMultiBody(0.0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.2, 1.0, 0.05]), -1,
                      [0.5, 0, 0.05], [0, 0, 0, 1], useMaximalCoordinates=True)
    p.createMultiBody(0.3, p.createCollisionShape(p.GEOM_CYLINDER, radius=0.0225, height=0.107), -1,
                      [0.5, 0, 0.1535], [0, 0, 0, 1], useMaximalCoordinates=True)
    return panda


def main():
    ap = argparse.ArgumentParser(description="PyBullet stepSimulation benchmark (reference scene)")
    ap.add_argument("--control-every-step", action="store_true",
                    help="call setJointMotorControlArray (arm + fingers) before every step, inside the timing")
    ap.add_argument("--warmup", type=int, default=1000)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--steps", type=int, default=5000)
    args = ap.parse_args()

    panda = build()
    control(panda)
    step = p.stepSimulation
    every = args.control_every_step
    for _ in range(args.warmup):
        if every:
            control(panda)
        step()

    runs_us = []
    for _ in range(args.runs):
        t0 = time.perf_counter()
        if every:
            for _ in range(args.steps):
                control(panda)
                step()
        else:
            for _ in range(args.steps):
                step()
        t1 = time.perf_counter()
        runs_us.append((t1 - t0) * 1e6 / args.steps)
    p.disconnect()

    med = statistics.median(runs_us)
    print(json.dumps({
        "bench": "pybullet_physics_control_every_step" if every else "pybullet_physics",
        "control_every_step": every,
        "us_per_step": med,
        "steps_per_s": 1e6 / med,
        "runs_us": runs_us,
        "warmup_steps": args.warmup,
        "steps_per_run": args.steps,
        "pybullet_version": p.getAPIVersion(),
    }, separators=(",", ":")))


if __name__ == "__main__":
    main()
