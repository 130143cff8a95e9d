//! Checkpoints: everything needed to resume a run exactly at an update
//! boundary (weights as safetensors, Adam state, normalization statistics,
//! RNG state, counters, the resolved config), written to a temporary
//! directory and renamed into place, with a `latest` pointer replaced
//! atomically. This file is the layout and its JSON part, torch-free;
//! `weights` writes and reads the learner's tensors.
use std::path::{Path, PathBuf};

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::env::{ObsLayout, ACT_DIM};
use crate::util::WriteError;

use super::normalize::{RewardScaler, RunningMeanStd};

/// Version of the checkpoint layout.
pub const FORMAT_VERSION: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("checkpoint {path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error("checkpoint {path}: cannot {what}: {error}")]
    Io { path: PathBuf, what: &'static str, error: std::io::Error },
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The learner's tensor library could not write or read a file (its message).
    #[error("checkpoint {path}: {error}")]
    Torch { path: PathBuf, error: String },
}

/// Network sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct AgentShape {
    pub obs_dim: i64,
    pub act_dim: i64,
    pub hidden: i64,
}

/// The RNG's exact position.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RngState {
    pub seed: [u8; 32],
    pub stream: u64,
    pub word_pos: u128,
}

impl RngState {
    pub fn of(rng: &ChaCha8Rng) -> RngState {
        RngState { seed: rng.get_seed(), stream: rng.get_stream(), word_pos: rng.get_word_pos() }
    }

    pub fn restore(&self) -> ChaCha8Rng {
        use rand::SeedableRng;
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos);
        rng
    }
}

/// The JSON part of a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    pub format_version: u32,
    pub shape: AgentShape,
    pub update: u64,
    pub global_step: u64,
    pub adam_step: i64,
    pub obs_rms: Option<RunningMeanStd>,
    pub reward_scaler: Option<RewardScaler>,
    pub rng: RngState,
    pub episode_counts: Vec<u64>,
    pub wall_s: f64,
    /// The resolved config of the run, as TOML.
    pub config_toml: String,
    /// The learner (checkpoints before there was a choice are PPO's).
    #[serde(default)]
    pub algo: super::Algo,
    /// The off-policy learners' counters beyond PPO's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offpolicy: Option<OffPolicyState>,
    /// The episodes in flight are in the checkpoint (`episodes.safetensors`,
    /// PPO's): a resumed run replays them. Without it (older checkpoints) a
    /// resumed run starts fresh episodes.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub episodes_in_flight: bool,
    /// The run's `--seed` (its envs' episode seeds derive from it); older
    /// checkpoints lack it and are not checked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

impl TrainState {
    /// Why a run of `config_toml` and `seed` may not resume from this state
    /// (None: it may).
    pub fn refuses_resume(&self, config_toml: &str, seed: u64) -> Option<String> {
        if self.config_toml != config_toml {
            return Some("the run's saved config differs from this one; resume with the run's own config (its config.toml)".into());
        }
        match self.seed {
            Some(s) if s != seed => Some(format!("the run was started with seed {s}, this one has {seed}: resume it with seed {s}")),
            _ => None,
        }
    }
}

/// What an off-policy checkpoint holds beside `TrainState`'s common fields
/// (`update` counts metrics rows, `adam_step` is the critics' optimizer's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OffPolicyState {
    /// Gradient steps of the critics taken, and the fraction of one owed.
    pub critic_updates: u64,
    pub owed_updates: f64,
    /// Adam's step counts of the actor and the temperature.
    pub actor_adam_step: i64,
    pub alpha_adam_step: i64,
    /// The replay buffer is in the checkpoint (`replay.safetensors`).
    pub has_replay: bool,
}

/// The files of a checkpoint folder: the networks, Adam's moments, the rest.
pub const MODEL: &str = "model.safetensors";
pub const OPTIM: &str = "optim.safetensors";
pub const STATE: &str = "state.json";

/// f32s as the little-endian bytes of a safetensors F32 tensor.
pub fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The f32s of a safetensors F32 tensor's little-endian bytes.
pub fn f32s(bytes: &[u8]) -> impl Iterator<Item = f32> + '_ {
    bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
}

/// Resolves a checkpoint path: a checkpoint folder, a run's `checkpoints/`
/// folder (its `latest`), or a run folder.
pub fn resolve(path: &Path) -> Result<PathBuf, CheckpointError> {
    let invalid = |reason: String| CheckpointError::Invalid { path: path.to_path_buf(), reason };
    if path.join(STATE).is_file() {
        return Ok(path.to_path_buf());
    }
    for base in [path.to_path_buf(), path.join("checkpoints")] {
        let latest = base.join("latest");
        if latest.is_file() {
            let name = std::fs::read_to_string(&latest).map_err(|e| invalid(format!("cannot read latest: {e}")))?;
            let p = base.join(name.trim());
            if p.join(STATE).is_file() {
                return Ok(p);
            }
            return Err(invalid(format!("latest names {}, which has no state.json", p.display())));
        }
    }
    Err(invalid("not a checkpoint (no state.json, no checkpoints/latest)".into()))
}

/// Reads the state and checks its version.
pub fn read_state(dir: &Path) -> Result<TrainState, CheckpointError> {
    let p = dir.join(STATE);
    let text = std::fs::read_to_string(&p).map_err(|error| CheckpointError::Io { path: p.clone(), what: "read", error })?;
    let state: TrainState = serde_json::from_str(&text)
        .map_err(|e| CheckpointError::Invalid { path: p.clone(), reason: format!("state.json is corrupt: {e}") })?;
    if state.format_version != FORMAT_VERSION {
        return Err(CheckpointError::Invalid {
            path: p,
            reason: format!("format version {} (this build reads {FORMAT_VERSION})", state.format_version),
        });
    }
    Ok(state)
}

/// The state of the checkpoint `path` resolves to (as `resolve`).
pub fn latest_state(path: &Path) -> Result<TrainState, CheckpointError> {
    read_state(&resolve(path)?)
}

/// Refuses a checkpoint whose observation or action sizes no layout of this build has.
pub fn check_sizes(dir: &Path, state: &TrainState) -> Result<(), CheckpointError> {
    let obs_ok = usize::try_from(state.shape.obs_dim).ok().and_then(ObsLayout::of_dim).is_some();
    if !obs_ok || state.shape.act_dim != ACT_DIM as i64 {
        return Err(CheckpointError::Invalid {
            path: dir.to_path_buf(),
            reason: format!(
                "observation/action sizes {}/{} are not this build's ({} or {} / {ACT_DIM})",
                state.shape.obs_dim,
                state.shape.act_dim,
                ObsLayout::Paper.dim(),
                ObsLayout::Speed.dim()
            ),
        });
    }
    Ok(())
}
