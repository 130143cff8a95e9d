//! `beltgrasp train`: PPO (or SAC, TD3, DDPG) on the config's stage, with a
//! progress bar. Its flags; the handler is torch.rs's `train`.
use std::path::PathBuf;

use clap::Args;

use super::values::number_in;

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Run name: outputs go to <runs-dir>/<name>/ (default: stage name from the config file, else "default").
    #[arg(long)]
    pub(super) name: Option<String>,
    /// The folder the runs go in.
    #[arg(long, default_value = "runs")]
    pub(super) runs_dir: PathBuf,
    /// Continue the run from its latest checkpoint.
    #[arg(long, conflicts_with = "init")]
    pub(super) resume: bool,
    /// Start from another run's checkpoint (curriculum transfer).
    #[arg(long)]
    pub(super) init: Option<PathBuf>,
    /// The learner, in place of the config's `algo`: ppo ([ppo]), or sac, td3, ddpg ([offpolicy]).
    #[arg(long, value_enum)]
    pub(super) algo: Option<beltgrasp::rl::Algo>,
    /// Override the learner's total_steps (ppo.total_steps or offpolicy.total_steps).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub(super) total_steps: Option<u64>,
    /// Set [env.perception] to the error model a calibration fitted
    /// (`calibrate --out DIR`): bias and noise per axis, missed frames.
    #[arg(long)]
    pub(super) noise_model: Option<PathBuf>,
    /// With --noise-model: each axis's noise standard deviation is at least this (m). The
    /// study's cylinders understate what cans, other objects and the closing hand cause, and
    /// Stage 1's object never moves in x or z, so without a floor the observation statistics
    /// make a millimetre of error look like tens of sigmas.
    #[arg(long, default_value_t = 0.002, value_parser = number_in(0.0, 0.05, true, " m"))]
    pub(super) noise_floor_m: f64,
    /// With --noise-model: each frame is seen this long after it was taken (ms), as the
    /// camera pipeline's processing delays it (`bench perception`).
    #[arg(long, default_value_t = 0.0, requires = "noise_model", value_parser = number_in(0.0, 1000.0, false, " ms"))]
    pub(super) latency_ms: f64,
    /// With --noise-model: the frames pass through the camera pipeline's track and the
    /// policy sees its prediction for each step (as `eval --perception full` does by default).
    #[arg(long, requires = "noise_model")]
    pub(super) track: bool,
}
