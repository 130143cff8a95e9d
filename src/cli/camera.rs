//! The camera chain's commands: `detect` (the detector on image files), `train-detector`
//! (Ultralytics on a dataset) and `calibrate` (hand-eye and the localization study).
use std::path::PathBuf;

use clap::{Args, ValueEnum};

#[cfg(feature = "torch")]
use beltgrasp::app::calibrate::{calibrate as run_calibration, CalibrateOptions, CalibrateOptionsError, MIN_FIT, MIN_INSTANCES, MIN_POSES};
#[cfg(feature = "torch")]
use beltgrasp::app::detector::{detect_images, train_detector as run_training, DetectorTask, TrainDetectorOptions};
#[cfg(feature = "torch")]
use beltgrasp::localize::Method;

use super::values::{count, image_size, number_in};
#[cfg(feature = "torch")]
use super::{print_json, Context};

#[derive(Debug, Args)]
pub struct DetectArgs {
    /// Ultralytics YOLOv8n-OBB TorchScript export.
    #[arg(long, default_value = "models/detector/detector.torchscript")]
    model: PathBuf,
    /// Confidence threshold (Ultralytics' predict default 0.25).
    #[arg(long, default_value_t = beltgrasp::detect::DEFAULT_CONF, value_parser = unit_f32(true))]
    conf: f32,
    /// NMS ProbIoU threshold (Ultralytics' predict default 0.7).
    #[arg(long, default_value_t = beltgrasp::detect::DEFAULT_IOU, value_parser = unit_f32(false))]
    iou: f32,
    /// PNG or JPEG images.
    #[arg(required = true)]
    images: Vec<PathBuf>,
}

/// A threshold in [0, 1] (`open`: in [0, 1)).
fn unit_f32(open: bool) -> impl Fn(&str) -> Result<f32, String> + Clone + Send + Sync + 'static {
    let f = number_in(0.0, 1.0, open, "");
    move |s: &str| f(s).map(|v| v as f32)
}

/// `--task`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum TaskArg {
    /// yolov8n-obb.yaml on the oriented boxes.
    Obb,
    /// The axis-aligned yolov8n.yaml, for the comparison.
    Detect,
}

#[derive(Debug, Args)]
pub struct TrainDetectorArgs {
    /// A gen-dataset output (data.yaml, detect/data.yaml).
    #[arg(long, default_value = "datasets/beltgrasp-obb")]
    dataset: PathBuf,
    /// Output folder: Ultralytics' run, detector.torchscript, metrics.json.
    #[arg(long, default_value = "runs/detector")]
    out: PathBuf,
    #[arg(long, value_enum, default_value_t = TaskArg::Obb)]
    task: TaskArg,
    /// Input size in px, a multiple of the model's stride 32.
    #[arg(long, default_value_t = 416, value_parser = image_size)]
    imgsz: u32,
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    epochs: u32,
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=4096))]
    batch: u32,
    /// Torch threads for training.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=256))]
    threads: u32,
    /// Continue --out's last checkpoint.
    #[arg(long)]
    resume: bool,
}

/// `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum MethodArg {
    /// A surface fit on the depth point cloud.
    SurfaceFit,
    /// The box's median depth (PAPER.md Eq. 1-2).
    BoxMedian,
}

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Output folder (staged beside it and renamed into place).
    #[arg(long, default_value = "runs/calibration")]
    out: PathBuf,
    /// The detector the localization study runs.
    #[arg(long, default_value = "models/detector/detector.torchscript")]
    detector: PathBuf,
    /// Grasp instances of the localization study (PAPER.md: 200).
    #[arg(long, default_value_t = 200, value_parser = count(8..=1_000_000))]
    instances: usize,
    /// Instances that fit the regression; the rest validate it (PAPER.md: 100).
    #[arg(long, default_value_t = 100, value_parser = count(4..=1_000_000))]
    fit: usize,
    /// Marker poses for the hand-eye calibration.
    #[arg(long, default_value_t = 40, value_parser = count(4..=100_000))]
    poses: usize,
    /// Localization method the calibration is made for; the study reports both.
    #[arg(long, value_enum, default_value_t = MethodArg::SurfaceFit)]
    method: MethodArg,
    /// Cartons at random yaw for the yaw study (0: skip it).
    #[arg(long, default_value_t = 50)]
    yaw_instances: usize,
    /// Replace an existing --out.
    #[arg(long)]
    overwrite: bool,
    /// One JSON line (default: pretty JSON).
    #[arg(long)]
    json: bool,
}

#[cfg(feature = "torch")]
pub fn detect(a: &DetectArgs) -> anyhow::Result<()> {
    detect_images(&a.model, a.conf, a.iou, &a.images, |line| println!("{line}"))
}

#[cfg(feature = "torch")]
pub fn train_detector(cx: &Context, a: &TrainDetectorArgs) -> anyhow::Result<()> {
    let task = match a.task {
        TaskArg::Obb => DetectorTask::Obb,
        TaskArg::Detect => DetectorTask::Detect,
    };
    run_training(&TrainDetectorOptions {
        dataset: a.dataset.clone(),
        out: a.out.clone(),
        task,
        imgsz: a.imgsz,
        epochs: a.epochs,
        batch: a.batch,
        threads: a.threads,
        resume: a.resume,
        seed: cx.seed,
    })
}

#[cfg(feature = "torch")]
pub fn calibrate(cx: &Context, a: &CalibrateArgs) -> anyhow::Result<()> {
    let panda = beltgrasp::app::load_panda(&cx.config)?;
    let frames = (a.instances + a.yaw_instances) as u64;
    let bar = super::progress_bar(frames, "{bar:40} {pos}/{len} study frames  {elapsed} (eta {eta})", a.json);
    let on_frame = || bar.inc(1);
    let opts = CalibrateOptions {
        out: &a.out,
        detector: &a.detector,
        instances: a.instances,
        fit: a.fit,
        poses: a.poses,
        yaw_instances: a.yaw_instances,
        method: match a.method {
            MethodArg::SurfaceFit => Method::SurfaceFit,
            MethodArg::BoxMedian => Method::BoxMedian,
        },
        seed: cx.seed,
        overwrite: a.overwrite,
        on_frame: &on_frame,
    };
    let report = run_calibration(&cx.config, &panda, &opts);
    bar.finish();
    print_json(&report.map_err(in_flag_words)?, a.json)
}

/// Calibration options the app refuses, said in the words of the flags that set them.
#[cfg(feature = "torch")]
fn in_flag_words(e: anyhow::Error) -> anyhow::Error {
    match e.downcast_ref::<CalibrateOptionsError>() {
        Some(CalibrateOptionsError::StudySize { instances, fit }) => {
            anyhow::anyhow!("--instances must be >= {MIN_INSTANCES} and --fit in [{MIN_FIT}, instances), got {instances} and {fit}")
        }
        Some(CalibrateOptionsError::TooFewPoses(poses)) => anyhow::anyhow!("--poses must be at least {MIN_POSES}, got {poses}"),
        Some(CalibrateOptionsError::OutExists(out)) => anyhow::anyhow!("{}: exists (pass --overwrite to replace it)", out.display()),
        None => e,
    }
}

#[cfg(all(test, feature = "torch"))]
mod tests {
    use super::*;

    #[test]
    fn calibration_options_that_cannot_run_are_refused_in_the_flags_words() {
        let e = in_flag_words(CalibrateOptionsError::StudySize { instances: 10, fit: 10 }.into()).to_string();
        assert_eq!(e, "--instances must be >= 8 and --fit in [4, instances), got 10 and 10");
        let e = in_flag_words(CalibrateOptionsError::TooFewPoses(3).into()).to_string();
        assert_eq!(e, "--poses must be at least 4, got 3");
        let e = in_flag_words(CalibrateOptionsError::OutExists(PathBuf::from("runs/cal")).into()).to_string();
        assert_eq!(e, "runs/cal: exists (pass --overwrite to replace it)");
        assert_eq!(in_flag_words(anyhow::anyhow!("other")).to_string(), "other");
    }
}
