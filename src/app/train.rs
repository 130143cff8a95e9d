//! `train`: a PPO, SAC, TD3 or DDPG run in its run folder. Picks the folder (a new name never
//! collides with an old run), writes the resolved config and the command,
//! trains (resuming from the latest checkpoint, or starting from another
//! run's weights), then draws the learning curve.
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;

use crate::config::Config;
use crate::env::PerceptionConfig;
use crate::learn::{self, TrainSetup, UpdateStats};
use crate::localize::Calibration;
use crate::rl;
use crate::util::write_file;

/// Where a run goes and how it starts.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// Run name (default: the config file's stem, else "default"; a new run
    /// without a name takes the first free `name`, `name-2`, ...).
    pub name: Option<String>,
    pub runs_dir: PathBuf,
    /// Continue the run from its latest checkpoint.
    pub resume: bool,
    /// Start from another run's checkpoint (curriculum transfer).
    pub init: Option<PathBuf>,
    /// The learner, in place of the config's `algo`.
    pub algo: Option<rl::Algo>,
    /// Override the learner's `total_steps` (`ppo` or `offpolicy`).
    pub total_steps: Option<u64>,
    /// Set `[env.perception]` to the error model this calibration fitted,
    /// each axis's noise at least `noise_floor_m`.
    pub noise_model: Option<PathBuf>,
    pub noise_floor_m: f64,
    /// With `noise_model`: its frames seen this late (s), and through the track.
    pub latency_s: f64,
    pub track: bool,
    /// The `--config` file, whose stem names the run by default.
    pub config_path: Option<PathBuf>,
    /// The command line, saved as command.txt.
    pub command_line: String,
    pub seed: u64,
}

/// What a finished run reports.
#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
    pub run: PathBuf,
    pub updates: u64,
    pub global_step: u64,
    pub wall_s: f64,
    pub this_session_s: f64,
    pub last_checkpoint: PathBuf,
    /// The last point of the 10-update mean of the success rate.
    pub final_success_rate: Option<f64>,
}

/// The config as saved with checkpoints: `total_steps` does not take part
/// (a run may be extended on resume).
fn identity_toml(config: &Config) -> String {
    let mut c = config.clone();
    c.ppo.total_steps = 0;
    c.offpolicy.total_steps = 0;
    c.to_toml()
}

/// The env steps a config's learner trains for.
pub fn total_steps(config: &Config) -> u64 {
    match config.algo {
        rl::Algo::Ppo => config.ppo.total_steps,
        _ => config.offpolicy.total_steps,
    }
}

/// The training setup of a config: everything but where it runs and how it starts.
pub fn setup<'a>(
    config: &Config,
    panda: Arc<crate::robot::Panda>,
    seed: u64,
    run_dir: PathBuf,
    resume: bool,
    init: Option<PathBuf>,
    on_update: &'a mut dyn FnMut(&UpdateStats),
) -> TrainSetup<'a> {
    TrainSetup {
        panda,
        spec: config.env_spec(),
        ppo: config.ppo.clone(),
        seed,
        run_dir,
        config_toml: identity_toml(config),
        resume,
        init,
        on_update,
    }
}

/// A run that cannot start as asked.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("run name {name:?}: a run name is one plain folder name")]
    BadName { name: String },
    #[error("resuming: {} has no checkpoint to resume from", dir.display())]
    NothingToResume { dir: PathBuf },
    #[error("{} already holds a run: resume it, or give the new run another name", dir.display())]
    RunExists { dir: PathBuf },
    #[error("resuming a run and starting it from another checkpoint exclude each other")]
    ResumeAndInit,
}

/// The run's folder name: `name`, else the config file's stem, else
/// "default"; a new unnamed run takes the first free `name`, `name-2`, ...
fn run_name(opts: &TrainOptions) -> anyhow::Result<String> {
    let name = opts
        .name
        .clone()
        .or_else(|| opts.config_path.as_deref().and_then(Path::file_stem).map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "default".into());
    if name.is_empty() || name.contains('/') || name.starts_with('.') {
        return Err(RunError::BadName { name }.into());
    }
    if opts.name.is_some() || opts.resume {
        return Ok(name);
    }
    let mut candidate = name.clone();
    let mut k = 2;
    while opts.runs_dir.join(&candidate).join("checkpoints").join("latest").exists() {
        candidate = format!("{name}-{k}");
        k += 1;
    }
    Ok(candidate)
}

/// Trains `config`'s stage; `on_update` sees every update's figures.
pub fn train(config: &Config, opts: &TrainOptions, on_update: &mut dyn FnMut(&UpdateStats)) -> anyhow::Result<TrainReport> {
    let mut config = config.clone();
    if let Some(algo) = opts.algo {
        config.algo = algo;
    }
    if let Some(t) = opts.total_steps {
        config.ppo.total_steps = t;
        config.offpolicy.total_steps = t;
    }
    if let Some(cal) = &opts.noise_model {
        // Training sees the errors the real pipeline makes (`calibrate`'s fit).
        let cal = Calibration::load(cal)?;
        let mut p = PerceptionConfig::from_error_model(&cal.error_model);
        p.noise_std_m = p.noise_std_m.map(|s| s.max(opts.noise_floor_m));
        p.latency_s = opts.latency_s;
        p.track = opts.track;
        config.env.perception = p;
    }
    let name = run_name(opts)?;
    let run_dir = opts.runs_dir.join(&name);
    let has_checkpoint = run_dir.join("checkpoints").join("latest").exists();
    if opts.resume && !has_checkpoint {
        return Err(RunError::NothingToResume { dir: run_dir }.into());
    }
    if !opts.resume && has_checkpoint {
        return Err(RunError::RunExists { dir: run_dir }.into());
    }
    if opts.resume && opts.init.is_some() {
        return Err(RunError::ResumeAndInit.into());
    }
    std::fs::create_dir_all(&run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    if !opts.resume {
        write_file(&run_dir.join("config.toml"), config.to_toml())?;
        write_file(&run_dir.join("command.txt"), format!("{}\nseed {}\n", opts.command_line, opts.seed))?;
    }
    let panda = Arc::new(super::load_panda(&config)?);
    let started = Instant::now();
    let setup = setup(&config, panda, opts.seed, run_dir.clone(), opts.resume, opts.init.clone(), on_update);
    let summary = match config.algo {
        rl::Algo::Ppo => learn::train(setup)?,
        algo => learn::train_offpolicy(setup, algo, &config.offpolicy)?,
    };
    let curve = learn::read_curve(&run_dir.join("metrics.csv"), "charts/success_rate").context("reading metrics.csv")?;
    let smoothed = smooth(&curve, 10);
    let png = run_dir.join("learning_curve.png");
    let title = format!("{name} ({}): success rate (10-row mean)", config.algo.name());
    learn::plot_curve(&smoothed, &title, &png).map_err(|e| anyhow::anyhow!("plotting {}: {e}", png.display()))?;
    Ok(TrainReport {
        run: run_dir,
        updates: summary.updates,
        global_step: summary.global_step,
        wall_s: summary.wall_s,
        this_session_s: started.elapsed().as_secs_f64(),
        last_checkpoint: summary.last_checkpoint,
        final_success_rate: smoothed.last().map(|p| p.1),
    })
}

/// The trailing mean over `window` points.
pub(crate) fn smooth(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    (0..points.len())
        .map(|i| {
            let lo = i.saturating_sub(window - 1);
            let s = &points[lo..=i];
            (points[i].0, s.iter().map(|p| p.1).sum::<f64>() / s.len() as f64)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_smoothed_curve_is_a_trailing_mean() {
        let s = smooth(&[(1.0, 0.0), (2.0, 1.0), (3.0, 1.0), (4.0, 0.0)], 2);
        assert_eq!(s, vec![(1.0, 0.0), (2.0, 0.5), (3.0, 1.0), (4.0, 0.5)]);
    }
}
