//! N environments stepped on worker threads (one Bullet world each), with
//! automatic reset, observations and rewards gathered into flat buffers for
//! one policy forward per step. Episode seeds derive from (seed, env index,
//! episode count), so a run is deterministic for a given seed and N,
//! whatever the number of threads.
use std::sync::Arc;

use rayon::prelude::*;

use super::config::EnvSpec;
use super::grasp_env::{EnvError, GraspEnv, StepInfo, ACT_DIM};
use super::observation::Observation;
use crate::robot::Panda;
use crate::task::mix_seed;

/// Seed of episode `episode` of env `env`.
pub fn episode_seed(seed: u64, env: usize, episode: u64) -> u64 {
    mix_seed(mix_seed(seed ^ ((env as u64) << 32)) ^ episode)
}

/// One finished episode, reported when an env auto-resets.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeEnd {
    pub env: usize,
    pub return_: f64,
    pub length: u32,
    pub info: StepInfo,
}

/// The vectorized environment.
pub struct VecEnv {
    envs: Vec<GraspEnv>,
    seed: u64,
    episodes: Vec<u64>,
    returns: Vec<f64>,
    pool: rayon::ThreadPool,
    obs_dim: usize,
    /// Observations after the last step (N x `obs_dim`): after an auto-reset, the
    /// new episode's first observation (as Gymnasium's vector envs).
    pub obs: Vec<f32>,
    pub rewards: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// The last observation of an episode that just ended (for bootstrapping
    /// truncated episodes); equals `obs` for envs that did not end.
    pub final_obs: Vec<f32>,
    /// Episodes that ended in the last step.
    pub finished: Vec<EpisodeEnd>,
}

impl VecEnv {
    /// `n` environments over `threads` worker threads.
    pub fn new(panda: Arc<Panda>, spec: &EnvSpec, n: usize, threads: usize, seed: u64) -> Result<VecEnv, EnvError> {
        let envs = (0..n.max(1)).map(|_| GraspEnv::new(panda.clone(), spec)).collect::<Result<Vec<_>, _>>()?;
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build().expect("thread pool");
        let n = envs.len();
        let obs_dim = spec.env.observation.dim();
        Ok(VecEnv {
            obs_dim,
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
            finished: Vec::new(),
        })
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

    /// Episodes started so far per env (the next episode's index).
    pub fn episode_counts(&self) -> &[u64] {
        &self.episodes
    }

    /// Restores episode counters (resuming a run).
    pub fn set_episode_counts(&mut self, counts: &[u64]) {
        self.episodes.copy_from_slice(counts);
    }

    /// Resets every env to its next episode.
    pub fn reset(&mut self) -> Result<(), EnvError> {
        let seed = self.seed;
        let episodes = &mut self.episodes;
        let results: Vec<Result<Observation, EnvError>> = self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(episodes.par_iter_mut())
                .enumerate()
                .map(|(i, (env, ep))| {
                    let s = episode_seed(seed, i, *ep);
                    *ep += 1;
                    env.reset(s).map(|(o, _)| o)
                })
                .collect()
        });
        let d = self.obs_dim;
        for (i, r) in results.into_iter().enumerate() {
            r?.write(&mut self.obs[i * d..(i + 1) * d]);
        }
        self.final_obs.copy_from_slice(&self.obs);
        self.returns.iter_mut().for_each(|r| *r = 0.0);
        Ok(())
    }

    /// Steps every env with its action (N x 7, row-major); ended envs reset.
    pub fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        assert_eq!(actions.len(), self.envs.len() * ACT_DIM, "one action per env");
        let seed = self.seed;
        let episodes = &mut self.episodes;
        type Out = Result<(crate::env::Step, Option<Observation>), EnvError>;
        let results: Vec<Out> = self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(episodes.par_iter_mut())
                .zip(actions.par_chunks(ACT_DIM))
                .enumerate()
                .map(|(i, ((env, ep), a))| {
                    let step = env.step(a)?;
                    let reset_obs = if step.terminated || step.truncated {
                        let s = episode_seed(seed, i, *ep);
                        *ep += 1;
                        Some(env.reset(s)?.0)
                    } else {
                        None
                    };
                    Ok((step, reset_obs))
                })
                .collect()
        });
        self.finished.clear();
        let d = self.obs_dim;
        for (i, r) in results.into_iter().enumerate() {
            let (step, reset_obs) = r?;
            self.rewards[i] = step.reward as f32;
            self.terminated[i] = step.terminated;
            self.truncated[i] = step.truncated;
            self.returns[i] += step.reward;
            step.obs.write(&mut self.final_obs[i * d..(i + 1) * d]);
            match reset_obs {
                Some(o) => {
                    o.write(&mut self.obs[i * d..(i + 1) * d]);
                    self.finished.push(EpisodeEnd { env: i, return_: self.returns[i], length: step.info.steps, info: step.info });
                    self.returns[i] = 0.0;
                }
                None => step.obs.write(&mut self.obs[i * d..(i + 1) * d]),
            }
        }
        Ok(())
    }
}
