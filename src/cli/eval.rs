//! `beltgrasp eval`: a trained policy (`--checkpoint`) or the scripted
//! baseline over PAPER.md Table 4's speed bins (`eval scripted`).
use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand, ValueEnum};

use beltgrasp::app::eval::{evaluate, EvalOptions, PerceptionMode};
use beltgrasp::scene::{ObjectKind, Range, Vibration};
use beltgrasp::task::{run_plan, TrialPlan};

use super::values::{count, degree_range, number_in, object, seconds_window, speed, speed_bins, vibration, SpeedBins};
use super::{print_json, progress_bar, Context};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct EvalArgs {
    #[command(subcommand)]
    command: Option<EvalCommand>,
    /// Checkpoint: a checkpoint folder, a run folder, or its checkpoints/ folder.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Episodes to run.
    #[arg(long, default_value_t = 100, value_parser = count(1..=10_000_000))]
    episodes: usize,
    #[command(flatten)]
    policy: PolicyArgs,
    /// Print one JSON line.
    #[arg(long)]
    json: bool,
}

/// How a policy is evaluated: the scene, its perception and the episode
/// range (`eval` and `record` share them).
#[derive(Debug, Args)]
pub(super) struct PolicyArgs {
    /// Belt speed in m/s, one value or a range "a-b" (default: the checkpoint's config).
    #[arg(long, value_parser = speed)]
    speed: Option<Range>,
    /// Object kind: can, carton, apple, prism or cylinder (default: the checkpoint's config).
    #[arg(long, value_parser = object)]
    object: Option<ObjectKind>,
    /// Sample actions instead of taking the mean.
    #[arg(long)]
    stochastic: bool,
    /// How the policy sees the object: as the checkpoint's config says, the
    /// oracle (truth), the noise model fitted by `calibrate`, or the full
    /// camera -> detector -> localization -> correction pipeline at 20 Hz.
    #[arg(long, value_enum, default_value_t = PerceptionArg::Config)]
    perception: PerceptionArg,
    /// Calibration folder or file (`calibrate --out`), for --perception noise|full.
    #[arg(long, default_value = "models/calibration")]
    calibration: PathBuf,
    /// Detector for --perception full.
    #[arg(long, default_value = "models/detector/detector.torchscript")]
    detector: PathBuf,
    /// Share of the object hidden from the camera by an occluder (--perception full), e.g. 0.2 or 0.5.
    #[arg(long, default_value_t = 0.0, value_parser = number_in(0.0, 0.95, true, ""))]
    occlusion: f64,
    /// Pass the located points through the track (the belt's line fitted over the last
    /// second) and show the policy its prediction for each step (--perception full).
    #[arg(long)]
    track: bool,
    /// Time from a camera frame to its result reaching the policy (--perception full), ms.
    #[arg(long, default_value_t = 0.0, value_parser = number_in(0.0, 1000.0, false, " ms"))]
    latency_ms: f64,
    /// Hide the object from the camera entirely for this window of each episode, "a-b" in
    /// seconds (--perception full): what carries it through is the track's prediction.
    #[arg(long, value_parser = seconds_window)]
    hidden_s: Option<Range>,
    /// Run the detector on one frame in N while the track holds a fit (--track); the frames
    /// between localize the last box carried along the track's motion.
    #[arg(long, default_value_t = 1, value_parser = count(1..=100))]
    detect_every: usize,
    /// Time from an action to the motors, ms, in place of the checkpoint's config's
    /// [env] actuation_delay_s (whole physics steps of 1/240 s).
    #[arg(long, value_parser = number_in(0.0, 500.0, false, " ms"))]
    actuation_delay_ms: Option<f64>,
    /// The localization without the bias regression (PAPER.md Eq. 3) (--perception full).
    #[arg(long)]
    raw_localization: bool,
    /// A vibration in place of the checkpoint's config's: "AXIS,AMPLITUDE_M[,observation|body]"
    /// (2 Hz; observation: what the camera sees shakes; body: the belt itself).
    #[arg(long, value_parser = vibration)]
    vibration: Option<Vibration>,
    /// Index of the first episode: with --episodes 1, replays that episode of a longer run
    /// (the failures a report names).
    #[arg(long, default_value_t = 0)]
    first_episode: u64,
}

impl PolicyArgs {
    /// The evaluation these flags describe.
    pub(super) fn options(&self, checkpoint: PathBuf, episodes: usize, seed: u64) -> EvalOptions {
        EvalOptions {
            checkpoint,
            episodes,
            speed_mps: self.speed,
            object: self.object,
            stochastic: self.stochastic,
            perception: self.perception.into(),
            calibration: self.calibration.clone(),
            detector: self.detector.clone(),
            occlusion: self.occlusion,
            track: self.track,
            latency_s: self.latency_ms / 1e3,
            first_episode: self.first_episode,
            vibration: self.vibration,
            raw_localization: self.raw_localization,
            hidden_s: self.hidden_s,
            detect_every: self.detect_every,
            actuation_delay_s: self.actuation_delay_ms.map(|ms| ms / 1e3),
            seed,
        }
    }

    /// Through the camera pipeline (the detector), an evaluation needs libtorch.
    pub(super) fn needs_torch(&self) -> bool {
        self.perception == PerceptionArg::Full
    }
}

/// `--perception`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(super) enum PerceptionArg {
    Config,
    Oracle,
    Noise,
    Full,
}

impl From<PerceptionArg> for PerceptionMode {
    fn from(p: PerceptionArg) -> PerceptionMode {
        match p {
            PerceptionArg::Config => PerceptionMode::Config,
            PerceptionArg::Oracle => PerceptionMode::Oracle,
            PerceptionArg::Noise => PerceptionMode::Noise,
            PerceptionArg::Full => PerceptionMode::Full,
        }
    }
}

#[derive(Debug, Subcommand)]
enum EvalCommand {
    /// The scripted approach + grasp-lift-place over objects and the speed
    /// bins of PAPER.md Table 4.
    Scripted(ScriptedArgs),
}

#[derive(Debug, Args)]
struct ScriptedArgs {
    /// Objects (comma-separated).
    #[arg(long, value_delimiter = ',', value_parser = object, default_value = "can,carton,apple,prism")]
    objects: Vec<ObjectKind>,
    /// Trials per object and speed bin.
    #[arg(long, default_value_t = 100, value_parser = count(1..=1_000_000))]
    trials: usize,
    /// Speed bins: "paper" (Table 4's eight) or one speed or range in m/s.
    #[arg(long, default_value = "paper", value_parser = speed_bins)]
    speeds: SpeedBins,
    /// Carton yaw range in degrees, "min,max" (PAPER.md study: 0,20).
    #[arg(long, default_value = "0,20", value_parser = degree_range)]
    carton_yaw: Range,
    /// Worker threads (default: available cores).
    #[arg(long, value_parser = count(1..=256))]
    threads: Option<usize>,
    /// Print one JSON line instead of the table.
    #[arg(long)]
    json: bool,
}

impl EvalArgs {
    /// Through the camera pipeline (the detector), an evaluation needs libtorch.
    #[cfg_attr(feature = "torch", allow(dead_code))]
    pub fn needs_torch(&self) -> bool {
        self.command.is_none() && self.policy.needs_torch()
    }
}

pub fn run(cx: &Context, a: EvalArgs) -> anyhow::Result<()> {
    if let Some(EvalCommand::Scripted(s)) = &a.command {
        return scripted(cx, s);
    }
    let Some(checkpoint) = a.checkpoint else {
        anyhow::bail!("eval needs --checkpoint FILE (or `eval scripted` for the scripted baseline)");
    };
    let opts = a.policy.options(checkpoint, a.episodes, cx.seed);
    print_json(&evaluate(&cx.config, &opts)?, a.json)
}

fn scripted(cx: &Context, a: &ScriptedArgs) -> anyhow::Result<()> {
    let (config, seed) = (&cx.config, cx.seed);
    let panda = beltgrasp::app::load_panda(config)?;
    let threads = a.threads.unwrap_or_else(beltgrasp::app::available_threads);
    let plan = TrialPlan {
        objects: a.objects.clone(),
        speed_bins: a.speeds.0.clone(),
        trials_per_cell: a.trials,
        seed,
        threads,
        scene: config.scene.clone(),
        carton_yaw_deg: a.carton_yaw,
        params: config.pick_place,
        physics: config.physics.clone(),
    };
    let total = (plan.objects.len() * plan.speed_bins.len() * plan.trials_per_cell) as u64;
    let bar = progress_bar(total, "{bar:40} {pos}/{len} trials  {elapsed} (eta {eta})", a.json);
    let wall = Instant::now();
    let table = run_plan(&panda, &plan, &|| bar.inc(1))?;
    bar.finish();
    if a.json {
        let out = serde_json::json!({
            "eval": "scripted", "seed": seed, "threads": threads, "trials_per_cell": plan.trials_per_cell,
            "wall_s": wall.elapsed().as_secs_f64(), "cells": table,
        });
        return print_json(&out, true);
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
