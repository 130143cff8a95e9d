//! The episodes in flight at a checkpoint: each env's actions since its
//! episode began and the observation they led to, as `episodes.safetensors`
//! (one F32 `[steps, ACT_DIM]` tensor per env, `env0`, `env1`, ..., and
//! `obs`, `[envs, obs_dim]`). A Bullet world cannot be saved, but an episode
//! is a function of its seed and its actions, so a resumed run replays them
//! (`VecEnv::replay`) and checks that it stands where the stopped one stood.
use std::path::Path;

use safetensors::tensor::{Dtype, TensorView};

use crate::env::ACT_DIM;
use crate::rl::checkpoint::{f32_bytes, f32s, CheckpointError};

/// The file's name in a checkpoint folder.
pub(crate) const EPISODES: &str = "episodes.safetensors";

/// The episodes in flight, read back.
#[derive(Debug, Clone, PartialEq)]
pub struct InFlight {
    /// Each env's actions since its episode began (steps x `ACT_DIM`).
    pub actions: Vec<Vec<f32>>,
    /// Each env's observation after them (envs x obs_dim).
    pub obs: Vec<f32>,
}

/// The trails (one per env, steps x `ACT_DIM`) and the envs' observations
/// (envs x `obs_dim`) as a safetensors file's bytes.
pub fn to_bytes(trails: &[Vec<f32>], obs: &[f32], obs_dim: usize) -> Vec<u8> {
    let mut data: Vec<(String, Vec<u8>, Vec<usize>)> =
        trails.iter().enumerate().map(|(i, t)| (format!("env{i}"), f32_bytes(t), vec![t.len() / ACT_DIM, ACT_DIM])).collect();
    data.push(("obs".into(), f32_bytes(obs), vec![obs.len() / obs_dim, obs_dim]));
    let views: Vec<(&str, TensorView)> = data
        .iter()
        .map(|(name, bytes, shape)| (name.as_str(), TensorView::new(Dtype::F32, shape.clone(), bytes).expect("the shape matches the data")))
        .collect();
    safetensors::serialize(views, &None).expect("f32 tensors serialize")
}

/// Reads what `to_bytes` wrote for `envs` envs of `obs_dim` floats whose
/// episodes last at most `max_steps` actions (one in flight has taken
/// fewer); `path` is named in the error.
pub fn from_bytes(bytes: &[u8], envs: usize, obs_dim: usize, max_steps: usize, path: &Path) -> Result<InFlight, CheckpointError> {
    let bad = |reason: String| CheckpointError::Invalid { path: path.to_path_buf(), reason: format!("episodes in flight: {reason}") };
    let file = safetensors::SafeTensors::deserialize(bytes).map_err(|e| bad(e.to_string()))?;
    if file.len() != envs + 1 {
        return Err(bad(format!("{} envs, this run has {envs}", file.len().saturating_sub(1))));
    }
    let obs = file.tensor("obs").map_err(|e| bad(format!("obs: {e}")))?;
    if obs.dtype() != Dtype::F32 || obs.shape() != [envs, obs_dim] {
        return Err(bad(format!("obs is {:?} {:?}, expected F32 [{envs}, {obs_dim}]", obs.dtype(), obs.shape())));
    }
    let actions = (0..envs)
        .map(|i| {
            let name = format!("env{i}");
            let t = file.tensor(&name).map_err(|e| bad(format!("{name}: {e}")))?;
            let steps = t.shape().first().copied().unwrap_or(0);
            if t.dtype() != Dtype::F32 || t.shape() != [steps, ACT_DIM] || steps >= max_steps {
                return Err(bad(format!("{name} is {:?} {:?}, expected F32 [steps < {max_steps}, {ACT_DIM}]", t.dtype(), t.shape())));
            }
            let actions: Vec<f32> = f32s(t.data()).collect();
            if let Some(a) = actions.iter().find(|a| !(-1.0..=1.0).contains(*a)) {
                return Err(bad(format!("{name} holds the action {a}, outside [-1, 1]")));
            }
            Ok(actions)
        })
        .collect::<Result<_, _>>()?;
    Ok(InFlight { actions, obs: f32s(obs.data()).collect() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trails_and_observations_round_trip_including_an_empty_trail() {
        let trails = vec![vec![0.5; 3 * ACT_DIM], vec![], (0..ACT_DIM).map(|k| k as f32 / 10.0 - 0.3).collect()];
        let obs: Vec<f32> = (0..6).map(|i| i as f32 * 1.5 - 2.0).collect();
        let back = from_bytes(&to_bytes(&trails, &obs, 2), 3, 2, 10, Path::new("e.safetensors")).unwrap();
        assert_eq!(back, InFlight { actions: trails, obs });
    }

    #[test]
    fn a_trail_of_another_run_or_a_broken_file_is_refused_naming_the_file() {
        let p = Path::new("ckpt/episodes.safetensors");
        let one = |a: f32| to_bytes(&[vec![a; ACT_DIM]], &[0.0; 3], 3);
        let bytes = to_bytes(&[vec![0.0; 4 * ACT_DIM], vec![0.1; ACT_DIM]], &[0.0; 6], 3);
        let err = |r: Result<InFlight, CheckpointError>| r.unwrap_err().to_string();
        let e = err(from_bytes(&bytes, 3, 3, 10, p));
        assert!(e.contains("ckpt/episodes.safetensors") && e.contains("2 envs, this run has 3"), "{e}");
        let e = err(from_bytes(&bytes, 2, 4, 10, p));
        assert!(e.contains("obs is F32 [2, 3], expected F32 [2, 4]"), "{e}");
        // An episode in flight has taken fewer actions than an episode lasts.
        let e = err(from_bytes(&bytes, 2, 3, 4, p));
        assert!(e.contains("env0") && e.contains("steps < 4"), "{e}");
        let e = err(from_bytes(&one(2.0), 1, 3, 10, p));
        assert!(e.contains("outside [-1, 1]"), "{e}");
        let e = err(from_bytes(&one(f32::NAN), 1, 3, 10, p));
        assert!(e.contains("NaN"), "{e}");
        let e = err(from_bytes(&bytes[..bytes.len() / 2], 2, 3, 10, p));
        assert!(e.contains("ckpt/episodes.safetensors"), "{e}");
    }
}
