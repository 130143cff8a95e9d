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

/// Readings of resident memory a soak's trace takes at even steps of the run
/// (the last after its last step), besides the one before its first.
pub const TRACE_READINGS: u64 = 64;

/// `bench soak`'s settings.
#[derive(Debug, Clone)]
pub struct SoakOptions {
    pub envs: usize,
    pub threads: usize,
    /// Env steps in all (each vector step is `envs` of them).
    pub steps: u64,
    /// Env steps before the first memory reading and the timing (the envs
    /// warm up); fewer than `steps`. None: a tenth of them.
    pub warmup_steps: Option<u64>,
}

/// Resident memory once `env_steps` env steps had run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct RssReading {
    pub env_steps: u64,
    pub rss_kib: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    pub bench: &'static str,
    pub env_steps: u64,
    pub envs: usize,
    pub threads: usize,
    /// Env steps before `rss_start_kib` and the timing.
    pub warmup_steps: u64,
    /// Resident memory after the warm-up and at the end (KiB), and the growth
    /// between them relative to the first.
    pub rss_start_kib: u64,
    pub rss_end_kib: u64,
    pub rss_growth: f64,
    /// Resident memory before the first step, then `TRACE_READINGS` times
    /// (at most once a step) at even steps of the run up to its last, each
    /// with the env steps run.
    pub rss_trace_kib: Vec<RssReading>,
    /// Episodes the physics blew up in (`env::Blowup`), and episodes ended in all.
    pub nan_events: usize,
    pub resets: usize,
    /// Env steps per second after the warm-up.
    pub env_steps_per_s: f64,
    pub wall_s: f64,
    pub git_rev: &'static str,
}

/// Vector steps of the warm-up and of the whole run, the warm-up shorter.
fn vector_steps(o: &SoakOptions) -> anyhow::Result<(u64, u64)> {
    let n = o.envs as u64;
    let warmup_steps = o.warmup_steps.unwrap_or(o.steps / 10);
    let (warmup, all) = (warmup_steps.div_ceil(n), o.steps.div_ceil(n));
    if warmup >= all {
        anyhow::bail!(
            "a warm-up of {warmup_steps} env steps leaves none of the run's {} ({all} steps of {n} envs) to time: \
             the warm-up must be shorter than the run",
            o.steps
        );
    }
    Ok((warmup, all))
}

/// Whether the trace reads memory after vector step `k` of `all`: reading
/// `i` of `TRACE_READINGS` comes after the step that reaches `i / TRACE_READINGS` of the run.
fn trace_reading_due(k: u64, all: u64) -> bool {
    (k + 1) * TRACE_READINGS / all > k * TRACE_READINGS / all
}

/// Runs the soak.
pub fn soak(config: &Config, seed: u64, o: &SoakOptions) -> anyhow::Result<SoakReport> {
    let (warmup, vector_steps) = vector_steps(o)?;
    let panda = Arc::new(crate::app::load_panda(config)?);
    let mut vec = VecEnv::new(panda, &config.env_spec(), o.envs, o.threads, seed)?;
    vec.reset()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut actions = vec![0.0f32; o.envs * ACT_DIM];
    let n = o.envs as u64;
    let (mut nan_events, mut resets, mut rss_start) = (0, 0, rss_kib());
    let mut trace = vec![RssReading { env_steps: 0, rss_kib: rss_start }];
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
        if trace_reading_due(k, vector_steps) {
            trace.push(RssReading { env_steps: (k + 1) * n, rss_kib: rss_kib() });
        }
    }
    let timed_s = timed_from.elapsed().as_secs_f64();
    let rss_end = rss_kib();
    Ok(SoakReport {
        bench: "soak",
        env_steps: vector_steps * n,
        envs: o.envs,
        threads: o.threads,
        warmup_steps: warmup * n,
        rss_start_kib: rss_start,
        rss_end_kib: rss_end,
        rss_growth: (rss_end as f64 - rss_start as f64) / rss_start.max(1) as f64,
        rss_trace_kib: trace,
        nan_events,
        resets,
        env_steps_per_s: ((vector_steps - warmup) * n) as f64 / timed_s,
        wall_s: start.elapsed().as_secs_f64(),
        git_rev: env!("BELTGRASP_GIT_REV"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(steps: u64, warmup_steps: Option<u64>) -> SoakOptions {
        SoakOptions { envs: 4, threads: 2, steps, warmup_steps }
    }

    /// Issue 39: a run no longer than its warm-up timed and traced nothing.
    #[test]
    fn a_small_soak_times_its_steps_and_traces_memory_from_start_to_end() {
        let r = soak(&Config::embedded(), 0, &options(3000, None)).expect("the soak runs");
        assert!(r.env_steps_per_s > 0.0, "{r:?}");
        assert_eq!((r.env_steps, r.warmup_steps), (3000, 300));
        let steps: Vec<u64> = r.rss_trace_kib.iter().map(|x| x.env_steps).collect();
        assert_eq!(steps.len() as u64, 1 + TRACE_READINGS, "{steps:?}");
        assert!(steps.windows(2).all(|w| w[0] < w[1]), "{steps:?}");
        assert_eq!((steps[0], steps[steps.len() - 1]), (0, 3000));
        assert!(r.rss_trace_kib.iter().all(|x| x.rss_kib > 0), "{r:?}");
    }

    #[test]
    fn the_trace_reads_memory_at_even_steps_up_to_the_last() {
        let due = |all: u64| (0..all).filter(|&k| trace_reading_due(k, all)).collect::<Vec<_>>();
        let long = due(1000);
        assert_eq!((long.len() as u64, long[0], long[long.len() - 1]), (TRACE_READINGS, 15, 999));
        assert!(long.windows(2).all(|w| (15..=16).contains(&(w[1] - w[0]))), "{long:?}");
        // A run of fewer steps than readings reads after every step.
        assert_eq!(due(5), vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn a_warm_up_as_long_as_the_run_is_refused() {
        assert_eq!(vector_steps(&options(1000, Some(100))).unwrap(), (25, 250));
        let e = vector_steps(&options(1000, Some(1000))).unwrap_err().to_string();
        assert!(e.contains("a warm-up of 1000 env steps leaves none of the run's 1000"), "{e}");
        // Rounded up to whole vector steps, 998 of 1000 steps leave none either.
        assert!(vector_steps(&options(1000, Some(998))).is_err());
    }
}
