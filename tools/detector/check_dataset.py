#!/usr/bin/env python3
"""Check a beltgrasp dataset with Ultralytics' own dataset code, offline.

    python3 tools/detector/check_dataset.py DATASET_DIR [--task obb|detect|both] [--train] [--imgsz 160]

For each tree (DATASET_DIR/data.yaml for obb, DATASET_DIR/detect/data.yaml for
detect) it resolves the yaml with ultralytics.data.utils.check_det_dataset,
builds a YOLODataset per split (which runs verify_image_label on every
image/label pair and writes labels/<split>.cache), and then requires:
every image found with its label file, none corrupt, no warning from
Ultralytics' logger, the instances it parsed equal to the lines in the
label files, and one sample through the loader's transforms. It prints the
instances per class and split as Ultralytics counted them.

--train also runs YOLO('yolov8n-obb.yaml' or 'yolov8n.yaml').train(...) for
one epoch on CPU at --imgsz (no weights are downloaded: the model is built
from its yaml; amp=False and plots=False keep it offline: the AMP check
downloads a model and the plots a font).

Exit status 0 when every check passed, 1 otherwise; the last line is a JSON
summary. Needs `pip install -c <(echo torch==2.13.0) ultralytics` (tools/detector/README.md).
"""
import argparse
import json
import logging
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("YOLO_OFFLINE", "1")
os.environ.setdefault("YOLO_AUTOINSTALL", "false")
os.environ.setdefault("YOLO_VERBOSE", "true")


class Collect(logging.Handler):
    """Keeps every WARNING or worse that Ultralytics logs."""

    def __init__(self):
        super().__init__(level=logging.WARNING)
        self.records = []

    def emit(self, record):
        self.records.append(record.getMessage())


def check_tree(yaml_path: Path, task: str, imgsz: int, problems: list) -> dict:
    from ultralytics.cfg import get_cfg
    from ultralytics.data import YOLODataset
    from ultralytics.data.utils import check_det_dataset, load_dataset_cache_file

    data = check_det_dataset(str(yaml_path), autodownload=False)
    names = data["names"]
    hyp = get_cfg()
    summary = {"yaml": str(yaml_path), "task": task, "names": names, "splits": {}}
    for split in ("train", "val", "test"):
        img_dir = Path(data[split])
        label_dir = Path(str(img_dir).replace(f"{os.sep}images{os.sep}", f"{os.sep}labels{os.sep}", 1))
        cache_path = label_dir.with_suffix(".cache")
        cache_path.unlink(missing_ok=True)  # scan afresh, never trust an old cache
        ds = YOLODataset(img_path=str(img_dir), data=data, task=task, imgsz=imgsz, augment=False, hyp=hyp, prefix=f"{split}: ", pad=0.0)
        cache = load_dataset_cache_file(cache_path)
        nf, nm, ne, nc, n = cache["results"]
        if nc or nm or nf != n:
            problems.append(f"{yaml_path} {split}: found {nf}, missing {nm}, empty {ne}, corrupt {nc} of {n}")
        for msg in cache["msgs"]:
            problems.append(f"{yaml_path} {split}: {msg}")
        per_class = {name: 0 for name in names.values()}
        parsed = 0
        for label in ds.labels:
            lines = [l for l in Path(label["im_file"].replace(f"{os.sep}images{os.sep}", f"{os.sep}labels{os.sep}")).with_suffix(".txt").read_text().splitlines() if l.strip()]
            if len(lines) != len(label["cls"]):
                problems.append(f"{label['im_file']}: {len(lines)} lines, Ultralytics parsed {len(label['cls'])}")
            if task == "obb" and len(label["segments"]) != len(lines):
                problems.append(f"{label['im_file']}: {len(lines)} OBB lines, {len(label['segments'])} polygons")
            for c in label["cls"].reshape(-1):
                per_class[names[int(c)]] += 1
            parsed += len(label["cls"])
        sample = ds[0]  # one image and its labels through the loader's transforms
        summary["splits"][split] = {
            "images": n,
            "empty": ne,
            "corrupt": nc,
            "instances": parsed,
            "per_class": per_class,
            "sample_image_shape": list(sample["img"].shape),
            "sample_boxes": int(sample["bboxes"].shape[0]),
        }
    return summary


def train_one_epoch(yaml_path: Path, task: str, imgsz: int) -> dict:
    from ultralytics import YOLO

    model_yaml = "yolov8n-obb.yaml" if task == "obb" else "yolov8n.yaml"
    project = Path(tempfile.mkdtemp(prefix="beltgrasp-check-"))
    model = YOLO(model_yaml)
    results = model.train(
        data=str(yaml_path), epochs=1, imgsz=imgsz, device="cpu", amp=False, plots=False, workers=0, batch=8,
        project=str(project), name=task, exist_ok=True, verbose=False,
    )
    metrics = {k: float(v) for k, v in (results.results_dict if results is not None else {}).items()}
    return {"model": model_yaml, "imgsz": imgsz, "epochs": 1, "run_dir": str(project / task), "metrics": metrics}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path, help="dataset folder (holds data.yaml and detect/)")
    ap.add_argument("--task", choices=["obb", "detect", "both"], default="both")
    ap.add_argument("--train", action="store_true", help="also train 1 epoch on CPU")
    ap.add_argument("--imgsz", type=int, default=160)
    args = ap.parse_args()

    from ultralytics import __version__
    from ultralytics.utils import LOGGER
    import torch

    collect = Collect()
    LOGGER.addHandler(collect)
    problems: list = []
    trees = {"obb": args.dataset / "data.yaml", "detect": args.dataset / "detect" / "data.yaml"}
    tasks = ["obb", "detect"] if args.task == "both" else [args.task]
    report = {"ultralytics": __version__, "torch": torch.__version__, "trees": [], "train": []}
    for task in tasks:
        report["trees"].append(check_tree(trees[task], task, args.imgsz, problems))
    problems += [f"Ultralytics warned: {m}" for m in collect.records]
    if args.train:
        first_warning = len(collect.records)
        for task in tasks:
            report["train"].append(train_one_epoch(trees[task], task, args.imgsz))
        report["train_warnings"] = collect.records[first_warning:]
    report["problems"] = problems
    report["ok"] = not problems
    for p in problems:
        print(f"PROBLEM: {p}", file=sys.stderr)
    print(json.dumps(report))
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
