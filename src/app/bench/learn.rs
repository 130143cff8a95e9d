//! The learning benches: `bench env` (the vectorized env with random
//! actions), `bench ppo` (training throughput with its breakdown) and
//! `bench offpolicy` (SAC's, TD3's and DDPG's, once they learn).
use std::sync::Arc;
use std::time::Instant;

use anyhow::bail;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::config::Config;
use crate::env::{EnvSpec, VecEnv};
use crate::learn::{self, UpdateStats};
use crate::rl;
use crate::util::Validate;

/// `bench env`'s settings.
#[derive(Debug, Clone)]
pub struct EnvBenchOptions {
    pub envs: usize,
    pub threads: usize,
    /// Vector steps to time (each steps every env once).
    pub steps: usize,
    /// Physics steps per action (default: the config's env.substeps).
    pub substeps: Option<u32>,
}

/// `bench ppo`'s settings.
#[derive(Debug, Clone)]
pub struct PpoBenchOptions {
    pub envs: usize,
    pub threads: usize,
    /// PPO updates, the first untimed (a warm-up).
    pub updates: u64,
    /// Physics steps per action (default: the config's env.substeps).
    pub substeps: Option<u32>,
}

#[derive(Debug, Clone, Serialize)]
pub struct EnvBenchReport {
    pub bench: &'static str,
    pub env_steps_per_s: f64,
    pub us_per_env_step: f64,
    pub envs: usize,
    pub threads: usize,
    pub substeps: u32,
    pub control_hz: f64,
    pub episodes_finished: usize,
    pub git_rev: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct PpoBenchReport {
    pub bench: &'static str,
    pub env_steps_per_s: f64,
    pub updates_timed: u64,
    pub env_steps_timed: u64,
    /// Rollout time, of which stepping the vectorized env (physics + env logic)
    /// and the policy's forward passes; the rest is bookkeeping.
    pub rollout_s: f64,
    pub env_step_s: f64,
    pub policy_forward_s: f64,
    pub update_s: f64,
    pub rollout_share: f64,
    pub envs: usize,
    pub threads: usize,
    pub substeps: u32,
    pub control_hz: f64,
    /// The physics it ran: the profile, the time step and the solver's iterations.
    pub physics_profile: crate::physics::PhysicsProfile,
    pub dt_s: f64,
    pub solver_iterations: u32,
    pub wall_s: f64,
    pub git_rev: &'static str,
}

/// `bench env`: vector steps per second with random actions.
pub fn env(config: &Config, seed: u64, a: &EnvBenchOptions) -> anyhow::Result<EnvBenchReport> {
    let mut env_cfg = config.env.clone();
    if let Some(s) = a.substeps {
        env_cfg.substeps = s;
    }
    env_cfg.validate().map_err(|e| anyhow::anyhow!("--substeps: {e}"))?;
    let panda = Arc::new(super::super::load_panda(config)?);
    let spec = EnvSpec { env: env_cfg.clone(), ..config.env_spec() };
    let mut vec = VecEnv::new(panda, &spec, a.envs, a.threads, seed)?;
    vec.reset()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut run = |steps: usize| -> anyhow::Result<(f64, usize)> {
        let t = Instant::now();
        let episodes = vec.random_steps(steps, &mut rng)?;
        Ok((t.elapsed().as_secs_f64(), episodes))
    };
    run(50)?;
    let (secs, episodes) = run(a.steps)?;
    let steps = (a.steps * a.envs) as f64;
    Ok(EnvBenchReport {
        bench: "env",
        env_steps_per_s: steps / secs,
        us_per_env_step: secs * 1e6 / steps,
        envs: a.envs,
        threads: a.threads,
        substeps: env_cfg.substeps,
        control_hz: 1.0 / env_cfg.control_dt_s(config.physics.dt_s),
        episodes_finished: episodes,
        git_rev: env!("BELTGRASP_GIT_REV"),
    })
}

/// `bench ppo`: training throughput, env steps per second including the updates.
pub fn ppo(config: &Config, seed: u64, a: &PpoBenchOptions) -> anyhow::Result<PpoBenchReport> {
    let mut config = config.clone();
    if let Some(s) = a.substeps {
        config.env.substeps = s;
    }
    config.ppo.num_envs = a.envs;
    config.ppo.threads = a.threads;
    config.ppo.steps_per_update = (config.ppo.steps_per_update / a.envs).max(1) * a.envs;
    config.ppo.total_steps = a.updates * config.ppo.steps_per_update as u64;
    config.ppo.checkpoint_every = u64::MAX / 2;
    config.env.validate().map_err(|e| anyhow::anyhow!("--substeps: {e}"))?;
    config.ppo.validate().map_err(|e| anyhow::anyhow!("--envs: {e}"))?;
    let dir = std::env::temp_dir().join(format!("beltgrasp-bench-ppo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let panda = Arc::new(super::super::load_panda(&config)?);
    let (mut env_s, mut physics_s, mut forward_s, mut update_s, mut steps) = (0.0, 0.0, 0.0, 0.0, 0u64);
    let mut first = true;
    let mut on_update = |s: &UpdateStats| {
        // The first update warms caches up; it is not timed.
        if !first {
            env_s += s.env_s;
            physics_s += s.physics_s;
            forward_s += s.forward_s;
            update_s += s.update_s;
            steps += config.ppo.steps_per_update as u64;
        }
        first = false;
    };
    let wall = Instant::now();
    learn::train(crate::app::train::setup(&config, panda, seed, dir.clone(), false, None, &mut on_update))?;
    let _ = std::fs::remove_dir_all(&dir);
    if steps == 0 {
        bail!("--updates must be at least 2 (the first one is a warm-up)");
    }
    Ok(PpoBenchReport {
        bench: "ppo",
        env_steps_per_s: steps as f64 / (env_s + update_s),
        updates_timed: a.updates - 1,
        env_steps_timed: steps,
        rollout_s: env_s,
        env_step_s: physics_s,
        policy_forward_s: forward_s,
        update_s,
        rollout_share: env_s / (env_s + update_s),
        envs: a.envs,
        threads: a.threads,
        substeps: config.env.substeps,
        control_hz: 1.0 / config.env.control_dt_s(config.physics.dt_s),
        physics_profile: config.physics.profile,
        dt_s: config.physics.dt_s,
        solver_iterations: config.physics.solver_iterations,
        wall_s: wall.elapsed().as_secs_f64(),
        git_rev: env!("BELTGRASP_GIT_REV"),
    })
}

/// `bench offpolicy`'s settings.
#[derive(Debug, Clone)]
pub struct OffPolicyBenchOptions {
    pub algos: Vec<rl::Algo>,
    /// Env steps timed after the warm-up (learning starts after `warmup`
    /// random steps; the first metrics row of learning is untimed too).
    pub steps: u64,
    pub warmup: u64,
    pub envs: usize,
    pub threads: usize,
    /// Gradient steps per env step (default: the config's).
    pub replay_ratio: Option<f64>,
}

/// One learner's throughput.
#[derive(Debug, Clone, Serialize)]
pub struct OffPolicyBenchRow {
    pub algo: &'static str,
    /// Env steps per second with the learning: what a training run makes.
    pub env_steps_per_s: f64,
    pub gradient_steps_per_s: f64,
    pub ms_per_gradient_step: f64,
    /// Share of the time in the gradient steps.
    pub update_share: f64,
    pub env_steps_timed: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct OffPolicyBenchReport {
    pub bench: &'static str,
    pub rows: Vec<OffPolicyBenchRow>,
    pub envs: usize,
    pub threads: usize,
    pub replay_ratio: f64,
    pub batch_size: usize,
    pub hidden: i64,
    pub wall_s: f64,
    pub git_rev: &'static str,
}

/// `bench offpolicy`: each learner's training throughput once it learns.
pub fn offpolicy(config: &Config, seed: u64, a: &OffPolicyBenchOptions) -> anyhow::Result<OffPolicyBenchReport> {
    let mut config = config.clone();
    let o = &mut config.offpolicy;
    o.num_envs = a.envs;
    o.threads = a.threads;
    o.replay_ratio = a.replay_ratio.unwrap_or(o.replay_ratio);
    o.log_every = (a.steps / 10).max(a.envs as u64);
    o.total_steps = a.warmup + o.log_every + a.steps;
    o.checkpoint_every = u64::MAX / 2;
    o.save_replay = false;
    (o.sac.learning_starts, o.td3.learning_starts, o.ddpg.learning_starts) = (a.warmup, a.warmup, a.warmup);
    config.offpolicy.validate().map_err(|e| anyhow::anyhow!("--envs/--threads/--replay-ratio: {e}"))?;
    let panda = Arc::new(super::super::load_panda(&config)?);
    let wall = Instant::now();
    let mut rows = Vec::new();
    for &algo in &a.algos {
        if algo == rl::Algo::Ppo {
            bail!("--algos: ppo has `bench ppo`");
        }
        config.algo = algo;
        let dir = std::env::temp_dir().join(format!("beltgrasp-bench-offpolicy-{}-{}", algo.name(), std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let untimed = a.warmup + config.offpolicy.log_every;
        let (mut env_s, mut update_s, mut steps) = (0.0, 0.0, 0u64);
        let mut last_step = 0;
        let mut on_update = |s: &UpdateStats| {
            if last_step >= untimed {
                env_s += s.env_s;
                update_s += s.update_s;
                steps += s.global_step - last_step;
            }
            last_step = s.global_step;
        };
        let setup = crate::app::train::setup(&config, panda.clone(), seed, dir.clone(), false, None, &mut on_update);
        learn::train_offpolicy(setup, algo, &config.offpolicy)?;
        let _ = std::fs::remove_dir_all(&dir);
        let gradient_steps = steps as f64 * config.offpolicy.replay_ratio;
        rows.push(OffPolicyBenchRow {
            algo: algo.name(),
            env_steps_per_s: steps as f64 / (env_s + update_s),
            gradient_steps_per_s: gradient_steps / (env_s + update_s),
            ms_per_gradient_step: update_s * 1e3 / gradient_steps,
            update_share: update_s / (env_s + update_s),
            env_steps_timed: steps,
        });
    }
    let o = &config.offpolicy;
    Ok(OffPolicyBenchReport {
        bench: "offpolicy",
        rows,
        envs: o.num_envs,
        threads: o.threads,
        replay_ratio: o.replay_ratio,
        batch_size: o.batch_size,
        hidden: o.hidden,
        wall_s: wall.elapsed().as_secs_f64(),
        git_rev: env!("BELTGRASP_GIT_REV"),
    })
}
