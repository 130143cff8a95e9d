#!/usr/bin/env python3
"""Train a YOLOv8n detector on a beltgrasp dataset with Ultralytics, offline, on CPU.

    python3 src/app/train_detector.py --data DATASET_DIR --out OUT_DIR
        [--task obb|detect] [--imgsz 416] [--epochs 60] [--batch 16] [--seed 0]
        [--threads 2] [--resume]

`beltgrasp train-detector` runs this script: it is built into the binary
(src/app/detector.rs, include_str!) and written to a temporary folder for each
run, so an installed beltgrasp needs no checkout.

--task obb trains `yolov8n-obb.yaml` on DATASET_DIR/data.yaml; --task detect
trains the axis-aligned `yolov8n.yaml` on DATASET_DIR/detect/data.yaml. The
model is built from its yaml: no pretrained weights exist on this machine, and
none are fetched (YOLO_OFFLINE; amp=False, since the AMP check downloads a
model; plots=False, since the plots download a font).

OUT_DIR receives, each written to a temporary name and renamed into place:
  ultralytics/           Ultralytics' own run (weights/last.pt, best.pt, results.csv)
  detector.torchscript   best.pt exported with model.export(format='torchscript'); its
                         extra/config.txt (task, names, imgsz) is what the Rust side reads
  metrics.json           test-split P, R, mAP50, mAP50-95 overall and per class, with
                         the images and instances per class, the training time and the
                         versions used
--resume continues the run in OUT_DIR from its last whole checkpoint.

Killed at any moment (kill -9 included), a run leaves OUT_DIR resumable:
Ultralytics writes last.pt and best.pt in place, so after each of its saves
the callback below copies them to last.safe.pt and best.safe.pt by a rename;
--resume puts those back, cuts results.csv back to their epoch, and goes on
(straight to the test-split metrics and the export if training had ended).
A run killed before its first checkpoint is started over, by --resume or by
a fresh run.

The last line printed is metrics.json as one JSON line. Exit status 0 on
success, 2 on bad input (missing dataset, unknown task), 1 on a failure inside
Ultralytics.
"""
import argparse
import json
import os
import platform
import shutil
import sys
import time
from pathlib import Path

os.environ.setdefault("YOLO_OFFLINE", "1")
# Off a terminal (a log file), Ultralytics' bars are redrawn lines full of
# escapes: they are switched off and a plain `[progress]` line is printed every
# BELTGRASP_PROGRESS_S seconds (10) instead, as the Rust commands do.
PLAIN = not sys.stderr.isatty()
if PLAIN:
    os.environ.setdefault("YOLO_VERBOSE", "False")
os.environ.setdefault("YOLO_AUTOINSTALL", "false")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

MODEL_YAML = {"obb": "yolov8n-obb.yaml", "detect": "yolov8n.yaml"}


def fail(msg: str, code: int = 2):
    print(f"train_detector: {msg}", file=sys.stderr)
    sys.exit(code)


def write_atomic(path: Path, text: str):
    tmp = path.with_name(path.name + f".tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def copy_atomic(src: Path, dst: Path):
    """`src` copied to `dst` through a temporary name: `dst` is old or whole."""
    tmp = dst.with_name(dst.name + f".tmp-{os.getpid()}")
    shutil.copyfile(src, tmp)
    os.replace(tmp, dst)


def count_test_split(data_yaml: Path, names: dict, task: str) -> dict:
    """Images and instances per class in the test split, from the label files."""
    import yaml

    data = yaml.safe_load(data_yaml.read_text())
    root = Path(data.get("path") or data_yaml.parent)
    label_dir = root / str(data["test"]).replace("images", "labels", 1)
    images = {int(k): 0 for k in names}
    instances = {int(k): 0 for k in names}
    n_images = 0
    total = 0
    for f in sorted(label_dir.glob("*.txt")):
        n_images += 1
        seen = set()
        for line in f.read_text().splitlines():
            if not line.strip():
                continue
            c = int(line.split()[0])
            instances[c] += 1
            total += 1
            seen.add(c)
        for c in seen:
            images[c] += 1
    return {"images": n_images, "instances": total, "per_class_images": images, "per_class_instances": instances}


class PlainProgress:
    """Ultralytics callbacks printing `[progress] batches/total (pct) epoch e/E
    ... elapsed, eta` on stderr every `every` seconds and at each epoch's end."""

    def __init__(self, every: float):
        self.every, self.start, self.last, self.batch, self.first = every, time.time(), 0.0, 0, None

    def line(self, trainer, what: str = ""):
        nb = max(len(trainer.train_loader), 1)
        done = trainer.epoch * nb + self.batch
        total = trainer.epochs * nb
        if self.first is None:
            self.first = done
        elapsed = time.time() - self.start
        rate = (done - self.first) / elapsed if elapsed > 0 else 0.0
        eta = f"{(total - done) / rate:.0f} s" if rate > 0 else "?"
        print(f"[progress] {done}/{total} ({100.0 * done / total:.1f} %)  epoch {trainer.epoch + 1}/{trainer.epochs}{what}"
              f"  elapsed {elapsed:.0f} s  eta {eta}", file=sys.stderr, flush=True)
        self.last = time.time()

    def on_train_epoch_start(self, trainer):
        self.batch = 0

    def on_train_batch_end(self, trainer):
        self.batch += 1
        if time.time() - self.last >= self.every:
            self.line(trainer)

    def on_fit_epoch_end(self, trainer):
        if trainer.epoch >= trainer.epochs:
            return  # the final evaluation's call, after the last epoch's
        m = trainer.metrics or {}
        self.line(trainer, f"  mAP50 {m.get('metrics/mAP50(B)', float('nan')):.3f}")

    def attach(self, model):
        for event in ("on_train_epoch_start", "on_train_batch_end", "on_fit_epoch_end"):
            model.add_callback(event, getattr(self, event))


def restore_checkpoint(weights: Path, safe: dict, results_csv: Path) -> bool:
    """Puts the whole copies back as last.pt and best.pt and cuts results.csv
    back to their epoch; True when that checkpoint ended the training."""
    import torch

    for name, path in safe.items():
        if path.is_file():
            copy_atomic(path, weights / f"{name}.pt")
    ckpt = torch.load(safe["last"], map_location="cpu", weights_only=False)
    epoch = int(ckpt["epoch"]) + 1  # the epochs done, as results.csv numbers them
    epochs = int(ckpt["train_args"]["epochs"])
    if results_csv.is_file():
        lines = results_csv.read_text().splitlines()
        header, rows = lines[:1], lines[1:]
        width = len(header[0].split(",")) if header else 0
        keep = []
        for row in rows:
            cells = row.split(",")
            try:
                whole = len(cells) == width and int(float(cells[0])) <= epoch
            except ValueError:
                whole = False
            if whole:
                keep.append(row)
        write_atomic(results_csv, "\n".join(header + keep) + "\n")
    return ckpt["epoch"] == -1 or epoch >= epochs


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, type=Path)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--task", default="obb", choices=sorted(MODEL_YAML))
    ap.add_argument("--imgsz", type=int, default=416)
    ap.add_argument("--epochs", type=int, default=60)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--resume", action="store_true")
    args = ap.parse_args()

    data_yaml = args.data / ("data.yaml" if args.task == "obb" else "detect/data.yaml")
    if not data_yaml.is_file():
        fail(f"{data_yaml}: no such file (a gen-dataset output holds data.yaml and detect/data.yaml)")
    if args.imgsz <= 0 or args.imgsz % 32 != 0:
        fail(f"--imgsz {args.imgsz}: must be a positive multiple of 32 (the model's largest stride)")
    if args.epochs <= 0 or args.batch <= 0 or args.threads <= 0:
        fail("--epochs, --batch and --threads must be positive")

    import torch
    import ultralytics
    from ultralytics import YOLO

    torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    run_dir = args.out / "ultralytics"
    weights = run_dir / "weights"
    safe = {name: weights / f"{name}.safe.pt" for name in ("last", "best")}
    for stale in [*args.out.glob("*.tmp-*"), *weights.glob("*.tmp-*")]:
        stale.unlink()  # a killed run's half-written copies
    if run_dir.exists() and not safe["last"].is_file():
        print(f"train_detector: {run_dir} has no whole checkpoint (killed before its first epoch ended): starting over", file=sys.stderr)
        shutil.rmtree(run_dir)
    elif run_dir.exists() and not args.resume:
        fail(f"{run_dir}: exists; pass --resume to continue it or choose another --out")
    elif args.resume and not run_dir.exists():
        fail(f"{run_dir}: no run to resume")

    def keep_whole_copies(trainer):
        for name, path in safe.items():
            src = weights / f"{name}.pt"
            if src.is_file():
                copy_atomic(src, path)

    t0 = time.time()
    try:
        finished = False
        if run_dir.exists():
            finished = restore_checkpoint(weights, safe, run_dir / "results.csv")
            if finished:
                print(f"train_detector: {run_dir} had trained all its epochs; testing and exporting", file=sys.stderr)
            model = YOLO(str(weights / "last.pt"))
        else:
            model = YOLO(MODEL_YAML[args.task])
        model.add_callback("on_model_save", keep_whole_copies)
        if PLAIN:
            PlainProgress(float(os.environ.get("BELTGRASP_PROGRESS_S", "10"))).attach(model)
        if run_dir.exists() and not finished:
            model.train(resume=True)
        elif not run_dir.exists():
            model.train(
                data=str(data_yaml.resolve()),
                imgsz=args.imgsz,
                epochs=args.epochs,
                batch=args.batch,
                device="cpu",
                workers=0,
                amp=False,
                plots=False,
                seed=args.seed,
                deterministic=True,
                cache="ram",
                patience=0,
                project=str(args.out.resolve()),
                name="ultralytics",
                exist_ok=False,
                verbose=True,
            )
    except SystemExit:
        raise
    except Exception as e:  # noqa: BLE001 - reported, then a non-zero exit
        fail(f"training failed: {type(e).__name__}: {e}", 1)
    train_s = time.time() - t0

    best = run_dir / "weights" / "best.pt"
    if not best.is_file():
        fail(f"{best}: training produced no best.pt", 1)
    model = YOLO(str(best))
    names = {int(k): v for k, v in model.names.items()}
    metrics = model.val(data=str(data_yaml.resolve()), split="test", imgsz=args.imgsz, batch=args.batch,
                        device="cpu", plots=False, workers=0, verbose=False)
    box = metrics.box
    counts = count_test_split(data_yaml, names, args.task)
    per_class = []
    for i, c in enumerate(box.ap_class_index):
        c = int(c)
        per_class.append({
            "class": names[c], "images": counts["per_class_images"][c], "instances": counts["per_class_instances"][c],
            "p": float(box.p[i]), "r": float(box.r[i]), "map50": float(box.ap50[i]), "map50_95": float(box.ap[i]),
        })

    exported = Path(model.export(format="torchscript", imgsz=args.imgsz, device="cpu"))
    copy_atomic(exported, args.out / "detector.torchscript")

    summary = {
        "task": args.task, "model": MODEL_YAML[args.task], "data": str(data_yaml), "imgsz": args.imgsz,
        "epochs": args.epochs, "batch": args.batch, "seed": args.seed, "threads": args.threads,
        "train_wall_s": round(train_s, 1),
        "test": {"images": counts["images"], "instances": counts["instances"], "p": float(box.mp), "r": float(box.mr),
                 "map50": float(box.map50), "map50_95": float(box.map)},
        "per_class": per_class,
        "versions": {"ultralytics": ultralytics.__version__, "torch": torch.__version__, "python": platform.python_version()},
    }
    write_atomic(args.out / "metrics.json", json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
