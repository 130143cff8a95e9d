//! The detector's commands: `detect` (the Rust detector on image files) and
//! `train-detector` (Ultralytics through train_detector.py, beside this file
//! and built into the binary).
use std::path::{Path, PathBuf};
use std::process::Command as Process;

use anyhow::{bail, Context};

use crate::dataset::{read_tree, LabelFormat, Split, TreeCounts};
use crate::detect::Detector;
use crate::scene::DETECTOR_LABELS;
use crate::util::StagedDir;

/// The Python interpreter with Ultralytics (BELTGRASP_PYTHON, else python3).
pub fn python() -> String {
    std::env::var("BELTGRASP_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

/// `train-detector`'s Ultralytics script, built into the binary: an installed
/// beltgrasp runs it without the checkout it was built from.
const TRAIN_DETECTOR_PY: &str = include_str!("train_detector.py");

/// An image given to `detect`, as RGB8.
pub fn read_image(path: &Path) -> anyhow::Result<image::RgbImage> {
    Ok(image::open(path).with_context(|| format!("{}: cannot read the image", path.display()))?.to_rgb8())
}

/// Runs the detector on each image; `each` gets one JSON value per image
/// (its path and detections: class, label, confidence, centre, sides and
/// angle in frame pixels), in order.
pub fn detect_images(model: &Path, conf: f32, iou: f32, images: &[PathBuf], mut each: impl FnMut(serde_json::Value)) -> anyhow::Result<()> {
    let mut det = Detector::load(model, &DETECTOR_LABELS)?;
    det.conf = conf;
    det.iou = iou;
    for path in images {
        let img = read_image(path)?;
        let dets = det.detect(img.as_raw(), img.width(), img.height())?;
        let list: Vec<_> = dets
            .iter()
            .map(|d| {
                serde_json::json!({"class": d.class, "label": det.names[d.class], "confidence": d.confidence,
                    "cx": d.cx, "cy": d.cy, "w": d.w, "h": d.h, "angle_rad": d.angle_rad})
            })
            .collect();
        each(serde_json::json!({"image": path, "detections": list}));
    }
    Ok(())
}

/// Which model `train-detector` trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DetectorTask {
    /// yolov8n-obb.yaml on the oriented boxes.
    Obb,
    /// The axis-aligned yolov8n.yaml on the detect tree, for the comparison.
    Detect,
}

impl DetectorTask {
    pub fn name(self) -> &'static str {
        match self {
            DetectorTask::Obb => "obb",
            DetectorTask::Detect => "detect",
        }
    }
}

/// `train-detector`'s settings.
#[derive(Debug, Clone)]
pub struct TrainDetectorOptions {
    pub dataset: PathBuf,
    pub out: PathBuf,
    pub task: DetectorTask,
    /// Input size, a multiple of the model's stride 32.
    pub imgsz: u32,
    pub epochs: u32,
    pub batch: u32,
    pub threads: u32,
    pub resume: bool,
    pub seed: u64,
}

/// Reads the tree back before Ultralytics does (which would skip what is
/// damaged and train on the rest): every label parsed, every image with its
/// label file, and images in each split (the last is what metrics.json is on).
pub fn check_dataset(yaml: &Path, task: DetectorTask) -> anyhow::Result<TreeCounts> {
    let format = match task {
        DetectorTask::Obb => LabelFormat::Obb,
        DetectorTask::Detect => LabelFormat::Detect,
    };
    let counts = read_tree(yaml, format, DETECTOR_LABELS.len())?;
    for split in Split::ALL {
        if counts.images.get(split) == 0 {
            bail!(
                "{}: the {} split has no images (Ultralytics trains on train, validates on val, and metrics.json is on test)",
                yaml.display(),
                split.dir_name()
            );
        }
    }
    Ok(counts)
}

/// Trains the detector with Ultralytics and exports TorchScript into `out`.
pub fn train_detector(a: &TrainDetectorOptions) -> anyhow::Result<()> {
    let yaml = match a.task {
        DetectorTask::Obb => a.dataset.join("data.yaml"),
        DetectorTask::Detect => a.dataset.join("detect/data.yaml"),
    };
    if !yaml.is_file() {
        bail!("{}: no such file (the dataset must be a gen-dataset output)", yaml.display());
    }
    check_dataset(&yaml, a.task)?;
    // The script runs as a file of a temporary folder of this process, removed
    // on return (one that a killed run left behind goes at the next run).
    let scratch = StagedDir::new(&std::env::temp_dir().join("beltgrasp-train-detector"))
        .context("making a temporary folder for train_detector.py")?;
    let script = scratch.path().join("train_detector.py");
    std::fs::write(&script, TRAIN_DETECTOR_PY).with_context(|| format!("writing {}", script.display()))?;
    let mut cmd = Process::new(python());
    cmd.arg(&script)
        .args(["--data".as_ref(), a.dataset.as_os_str(), "--out".as_ref(), a.out.as_os_str()])
        .args(["--task", a.task.name(), "--imgsz", &a.imgsz.to_string(), "--epochs", &a.epochs.to_string()])
        .args(["--batch", &a.batch.to_string(), "--seed", &a.seed.to_string(), "--threads", &a.threads.to_string()]);
    if a.resume {
        cmd.arg("--resume");
    }
    crate::util::die_with_this_process(&mut cmd);
    let status = cmd.status().with_context(|| format!("running {} {}", python(), script.display()))?;
    if !status.success() {
        bail!("train_detector.py failed ({status})");
    }
    Ok(())
}
