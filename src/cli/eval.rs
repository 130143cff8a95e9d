//! `beltgrasp eval`: a trained policy (`--checkpoint`) or the scripted
//! baseline over PAPER.md Table 4's speed bins (`eval scripted`).
use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand, ValueEnum};

use beltgrasp::app::eval::{evaluate, word, CameraOption, EvalOptions, EvalOptionsError, PerceptionMode};
use beltgrasp::scene::{ObjectKind, Range, Vibration};
use beltgrasp::task::{run_plan, TrialPlan};

use super::pipeline::{PipelineArgs, DEFAULT_DETECTOR};
use super::values::{count, degree_range, number_in, object, seconds_window, speed, speed_bins, vibration, SpeedBins};
use super::{print_json, Context};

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
    /// Belt speed in m/s, one value or a range "A-B" (default: the checkpoint's config).
    #[arg(long, value_name = "A-B", value_parser = speed)]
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
    /// The camera pipeline's settings, shared with `record` and `reproduce`.
    #[command(flatten)]
    pipeline: PipelineArgs,
    /// Share of the object hidden from the camera by an occluder (--perception full), e.g. 0.2 or 0.5.
    #[arg(long, default_value_t = 0.0, value_parser = number_in(0.0, 0.95, true, ""))]
    occlusion: f64,
    /// Hide the object from the camera entirely for this window of each episode, "A-B" in
    /// seconds (--perception full): what carries it through is the track's prediction.
    #[arg(long, value_name = "A-B", value_parser = seconds_window)]
    hidden_s: Option<Range>,
    /// Time from an action to the motors, ms, in place of the checkpoint's config's
    /// [env] actuation_delay_s (whole physics steps of 1/240 s).
    #[arg(long, value_parser = number_in(0.0, 500.0, false, " ms"))]
    actuation_delay_ms: Option<f64>,
    /// The localization without the bias regression (the paper's Eq. 3) (--perception full).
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
    /// The evaluation these flags describe, checked to fit together (refused
    /// in the flags' words).
    pub(super) fn options(&self, checkpoint: PathBuf, episodes: usize, seed: u64) -> anyhow::Result<EvalOptions> {
        let full = self.perception == PerceptionArg::Full;
        let p = if full { self.pipeline.camera() } else { self.pipeline.no_camera() };
        let opts = EvalOptions {
            checkpoint,
            episodes,
            speed_mps: self.speed,
            object: self.object,
            stochastic: self.stochastic,
            perception: self.perception.into(),
            calibration: self.pipeline.calibration.clone(),
            detector: self.pipeline.detector.clone(),
            occlusion: self.occlusion,
            track: p.track,
            latency_s: p.latency_s,
            first_episode: self.first_episode,
            vibration: self.vibration,
            raw_localization: self.raw_localization,
            hidden_s: self.hidden_s,
            detect_every: p.detect_every,
            actuation_delay_s: self.actuation_delay_ms.map(|ms| ms / 1e3),
            seed,
        };
        opts.check().map_err(in_flag_words)?;
        Ok(opts)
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
    /// bins of the paper's Table 4.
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
    /// Speed bins: "paper" (the paper's Table 4's eight) or speeds / ranges "A-B" in m/s,
    /// comma-separated.
    #[arg(long, default_value = "paper", value_parser = speed_bins)]
    speeds: SpeedBins,
    /// Carton yaw range in degrees, "A-B" (the paper's study: 0-20; "A,B" works too).
    #[arg(long, value_name = "A-B", default_value = "0-20", value_parser = degree_range)]
    carton_yaw: Range,
    /// Worker threads (default: available cores).
    #[arg(long, value_parser = count(1..=256))]
    threads: Option<usize>,
    /// Print one JSON line instead of the table.
    #[arg(long)]
    json: bool,
}

/// The `beltgrasp eval` command line that runs `opts` (what a report gives
/// to replay a failed episode): the flags in a fixed order, each only where
/// it differs from what `eval` does without it, but for the camera
/// pipeline's settings, which are spelled every one.
pub(super) fn command_line(opts: &EvalOptions) -> String {
    use std::fmt::Write as _;
    let mut c = format!("beltgrasp --seed {} eval --checkpoint {}", opts.seed, opts.checkpoint.display());
    if let Some(object) = opts.object {
        let _ = write!(c, " --object {}", object.name());
    }
    if let Some(speed) = opts.speed_mps {
        let _ = write!(c, " --speed {}-{}", speed.min, speed.max);
    }
    let _ = write!(c, " --first-episode {} --episodes {}", opts.first_episode, opts.episodes);
    if opts.stochastic {
        c.push_str(" --stochastic");
    }
    let _ = write!(c, " --perception {}", word(&opts.perception));
    if let Some(d) = opts.actuation_delay_s {
        let _ = write!(c, " --actuation-delay-ms {}", d * 1e3);
    }
    if opts.perception != PerceptionMode::Oracle && opts.perception != PerceptionMode::Config {
        let _ = write!(c, " --calibration {}", opts.calibration.display());
    }
    if opts.perception == PerceptionMode::Full {
        if opts.detector != std::path::Path::new(DEFAULT_DETECTOR) {
            let _ = write!(c, " --detector {}", opts.detector.display());
        }
        // Every pipeline setting, the defaults' too: the line replays what ran whatever the
        // defaults become.
        if opts.track {
            let _ = write!(c, " --track --detect-every {}", opts.detect_every);
        } else {
            c.push_str(" --no-track");
        }
        let _ = write!(c, " --latency-ms {}", opts.latency_s * 1e3);
        if let Some(w) = opts.hidden_s {
            let _ = write!(c, " --hidden-s {}-{}", w.min, w.max);
        }
        if opts.occlusion > 0.0 {
            let _ = write!(c, " --occlusion {}", opts.occlusion);
        }
        if opts.raw_localization {
            c.push_str(" --raw-localization");
        }
    }
    if let Some(v) = opts.vibration {
        let _ = write!(c, " --vibration {},{},{}", word(&v.axis), v.amplitude_m, word(&v.mode));
    }
    c
}

/// An evaluation's options that do not fit together, said in the words of
/// the flags that set them.
fn in_flag_words(e: EvalOptionsError) -> anyhow::Error {
    let option = match e {
        EvalOptionsError::NeedsCamera(option) => option,
        EvalOptionsError::CadenceNeedsTrack => {
            return anyhow::anyhow!(
                "--detect-every needs the track, which --no-track turns off (the frames the detector skips follow the track's motion)"
            )
        }
        EvalOptionsError::NoEpisodes => return anyhow::anyhow!("--episodes must be at least 1"),
    };
    let flag = match option {
        CameraOption::Occlusion => "--occlusion",
        CameraOption::Track => "--track",
        CameraOption::HiddenWindow => "--hidden-s",
        CameraOption::RawLocalization => "--raw-localization",
        CameraOption::Latency => "--latency-ms",
    };
    anyhow::anyhow!("{flag} needs --perception full ({})", option.why())
}

impl EvalArgs {
    /// Through the camera pipeline (the detector), an evaluation needs libtorch.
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
    let opts = a.policy.options(checkpoint, a.episodes, cx.seed)?;
    let report = evaluate(&cx.config, &opts)?;
    if cx.verbose {
        for f in &report.failures {
            let one = EvalOptions { first_episode: f.episode, episodes: 1, ..opts.clone() };
            eprintln!("episode {} failed: {} at {:.2} s; replay: {}", f.episode, f.what, f.time_s, command_line(&one));
        }
    }
    print_json(&report, a.json)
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
    let bar = cx.progress(total, "{bar:40} {pos}/{len} trials  {elapsed} (eta {eta})", a.json);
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

#[cfg(test)]
mod tests {
    use super::*;
    use beltgrasp::scene::{Axis, VibrationMode};
    use clap::Parser;

    /// The replay lines `reproduce` writes (models/stage2-robust/table5-camera-100.json):
    /// the same text, every pipeline setting spelled (the older lines of
    /// models/stage2-camera/table5-camera-10.json spell `--detect-every 1` since the
    /// default became 4).
    #[test]
    fn a_replay_line_spells_the_flags_as_reproduce_always_has() {
        let vibration = Vibration { axis: Axis::X, amplitude_m: 0.02, frequency_hz: 2.0, mode: VibrationMode::Body };
        let mut opts = EvalOptions {
            checkpoint: PathBuf::from("/work/runs/stage2-camera"),
            episodes: 1,
            speed_mps: Some(Range::new(0.05, 0.07)),
            object: Some(ObjectKind::Can),
            stochastic: false,
            perception: PerceptionMode::Full,
            calibration: PathBuf::from("models/calibration-d435i"),
            detector: PathBuf::from(DEFAULT_DETECTOR),
            occlusion: 0.0,
            track: true,
            latency_s: 67.0 / 1e3,
            hidden_s: None,
            detect_every: 4,
            actuation_delay_s: None,
            seed: 11,
            vibration: Some(vibration),
            raw_localization: false,
            first_episode: 0,
        };
        let head = "beltgrasp --seed 11 eval --checkpoint /work/runs/stage2-camera --object can --speed 0.05-0.07 --first-episode 0 \
                    --episodes 1 --perception full --calibration models/calibration-d435i --track --detect-every 4 --latency-ms 67";
        assert_eq!(command_line(&opts), format!("{head} --vibration x,0.02,body"));
        assert_eq!(replayed(&command_line(&opts)), command_line(&opts), "the line runs what it says");
        (opts.vibration, opts.occlusion) = (None, 0.5);
        assert_eq!(command_line(&opts), format!("{head} --occlusion 0.5"));
        (opts.perception, opts.track, opts.latency_s, opts.occlusion) = (PerceptionMode::Oracle, false, 0.0, 0.0);
        assert_eq!(
            command_line(&opts),
            "beltgrasp --seed 11 eval --checkpoint /work/runs/stage2-camera --object can --speed 0.05-0.07 --first-episode 0 \
             --episodes 1 --perception oracle"
        );
        // What reproduce never asks for is spelled too, so the line runs what was evaluated.
        (opts.perception, opts.detector, opts.stochastic) = (PerceptionMode::Full, PathBuf::from("d.torchscript"), true);
        let line = command_line(&opts);
        assert!(line.contains(" --stochastic") && line.contains(" --detector d.torchscript"), "{line}");
        assert_eq!(replayed(&line), line);
        // Without the track, and the pipeline's old defaults: spelled, so they replay.
        (opts.track, opts.detect_every, opts.latency_s) = (false, 1, 0.0);
        let line = command_line(&opts);
        assert!(line.contains(" --no-track --latency-ms 0"), "{line}");
        assert_eq!(replayed(&line), line);
    }

    /// The options `line` parses to, spelled again.
    fn replayed(line: &str) -> String {
        let cli = super::super::Cli::try_parse_from(line.split_whitespace()).expect(line);
        let super::super::Command::Eval(a) = cli.command else { panic!("{line}: not eval") };
        command_line(&a.policy.options(a.checkpoint.unwrap(), a.episodes, cli.seed).expect(line))
    }

    /// A committed replay line that predates the pipeline's shared defaults runs what it ran.
    #[test]
    fn the_committed_replay_lines_keep_their_settings() {
        let line = "beltgrasp --seed 3 eval --checkpoint models/stage2-camera --object can --speed 0.05-0.07 --first-episode 2 \
                    --episodes 1 --perception full --calibration models/calibration-d435i --track --detect-every 1 --latency-ms 67";
        assert_eq!(replayed(line), line);
        let oracle =
            "beltgrasp --seed 3 eval --checkpoint m --object can --speed 0.05-0.07 --first-episode 2 --episodes 1 --perception oracle";
        assert_eq!(replayed(oracle), oracle);
    }

    #[test]
    fn options_that_do_not_fit_are_refused_in_the_flags_words() {
        let e = in_flag_words(EvalOptionsError::NeedsCamera(CameraOption::Occlusion)).to_string();
        assert_eq!(e, "--occlusion needs --perception full (the occluder hides the object from the camera)");
        let e = in_flag_words(EvalOptionsError::CadenceNeedsTrack).to_string();
        assert!(e.starts_with("--detect-every needs the track"), "{e}");
    }
}
