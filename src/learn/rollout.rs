//! One update's worth of experience: the rollout's storage (steps x envs,
//! row-major by step, reused every update; ppo.rs's `collect` fills it), the
//! policy as the rollout evaluates it, and the observation / reward
//! normalization it applies.
use tch::Tensor;

use super::agent::Agent;
use super::loss::to_vec;
use crate::env::{VecEnv, ACT_DIM};
use crate::rl::{Gradients, PolicySnapshot};
use crate::rl::{RewardScaler, RunningMeanStd};

/// The transitions GAE reads, `steps` x `envs`, row-major by step.
/// `terminated[i]` ends an episode with no bootstrap; `truncated_values[i]`
/// is the value of the final observation of an episode truncated at row `i`
/// (0 otherwise), bootstrapped as SB3 does for time limits.
#[derive(Debug, Clone, Copy)]
pub struct Transitions<'a> {
    pub envs: usize,
    pub rewards: &'a [f32],
    pub values: &'a [f32],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
    pub truncated_values: &'a [f32],
}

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
    /// Updates the observation statistics with a batch of observations,
    /// then normalizes them in place.
    pub fn observe(&mut self, obs: &mut [f32]) {
        if let Some(rms) = &mut self.obs {
            let raw: Vec<f64> = obs.iter().map(|v| f64::from(*v)).collect();
            rms.update(&raw);
            rms.normalize(obs, self.clip_obs);
        }
    }

    /// Scales a step's rewards in place (the running return of each env
    /// restarts where its episode ended).
    pub fn scale_rewards(&mut self, rewards: &mut [f32], terminated: &[bool], truncated: &[bool]) {
        if let Some(s) = &mut self.reward {
            let dones: Vec<bool> = terminated.iter().zip(truncated).map(|(a, b)| *a || *b).collect();
            s.scale(rewards, &dones, self.clip_reward);
        }
    }

    /// Normalizes observations in place with the current statistics.
    pub fn normalize_obs(&self, obs: &mut [f32]) {
        if let Some(rms) = &self.obs {
            rms.normalize(obs, self.clip_obs);
        }
    }
}

/// The policy as the rollout evaluates it: by hand on a copy of the weights
/// taken once per update (`gradients = "analytic"`), or through torch as
/// cleanrl does (`autograd`); and its actions' standard deviations.
pub struct Forward<'a> {
    eval: Eval<'a>,
    pub std: Vec<f32>,
}

enum Eval<'a> {
    Snapshot(Box<PolicySnapshot>),
    Torch(&'a Agent),
}

impl Forward<'_> {
    /// The policy of `agent` as it stands, evaluated as `gradients` says.
    pub fn new(gradients: Gradients, agent: &Agent) -> Forward<'_> {
        let eval = match gradients {
            Gradients::Analytic => Eval::Snapshot(Box::new(agent.snapshot())),
            Gradients::Autograd => Eval::Torch(agent),
        };
        Forward { eval, std: to_vec(&agent.log_std.exp()) }
    }

    /// Action means and values of a batch of observations.
    pub fn mean_value(&self, obs: &[f32]) -> (Vec<f32>, Vec<f32>) {
        match &self.eval {
            Eval::Snapshot(s) => (s.mean(obs), s.value(obs)),
            Eval::Torch(agent) => {
                let t = batch_tensor(obs, agent.shape.obs_dim);
                tch::no_grad(|| (to_vec(&agent.mean(&t)), to_vec(&agent.value(&t))))
            }
        }
    }

    /// Values of a batch of observations.
    pub fn value(&self, obs: &[f32]) -> Vec<f32> {
        match &self.eval {
            Eval::Snapshot(s) => s.value(obs),
            Eval::Torch(agent) => tch::no_grad(|| to_vec(&agent.value(&batch_tensor(obs, agent.shape.obs_dim)))),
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
}
