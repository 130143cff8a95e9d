//! What a training run is given and what it returns, for every learner:
//! the setup, the summary, the error, and the run's metrics files.
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Serialize;

use super::logger::{RunLogger, UpdateStats};
use crate::env::{EnvError, EnvSpec};
use crate::rl::checkpoint::CheckpointError;
use crate::rl::{Algo, PpoConfig};
use crate::robot::Panda;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("run folder {path}: {reason}")]
    Run { path: PathBuf, reason: String },
    /// A start from another run's weights is PPO's curriculum transfer.
    #[error("{} cannot start from another run's weights: that transfer is PPO's (its curriculum)", algo.name())]
    InitNeedsPpo { algo: Algo },
    #[error("{0}")]
    Torch(#[from] tch::TchError),
}

/// Everything a training run needs.
pub struct TrainSetup<'a> {
    pub panda: Arc<Panda>,
    /// The environments (all alike).
    pub spec: EnvSpec,
    pub ppo: PpoConfig,
    pub seed: u64,
    pub run_dir: PathBuf,
    /// The resolved config as TOML (saved with every checkpoint).
    pub config_toml: String,
    /// Continue from the run's latest checkpoint.
    pub resume: bool,
    /// Start from another run's weights and normalization (curriculum transfer).
    pub init: Option<PathBuf>,
    /// Called after every update.
    pub on_update: &'a mut dyn FnMut(&UpdateStats),
}

/// The result of a run.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    pub updates: u64,
    pub global_step: u64,
    pub wall_s: f64,
    pub last_checkpoint: PathBuf,
}

/// The run's metrics files, cut back to the checkpoint's `row` (update) and
/// `global_step` first: what a killed run logged after its last checkpoint
/// (or, with none, at all) is logged again.
pub fn open_metrics(run_dir: &Path, row: u64, global_step: u64) -> Result<RunLogger, TrainError> {
    let failed = |what: &str, e: &dyn std::fmt::Display| TrainError::Run { path: run_dir.to_path_buf(), reason: format!("{what}: {e}") };
    super::logger::truncate_to(run_dir, row, global_step).map_err(|e| failed("cannot cut the logs back to the checkpoint", &e))?;
    std::fs::create_dir_all(run_dir).map_err(|e| failed("cannot create it", &e))?;
    RunLogger::open(run_dir, unix_time()).map_err(|e| failed("cannot open metrics", &e))
}

/// Writes one row of metrics.
pub fn log_row(logger: &mut RunLogger, run_dir: &Path, stats: &UpdateStats) -> Result<(), TrainError> {
    logger
        .log(stats, unix_time())
        .map_err(|e| TrainError::Run { path: run_dir.to_path_buf(), reason: format!("cannot write metrics: {e}") })
}

pub(crate) fn unix_time() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}
