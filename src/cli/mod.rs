//! The command line: one file per command, each owning its clap arguments
//! (typed and checked by `values` as they are parsed) and a thin handler that
//! calls the application layer and prints. Binary-side only: nothing in the
//! library imports this module. anyhow lives here and in `beltgrasp::app`.
//!
//! Built without the `torch` feature, the binary runs the commands that need
//! no network itself and hands the others (`Command::needs_torch`) to the
//! torch build beside it, so that `beltgrasp config` and the like start
//! without loading libtorch (tools/install.sh installs the pair).
use std::path::PathBuf;

use clap::{CommandFactory, Parser, Subcommand};

use beltgrasp::config::Config;

mod bench;
mod dataset;
mod demo;
mod eval;
mod pipeline;
// Without torch these commands' flags are parsed and checked, then the
// command line goes to the torch build: their handlers are not built.
#[cfg_attr(not(feature = "torch"), allow(dead_code))]
mod camera;
mod record;
mod render;
mod reproduce;
#[cfg_attr(not(feature = "torch"), allow(dead_code))]
mod train;
mod values;
// The handlers that need libtorch; without the `torch` feature, the hand-off
// to the torch build in their place.
#[cfg_attr(not(feature = "torch"), path = "torch_absent.rs")]
mod torch;

/// The top-level help's examples.
const EXAMPLES: &str = "\
Examples:
  beltgrasp demo --object can --speed 0.05
  beltgrasp eval --checkpoint models/stage1 --episodes 20 --json
  beltgrasp eval --checkpoint models/stage2-camera-ends --object carton --speed 0.18-0.22 --perception full
  beltgrasp --config configs/stage1.toml train --name stage1
  beltgrasp reproduce table4 --episodes 10
  beltgrasp completions bash > ~/.local/share/bash-completion/completions/beltgrasp

Ranges are A-B everywhere (--speed 0.03-0.05, --hidden-s 1.0-1.5); --json prints one JSON document on stdout.";

#[derive(Debug, Parser)]
#[command(
    name = "beltgrasp",
    version,
    about = "Vision-based grasping of moving objects on a conveyor: simulator and trainer",
    after_help = EXAMPLES
)]
pub struct Cli {
    /// TOML configuration (any subset of configs/default.toml; defaults embedded).
    #[arg(long, global = true)]
    pub config: Option<PathBuf>,
    /// Seed of every random choice.
    #[arg(long, global = true, default_value_t = 0)]
    pub seed: u64,
    /// No progress bars or info lines: only the command's output (and errors).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    /// More detail on stderr where a command has it: train's line per update, eval's failed
    /// episodes with the command line that replays each.
    #[arg(short, long, global = true)]
    pub verbose: bool,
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
    /// One evaluation episode as a video (GIF or MP4): the camera's view with the
    /// detection, the reported point and the gripper's target drawn in.
    Record(record::RecordArgs),
    /// One camera frame: rgb.png, depth.png (16-bit mm), seg.png, seg.json,
    /// camera.json in --out.
    Render(render::RenderArgs),
    /// Render conveyor scenes and export the augmented YOLO-OBB dataset
    /// (Ultralytics layout, plus a detect tree).
    GenDataset(dataset::GenDatasetArgs),
    /// Run the YOLOv8n-OBB detector (TorchScript) on images: one JSON line per image
    /// (JSON Lines), or with --json one JSON list.
    Detect(camera::DetectArgs),
    /// Train the detector with Ultralytics on a gen-dataset output and export TorchScript.
    TrainDetector(camera::TrainDetectorArgs),
    /// Hand-eye calibration and the localization bias regression (the paper's Table 1, Figures 4-5).
    Calibrate(camera::CalibrateArgs),
    /// The paper's evaluation tables (4 and 5) through the camera pipeline, beside the paper's
    /// figures, and its learning experiments.
    #[command(subcommand)]
    Reproduce(reproduce::ReproduceCommand),
    /// A shell completion script on stdout: bash, zsh, fish, elvish or powershell.
    Completions(CompletionsArgs),
}

#[derive(Debug, clap::Args)]
pub struct CompletionsArgs {
    /// The shell to complete for.
    #[arg(value_enum)]
    shell: clap_complete::Shell,
}

impl Command {
    /// Whether the command needs libtorch: the learner, the detector or the
    /// camera pipeline.
    pub fn needs_torch(&self) -> bool {
        match self {
            Command::Train(_) | Command::Detect(_) | Command::TrainDetector(_) | Command::Calibrate(_) => true,
            Command::Bench(b) => b.needs_torch(),
            Command::Eval(a) => a.needs_torch(),
            Command::Reproduce(r) => r.needs_torch(),
            Command::Record(a) => a.needs_torch(),
            Command::Config | Command::Demo(_) | Command::Render(_) | Command::GenDataset(_) | Command::Completions(_) => false,
        }
    }
}

/// What every command gets besides its own flags.
pub struct Context {
    pub config: Config,
    /// The --config file, which `train` records (a torch command).
    #[cfg_attr(not(feature = "torch"), allow(dead_code))]
    pub config_path: Option<PathBuf>,
    pub seed: u64,
    /// `--quiet`: no progress bars or info lines.
    pub quiet: bool,
    /// `--verbose`: more detail on stderr.
    #[cfg_attr(not(feature = "torch"), allow(dead_code))]
    pub verbose: bool,
}

impl Context {
    /// A progress bar for this command: none under --quiet, none drawn under --json
    /// (its plain lines still go to stderr off a terminal).
    pub fn progress(&self, len: u64, template: &str, json: bool) -> Progress {
        progress_bar(len, template, json, self.quiet)
    }

    /// An info line on stderr, unless --quiet.
    pub fn info(&self, line: std::fmt::Arguments) {
        if !self.quiet {
            eprintln!("{line}");
        }
    }
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    if cli.command.needs_torch() {
        torch::hand_off()?;
    }
    let config = match &cli.config {
        Some(p) => Config::load(p)?,
        None => Config::embedded(),
    };
    let cx = Context { config, config_path: cli.config, seed: cli.seed, quiet: cli.quiet, verbose: cli.verbose };
    match cli.command {
        Command::Config => {
            print!("{}", cx.config.to_toml());
            Ok(())
        }
        Command::Completions(a) => {
            clap_complete::generate(a.shell, &mut Cli::command(), "beltgrasp", &mut std::io::stdout());
            Ok(())
        }
        // What needs libtorch in bench and reproduce runs in torch.rs.
        Command::Bench(c) if c.needs_torch() => torch::bench(&cx, c),
        Command::Bench(c) => bench::run(&cx, c),
        Command::Demo(a) => demo::run(&cx, &a),
        Command::Eval(a) => eval::run(&cx, a),
        Command::Render(a) => render::run(&cx, &a),
        Command::Record(a) => record::run(&cx, &a),
        Command::GenDataset(a) => dataset::run(&cx, &a),
        Command::Reproduce(c) if c.is_experiment() => torch::experiment(&cx, &c),
        Command::Reproduce(c) => reproduce::run(&cx, c),
        Command::Train(a) => torch::train(&cx, &a),
        Command::Detect(a) => torch::detect(&a),
        Command::TrainDetector(a) => torch::train_detector(&cx, &a),
        Command::Calibrate(a) => torch::calibrate(&cx, &a),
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

/// Seconds between the plain progress lines written when stderr is not a
/// terminal (`BELTGRASP_PROGRESS_S` overrides it).
const PLAIN_PROGRESS_S: f64 = 10.0;

/// A progress bar on stderr, on a terminal unless `hidden` (JSON output).
/// Off a terminal (a log file, a pipe), where indicatif draws nothing, a
/// line with the same figures goes to stderr every `PLAIN_PROGRESS_S`
/// seconds and once more at `finish`, with or without JSON on stdout.
/// `quiet` (--quiet): neither.
pub struct Progress {
    bar: indicatif::ProgressBar,
    plain: Option<std::thread::JoinHandle<()>>,
}

impl std::ops::Deref for Progress {
    type Target = indicatif::ProgressBar;
    fn deref(&self) -> &indicatif::ProgressBar {
        &self.bar
    }
}

impl Progress {
    /// Clears the bar (off a terminal: writes the last line).
    pub fn finish(mut self) {
        self.bar.finish_and_clear();
        if let Some(t) = self.plain.take() {
            let _ = t.join();
        }
    }
}

fn progress_bar(len: u64, template: &str, hidden: bool, quiet: bool) -> Progress {
    use std::io::IsTerminal;
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(indicatif::ProgressStyle::with_template(template).expect("a valid progress template"));
    let mut plain = None;
    if quiet {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    } else if !std::io::stderr().is_terminal() {
        // Plain lines on stderr for a log, --json or not (stdout keeps its one JSON line).
        let every = std::env::var("BELTGRASP_PROGRESS_S").ok().and_then(|v| v.parse::<f64>().ok()).filter(|s| *s > 0.0);
        let watched = bar.downgrade();
        let every = std::time::Duration::from_secs_f64(every.unwrap_or(PLAIN_PROGRESS_S));
        plain = Some(std::thread::spawn(move || plain_progress(watched, every)));
    } else if hidden {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    Progress { bar, plain }
}

/// Writes `bar`'s state as a line every `every`, until the bar is finished or dropped.
fn plain_progress(bar: indicatif::WeakProgressBar, every: std::time::Duration) {
    let line = |b: &indicatif::ProgressBar| {
        let (pos, len) = (b.position(), b.length().unwrap_or(0));
        let pct = if len > 0 { 100.0 * pos as f64 / len as f64 } else { 0.0 };
        let msg = b.message();
        let sep = if msg.is_empty() { "" } else { "  " };
        let elapsed = b.elapsed().as_secs_f64();
        // From the rate so far: indicatif's own estimate swings when the length is set late.
        let eta = if pos > 0 && len >= pos { format!("{:.0} s", elapsed * (len - pos) as f64 / pos as f64) } else { "?".into() };
        eprintln!("[progress] {pos}/{len} ({pct:.1} %){sep}{msg}  elapsed {elapsed:.0} s  eta {eta}");
    };
    let mut last = std::time::Instant::now();
    loop {
        std::thread::sleep(std::time::Duration::from_millis(20));
        let Some(b) = bar.upgrade() else { return };
        if b.is_finished() {
            line(&b);
            return;
        }
        if last.elapsed() >= every {
            line(&b);
            last = std::time::Instant::now();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn needs_torch(line: &str) -> bool {
        let cli = Cli::try_parse_from(std::iter::once("beltgrasp").chain(line.split_whitespace())).expect(line);
        cli.command.needs_torch()
    }

    #[test]
    fn the_commands_that_need_no_network_run_without_torch() {
        for line in [
            "config",
            "demo",
            "render --out x",
            "gen-dataset --out x",
            "eval --checkpoint m",
            "eval --checkpoint m --perception oracle",
            "eval --checkpoint m --perception noise",
            "eval scripted",
            "bench physics",
            "bench memory",
            "bench render",
            "bench dataset",
            "bench soak",
            "bench startup",
            "reproduce table4 --perception oracle",
            "reproduce table5 --perception noise",
            "completions bash",
        ] {
            assert!(!needs_torch(line), "{line}");
        }
        for line in [
            "train",
            "detect x.png",
            "train-detector --dataset d",
            "calibrate --out c",
            "eval --checkpoint m --perception full",
            "bench env",
            "bench ppo",
            "bench perception",
            "reproduce table4",
            "reproduce table5 --rows base",
        ] {
            assert!(needs_torch(line), "{line}");
        }
    }

    /// Every flag and argument of every command says what it is, in words a user reads:
    /// no source file, no PAPER.md (the repository has none).
    #[test]
    fn every_flag_has_help_and_no_help_names_a_source_file() {
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            let own = |t: Option<&clap::builder::StyledStr>| t.map(|t| t.to_string()).unwrap_or_default();
            let about = own(cmd.get_about()) + &own(cmd.get_long_about());
            assert!(!about.contains("src/") && !about.contains("PAPER.md"), "{path}: {about}");
            for arg in cmd.get_arguments().filter(|a| !a.is_hide_set()) {
                let help = own(arg.get_help()) + &own(arg.get_long_help());
                if help.trim().is_empty() && !matches!(arg.get_id().as_str(), "help" | "version") {
                    missing.push(format!("{path} {}", arg.get_id()));
                }
                assert!(!help.contains("src/") && !help.contains("PAPER.md"), "{path} {}: {help}", arg.get_id());
            }
            for sub in cmd.get_subcommands() {
                walk(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        walk(&Cli::command(), "beltgrasp", &mut missing);
        assert!(missing.is_empty(), "flags without help: {missing:?}");
    }

    #[test]
    fn the_pipeline_defaults_help_states_are_the_ones_in_force() {
        let help = Cli::command().find_subcommand_mut("eval").expect("eval").render_long_help().to_string();
        assert!(help.contains(&format!("[default: {}", pipeline::DEFAULT_LATENCY_MS)), "{help}");
        assert!(help.contains(&format!("[default: {};", pipeline::DEFAULT_DETECT_EVERY)), "{help}");
        assert!(help.contains(pipeline::DEFAULT_CALIBRATION), "{help}");
    }

    #[test]
    fn quiet_and_verbose_are_global_and_exclude_each_other() {
        let cli = Cli::try_parse_from(["beltgrasp", "eval", "scripted", "-q"]).expect("-q after the command");
        assert!(cli.quiet && !cli.verbose);
        assert!(Cli::try_parse_from(["beltgrasp", "-v", "config"]).expect("-v").verbose);
        assert!(Cli::try_parse_from(["beltgrasp", "-q", "-v", "config"]).is_err());
    }
}
