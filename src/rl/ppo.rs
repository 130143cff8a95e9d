//! PPO (Schulman et al. 2017) in tch, written to read like cleanrl's
//! ppo_continuous_action.py top to bottom: ROLLOUT, GAE, UPDATE, LOG,
//! CHECKPOINT. Defaults from PAPER.md Table 2 and Stable-Baselines3.
//!
//! All randomness of the learner (action noise, minibatch order) comes from
//! one ChaCha8Rng saved in checkpoints; torch's RNG is only used, seeded, to
//! initialise the weights. Torch runs single-threaded (tiny MLPs).
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use tch::Tensor;

use super::adam::Adam;
use super::agent::{self, Agent, AgentShape};
use super::checkpoint::{self, CheckpointError, RngState, TrainState, FORMAT_VERSION};
use super::gae::gae;
use super::logger::RunLogger;
use super::loss::{self, to_vec};
use super::normalize::{RewardScaler, RunningMeanStd};
use super::update;
use crate::env::{EnvError, EnvSpec, VecEnv, ACT_DIM, OBS_DIM};
use crate::robot::Panda;
use crate::util::{FieldError, Validate};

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

/// `ppo.gradients`: `analytic` (default: the chain rule written out, about 2.5x
/// faster on these small MLPs) or `autograd` (torch's backward, for a loss
/// you change). The two agree to float rounding, so runs differ in the last bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Gradients {
    Analytic,
    Autograd,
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

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("run folder {path}: {reason}")]
    Run { path: PathBuf, reason: String },
    #[error("{0}")]
    Torch(#[from] tch::TchError),
}

/// Everything a training run needs.
pub struct TrainSetup<'a> {
    pub panda: Arc<Panda>,
    /// The environments (all alike).
    pub spec: EnvSpec,
    pub ppo: PpoConfig,
    pub seed: u64,
    pub run_dir: PathBuf,
    /// The resolved config as TOML (saved with every checkpoint).
    pub config_toml: String,
    /// Continue from the run's latest checkpoint.
    pub resume: bool,
    /// Start from another run's weights and normalization (curriculum transfer).
    pub init: Option<PathBuf>,
    /// Called after every update.
    pub on_update: &'a mut dyn FnMut(&UpdateStats),
}

/// What one update did.
#[derive(Debug, Clone, Serialize)]
pub struct UpdateStats {
    pub update: u64,
    pub num_updates: u64,
    pub global_step: u64,
    pub sps: f64,
    /// Over the episodes that ended in this update's rollout (NaN if none).
    pub success_rate: f64,
    pub collision_rate: f64,
    pub episodic_return: f64,
    pub episodic_length: f64,
    pub episodes: usize,
    pub value_loss: f64,
    pub policy_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clipfrac: f64,
    pub explained_variance: f64,
    /// Seconds spent in the rollout (of which `physics_s` inside the
    /// vectorized env's step) and in the update.
    pub env_s: f64,
    pub physics_s: f64,
    /// Seconds of the rollout's policy forward passes (actions, values, bootstrap values).
    pub forward_s: f64,
    pub update_s: f64,
}

/// The result of a run.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    pub updates: u64,
    pub global_step: u64,
    pub wall_s: f64,
    pub last_checkpoint: PathBuf,
}

fn to_tensor(v: &[f32], dims: &[i64]) -> Tensor {
    Tensor::from_slice(v).view(dims)
}

/// Loads a checkpoint's agent and observation statistics (for eval and transfer).
pub fn load_policy(path: &Path) -> Result<(Agent, Option<RunningMeanStd>, TrainState, PathBuf), CheckpointError> {
    let dir = checkpoint::resolve(path)?;
    let state = checkpoint::read_state(&dir)?;
    if state.shape.obs_dim != OBS_DIM as i64 || state.shape.act_dim != ACT_DIM as i64 {
        return Err(CheckpointError::Invalid {
            path: dir.clone(),
            reason: format!(
                "observation/action sizes {}/{} differ from this build's {OBS_DIM}/{ACT_DIM}",
                state.shape.obs_dim, state.shape.act_dim
            ),
        });
    }
    // Initialised, then overwritten: its draws still take torch's generator.
    let mut agent = {
        let _rng = agent::torch_rng();
        Agent::new(state.shape, 0.0)
    };
    checkpoint::load_weights(&dir, &mut agent, &state)?;
    Ok((agent, state.obs_rms.clone(), state, dir))
}

/// Trains. Returns after `ppo.total_steps` env steps.
pub fn train(setup: TrainSetup<'_>) -> Result<TrainSummary, TrainError> {
    let TrainSetup { panda, spec, ppo, seed, run_dir, config_toml, resume, init, on_update } = setup;
    tch::set_num_threads(1);
    let n = ppo.num_envs;
    let t_len = ppo.steps_per_update / n;
    let shape = AgentShape { obs_dim: OBS_DIM as i64, act_dim: ACT_DIM as i64, hidden: ppo.hidden };
    let mut agent = {
        let _rng = agent::torch_rng();
        tch::manual_seed(seed as i64);
        Agent::new(shape, ppo.log_std_init)
    };
    let params = agent.parameters();
    let mut adam = Adam::new(&params, ppo.learning_rate);
    let mut obs_rms = ppo.norm_obs.then(|| RunningMeanStd::new(OBS_DIM));
    let mut rew_scaler = ppo.norm_reward.then(|| RewardScaler::new(n, ppo.gamma));
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5_EED0_F4C7);
    let mut vec = VecEnv::new(panda, &spec, n, ppo.threads, seed)?;
    let ckpt_dir = run_dir.join("checkpoints");
    let mut start_update = 0u64;
    let mut global_step = 0u64;
    let mut wall_before = 0.0;

    if resume {
        let dir = checkpoint::resolve(&ckpt_dir)?;
        let state = checkpoint::read_state(&dir)?;
        if state.config_toml != config_toml {
            return Err(TrainError::Run {
                path: dir,
                reason: "the run's saved config differs from this one; resume with the run's own config (its config.toml)".into(),
            });
        }
        checkpoint::load_weights(&dir, &mut agent, &state)?;
        checkpoint::load_optimizer(&dir, &mut adam, &state)?;
        if state.episode_counts.len() != n {
            return Err(TrainError::Run { path: dir, reason: format!("saved with {} envs, this run has {n}", state.episode_counts.len()) });
        }
        obs_rms = state.obs_rms.clone();
        rew_scaler = state.reward_scaler.clone();
        rng = state.rng.restore();
        vec.set_episode_counts(&state.episode_counts);
        start_update = state.update;
        global_step = state.global_step;
        wall_before = state.wall_s;
    } else if let Some(init) = &init {
        let (loaded, rms, _, _) = load_policy(init)?;
        if loaded.shape != agent.shape {
            return Err(TrainError::Run {
                path: init.clone(),
                reason: format!("--init network {:?} differs from this run's {:?}", loaded.shape, agent.shape),
            });
        }
        agent.vs.copy(&loaded.vs)?;
        if ppo.norm_obs {
            obs_rms = rms.or(obs_rms);
        }
    }

    let wall = Instant::now();
    std::fs::create_dir_all(&run_dir).map_err(|e| TrainError::Run { path: run_dir.clone(), reason: format!("cannot create it: {e}") })?;
    let mut logger = RunLogger::open(&run_dir, unix_time())
        .map_err(|e| TrainError::Run { path: run_dir.clone(), reason: format!("cannot open metrics: {e}") })?;
    let num_updates = ppo.num_updates();
    let mut last_checkpoint = ckpt_dir.clone();
    vec.reset()?;

    // Rollout storage, reused every update.
    let rows = t_len * n;
    let mut b_obs = vec![0.0f32; rows * OBS_DIM];
    let mut b_actions = vec![0.0f32; rows * ACT_DIM];
    let mut b_logprobs = vec![0.0f32; rows];
    let mut b_rewards = vec![0.0f32; rows];
    let mut b_values = vec![0.0f32; rows];
    let mut b_term = vec![false; rows];
    let mut b_trunc = vec![false; rows];
    let mut b_trunc_values = vec![0.0f32; rows];
    let mut obs_n = vec![0.0f32; n * OBS_DIM];
    let mut env_actions = vec![0.0f32; n * ACT_DIM];
    let mut noise = vec![0.0f32; n * ACT_DIM];

    for update in start_update..num_updates {
        if ppo.anneal_lr {
            adam.lr = ppo.learning_rate * (1.0 - update as f64 / num_updates as f64);
        }
        let t_env = Instant::now();
        let (mut physics_s, mut forward_s) = (0.0, 0.0);
        // The rollout's forward passes: by hand on a copy of the weights with
        // `analytic`, through torch as cleanrl with `autograd`.
        let snapshot = (ppo.gradients == Gradients::Analytic).then(|| agent.snapshot());
        let forward_mean_value = |obs: &[f32]| -> (Vec<f32>, Vec<f32>) {
            match &snapshot {
                Some(s) => (s.mean(obs), s.value(obs)),
                None => {
                    let t = to_tensor(obs, &[(obs.len() / OBS_DIM) as i64, OBS_DIM as i64]);
                    tch::no_grad(|| (to_vec(&agent.mean(&t)), to_vec(&agent.value(&t))))
                }
            }
        };
        let forward_value = |obs: &[f32]| -> Vec<f32> {
            match &snapshot {
                Some(s) => s.value(obs),
                None => tch::no_grad(|| to_vec(&agent.value(&to_tensor(obs, &[(obs.len() / OBS_DIM) as i64, OBS_DIM as i64])))),
            }
        };
        let std: Vec<f32> = to_vec(&agent.log_std.exp());
        let (mut ended, mut successes, mut collisions, mut ret_sum, mut len_sum) = (0usize, 0usize, 0usize, 0.0, 0.0);
        // ROLLOUT
        for t in 0..t_len {
            obs_n.copy_from_slice(&vec.obs);
            if let Some(rms) = &mut obs_rms {
                let raw: Vec<f64> = vec.obs.iter().map(|v| f64::from(*v)).collect();
                rms.update(&raw);
                rms.normalize(&mut obs_n, ppo.clip_obs);
            }
            let t_fwd = Instant::now();
            let (mean, value) = forward_mean_value(&obs_n);
            forward_s += t_fwd.elapsed().as_secs_f64();
            for z in noise.iter_mut() {
                let s: f64 = StandardNormal.sample(&mut rng);
                *z = s as f32;
            }
            let row = t * n;
            for e in 0..n {
                let mut logp = 0.0f64;
                for k in 0..ACT_DIM {
                    let i = e * ACT_DIM + k;
                    let a = mean[i] + std[k] * noise[i];
                    b_actions[(row + e) * ACT_DIM + k] = a;
                    env_actions[i] = a.clamp(-1.0, 1.0);
                    let z = f64::from(noise[i]);
                    logp += -0.5 * z * z - f64::from(std[k]).ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
                }
                b_logprobs[row + e] = logp as f32;
                b_values[row + e] = value[e];
            }
            b_obs[row * OBS_DIM..(row + n) * OBS_DIM].copy_from_slice(&obs_n);
            let t_phys = Instant::now();
            vec.step(&env_actions)?;
            physics_s += t_phys.elapsed().as_secs_f64();
            let mut rewards = vec.rewards.clone();
            let dones: Vec<bool> = vec.terminated.iter().zip(&vec.truncated).map(|(a, b)| *a || *b).collect();
            if let Some(s) = &mut rew_scaler {
                s.scale(&mut rewards, &dones, ppo.clip_reward);
            }
            b_rewards[row..row + n].copy_from_slice(&rewards);
            b_term[row..row + n].copy_from_slice(&vec.terminated);
            b_trunc[row..row + n].copy_from_slice(&vec.truncated);
            // Bootstrap values of the final observations of truncated episodes.
            let truncated: Vec<usize> = (0..n).filter(|&e| vec.truncated[e] && !vec.terminated[e]).collect();
            b_trunc_values[row..row + n].iter_mut().for_each(|v| *v = 0.0);
            if !truncated.is_empty() {
                let mut fo: Vec<f32> = truncated.iter().flat_map(|&e| vec.final_obs[e * OBS_DIM..(e + 1) * OBS_DIM].to_vec()).collect();
                if let Some(rms) = &obs_rms {
                    rms.normalize(&mut fo, ppo.clip_obs);
                }
                let t_fwd = Instant::now();
                let v = forward_value(&fo);
                forward_s += t_fwd.elapsed().as_secs_f64();
                for (j, &e) in truncated.iter().enumerate() {
                    b_trunc_values[row + e] = v[j];
                }
            }
            for ep in &vec.finished {
                ended += 1;
                successes += ep.info.success as usize;
                collisions += ep.info.collision.is_some() as usize;
                ret_sum += ep.return_;
                len_sum += f64::from(ep.length);
            }
            global_step += n as u64;
        }
        let mut last = vec.obs.clone();
        if let Some(rms) = &obs_rms {
            rms.normalize(&mut last, ppo.clip_obs);
        }
        let last_values = forward_value(&last);
        let env_s = t_env.elapsed().as_secs_f64();

        // GAE
        let (advantages, returns) =
            gae(&b_rewards, &b_values, &b_term, &b_trunc, &b_trunc_values, &last_values, n, ppo.gamma as f32, ppo.gae_lambda as f32);

        // UPDATE
        let t_upd = Instant::now();
        let obs_all = to_tensor(&b_obs, &[rows as i64, OBS_DIM as i64]);
        let mut order: Vec<i64> = (0..rows as i64).collect();
        let coefs = loss::Coefs { clip: ppo.clip_coef, ent: ppo.ent_coef, vf: ppo.vf_coef };
        let (mut pg_sum, mut v_sum, mut ent_sum, mut kl_sum, mut clip_sum, mut batches) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        match ppo.gradients {
            Gradients::Analytic => {
                // Every epoch's order is drawn first (the same draws as one
                // shuffle per epoch, unless target_kl stops the update early).
                let epochs: Vec<Vec<Vec<i64>>> = (0..ppo.epochs)
                    .map(|_| {
                        order.shuffle(&mut rng);
                        order.chunks(ppo.minibatch_size).map(<[i64]>::to_vec).collect()
                    })
                    .collect();
                let batch =
                    update::Batch { obs: &obs_all, actions: &b_actions, logprobs: &b_logprobs, advantages: &advantages, returns: &returns };
                let settings =
                    update::Settings { coefs, max_grad_norm: ppo.max_grad_norm, target_kl: ppo.target_kl, two_threads: ppo.threads > 1 };
                let s = update::analytic(&mut agent, &mut adam, &batch, &epochs, settings);
                (pg_sum, v_sum, ent_sum, kl_sum, clip_sum, batches) =
                    (s.pg_loss, s.v_loss, s.entropy, s.approx_kl, s.clipfrac, s.minibatches as f64);
            }
            Gradients::Autograd => {
                'epochs: for _ in 0..ppo.epochs {
                    order.shuffle(&mut rng);
                    for mb in order.chunks(ppo.minibatch_size) {
                        let batch = loss::Minibatch::gather(&obs_all, &b_actions, &b_logprobs, &advantages, &returns, mb);
                        Adam::zero_grad(&params);
                        let terms = loss::autograd(&agent, &batch, coefs);
                        adam.step_clipped(&params, &mut agent.flat, ppo.max_grad_norm);
                        pg_sum += terms.pg_loss;
                        v_sum += terms.v_loss;
                        ent_sum += terms.entropy;
                        kl_sum += terms.approx_kl;
                        clip_sum += terms.clipfrac;
                        batches += 1.0;
                        if ppo.target_kl.is_some_and(|t| terms.approx_kl > t) {
                            break 'epochs;
                        }
                    }
                }
            }
        }
        let update_s = t_upd.elapsed().as_secs_f64();
        let explained_variance = {
            let var_y = variance(&returns);
            let resid: Vec<f32> = returns.iter().zip(&b_values).map(|(r, v)| r - v).collect();
            if var_y == 0.0 {
                f64::NAN
            } else {
                1.0 - variance(&resid) / var_y
            }
        };

        // LOG
        let elapsed = wall_before + wall.elapsed().as_secs_f64();
        let rate = |k: usize| if ended > 0 { k as f64 / ended as f64 } else { f64::NAN };
        let stats = UpdateStats {
            update: update + 1,
            num_updates,
            global_step,
            sps: (rows as f64) / (env_s + update_s),
            success_rate: rate(successes),
            collision_rate: rate(collisions),
            episodic_return: if ended > 0 { ret_sum / ended as f64 } else { f64::NAN },
            episodic_length: if ended > 0 { len_sum / ended as f64 } else { f64::NAN },
            episodes: ended,
            value_loss: v_sum / batches,
            policy_loss: pg_sum / batches,
            entropy: ent_sum / batches,
            approx_kl: kl_sum / batches,
            clipfrac: clip_sum / batches,
            explained_variance,
            env_s,
            physics_s,
            forward_s,
            update_s,
        };
        let row = [
            global_step as f64,
            stats.update as f64,
            stats.success_rate,
            stats.collision_rate,
            stats.episodic_return,
            stats.episodic_length,
            ended as f64,
            stats.sps,
            stats.value_loss,
            stats.policy_loss,
            stats.entropy,
            stats.approx_kl,
            stats.clipfrac,
            stats.explained_variance,
        ];
        logger
            .log(&row, unix_time())
            .map_err(|e| TrainError::Run { path: run_dir.clone(), reason: format!("cannot write metrics: {e}") })?;
        on_update(&stats);

        // CHECKPOINT
        let done = update + 1 == num_updates;
        if (update + 1) % ppo.checkpoint_every == 0 || done {
            let state = TrainState {
                format_version: FORMAT_VERSION,
                shape,
                update: update + 1,
                global_step,
                adam_step: adam.step,
                obs_rms: obs_rms.clone(),
                reward_scaler: rew_scaler.clone(),
                rng: RngState::of(&rng),
                episode_counts: vec.episode_counts().to_vec(),
                wall_s: elapsed,
                config_toml: config_toml.clone(),
            };
            last_checkpoint = checkpoint::save(&ckpt_dir, &format!("update-{:06}", update + 1), &agent, &adam, &state)?;
        }
    }
    Ok(TrainSummary { updates: num_updates, global_step, wall_s: wall_before + wall.elapsed().as_secs_f64(), last_checkpoint })
}

fn variance(v: &[f32]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().map(|x| f64::from(*x)).sum::<f64>() / n;
    v.iter().map(|x| (f64::from(*x) - mean).powi(2)).sum::<f64>() / n
}

fn unix_time() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

/// The deterministic (mean) action of a loaded policy for one observation.
pub fn policy_action(agent: &Agent, obs_rms: Option<&RunningMeanStd>, clip_obs: f64, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
    let mut o = obs.to_vec();
    if let Some(rms) = obs_rms {
        rms.normalize(&mut o, clip_obs);
    }
    let mean = tch::no_grad(|| to_vec(&agent.mean(&to_tensor(&o, &[1, OBS_DIM as i64]))));
    std::array::from_fn(|k| mean[k])
}
