//! The camera chain's commands: `detect` (the detector on image files), `train-detector`
//! (Ultralytics on a dataset) and `calibrate` (hand-eye and the localization study).
//! Their flags; the handlers, which need libtorch, are in torch.rs.
use std::path::PathBuf;

use clap::{Args, ValueEnum};

use super::pipeline::DEFAULT_DETECTOR;
use super::values::{count, image_size, number_in};

#[derive(Debug, Args)]
pub struct DetectArgs {
    /// The detector: an Ultralytics YOLOv8n-OBB TorchScript export (`--model`, its old name,
    /// still works).
    #[arg(long, alias = "model", value_name = "PATH", default_value = DEFAULT_DETECTOR)]
    pub(super) detector: PathBuf,
    /// Confidence threshold (Ultralytics' predict default 0.25).
    #[arg(long, default_value_t = beltgrasp::detect::DEFAULT_CONF, value_parser = unit_f32(true))]
    pub(super) conf: f32,
    /// NMS ProbIoU threshold (Ultralytics' predict default 0.7).
    #[arg(long, default_value_t = beltgrasp::detect::DEFAULT_IOU, value_parser = unit_f32(false))]
    pub(super) iou: f32,
    /// One JSON document on stdout, the list of every image's detections, in place of one
    /// JSON line per image (JSON Lines).
    #[arg(long)]
    pub(super) json: bool,
    /// PNG or JPEG images.
    #[arg(required = true)]
    pub(super) images: Vec<PathBuf>,
}

/// A threshold in [0, 1] (`open`: in [0, 1)).
fn unit_f32(open: bool) -> impl Fn(&str) -> Result<f32, String> + Clone + Send + Sync + 'static {
    let f = number_in(0.0, 1.0, open, "");
    move |s: &str| f(s).map(|v| v as f32)
}

/// `--task`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(super) enum TaskArg {
    /// yolov8n-obb.yaml on the oriented boxes.
    Obb,
    /// The axis-aligned yolov8n.yaml, for the comparison.
    Detect,
}

#[derive(Debug, Args)]
pub struct TrainDetectorArgs {
    /// A gen-dataset output (data.yaml, detect/data.yaml).
    #[arg(long, default_value = "datasets/beltgrasp-obb")]
    pub(super) dataset: PathBuf,
    /// Output folder: Ultralytics' run, detector.torchscript, metrics.json.
    #[arg(long, default_value = "runs/detector")]
    pub(super) out: PathBuf,
    /// The detector to train: oriented boxes (the reference system's) or axis-aligned ones.
    #[arg(long, value_enum, default_value_t = TaskArg::Obb)]
    pub(super) task: TaskArg,
    /// Input size in px, a multiple of the model's stride 32.
    #[arg(long, default_value_t = 416, value_parser = image_size)]
    pub(super) imgsz: u32,
    /// Training epochs.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub(super) epochs: u32,
    /// Images per training batch.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub(super) batch: u32,
    /// Torch threads for training.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub(super) threads: u32,
    /// Continue --out's last checkpoint.
    #[arg(long)]
    pub(super) resume: bool,
}

/// `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(super) enum MethodArg {
    /// A surface fit on the depth point cloud.
    SurfaceFit,
    /// The box's median depth (the paper's Eq. 1-2).
    BoxMedian,
}

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Output folder (staged beside it and renamed into place).
    #[arg(long, default_value = "runs/calibration")]
    pub(super) out: PathBuf,
    /// The detector the localization study runs.
    #[arg(long, value_name = "PATH", default_value = DEFAULT_DETECTOR)]
    pub(super) detector: PathBuf,
    /// Grasp instances of the localization study (the paper: 200).
    #[arg(long, default_value_t = 200, value_parser = count(8..=1_000_000))]
    pub(super) instances: usize,
    /// Instances that fit the regression; the rest validate it (the paper: 100).
    #[arg(long, default_value_t = 100, value_parser = count(4..=1_000_000))]
    pub(super) fit: usize,
    /// Marker poses for the hand-eye calibration.
    #[arg(long, default_value_t = 40, value_parser = count(4..=100_000))]
    pub(super) poses: usize,
    /// Localization method the calibration is made for; the study reports both.
    #[arg(long, value_enum, default_value_t = MethodArg::SurfaceFit)]
    pub(super) method: MethodArg,
    /// Cartons at random yaw for the yaw study (0: skip it).
    #[arg(long, default_value_t = 50)]
    pub(super) yaw_instances: usize,
    /// Replace an existing --out.
    #[arg(long)]
    pub(super) overwrite: bool,
    /// One JSON line (default: pretty JSON).
    #[arg(long)]
    pub(super) json: bool,
}
