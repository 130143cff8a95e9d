//! One update's worth of experience: the rollout storage (steps x envs,
//! row-major by step, reused every update), its collection from the
//! vectorized env, and the observation / reward normalization it applies.
use std::time::Instant;

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use tch::Tensor;

use super::agent::Agent;
use super::gae::Transitions;
use super::loss::to_vec;
use crate::env::{EnvError, VecEnv, ACT_DIM};
use crate::rl::PolicySnapshot;
use crate::rl::{RewardScaler, RunningMeanStd};

/// The rollout's transitions. Row `t * envs + e` is env `e` at step `t`.
pub struct Rollout {
    pub envs: usize,
    /// Floats per observation (the env's `ObsLayout`).
    pub obs_dim: usize,
    /// Normalized observations the actions were taken from (rows x obs_dim).
    pub obs: Vec<f32>,
    /// Sampled actions before clipping (rows x ACT_DIM).
    pub actions: Vec<f32>,
    pub logprobs: Vec<f32>,
    /// Rewards after scaling.
    pub rewards: Vec<f32>,
    pub values: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// The value of the final observation of an episode truncated at this
    /// row (0 otherwise): bootstrapped as SB3 does for time limits.
    pub truncated_values: Vec<f32>,
    // Per-step buffers, kept to allocate nothing in the loop.
    obs_n: Vec<f32>,
    env_actions: Vec<f32>,
    noise: Vec<f32>,
}

/// Observation and reward normalization (SB3 VecNormalize), updated by the
/// rollout and saved in checkpoints.
#[derive(Debug, Clone)]
pub struct Normalization {
    pub obs: Option<RunningMeanStd>,
    pub reward: Option<RewardScaler>,
    pub clip_obs: f64,
    pub clip_reward: f64,
}

impl Normalization {
    /// Normalizes observations in place with the current statistics.
    pub fn normalize_obs(&self, obs: &mut [f32]) {
        if let Some(rms) = &self.obs {
            rms.normalize(obs, self.clip_obs);
        }
    }
}

/// How the rollout evaluates the policy: by hand on a copy of the weights
/// taken once per update (`gradients = "analytic"`), or through torch as
/// cleanrl does (`autograd`).
pub enum Forward<'a> {
    Snapshot(Box<PolicySnapshot>),
    Torch(&'a Agent),
}

impl Forward<'_> {
    /// Action means and values of a batch of observations.
    fn mean_value(&self, obs: &[f32]) -> (Vec<f32>, Vec<f32>) {
        match self {
            Forward::Snapshot(s) => (s.mean(obs), s.value(obs)),
            Forward::Torch(agent) => {
                let t = batch_tensor(obs, agent.shape.obs_dim);
                tch::no_grad(|| (to_vec(&agent.mean(&t)), to_vec(&agent.value(&t))))
            }
        }
    }

    /// Values of a batch of observations.
    pub fn value(&self, obs: &[f32]) -> Vec<f32> {
        match self {
            Forward::Snapshot(s) => s.value(obs),
            Forward::Torch(agent) => tch::no_grad(|| to_vec(&agent.value(&batch_tensor(obs, agent.shape.obs_dim)))),
        }
    }
}

fn batch_tensor(obs: &[f32], obs_dim: i64) -> Tensor {
    Tensor::from_slice(obs).view([obs.len() as i64 / obs_dim, obs_dim])
}

/// The episodes that ended: how many, of which successes, collisions and
/// physics blow-ups (truncated), and their summed returns and lengths.
#[derive(Debug, Clone, Default)]
pub struct Ended {
    pub count: usize,
    pub successes: usize,
    pub collisions: usize,
    pub blowups: usize,
    pub return_sum: f64,
    pub length_sum: f64,
}

impl Ended {
    /// Counts the episodes that ended in `vec`'s last step.
    pub fn add(&mut self, vec: &VecEnv) {
        for ep in &vec.finished {
            self.count += 1;
            self.successes += ep.info.success as usize;
            self.collisions += ep.info.collision.is_some() as usize;
            self.blowups += ep.info.blowup.is_some() as usize;
            self.return_sum += ep.return_;
            self.length_sum += f64::from(ep.length);
        }
    }

    /// `x` per ended episode (NaN with none).
    pub fn per_episode(&self, x: f64) -> f64 {
        if self.count > 0 {
            x / self.count as f64
        } else {
            f64::NAN
        }
    }
}

/// What a collection saw and how long it took.
#[derive(Debug, Clone, Default)]
pub struct Collected {
    pub ended: Ended,
    /// The values of the observations after the last step (GAE's bootstrap).
    pub last_values: Vec<f32>,
    /// Seconds in all, in the vectorized env's step, in the policy's forward passes.
    pub total_s: f64,
    pub env_step_s: f64,
    pub forward_s: f64,
}

impl Rollout {
    pub fn new(steps: usize, envs: usize, obs_dim: usize) -> Rollout {
        let rows = steps * envs;
        Rollout {
            envs,
            obs_dim,
            obs: vec![0.0; rows * obs_dim],
            actions: vec![0.0; rows * ACT_DIM],
            logprobs: vec![0.0; rows],
            rewards: vec![0.0; rows],
            values: vec![0.0; rows],
            terminated: vec![false; rows],
            truncated: vec![false; rows],
            truncated_values: vec![0.0; rows],
            obs_n: vec![0.0; envs * obs_dim],
            env_actions: vec![0.0; envs * ACT_DIM],
            noise: vec![0.0; envs * ACT_DIM],
        }
    }

    pub fn rows(&self) -> usize {
        self.rewards.len()
    }

    pub fn steps(&self) -> usize {
        self.rows() / self.envs
    }

    /// What GAE reads.
    pub fn transitions(&self) -> Transitions<'_> {
        Transitions {
            envs: self.envs,
            rewards: &self.rewards,
            values: &self.values,
            terminated: &self.terminated,
            truncated: &self.truncated,
            truncated_values: &self.truncated_values,
        }
    }

    /// Fills the rollout from `vec`: each step normalizes the observations
    /// (updating their statistics), samples Gaussian actions around the
    /// policy's means with standard deviations `std` (the noise from `rng`),
    /// steps every env with the clipped actions and scales the rewards.
    pub fn collect(
        &mut self,
        vec: &mut VecEnv,
        forward: &Forward,
        std: &[f32],
        rng: &mut ChaCha8Rng,
        norm: &mut Normalization,
    ) -> Result<Collected, EnvError> {
        let start = Instant::now();
        let n = self.envs;
        let mut c = Collected::default();
        // ROLLOUT
        for t in 0..self.steps() {
            self.obs_n.copy_from_slice(&vec.obs);
            if let Some(rms) = &mut norm.obs {
                let raw: Vec<f64> = vec.obs.iter().map(|v| f64::from(*v)).collect();
                rms.update(&raw);
                rms.normalize(&mut self.obs_n, norm.clip_obs);
            }
            let t_fwd = Instant::now();
            let (mean, value) = forward.mean_value(&self.obs_n);
            c.forward_s += t_fwd.elapsed().as_secs_f64();
            for z in self.noise.iter_mut() {
                let s: f64 = StandardNormal.sample(rng);
                *z = s as f32;
            }
            let row = t * n;
            for (e, &v) in value.iter().enumerate().take(n) {
                let mut logp = 0.0f64;
                for (k, &sd) in std.iter().enumerate().take(ACT_DIM) {
                    let i = e * ACT_DIM + k;
                    let a = mean[i] + sd * self.noise[i];
                    self.actions[(row + e) * ACT_DIM + k] = a;
                    self.env_actions[i] = a.clamp(-1.0, 1.0);
                    let z = f64::from(self.noise[i]);
                    logp += -0.5 * z * z - f64::from(sd).ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
                }
                self.logprobs[row + e] = logp as f32;
                self.values[row + e] = v;
            }
            let d = self.obs_dim;
            self.obs[row * d..(row + n) * d].copy_from_slice(&self.obs_n);
            let t_step = Instant::now();
            vec.step(&self.env_actions)?;
            c.env_step_s += t_step.elapsed().as_secs_f64();
            let mut rewards = vec.rewards.clone();
            let dones: Vec<bool> = vec.terminated.iter().zip(&vec.truncated).map(|(a, b)| *a || *b).collect();
            if let Some(s) = &mut norm.reward {
                s.scale(&mut rewards, &dones, norm.clip_reward);
            }
            self.rewards[row..row + n].copy_from_slice(&rewards);
            self.terminated[row..row + n].copy_from_slice(&vec.terminated);
            self.truncated[row..row + n].copy_from_slice(&vec.truncated);
            // Bootstrap values of the final observations of truncated episodes.
            let truncated: Vec<usize> = (0..n).filter(|&e| vec.truncated[e] && !vec.terminated[e]).collect();
            self.truncated_values[row..row + n].iter_mut().for_each(|v| *v = 0.0);
            if !truncated.is_empty() {
                let mut fo: Vec<f32> = truncated.iter().flat_map(|&e| vec.final_obs[e * d..(e + 1) * d].to_vec()).collect();
                norm.normalize_obs(&mut fo);
                let t_fwd = Instant::now();
                let v = forward.value(&fo);
                c.forward_s += t_fwd.elapsed().as_secs_f64();
                for (j, &e) in truncated.iter().enumerate() {
                    self.truncated_values[row + e] = v[j];
                }
            }
            c.ended.add(vec);
        }
        let mut last = vec.obs.clone();
        norm.normalize_obs(&mut last);
        c.last_values = forward.value(&last);
        c.total_s = start.elapsed().as_secs_f64();
        Ok(c)
    }
}
