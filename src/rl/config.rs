//! PPO's typed settings (`[ppo]` in TOML): plain data with defaults and a
//! validation, torch-free so that every config parses without libtorch.
use serde::{Deserialize, Serialize};

use crate::util::{FieldError, Validate};

/// `ppo.gradients`: `analytic` (default: the chain rule written out, about 2.5x
/// faster on these small MLPs) or `autograd` (torch's backward, for a loss
/// you change). The two agree to float rounding, so runs differ in the last bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Gradients {
    Analytic,
    Autograd,
}

/// PPO settings (`[ppo]` in TOML).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Environment steps to train for (default 1,000,000).
    pub total_steps: u64,
    /// Parallel environments (default 16) and worker threads (default 2).
    pub num_envs: usize,
    pub threads: usize,
    /// Environment steps per update, across all envs (SB3 n_steps x envs: 2048).
    pub steps_per_update: usize,
    /// Minibatch size (PAPER.md "batch 256") and epochs per update (10).
    pub minibatch_size: usize,
    pub epochs: usize,
    /// Adam learning rate (3e-4); linearly annealed to 0 when `anneal_lr`.
    pub learning_rate: f64,
    pub anneal_lr: bool,
    pub gamma: f64,
    pub gae_lambda: f64,
    pub clip_coef: f64,
    /// Entropy bonus (SB3 default 0) and value-loss coefficient (0.5).
    pub ent_coef: f64,
    pub vf_coef: f64,
    pub max_grad_norm: f64,
    /// Stop the epochs of an update early above this KL (None: never).
    pub target_kl: Option<f64>,
    /// Hidden width of both MLPs (64) and the initial log-std (0).
    pub hidden: i64,
    pub log_std_init: f64,
    /// Observation and reward normalization (SB3 VecNormalize), clip 10.
    pub norm_obs: bool,
    pub norm_reward: bool,
    pub clip_obs: f64,
    pub clip_reward: f64,
    /// Checkpoint every this many updates (and at the end).
    pub checkpoint_every: u64,
    /// How the update computes the loss's gradient (see `rl::loss`).
    pub gradients: Gradients,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            total_steps: 1_000_000,
            num_envs: 16,
            threads: 2,
            steps_per_update: 2048,
            minibatch_size: 256,
            epochs: 10,
            learning_rate: 3e-4,
            anneal_lr: false,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_coef: 0.2,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            target_kl: None,
            hidden: 64,
            log_std_init: 0.0,
            norm_obs: true,
            norm_reward: true,
            clip_obs: 10.0,
            clip_reward: 10.0,
            checkpoint_every: 25,
            gradients: Gradients::Analytic,
        }
    }
}

impl Validate for PpoConfig {
    const SECTION: &'static str = "ppo";

    fn validate(&self) -> Result<(), FieldError> {
        let bad = |f: &str, r: String| Err(PpoConfig::invalid(f, r));
        if self.num_envs == 0 || self.num_envs > 1024 {
            return bad("num_envs", format!("{} is not in 1..=1024", self.num_envs));
        }
        if self.threads == 0 || self.threads > 256 {
            return bad("threads", format!("{} is not in 1..=256", self.threads));
        }
        if self.steps_per_update < self.num_envs || self.steps_per_update % self.num_envs != 0 {
            return bad(
                "steps_per_update",
                format!("{} must be a positive multiple of num_envs ({})", self.steps_per_update, self.num_envs),
            );
        }
        if self.minibatch_size == 0 || self.minibatch_size > self.steps_per_update {
            return bad("minibatch_size", format!("{} is not in 1..=steps_per_update", self.minibatch_size));
        }
        if self.epochs == 0 {
            return bad("epochs", "must be >= 1".into());
        }
        if !(self.learning_rate > 0.0 && self.learning_rate < 1.0) {
            return bad("learning_rate", format!("{} is not in (0, 1)", self.learning_rate));
        }
        for (f, v) in [("gamma", self.gamma), ("gae_lambda", self.gae_lambda)] {
            if !(0.0..=1.0).contains(&v) {
                return bad(f, format!("{v} is not in [0, 1]"));
            }
        }
        if !(self.clip_coef > 0.0) || !(self.max_grad_norm > 0.0) || self.ent_coef < 0.0 || self.vf_coef < 0.0 {
            return bad("clip_coef", "clip_coef and max_grad_norm must be > 0, ent/vf coefficients >= 0".into());
        }
        if self.hidden < 1 {
            return bad("hidden", "must be >= 1".into());
        }
        if self.checkpoint_every == 0 {
            return bad("checkpoint_every", "must be >= 1".into());
        }
        Ok(())
    }
}

impl PpoConfig {
    pub fn num_updates(&self) -> u64 {
        self.total_steps.div_ceil(self.steps_per_update as u64)
    }
}
