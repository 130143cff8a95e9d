#!/usr/bin/env python3
"""Ultralytics' own predictions for a set of images, as JSON lines (the
reference the Rust detector is held to in tests/it/perception.rs).

    python3 tools/detector/predict_detector.py --model detector.torchscript --imgsz 416 IMAGE...

One line per image: {"image": path, "detections": [{"class", "confidence",
"cx", "cy", "w", "h", "angle_rad"}, ...]} in frame pixels, in Ultralytics'
order (highest confidence first), with its predict defaults (conf 0.25,
iou 0.7, max_det 300) unless --conf / --iou say otherwise.
"""
import argparse
import json
import os
import sys

os.environ.setdefault("YOLO_OFFLINE", "1")
os.environ.setdefault("YOLO_AUTOINSTALL", "false")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", required=True)
    ap.add_argument("--imgsz", type=int, required=True)
    ap.add_argument("--conf", type=float, default=0.25)
    ap.add_argument("--iou", type=float, default=0.7)
    ap.add_argument("images", nargs="+")
    args = ap.parse_args()
    from ultralytics import YOLO

    model = YOLO(args.model, task="obb")
    for path in args.images:
        r = model.predict(path, imgsz=args.imgsz, conf=args.conf, iou=args.iou, device="cpu", verbose=False)[0]
        dets = []
        if r.obb is not None:
            for (cx, cy, w, h, a), c, k in zip(r.obb.xywhr.tolist(), r.obb.conf.tolist(), r.obb.cls.tolist()):
                dets.append({"class": int(k), "confidence": c, "cx": cx, "cy": cy, "w": w, "h": h, "angle_rad": a})
        print(json.dumps({"image": path, "detections": dets}))
        sys.stdout.flush()


if __name__ == "__main__":
    main()
