//! The handlers of the commands (and the parts of commands) that need
//! libtorch: the learner, the detector, the calibration. Built with the
//! `torch` feature only; a build without it has torch_absent.rs in this
//! file's place, which hands these command lines to the torch build.
use beltgrasp::app::train::{train as run_training, TrainOptions};
use beltgrasp::learn::UpdateStats;

use super::train::TrainArgs;
use super::{print_json, progress_bar, Context};

/// This is the torch build: every command runs here.
pub fn hand_off() -> anyhow::Result<()> {
    Ok(())
}

// ---- train ----

/// A run that cannot start as asked, said in the words of the flags that ask.
fn train_error_in_flag_words(e: anyhow::Error) -> anyhow::Error {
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

pub fn train(cx: &Context, a: &TrainArgs) -> anyhow::Result<()> {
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
    let report = run_training(&cx.config, &opts, &mut on_update).map_err(train_error_in_flag_words)?;
    bar.finish();
    print_json(&report, true)
}
