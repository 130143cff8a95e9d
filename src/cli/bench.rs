//! `beltgrasp bench ...`: every throughput figure as JSON.
use std::path::PathBuf;

use clap::{Args, Subcommand};

use beltgrasp::app::{self, bench};

use super::pipeline::DEFAULT_DETECTOR;
use super::values::count;
use super::{print_json, set_lp_threads, Context};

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
    /// SAC's, TD3's and DDPG's training throughput once they learn (env and gradient steps per second).
    Offpolicy(OffPolicyBenchArgs),
    /// Milliseconds per camera frame of the reference scene (RGB + depth +
    /// segmentation read back).
    Render(RenderBenchArgs),
    /// The default dataset (190 sources -> 570 images) rendered, augmented
    /// and exported into a temporary folder: seconds and images per second.
    Dataset(DatasetBenchArgs),
    /// Per-frame latency of the camera loop: render, detector (pre-processing,
    /// inference, NMS), localization, policy decision.
    Perception(PerceptionBenchArgs),
    /// Random actions in many envs on all cores for millions of steps:
    /// resident memory, resets, physics blow-ups, throughput.
    Soak(SoakArgs),
    /// Wall-clock time and peak resident memory of a whole command (default
    /// `config`) from spawn to exit, for this binary and its torch build
    /// beside it (or the --binary files), interleaved run by run.
    Startup(StartupArgs),
}

#[derive(Debug, Args)]
pub struct StartupArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub(super) json: bool,
    /// Runs of each binary.
    #[arg(long, default_value_t = 5, value_parser = count(1..=1000))]
    pub(super) runs: usize,
    /// A binary to measure (repeatable; default: this one, and beltgrasp-torch beside it if there).
    #[arg(long = "binary")]
    pub(super) binaries: Vec<PathBuf>,
    /// Run the command once and report it (what each run of the bench spawns).
    #[arg(long, hide = true, value_name = "BINARY")]
    pub(super) probe: Option<PathBuf>,
    /// The command line to run after the binary (default: config).
    #[arg(last = true)]
    pub(super) args: Vec<String>,
}

#[derive(Debug, Args)]
pub struct SoakArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub(super) json: bool,
    /// Env steps in all.
    #[arg(long, default_value_t = 10_000_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub(super) steps: u64,
    /// Env steps before the first memory reading and the timing, fewer than --steps (default: a tenth of them).
    #[arg(long)]
    pub(super) warmup_steps: Option<u64>,
    /// Envs stepped at once.
    #[arg(long, default_value_t = 16, value_parser = count(1..=1024))]
    pub(super) envs: usize,
    /// Worker threads (default: available cores).
    #[arg(long, value_parser = count(1..=256))]
    pub(super) threads: Option<usize>,
}

#[derive(Debug, Args)]
pub struct PhysicsArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub(super) json: bool,
    /// Independent worlds stepped in parallel, one per thread.
    #[arg(long, default_value_t = 1, value_parser = count(1..=256))]
    pub(super) threads: usize,
    /// Timed runs (the median is reported).
    #[arg(long, default_value_t = 5, value_parser = count(1..=10_000))]
    pub(super) runs: usize,
    /// Steps per timed run.
    #[arg(long, default_value_t = 5000, value_parser = count(1..=100_000_000))]
    pub(super) steps: usize,
    /// Untimed warm-up steps.
    #[arg(long, default_value_t = 1000)]
    pub(super) warmup: usize,
    /// Send motor commands once before timing instead of before every step.
    #[arg(long)]
    pub(super) hold_once: bool,
}

#[derive(Debug, Args)]
pub struct MemoryArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub(super) json: bool,
    /// Worlds to create and drop.
    #[arg(long, default_value_t = 10_000)]
    pub(super) worlds: usize,
    /// Steps of one world afterwards.
    #[arg(long, default_value_t = 1_000_000)]
    pub(super) steps: usize,
}

/// The vectorized env `bench env` and `bench ppo` step.
#[derive(Debug, Args)]
pub struct VecEnvArgs {
    /// Envs in the vectorized env.
    #[arg(long, default_value_t = 16, value_parser = count(1..=1024))]
    pub(super) envs: usize,
    /// Worker threads stepping them.
    #[arg(long, default_value_t = 2, value_parser = count(1..=256))]
    pub(super) threads: usize,
    /// Physics steps per action (default: the config's env.substeps).
    #[arg(long)]
    pub(super) substeps: Option<u32>,
}

#[derive(Debug, Args)]
pub struct EnvBenchArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub(super) json: bool,
    #[command(flatten)]
    pub(super) vec: VecEnvArgs,
    /// Vector steps to time (each steps every env once).
    #[arg(long, default_value_t = 500, value_parser = count(1..=100_000_000))]
    pub(super) steps: usize,
}

#[derive(Debug, Args)]
pub struct PpoBenchArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub(super) json: bool,
    #[command(flatten)]
    pub(super) vec: VecEnvArgs,
    /// PPO updates (each 2048 env steps by default); the first is an untimed warm-up.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(2..=100_000))]
    pub(super) updates: u64,
}

#[derive(Debug, Args)]
pub struct OffPolicyBenchArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub(super) json: bool,
    /// The learners, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "sac,td3,ddpg")]
    pub(super) algos: Vec<beltgrasp::rl::Algo>,
    /// Env steps timed once learning runs.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    pub(super) steps: u64,
    /// Random env steps before learning starts (untimed).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    pub(super) warmup: u64,
    /// Envs stepped side by side.
    #[arg(long, default_value_t = 1, value_parser = count(1..=1024))]
    pub(super) envs: usize,
    /// Env worker threads and torch's intra-op threads.
    #[arg(long, default_value_t = 1, value_parser = count(1..=256))]
    pub(super) threads: usize,
    /// Gradient steps per env step (default: the config's offpolicy.replay_ratio).
    #[arg(long)]
    pub(super) replay_ratio: Option<f64>,
}

#[derive(Debug, Args)]
pub struct RenderBenchArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub(super) json: bool,
    /// Timed frames (the median is reported).
    #[arg(long, default_value_t = 20, value_parser = count(1..=10_000))]
    pub(super) frames: usize,
    /// Untimed frames first.
    #[arg(long, default_value_t = 3)]
    pub(super) warmup: usize,
    /// Renderers drawing at once, one per thread (each its own world and
    /// context; llvmpipe's rasterizer threads are shared by the process).
    #[arg(long, default_value_t = 1, value_parser = count(1..=64))]
    pub(super) threads: usize,
    /// llvmpipe rasterizer threads: sets LP_NUM_THREADS before the context
    /// is created (default: the environment's, else one per core).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=32))]
    pub(super) lp_threads: Option<u32>,
}

#[derive(Debug, Args)]
pub struct DatasetBenchArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub(super) json: bool,
    /// Source images (default 190: the paper's 570-image dataset).
    #[arg(long, default_value_t = 190, value_parser = count(1..=1_000_000))]
    pub(super) sources: usize,
}

#[derive(Debug, Args)]
pub struct PerceptionBenchArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    pub(super) json: bool,
    /// Frames measured (after 5 warm-up frames).
    #[arg(long, default_value_t = 60, value_parser = count(1..=100_000))]
    pub(super) frames: usize,
    /// The detector timed (a YOLOv8n-OBB TorchScript export).
    #[arg(long, value_name = "PATH", default_value = DEFAULT_DETECTOR)]
    pub(super) detector: PathBuf,
    /// The calibration the localization uses (`calibrate --out`).
    #[arg(long, value_name = "PATH", default_value = "models/calibration")]
    pub(super) calibration: PathBuf,
    /// The policy whose decision is timed.
    #[arg(long, default_value = "models/stage1")]
    pub(super) checkpoint: PathBuf,
    /// Torch intra-op threads for the detector (default: torch's own choice).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=256))]
    pub(super) torch_threads: Option<i32>,
    /// Also run the camera pipeline in the loop (eval through `--checkpoint` with the track
    /// and `--calibration`) for this many episodes with the detector on every frame and on
    /// one in `--detect-every`, interleaved, and report its amortized per-frame cost.
    #[arg(long, default_value_t = 0, value_parser = count(0..=1000))]
    pub(super) pipeline_episodes: usize,
    /// With --pipeline-episodes: the detector on one frame in N beside every frame.
    #[arg(long, default_value_t = 4, value_parser = count(1..=100))]
    pub(super) detect_every: usize,
}

impl BenchCommand {
    /// The learner's and the camera loop's benches need libtorch.
    pub fn needs_torch(&self) -> bool {
        matches!(self, BenchCommand::Env(_) | BenchCommand::Ppo(_) | BenchCommand::Offpolicy(_) | BenchCommand::Perception(_))
    }
}

pub fn run(cx: &Context, command: BenchCommand) -> anyhow::Result<()> {
    let (config, seed) = (&cx.config, cx.seed);
    match command {
        BenchCommand::Physics(a) => {
            let panda = app::load_panda(config)?;
            let opts = bench::PhysicsBenchOptions {
                threads: a.threads,
                runs: a.runs,
                steps_per_run: a.steps,
                warmup_steps: a.warmup,
                control_every_step: !a.hold_once,
                params: config.physics.clone(),
            };
            print_json(&bench::physics(&panda, &opts)?, a.json)
        }
        BenchCommand::Memory(a) => {
            let panda = app::load_panda(config)?;
            print_json(&bench::memory(&panda, &config.physics, a.worlds, a.steps)?, a.json)
        }
        BenchCommand::Env(_) | BenchCommand::Ppo(_) | BenchCommand::Offpolicy(_) | BenchCommand::Perception(_) => {
            unreachable!("cli/mod.rs hands the benches that need libtorch to torch.rs")
        }
        BenchCommand::Render(a) => {
            set_lp_threads(a.lp_threads);
            let panda = app::load_panda(config)?;
            let opts =
                bench::RenderBenchOptions { frames: a.frames, warmup_frames: a.warmup, threads: a.threads, render: config.render.clone() };
            print_json(&bench::render(&panda, &config.physics, &opts)?, a.json)
        }
        BenchCommand::Startup(a) => {
            let args = if a.args.is_empty() { vec!["config".to_string()] } else { a.args };
            if let Some(binary) = a.probe {
                return print_json(&bench::probe(&binary, &args)?, true);
            }
            let binaries = if a.binaries.is_empty() {
                let me = std::env::current_exe()?;
                let torch = me.with_file_name("beltgrasp-torch");
                std::iter::once(me).chain(torch.is_file().then_some(torch)).collect()
            } else {
                a.binaries
            };
            print_json(&bench::startup(&binaries, &args, a.runs)?, a.json)
        }
        BenchCommand::Dataset(a) => print_json(&bench::dataset(config, seed, a.sources)?, a.json),
        BenchCommand::Soak(a) => {
            let threads = a.threads.unwrap_or_else(app::available_threads);
            if let Some(w) = a.warmup_steps.filter(|&w| w >= a.steps) {
                anyhow::bail!("--warmup-steps {w} must be fewer than --steps {}: the steps after the warm-up are the ones timed", a.steps);
            }
            let opts = bench::SoakOptions { envs: a.envs, threads, steps: a.steps, warmup_steps: a.warmup_steps };
            print_json(&bench::soak(config, seed, &opts)?, a.json)
        }
    }
}
