//! N environments stepped on worker threads (one Bullet world each), with
//! automatic reset, observations and rewards gathered into flat buffers for
//! one policy forward per step. Episode seeds derive from (seed, env index,
//! episode count), so a run is deterministic for a given seed and N,
//! whatever the number of threads.
use std::sync::Arc;

use rayon::prelude::*;

use super::config::EnvSpec;
use super::error::EnvError;
use super::grasp_env::{GraspEnv, ResetInfo, StepInfo};
use super::observation::Observation;
use super::space::ACT_DIM;
use crate::robot::Panda;
use crate::task::mix_seed;

/// Seed of episode `episode` of env `env`.
pub fn episode_seed(seed: u64, env: usize, episode: u64) -> u64 {
    mix_seed(mix_seed(seed ^ ((env as u64) << 32)) ^ episode)
}

/// Starts env `i`'s next episode, number `*episode` (then counted up),
/// with its seed from the run's `seed`.
fn start_next(env: &mut GraspEnv, seed: u64, i: usize, episode: &mut u64) -> Result<(Observation, ResetInfo), EnvError> {
    let s = episode_seed(seed, i, *episode);
    *episode += 1;
    env.reset(s)
}

/// One finished episode, reported when an env auto-resets.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeEnd {
    pub env: usize,
    pub return_: f64,
    pub length: u32,
    pub info: StepInfo,
}

/// When an env whose episode ended starts its next one (Gymnasium's
/// `AutoresetMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AutoReset {
    /// Inside the step that ended it: `obs` is the new episode's first
    /// observation, `final_obs` the ended one's last (what the learner uses).
    #[default]
    SameStep,
    /// At the env's next step, whose action is ignored: that step returns
    /// the new episode's first observation, reward 0, neither flag set
    /// (Gymnasium's default).
    NextStep,
}

/// The vectorized environment.
pub struct VecEnv {
    envs: Vec<GraspEnv>,
    seed: u64,
    episodes: Vec<u64>,
    returns: Vec<f64>,
    pool: rayon::ThreadPool,
    obs_dim: usize,
    autoreset: AutoReset,
    /// With `AutoReset::NextStep`: the env ended at the last step.
    resetting: Vec<bool>,
    /// Each env's actions since its episode began (steps x `ACT_DIM`).
    trails: Vec<Vec<f32>>,
    /// Observations after the last step (N x `obs_dim`): after an
    /// auto-reset, the new episode's first observation (`AutoReset::SameStep`).
    pub obs: Vec<f32>,
    pub rewards: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// The last observation of an episode that just ended (for bootstrapping
    /// truncated episodes); equals `obs` for envs that did not end.
    pub final_obs: Vec<f32>,
    /// Each env's `info` of the last step (None for an env that reset instead of stepping).
    pub infos: Vec<Option<StepInfo>>,
    /// Each env's reset info, for the envs that started an episode in the last call.
    pub reset_infos: Vec<Option<ResetInfo>>,
    /// Episodes that ended in the last step.
    pub finished: Vec<EpisodeEnd>,
}

/// What one env did in a step: its transition (None when it reset instead),
/// and the new episode's start if it began one.
type EnvOutcome = (Option<crate::env::Step>, Option<(Observation, ResetInfo)>);

impl VecEnv {
    /// `n` environments over `threads` worker threads.
    pub fn new(panda: Arc<Panda>, spec: &EnvSpec, n: usize, threads: usize, seed: u64) -> Result<VecEnv, EnvError> {
        let envs = (0..n.max(1)).map(|_| GraspEnv::new(panda.clone(), spec)).collect::<Result<Vec<_>, _>>()?;
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build().expect("thread pool");
        let n = envs.len();
        let obs_dim = spec.env.observation.dim();
        Ok(VecEnv {
            obs_dim,
            autoreset: AutoReset::SameStep,
            resetting: vec![false; n],
            trails: vec![Vec::new(); n],
            envs,
            seed,
            episodes: vec![0; n],
            returns: vec![0.0; n],
            pool,
            obs: vec![0.0; n * obs_dim],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            final_obs: vec![0.0; n * obs_dim],
            infos: vec![None; n],
            reset_infos: vec![None; n],
            finished: Vec::new(),
        })
    }

    /// The same envs with another autoreset mode (`SameStep` by default).
    pub fn with_autoreset(mut self, mode: AutoReset) -> VecEnv {
        self.autoreset = mode;
        self
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Floats per env in `obs` and `final_obs` (the config's `ObsLayout`).
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The first environment (for spaces and inspection).
    pub fn env(&self, i: usize) -> &GraspEnv {
        &self.envs[i]
    }

    /// Env `i`, to change it from outside (rendering, diagnostics); the
    /// vector's bookkeeping assumes only `step` and `reset` move it.
    pub fn env_mut(&mut self, i: usize) -> &mut GraspEnv {
        &mut self.envs[i]
    }

    /// Episodes started so far per env (the next episode's index).
    pub fn episode_counts(&self) -> &[u64] {
        &self.episodes
    }

    /// Restores episode counters (resuming a run).
    pub fn set_episode_counts(&mut self, counts: &[u64]) {
        self.episodes.copy_from_slice(counts);
    }

    /// Each env's actions since its episode in flight began, as `step`
    /// received them (steps x `ACT_DIM`).
    pub fn episode_actions(&self) -> &[Vec<f32>] {
        &self.trails
    }

    /// Brings every env back to where a stopped run left it: episode
    /// `counts[i] - 1` (the one in flight) started again and stepped through
    /// `actions[i]`, as `episode_counts` and `episode_actions` gave them.
    /// Episodes are deterministic, so on the same build and machine the envs
    /// stand exactly where they stood. Returns how many envs diverged (their
    /// episode ended during the replay, as on another machine it may): those
    /// start their next episode, as an autoreset would. For
    /// `AutoReset::SameStep` (the learners' mode): under `NextStep` an env
    /// waiting for its reset is not told apart from one at its episode's start.
    pub fn replay(&mut self, counts: &[u64], actions: &[Vec<f32>]) -> Result<usize, EnvError> {
        let n = self.envs.len();
        assert!(counts.len() == n && actions.len() == n, "one count and one action trail per env");
        for (ep, c) in self.episodes.iter_mut().zip(counts) {
            *ep = c.saturating_sub(1);
        }
        self.reset()?;
        let (seed, d) = (self.seed, self.obs_dim);
        let episodes = &mut self.episodes;
        type Replayed = (f64, Option<crate::env::Step>, Option<(Observation, ResetInfo)>);
        let results: Vec<Result<Replayed, EnvError>> = self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(episodes.par_iter_mut())
                .zip(self.trails.par_iter_mut())
                .zip(actions.par_iter())
                .enumerate()
                .map(|(i, (((env, ep), trail), actions))| {
                    let mut return_ = 0.0;
                    let mut last = None;
                    for a in actions.chunks_exact(ACT_DIM) {
                        let step = env.step(a)?;
                        return_ += step.reward;
                        if step.terminated || step.truncated {
                            trail.clear();
                            return Ok((0.0, None, Some(start_next(env, seed, i, ep)?)));
                        }
                        trail.extend_from_slice(a);
                        last = Some(step);
                    }
                    Ok((return_, last, None))
                })
                .collect()
        });
        let mut diverged = 0;
        for (i, r) in results.into_iter().enumerate() {
            let rows = i * d..(i + 1) * d;
            let (return_, last, restart) = r?;
            self.returns[i] = return_;
            if let Some(step) = last {
                step.obs.write(&mut self.obs[rows.clone()]);
                step.obs.write(&mut self.final_obs[rows.clone()]);
                self.infos[i] = Some(step.info);
                self.reset_infos[i] = None;
            }
            if let Some((o, info)) = restart {
                diverged += 1;
                o.write(&mut self.obs[rows.clone()]);
                o.write(&mut self.final_obs[rows]);
                self.infos[i] = None;
                self.reset_infos[i] = Some(info);
            }
        }
        Ok(diverged)
    }

    /// Starts the episode seeds over from `seed` (each env's count back to 0),
    /// as a new `VecEnv` of that seed would; takes effect at the next `reset`.
    pub fn reseed(&mut self, seed: u64) {
        self.seed = seed;
        self.episodes.iter_mut().for_each(|e| *e = 0);
    }

    /// Resets every env to its next episode.
    pub fn reset(&mut self) -> Result<(), EnvError> {
        let seed = self.seed;
        let episodes = &mut self.episodes;
        let results: Vec<Result<(Observation, ResetInfo), EnvError>> = self.pool.install(|| {
            self.envs.par_iter_mut().zip(episodes.par_iter_mut()).enumerate().map(|(i, (env, ep))| start_next(env, seed, i, ep)).collect()
        });
        let d = self.obs_dim;
        for (i, r) in results.into_iter().enumerate() {
            let (o, info) = r?;
            o.write(&mut self.obs[i * d..(i + 1) * d]);
            self.reset_infos[i] = Some(info);
            self.infos[i] = None;
        }
        self.final_obs.copy_from_slice(&self.obs);
        self.returns.iter_mut().for_each(|r| *r = 0.0);
        self.resetting.iter_mut().for_each(|r| *r = false);
        self.trails.iter_mut().for_each(Vec::clear);
        Ok(())
    }

    /// `steps` steps of uniform random actions in [-1, 1] drawn from `rng`
    /// (what `bench env` and the bindings' bench time). Returns the episodes
    /// that ended.
    pub fn random_steps(&mut self, steps: usize, rng: &mut rand_chacha::ChaCha8Rng) -> Result<usize, EnvError> {
        use rand::Rng;
        let mut actions = vec![0.0f32; self.envs.len() * ACT_DIM];
        let mut episodes = 0;
        for _ in 0..steps {
            actions.iter_mut().for_each(|v| *v = rng.random_range(-1.0..=1.0));
            self.step(&actions)?;
            episodes += self.finished.len();
        }
        Ok(episodes)
    }

    /// Steps every env with its action (N x 7, row-major); ended envs reset
    /// as the autoreset mode says.
    pub fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        assert_eq!(actions.len(), self.envs.len() * ACT_DIM, "one action per env");
        let (seed, mode) = (self.seed, self.autoreset);
        let episodes = &mut self.episodes;
        let resetting = &mut self.resetting;
        let results: Vec<Result<EnvOutcome, EnvError>> = self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(episodes.par_iter_mut())
                .zip(resetting.par_iter_mut())
                .zip(self.trails.par_iter_mut())
                .zip(actions.par_chunks(ACT_DIM))
                .enumerate()
                .map(|(i, ((((env, ep), resetting), trail), a))| {
                    if std::mem::take(resetting) {
                        return Ok((None, Some(start_next(env, seed, i, ep)?)));
                    }
                    let step = env.step(a)?;
                    let ended = step.terminated || step.truncated;
                    // The trail holds the episode in flight's actions only.
                    if ended {
                        trail.clear();
                    } else {
                        trail.extend_from_slice(a);
                    }
                    let start = match mode {
                        AutoReset::SameStep if ended => Some(start_next(env, seed, i, ep)?),
                        _ => {
                            *resetting = ended;
                            None
                        }
                    };
                    Ok((Some(step), start))
                })
                .collect()
        });
        self.finished.clear();
        let d = self.obs_dim;
        for (i, r) in results.into_iter().enumerate() {
            let (step, start) = r?;
            let rows = i * d..(i + 1) * d;
            self.reset_infos[i] = None;
            match step {
                Some(step) => {
                    self.rewards[i] = step.reward as f32;
                    self.terminated[i] = step.terminated;
                    self.truncated[i] = step.truncated;
                    self.returns[i] += step.reward;
                    step.obs.write(&mut self.final_obs[rows.clone()]);
                    step.obs.write(&mut self.obs[rows.clone()]);
                    if step.terminated || step.truncated {
                        self.finished.push(EpisodeEnd {
                            env: i,
                            return_: self.returns[i],
                            length: step.info.steps,
                            info: step.info.clone(),
                        });
                        self.returns[i] = 0.0;
                    }
                    self.infos[i] = Some(step.info);
                }
                None => {
                    self.rewards[i] = 0.0;
                    self.terminated[i] = false;
                    self.truncated[i] = false;
                    self.infos[i] = None;
                }
            }
            if let Some((o, info)) = start {
                o.write(&mut self.obs[rows.clone()]);
                if self.infos[i].is_none() {
                    o.write(&mut self.final_obs[rows]);
                }
                self.reset_infos[i] = Some(info);
            }
        }
        Ok(())
    }
}
