//! `beltgrasp train`: PPO (or SAC, TD3, DDPG) on the config's stage, with a progress bar.
use std::path::PathBuf;

use clap::Args;

#[cfg(feature = "torch")]
use beltgrasp::app::train::{train, TrainOptions};
#[cfg(feature = "torch")]
use beltgrasp::learn::UpdateStats;

use super::values::number_in;
#[cfg(feature = "torch")]
use super::{print_json, progress_bar, Context};

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Run name: outputs go to <runs-dir>/<name>/ (default: stage name from the config file, else "default").
    #[arg(long)]
    name: Option<String>,
    #[arg(long, default_value = "runs")]
    runs_dir: PathBuf,
    /// Continue the run from its latest checkpoint.
    #[arg(long, conflicts_with = "init")]
    resume: bool,
    /// Start from another run's checkpoint (curriculum transfer).
    #[arg(long)]
    init: Option<PathBuf>,
    /// The learner, in place of the config's `algo`: ppo ([ppo]), or sac, td3, ddpg ([offpolicy]).
    #[arg(long, value_enum)]
    algo: Option<beltgrasp::rl::Algo>,
    /// Override the learner's total_steps (ppo.total_steps or offpolicy.total_steps).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    total_steps: Option<u64>,
    /// Set [env.perception] to the error model a calibration fitted
    /// (`calibrate --out DIR`): bias and noise per axis, missed frames.
    #[arg(long)]
    noise_model: Option<PathBuf>,
    /// With --noise-model: each axis's noise standard deviation is at least this (m). The
    /// study's cylinders understate what cans, other objects and the closing hand cause, and
    /// Stage 1's object never moves in x or z, so without a floor the observation statistics
    /// make a millimetre of error look like tens of sigmas.
    #[arg(long, default_value_t = 0.002, value_parser = number_in(0.0, 0.05, true, " m"))]
    noise_floor_m: f64,
    /// With --noise-model: each frame is seen this long after it was taken (ms), as the
    /// camera pipeline's processing delays it (`bench perception`).
    #[arg(long, default_value_t = 0.0, requires = "noise_model", value_parser = number_in(0.0, 1000.0, false, " ms"))]
    latency_ms: f64,
    /// With --noise-model: the frames pass through the camera pipeline's track and the
    /// policy sees its prediction for each step (as `eval --perception full --track`).
    #[arg(long, requires = "noise_model")]
    track: bool,
}

/// A run that cannot start as asked, said in the words of the flags that ask.
#[cfg(feature = "torch")]
fn in_flag_words(e: anyhow::Error) -> anyhow::Error {
    use beltgrasp::app::train::RunError;
    match e.downcast_ref::<RunError>() {
        Some(RunError::BadName { name }) => anyhow::anyhow!("--name {name:?}: a run name is one plain folder name"),
        Some(RunError::NothingToResume { dir }) => anyhow::anyhow!("--resume: {} has no checkpoint to resume from", dir.display()),
        Some(RunError::RunExists { dir }) => {
            anyhow::anyhow!("{} already holds a run: pass --resume to continue it or --name for a new one", dir.display())
        }
        Some(RunError::ResumeAndInit) => anyhow::anyhow!("--resume and --init exclude each other"),
        None => match e.downcast_ref::<beltgrasp::learn::TrainError>() {
            Some(beltgrasp::learn::TrainError::InitNeedsPpo { algo }) => {
                anyhow::anyhow!("--init (a PPO curriculum transfer) is not available for --algo {}", algo.name())
            }
            _ => e,
        },
    }
}

#[cfg(feature = "torch")]
pub fn run(cx: &Context, a: &TrainArgs) -> anyhow::Result<()> {
    let opts = TrainOptions {
        name: a.name.clone(),
        runs_dir: a.runs_dir.clone(),
        resume: a.resume,
        init: a.init.clone(),
        algo: a.algo,
        total_steps: a.total_steps,
        noise_model: a.noise_model.clone(),
        noise_floor_m: a.noise_floor_m,
        latency_s: a.latency_ms / 1e3,
        track: a.track,
        config_path: cx.config_path.clone(),
        command_line: std::env::args().collect::<Vec<_>>().join(" "),
        seed: cx.seed,
    };
    let mut config = cx.config.clone();
    config.algo = a.algo.unwrap_or(config.algo);
    let total = a.total_steps.unwrap_or(beltgrasp::app::train::total_steps(&config));
    let bar = progress_bar(total, "{bar:32} {pos:>9}/{len} steps  {msg}  {elapsed} (eta {eta})", false);
    let mut smoothed: Option<f64> = None;
    let mut on_update = |s: &UpdateStats| {
        bar.set_position(s.global_step.min(total));
        if s.success_rate.is_finite() {
            smoothed = Some(smoothed.map_or(s.success_rate, |m| 0.8 * m + 0.2 * s.success_rate));
        }
        bar.set_message(format!("{:>6.0} steps/s  success {:>5.1}%", s.sps, 100.0 * smoothed.unwrap_or(0.0)));
    };
    let report = train(&cx.config, &opts, &mut on_update).map_err(in_flag_words)?;
    bar.finish();
    print_json(&report, true)
}
