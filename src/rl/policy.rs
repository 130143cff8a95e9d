//! A trained policy without libtorch: the actor's and the critic's forward
//! pass in plain Rust over a copy of the weights (`PolicySnapshot`), and a
//! checkpoint's policy read straight from its safetensors file (`Policy`).
//! The rollout's forward passes (a few rows each) use the snapshot to skip
//! torch's per-operation cost; `eval`, `bench perception` and the torch-free
//! build act through `Policy`, so every build takes the same actions.
use std::path::{Path, PathBuf};

use crate::env::ACT_DIM;

use super::checkpoint::{self, CheckpointError, TrainState};
use super::normalize::RunningMeanStd;

/// One linear layer's parameters as plain vectors, the weight transposed
/// ([in][out]) so that the inner loop runs over the outputs.
pub struct Dense {
    inputs: usize,
    outputs: usize,
    w_t: Vec<f32>,
    b: Vec<f32>,
}

impl Dense {
    /// From torch's layout: `w` row-major [outputs][inputs], `b` [outputs].
    pub fn new(inputs: usize, outputs: usize, w: &[f32], b: Vec<f32>) -> Dense {
        assert_eq!((w.len(), b.len()), (inputs * outputs, outputs), "a {outputs} x {inputs} layer");
        let w_t = (0..inputs * outputs).map(|i| w[(i % outputs) * inputs + i / outputs]).collect();
        Dense { inputs, outputs, w_t, b }
    }

    /// y = x W^T + b for one row, then ReLU when `relu`.
    fn row(&self, x: &[f32], y: &mut [f32], relu: bool) {
        y.fill(0.0);
        for (k, &xk) in x.iter().enumerate() {
            for (yj, &w) in y.iter_mut().zip(&self.w_t[k * self.outputs..(k + 1) * self.outputs]) {
                *yj += xk * w;
            }
        }
        for (yj, &b) in y.iter_mut().zip(&self.b) {
            *yj += b;
            if relu {
                *yj = yj.max(0.0);
            }
        }
    }
}

/// The actor's and the critic's forward pass in plain Rust, on a copy of
/// the weights. Equal to the torch forward within float rounding (f32 sums
/// in input order; tested in `agent`).
pub struct PolicySnapshot {
    pub(crate) actor: [Dense; 3],
    pub(crate) critic: [Dense; 3],
}

impl PolicySnapshot {
    /// Runs an MLP on `rows` rows of `obs` into `out` (rows x outputs).
    pub(crate) fn mlp(layers: &[Dense; 3], tanh_out: bool, obs: &[f32], out: &mut [f32]) {
        let [l0, l1, l2] = layers;
        let rows = obs.len() / l0.inputs;
        assert_eq!(out.len(), rows * l2.outputs, "output buffer of {rows} rows");
        let (mut h0, mut h1) = (vec![0.0f32; l0.outputs], vec![0.0f32; l1.outputs]);
        for (x, y) in obs.chunks_exact(l0.inputs).zip(out.chunks_exact_mut(l2.outputs)) {
            l0.row(x, &mut h0, true);
            l1.row(&h0, &mut h1, true);
            l2.row(&h1, y, false);
            if tanh_out {
                y.iter_mut().for_each(|v| *v = v.tanh());
            }
        }
    }

    /// Mean actions (rows x act_dim) for the observations (rows x obs_dim).
    pub fn mean(&self, obs: &[f32]) -> Vec<f32> {
        let mut out = vec![0.0; obs.len() / self.actor[0].inputs * self.actor[2].outputs];
        Self::mlp(&self.actor, true, obs, &mut out);
        out
    }

    /// State values, one per row.
    pub fn value(&self, obs: &[f32]) -> Vec<f32> {
        let mut out = vec![0.0; obs.len() / self.critic[0].inputs];
        Self::mlp(&self.critic, false, obs, &mut out);
        out
    }
}

/// A checkpoint's policy: the networks, the action noise's standard
/// deviation and the observation statistics it was trained with.
pub struct Policy {
    /// The actor's three layers (tanh on the last): PPO's mean, SAC's
    /// squashed mean, TD3's and DDPG's deterministic action.
    pub(crate) actor: [Dense; 3],
    /// The action noise's standard deviation, one per action dimension:
    /// PPO's exp(log_std), TD3's and DDPG's exploration noise; None for SAC,
    /// whose noise depends on the state.
    pub std: Option<Vec<f32>>,
    pub obs_rms: Option<RunningMeanStd>,
}

/// What `Policy::load` read.
pub struct SavedPolicy {
    pub policy: Policy,
    pub state: TrainState,
    /// The checkpoint folder the path resolved to.
    pub dir: PathBuf,
}

impl Policy {
    /// Reads a checkpoint folder, a run folder or its checkpoints/ folder
    /// (as `checkpoint::resolve`), refusing one of other observation or
    /// action sizes, a missing or misshapen tensor, or a corrupt file.
    pub fn load(path: &Path) -> Result<SavedPolicy, CheckpointError> {
        let dir = checkpoint::resolve(path)?;
        let state = checkpoint::read_state(&dir)?;
        checkpoint::check_sizes(&dir, &state)?;
        let file = dir.join(checkpoint::MODEL);
        let invalid = |reason: String| CheckpointError::Invalid { path: file.clone(), reason };
        let bytes = std::fs::read(&file).map_err(|error| CheckpointError::Io { path: file.clone(), what: "read", error })?;
        let tensors = safetensors::SafeTensors::deserialize(&bytes).map_err(|e| invalid(format!("not a safetensors file: {e:?}")))?;
        let read = |name: &str, shape: &[usize]| -> Result<Vec<f32>, CheckpointError> {
            let t = tensors.tensor(name).map_err(|_| invalid(format!("no tensor {name}")))?;
            if t.dtype() != safetensors::Dtype::F32 || t.shape() != shape {
                return Err(invalid(format!("{name} is {:?} of shape {:?}, expected F32 of shape {shape:?}", t.dtype(), t.shape())));
            }
            Ok(checkpoint::f32s(t.data()).collect())
        };
        let (h, o, a) = (state.shape.hidden as usize, state.shape.obs_dim as usize, ACT_DIM);
        let dense = |name: String, inputs: usize, outputs: usize| -> Result<Dense, CheckpointError> {
            let w = read(&format!("{name}.weight"), &[outputs, inputs])?;
            Ok(Dense::new(inputs, outputs, &w, read(&format!("{name}.bias"), &[outputs])?))
        };
        let net = |root: &str, head: &str, outputs: usize| -> Result<[Dense; 3], CheckpointError> {
            Ok([dense(format!("{root}.l0"), o, h)?, dense(format!("{root}.l1"), h, h)?, dense(format!("{root}.{head}"), h, outputs)?])
        };
        let actor = net("actor", "mean", a)?;
        let std = match state.algo {
            super::Algo::Sac => None,
            _ => Some(read("log_std", &[a])?.into_iter().map(f32::exp).collect()),
        };
        let policy = Policy { actor, std, obs_rms: state.obs_rms.clone() };
        Ok(SavedPolicy { policy, state, dir })
    }

    /// Floats per observation the policy takes.
    pub fn obs_dim(&self) -> usize {
        self.actor[0].inputs
    }

    /// The deterministic action (the actor's tanh-bounded mean) for one
    /// observation of `obs_dim` floats, normalized with the policy's
    /// statistics clipped at `clip_obs`.
    pub fn act(&self, obs: &[f32], clip_obs: f64) -> [f32; ACT_DIM] {
        assert_eq!(obs.len(), self.obs_dim(), "an observation of the policy's layout");
        let mut o = obs.to_vec();
        if let Some(rms) = &self.obs_rms {
            rms.normalize(&mut o, clip_obs);
        }
        let mut mean = [0.0; ACT_DIM];
        PolicySnapshot::mlp(&self.actor, true, &o, &mut mean);
        mean
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stage1() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("models/stage1/checkpoints/update-000489")
    }

    /// A copy of models/stage1's checkpoint whose model.safetensors is `edit`ed.
    fn edited(name: &str, edit: impl FnOnce(Vec<u8>) -> Vec<u8>) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("beltgrasp-rl-policy-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(stage1().join(checkpoint::STATE), dir.join(checkpoint::STATE)).unwrap();
        let model = std::fs::read(stage1().join(checkpoint::MODEL)).unwrap();
        std::fs::write(dir.join(checkpoint::MODEL), edit(model)).unwrap();
        dir
    }

    fn invalid_reason(dir: &Path) -> String {
        match Policy::load(dir) {
            Err(CheckpointError::Invalid { path, reason }) => {
                assert_eq!(path, dir.join(checkpoint::MODEL), "the error names the file");
                reason
            }
            Err(other) => panic!("expected an invalid checkpoint, got {other}"),
            Ok(_) => panic!("a broken model.safetensors loaded"),
        }
    }

    #[test]
    fn the_committed_policy_loads_and_acts_in_bounds() {
        let saved = Policy::load(&stage1()).unwrap();
        assert_eq!(saved.dir, stage1());
        let std = saved.policy.std.as_ref().expect("a PPO policy's noise");
        assert_eq!(std.len(), ACT_DIM);
        assert!(std.iter().all(|s| s.is_finite() && *s > 0.0));
        assert!(saved.policy.obs_rms.is_some());
        // At the statistics' mean the normalized observation is zero.
        let rms = saved.policy.obs_rms.as_ref().unwrap();
        let obs: Vec<f32> = rms.mean.iter().map(|m| *m as f32).collect();
        let act = saved.policy.act(&obs, 10.0);
        assert!(act.iter().all(|a| a.abs() < 1.0) && act.iter().any(|a| *a != 0.0), "tanh-bounded: {act:?}");
        // The run folder resolves to the same checkpoint.
        let again = Policy::load(&stage1().join("../..")).unwrap();
        assert_eq!(again.policy.act(&obs, 10.0), act);
    }

    #[test]
    fn a_broken_weights_file_is_refused_naming_it() {
        let dir = edited("truncated", |b| b[..b.len() / 2].to_vec());
        assert!(invalid_reason(&dir).contains("not a safetensors file"));
        let dir = edited("garbage", |_| b"not a tensor file at all".to_vec());
        assert!(invalid_reason(&dir).contains("not a safetensors file"));
        // A tensor renamed in the header: the policy misses it.
        let dir = edited("renamed", |b| replaced(b, b"actor.l1.weight", b"actor.l1.wxight"));
        assert_eq!(invalid_reason(&dir), "no tensor actor.l1.weight");
        // A weight of the right size but transposed.
        let dir = edited("transposed", |b| replaced(b, b"[64,15]", b"[15,64]"));
        assert!(invalid_reason(&dir).contains("expected F32 of shape [64, 15]"), "{}", invalid_reason(&dir));
    }

    /// `b` with the first `from` replaced by `to` (of the same length).
    fn replaced(mut b: Vec<u8>, from: &[u8], to: &[u8]) -> Vec<u8> {
        let at = b.windows(from.len()).position(|w| w == from).expect("the pattern is in the header");
        b[at..at + to.len()].copy_from_slice(to);
        b
    }
}
