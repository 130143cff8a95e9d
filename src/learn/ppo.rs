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

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use tch::Tensor;

use super::adam::Adam;
use super::agent::{self, Agent};
use super::gae::gae;
use super::in_flight;
use super::logger::{RunLogger, UpdateStats};
use super::loss::{self, to_vec};
use super::rollout::{Forward, Normalization, Rollout};
use super::update;
use super::weights;
use crate::env::{EnvError, EnvSpec, VecEnv, ACT_DIM};
use crate::rl::checkpoint::AgentShape;
use crate::rl::checkpoint::{self, CheckpointError, RngState, TrainState, FORMAT_VERSION};
use crate::rl::{Gradients, PpoConfig};
use crate::rl::{RewardScaler, RunningMeanStd};
use crate::robot::Panda;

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

/// The result of a run.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    pub updates: u64,
    pub global_step: u64,
    pub wall_s: f64,
    pub last_checkpoint: PathBuf,
}

/// Loads a checkpoint's agent and observation statistics (for `--init`).
pub fn load_policy(path: &Path) -> Result<(Agent, Option<RunningMeanStd>, TrainState, PathBuf), CheckpointError> {
    let dir = checkpoint::resolve(path)?;
    let state = checkpoint::read_state(&dir)?;
    checkpoint::check_sizes(&dir, &state)?;
    // Initialised, then overwritten: its draws still take torch's generator.
    let mut agent = {
        let _rng = agent::torch_rng();
        Agent::new(state.shape, 0.0)
    };
    weights::load_weights(&dir, &mut agent, &state)?;
    Ok((agent, state.obs_rms.clone(), state, dir))
}

/// Where a run starts: the fresh agent, or the run's latest checkpoint
/// (`resume`), or another run's weights and observation statistics (`init`).
struct Start {
    update: u64,
    global_step: u64,
    wall_s: f64,
    /// The envs stand where the checkpoint left them (its episodes in
    /// flight replayed); otherwise they start with a reset.
    replayed: bool,
}

/// Everything of the learner a checkpoint holds.
struct Learner {
    agent: Agent,
    adam: Adam,
    norm: Normalization,
    rng: ChaCha8Rng,
}

/// What `--init` brings into a fresh run: the checkpoint, the statistics a
/// speed input it lacks starts with (mean, variance), and how many steps its
/// observation statistics count as (None: their own count).
struct Init<'a> {
    path: &'a Path,
    speed_prior: (f64, f64),
    obs_count: Option<f64>,
}

/// What a checkpoint must match to be resumed (the config, the seed), and
/// the most actions an episode takes.
struct ThisRun<'a> {
    config_toml: &'a str,
    seed: u64,
    max_steps: usize,
}

/// Restores a run's state in place: everything from the latest checkpoint
/// of `ckpt_dir` with `resume` (the envs' episodes in flight included, with
/// `max_steps` actions at most per episode), the weights and observation
/// statistics of `init` otherwise (if given); a fresh start leaves all as it is.
fn restore(
    l: &mut Learner,
    vec: &mut VecEnv,
    ckpt_dir: &Path,
    resume: bool,
    init: Option<Init>,
    this: ThisRun,
) -> Result<Start, TrainError> {
    let ThisRun { config_toml, seed, max_steps } = this;
    let Learner { agent, adam, norm, rng } = l;
    let fresh = Start { update: 0, global_step: 0, wall_s: 0.0, replayed: false };
    if resume {
        let dir = checkpoint::resolve(ckpt_dir)?;
        let state = checkpoint::read_state(&dir)?;
        if let Some(reason) = state.refuses_resume(config_toml, seed) {
            return Err(TrainError::Run { path: dir, reason });
        }
        weights::load_weights(&dir, agent, &state)?;
        weights::load_optimizer(&dir, adam, &state)?;
        let n = vec.num_envs();
        if state.episode_counts.len() != n {
            return Err(TrainError::Run { path: dir, reason: format!("saved with {} envs, this run has {n}", state.episode_counts.len()) });
        }
        norm.obs = state.obs_rms.clone();
        norm.reward = state.reward_scaler.clone();
        *rng = state.rng.restore();
        if state.episodes_in_flight {
            let p = dir.join(in_flight::EPISODES);
            let bytes = std::fs::read(&p).map_err(|error| CheckpointError::Io { path: p.clone(), what: "read", error })?;
            let saved = in_flight::from_bytes(&bytes, n, vec.obs_dim(), max_steps, &p)?;
            vec.replay(&state.episode_counts, &saved.actions)?;
            // An env that ended during its replay, or stands elsewhere, drifted.
            let d = vec.obs_dim();
            let drifted = vec
                .obs
                .chunks_exact(d)
                .zip(saved.obs.chunks_exact(d))
                .filter(|(now, then)| now.iter().zip(*then).any(|(a, b)| a.to_bits() != b.to_bits()))
                .count();
            if drifted > 0 {
                eprintln!(
                    "warning: {}: {drifted} of {n} episodes in flight did not replay to where they stood (a checkpoint of another build or machine?); the run goes on from where their replay left them",
                    dir.display()
                );
            }
        } else {
            vec.set_episode_counts(&state.episode_counts);
        }
        return Ok(Start {
            update: state.update,
            global_step: state.global_step,
            wall_s: state.wall_s,
            replayed: state.episodes_in_flight,
        });
    }
    if let Some(Init { path: init, speed_prior, obs_count }) = init {
        let (loaded, rms, _, _) = load_policy(init)?;
        // A paper-layout policy starts a run that also observes the speed:
        // the new input's weights start at zero, its statistics at `speed_prior`.
        agent.copy_widened(&loaded).map_err(|reason| TrainError::Run {
            path: init.to_path_buf(),
            reason: format!("the starting checkpoint's network {:?} differs from this run's {:?} ({reason})", loaded.shape, agent.shape),
        })?;
        let extra = (agent.shape.obs_dim - loaded.shape.obs_dim) as usize;
        if norm.obs.is_some() {
            let (mean, var) = speed_prior;
            norm.obs = rms.map(|r| r.widened(&vec![mean; extra], &vec![var; extra])).or(norm.obs.take());
            if let (Some(count), Some(obs)) = (obs_count, norm.obs.as_mut()) {
                obs.count = count;
            }
        }
    }
    Ok(fresh)
}

/// Trains. Returns after `ppo.total_steps` env steps.
pub fn train(setup: TrainSetup<'_>) -> Result<TrainSummary, TrainError> {
    let TrainSetup { panda, spec, ppo, seed, run_dir, config_toml, resume, init, on_update } = setup;
    tch::set_num_threads(1);
    let n = ppo.num_envs;
    let obs_dim = spec.env.observation.dim();
    let shape = AgentShape { obs_dim: obs_dim as i64, act_dim: ACT_DIM as i64, hidden: ppo.hidden };
    let agent = {
        let _rng = agent::torch_rng();
        tch::manual_seed(seed as i64);
        Agent::new(shape, ppo.log_std_init)
    };
    let adam = Adam::new(&agent.parameters(), ppo.learning_rate);
    let norm = Normalization {
        obs: ppo.norm_obs.then(|| RunningMeanStd::new(obs_dim)),
        reward: ppo.norm_reward.then(|| RewardScaler::new(n, ppo.gamma)),
        clip_obs: ppo.clip_obs,
        clip_reward: ppo.clip_reward,
    };
    let rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5_EED0_F4C7);
    let mut vec = VecEnv::new(panda, &spec, n, ppo.threads, seed)?;
    let ckpt_dir = run_dir.join("checkpoints");
    let mut learner = Learner { agent, adam, norm, rng };
    // The speed input's statistics before any data: uniform over the scene's speed range.
    let speeds = spec.scene.speed_mps;
    let speed_prior = ((speeds.min + speeds.max) / 2.0, ((speeds.max - speeds.min).powi(2) / 12.0).max(1e-4));
    let init = init.as_deref().map(|path| Init { path, speed_prior, obs_count: ppo.init_obs_count });
    let start = restore(
        &mut learner,
        &mut vec,
        &ckpt_dir,
        resume,
        init,
        ThisRun { config_toml: &config_toml, seed, max_steps: spec.env.max_steps as usize },
    )?;
    let Learner { mut agent, mut adam, mut norm, mut rng } = learner;
    let mut global_step = start.global_step;

    // What a killed run logged after its last checkpoint (or, with no
    // checkpoint, at all) is logged again from here: cut it away first.
    super::logger::truncate_to(&run_dir, start.update, global_step)
        .map_err(|e| TrainError::Run { path: run_dir.clone(), reason: format!("cannot cut the logs back to the checkpoint: {e}") })?;
    let wall = Instant::now();
    std::fs::create_dir_all(&run_dir).map_err(|e| TrainError::Run { path: run_dir.clone(), reason: format!("cannot create it: {e}") })?;
    let mut logger = RunLogger::open(&run_dir, unix_time())
        .map_err(|e| TrainError::Run { path: run_dir.clone(), reason: format!("cannot open metrics: {e}") })?;
    let num_updates = ppo.num_updates();
    let mut last_checkpoint = ckpt_dir.clone();
    if !start.replayed {
        vec.reset()?;
    }
    let mut rollout = Rollout::new(ppo.steps_per_update / n, n, obs_dim);
    let settings = update::Settings {
        coefs: loss::Coefs { clip: ppo.clip_coef, ent: ppo.ent_coef, vf: ppo.vf_coef },
        max_grad_norm: ppo.max_grad_norm,
        target_kl: ppo.target_kl,
        two_threads: ppo.threads > 1,
        epochs: ppo.epochs,
        minibatch_size: ppo.minibatch_size,
        gradients: ppo.gradients,
    };

    for update in start.update..num_updates {
        if ppo.anneal_lr {
            adam.lr = ppo.learning_rate * (1.0 - update as f64 / num_updates as f64);
        }
        // ROLLOUT: the policy's forward passes by hand on a copy of the
        // weights with `analytic`, through torch as cleanrl with `autograd`.
        let forward = match ppo.gradients {
            Gradients::Analytic => Forward::Snapshot(Box::new(agent.snapshot())),
            Gradients::Autograd => Forward::Torch(&agent),
        };
        let std: Vec<f32> = to_vec(&agent.log_std.exp());
        let collected = rollout.collect(&mut vec, &forward, &std, &mut rng, &mut norm)?;
        drop(forward);
        global_step += rollout.rows() as u64;

        // GAE
        let (advantages, returns) = gae(&rollout.transitions(), &collected.last_values, ppo.gamma as f32, ppo.gae_lambda as f32);

        // UPDATE
        let t_update = Instant::now();
        let obs_all = Tensor::from_slice(&rollout.obs).view([rollout.rows() as i64, obs_dim as i64]);
        let batch = update::Batch {
            obs: &obs_all,
            actions: &rollout.actions,
            logprobs: &rollout.logprobs,
            advantages: &advantages,
            returns: &returns,
        };
        let sums = update::update(&mut agent, &mut adam, &batch, &mut rng, settings);
        let update_s = t_update.elapsed().as_secs_f64();
        let explained_variance = {
            let var_y = variance(&returns);
            let resid: Vec<f32> = returns.iter().zip(&rollout.values).map(|(r, v)| r - v).collect();
            if var_y == 0.0 {
                f64::NAN
            } else {
                1.0 - variance(&resid) / var_y
            }
        };

        // LOG
        let elapsed = start.wall_s + wall.elapsed().as_secs_f64();
        let ended = &collected.ended;
        let batches = sums.minibatches as f64;
        let stats = UpdateStats {
            update: update + 1,
            num_updates,
            global_step,
            sps: (rollout.rows() as f64) / (collected.total_s + update_s),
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
            env_s: collected.total_s,
            physics_s: collected.env_step_s,
            forward_s: collected.forward_s,
            update_s,
            qf1_value: f64::NAN,
            alpha: f64::NAN,
            alpha_loss: f64::NAN,
            wall_s: elapsed,
        };
        logger
            .log(&stats, unix_time())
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
                obs_rms: norm.obs.clone(),
                reward_scaler: norm.reward.clone(),
                rng: RngState::of(&rng),
                episode_counts: vec.episode_counts().to_vec(),
                wall_s: elapsed,
                config_toml: config_toml.clone(),
                algo: crate::rl::Algo::Ppo,
                offpolicy: None,
                episodes_in_flight: true,
                seed: Some(seed),
            };
            let episodes = [(in_flight::EPISODES, in_flight::to_bytes(vec.episode_actions(), &vec.obs, vec.obs_dim()))];
            last_checkpoint = weights::save(&ckpt_dir, &format!("update-{:06}", update + 1), &agent, &adam, &episodes, &state)?;
        }
    }
    Ok(TrainSummary { updates: num_updates, global_step, wall_s: start.wall_s + wall.elapsed().as_secs_f64(), last_checkpoint })
}

fn variance(v: &[f32]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().map(|x| f64::from(*x)).sum::<f64>() / n;
    v.iter().map(|x| (f64::from(*x) - mean).powi(2)).sum::<f64>() / n
}

pub(crate) fn unix_time() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}
