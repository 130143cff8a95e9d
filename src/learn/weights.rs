//! The learner's tensors in a checkpoint (torch): the networks' VarStore and
//! Adam's moments as safetensors, staged with the JSON state and renamed
//! into place; and reading them back.
use std::path::{Path, PathBuf};

use tch::Tensor;

use crate::util::{write_file, Commit, StagedDir};

use super::adam::Adam;
use super::agent::Agent;
use super::loss::to_vec;
use crate::rl::checkpoint::{CheckpointError, TrainState, MODEL, OPTIM, STATE};

/// Writes a checkpoint into `dir/<name>` (staged beside it and renamed into
/// place) with `extra` files by name, and then points `dir/latest` at it.
pub fn save(
    dir: &Path,
    name: &str,
    agent: &Agent,
    adam: &Adam,
    extra: &[(&str, Vec<u8>)],
    state: &TrainState,
) -> Result<PathBuf, CheckpointError> {
    let (m, v) = (Tensor::from_slice(&adam.m), Tensor::from_slice(&adam.v));
    save_files(dir, name, &agent.vs, &[("m".to_string(), m), ("v".to_string(), v)], extra, state)
}

/// The checkpoint writer of every learner: `vs` as model.safetensors, the
/// optimizer tensors as optim.safetensors, `extra` files by name, the state
/// as state.json, all staged and renamed into `dir/<name>`, then `latest`.
pub(crate) fn save_files(
    dir: &Path,
    name: &str,
    vs: &tch::nn::VarStore,
    optim: &[(String, Tensor)],
    extra: &[(&str, Vec<u8>)],
    state: &TrainState,
) -> Result<PathBuf, CheckpointError> {
    let fin = dir.join(name);
    // Dropped on an error, the staged folder is removed.
    let staged = StagedDir::new(&fin)?;
    let tmp = staged.path();
    let torch = |error: tch::TchError| CheckpointError::Torch { path: fin.clone(), error: error.to_string() };
    vs.save(tmp.join(MODEL)).map_err(torch)?;
    Tensor::write_safetensors(optim, tmp.join(OPTIM)).map_err(torch)?;
    let json = serde_json::to_string_pretty(state).expect("state serializes");
    for (file, bytes) in extra.iter().map(|(f, b)| (*f, b.as_slice())).chain([(STATE, json.as_bytes())]) {
        std::fs::write(tmp.join(file), bytes).map_err(|error| CheckpointError::Io { path: tmp.join(file), what: "write", error })?;
    }
    let fin = staged.commit(Commit::Replace)?;
    write_file(&dir.join("latest"), name)?;
    Ok(fin)
}

/// Loads weights into `agent`, refusing a checkpoint of another shape.
pub fn load_weights(dir: &Path, agent: &mut Agent, state: &TrainState) -> Result<(), CheckpointError> {
    if state.shape != agent.shape {
        return Err(CheckpointError::Invalid {
            path: dir.to_path_buf(),
            reason: format!("network shape {:?} does not match this run's {:?}", state.shape, agent.shape),
        });
    }
    agent.vs.load(dir.join(MODEL)).map_err(|error| CheckpointError::Torch { path: dir.join(MODEL), error: error.to_string() })
}

/// Loads the Adam state saved with the weights.
pub fn load_optimizer(dir: &Path, adam: &mut Adam, state: &TrainState) -> Result<(), CheckpointError> {
    let p = dir.join(OPTIM);
    let tensors = Tensor::read_safetensors(&p).map_err(|error| CheckpointError::Torch { path: p.clone(), error: error.to_string() })?;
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
