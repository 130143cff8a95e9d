//! Checkpoints: everything needed to resume a run exactly at an update
//! boundary (weights as safetensors, Adam state, normalization statistics,
//! RNG state, counters, the resolved config), written to a temporary
//! directory and renamed into place, with a `latest` pointer replaced
//! atomically.
use std::path::{Path, PathBuf};

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::Tensor;

use crate::util::{write_file, Commit, StagedDir, WriteError};

use super::adam::Adam;
use super::agent::{Agent, AgentShape};
use super::loss::to_vec;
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
    #[error("checkpoint {path}: {error}")]
    Torch { path: PathBuf, error: tch::TchError },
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
}

const MODEL: &str = "model.safetensors";
const OPTIM: &str = "optim.safetensors";
const STATE: &str = "state.json";

/// Writes a checkpoint into `dir/<name>` (staged beside it and renamed into
/// place) and then points `dir/latest` at it.
pub fn save(dir: &Path, name: &str, agent: &Agent, adam: &Adam, state: &TrainState) -> Result<PathBuf, CheckpointError> {
    let fin = dir.join(name);
    // Dropped on an error, the staged folder is removed.
    let staged = StagedDir::new(&fin)?;
    let tmp = staged.path();
    let torch = |error| CheckpointError::Torch { path: fin.clone(), error };
    agent.vs.save(tmp.join(MODEL)).map_err(torch)?;
    let (m, v) = (Tensor::from_slice(&adam.m), Tensor::from_slice(&adam.v));
    let named: Vec<(String, &Tensor)> = vec![("m".to_string(), &m), ("v".to_string(), &v)];
    Tensor::write_safetensors(&named, tmp.join(OPTIM)).map_err(torch)?;
    let json = serde_json::to_string_pretty(state).expect("state serializes");
    std::fs::write(tmp.join(STATE), json).map_err(|error| CheckpointError::Io { path: tmp.join(STATE), what: "write", error })?;
    let fin = staged.commit(Commit::Replace)?;
    write_file(&dir.join("latest"), name)?;
    Ok(fin)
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

/// Loads weights into `agent`, refusing a checkpoint of another shape.
pub fn load_weights(dir: &Path, agent: &mut Agent, state: &TrainState) -> Result<(), CheckpointError> {
    if state.shape != agent.shape {
        return Err(CheckpointError::Invalid {
            path: dir.to_path_buf(),
            reason: format!("network shape {:?} does not match this run's {:?}", state.shape, agent.shape),
        });
    }
    agent.vs.load(dir.join(MODEL)).map_err(|error| CheckpointError::Torch { path: dir.join(MODEL), error })
}

/// Loads the Adam state saved with the weights.
pub fn load_optimizer(dir: &Path, adam: &mut Adam, state: &TrainState) -> Result<(), CheckpointError> {
    let p = dir.join(OPTIM);
    let tensors = Tensor::read_safetensors(&p).map_err(|error| CheckpointError::Torch { path: p.clone(), error })?;
    if tensors.len() != 2 {
        return Err(CheckpointError::Invalid { path: p, reason: format!("{} optimizer tensors, expected 2 (m, v)", tensors.len()) });
    }
    for (name, t) in tensors {
        let slot = match name.as_str() {
            "m" => &mut adam.m,
            "v" => &mut adam.v,
            _ => return Err(CheckpointError::Invalid { path: p.clone(), reason: format!("unexpected tensor {name}") }),
        };
        if t.size() != [slot.len() as i64] || t.kind() != tch::Kind::Float {
            return Err(CheckpointError::Invalid {
                path: p.clone(),
                reason: format!("{name} has shape {:?} ({:?}), expected [{}] (Float)", t.size(), t.kind(), slot.len()),
            });
        }
        *slot = to_vec(&t);
    }
    adam.step = state.adam_step;
    Ok(())
}
