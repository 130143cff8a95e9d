//! `beltgrasp bench ...`: every throughput figure as JSON.
use std::path::PathBuf;

use clap::{Args, Subcommand};

use beltgrasp::app::{self, bench};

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
    /// SAC's, TD3's and DDPG's training throughput once they learn (env and gradient steps per second)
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
    #[arg(long)]
    json: bool,
    /// Runs of each binary.
    #[arg(long, default_value_t = 5, value_parser = count(1..=1000))]
    runs: usize,
    /// A binary to measure (repeatable; default: this one, and beltgrasp-torch beside it if there).
    #[arg(long = "binary")]
    binaries: Vec<PathBuf>,
    /// Run the command once and report it (what each run of the bench spawns).
    #[arg(long, hide = true, value_name = "BINARY")]
    probe: Option<PathBuf>,
    /// The command line to run after the binary (default: config).
    #[arg(last = true)]
    args: Vec<String>,
}

#[derive(Debug, Args)]
pub struct SoakArgs {
    #[arg(long)]
    json: bool,
    /// Env steps in all.
    #[arg(long, default_value_t = 10_000_000, value_parser = clap::value_parser!(u64).range(1..))]
    steps: u64,
    /// Env steps before the first memory reading and the timing, fewer than --steps (default: a tenth of them).
    #[arg(long)]
    warmup_steps: Option<u64>,
    #[arg(long, default_value_t = 16, value_parser = count(1..=1024))]
    envs: usize,
    /// Worker threads (default: available cores).
    #[arg(long, value_parser = count(1..=256))]
    threads: Option<usize>,
}

#[derive(Debug, Args)]
pub struct PhysicsArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    json: bool,
    /// Independent worlds stepped in parallel, one per thread.
    #[arg(long, default_value_t = 1, value_parser = count(1..=256))]
    threads: usize,
    /// Timed runs (the median is reported).
    #[arg(long, default_value_t = 5, value_parser = count(1..=10_000))]
    runs: usize,
    /// Steps per timed run.
    #[arg(long, default_value_t = 5000, value_parser = count(1..=100_000_000))]
    steps: usize,
    /// Untimed warm-up steps.
    #[arg(long, default_value_t = 1000)]
    warmup: usize,
    /// Send motor commands once before timing instead of before every step.
    #[arg(long)]
    hold_once: bool,
}

#[derive(Debug, Args)]
pub struct MemoryArgs {
    #[arg(long)]
    json: bool,
    /// Worlds to create and drop.
    #[arg(long, default_value_t = 10_000)]
    worlds: usize,
    /// Steps of one world afterwards.
    #[arg(long, default_value_t = 1_000_000)]
    steps: usize,
}

/// The vectorized env `bench env` and `bench ppo` step.
#[derive(Debug, Args)]
pub struct VecEnvArgs {
    #[arg(long, default_value_t = 16, value_parser = count(1..=1024))]
    envs: usize,
    #[arg(long, default_value_t = 2, value_parser = count(1..=256))]
    threads: usize,
    /// Physics steps per action (default: the config's env.substeps).
    #[arg(long)]
    substeps: Option<u32>,
}

#[derive(Debug, Args)]
pub struct EnvBenchArgs {
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    vec: VecEnvArgs,
    /// Vector steps to time (each steps every env once).
    #[arg(long, default_value_t = 500, value_parser = count(1..=100_000_000))]
    steps: usize,
}

#[derive(Debug, Args)]
pub struct PpoBenchArgs {
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    vec: VecEnvArgs,
    /// PPO updates (each 2048 env steps by default); the first is an untimed warm-up.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(2..=100_000))]
    updates: u64,
}

#[derive(Debug, Args)]
pub struct OffPolicyBenchArgs {
    #[arg(long)]
    json: bool,
    /// The learners, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "sac,td3,ddpg")]
    algos: Vec<beltgrasp::rl::Algo>,
    /// Env steps timed once learning runs.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    steps: u64,
    /// Random env steps before learning starts (untimed).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=100_000_000))]
    warmup: u64,
    #[arg(long, default_value_t = 1, value_parser = count(1..=1024))]
    envs: usize,
    /// Env worker threads and torch's intra-op threads.
    #[arg(long, default_value_t = 1, value_parser = count(1..=256))]
    threads: usize,
    /// Gradient steps per env step (default: the config's offpolicy.replay_ratio).
    #[arg(long)]
    replay_ratio: Option<f64>,
}

#[derive(Debug, Args)]
pub struct RenderBenchArgs {
    /// Print one JSON line (the default output is JSON too, pretty-printed).
    #[arg(long)]
    json: bool,
    /// Timed frames (the median is reported).
    #[arg(long, default_value_t = 20, value_parser = count(1..=10_000))]
    frames: usize,
    /// Untimed frames first.
    #[arg(long, default_value_t = 3)]
    warmup: usize,
    /// Renderers drawing at once, one per thread (each its own world and
    /// context; llvmpipe's rasterizer threads are shared by the process).
    #[arg(long, default_value_t = 1, value_parser = count(1..=64))]
    threads: usize,
    /// llvmpipe rasterizer threads: sets LP_NUM_THREADS before the context
    /// is created (default: the environment's, else one per core).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=32))]
    lp_threads: Option<u32>,
}

#[derive(Debug, Args)]
pub struct DatasetBenchArgs {
    #[arg(long)]
    json: bool,
    /// Source images (default 190: the paper's 570-image dataset).
    #[arg(long, default_value_t = 190, value_parser = count(1..=1_000_000))]
    sources: usize,
}

#[derive(Debug, Args)]
pub struct PerceptionBenchArgs {
    #[arg(long)]
    json: bool,
    /// Frames measured (after 5 warm-up frames).
    #[arg(long, default_value_t = 60, value_parser = count(1..=100_000))]
    frames: usize,
    #[arg(long, default_value = "models/detector/detector.torchscript")]
    detector: PathBuf,
    #[arg(long, default_value = "models/calibration")]
    calibration: PathBuf,
    /// The policy whose decision is timed.
    #[arg(long, default_value = "models/stage1")]
    checkpoint: PathBuf,
    /// Torch intra-op threads for the detector (default: torch's own choice).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=256))]
    torch_threads: Option<i32>,
    /// Also run the camera pipeline in the loop (eval through `--checkpoint` with the track
    /// and `--calibration`) for this many episodes with the detector on every frame and on
    /// one in `--detect-every`, interleaved, and report its amortized per-frame cost.
    #[arg(long, default_value_t = 0, value_parser = count(0..=1000))]
    pipeline_episodes: usize,
    #[arg(long, default_value_t = 4, value_parser = count(1..=100))]
    detect_every: usize,
}

impl BenchCommand {
    /// The learner's and the camera loop's benches need libtorch.
    #[cfg_attr(feature = "torch", allow(dead_code))]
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
        #[cfg(not(feature = "torch"))]
        BenchCommand::Env(_) | BenchCommand::Ppo(_) | BenchCommand::Offpolicy(_) | BenchCommand::Perception(_) => {
            unreachable!("handed to the torch build")
        }
        #[cfg(feature = "torch")]
        BenchCommand::Env(a) => {
            let opts = bench::EnvBenchOptions { envs: a.vec.envs, threads: a.vec.threads, steps: a.steps, substeps: a.vec.substeps };
            print_json(&bench::env(config, seed, &opts)?, a.json)
        }
        #[cfg(feature = "torch")]
        BenchCommand::Ppo(a) => {
            let opts = bench::PpoBenchOptions { envs: a.vec.envs, threads: a.vec.threads, updates: a.updates, substeps: a.vec.substeps };
            print_json(&bench::ppo(config, seed, &opts)?, a.json)
        }
        #[cfg(feature = "torch")]
        BenchCommand::Offpolicy(a) => {
            let opts = bench::OffPolicyBenchOptions {
                algos: a.algos,
                steps: a.steps,
                warmup: a.warmup,
                envs: a.envs,
                threads: a.threads,
                replay_ratio: a.replay_ratio,
            };
            print_json(&bench::offpolicy(config, seed, &opts)?, a.json)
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
        #[cfg(feature = "torch")]
        BenchCommand::Perception(a) => {
            let opts = bench::PerceptionBenchOptions {
                frames: a.frames,
                detector: a.detector,
                calibration: a.calibration,
                checkpoint: a.checkpoint,
                torch_threads: a.torch_threads,
                pipeline_episodes: a.pipeline_episodes,
                detect_every: a.detect_every,
            };
            print_json(&bench::perception(config, seed, &opts)?, a.json)
        }
    }
}
