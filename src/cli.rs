//! Command-line interface: clap flags parsed into validated, typed options
//! before any work starts. anyhow lives here and in main.rs only.
use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};

use crate::bench::{self, PhysicsBenchOptions};
use crate::config::Config;
use crate::robot::Panda;
use crate::scene::{Cell, ObjectKind, Range};
use crate::task::run_scripted_cycle;
use crate::task::trials::{run_plan, TrialPlan, PAPER_SPEED_BINS};

#[derive(Debug, Parser)]
#[command(name = "beltgrasp", version, about = "Vision-based grasping of moving objects on a conveyor: simulator and trainer")]
pub struct Cli {
    /// TOML configuration (any subset of configs/default.toml; defaults embedded).
    #[arg(long, global = true)]
    pub config: Option<PathBuf>,
    /// Seed of every random choice.
    #[arg(long, global = true, default_value_t = 0)]
    pub seed: u64,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Throughput and memory figures as JSON.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Print the resolved configuration as TOML.
    Config,
    /// One scripted pick-and-place cycle on the moving belt, phase by phase.
    Demo(DemoArgs),
    /// Evaluate a trained policy (`--checkpoint`), or the scripted baseline (`eval scripted`).
    Eval(EvalArgs),
    /// Train PPO on the config's curriculum stage (the main job).
    Train(TrainArgs),
    /// One camera frame: rgb.png, depth.png (16-bit mm), seg.png, seg.json,
    /// camera.json in --out.
    Render(RenderArgs),
    /// Render conveyor scenes and export the augmented YOLO-OBB dataset
    /// (Ultralytics layout, plus a detect tree).
    GenDataset(GenDatasetArgs),
    /// Run the YOLOv8n-OBB detector (TorchScript) on images; one JSON line per image.
    Detect(crate::cli_perception::DetectArgs),
    /// Train the detector with Ultralytics on a gen-dataset output and export TorchScript.
    TrainDetector(crate::cli_perception::TrainDetectorArgs),
    /// Hand-eye calibration and the localization bias regression (PAPER.md Table 1, Figures 4-5).
    Calibrate(crate::cli_perception::CalibrateArgs),
}

#[derive(Debug, Args)]
pub struct GenDatasetArgs {
    /// Source images to render (PAPER.md: 190 -> 570 with 2 augmented copies each).
    #[arg(long, default_value_t = 190)]
    pub sources: usize,
    /// Output folder (written as <out>.tmp-<pid> and renamed into place).
    #[arg(long, default_value = "datasets/beltgrasp-obb")]
    pub out: PathBuf,
    /// Replace an existing dataset at --out.
    #[arg(long)]
    pub overwrite: bool,
    /// Also write N images with their boxes drawn, under preview/.
    #[arg(long, default_value_t = 0)]
    pub preview: usize,
}

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Run name: outputs go to <runs-dir>/<name>/ (default: stage name from the config file, else "default").
    #[arg(long)]
    pub name: Option<String>,
    #[arg(long, default_value = "runs")]
    pub runs_dir: PathBuf,
    /// Continue the run from its latest checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Start from another run's checkpoint (curriculum transfer).
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Override ppo.total_steps.
    #[arg(long)]
    pub total_steps: Option<u64>,
    /// Set [env.perception] to the error model a calibration fitted
    /// (`calibrate --out DIR`): bias and noise per axis, missed frames.
    #[arg(long)]
    pub noise_model: Option<PathBuf>,
    /// With --noise-model: each axis's noise standard deviation is at least this (m). The
    /// study's cylinders understate what cans, other objects and the closing hand cause, and
    /// Stage 1's object never moves in x or z, so without a floor the observation statistics
    /// make a millimetre of error look like tens of sigmas.
    #[arg(long, default_value_t = 0.002)]
    pub noise_floor_m: f64,
}

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct EvalArgs {
    #[command(subcommand)]
    pub command: Option<EvalCommand>,
    /// Checkpoint: a checkpoint folder, a run folder, or its checkpoints/ folder.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Episodes to run.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Belt speed range "a-b" or one speed, m/s (default: the checkpoint's config).
    #[arg(long)]
    pub speed: Option<String>,
    /// Object kind (default: the checkpoint's config).
    #[arg(long)]
    pub object: Option<String>,
    /// Sample actions instead of taking the mean.
    #[arg(long)]
    pub stochastic: bool,
    /// How the policy sees the object: as the checkpoint's config says, the
    /// oracle (truth), the noise model fitted by `calibrate`, or the full
    /// camera -> detector -> localization -> correction pipeline at 20 Hz.
    #[arg(long, value_enum, default_value_t = PerceptionMode::Config)]
    pub perception: PerceptionMode,
    /// Calibration folder or file (`calibrate --out`), for --perception noise|full.
    #[arg(long, default_value = "models/calibration")]
    pub calibration: PathBuf,
    /// Detector for --perception full.
    #[arg(long, default_value = "models/detector/detector.torchscript")]
    pub detector: PathBuf,
    /// Share of the object hidden from the camera by an occluder (--perception full), e.g. 0.2 or 0.5.
    #[arg(long, default_value_t = 0.0)]
    pub occlusion: f64,
    /// Pass the located points through the gated track (perception/track.rs) before the
    /// policy sees them (--perception full).
    #[arg(long)]
    pub track: bool,
    /// Print one JSON line.
    #[arg(long)]
    pub json: bool,
}

/// Perception in evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PerceptionMode {
    Config,
    Oracle,
    Noise,
    Full,
}

/// Which scene `render` draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RenderScene {
    /// The conveyor cell with an episode sampled from [scene] by --seed.
    Cell,
    /// The reference scene of the benchmarks (plane, Panda, belt box, can).
    Reference,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Output folder (created, or its files replaced; written through a
    /// temporary folder and renamed into place).
    #[arg(long)]
    pub out: PathBuf,
    /// The scene to draw.
    #[arg(long, value_enum, default_value_t = RenderScene::Cell)]
    pub scene: RenderScene,
    /// Simulated seconds to run before the frame (the belt carries the
    /// object; the arm holds the ready pose). Rounded to whole steps.
    #[arg(long, default_value_t = 0.0)]
    pub time: f64,
    /// Apply the depth noise model (as render.depth_noise.enabled = true);
    /// its RNG is seeded from --seed.
    #[arg(long)]
    pub noise: bool,
    /// llvmpipe rasterizer threads: sets LP_NUM_THREADS before the context
    /// is created (default: the environment's, else one per core).
    #[arg(long)]
    pub lp_threads: Option<u32>,
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Object kind: can, carton, apple, prism or cylinder (default: the config's).
    #[arg(long)]
    pub object: Option<String>,
    /// Belt speed in m/s (default: sampled from the config's range).
    #[arg(long, allow_negative_numbers = true)]
    pub speed: Option<f64>,
    /// Print the report as JSON after the phases.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// The scripted approach + grasp-lift-place over objects and the speed
    /// bins of PAPER.md Table 4.
    Scripted(ScriptedArgs),
}

#[derive(Debug, Args)]
pub struct ScriptedArgs {
    /// Objects (comma-separated; default can,carton,apple,prism).
    #[arg(long, default_value = "can,carton,apple,prism")]
    pub objects: String,
    /// Trials per object and speed bin.
    #[arg(long, default_value_t = 100)]
    pub trials: usize,
    /// Speed bins: "paper" (Table 4's eight) or one fixed speed in m/s.
    #[arg(long, default_value = "paper")]
    pub speeds: String,
    /// Carton yaw range in degrees, "min,max" (PAPER.md study: 0,20).
    #[arg(long, default_value = "0,20")]
    pub carton_yaw: String,
    /// Worker threads (default: available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON line instead of the table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Steps per second of the reference scene.
    Physics(PhysicsArgs),
    /// Resident memory across many worlds and a long run with contacts.
    Memory(MemoryArgs),
    /// Vectorized environment steps per second with random actions.
    Env(EnvBenchArgs),
    /// Training throughput: env steps per second including PPO updates.
    Ppo(PpoBenchArgs),
    /// Milliseconds per camera frame of the reference scene (RGB + depth +
    /// segmentation read back).
    Render(RenderBenchArgs),
    /// The default dataset (190 sources -> 570 images) rendered, augmented
    /// and exported into a temporary folder: seconds and images per second.
    Dataset(DatasetBenchArgs),
    /// Per-frame latency of the camera loop: render, detector (pre-processing,
    /// inference, NMS), localization, policy decision.
    Perception(crate::cli_perception::PerceptionBenchArgs),
}

#[derive(Debug, Args)]
pub struct DatasetBenchArgs {
    #[arg(long)]
    pub json: bool,
    /// Source images (default 190: the paper's 570-image dataset).
    #[arg(long, default_value_t = 190)]
    pub sources: usize,
}

#[derive(Debug, Args)]
pub struct EnvBenchArgs {
    #[arg(long)]
    pub json: bool,
    #[arg(long, default_value_t = 16)]
    pub envs: usize,
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Vector steps to time (each steps every env once).
    #[arg(long, default_value_t = 500)]
    pub steps: usize,
    /// Physics steps per action (default: the config's env.substeps).
    #[arg(long)]
    pub substeps: Option<u32>,
}

#[derive(Debug, Args)]
pub struct PpoBenchArgs {
    #[arg(long)]
    pub json: bool,
    #[arg(long, default_value_t = 16)]
    pub envs: usize,
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// PPO updates to time (each 2048 env steps by default).
    #[arg(long, default_value_t = 5)]
    pub updates: u64,
    /// Physics steps per action (default: the config's env.substeps).
    #[arg(long)]
    pub substeps: Option<u32>,
}

#[derive(Debug, Args)]
pub struct RenderBenchArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub json: bool,
    /// Timed frames (the median is reported).
    #[arg(long, default_value_t = 20)]
    pub frames: usize,
    /// Untimed frames first.
    #[arg(long, default_value_t = 3)]
    pub warmup: usize,
    /// Renderers drawing at once, one per thread (each its own world and
    /// context; llvmpipe's rasterizer threads are shared by the process).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// llvmpipe rasterizer threads: sets LP_NUM_THREADS before the context
    /// is created (default: the environment's, else one per core).
    #[arg(long)]
    pub lp_threads: Option<u32>,
}

#[derive(Debug, Args)]
pub struct PhysicsArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub json: bool,
    /// Independent worlds stepped in parallel, one per thread.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Timed runs (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Steps per timed run.
    #[arg(long, default_value_t = 5000)]
    pub steps: usize,
    /// Untimed warm-up steps.
    #[arg(long, default_value_t = 1000)]
    pub warmup: usize,
    /// Send motor commands once before timing instead of before every step.
    #[arg(long)]
    pub hold_once: bool,
}

#[derive(Debug, Args)]
pub struct MemoryArgs {
    #[arg(long)]
    pub json: bool,
    /// Worlds to create and drop.
    #[arg(long, default_value_t = 10_000)]
    pub worlds: usize,
    /// Steps of one world afterwards.
    #[arg(long, default_value_t = 1_000_000)]
    pub steps: usize,
}

fn load_config(path: Option<&PathBuf>) -> anyhow::Result<Config> {
    Ok(match path {
        Some(p) => Config::load(p)?,
        None => Config::embedded(),
    })
}

pub(crate) fn load_panda(config: &Config) -> anyhow::Result<Panda> {
    let path = config.assets.panda_urdf_path();
    Panda::load(&path)
        .with_context(|| format!("loading the Panda (run tools/setup.sh to install the assets; assets.panda_urdf = {})", path.display()))
}

pub(crate) fn print_json<T: serde::Serialize>(value: &T, one_line: bool) -> anyhow::Result<()> {
    let text = if one_line { serde_json::to_string(value)? } else { serde_json::to_string_pretty(value)? };
    println!("{text}");
    Ok(())
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let config = load_config(cli.config.as_ref())?;
    match cli.command {
        Command::Config => {
            print!("{}", config.to_toml());
            Ok(())
        }
        Command::Bench(BenchCommand::Physics(a)) => {
            if a.threads == 0 || a.threads > 256 {
                anyhow::bail!("--threads must be in 1..=256, got {}", a.threads);
            }
            if a.runs == 0 || a.steps == 0 {
                anyhow::bail!("--runs and --steps must be at least 1");
            }
            let panda = load_panda(&config)?;
            let opts = PhysicsBenchOptions {
                threads: a.threads,
                runs: a.runs,
                steps_per_run: a.steps,
                warmup_steps: a.warmup,
                control_every_step: !a.hold_once,
                params: config.physics.clone(),
            };
            let report = bench::physics(&panda, &opts)?;
            print_json(&report, a.json)
        }
        Command::Demo(a) => demo(&config, cli.seed, &a),
        Command::Eval(EvalArgs { command: Some(EvalCommand::Scripted(a)), .. }) => eval_scripted(&config, cli.seed, &a),
        Command::Eval(a) => crate::cli_train::eval_policy(&config, cli.seed, &a),
        Command::Train(a) => crate::cli_train::train(&config, cli.config.as_deref(), cli.seed, &a),
        Command::Bench(BenchCommand::Env(a)) => crate::cli_train::bench_env(&config, cli.seed, &a),
        Command::Bench(BenchCommand::Ppo(a)) => crate::cli_train::bench_ppo(&config, cli.seed, &a),
        Command::Bench(BenchCommand::Memory(a)) => {
            let panda = load_panda(&config)?;
            let report = bench::memory(&panda, &config.physics, a.worlds, a.steps)?;
            print_json(&report, a.json)
        }
        Command::Bench(BenchCommand::Render(a)) => {
            if a.frames == 0 || a.frames > 10_000 {
                anyhow::bail!("--frames must be in 1..=10000, got {}", a.frames);
            }
            set_lp_threads(a.lp_threads)?;
            let panda = load_panda(&config)?;
            if a.threads == 0 || a.threads > 64 {
                anyhow::bail!("--threads must be in 1..=64, got {}", a.threads);
            }
            let opts =
                bench::RenderBenchOptions { frames: a.frames, warmup_frames: a.warmup, threads: a.threads, render: config.render.clone() };
            let report = bench::render(&panda, &config.physics, &opts)?;
            print_json(&report, a.json)
        }
        Command::Render(a) => render(&config, cli.seed, &a),
        Command::Bench(BenchCommand::Dataset(a)) => {
            if a.sources == 0 {
                anyhow::bail!("--sources must be at least 1");
            }
            let panda = load_panda(&config)?;
            let dir = std::env::temp_dir().join(format!("beltgrasp-bench-dataset-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            let opts = crate::gen_dataset::GenOptions { sources: a.sources, out: &dir, overwrite: true, preview: 0, seed: cli.seed };
            let t = std::time::Instant::now();
            let report = crate::gen_dataset::generate(&config, &panda, &opts)?;
            let secs = t.elapsed().as_secs_f64();
            let _ = std::fs::remove_dir_all(&dir);
            let images = report.images.train + report.images.val + report.images.test;
            let out = serde_json::json!({
                "bench": "dataset", "sources": a.sources, "images": images, "seconds": secs,
                "images_per_s": images as f64 / secs, "width": config.render.width_px, "height": config.render.height_px,
                "threads": rayon::current_num_threads(), "git_rev": env!("BELTGRASP_GIT_REV"),
            });
            print_json(&out, a.json)
        }
        Command::Detect(a) => crate::cli_perception::detect(&a),
        Command::Bench(BenchCommand::Perception(a)) => crate::cli_perception::bench_perception(&config, cli.seed, &a),
        Command::Calibrate(a) => crate::cli_perception::calibrate(&config, cli.seed, &a),
        Command::TrainDetector(a) => crate::cli_perception::train_detector(cli.seed, &a),
        Command::GenDataset(a) => {
            if a.sources == 0 {
                anyhow::bail!("--sources must be at least 1");
            }
            let panda = load_panda(&config)?;
            let opts = crate::gen_dataset::GenOptions {
                sources: a.sources,
                out: &a.out,
                overwrite: a.overwrite,
                preview: a.preview,
                seed: cli.seed,
            };
            let report = crate::gen_dataset::generate(&config, &panda, &opts)?;
            print_json(&report, true)
        }
    }
}

/// Sets LP_NUM_THREADS for the contexts this process will create. Called
/// before any context exists and before any thread is spawned (llvmpipe
/// reads the variable when it creates its screen).
fn set_lp_threads(n: Option<u32>) -> anyhow::Result<()> {
    if let Some(n) = n {
        if n > 32 {
            anyhow::bail!("--lp-threads must be in 0..=32 (llvmpipe's limit), got {n}");
        }
        std::env::set_var("LP_NUM_THREADS", n.to_string());
    }
    Ok(())
}

fn render(config: &Config, seed: u64, a: &RenderArgs) -> anyhow::Result<()> {
    use crate::render::{cell_scene, reference_scene, ContextOptions, Frame, Renderer, RobotVisuals};
    use rand::SeedableRng;
    if !(a.time >= 0.0 && a.time <= 600.0) {
        anyhow::bail!("--time must be in [0, 600] s, got {}", a.time);
    }
    set_lp_threads(a.lp_threads)?;
    let panda = load_panda(config)?;
    let visuals = RobotVisuals::load(&panda.model, config.render.robot_simplify_error_m).context("loading the Panda's visual meshes")?;
    let camera = config.render.camera()?;
    let mut renderer = Renderer::new(camera, config.render.lighting.clone(), config.render.background_rgb, &ContextOptions::default())?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut frame = Frame::default();
    let steps = (a.time / config.physics.dt_s).round() as u64;
    let (spec, scene_json) = match a.scene {
        RenderScene::Cell => {
            let episode = config.scene.sample(&mut rng);
            let mut cell = Cell::new(&panda, &config.physics)?;
            cell.reset(&episode)?;
            for _ in 0..steps {
                cell.step()?;
            }
            cell.world.forward_kinematics(cell.panda.spawned.handle)?;
            let spec = cell_scene(&cell, &visuals)?;
            renderer.set_scene(&spec)?;
            renderer.render(&cell.world, cell.conveyor.travel_m(), &mut frame)?;
            let json = serde_json::json!({
                "scene": "cell", "seed": seed, "time_s": cell.time_s(), "episode": episode,
                "object_state": cell.object_state()?,
            });
            (spec, json)
        }
        RenderScene::Reference => {
            let (mut world, scene) = crate::scene::ReferenceScene::new_world(&panda, &config.physics)?;
            for _ in 0..steps {
                scene.hold_ready(&mut world)?;
                world.step()?;
            }
            world.forward_kinematics(scene.panda.spawned.handle)?;
            let spec = reference_scene(&scene, &visuals)?;
            renderer.set_scene(&spec)?;
            renderer.render(&world, 0.0, &mut frame)?;
            (spec, serde_json::json!({"scene": "reference", "seed": seed, "time_s": world.time_s()}))
        }
    };
    let mut noise = config.render.depth_noise.clone();
    noise.enabled |= a.noise;
    crate::render::noise::apply_depth_noise(
        &mut frame.depth_m,
        frame.width as usize,
        frame.height as usize,
        &camera.intrinsics,
        &noise,
        &mut rng,
    );
    let legend = spec.legend()?;
    let extra = [("scene.json", serde_json::to_vec_pretty(&scene_json)?), ("config.toml", config.to_toml().into_bytes())];
    let files = crate::render::output::write_frame_dir(&a.out, &frame, &camera, config.render.frame_rate_hz, &legend, &extra)?;
    println!(
        "{} x {} px, {} triangles, {} segmentation ids -> {}",
        frame.width,
        frame.height,
        renderer.triangles(),
        legend.len(),
        a.out.display()
    );
    for f in files {
        println!("  {}", f.display());
    }
    Ok(())
}

pub(crate) fn parse_object(name: &str) -> anyhow::Result<ObjectKind> {
    ObjectKind::from_name(name.trim())
        .ok_or_else(|| anyhow::anyhow!("unknown object {name:?}: expected one of can, carton, apple, prism, cylinder"))
}

fn demo(config: &Config, seed: u64, a: &DemoArgs) -> anyhow::Result<()> {
    use rand::SeedableRng;
    let mut scene = config.scene.clone();
    if let Some(name) = &a.object {
        scene.objects = vec![parse_object(name)?];
    }
    if let Some(v) = a.speed {
        scene.speed_mps = Range::fixed(v);
    }
    scene.validate().map_err(|e| anyhow::anyhow!("--speed/--object: {e}"))?;
    let panda = load_panda(config)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let episode = scene.sample(&mut rng);
    let mut cell = Cell::new(&panda, &config.physics)?;
    cell.reset(&episode)?;
    println!(
        "episode: {} at {:.3} m/s, spawned {:.3} m along / {:.3} m across the belt, yaw {:.1} deg (seed {seed})",
        episode.object.kind,
        episode.speed_mps,
        episode.along_m,
        episode.lateral_m,
        episode.yaw_rad.to_degrees()
    );
    let wall = std::time::Instant::now();
    let mut last: Option<(crate::task::Phase, f64)> = None;
    let report = run_scripted_cycle(&panda, &mut cell, &config.pick_place, |ev| {
        if let Some((phase, start)) = last {
            println!("  {:<8} {:6.3} s -> {:6.3} s  ({:.3} s)", phase.name(), start, ev.time_s, ev.time_s - start);
        }
        last = Some((ev.phase, ev.time_s));
    })?;
    if let Some((phase, start)) = last {
        let end = report.phases[0].time_s + report.duration_s;
        println!("  {:<8} {:6.3} s -> {:6.3} s  ({:.3} s)", phase.name(), start, end, end - start);
    }
    println!(
        "simulated {:.2} s in {:.2} s of wall time; reached the zone: {}",
        report.duration_s,
        wall.elapsed().as_secs_f64(),
        report.reached_s.map(|t| format!("at {t:.3} s")).unwrap_or_else(|| "no".into())
    );
    if let Some(reason) = &report.miss_reason {
        println!("reason: {}", serde_json::to_string(reason)?);
    }
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    }
    println!("{}", report.outcome.name());
    Ok(())
}

fn eval_scripted(config: &Config, seed: u64, a: &ScriptedArgs) -> anyhow::Result<()> {
    let objects = a.objects.split(',').map(parse_object).collect::<anyhow::Result<Vec<_>>>()?;
    let speed_bins = if a.speeds == "paper" {
        PAPER_SPEED_BINS.to_vec()
    } else {
        let v: f64 = a.speeds.parse().map_err(|_| anyhow::anyhow!("--speeds: expected \"paper\" or a speed in m/s, got {:?}", a.speeds))?;
        if !(0.0..=crate::scene::config::MAX_SPEED_MPS).contains(&v) {
            anyhow::bail!("--speeds: {v} m/s is outside [0, {}]", crate::scene::config::MAX_SPEED_MPS);
        }
        vec![(v, v)]
    };
    let yaw: Vec<f64> = a
        .carton_yaw
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("--carton-yaw: expected \"min,max\" in degrees, got {:?}", a.carton_yaw))?;
    if yaw.len() != 2 || yaw[0] > yaw[1] {
        anyhow::bail!("--carton-yaw: expected \"min,max\" with min <= max, got {:?}", a.carton_yaw);
    }
    if a.trials == 0 {
        anyhow::bail!("--trials must be at least 1");
    }
    let panda = load_panda(config)?;
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let plan = TrialPlan {
        objects,
        speed_bins,
        trials_per_cell: a.trials,
        seed,
        threads,
        scene: config.scene.clone(),
        carton_yaw_deg: Range::new(yaw[0], yaw[1]),
        params: config.pick_place,
        physics: config.physics.clone(),
    };
    let total = (plan.objects.len() * plan.speed_bins.len() * plan.trials_per_cell) as u64;
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} trials  {elapsed} (eta {eta})").expect("template"));
    if a.json {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let wall = std::time::Instant::now();
    let table = run_plan(&panda, &plan, &|| bar.inc(1))?;
    bar.finish_and_clear();
    if a.json {
        let out = serde_json::json!({
            "eval": "scripted", "seed": seed, "threads": threads, "trials_per_cell": plan.trials_per_cell,
            "wall_s": wall.elapsed().as_secs_f64(), "cells": table,
        });
        println!("{out}");
        return Ok(());
    }
    println!("scripted approach + grasp-lift-place, {} trials per cell, seed {seed}", plan.trials_per_cell);
    println!(
        "{:<8} {:>11} {:>8} {:>7} {:>8} {:>7} {:>8} {:>9}",
        "object", "speed m/s", "success", "placed", "dropped", "missed", "reached", "paper(RL)"
    );
    for c in &table {
        println!(
            "{:<8} {:>5.2}-{:<5.2} {:>7.1}% {:>7} {:>8} {:>7} {:>8} {:>9}",
            c.object.name(),
            c.speed_min_mps,
            c.speed_max_mps,
            c.success_pct,
            c.placed,
            c.dropped,
            c.missed,
            c.reached,
            c.paper_pct.map(|p| format!("{p:.0}%")).unwrap_or_else(|| "-".into())
        );
    }
    println!("wall time {:.1} s on {threads} threads", wall.elapsed().as_secs_f64());
    Ok(())
}
