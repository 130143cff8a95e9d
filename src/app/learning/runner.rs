//! Running an experiment: each arm's seeds trained (or resumed, or skipped
//! when finished), evaluated over held-out episodes and recorded under
//! `--out/finished/`, then the report aggregated and written.
use std::path::{Path, PathBuf};

use anyhow::Context;

use super::report::{arm_report, CurvePoint, ExperimentReport, RunCurve, EVAL_SEED};
use crate::app::arms::{Arm, Experiment};
use crate::app::bands::interpolate;
use crate::config::Config;
use crate::learn;
use crate::rl::{self, Algo};
use crate::util::{write_file, Commit, StagedDir};

/// What an experiment runs and where.
#[derive(Debug, Clone)]
pub struct ExperimentOptions {
    pub experiment: Experiment,
    pub arms: Vec<Arm>,
    pub seeds: Vec<u64>,
    /// Env steps of every run.
    pub steps: u64,
    pub out: PathBuf,
    /// Points of the curves' common grid.
    pub grid_points: usize,
    /// Held-out episodes each finished run is evaluated on (0: none).
    pub eval_episodes: usize,
    /// Train nothing: report the runs already finished under `out` (arms
    /// with none are left out), for an experiment that spans several sittings;
    /// a finished run not yet evaluated is evaluated (a few seconds per run).
    pub report_only: bool,
    /// Runs trained side by side (each on the threads its config gives it).
    pub jobs: usize,
}

/// Runs (or resumes, or skips when finished) every arm's seeds, `opts.jobs`
/// runs at a time, each evaluated and recorded as soon as it finishes, then
/// aggregates and writes `<experiment>.csv`, `.png`, `.json` and `.md`.
/// `on_run` sees every update of every run (from the worker threads when
/// `jobs` > 1).
pub fn run(opts: &ExperimentOptions, on_run: &(dyn Fn(&str, u64, &learn::UpdateStats) + Sync)) -> anyhow::Result<ExperimentReport> {
    if opts.seeds.is_empty() || opts.arms.is_empty() {
        anyhow::bail!("{}: no seeds or no arms to run", opts.experiment);
    }
    if opts.jobs == 0 {
        anyhow::bail!("{}: jobs must be at least 1", opts.experiment);
    }
    // Seed by seed, so that every arm has a first run early.
    let planned: Vec<(&Arm, u64)> = opts.seeds.iter().flat_map(|&seed| opts.arms.iter().map(move |arm| (arm, seed))).collect();
    let finished = crate::util::try_map(&planned, opts.jobs, |&(arm, seed)| finish(opts, arm, seed, on_run))?;
    let curves: Vec<RunCurve> = finished.into_iter().flatten().collect();
    if curves.is_empty() {
        let (runs_dir, records) = (opts.out.join(RUNS), opts.out.join(FINISHED));
        anyhow::bail!("{}: no finished run under {} or {} to report", opts.experiment, runs_dir.display(), records.display());
    }
    let arms = opts
        .arms
        .iter()
        .filter(|arm| curves.iter().any(|c| c.arm == arm.name))
        .map(|arm| arm_report(arm, &curves, opts.grid_points, opts.steps))
        .collect::<Vec<_>>();
    let report =
        ExperimentReport { experiment: opts.experiment, steps: opts.steps, eval_episodes: opts.eval_episodes, arms, out: opts.out.clone() };
    write_outputs(&report, &curves, &opts.out)?;
    Ok(report)
}

/// One run of `arm` on `seed`: trained (or resumed) unless it is finished or
/// recorded, evaluated, and recorded; None when `report_only` and it is not
/// finished.
fn finish(
    opts: &ExperimentOptions,
    arm: &Arm,
    seed: u64,
    on_run: &(dyn Fn(&str, u64, &learn::UpdateStats) + Sync),
) -> anyhow::Result<Option<RunCurve>> {
    let name = format!("{}-seed{seed}", arm.name);
    let run = opts.out.join(RUNS).join(&name);
    let record = opts.out.join(FINISHED).join(&name);
    // SAC's noise depends on the state: its runs are evaluated on the mean alone.
    let stochastic_eval = arm.config.algo != Algo::Sac;
    let files = record_files(opts.eval_episodes, stochastic_eval);
    let recorded = is_recorded(&record, opts.steps, &files);
    let done = recorded || rl::checkpoint::latest_state(&run).is_ok_and(|s| s.global_step >= opts.steps);
    if !done && opts.report_only {
        return Ok(None);
    }
    if !done {
        train_run(opts, arm, seed, &name, on_run)?;
    }
    let source = if recorded { &record } else { &run };
    let mut curve = read_run(source, &arm.name, seed)?;
    let eval_config = arm.eval_config();
    if let Some(e) = evaluate(&eval_config, source, opts.eval_episodes, false).with_context(|| format!("evaluating {name}"))? {
        (curve.eval_success, curve.eval_tilt_deg) = (Some(e.success), e.tilt_deg);
    }
    if stochastic_eval {
        curve.eval_stochastic = evaluate(&eval_config, source, opts.eval_episodes, true)
            .with_context(|| format!("evaluating {name} (stochastic)"))?
            .map(|e| e.success);
    }
    if !recorded {
        write_record(&run, &record, opts.steps, &files).with_context(|| format!("recording {name}"))?;
    }
    Ok(Some(curve))
}

/// Trains run `name` of `arm` on `seed` to the experiment's env steps,
/// resuming it where its latest checkpoint left off.
fn train_run(
    opts: &ExperimentOptions,
    arm: &Arm,
    seed: u64,
    name: &str,
    on_run: &(dyn Fn(&str, u64, &learn::UpdateStats) + Sync),
) -> anyhow::Result<()> {
    let runs_dir = opts.out.join(RUNS);
    let resume = runs_dir.join(name).join("checkpoints/latest").exists();
    let train = crate::app::train::TrainOptions {
        name: Some(name.to_string()),
        runs_dir,
        resume,
        init: arm.init.clone(),
        algo: None,
        total_steps: Some(opts.steps),
        noise_model: None,
        noise_floor_m: 0.0,
        latency_s: 0.0,
        track: false,
        config_path: None,
        command_line: format!("reproduce {} (arm {}, seed {seed})", opts.experiment, arm.name),
        seed,
    };
    crate::app::train::train(&arm.config, &train, &mut |s| on_run(name, seed, s)).with_context(|| format!("run {name}"))?;
    Ok(())
}

/// Folder under `--out` of the finished runs' records: each run's
/// metrics.csv, its evaluations and `run.json` (its env steps), small enough
/// to commit beside the figure, so that an experiment whose runs span
/// machines reports the runs finished elsewhere without their checkpoints.
pub const FINISHED: &str = "finished";
/// Under an experiment's `--out`: one resumable run per arm and seed.
const RUNS: &str = "runs";

/// The files a finished run's record holds (`eval_episodes` held-out
/// episodes on the policy's mean, and with its noise when `stochastic`).
fn record_files(eval_episodes: usize, stochastic: bool) -> Vec<String> {
    let mut files = vec!["metrics.csv".to_string()];
    if eval_episodes > 0 {
        files.push(eval_file_name(eval_episodes, false));
        if stochastic {
            files.push(eval_file_name(eval_episodes, true));
        }
    }
    files
}

/// Whether `record` is a finished run of `steps` env steps holding `files`.
fn is_recorded(record: &Path, steps: u64, files: &[String]) -> bool {
    let recorded_steps = std::fs::read_to_string(record.join("run.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["env_steps"].as_u64());
    recorded_steps == Some(steps) && files.iter().all(|f| record.join(f).is_file())
}

/// Copies a finished run's `files` into its record, staged and renamed into place.
fn write_record(run: &Path, record: &Path, steps: u64, files: &[String]) -> anyhow::Result<()> {
    let staged = StagedDir::new(record)?;
    for f in files {
        let from = run.join(f);
        std::fs::copy(&from, staged.path().join(f)).with_context(|| format!("copying {}", from.display()))?;
    }
    write_file(&staged.path().join("run.json"), serde_json::to_string_pretty(&serde_json::json!({ "env_steps": steps }))? + "\n")?;
    staged.commit(Commit::Replace)?;
    Ok(())
}

fn eval_file_name(episodes: usize, stochastic: bool) -> String {
    let suffix = if stochastic { "-stochastic" } else { "" };
    format!("eval-{episodes}-seed{EVAL_SEED}{suffix}.json")
}

/// What the experiment keeps of an evaluation.
struct EvalSummary {
    success: f64,
    tilt_deg: Option<f64>,
}

impl EvalSummary {
    /// From `eval`'s JSON report; None when it lacks the success rate.
    fn from_json(v: &serde_json::Value) -> Option<EvalSummary> {
        Some(EvalSummary { success: v["success_rate"].as_f64()?, tilt_deg: v["mean_tilt_at_reach_deg"].as_f64() })
    }
}

/// A finished run's evaluation over `episodes` held-out episodes, perceived
/// as its config says, on the policy's mean or with its exploration noise
/// (`stochastic`), kept in the run's folder so that a second call reads it
/// back (a run's only while it is of the run's latest checkpoint: a run
/// trained on to more steps is evaluated again); None for no episodes.
fn evaluate(config: &Config, run: &Path, episodes: usize, stochastic: bool) -> anyhow::Result<Option<EvalSummary>> {
    if episodes == 0 {
        return Ok(None);
    }
    let file = run.join(eval_file_name(episodes, stochastic));
    // A record has no checkpoints: its evaluation is the one it was recorded with.
    let latest = rl::checkpoint::resolve(run).ok().and_then(|p| p.file_name().map(ToOwned::to_owned));
    let of_latest = |v: &serde_json::Value| {
        latest.as_ref().is_none_or(|name| v["checkpoint"].as_str().and_then(|c| Path::new(c).file_name()) == Some(name.as_os_str()))
    };
    if let Ok(text) = std::fs::read_to_string(&file) {
        let saved = serde_json::from_str::<serde_json::Value>(&text).ok().filter(of_latest);
        if let Some(e) = saved.as_ref().and_then(EvalSummary::from_json) {
            return Ok(Some(e));
        }
    }
    let opts = crate::app::eval::EvalOptions {
        checkpoint: run.to_path_buf(),
        episodes,
        speed_mps: None,
        object: None,
        stochastic,
        perception: crate::app::eval::PerceptionMode::Config,
        calibration: PathBuf::new(),
        detector: PathBuf::new(),
        occlusion: 0.0,
        track: false,
        latency_s: 0.0,
        hidden_s: None,
        detect_every: 1,
        actuation_delay_s: None,
        seed: EVAL_SEED,
        vibration: None,
        raw_localization: false,
        first_episode: 0,
    };
    let report = crate::app::eval::evaluate(config, &opts)?;
    write_file(&file, serde_json::to_string_pretty(&report)? + "\n")?;
    Ok(Some(EvalSummary { success: report.success_rate, tilt_deg: report.mean_tilt_at_reach_deg }))
}

/// A run's smoothed success curve with its wall-clock, from metrics.csv.
fn read_run(run: &Path, arm: &str, seed: u64) -> anyhow::Result<RunCurve> {
    let csv = run.join("metrics.csv");
    let success = learn::read_curve(&csv, "charts/success_rate").with_context(|| format!("reading {}", csv.display()))?;
    let wall = learn::read_curve(&csv, "time/wall_s").with_context(|| format!("reading {}", csv.display()))?;
    let smoothed = crate::app::train::smooth(&success, 10);
    let points = smoothed
        .iter()
        .map(|&(env_steps, success)| CurvePoint { env_steps, wall_s: interpolate(&wall, env_steps).unwrap_or(f64::NAN), success })
        .collect();
    Ok(RunCurve { arm: arm.to_string(), seed, points, eval_success: None, eval_stochastic: None, eval_tilt_deg: None })
}

/// The CSV (every band point and every run's curve), the JSON report, the
/// markdown table and the figure, staged and merged into `out` together.
fn write_outputs(r: &ExperimentReport, curves: &[RunCurve], out: &Path) -> anyhow::Result<()> {
    let staged = StagedDir::new(out)?;
    let dir = staged.path();
    write_file(&dir.join(format!("{}.csv", r.experiment)), csv(r, curves))?;
    write_file(&dir.join(format!("{}.json", r.experiment)), serde_json::to_string_pretty(r)? + "\n")?;
    write_file(&dir.join(format!("{}.md", r.experiment)), super::markdown::markdown(r))?;
    super::plots::plot(r, &dir.join(format!("{}.png", r.experiment))).map_err(|e| anyhow::anyhow!("{}.png: {e}", r.experiment))?;
    staged.commit(Commit::Merge)?;
    Ok(())
}

/// The CSV behind the figure: every arm's band points, then every run's curve.
fn csv(r: &ExperimentReport, curves: &[RunCurve]) -> String {
    let mut csv = String::from("kind,arm,seed,axis,x,mean,lo,hi\n");
    for a in &r.arms {
        for (axis, b) in [("env_steps", &a.by_steps), ("wall_s", &a.by_wall_s)] {
            for k in 0..b.x.len() {
                csv += &format!("band,{},,{axis},{},{},{},{}\n", a.arm, b.x[k], b.mean[k], b.lo[k], b.hi[k]);
            }
        }
    }
    csv + &curve_rows(curves)
}

/// The CSV's rows of each run's curve (env steps, smoothed success).
fn curve_rows(curves: &[RunCurve]) -> String {
    let mut rows = String::new();
    for c in curves {
        for p in &c.points {
            rows += &format!("run,{},{},env_steps,{},{},,\n", c.arm, c.seed, p.env_steps, p.success);
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::{curve_rows, read_run, FINISHED};

    #[test]
    fn a_committed_record_reads_back_to_the_committed_curve_byte_for_byte() {
        let fig14 = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/fig14");
        let committed = std::fs::read_to_string(fig14.join("fig14.csv")).unwrap();
        for (arm, seed) in [("ppo", 0), ("sac", 2)] {
            let curve = read_run(&fig14.join(FINISHED).join(format!("{arm}-seed{seed}")), arm, seed).unwrap();
            let prefix = format!("run,{arm},{seed},");
            let want: String = committed.lines().filter(|l| l.starts_with(&prefix)).map(|l| format!("{l}\n")).collect();
            assert!(want.lines().count() > 10, "{arm} seed {seed}: the committed CSV holds its curve");
            assert_eq!(curve_rows(&[curve]), want, "{arm} seed {seed}");
        }
    }
}
