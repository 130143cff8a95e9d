//! Perception commands: `detect` (the Rust detector on image files),
//! `train-detector` (Ultralytics through tools/train_detector.py),
//! `calibrate` and `bench perception`.
use std::path::{Path, PathBuf};
use std::process::Command as Process;

use anyhow::Context;
use clap::Args;

use crate::perception::Detector;
use crate::scene::objects::DETECTOR_LABELS;

#[derive(Debug, Args)]
pub struct DetectArgs {
    /// Ultralytics YOLOv8n-OBB TorchScript export.
    #[arg(long, default_value = "models/detector/detector.torchscript")]
    pub model: PathBuf,
    /// Confidence threshold (Ultralytics' predict default 0.25).
    #[arg(long, default_value_t = crate::perception::detector::DEFAULT_CONF)]
    pub conf: f32,
    /// NMS ProbIoU threshold (Ultralytics' predict default 0.7).
    #[arg(long, default_value_t = crate::perception::detector::DEFAULT_IOU)]
    pub iou: f32,
    /// PNG or JPEG images.
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
}

#[derive(Debug, Args)]
pub struct TrainDetectorArgs {
    /// A gen-dataset output (data.yaml, detect/data.yaml).
    #[arg(long, default_value = "datasets/beltgrasp-obb")]
    pub dataset: PathBuf,
    /// Output folder: Ultralytics' run, detector.torchscript, metrics.json.
    #[arg(long, default_value = "runs/detector")]
    pub out: PathBuf,
    /// obb (yolov8n-obb.yaml) or detect (the axis-aligned yolov8n.yaml, for the comparison).
    #[arg(long, default_value = "obb", value_parser = ["obb", "detect"])]
    pub task: String,
    #[arg(long, default_value_t = 416)]
    pub imgsz: u32,
    #[arg(long, default_value_t = 100)]
    pub epochs: u32,
    #[arg(long, default_value_t = 8)]
    pub batch: u32,
    /// Torch threads for training.
    #[arg(long, default_value_t = 2)]
    pub threads: u32,
    /// Continue --out's last checkpoint.
    #[arg(long)]
    pub resume: bool,
}

/// The Python interpreter with Ultralytics (BELTGRASP_PYTHON, else python3).
pub fn python() -> String {
    std::env::var("BELTGRASP_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

/// A script under the repository's tools/.
pub fn tool(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tools").join(name)
}

pub fn detect(a: &DetectArgs) -> anyhow::Result<()> {
    if !(0.0..1.0).contains(&a.conf) || !(0.0..=1.0).contains(&a.iou) {
        anyhow::bail!("--conf must be in [0, 1) and --iou in [0, 1], got {} and {}", a.conf, a.iou);
    }
    let mut det = Detector::load(&a.model, &DETECTOR_LABELS)?;
    det.conf = a.conf;
    det.iou = a.iou;
    for path in &a.images {
        let img = image::open(path).with_context(|| format!("{}: cannot read the image", path.display()))?.to_rgb8();
        let dets = det.detect(img.as_raw(), img.width(), img.height())?;
        let list: Vec<_> = dets
            .iter()
            .map(|d| {
                serde_json::json!({"class": d.class, "label": det.names[d.class], "confidence": d.confidence,
                    "cx": d.cx, "cy": d.cy, "w": d.w, "h": d.h, "angle_rad": d.angle_rad})
            })
            .collect();
        println!("{}", serde_json::json!({"image": path, "detections": list}));
    }
    Ok(())
}

pub fn train_detector(seed: u64, a: &TrainDetectorArgs) -> anyhow::Result<()> {
    let yaml = if a.task == "obb" { a.dataset.join("data.yaml") } else { a.dataset.join("detect/data.yaml") };
    if !yaml.is_file() {
        anyhow::bail!("{}: no such file (--dataset must be a gen-dataset output)", yaml.display());
    }
    if a.imgsz == 0 || a.imgsz % 32 != 0 {
        anyhow::bail!("--imgsz must be a positive multiple of 32 (the model's stride), got {}", a.imgsz);
    }
    if a.epochs == 0 || a.batch == 0 || a.threads == 0 {
        anyhow::bail!("--epochs, --batch and --threads must be at least 1");
    }
    let script = tool("train_detector.py");
    let mut cmd = Process::new(python());
    cmd.arg(&script)
        .args(["--data".as_ref(), a.dataset.as_os_str(), "--out".as_ref(), a.out.as_os_str()])
        .args(["--task", &a.task, "--imgsz", &a.imgsz.to_string(), "--epochs", &a.epochs.to_string()])
        .args(["--batch", &a.batch.to_string(), "--seed", &seed.to_string(), "--threads", &a.threads.to_string()]);
    if a.resume {
        cmd.arg("--resume");
    }
    let status = cmd.status().with_context(|| format!("running {} {}", python(), script.display()))?;
    if !status.success() {
        anyhow::bail!("{} failed ({status})", script.display());
    }
    Ok(())
}
