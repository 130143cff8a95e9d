//! SAC, TD3 and DDPG in tch, one loop read top to bottom like cleanrl's
//! sac_continuous_action.py / td3_continuous_action.py /
//! ddpg_continuous_action.py: COLLECT (random actions until
//! `learning_starts`, then the actor's with exploration), STORE (the replay
//! buffer, raw observations), UPDATE (critics every gradient step; the actor,
//! the temperature and the targets as each algorithm says), LOG, CHECKPOINT.
//! The env, the vector env, the observation statistics, the metrics files,
//! the checkpoint layout and the progress callback are PPO's.
//!
//! Every random draw of the learner (random actions, exploration noise,
//! SAC's sampling noise, TD3's smoothing noise, the buffer's sampling) comes
//! from one ChaCha8Rng saved in checkpoints; torch's generator only
//! initialises the weights, seeded.
use std::path::Path;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use tch::{Kind, Tensor};

use super::agent;
use super::logger::UpdateStats;
use super::offpolicy::{clipped_double_q, policy_update_due, smoothed_target_action, td_target, temperature_loss};
use super::offpolicy_nets::Nets;
use super::rollout::Ended;
use super::run::{self, TrainError, TrainSetup, TrainSummary};
use crate::env::{VecEnv, ACT_DIM};
use crate::rl::checkpoint::AgentShape;
use crate::rl::checkpoint::{self, CheckpointError, OffPolicyState, RngState, TrainState, FORMAT_VERSION, MODEL, OPTIM};
use crate::rl::RunningMeanStd;
use crate::rl::{Algo, OffPolicyConfig};
use crate::rl::{Batch, ReplayBuffer};

const REPLAY: &str = "replay.safetensors";

/// What the gradient steps of one metrics row added up to.
#[derive(Default)]
struct Losses {
    steps: u64,
    qf_loss: f64,
    qf1_value: f64,
    actor_steps: u64,
    actor_loss: f64,
    entropy: f64,
    alpha_loss: f64,
}

/// The learner's state outside the networks.
struct Counters {
    global_step: u64,
    row: u64,
    critic_updates: u64,
    owed_updates: f64,
}

/// Time and env steps of the metrics row being gathered.
#[derive(Default)]
struct RowTimes {
    env_s: f64,
    physics_s: f64,
    update_s: f64,
    steps: u64,
}

/// The learner: its networks, RNG, observation statistics and replay
/// buffer, and the settings its steps follow.
struct Learner<'a> {
    algo: Algo,
    cfg: &'a OffPolicyConfig,
    obs_dim: usize,
    /// TD3's and DDPG's exploration noise (std of the actions' N(0, s)).
    exploration: f64,
    nets: Nets,
    rng: ChaCha8Rng,
    rms: Option<RunningMeanStd>,
    buffer: ReplayBuffer,
}

/// Trains `algo` for `offpolicy.total_steps` env steps.
pub fn train(setup: TrainSetup<'_>, algo: Algo, cfg: &OffPolicyConfig) -> Result<TrainSummary, TrainError> {
    let TrainSetup { panda, spec, seed, run_dir, config_toml, resume, init, on_update, .. } = setup;
    if init.is_some() {
        return Err(TrainError::InitNeedsPpo { algo });
    }
    // Torch's intra-op threads: the gradient steps' matrix products are most of the time.
    tch::set_num_threads(cfg.threads as i32);
    let n = cfg.num_envs;
    let obs_dim = spec.env.observation.dim();
    let shape = AgentShape { obs_dim: obs_dim as i64, act_dim: ACT_DIM as i64, hidden: cfg.hidden };
    let mut l = Learner::new(algo, cfg, obs_dim, seed);
    let mut vec = VecEnv::new(panda, &spec, n, cfg.threads, seed)?;
    let ckpt_dir = run_dir.join("checkpoints");
    let (mut c, start_wall) = if resume {
        restore(&ckpt_dir, &config_toml, seed, &mut l, &mut vec)?
    } else {
        (Counters { global_step: 0, row: 0, critic_updates: 0, owed_updates: 0.0 }, 0.0)
    };
    let mut logger = run::open_metrics(&run_dir, c.row, c.global_step)?;
    let wall = Instant::now();
    let learning_starts = cfg.learning_starts(algo);
    let num_rows = cfg.total_steps.div_ceil(cfg.log_every);
    let mut last_checkpoint = ckpt_dir.clone();
    let mut last_saved_step = c.global_step;
    vec.reset()?;

    let (mut obs, mut actions, mut next_obs) = (vec![0.0f32; n * obs_dim], vec![0.0f32; n * ACT_DIM], vec![0.0f32; n * obs_dim]);
    let mut episodes = Ended::default();
    let mut losses = Losses::default();
    let mut row = RowTimes::default();
    while c.global_step < cfg.total_steps {
        // COLLECT
        let t_env = Instant::now();
        obs.copy_from_slice(&vec.obs);
        l.act(&obs, &mut actions, c.global_step < learning_starts);
        let t_step = Instant::now();
        vec.step(&actions)?;
        row.physics_s += t_step.elapsed().as_secs_f64();

        // STORE
        l.store(&vec, &obs, &actions, &mut next_obs);
        episodes.add(&vec);
        c.global_step += n as u64;
        row.steps += n as u64;
        row.env_s += t_env.elapsed().as_secs_f64();

        // UPDATE
        if c.global_step > learning_starts {
            let t_update = Instant::now();
            l.gradient_steps(&mut c, n, &mut losses);
            row.update_s += t_update.elapsed().as_secs_f64();
        }

        // LOG
        let done = c.global_step >= cfg.total_steps;
        if row.steps >= cfg.log_every || done {
            c.row += 1;
            let stats = l.row_stats(&c, num_rows, &row, &episodes, &losses, start_wall + wall.elapsed().as_secs_f64());
            run::log_row(&mut logger, &run_dir, &stats)?;
            on_update(&stats);
            (episodes, losses, row) = (Ended::default(), Losses::default(), RowTimes::default());

            // CHECKPOINT (at a metrics row, so that a resumed run's logs line up)
            if c.global_step - last_saved_step >= cfg.checkpoint_every || done {
                let state = l.train_state(&c, shape, &vec, start_wall + wall.elapsed().as_secs_f64(), &config_toml, seed);
                let replay = cfg.save_replay.then_some(&l.buffer);
                last_checkpoint = save(&ckpt_dir, &format!("step-{:010}", c.global_step), &l.nets, replay, &state)?;
                last_saved_step = c.global_step;
                // The episodes in flight end here, as a resumed run's start
                // (which cannot restore them) ends them: so a run resumed from
                // this checkpoint continues exactly as this one does.
                if !done {
                    vec.reset()?;
                }
            }
        }
    }
    Ok(TrainSummary { updates: c.row, global_step: c.global_step, wall_s: start_wall + wall.elapsed().as_secs_f64(), last_checkpoint })
}

impl<'a> Learner<'a> {
    /// A fresh learner: the weights drawn by torch seeded with `seed`, the
    /// learner's RNG from `seed`, empty statistics and buffer.
    fn new(algo: Algo, cfg: &'a OffPolicyConfig, obs_dim: usize, seed: u64) -> Learner<'a> {
        let exploration = match algo {
            Algo::Td3 => cfg.td3.exploration_noise,
            _ => cfg.ddpg.exploration_noise,
        };
        let nets = {
            let _rng = agent::torch_rng();
            tch::manual_seed(seed as i64);
            Nets::new(algo, obs_dim as i64, ACT_DIM as i64, cfg.hidden, cfg.learning_rate, exploration, cfg.sac.alpha)
        };
        Learner {
            algo,
            cfg,
            obs_dim,
            exploration,
            nets,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x0FF9_011C),
            rms: cfg.norm_obs.then(|| RunningMeanStd::new(obs_dim)),
            buffer: ReplayBuffer::new(cfg.buffer_size, obs_dim, ACT_DIM),
        }
    }

    /// COLLECT: updates the observation statistics with `obs`, then fills
    /// `actions`: uniform in [-1, 1] while `random` (before
    /// `learning_starts`), else the actor's (SAC: sampled; TD3, DDPG: plus
    /// Gaussian exploration noise, clipped).
    fn act(&mut self, obs: &[f32], actions: &mut [f32], random: bool) {
        let (rng, od, count) = (&mut self.rng, self.obs_dim as i64, actions.len());
        if let Some(r) = &mut self.rms {
            r.update(&obs.iter().map(|v| f64::from(*v)).collect::<Vec<_>>());
        }
        if random {
            actions.iter_mut().for_each(|a| *a = rng.random_range(-1.0..=1.0));
        } else {
            let mut o = obs.to_vec();
            normalize(&self.rms, &mut o, self.cfg.clip_obs);
            let acted = match self.algo {
                Algo::Sac => self.nets.sample(&o, &normals(rng, count, 1.0), od),
                _ => {
                    let noise = normals(rng, count, self.exploration);
                    self.nets.act(&o, od).iter().zip(&noise).map(|(a, z)| (a + z).clamp(-1.0, 1.0)).collect()
                }
            };
            actions.copy_from_slice(&acted);
        }
    }

    /// STORE: the step's transitions into the replay buffer, rewards
    /// scaled; the next observation of an ended episode is its last one,
    /// not the reset's.
    fn store(&mut self, vec: &VecEnv, obs: &[f32], actions: &[f32], next_obs: &mut [f32]) {
        let obs_dim = self.obs_dim;
        for e in 0..vec.num_envs() {
            let ended = vec.terminated[e] || vec.truncated[e];
            let src = if ended { &vec.final_obs } else { &vec.obs };
            next_obs[e * obs_dim..(e + 1) * obs_dim].copy_from_slice(&src[e * obs_dim..(e + 1) * obs_dim]);
        }
        let rewards: Vec<f32> = vec.rewards.iter().map(|r| r * self.cfg.reward_scale as f32).collect();
        self.buffer.add(obs, actions, &rewards, next_obs, &vec.terminated);
    }

    /// UPDATE: the gradient steps `n` env steps owe at `replay_ratio`, each
    /// on a minibatch sampled from the buffer.
    fn gradient_steps(&mut self, c: &mut Counters, n: usize, losses: &mut Losses) {
        let cfg = self.cfg;
        c.owed_updates += n as f64 * cfg.replay_ratio;
        while c.owed_updates >= 1.0 {
            c.owed_updates -= 1.0;
            c.critic_updates += 1;
            let batch = self.buffer.sample(cfg.batch_size, &mut self.rng);
            let b = tensors(&batch, &self.rms, cfg.clip_obs, self.obs_dim as i64);
            match self.algo {
                Algo::Sac => sac_update(&mut self.nets, &b, cfg, c.critic_updates, &mut self.rng, losses),
                _ => deterministic_update(&mut self.nets, &b, cfg, c.critic_updates, &mut self.rng, losses),
            }
        }
    }

    /// LOG: the metrics row of the steps since the last one.
    fn row_stats(&self, c: &Counters, num_rows: u64, row: &RowTimes, episodes: &Ended, losses: &Losses, wall_s: f64) -> UpdateStats {
        let sac = self.algo == Algo::Sac;
        let per = |x: f64, k: u64| if k > 0 { x / k as f64 } else { f64::NAN };
        UpdateStats {
            update: c.row,
            num_updates: num_rows,
            global_step: c.global_step,
            sps: row.steps as f64 / (row.env_s + row.update_s),
            success_rate: episodes.per_episode(episodes.successes as f64),
            collision_rate: episodes.per_episode(episodes.collisions as f64),
            episodic_return: episodes.per_episode(episodes.return_sum),
            episodic_length: episodes.per_episode(episodes.length_sum),
            episodes: episodes.count,
            physics_blowups: episodes.blowups,
            value_loss: per(losses.qf_loss, losses.steps),
            policy_loss: per(losses.actor_loss, losses.actor_steps),
            entropy: per(losses.entropy, losses.actor_steps),
            approx_kl: f64::NAN,
            clipfrac: f64::NAN,
            explained_variance: f64::NAN,
            env_s: row.env_s,
            physics_s: row.physics_s,
            forward_s: f64::NAN,
            update_s: row.update_s,
            qf1_value: per(losses.qf1_value, losses.steps),
            alpha: if sac { self.nets.alpha() } else { f64::NAN },
            alpha_loss: if sac { per(losses.alpha_loss, losses.actor_steps) } else { f64::NAN },
            wall_s,
        }
    }

    /// CHECKPOINT: the run's state outside the weights, as `save` writes it.
    fn train_state(&self, c: &Counters, shape: AgentShape, vec: &VecEnv, wall_s: f64, config_toml: &str, seed: u64) -> TrainState {
        TrainState {
            format_version: FORMAT_VERSION,
            shape,
            update: c.row,
            global_step: c.global_step,
            adam_step: self.nets.critic_group.adam.step,
            obs_rms: self.rms.clone(),
            reward_scaler: None,
            rng: RngState::of(&self.rng),
            episode_counts: vec.episode_counts().to_vec(),
            wall_s,
            config_toml: config_toml.to_string(),
            algo: self.algo,
            offpolicy: Some(OffPolicyState {
                critic_updates: c.critic_updates,
                owed_updates: c.owed_updates,
                actor_adam_step: self.nets.actor_group.adam.step,
                alpha_adam_step: self.nets.alpha_group.as_ref().map_or(0, |g| g.adam.step),
                has_replay: self.cfg.save_replay,
            }),
            // Ended at every checkpoint instead (in `train`).
            episodes_in_flight: false,
            seed: Some(seed),
        }
    }
}

/// A minibatch as tensors, its observations normalized with the current statistics.
struct BatchTensors {
    obs: Tensor,
    actions: Tensor,
    rewards: Tensor,
    next_obs: Tensor,
    dones: Tensor,
}

fn tensors(b: &Batch, rms: &Option<RunningMeanStd>, clip: f64, obs_dim: i64) -> BatchTensors {
    let rows = b.rewards.len() as i64;
    let (mut o, mut no) = (b.obs.clone(), b.next_obs.clone());
    normalize(rms, &mut o, clip);
    normalize(rms, &mut no, clip);
    BatchTensors {
        obs: Tensor::from_slice(&o).view([rows, obs_dim]),
        actions: Tensor::from_slice(&b.actions).view([rows, ACT_DIM as i64]),
        rewards: Tensor::from_slice(&b.rewards).view([rows, 1]),
        next_obs: Tensor::from_slice(&no).view([rows, obs_dim]),
        dones: Tensor::from_slice(&b.dones).view([rows, 1]),
    }
}

fn normalize(rms: &Option<RunningMeanStd>, x: &mut [f32], clip: f64) {
    if let Some(r) = rms {
        r.normalize(x, clip);
    }
}

/// `count` draws of N(0, std) from the learner's RNG.
fn normals(rng: &mut ChaCha8Rng, count: usize, std: f64) -> Vec<f32> {
    (0..count)
        .map(|_| {
            let z: f64 = StandardNormal.sample(rng);
            (z * std) as f32
        })
        .collect()
}

fn normal_tensor(rng: &mut ChaCha8Rng, like: &Tensor, std: f64) -> Tensor {
    Tensor::from_slice(&normals(rng, like.numel(), std)).view(like.size().as_slice())
}

/// SAC: the critics towards r + gamma (min Q'(s', a') - alpha log pi(a'|s')),
/// a' ~ pi(s'); every `policy_frequency`-th step, that many actor steps on
/// alpha log pi(a|s) - min Q(s, a), a ~ pi(s) (cleanrl's compensation for
/// the delay), each followed by a temperature step; the target critics move
/// by tau every `target_network_frequency` steps.
fn sac_update(nets: &mut Nets, b: &BatchTensors, cfg: &OffPolicyConfig, step: u64, rng: &mut ChaCha8Rng, l: &mut Losses) {
    let q2 = nets.q2.as_ref().expect("SAC has two critics");
    let tq2 = nets.target_q2.as_ref().expect("SAC has two target critics");
    let alpha = nets.alpha();
    let target = tch::no_grad(|| {
        let (next_a, next_logp) = nets.actor.sample(&b.next_obs, &normal_tensor(rng, &b.actions, 1.0));
        let q_next = clipped_double_q(&nets.target_q1.q(&b.next_obs, &next_a), &tq2.q(&b.next_obs, &next_a)) - alpha * next_logp;
        td_target(&b.rewards, &b.dones, &q_next, cfg.gamma)
    });
    let q1 = nets.q1.q(&b.obs, &b.actions);
    let qf_loss = q1.mse_loss(&target, tch::Reduction::Mean) + q2.q(&b.obs, &b.actions).mse_loss(&target, tch::Reduction::Mean);
    nets.critic_group.minimize(&qf_loss);
    l.steps += 1;
    l.qf_loss += qf_loss.double_value(&[]);
    l.qf1_value += q1.mean(Kind::Float).double_value(&[]);

    if policy_update_due(step, cfg.policy_frequency) {
        for _ in 0..cfg.policy_frequency {
            let q2 = nets.q2.as_ref().expect("SAC has two critics");
            let (pi, logp) = nets.actor.sample(&b.obs, &normal_tensor(rng, &b.actions, 1.0));
            let min_q = clipped_double_q(&nets.q1.q(&b.obs, &pi), &q2.q(&b.obs, &pi));
            let actor_loss = (nets.alpha() * &logp - min_q).mean(Kind::Float);
            nets.actor_group.minimize(&actor_loss);
            l.actor_steps += 1;
            l.actor_loss += actor_loss.double_value(&[]);
            l.entropy -= logp.mean(Kind::Float).double_value(&[]);
            if cfg.sac.autotune {
                let logp = tch::no_grad(|| nets.actor.sample(&b.obs, &normal_tensor(rng, &b.actions, 1.0)).1);
                let log_alpha = nets.log_alpha.as_ref().expect("SAC's temperature");
                let alpha_loss = temperature_loss(log_alpha, &logp, cfg.sac.target_entropy);
                nets.alpha_group.as_mut().expect("SAC's temperature optimizer").minimize(&alpha_loss);
                l.alpha_loss += alpha_loss.double_value(&[]);
            }
        }
    }
    if step % cfg.sac.target_network_frequency == 0 {
        nets.soft_update_critics(cfg.tau);
    }
}

/// TD3 and DDPG: the critics towards r + gamma Q'(s', a'), with TD3's
/// a' = clip(mu'(s') + clip(N(0, policy_noise), +-noise_clip)) and the
/// smaller of its two target critics, DDPG's a' = mu'(s') and its one; every
/// `policy_frequency`-th step one actor step on -Q1(s, mu(s)) and a tau step
/// of every target.
fn deterministic_update(nets: &mut Nets, b: &BatchTensors, cfg: &OffPolicyConfig, step: u64, rng: &mut ChaCha8Rng, l: &mut Losses) {
    let target_actor = nets.target_actor.as_ref().expect("TD3 and DDPG have a target actor");
    let target = tch::no_grad(|| {
        let mu_next = target_actor.action(&b.next_obs);
        let q_next = match (&nets.q2, &nets.target_q2) {
            (Some(_), Some(tq2)) => {
                let next_a = smoothed_target_action(&mu_next, &normal_tensor(rng, &mu_next, cfg.td3.policy_noise), cfg.td3.noise_clip);
                clipped_double_q(&nets.target_q1.q(&b.next_obs, &next_a), &tq2.q(&b.next_obs, &next_a))
            }
            _ => nets.target_q1.q(&b.next_obs, &mu_next),
        };
        td_target(&b.rewards, &b.dones, &q_next, cfg.gamma)
    });
    let q1 = nets.q1.q(&b.obs, &b.actions);
    let q1_loss = q1.mse_loss(&target, tch::Reduction::Mean);
    let qf_loss = match &nets.q2 {
        Some(q2) => q1_loss + q2.q(&b.obs, &b.actions).mse_loss(&target, tch::Reduction::Mean),
        None => q1_loss,
    };
    nets.critic_group.minimize(&qf_loss);
    l.steps += 1;
    l.qf_loss += qf_loss.double_value(&[]);
    l.qf1_value += q1.mean(Kind::Float).double_value(&[]);

    if policy_update_due(step, cfg.policy_frequency) {
        let actor_loss = -nets.q1.q(&b.obs, &nets.actor.action(&b.obs)).mean(Kind::Float);
        nets.actor_group.minimize(&actor_loss);
        l.actor_steps += 1;
        l.actor_loss += actor_loss.double_value(&[]);
        l.entropy = f64::NAN;
        nets.soft_update_actor(cfg.tau);
        nets.soft_update_critics(cfg.tau);
    }
}

/// Writes a checkpoint into `dir/<name>` (staged and renamed into place),
/// points `dir/latest` at it, then removes the replay buffer of the
/// checkpoint before (one buffer on disk: it is the size of the run's memory).
fn save(
    dir: &Path,
    name: &str,
    nets: &Nets,
    replay: Option<&ReplayBuffer>,
    state: &TrainState,
) -> Result<std::path::PathBuf, CheckpointError> {
    let previous = checkpoint::resolve(dir).ok();
    let extra: Vec<(&str, Vec<u8>)> = replay.map(|b| (REPLAY, b.to_bytes())).into_iter().collect();
    let fin = super::weights::save_files(dir, name, &nets.vs, &nets.moments(), &extra, state)?;
    if let Some(prev) = previous.filter(|p| *p != fin) {
        let _ = std::fs::remove_file(prev.join(REPLAY));
    }
    Ok(fin)
}

/// Restores everything of the run's latest checkpoint in place.
fn restore(ckpt_dir: &Path, config_toml: &str, seed: u64, l: &mut Learner, vec: &mut VecEnv) -> Result<(Counters, f64), TrainError> {
    let Learner { algo, nets, rng, rms, buffer, .. } = l;
    let algo = *algo;
    let dir = checkpoint::resolve(ckpt_dir)?;
    let state = checkpoint::read_state(&dir)?;
    let run = |reason: String| TrainError::Run { path: dir.clone(), reason };
    if let Some(reason) = state.refuses_resume(config_toml, seed) {
        return Err(run(reason));
    }
    let off = state.offpolicy.clone().filter(|_| state.algo == algo).ok_or_else(|| run(format!("not a {} checkpoint", algo.name())))?;
    let invalid = |path: &Path, reason: String| CheckpointError::Invalid { path: path.to_path_buf(), reason };
    let model = dir.join(MODEL);
    nets.vs.load(&model).map_err(|error| CheckpointError::Torch { path: model.clone(), error: error.to_string() })?;
    let optim = dir.join(OPTIM);
    let moments =
        Tensor::read_safetensors(&optim).map_err(|error| CheckpointError::Torch { path: optim.clone(), error: error.to_string() })?;
    nets.actor_group.set_moments("actor", &moments, off.actor_adam_step).map_err(|r| invalid(&optim, r))?;
    nets.critic_group.set_moments("critic", &moments, state.adam_step).map_err(|r| invalid(&optim, r))?;
    if let Some(g) = &mut nets.alpha_group {
        g.set_moments("alpha", &moments, off.alpha_adam_step).map_err(|r| invalid(&optim, r))?;
    }
    if off.has_replay {
        let p = dir.join(REPLAY);
        let bytes = std::fs::read(&p).map_err(|error| CheckpointError::Io { path: p.clone(), what: "read", error })?;
        *buffer = ReplayBuffer::from_bytes(&bytes, buffer.obs_dim(), ACT_DIM, &p)?;
    }
    if vec.num_envs() != state.episode_counts.len() {
        return Err(run(format!("saved with {} envs, this run has {}", state.episode_counts.len(), vec.num_envs())));
    }
    vec.set_episode_counts(&state.episode_counts);
    *rms = state.obs_rms.clone();
    *rng = state.rng.restore();
    let c =
        Counters { global_step: state.global_step, row: state.update, critic_updates: off.critic_updates, owed_updates: off.owed_updates };
    Ok((c, state.wall_s))
}
