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

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Output folder (written as <out>.tmp-<pid> and renamed into place).
    #[arg(long, default_value = "runs/calibration")]
    pub out: PathBuf,
    /// The detector the localization study runs.
    #[arg(long, default_value = "models/detector/detector.torchscript")]
    pub detector: PathBuf,
    /// Grasp instances of the localization study (PAPER.md: 200).
    #[arg(long, default_value_t = 200)]
    pub instances: usize,
    /// Instances that fit the regression; the rest validate it (PAPER.md: 100).
    #[arg(long, default_value_t = 100)]
    pub fit: usize,
    /// Marker poses for the hand-eye calibration.
    #[arg(long, default_value_t = 40)]
    pub poses: usize,
    /// Localization method the calibration is made for: surface-fit (depth
    /// point cloud) or box-median (PAPER.md Eq. 1-2); the study reports both.
    #[arg(long, default_value = "surface-fit", value_parser = ["surface-fit", "box-median"])]
    pub method: String,
    /// Cartons at random yaw for the yaw study (0: skip it).
    #[arg(long, default_value_t = 50)]
    pub yaw_instances: usize,
    /// Replace an existing --out.
    #[arg(long)]
    pub overwrite: bool,
    /// One JSON line (default: pretty JSON).
    #[arg(long)]
    pub json: bool,
}

pub fn calibrate(config: &crate::config::Config, seed: u64, a: &CalibrateArgs) -> anyhow::Result<()> {
    let panda = crate::cli::load_panda(config)?;
    let opts = crate::calibrate::CalibrateOptions {
        out: &a.out,
        detector: &a.detector,
        instances: a.instances,
        fit: a.fit,
        poses: a.poses,
        yaw_instances: a.yaw_instances,
        method: if a.method == "box-median" { crate::perception::Method::BoxMedian } else { crate::perception::Method::SurfaceFit },
        seed,
        overwrite: a.overwrite,
    };
    let report = crate::calibrate::calibrate(config, &panda, &opts)?;
    crate::cli::print_json(&report, a.json)
}

#[derive(Debug, Args)]
pub struct PerceptionBenchArgs {
    #[arg(long)]
    pub json: bool,
    /// Frames measured (after 5 warm-up frames).
    #[arg(long, default_value_t = 60)]
    pub frames: usize,
    #[arg(long, default_value = "models/detector/detector.torchscript")]
    pub detector: PathBuf,
    #[arg(long, default_value = "models/calibration")]
    pub calibration: PathBuf,
    /// The policy whose decision is timed.
    #[arg(long, default_value = "models/stage1")]
    pub checkpoint: PathBuf,
    /// Torch intra-op threads for the detector (default: torch's own choice).
    #[arg(long)]
    pub torch_threads: Option<i32>,
}

/// Median and mean of a series (ms).
fn summary(v: &mut [f64]) -> serde_json::Value {
    v.sort_by(f64::total_cmp);
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    serde_json::json!({"median": v.get(v.len() / 2).copied().unwrap_or(0.0), "mean": mean})
}

/// `bench perception`: per-frame latency of each stage of the camera loop.
pub fn bench_perception(config: &crate::config::Config, seed: u64, a: &PerceptionBenchArgs) -> anyhow::Result<()> {
    use crate::perception::Calibration;
    use crate::render::{cell_scene, ContextOptions, Frame, Renderer, RobotVisuals};
    use rand::SeedableRng;
    use std::time::Instant;
    if a.frames == 0 {
        anyhow::bail!("--frames must be at least 1");
    }
    if let Some(t) = a.torch_threads {
        if t < 1 {
            anyhow::bail!("--torch-threads must be at least 1");
        }
        tch::set_num_threads(t);
    }
    let panda = crate::cli::load_panda(config)?;
    let cal = Calibration::load(&a.calibration)?;
    let mut det = Detector::load(&a.detector, &DETECTOR_LABELS)?;
    let (agent, rms, state, _) = crate::rl::load_policy(&a.checkpoint)?;
    let clip_obs = crate::config::Config::parse(&a.checkpoint, &state.config_toml)?.ppo.clip_obs;
    let localizer = cal.localizer();
    let visuals = RobotVisuals::load(&panda.model, config.render.robot_simplify_error_m)?;
    let mut renderer =
        Renderer::new(config.render.camera()?, config.render.lighting.clone(), config.render.background_rgb, &ContextOptions::default())?;
    let mut cell = crate::scene::Cell::new(&panda, &config.physics)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let episode = config.scene.sample(&mut rng);
    cell.reset(&episode)?;
    renderer.set_scene(&cell_scene(&cell, &visuals)?)?;
    let mut frame = Frame::default();
    let steps_per_frame = ((1.0 / config.render.frame_rate_hz) / config.physics.dt_s).round().max(1.0) as usize;
    let (mut render, mut pre, mut inf, mut post, mut loc, mut policy, mut cycle) = (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut detected = 0;
    for k in 0..a.frames + 5 {
        for _ in 0..steps_per_frame {
            cell.step()?;
        }
        cell.world.forward_kinematics(cell.panda.spawned.handle)?;
        let t0 = Instant::now();
        renderer.render(&cell.world, cell.conveyor.travel_m(), &mut frame)?;
        let t1 = Instant::now();
        let dets = det.detect(&frame.rgb, frame.width, frame.height)?;
        let t2 = Instant::now();
        let l = dets.first().and_then(|d| localizer.localize(d, true, &frame.depth_m)).map(|l| cal.correction.apply(&l.robot_point));
        let t3 = Instant::now();
        let mut obs = [0.0f32; crate::env::OBS_DIM];
        if let Some(p) = l {
            (obs[11], obs[12], obs[13]) = (p.x as f32, p.y as f32, p.z as f32);
        }
        let act = crate::rl::policy_action(&agent, rms.as_ref(), clip_obs, &obs);
        let t4 = Instant::now();
        std::hint::black_box(act);
        if k < 5 {
            continue;
        }
        detected += l.is_some() as usize;
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        render.push(ms(t0, t1));
        pre.push(det.last_timing.preprocess_ms);
        inf.push(det.last_timing.inference_ms);
        post.push(det.last_timing.postprocess_ms);
        loc.push(ms(t2, t3));
        policy.push(ms(t3, t4));
        cycle.push(ms(t0, t4));
    }
    let mut detector: Vec<f64> = pre.iter().zip(&inf).zip(&post).map(|((a, b), c)| a + b + c).collect();
    let out = serde_json::json!({
        "bench": "perception", "frames": a.frames, "detected_frames": detected,
        "width": frame.width, "height": frame.height, "detector_imgsz": det.imgsz,
        "render_ms": summary(&mut render),
        "detector_ms": summary(&mut detector),
        "detector_preprocess_ms": summary(&mut pre), "detector_inference_ms": summary(&mut inf), "detector_nms_ms": summary(&mut post),
        "localization_ms": summary(&mut loc), "policy_ms": summary(&mut policy), "cycle_ms": summary(&mut cycle),
        "paper": {"detector_ms": 35.0, "policy_ms": 2.0, "cycle_ms": 90.0, "hardware": "i7-11800H + RTX 3060 laptop"},
        "torch_threads": tch::get_num_threads(), "cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "git_rev": env!("BELTGRASP_GIT_REV"),
    });
    crate::cli::print_json(&out, a.json)
}
