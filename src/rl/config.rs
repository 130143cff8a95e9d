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
    /// With `--init`: the loaded observation statistics count as this many
    /// steps (None: as many as made them), so that a new stage's
    /// observations move them within an update or two instead of after as
    /// many steps as the first stage ran.
    pub init_obs_count: Option<f64>,
    /// Checkpoint every this many updates (and at the end).
    pub checkpoint_every: u64,
    /// How the update computes the loss's gradient (see learn/gradient.rs).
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
            init_obs_count: None,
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
        if let Some(n) = self.init_obs_count.filter(|n| !(n.is_finite() && *n >= 1.0)) {
            return bad("init_obs_count", format!("{n} is not a finite number >= 1"));
        }
        Ok(())
    }
}

impl PpoConfig {
    pub fn num_updates(&self) -> u64 {
        self.total_steps.div_ceil(self.steps_per_update as u64)
    }
}

/// Which learner `train` runs (`algo` in TOML, `train --algo`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// PPO (`[ppo]`), the paper's learner.
    #[default]
    Ppo,
    /// Soft actor-critic with automatic entropy tuning (`[offpolicy]`, `[offpolicy.sac]`).
    Sac,
    /// TD3: clipped double Q, delayed policy updates, target policy smoothing (`[offpolicy.td3]`).
    Td3,
    /// DDPG: one critic, a deterministic actor, Gaussian exploration (`[offpolicy.ddpg]`).
    Ddpg,
}

impl Algo {
    pub fn name(self) -> &'static str {
        match self {
            Algo::Ppo => "ppo",
            Algo::Sac => "sac",
            Algo::Td3 => "td3",
            Algo::Ddpg => "ddpg",
        }
    }
}

/// SAC's own settings (cleanrl sac_continuous_action.py unless said).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SacConfig {
    /// Uniform random actions for this many env steps before learning (5,000).
    pub learning_starts: u64,
    /// The entropy temperature, its start when `autotune` (0.2).
    pub alpha: f64,
    pub autotune: bool,
    /// The entropy `autotune` holds the policy to (-7: minus the action's dimensions).
    pub target_entropy: f64,
    /// The critics' targets move every this many gradient steps (1).
    pub target_network_frequency: u64,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig { learning_starts: 5_000, alpha: 0.2, autotune: true, target_entropy: -7.0, target_network_frequency: 1 }
    }
}

/// TD3's and DDPG's exploration (cleanrl td3_ / ddpg_continuous_action.py).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeterministicConfig {
    /// Uniform random actions for this many env steps before learning (25,000).
    pub learning_starts: u64,
    /// Standard deviation of the Gaussian noise on the actor's action while collecting (0.1).
    pub exploration_noise: f64,
    /// TD3's target policy smoothing: noise standard deviation (0.2) and clip (0.5); DDPG has none.
    pub policy_noise: f64,
    pub noise_clip: f64,
}

impl Default for DeterministicConfig {
    fn default() -> Self {
        DeterministicConfig { learning_starts: 25_000, exploration_noise: 0.1, policy_noise: 0.2, noise_clip: 0.5 }
    }
}

/// The off-policy learners' settings (`[offpolicy]` in TOML): the paper's
/// (learning rate 3e-4, batch 256, gamma 0.99, a buffer of 1e6), cleanrl's
/// for the rest, and ours where the task asks (stated at each field).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OffPolicyConfig {
    /// Environment steps to train for (1,000,000).
    pub total_steps: u64,
    /// Parallel environments and their worker threads (cleanrl: 1 and 1).
    pub num_envs: usize,
    pub threads: usize,
    /// Replay buffer rows (PAPER.md: 1e6), minibatch rows (PAPER.md: 256).
    pub buffer_size: usize,
    pub batch_size: usize,
    /// Adam's step for the actor and the critics (PAPER.md: 3e-4; cleanrl's SAC takes 1e-3 for the critics).
    pub learning_rate: f64,
    pub gamma: f64,
    /// Polyak step of the target networks (cleanrl, SB3: 0.005).
    pub tau: f64,
    /// Hidden width of the actor's and the critics' two layers (cleanrl: 256).
    pub hidden: i64,
    /// Gradient steps per env step (cleanrl, SB3: 1 with one env).
    pub replay_ratio: f64,
    /// The actor (and TD3's and DDPG's targets) move every this many critic steps (cleanrl: 2).
    pub policy_frequency: u64,
    /// Observation normalization (ours: SB3 VecNormalize's running statistics, the raw
    /// observations in the buffer normalized when sampled), clip 10.
    pub norm_obs: bool,
    pub clip_obs: f64,
    /// Rewards times this into the buffer (ours: Eq. 14's success bonus of 3000 becomes 30).
    pub reward_scale: f64,
    /// A checkpoint every this many env steps (and at the end), with the
    /// replay buffer when `save_replay` (without it `--resume` starts with an empty buffer).
    pub checkpoint_every: u64,
    pub save_replay: bool,
    /// Env steps per row of metrics.csv.
    pub log_every: u64,
    pub sac: SacConfig,
    pub td3: DeterministicConfig,
    pub ddpg: DeterministicConfig,
}

impl Default for OffPolicyConfig {
    fn default() -> Self {
        OffPolicyConfig {
            total_steps: 1_000_000,
            num_envs: 1,
            threads: 1,
            buffer_size: 1_000_000,
            batch_size: 256,
            learning_rate: 3e-4,
            gamma: 0.99,
            tau: 0.005,
            hidden: 256,
            replay_ratio: 1.0,
            policy_frequency: 2,
            norm_obs: true,
            clip_obs: 10.0,
            reward_scale: 0.01,
            checkpoint_every: 50_000,
            save_replay: true,
            log_every: 2_048,
            sac: SacConfig::default(),
            td3: DeterministicConfig::default(),
            ddpg: DeterministicConfig::default(),
        }
    }
}

impl Validate for OffPolicyConfig {
    const SECTION: &'static str = "offpolicy";

    fn validate(&self) -> Result<(), FieldError> {
        let bad = |f: &str, r: String| Err(OffPolicyConfig::invalid(f, r));
        let counts = [
            ("num_envs", self.num_envs as u64, 1024),
            ("threads", self.threads as u64, 256),
            ("buffer_size", self.buffer_size as u64, 100_000_000),
            ("batch_size", self.batch_size as u64, 1 << 20),
            ("hidden", self.hidden.max(0) as u64, 1 << 16),
            ("policy_frequency", self.policy_frequency, 1_000_000),
            ("checkpoint_every", self.checkpoint_every, u64::MAX),
            ("log_every", self.log_every, u64::MAX),
            ("sac.target_network_frequency", self.sac.target_network_frequency, 1_000_000),
        ];
        if let Some((f, v, max)) = counts.into_iter().find(|(_, v, max)| *v == 0 || v > max) {
            return bad(f, format!("{v} is not in 1..={max}"));
        }
        let unit = [("gamma", self.gamma), ("tau", self.tau)];
        if let Some((f, v)) = unit.into_iter().find(|(_, v)| !(0.0..=1.0).contains(v)) {
            return bad(f, format!("{v} is not in [0, 1]"));
        }
        if !(self.learning_rate > 0.0 && self.learning_rate < 1.0) {
            return bad("learning_rate", format!("{} is not in (0, 1)", self.learning_rate));
        }
        let positive = [
            ("replay_ratio", self.replay_ratio),
            ("clip_obs", self.clip_obs),
            ("reward_scale", self.reward_scale),
            ("sac.alpha", self.sac.alpha),
        ];
        if let Some((f, v)) = positive.into_iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            return bad(f, format!("{v} is not a finite number > 0"));
        }
        if !self.sac.target_entropy.is_finite() {
            return bad("sac.target_entropy", "must be finite".into());
        }
        for (name, d) in [("td3", &self.td3), ("ddpg", &self.ddpg)] {
            let noise = [("exploration_noise", d.exploration_noise), ("policy_noise", d.policy_noise), ("noise_clip", d.noise_clip)];
            if let Some((f, v)) = noise.into_iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
                return bad(&format!("{name}.{f}"), format!("{v} is not a finite number >= 0"));
            }
        }
        Ok(())
    }
}

impl OffPolicyConfig {
    /// The learning start and the exploration of `algo` (SAC explores by its own sampling).
    pub fn learning_starts(&self, algo: Algo) -> u64 {
        match algo {
            Algo::Sac => self.sac.learning_starts,
            Algo::Td3 => self.td3.learning_starts,
            Algo::Ddpg | Algo::Ppo => self.ddpg.learning_starts,
        }
    }
}
