//! Where a PPO run starts: a fresh learner, the run's latest checkpoint
//! (`resume`: weights, Adam, statistics, RNG and the envs' episodes in
//! flight), or another run's weights and observation statistics (`init`,
//! the curriculum's transfer).
use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::adam::Adam;
use super::agent::{self, Agent};
use super::in_flight;
use super::rollout::Normalization;
use super::run::TrainError;
use super::weights;
use crate::env::VecEnv;
use crate::rl::checkpoint::{self, AgentShape, CheckpointError, TrainState};
use crate::rl::{PpoConfig, RewardScaler, RunningMeanStd};

/// Everything of the learner a checkpoint holds.
pub struct Learner {
    pub agent: Agent,
    pub adam: Adam,
    pub norm: Normalization,
    /// Every random draw of the learner (action noise, minibatch order).
    pub rng: ChaCha8Rng,
}

impl Learner {
    /// A fresh learner: the weights drawn by torch seeded with `seed`, the
    /// learner's RNG from `seed`, empty statistics for `envs` envs.
    pub fn fresh(ppo: &PpoConfig, shape: AgentShape, envs: usize, seed: u64) -> Learner {
        let agent = {
            let _rng = agent::torch_rng();
            tch::manual_seed(seed as i64);
            Agent::new(shape, ppo.log_std_init)
        };
        let adam = Adam::new(&agent.parameters(), ppo.learning_rate);
        let norm = Normalization {
            obs: ppo.norm_obs.then(|| RunningMeanStd::new(shape.obs_dim as usize)),
            reward: ppo.norm_reward.then(|| RewardScaler::new(envs, ppo.gamma)),
            clip_obs: ppo.clip_obs,
            clip_reward: ppo.clip_reward,
        };
        Learner { agent, adam, norm, rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5_EED0_F4C7) }
    }
}

/// Where the run stands after `restore`.
pub struct Start {
    pub update: u64,
    pub global_step: u64,
    pub wall_s: f64,
    /// The envs stand where the checkpoint left them (its episodes in
    /// flight replayed); otherwise they start with a reset.
    pub replayed: bool,
}

/// What `--init` brings into a fresh run: the checkpoint, the statistics a
/// speed input it lacks starts with (mean, variance), and how many steps its
/// observation statistics count as (None: their own count).
pub struct Init<'a> {
    pub path: &'a Path,
    pub speed_prior: (f64, f64),
    pub obs_count: Option<f64>,
}

/// What a checkpoint must match to be resumed (the config, the seed), and
/// the most actions an episode takes.
pub struct ThisRun<'a> {
    pub config_toml: &'a str,
    pub seed: u64,
    pub max_steps: usize,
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

/// Restores a run's state in place: everything from the latest checkpoint
/// of `ckpt_dir` with `resume`, the weights and observation statistics of
/// `init` otherwise (if given); a fresh start leaves all as it is.
pub fn restore(
    l: &mut Learner,
    vec: &mut VecEnv,
    ckpt_dir: &Path,
    resume: bool,
    init: Option<Init>,
    this: ThisRun,
) -> Result<Start, TrainError> {
    if resume {
        return resume_from(l, vec, ckpt_dir, this);
    }
    if let Some(init) = init {
        start_from(l, init)?;
    }
    Ok(Start { update: 0, global_step: 0, wall_s: 0.0, replayed: false })
}

/// Everything from the latest checkpoint of `ckpt_dir`, the envs' episodes
/// in flight included (with `this.max_steps` actions at most per episode).
fn resume_from(l: &mut Learner, vec: &mut VecEnv, ckpt_dir: &Path, this: ThisRun) -> Result<Start, TrainError> {
    let ThisRun { config_toml, seed, max_steps } = this;
    let dir = checkpoint::resolve(ckpt_dir)?;
    let state = checkpoint::read_state(&dir)?;
    if let Some(reason) = state.refuses_resume(config_toml, seed) {
        return Err(TrainError::Run { path: dir, reason });
    }
    weights::load_weights(&dir, &mut l.agent, &state)?;
    weights::load_optimizer(&dir, &mut l.adam, &state)?;
    let n = vec.num_envs();
    if state.episode_counts.len() != n {
        return Err(TrainError::Run { path: dir, reason: format!("saved with {} envs, this run has {n}", state.episode_counts.len()) });
    }
    l.norm.obs = state.obs_rms.clone();
    l.norm.reward = state.reward_scaler.clone();
    l.rng = state.rng.restore();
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
    Ok(Start { update: state.update, global_step: state.global_step, wall_s: state.wall_s, replayed: state.episodes_in_flight })
}

/// Another run's weights and observation statistics. A paper-layout policy
/// starts a run that also observes the speed: the new input's weights start
/// at zero, its statistics at `init.speed_prior`.
fn start_from(l: &mut Learner, init: Init) -> Result<(), TrainError> {
    let Init { path, speed_prior, obs_count } = init;
    let (loaded, rms, _, _) = load_policy(path)?;
    l.agent.copy_widened(&loaded).map_err(|reason| TrainError::Run {
        path: path.to_path_buf(),
        reason: format!("the starting checkpoint's network {:?} differs from this run's {:?} ({reason})", loaded.shape, l.agent.shape),
    })?;
    let extra = (l.agent.shape.obs_dim - loaded.shape.obs_dim) as usize;
    if l.norm.obs.is_some() {
        let (mean, var) = speed_prior;
        l.norm.obs = rms.map(|r| r.widened(&vec![mean; extra], &vec![var; extra])).or(l.norm.obs.take());
        if let (Some(count), Some(obs)) = (obs_count, l.norm.obs.as_mut()) {
            obs.count = count;
        }
    }
    Ok(())
}
