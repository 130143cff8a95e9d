#!/usr/bin/env python3
"""Record golden trajectories from PyBullet itself into tests/golden/*.json.

Usage:
    pip install pybullet==3.2.7 numpy   # the pybullet 3.2.7 wheel needs numpy to import
    python3 tools/reference/record_golden.py [--out tests/golden]

Never edit the goldens by hand: rerun this script.

Conventions common to every scene
---------------------------------
* Each scene runs in its own fresh ``p.connect(p.DIRECT)`` world.
* ``p.setGravity(0, 0, -9.81)``; default time step 1/240 s; every other engine
  parameter is PyBullet's default (50 solver iterations, no sub-steps, ...).
  ``p.getPhysicsEngineParameters()`` is stored in each file as
  "engine_parameters".
* Every free object, the plane, the belt and the pedestal are created with
  ``p.createCollisionShape`` + ``p.createMultiBody(..., useMaximalCoordinates=True)``
  (so they are btRigidBody objects, not btMultiBody), no visual shape, base
  inertial frame at identity (the defaults).
* Plane: ``GEOM_PLANE`` (normal +z), mass 0, at the origin.
* Belt: ``GEOM_BOX`` halfExtents [0.2, 1.0, 0.05], mass 0, base position
  [0.5, 0, 0.05] (near edge x = 0.30, top surface z = 0.10, long along y).
* Can: ``GEOM_CYLINDER`` radius 0.0225, height 0.107 (axis along z), mass 0.3.
* Panda: ``p.loadURDF(pybullet_data/franka_panda/panda.urdf, [0,0,0], [0,0,0,1],
  useFixedBase=True)`` with flags=0.  Joint indices: 0..6 panda_joint1..7
  (revolute), 7 panda_joint8 (fixed), 8 panda_hand_joint (fixed), 9 and 10 the
  finger prismatic joints, 11 panda_grasptarget_hand (fixed).  Verified at run
  time with getJointInfo (the script aborts if the layout differs).
* Ready pose q_ready = [0, -0.785, 0, -2.356, 0, 1.571, 0.785], fingers 0.04
  each, set with resetJointState (zero velocity).
* Control, called before *every* ``p.stepSimulation()``:
    setJointMotorControlArray(panda, [0..6], POSITION_CONTROL, targetPositions=q,
        forces=[87,87,87,87,12,12,12], positionGains=[0.1]*7, velocityGains=[1.0]*7)
    setJointMotorControlArray(panda, [9,10], POSITION_CONTROL, targetPositions=[f,f],
        forces=[20,20], positionGains=[0.1]*2, velocityGains=[1.0]*2)
* Per-step arrays have length num_steps + 1: index k is the state after k calls
  to stepSimulation (k = 0 is the initial state, before any step).
  "arm_targets"/"finger_targets" have length num_steps: entry i is what was
  commanded right before the i-th (0-based) stepSimulation call, i.e. the
  command that produced state i + 1.
* Floats are written with Python's repr (full double precision), nothing rounded.
"""

import argparse
import importlib.metadata
import json
import math
import os
import sys

import pybullet as p
import pybullet_data

DT = 1.0 / 240.0
GRAVITY = [0.0, 0.0, -9.81]

Q_READY = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
FINGER_OPEN = 0.04
ARM_JOINTS = list(range(7))
FINGER_JOINTS = [9, 10]
ARM_FORCES = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
ARM_KP = [0.1] * 7
ARM_KD = [1.0] * 7
FINGER_FORCE = 20.0
FINGER_KP = [0.1] * 2
FINGER_KD = [1.0] * 2
HAND_LINK = 8
GRASP_LINK = 11
FINGER_CLOSE_CAN_DROP = 0.02  # finger_close: can centre this far below the grasp target

PLANE = {"shape": "GEOM_PLANE", "normal": [0.0, 0.0, 1.0], "mass": 0.0, "position": [0.0, 0.0, 0.0]}
BELT_HALF = [0.2, 1.0, 0.05]
BELT_POS = [0.5, 0.0, 0.05]
BELT = {"shape": "GEOM_BOX", "halfExtents": BELT_HALF, "mass": 0.0, "position": BELT_POS}
CAN_RADIUS = 0.0225
CAN_HEIGHT = 0.107
CAN_MASS = 0.3

EXPECTED_JOINTS = [
    (0, "panda_joint1", p.JOINT_REVOLUTE),
    (1, "panda_joint2", p.JOINT_REVOLUTE),
    (2, "panda_joint3", p.JOINT_REVOLUTE),
    (3, "panda_joint4", p.JOINT_REVOLUTE),
    (4, "panda_joint5", p.JOINT_REVOLUTE),
    (5, "panda_joint6", p.JOINT_REVOLUTE),
    (6, "panda_joint7", p.JOINT_REVOLUTE),
    (7, "panda_joint8", p.JOINT_FIXED),
    (8, "panda_hand_joint", p.JOINT_FIXED),
    (9, "panda_finger_joint1", p.JOINT_PRISMATIC),
    (10, "panda_finger_joint2", p.JOINT_PRISMATIC),
    (11, "panda_grasptarget_hand", p.JOINT_FIXED),
]
JOINT_TYPE_NAMES = {
    p.JOINT_REVOLUTE: "revolute",
    p.JOINT_PRISMATIC: "prismatic",
    p.JOINT_SPHERICAL: "spherical",
    p.JOINT_PLANAR: "planar",
    p.JOINT_FIXED: "fixed",
}


# --------------------------------------------------------------------------- helpers

def fl(v):
    """Convert a (nested) pybullet tuple to plain Python floats/lists."""
    if isinstance(v, (list, tuple)):
        return [fl(x) for x in v]
    return float(v)


def new_world():
    cid = p.connect(p.DIRECT)
    p.setGravity(*GRAVITY)
    return cid


def make_plane():
    col = p.createCollisionShape(p.GEOM_PLANE)
    return p.createMultiBody(0.0, col, -1, [0, 0, 0], [0, 0, 0, 1], useMaximalCoordinates=True)


def make_box(half, mass, pos):
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half)
    return p.createMultiBody(mass, col, -1, pos, [0, 0, 0, 1], useMaximalCoordinates=True)


def make_belt():
    return make_box(BELT_HALF, 0.0, BELT_POS)


def make_can(pos):
    col = p.createCollisionShape(p.GEOM_CYLINDER, radius=CAN_RADIUS, height=CAN_HEIGHT)
    return p.createMultiBody(CAN_MASS, col, -1, pos, [0, 0, 0, 1], useMaximalCoordinates=True)


def can_desc(pos):
    return {"shape": "GEOM_CYLINDER", "radius": CAN_RADIUS, "height": CAN_HEIGHT, "mass": CAN_MASS,
            "position": fl(pos), "orientation": [0.0, 0.0, 0.0, 1.0]}


def load_panda():
    path = os.path.join(pybullet_data.getDataPath(), "franka_panda/panda.urdf")
    panda = p.loadURDF(path, [0, 0, 0], [0, 0, 0, 1], useFixedBase=True, flags=0)
    check_joints(panda)
    for j, q in zip(ARM_JOINTS, Q_READY):
        p.resetJointState(panda, j, q, 0.0)
    for j in FINGER_JOINTS:
        p.resetJointState(panda, j, FINGER_OPEN, 0.0)
    return panda


def check_joints(panda):
    n = p.getNumJoints(panda)
    if n != len(EXPECTED_JOINTS):
        sys.exit(f"unexpected Panda joint count {n}")
    for idx, name, jtype in EXPECTED_JOINTS:
        info = p.getJointInfo(panda, idx)
        if info[1].decode() != name or info[2] != jtype:
            sys.exit(f"Panda joint {idx}: got {info[1]!r} type {info[2]}, expected {name} type {jtype}")


def panda_desc():
    return {"urdf": "franka_panda/panda.urdf (pybullet_data)", "basePosition": [0.0, 0.0, 0.0],
            "baseOrientation": [0.0, 0.0, 0.0, 1.0], "useFixedBase": True, "flags": 0,
            "q_ready": Q_READY, "finger_init": FINGER_OPEN}


def control(panda, q_target, f_target):
    p.setJointMotorControlArray(panda, ARM_JOINTS, p.POSITION_CONTROL, targetPositions=q_target,
                                forces=ARM_FORCES, positionGains=ARM_KP, velocityGains=ARM_KD)
    p.setJointMotorControlArray(panda, FINGER_JOINTS, p.POSITION_CONTROL,
                                targetPositions=[f_target, f_target], forces=[FINGER_FORCE] * 2,
                                positionGains=FINGER_KP, velocityGains=FINGER_KD)


def control_desc():
    return {"mode": "POSITION_CONTROL", "arm_joints": ARM_JOINTS, "arm_forces": ARM_FORCES,
            "arm_positionGains": ARM_KP, "arm_velocityGains": ARM_KD,
            "finger_joints": FINGER_JOINTS, "finger_forces": [FINGER_FORCE] * 2,
            "finger_positionGains": FINGER_KP, "finger_velocityGains": FINGER_KD,
            "when": "both setJointMotorControlArray calls before every stepSimulation"}


def dynamics_info(body, link=-1, rigid=False):
    d = p.getDynamicsInfo(body, link)
    out = {
        "mass": float(d[0]),
        "lateralFriction": float(d[1]),
        "localInertiaDiagonal": fl(d[2]),
        "localInertialPos": fl(d[3]),
        "localInertialOrn": fl(d[4]),
        "restitution": float(d[5]),
        "rollingFriction": float(d[6]),
        "spinningFriction": float(d[7]),
        "contactDamping": float(d[8]),
        "contactStiffness": float(d[9]),
        "bodyType": int(d[10]),
        "collisionMargin": float(d[11]),
    }
    if rigid:
        # PyBullet 3.2.7 returns uninitialised memory here for maximal-coordinate
        # (btRigidBody) objects (seen: [0,0,0,0] and [0,1,6.9e-310,0]); the real
        # inertial frame is the createMultiBody default, identity.
        out["localInertialOrn"] = None
        out["localInertialOrn_note"] = ("getDynamicsInfo returns uninitialised memory for rigid bodies in "
                                        "PyBullet 3.2.7; actual inertial frame orientation is identity")
    return out


def joint_info(panda, j):
    i = p.getJointInfo(panda, j)
    return {
        "index": int(i[0]), "name": i[1].decode(), "type": int(i[2]), "typeName": JOINT_TYPE_NAMES[i[2]],
        "qIndex": int(i[3]), "uIndex": int(i[4]),
        "damping": float(i[6]), "friction": float(i[7]), "lower": float(i[8]), "upper": float(i[9]),
        "maxForce": float(i[10]), "maxVelocity": float(i[11]), "linkName": i[12].decode(),
        "axis": fl(i[13]), "parentFramePos": fl(i[14]), "parentFrameOrn": fl(i[15]),
        "parentIndex": int(i[16]),
    }


def link_frame(panda, link):
    s = p.getLinkState(panda, link, computeForwardKinematics=True)
    return fl(s[4]), fl(s[5])


def header(scene, description, bodies):
    return {
        "scene": scene,
        "description": description,
        "dt": DT,
        "gravity": GRAVITY,
        "pybullet_version": p.getAPIVersion(),
        "pybullet": importlib.metadata.version("pybullet"),
        "engine_parameters": {k: (float(v) if isinstance(v, float) else v)
                              for k, v in p.getPhysicsEngineParameters().items()},
        "bodies": bodies,
        "conventions": ("per-step arrays have num_steps+1 entries, index k = state after k stepSimulation "
                        "calls (k=0 initial); target arrays have num_steps entries, entry i commanded "
                        "before the i-th (0-based) stepSimulation call"),
    }


def write(out_dir, name, data):
    path = os.path.join(out_dir, name)
    with open(path, "w") as f:
        json.dump(data, f, indent=None, allow_nan=False)
        f.write("\n")
    size = os.path.getsize(path)
    print(f"wrote {path} ({size / 1024:.1f} KiB)")
    if size > 2 * 1024 * 1024:
        sys.exit(f"{path} is larger than 2 MB")
    return path


def settle_index(values, rest, tol):
    """Smallest k such that |values[j] - rest| < tol for every j >= k."""
    k = len(values)
    for j in range(len(values) - 1, -1, -1):
        if abs(values[j] - rest) < tol:
            k = j
        else:
            break
    return k


# --------------------------------------------------------------------------- scenes

def scene_box_drop(out_dir):
    N = 480
    new_world()
    plane = make_plane()
    box = make_box([0.05, 0.05, 0.05], 1.0, [0, 0, 0.5])
    z, vz = [], []

    def rec():
        pos, _ = p.getBasePositionAndOrientation(box)
        v, _ = p.getBaseVelocity(box)
        z.append(float(pos[2]))
        vz.append(float(v[2]))

    rec()
    for _ in range(N):
        p.stepSimulation()
        rec()
    rest = z[-1]
    settle = settle_index(z, rest, 1e-4)
    data = header("box_drop",
                  "Box (half 0.05, mass 1) dropped from z=0.5 (identity orientation, at rest) onto the plane. "
                  "settle_step = smallest k with |z[j]-rest_height| < 1e-4 for all j >= k.",
                  {"plane": PLANE, "box": {"shape": "GEOM_BOX", "halfExtents": [0.05, 0.05, 0.05],
                                           "mass": 1.0, "position": [0.0, 0.0, 0.5],
                                           "orientation": [0.0, 0.0, 0.0, 1.0]}})
    data.update({
        "num_steps": N,
        "z": z,
        "vz": vz,
        "rest_height": rest,
        "settle_step": settle,
        "settle_tolerance": 1e-4,
        "dynamics_box": dynamics_info(box, -1, rigid=True),
        "dynamics_plane": dynamics_info(plane, -1, rigid=True),
    })
    p.disconnect()
    write(out_dir, "box_drop.json", data)
    return {"rest_height": rest, "settle_step": settle, "min_z": min(z)}


def scene_can_slide(out_dir):
    N = 360
    new_world()
    plane = make_plane()
    can = make_can([0, 0, CAN_HEIGHT / 2])
    p.resetBaseVelocity(can, [1.0, 0, 0], [0, 0, 0])
    pos_l, orn_l, vel_l, ang_l = [], [], [], []

    def rec():
        pos, orn = p.getBasePositionAndOrientation(can)
        v, w = p.getBaseVelocity(can)
        pos_l.append(fl(pos))
        orn_l.append(fl(orn))
        vel_l.append(fl(v))
        ang_l.append(fl(w))

    rec()
    for _ in range(N):
        p.stepSimulation()
        rec()
    speeds = [math.sqrt(sum(c * c for c in v)) for v in vel_l]
    stop = next((k for k, s in enumerate(speeds) if s < 1e-3), None)
    # tilt of the can axis from vertical, for the summary
    x, y, zq, w = orn_l[-1]
    axis_z = 1.0 - 2.0 * (x * x + y * y)
    data = header("can_slide",
                  "Can (cylinder r 0.0225, h 0.107, mass 0.3) standing upright on the plane at z=0.0535, "
                  "given p.resetBaseVelocity(can, [1,0,0], [0,0,0]) before the first step; slides in +x under "
                  "friction. stop_step = first k with |linear velocity| < 1e-3 (null if never).",
                  {"plane": PLANE, "can": can_desc([0, 0, CAN_HEIGHT / 2]),
                   "initial_linear_velocity": [1.0, 0.0, 0.0], "initial_angular_velocity": [0.0, 0.0, 0.0]})
    data.update({
        "num_steps": N,
        "position": pos_l,
        "orientation": orn_l,
        "linear_velocity": vel_l,
        "angular_velocity": ang_l,
        "rest_x": pos_l[-1][0],
        "stop_step": stop,
        "stop_speed_threshold": 1e-3,
        "dynamics_can": dynamics_info(can, -1, rigid=True),
        "dynamics_plane": dynamics_info(plane, -1, rigid=True),
    })
    p.disconnect()
    write(out_dir, "can_slide.json", data)
    return {"rest_x": pos_l[-1][0], "stop_step": stop, "final_axis_z": axis_z}


def panda_static_info(panda):
    return {
        "dynamics_links": {str(l): dynamics_info(panda, l) for l in range(-1, p.getNumJoints(panda))},
        "joints": [joint_info(panda, j) for j in range(p.getNumJoints(panda))],
    }


def scene_panda_track(out_dir):
    N = 480
    new_world()
    plane = make_plane()
    panda = load_panda()
    belt = make_belt()
    can_pos = [0.5, 0.0, 0.10 + CAN_HEIGHT / 2]
    can = make_can(can_pos)

    d1 = [0.3, 0.2, -0.2, 0.3, 0.4, -0.3, 0.5]
    d2 = [-0.4, 0.35, 0.3, -0.25, -0.5, 0.4, -0.6]
    targets = []
    for i in range(N):
        if 60 <= i < 180:
            targets.append([q + d for q, d in zip(Q_READY, d1)])
        elif 180 <= i < 300:
            targets.append([q + d for q, d in zip(Q_READY, d2)])
        else:
            targets.append(list(Q_READY))

    rec = {"q": [], "qd": [], "fingers": [], "finger_velocities": [], "grasp_pos": [], "grasp_orn": [],
           "hand_pos": [], "hand_orn": [], "can_pos": [], "can_orn": []}
    n_contacts_other = []  # contact points of the Panda with anything (belt/can/plane), for sanity

    def record():
        js = p.getJointStates(panda, ARM_JOINTS)
        rec["q"].append([float(s[0]) for s in js])
        rec["qd"].append([float(s[1]) for s in js])
        fs = p.getJointStates(panda, FINGER_JOINTS)
        rec["fingers"].append([float(s[0]) for s in fs])
        rec["finger_velocities"].append([float(s[1]) for s in fs])
        gp, go = link_frame(panda, GRASP_LINK)
        hp, ho = link_frame(panda, HAND_LINK)
        rec["grasp_pos"].append(gp)
        rec["grasp_orn"].append(go)
        rec["hand_pos"].append(hp)
        rec["hand_orn"].append(ho)
        cp, co = p.getBasePositionAndOrientation(can)
        rec["can_pos"].append(fl(cp))
        rec["can_orn"].append(fl(co))
        n_contacts_other.append(len(p.getContactPoints(bodyA=panda)))

    record()
    for i in range(N):
        control(panda, targets[i], FINGER_OPEN)
        p.stepSimulation()
        record()

    final_err = [rec["q"][-1][j] - Q_READY[j] for j in range(7)]
    err_179 = [rec["q"][180][j] - targets[179][j] for j in range(7)]
    err_299 = [rec["q"][300][j] - targets[299][j] for j in range(7)]
    data = header("panda_track",
                  "Reference scene: plane, Panda (fixed base) at q_ready with fingers 0.04, belt, can standing on "
                  "the belt centre at [0.5,0,0.1535]. Arm position-control targets: steps 0-59 q_ready, 60-179 "
                  "q_ready+[0.3,0.2,-0.2,0.3,0.4,-0.3,0.5], 180-299 q_ready+[-0.4,0.35,0.3,-0.25,-0.5,0.4,-0.6], "
                  "300-479 q_ready; fingers target 0.04 throughout. grasp_* = link 11 (panda_grasptarget), "
                  "hand_* = link 8 (panda_hand), worldLinkFramePosition/Orientation from "
                  "getLinkState(computeForwardKinematics=True). panda_contact_points = number of contact points "
                  "with the Panda as body A (any other body).",
                  {"plane": PLANE, "panda": panda_desc(), "belt": BELT, "can": can_desc(can_pos),
                   "control": control_desc()})
    data.update({
        "num_steps": N,
        "arm_targets": targets,
        "finger_targets": [FINGER_OPEN] * N,
        "arm_q": rec["q"],
        "arm_qd": rec["qd"],
        "finger_q": rec["fingers"],
        "finger_qd": rec["finger_velocities"],
        "grasptarget_pos": rec["grasp_pos"],
        "grasptarget_orn": rec["grasp_orn"],
        "hand_pos": rec["hand_pos"],
        "hand_orn": rec["hand_orn"],
        "can_pos": rec["can_pos"],
        "can_orn": rec["can_orn"],
        "panda_contact_points": n_contacts_other,
    })
    data.update(panda_static_info(panda))
    data["dynamics_can"] = dynamics_info(can, -1, rigid=True)
    data["dynamics_belt"] = dynamics_info(belt, -1, rigid=True)
    data["dynamics_plane"] = dynamics_info(plane, -1, rigid=True)
    joints_list = [(j["index"], j["name"], j["typeName"], j["linkName"]) for j in data["joints"]]
    p.disconnect()
    write(out_dir, "panda_track.json", data)
    can_moved = max(math.dist(c, can_pos) for c in rec["can_pos"])
    return {"final_err_max_abs": max(abs(e) for e in final_err), "final_err": final_err,
            "err_at_180_vs_target": err_179, "err_at_300_vs_target": err_299,
            "can_max_displacement": can_moved, "max_panda_contact_points": max(n_contacts_other),
            "joints": joints_list}


def scene_finger_close(out_dir):
    N_SETTLE, N_CLOSE = 60, 240
    N = N_SETTLE + N_CLOSE
    new_world()
    plane = make_plane()
    panda = load_panda()
    gpos, gorn = link_frame(panda, GRASP_LINK)
    # The can centred exactly at the grasp target would overlap the hand (link 8)
    # collision mesh by ~15.5 mm (can top 0.5388 vs palm bottom ~0.5233), so the
    # can and the pedestal are lowered by CAN_DROP: can top ~4.5 mm below the palm.
    can_pos0 = [gpos[0], gpos[1], gpos[2] - FINGER_CLOSE_CAN_DROP]
    top = can_pos0[2] - CAN_HEIGHT / 2
    ped_half = [0.03, 0.03, top / 2]
    ped_pos = [gpos[0], gpos[1], top / 2]
    pedestal = make_box(ped_half, 0.0, ped_pos)
    can = make_can(can_pos0)
    palm_clearance = min(pt[8] for pt in p.getClosestPoints(can, panda, 0.1, linkIndexB=HAND_LINK))
    finger_clearance = [min(pt[8] for pt in p.getClosestPoints(can, panda, 0.1, linkIndexB=l))
                        for l in FINGER_JOINTS]
    if palm_clearance <= 0:
        sys.exit(f"finger_close: can overlaps the hand (distance {palm_clearance})")

    fingers, finger_v, cpos, corn = [], [], [], []
    force = {9: [], 10: []}
    npts = {9: [], 10: []}

    def record():
        fs = p.getJointStates(panda, FINGER_JOINTS)
        fingers.append([float(s[0]) for s in fs])
        finger_v.append([float(s[1]) for s in fs])
        cp, co = p.getBasePositionAndOrientation(can)
        cpos.append(fl(cp))
        corn.append(fl(co))
        for link in FINGER_JOINTS:
            pts = p.getContactPoints(bodyA=panda, bodyB=can, linkIndexA=link)
            force[link].append(float(sum(pt[9] for pt in pts)))
            npts[link].append(len(pts))

    record()
    f_targets = []
    for i in range(N):
        f = FINGER_OPEN if i < N_SETTLE else 0.0
        f_targets.append(f)
        control(panda, Q_READY, f)
        p.stepSimulation()
        record()

    # any other contacts of the can at the end (pedestal, other panda links)
    can_contacts_end = [{"bodyB": int(pt[2]), "linkIndexB": int(pt[4]), "normalForce": float(pt[9])}
                        for pt in p.getContactPoints(bodyA=can)]
    data = header("finger_close",
                  "Plane and Panda only (no belt). Panda at q_ready, fingers 0.04. After reset, the world position "
                  "of link 11 (grasptarget, getLinkState computeForwardKinematics=True) is computed; a static "
                  "pedestal box (mass 0, halfExtents [0.03,0.03,h/2], bottom on the plane, centred under the "
                  "grasptarget xy) carries the can (mass 0.3) centred under the grasp target (heights: see "
                  "ADJUSTMENT below). Steps 0-59: fingers held open (target 0.04), arm held at q_ready. Steps 60-299: "
                  "finger target 0.0 (force 20 each). finger_force_9/10 = sum of normalForce over "
                  "getContactPoints(panda, can, linkIndexA=9/10); finger_points_9/10 = number of such points. "
                  "ADJUSTMENT: with its centre exactly at the grasp target the can's top (z+0.0535) would "
                  "overlap the hand (link 8) collision mesh by ~15.5 mm and be squeezed between palm and "
                  "pedestal, so the can centre is at grasptarget - [0,0,0.02] (can_drop) and the pedestal top "
                  "at can_z - 0.0535; can_palm_clearance / can_finger_clearance are getClosestPoints distances "
                  "at the start.",
                  {"plane": PLANE, "panda": panda_desc(),
                   "pedestal": {"shape": "GEOM_BOX", "halfExtents": ped_half, "mass": 0.0, "position": ped_pos,
                                "top_z": top},
                   "can": can_desc(can_pos0), "control": control_desc()})
    data.update({
        "num_steps": N,
        "grasptarget_pos": gpos,
        "grasptarget_orn": gorn,
        "can_drop": FINGER_CLOSE_CAN_DROP,
        "can_initial_pos": can_pos0,
        "can_palm_clearance": palm_clearance,
        "can_finger_clearance": finger_clearance,
        "pedestal_halfExtents": ped_half,
        "pedestal_position": ped_pos,
        "pedestal_top_z": top,
        "arm_target": Q_READY,
        "finger_targets": f_targets,
        "finger_q": fingers,
        "finger_qd": finger_v,
        "can_pos": cpos,
        "can_orn": corn,
        "finger_force_9": force[9],
        "finger_force_10": force[10],
        "finger_points_9": npts[9],
        "finger_points_10": npts[10],
        "can_contacts_at_end": can_contacts_end,
        "dynamics_can": dynamics_info(can, -1, rigid=True),
        "dynamics_pedestal": dynamics_info(pedestal, -1, rigid=True),
        "dynamics_leftfinger": dynamics_info(panda, 9),
        "dynamics_rightfinger": dynamics_info(panda, 10),
    })
    p.disconnect()
    write(out_dir, "finger_close.json", data)
    return {"grasptarget": gpos, "pedestal_top": top, "fingers_end": fingers[-1],
            "force_end": [force[9][-1], force[10][-1]], "points_end": [npts[9][-1], npts[10][-1]],
            "can_end": cpos[-1], "can_displacement": math.dist(cpos[-1], can_pos0),
            "can_contacts_end": can_contacts_end,
            "first_contact_step": next((k for k in range(N + 1) if npts[9][k] and npts[10][k]), None)}


def scene_hand_push(out_dir):
    N = 480
    new_world()
    plane = make_plane()
    panda = load_panda()
    belt = make_belt()

    ik_target = [0.45, 0.0, 0.06]
    ik_orn = [1.0, 0.0, 0.0, 0.0]
    sol = p.calculateInverseKinematics(panda, GRASP_LINK, ik_target, ik_orn, maxNumIterations=200)
    q_push = [float(v) for v in sol[:7]]
    # Forward kinematics of q_push (temporarily), then back to the ready pose.
    for j, q in zip(ARM_JOINTS, q_push):
        p.resetJointState(panda, j, q, 0.0)
    push_fk_pos, push_fk_orn = link_frame(panda, GRASP_LINK)
    for j, q in zip(ARM_JOINTS, Q_READY):
        p.resetJointState(panda, j, q, 0.0)
    for j in FINGER_JOINTS:
        p.resetJointState(panda, j, FINGER_OPEN, 0.0)

    targets = []
    for i in range(N):
        if i < 60:
            targets.append(list(Q_READY))
        elif i < 300:
            a = (i - 60) / (299 - 60)
            targets.append([qr + a * (qp - qr) for qr, qp in zip(Q_READY, q_push)])
        else:
            targets.append(list(q_push))

    q_rec, contacts, total_force, links_in_contact = [], [], [], []

    def record():
        js = p.getJointStates(panda, ARM_JOINTS)
        q_rec.append([float(s[0]) for s in js])
        pts = p.getContactPoints(bodyA=panda, bodyB=belt)
        step_c = []
        for pt in pts:
            step_c.append({
                "linkIndexA": int(pt[3]),
                "positionOnA": fl(pt[5]),
                "positionOnB": fl(pt[6]),
                "contactNormalOnB": fl(pt[7]),
                "contactDistance": float(pt[8]),
                "normalForce": float(pt[9]),
            })
        contacts.append(step_c)
        total_force.append(float(sum(c["normalForce"] for c in step_c)))
        links_in_contact.append(sorted({c["linkIndexA"] for c in step_c}))

    record()
    for i in range(N):
        control(panda, targets[i], FINGER_OPEN)
        p.stepSimulation()
        record()

    gpos_end, _ = link_frame(panda, GRASP_LINK)
    data = header("hand_push",
                  "Reference scene without can: plane, Panda at q_ready (fingers 0.04), belt. q_push = first 7 "
                  "values of calculateInverseKinematics(panda, 11, [0.45,0,0.06], [1,0,0,0], "
                  "maxNumIterations=200) called from the ready pose (grasp target 4 cm below the belt top z=0.10); "
                  "q_push_fk_* is its forward kinematics. Arm targets: i<60 q_ready; 60<=i<300 "
                  "q_ready + (i-60)/239*(q_push-q_ready); i>=300 q_push. Fingers target 0.04. contacts[k] = all "
                  "getContactPoints(panda, belt) after k steps.",
                  {"plane": PLANE, "panda": panda_desc(), "belt": BELT, "control": control_desc()})
    data.update({
        "num_steps": N,
        "ik_target_pos": ik_target,
        "ik_target_orn": ik_orn,
        "ik_solution_full": fl(sol),
        "q_push": q_push,
        "q_push_fk_pos": push_fk_pos,
        "q_push_fk_orn": push_fk_orn,
        "arm_targets": targets,
        "finger_targets": [FINGER_OPEN] * N,
        "arm_q": q_rec,
        "contacts": contacts,
        "total_normal_force": total_force,
        "links_in_contact": links_in_contact,
        "grasptarget_pos_end": gpos_end,
        "dynamics_belt": dynamics_info(belt, -1, rigid=True),
    })
    p.disconnect()
    write(out_dir, "hand_push.json", data)
    all_links = sorted({l for ls in links_in_contact for l in ls})
    first = next((k for k, c in enumerate(contacts) if c), None)
    return {"q_push": q_push, "q_push_fk_pos": push_fk_pos, "max_total_normal_force": max(total_force),
            "final_total_normal_force": total_force[-1], "links_in_contact_ever": all_links,
            "links_in_contact_end": links_in_contact[-1], "first_contact_step": first,
            "max_points": max(len(c) for c in contacts), "grasptarget_end": gpos_end,
            "q_end_err": [a - b for a, b in zip(q_rec[-1], q_push)]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--out", default=os.path.join(here, "..", "..", "tests", "golden"))
    args = ap.parse_args()
    out = os.path.normpath(args.out)
    os.makedirs(out, exist_ok=True)

    summary = {}
    summary["box_drop"] = scene_box_drop(out)
    summary["can_slide"] = scene_can_slide(out)
    summary["panda_track"] = scene_panda_track(out)
    summary["finger_close"] = scene_finger_close(out)
    summary["hand_push"] = scene_hand_push(out)

    print("\n=== summary ===")
    joints = summary["panda_track"].pop("joints")
    print("Panda joints:")
    for j in joints:
        print(f"  {j[0]:2d} {j[1]:24s} {j[2]:9s} -> {j[3]}")
    for name, s in summary.items():
        print(f"{name}:")
        for k, v in s.items():
            print(f"  {k}: {v}")

    # sanity checks
    fc = summary["finger_close"]
    ok = (min(fc["fingers_end"]) > 0.005 and min(fc["force_end"]) > 0 and fc["can_displacement"] < 0.02)
    print("finger_close grip check:", "OK" if ok else "FAILED")
    if not ok:
        sys.exit(1)


if __name__ == "__main__":
    main()
