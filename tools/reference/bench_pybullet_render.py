#!/usr/bin/env python3
"""PyBullet's camera on the reference scene at 1280 x 960 (RGB + depth +
segmentation), for comparison with `beltgrasp bench render --json`.

    python3 tools/reference/bench_pybullet_render.py [--egl]

TinyRenderer by default; --egl loads the eglRenderer plugin (needs Mesa's EGL;
on this project's machine, pybullet 3.2.7's plugin on Mesa 22.3 llvmpipe
creates its context and then segfaults in getCameraImage).
Prints one JSON line with the median ms per frame over 5 frames after 1 warm-up.
"""
import argparse, json, os, statistics, time
import pybullet as p
import pybullet_data

ap = argparse.ArgumentParser()
ap.add_argument("--egl", action="store_true")
args = ap.parse_args()
p.connect(p.DIRECT)
p.setGravity(0, 0, -9.81)
if args.egl:
    import pkgutil
    egl = pkgutil.get_loader("eglRenderer")
    p.loadPlugin(egl.get_filename(), "_eglRendererPlugin")
p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE), useMaximalCoordinates=True)
panda = p.loadURDF(os.path.join(pybullet_data.getDataPath(), "franka_panda/panda.urdf"), [0, 0, 0], [0, 0, 0, 1], useFixedBase=True)
for j, q in zip(range(7), [0, -0.785, 0, -2.356, 0, 1.571, 0.785]):
    p.resetJointState(panda, j, q)
p.createMultiBody(0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.2, 1.0, 0.05]),
                  p.createVisualShape(p.GEOM_BOX, halfExtents=[0.2, 1.0, 0.05]), [0.5, 0, 0.05], useMaximalCoordinates=True)
p.createMultiBody(0.3, p.createCollisionShape(p.GEOM_CYLINDER, radius=0.0225, height=0.107),
                  p.createVisualShape(p.GEOM_CYLINDER, radius=0.0225, length=0.107), [0.5, 0, 0.1535], useMaximalCoordinates=True)
view = p.computeViewMatrix([1.60, 0, 1.55], [0.35, 0, 0.30], [0, 0, 1])
proj = p.computeProjectionMatrixFOV(42.0, 1280 / 960, 0.1, 6.0)
renderer = p.ER_BULLET_HARDWARE_OPENGL if args.egl else p.ER_TINY_RENDERER
times = []
for k in range(6):
    t = time.perf_counter()
    p.getCameraImage(1280, 960, view, proj, renderer=renderer)
    if k > 0:
        times.append((time.perf_counter() - t) * 1e3)
print(json.dumps({"bench": "pybullet_render", "renderer": "egl" if args.egl else "tiny", "ms_per_frame": statistics.median(times), "frames_ms": times}))
