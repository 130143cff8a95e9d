//! `bench soak`: random actions in many envs on all cores for millions of
//! env steps, watching resident memory, episode resets and physics
//! blow-ups. Memory must stay flat once the envs are warm.
use std::sync::Arc;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::rss_kib;
use crate::config::Config;
use crate::env::{VecEnv, ACT_DIM};

/// `bench soak`'s settings.
#[derive(Debug, Clone)]
pub struct SoakOptions {
    pub envs: usize,
    pub threads: usize,
    /// Env steps in all (each vector step is `envs` of them).
    pub steps: u64,
    /// Env steps before the first memory reading (the envs warm up).
    pub warmup_steps: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    pub bench: &'static str,
    pub env_steps: u64,
    pub envs: usize,
    pub threads: usize,
    /// Resident memory after the warm-up and at the end (KiB), and the growth
    /// between them relative to the first.
    pub rss_start_kib: u64,
    pub rss_end_kib: u64,
    pub rss_growth: f64,
    /// Resident memory every tenth of the run after the warm-up (KiB).
    pub rss_trace_kib: Vec<u64>,
    /// Episodes the physics blew up in (`env::Blowup`), and episodes ended in all.
    pub nan_events: usize,
    pub resets: usize,
    pub env_steps_per_s: f64,
    pub wall_s: f64,
    pub git_rev: &'static str,
}

/// Runs the soak.
pub fn soak(config: &Config, seed: u64, o: &SoakOptions) -> anyhow::Result<SoakReport> {
    let panda = Arc::new(crate::app::load_panda(config)?);
    let mut vec = VecEnv::new(panda, &config.env_spec(), o.envs, o.threads, seed)?;
    vec.reset()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut actions = vec![0.0f32; o.envs * ACT_DIM];
    let n = o.envs as u64;
    let vector_steps = o.steps.div_ceil(n);
    let warmup = o.warmup_steps.min(o.steps).div_ceil(n);
    let tenth = ((vector_steps - warmup) / 10).max(1);
    let (mut nan_events, mut resets, mut trace, mut rss_start) = (0, 0, Vec::new(), rss_kib());
    let start = Instant::now();
    let mut timed_from = start;
    for k in 0..vector_steps {
        if k == warmup {
            rss_start = rss_kib();
            timed_from = Instant::now();
        }
        actions.iter_mut().for_each(|v| *v = rng.random_range(-1.0..=1.0));
        vec.step(&actions)?;
        resets += vec.finished.len();
        nan_events += vec.finished.iter().filter(|e| e.info.blowup.is_some()).count();
        if k >= warmup && (k - warmup) % tenth == 0 {
            trace.push(rss_kib());
        }
    }
    let rss_end = rss_kib();
    let timed_steps = (vector_steps - warmup) * n;
    Ok(SoakReport {
        bench: "soak",
        env_steps: vector_steps * n,
        envs: o.envs,
        threads: o.threads,
        rss_start_kib: rss_start,
        rss_end_kib: rss_end,
        rss_growth: (rss_end as f64 - rss_start as f64) / rss_start.max(1) as f64,
        rss_trace_kib: trace,
        nan_events,
        resets,
        env_steps_per_s: timed_steps as f64 / timed_from.elapsed().as_secs_f64(),
        wall_s: start.elapsed().as_secs_f64(),
        git_rev: env!("BELTGRASP_GIT_REV"),
    })
}
