//! The episodes in flight at a checkpoint: each env's actions since its
//! episode began, as `episodes.safetensors` (one F32 `[steps, ACT_DIM]`
//! tensor per env, `env0`, `env1`, ...). A Bullet world cannot be saved, but
//! an episode is a function of its seed and its actions, so a resumed run
//! replays them (`VecEnv::replay`) and goes on as the stopped one would have.
use std::path::Path;

use safetensors::tensor::{Dtype, TensorView};

use super::checkpoint::CheckpointError;
use crate::env::ACT_DIM;

/// The file's name in a checkpoint folder.
pub(crate) const EPISODES: &str = "episodes.safetensors";

/// The trails (one per env, steps x `ACT_DIM`) as a safetensors file's bytes.
pub fn to_bytes(trails: &[Vec<f32>]) -> Vec<u8> {
    let data: Vec<(String, Vec<u8>, Vec<usize>)> = trails
        .iter()
        .enumerate()
        .map(|(i, t)| (format!("env{i}"), t.iter().flat_map(|v| v.to_le_bytes()).collect(), vec![t.len() / ACT_DIM, ACT_DIM]))
        .collect();
    let views: Vec<(&str, TensorView)> = data
        .iter()
        .map(|(name, bytes, shape)| (name.as_str(), TensorView::new(Dtype::F32, shape.clone(), bytes).expect("the shape matches the data")))
        .collect();
    safetensors::serialize(views, &None).expect("f32 tensors serialize")
}

/// Reads what `to_bytes` wrote for `envs` envs whose episodes last at most
/// `max_steps` actions (one in flight has taken fewer); `path` is named in
/// the error.
pub fn from_bytes(bytes: &[u8], envs: usize, max_steps: usize, path: &Path) -> Result<Vec<Vec<f32>>, CheckpointError> {
    let bad = |reason: String| CheckpointError::Invalid { path: path.to_path_buf(), reason: format!("episodes in flight: {reason}") };
    let file = safetensors::SafeTensors::deserialize(bytes).map_err(|e| bad(e.to_string()))?;
    if file.len() != envs {
        return Err(bad(format!("{} envs, this run has {envs}", file.len())));
    }
    (0..envs)
        .map(|i| {
            let name = format!("env{i}");
            let t = file.tensor(&name).map_err(|e| bad(format!("{name}: {e}")))?;
            let steps = t.shape().first().copied().unwrap_or(0);
            if t.dtype() != Dtype::F32 || t.shape() != [steps, ACT_DIM] || steps >= max_steps {
                return Err(bad(format!("{name} is {:?} {:?}, expected F32 [steps < {max_steps}, {ACT_DIM}]", t.dtype(), t.shape())));
            }
            let actions: Vec<f32> = t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
            if let Some(a) = actions.iter().find(|a| !(-1.0..=1.0).contains(*a)) {
                return Err(bad(format!("{name} holds the action {a}, outside [-1, 1]")));
            }
            Ok(actions)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trails_round_trip_including_an_empty_one() {
        let trails = vec![vec![0.5; 3 * ACT_DIM], vec![], (0..ACT_DIM).map(|k| k as f32 / 10.0 - 0.3).collect()];
        let back = from_bytes(&to_bytes(&trails), 3, 10, Path::new("e.safetensors")).unwrap();
        assert_eq!(back, trails);
    }

    #[test]
    fn a_trail_of_another_run_or_a_broken_file_is_refused_naming_the_file() {
        let p = Path::new("ckpt/episodes.safetensors");
        let bytes = to_bytes(&[vec![0.0; 4 * ACT_DIM], vec![0.1; ACT_DIM]]);
        let err = |r: Result<Vec<Vec<f32>>, CheckpointError>| r.unwrap_err().to_string();
        let e = err(from_bytes(&bytes, 3, 10, p));
        assert!(e.contains("ckpt/episodes.safetensors") && e.contains("2 envs, this run has 3"), "{e}");
        // An episode in flight has taken fewer actions than an episode lasts.
        let e = err(from_bytes(&bytes, 2, 4, p));
        assert!(e.contains("env0") && e.contains("steps < 4"), "{e}");
        let e = err(from_bytes(&to_bytes(&[vec![2.0; ACT_DIM]]), 1, 10, p));
        assert!(e.contains("outside [-1, 1]"), "{e}");
        let e = err(from_bytes(&to_bytes(&[vec![f32::NAN; ACT_DIM]]), 1, 10, p));
        assert!(e.contains("NaN"), "{e}");
        let e = err(from_bytes(&bytes[..bytes.len() / 2], 2, 10, p));
        assert!(e.contains("ckpt/episodes.safetensors"), "{e}");
    }
}
