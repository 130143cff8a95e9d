//! Command-line interface: clap flags parsed into validated, typed options
//! before any work starts. anyhow lives here and in main.rs only.
use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};

use crate::bench::{self, PhysicsBenchOptions};
use crate::config::Config;
use crate::robot::Panda;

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
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Steps per second of the reference scene.
    Physics(PhysicsArgs),
    /// Resident memory across many worlds and a long run with contacts.
    Memory(MemoryArgs),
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

fn load_panda(config: &Config) -> anyhow::Result<Panda> {
    let path = config.assets.panda_urdf_path();
    Panda::load(&path).with_context(|| {
        format!("loading the Panda (run tools/setup.sh to install the assets; assets.panda_urdf = {})", path.display())
    })
}

fn print_json<T: serde::Serialize>(value: &T, one_line: bool) -> anyhow::Result<()> {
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
        Command::Bench(BenchCommand::Memory(a)) => {
            let panda = load_panda(&config)?;
            let report = bench::memory(&panda, &config.physics, a.worlds, a.steps)?;
            print_json(&report, a.json)
        }
    }
}
