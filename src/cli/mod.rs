//! The command line: one file per command, each owning its clap arguments
//! (typed and checked by `values` as they are parsed) and a thin handler that
//! calls the application layer and prints. Binary-side only: nothing in the
//! library imports this module. anyhow lives here and in `beltgrasp::app`.
use std::path::PathBuf;

use clap::{Parser, Subcommand};

use beltgrasp::config::Config;

mod bench;
mod dataset;
mod demo;
mod eval;
mod perception;
mod render;
mod train;
mod values;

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
    Bench(bench::BenchCommand),
    /// Print the resolved configuration as TOML.
    Config,
    /// One scripted pick-and-place cycle on the moving belt, phase by phase.
    Demo(demo::DemoArgs),
    /// Evaluate a trained policy (`--checkpoint`), or the scripted baseline (`eval scripted`).
    Eval(eval::EvalArgs),
    /// Train PPO on the config's curriculum stage (the main job).
    Train(train::TrainArgs),
    /// One camera frame: rgb.png, depth.png (16-bit mm), seg.png, seg.json,
    /// camera.json in --out.
    Render(render::RenderArgs),
    /// Render conveyor scenes and export the augmented YOLO-OBB dataset
    /// (Ultralytics layout, plus a detect tree).
    GenDataset(dataset::GenDatasetArgs),
    /// Run the YOLOv8n-OBB detector (TorchScript) on images; one JSON line per image.
    Detect(perception::DetectArgs),
    /// Train the detector with Ultralytics on a gen-dataset output and export TorchScript.
    TrainDetector(perception::TrainDetectorArgs),
    /// Hand-eye calibration and the localization bias regression (PAPER.md Table 1, Figures 4-5).
    Calibrate(perception::CalibrateArgs),
}

/// What every command gets besides its own flags.
pub struct Context {
    pub config: Config,
    pub config_path: Option<PathBuf>,
    pub seed: u64,
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let config = match &cli.config {
        Some(p) => Config::load(p)?,
        None => Config::embedded(),
    };
    let cx = Context { config, config_path: cli.config, seed: cli.seed };
    match cli.command {
        Command::Config => {
            print!("{}", cx.config.to_toml());
            Ok(())
        }
        Command::Bench(c) => bench::run(&cx, c),
        Command::Demo(a) => demo::run(&cx, &a),
        Command::Eval(a) => eval::run(&cx, a),
        Command::Train(a) => train::run(&cx, &a),
        Command::Render(a) => render::run(&cx, &a),
        Command::GenDataset(a) => dataset::run(&cx, &a),
        Command::Detect(a) => perception::detect(&a),
        Command::TrainDetector(a) => perception::train_detector(&cx, &a),
        Command::Calibrate(a) => perception::calibrate(&cx, &a),
    }
}

/// Prints a report as one JSON line, or pretty-printed.
pub fn print_json<T: serde::Serialize>(value: &T, one_line: bool) -> anyhow::Result<()> {
    let text = if one_line { serde_json::to_string(value)? } else { serde_json::to_string_pretty(value)? };
    println!("{text}");
    Ok(())
}

/// Sets LP_NUM_THREADS for the contexts this process will create. Called
/// before any context exists and before any thread is spawned (llvmpipe
/// reads the variable when it creates its screen).
pub fn set_lp_threads(n: Option<u32>) {
    if let Some(n) = n {
        std::env::set_var("LP_NUM_THREADS", n.to_string());
    }
}

/// A progress bar on stderr, hidden when `hidden` (JSON output).
pub fn progress_bar(len: u64, template: &str, hidden: bool) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(indicatif::ProgressStyle::with_template(template).expect("a valid progress template"));
    if hidden {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar
}
