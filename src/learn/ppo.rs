//! PPO (Schulman et al. 2017) in tch, written to read like cleanrl's
//! ppo_continuous_action.py: `train` is the loop (ROLLOUT, GAE, UPDATE, LOG,
//! CHECKPOINT) and each phase is a function below it, in that order.
//! Defaults from the reference system's Table 2 and Stable-Baselines3.
//!
//! What sits behind small interfaces elsewhere: a minibatch's gradient step
//! (gradient.rs's `Step`: torch's autograd there, the analytic gradient in
//! analytic.rs),
//! Adam (adam.rs), the policy's forward pass during the rollout and the
//! rollout's storage (rollout.rs), where a run starts (resume.rs), and the
//! run's files (run.rs, logger.rs, weights.rs).
//!
//! All randomness of the learner (action noise, minibatch order) comes from
//! one ChaCha8Rng saved in checkpoints; torch's RNG is only used, seeded, to
//! initialise the weights. Torch runs single-threaded (tiny MLPs).
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use tch::Tensor;

use super::adam::Adam;
use super::agent::Agent;
use super::analytic;
use super::gradient::{self, Batch, Step};
use super::in_flight;
use super::logger::UpdateStats;
use super::loss::{Coefs, LossTerms};
use super::resume::{self, Init, Learner, ThisRun};
use super::rollout::{Collected, Forward, Normalization, Rollout, Transitions};
use super::run::{self, TrainError, TrainSetup, TrainSummary};
use super::weights;
use crate::env::{EnvError, VecEnv, ACT_DIM};
use crate::rl::checkpoint::{AgentShape, RngState, TrainState, FORMAT_VERSION};
use crate::rl::{Gradients, PpoConfig};

/// Trains. Returns after `ppo.total_steps` env steps.
pub fn train(setup: TrainSetup<'_>) -> Result<TrainSummary, TrainError> {
    let TrainSetup { panda, spec, ppo, seed, run_dir, config_toml, resume, init, on_update } = setup;
    tch::set_num_threads(1);
    let n = ppo.num_envs;
    let obs_dim = spec.env.observation.dim();
    let shape = AgentShape { obs_dim: obs_dim as i64, act_dim: ACT_DIM as i64, hidden: ppo.hidden };
    let mut l = Learner::fresh(&ppo, shape, n, seed);
    let mut vec = VecEnv::new(panda, &spec, n, ppo.threads, seed)?;
    let ckpt_dir = run_dir.join("checkpoints");
    // The speed input's statistics before any data: uniform over the scene's speed range.
    let speeds = spec.scene.speed_mps;
    let speed_prior = ((speeds.min + speeds.max) / 2.0, ((speeds.max - speeds.min).powi(2) / 12.0).max(1e-4));
    let init = init.as_deref().map(|path| Init { path, speed_prior, obs_count: ppo.init_obs_count });
    let this = ThisRun { config_toml: &config_toml, seed, max_steps: spec.env.max_steps as usize };
    let start = resume::restore(&mut l, &mut vec, &ckpt_dir, resume, init, this)?;
    let mut global_step = start.global_step;
    let mut logger = run::open_metrics(&run_dir, start.update, global_step)?;
    let wall = Instant::now();
    let num_updates = ppo.num_updates();
    let mut last_checkpoint = ckpt_dir.clone();
    if !start.replayed {
        vec.reset()?;
    }
    let mut rollout = Rollout::new(ppo.steps_per_update / n, n, obs_dim);

    for update in start.update..num_updates {
        if ppo.anneal_lr {
            l.adam.lr = ppo.learning_rate * (1.0 - update as f64 / num_updates as f64);
        }
        // ROLLOUT
        let collected = collect(&mut rollout, &mut vec, &Forward::new(ppo.gradients, &l.agent), &mut l.rng, &mut l.norm)?;
        global_step += rollout.rows() as u64;

        // GAE
        let (advantages, returns) = gae(&rollout.transitions(), &collected.last_values, ppo.gamma as f32, ppo.gae_lambda as f32);

        // UPDATE
        let t_update = Instant::now();
        let obs = Tensor::from_slice(&rollout.obs).view([rollout.rows() as i64, obs_dim as i64]);
        let batch = Batch { obs: &obs, actions: &rollout.actions, logprobs: &rollout.logprobs, advantages: &advantages, returns: &returns };
        let minibatches = shuffled_minibatches(rollout.rows(), &ppo, &mut l.rng);
        let sums = with_steps(&ppo, &mut l.agent, &mut l.adam, &batch, |step| update_epochs(step, &minibatches, ppo.target_kl));
        let update_s = t_update.elapsed().as_secs_f64();
        let explained_variance = explained_variance(&returns, &rollout.values);

        // LOG
        let row = Row { update: update + 1, num_updates, global_step, wall_s: start.wall_s + wall.elapsed().as_secs_f64() };
        let stats = update_stats(row, rollout.rows(), &collected, &sums, update_s, explained_variance);
        run::log_row(&mut logger, &run_dir, &stats)?;
        on_update(&stats);

        // CHECKPOINT
        if row.update % ppo.checkpoint_every == 0 || row.update == num_updates {
            last_checkpoint = save_checkpoint(&ckpt_dir, &l, &vec, row, &config_toml, seed)?;
        }
    }
    Ok(TrainSummary { updates: num_updates, global_step, wall_s: start.wall_s + wall.elapsed().as_secs_f64(), last_checkpoint })
}

/// ROLLOUT: `rollout.steps()` steps of every env. Each step normalizes the
/// observations (their statistics updated first), samples Gaussian actions
/// around the policy's means (the noise from `rng`), steps every env with
/// the actions clipped to [-1, 1] and scales the rewards. An episode cut by
/// its time limit keeps its final observation's value (the bootstrap).
fn collect(
    r: &mut Rollout,
    vec: &mut VecEnv,
    policy: &Forward,
    rng: &mut ChaCha8Rng,
    norm: &mut Normalization,
) -> Result<Collected, EnvError> {
    let start = Instant::now();
    let (n, d) = (r.envs, r.obs_dim);
    let mut c = Collected::default();
    let std = &policy.std;
    let mut obs = vec![0.0f32; n * d];
    let mut noise = vec![0.0f32; n * ACT_DIM];
    let mut env_actions = vec![0.0f32; n * ACT_DIM];
    for t in 0..r.steps() {
        let row = t * n;
        obs.copy_from_slice(&vec.obs);
        norm.observe(&mut obs);
        let t_fwd = Instant::now();
        let (mean, value) = policy.mean_value(&obs);
        c.forward_s += t_fwd.elapsed().as_secs_f64();
        for z in noise.iter_mut() {
            let s: f64 = StandardNormal.sample(rng);
            *z = s as f32;
        }
        for (e, &v) in value.iter().enumerate().take(n) {
            let k = e * ACT_DIM..(e + 1) * ACT_DIM;
            let action = &mut r.actions[(row + e) * ACT_DIM..(row + e + 1) * ACT_DIM];
            r.logprobs[row + e] = gaussian(&mean[k.clone()], std, &noise[k.clone()], action, &mut env_actions[k]);
            r.values[row + e] = v;
        }
        r.obs[row * d..(row + n) * d].copy_from_slice(&obs);

        let t_step = Instant::now();
        vec.step(&env_actions)?;
        c.env_step_s += t_step.elapsed().as_secs_f64();
        let mut rewards = vec.rewards.clone();
        norm.scale_rewards(&mut rewards, &vec.terminated, &vec.truncated);
        r.rewards[row..row + n].copy_from_slice(&rewards);
        r.terminated[row..row + n].copy_from_slice(&vec.terminated);
        r.truncated[row..row + n].copy_from_slice(&vec.truncated);
        // Bootstrap values of the final observations of truncated episodes.
        let truncated: Vec<usize> = (0..n).filter(|&e| vec.truncated[e] && !vec.terminated[e]).collect();
        r.truncated_values[row..row + n].iter_mut().for_each(|v| *v = 0.0);
        if !truncated.is_empty() {
            let mut fo: Vec<f32> = truncated.iter().flat_map(|&e| vec.final_obs[e * d..(e + 1) * d].to_vec()).collect();
            norm.normalize_obs(&mut fo);
            let t_fwd = Instant::now();
            let v = policy.value(&fo);
            c.forward_s += t_fwd.elapsed().as_secs_f64();
            for (j, &e) in truncated.iter().enumerate() {
                r.truncated_values[row + e] = v[j];
            }
        }
        c.ended.add(vec);
    }
    let mut last = vec.obs.clone();
    norm.normalize_obs(&mut last);
    c.last_values = policy.value(&last);
    c.total_s = start.elapsed().as_secs_f64();
    Ok(c)
}

/// One env's action `mean + std * noise` into `action`, clipped into
/// `env_action`; returns its log-probability under N(mean, std).
fn gaussian(mean: &[f32], std: &[f32], noise: &[f32], action: &mut [f32], env_action: &mut [f32]) -> f32 {
    let mut logp = 0.0f64;
    for ((((&m, &sd), &z), a), clipped) in mean.iter().zip(std).zip(noise).zip(action).zip(env_action) {
        *a = m + sd * z;
        *clipped = a.clamp(-1.0, 1.0);
        let z = f64::from(z);
        logp += -0.5 * z * z - f64::from(sd).ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
    }
    logp as f32
}

/// GAE (Schulman et al. 2016) as cleanrl computes it: advantages and
/// returns of `tr`; `last_values` are the values of the observations after
/// the last step.
fn gae(tr: &Transitions, last_values: &[f32], gamma: f32, lambda: f32) -> (Vec<f32>, Vec<f32>) {
    let Transitions { envs, rewards, values, terminated, truncated, truncated_values } = *tr;
    let steps = rewards.len() / envs;
    let mut adv = vec![0.0f32; rewards.len()];
    let mut last_gae = vec![0.0f32; envs];
    for t in (0..steps).rev() {
        for e in 0..envs {
            let i = t * envs + e;
            let next_value = if t + 1 < steps { values[i + envs] } else { last_values[e] };
            // A time-limit truncation bootstraps from the final observation
            // and cuts the GAE chain; a termination has no future at all.
            let ended = terminated[i] || truncated[i];
            let reward = rewards[i] + if truncated[i] && !terminated[i] { gamma * truncated_values[i] } else { 0.0 };
            let next = if ended { 0.0 } else { next_value };
            let delta = reward + gamma * next - values[i];
            last_gae[e] = delta + if ended { 0.0 } else { gamma * lambda * last_gae[e] };
            adv[i] = last_gae[e];
        }
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, returns)
}

/// The update's minibatches: `ppo.epochs` passes over the rollout's `rows`,
/// each in its own shuffled order (all drawn before the update starts, so a
/// KL stop leaves the RNG where a full update would), cut into
/// `ppo.minibatch_size` rows.
fn shuffled_minibatches(rows: usize, ppo: &PpoConfig, rng: &mut ChaCha8Rng) -> Vec<Vec<i64>> {
    let mut order: Vec<i64> = (0..rows as i64).collect();
    let mut minibatches = Vec::new();
    for _ in 0..ppo.epochs {
        order.shuffle(rng);
        minibatches.extend(order.chunks(ppo.minibatch_size).map(<[i64]>::to_vec));
    }
    minibatches
}

/// Runs `body` with the minibatch steps `ppo.gradients` names.
fn with_steps<R>(ppo: &PpoConfig, agent: &mut Agent, adam: &mut Adam, batch: &Batch, body: impl FnOnce(&mut dyn Step) -> R) -> R {
    let s = gradient::Settings {
        coefs: Coefs { clip: ppo.clip_coef, ent: ppo.ent_coef, vf: ppo.vf_coef },
        max_grad_norm: ppo.max_grad_norm,
        two_threads: ppo.threads > 1,
    };
    match ppo.gradients {
        Gradients::Analytic => analytic::with_steps(agent, adam, batch, s, body),
        Gradients::Autograd => gradient::with_autograd_steps(agent, adam, batch, s, body),
    }
}

/// UPDATE: one gradient step per minibatch, in order; the update stops
/// after the minibatch whose approx_kl exceeds `target_kl` (SB3's rule).
fn update_epochs(step: &mut dyn Step, minibatches: &[Vec<i64>], target_kl: Option<f64>) -> Sums {
    let mut sums = Sums::default();
    for rows in minibatches {
        let terms = step.step(rows);
        sums.add(&terms);
        if target_kl.is_some_and(|t| terms.approx_kl > t) {
            break;
        }
    }
    sums
}

/// What the update logs: sums over its minibatches, and their number.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Sums {
    pg_loss: f64,
    v_loss: f64,
    entropy: f64,
    approx_kl: f64,
    clipfrac: f64,
    minibatches: usize,
}

impl Sums {
    fn add(&mut self, t: &LossTerms) {
        self.pg_loss += t.pg_loss;
        self.v_loss += t.v_loss;
        self.entropy += t.entropy;
        self.approx_kl += t.approx_kl;
        self.clipfrac += t.clipfrac;
        self.minibatches += 1;
    }
}

/// Where the run stands after an update.
#[derive(Debug, Clone, Copy)]
struct Row {
    /// Updates done (1-based) of `num_updates`.
    update: u64,
    num_updates: u64,
    global_step: u64,
    wall_s: f64,
}

/// 1 - Var(returns - values) / Var(returns) (NaN if the returns are constant).
fn explained_variance(returns: &[f32], values: &[f32]) -> f64 {
    let var_y = variance(returns);
    let resid: Vec<f32> = returns.iter().zip(values).map(|(r, v)| r - v).collect();
    if var_y == 0.0 {
        f64::NAN
    } else {
        1.0 - variance(&resid) / var_y
    }
}

fn variance(v: &[f32]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().map(|x| f64::from(*x)).sum::<f64>() / n;
    v.iter().map(|x| (f64::from(*x) - mean).powi(2)).sum::<f64>() / n
}

/// LOG: the update's row of metrics (`rows`: the transitions collected).
fn update_stats(row: Row, rows: usize, c: &Collected, sums: &Sums, update_s: f64, explained_variance: f64) -> UpdateStats {
    let ended = &c.ended;
    let batches = sums.minibatches as f64;
    UpdateStats {
        update: row.update,
        num_updates: row.num_updates,
        global_step: row.global_step,
        sps: rows as f64 / (c.total_s + update_s),
        success_rate: ended.per_episode(ended.successes as f64),
        collision_rate: ended.per_episode(ended.collisions as f64),
        episodic_return: ended.per_episode(ended.return_sum),
        episodic_length: ended.per_episode(ended.length_sum),
        episodes: ended.count,
        physics_blowups: ended.blowups,
        value_loss: sums.v_loss / batches,
        policy_loss: sums.pg_loss / batches,
        entropy: sums.entropy / batches,
        approx_kl: sums.approx_kl / batches,
        clipfrac: sums.clipfrac / batches,
        explained_variance,
        env_s: c.total_s,
        physics_s: c.env_step_s,
        forward_s: c.forward_s,
        update_s,
        qf1_value: f64::NAN,
        alpha: f64::NAN,
        alpha_loss: f64::NAN,
        wall_s: row.wall_s,
    }
}

/// CHECKPOINT: everything a resume needs, the envs' episodes in flight included.
fn save_checkpoint(dir: &Path, l: &Learner, vec: &VecEnv, row: Row, config_toml: &str, seed: u64) -> Result<PathBuf, TrainError> {
    let state = TrainState {
        format_version: FORMAT_VERSION,
        shape: l.agent.shape,
        update: row.update,
        global_step: row.global_step,
        adam_step: l.adam.step,
        obs_rms: l.norm.obs.clone(),
        reward_scaler: l.norm.reward.clone(),
        rng: RngState::of(&l.rng),
        episode_counts: vec.episode_counts().to_vec(),
        wall_s: row.wall_s,
        config_toml: config_toml.to_string(),
        algo: crate::rl::Algo::Ppo,
        offpolicy: None,
        episodes_in_flight: true,
        seed: Some(seed),
    };
    let episodes = [(in_flight::EPISODES, in_flight::to_bytes(vec.episode_actions(), &vec.obs, vec.obs_dim()))];
    Ok(weights::save(dir, &format!("update-{:06}", row.update), &l.agent, &l.adam, &episodes, &state)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rollout given as plain slices.
    fn tr<'a>(r: &'a [f32], v: &'a [f32], term: &'a [bool], trunc: &'a [bool], tv: &'a [f32], envs: usize) -> Transitions<'a> {
        Transitions { envs, rewards: r, values: v, terminated: term, truncated: trunc, truncated_values: tv }
    }

    #[test]
    fn three_steps_one_env_by_hand() {
        // r = [1, 2, 3], V = [0.5, 1.0, 1.5], V(last) = 2, gamma 0.9, lambda 0.8.
        // delta2 = 3 + 0.9*2 - 1.5 = 3.3            A2 = 3.3
        // delta1 = 2 + 0.9*1.5 - 1.0 = 2.35         A1 = 2.35 + 0.72*3.3 = 4.726
        // delta0 = 1 + 0.9*1.0 - 0.5 = 1.4          A0 = 1.4 + 0.72*4.726 = 4.80272
        let (adv, ret) = gae(&tr(&[1.0, 2.0, 3.0], &[0.5, 1.0, 1.5], &[false; 3], &[false; 3], &[0.0; 3], 1), &[2.0], 0.9, 0.8);
        let expect = [4.80272, 4.726, 3.3];
        for (a, e) in adv.iter().zip(expect) {
            assert!((a - e).abs() < 1e-5, "{adv:?}");
        }
        assert!((ret[0] - 5.30272).abs() < 1e-5);
    }

    #[test]
    fn termination_cuts_the_chain_and_truncation_bootstraps() {
        // Step 0 terminates: A0 = r0 - V0 = 1 - 0.5; step 1 continues to last value.
        let (adv, _) = gae(&tr(&[1.0, 2.0], &[0.5, 1.0], &[true, false], &[false, false], &[0.0, 0.0], 1), &[3.0], 0.9, 0.8);
        assert!((adv[0] - 0.5).abs() < 1e-6);
        assert!((adv[1] - (2.0 + 0.9 * 3.0 - 1.0)).abs() < 1e-6);
        // Step 0 truncated with V(final obs) = 4: A0 = 1 + 0.9*4 - 0.5, chain cut.
        let (adv, _) = gae(&tr(&[1.0, 2.0], &[0.5, 1.0], &[false, false], &[true, false], &[4.0, 0.0], 1), &[3.0], 0.9, 0.8);
        assert!((adv[0] - (1.0 + 3.6 - 0.5)).abs() < 1e-6);
    }

    #[test]
    fn envs_are_independent_columns() {
        let (adv, _) = gae(&tr(&[1.0, 10.0, 2.0, 20.0], &[0.0; 4], &[false; 4], &[false; 4], &[0.0; 4], 2), &[0.0, 0.0], 1.0, 1.0);
        assert_eq!(adv, vec![3.0, 30.0, 2.0, 20.0]);
    }
}
