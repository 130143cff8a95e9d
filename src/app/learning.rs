//! `reproduce fig14|fig15|fig16`: PAPER.md's learning experiments as arms (a
//! learner on a config, optionally started from a checkpoint) trained over
//! several seeds each, every run resumable in its own folder under
//! `--out/runs/` and evaluated at its end over held-out episodes (its curve
//! and evaluations then recorded under `--out/finished/`, which is all a
//! later report needs of it), then one
//! figure of the success rate against env steps and against wall-clock time
//! (each arm's mean over seeds with a 95 % bootstrap confidence interval),
//! the CSV behind it and a table of each arm's final training and evaluation
//! success, wall-clock and env steps per second beside the paper's (Table
//! A1). The aggregation is pure and tested on its own.
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;

use super::arms::{Arm, Experiment, PAPER_STEPS};
use super::bands::{band, bootstrap_ci, interpolate, mean, Band, BandEnd, Spacing};
use crate::config::Config;
use crate::learn;
use crate::rl::{self, Algo};
use crate::util::{write_file, Commit, StagedDir};

/// Seed of the held-out evaluation episodes (no training run uses it: runs
/// take the experiment's seeds, 0 and up by default).
pub const EVAL_SEED: u64 = 1_000_003;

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

/// One run's curve: (env steps, wall-clock s, success rate smoothed over 10 rows).
#[derive(Debug, Clone, Serialize)]
pub struct RunCurve {
    pub arm: String,
    pub seed: u64,
    pub points: Vec<(f64, f64, f64)>,
    /// Its held-out evaluation's success rate, acting on the policy's mean.
    pub eval_success: Option<f64>,
    /// The same episodes with the policy's exploration noise (None for SAC,
    /// whose noise depends on the state, as `eval --stochastic` says).
    pub eval_stochastic: Option<f64>,
    /// The gripper's mean tilt from vertical where the policy's mean reached
    /// the zone (deg; the scripted cycle re-approaches past its limit).
    pub eval_tilt_deg: Option<f64>,
}

/// One arm's results.
#[derive(Debug, Clone, Serialize)]
pub struct ArmReport {
    pub arm: String,
    pub algo: &'static str,
    pub paper: String,
    pub seeds: Vec<u64>,
    pub by_steps: Band,
    pub by_wall_s: Band,
    /// The last point of each seed's smoothed curve, their mean and interval.
    pub final_success: Vec<f64>,
    pub final_mean: f64,
    pub final_ci: (f64, f64),
    /// The highest point of each seed's smoothed curve (PAPER.md's baselines
    /// "peaked below 40 %") and their mean.
    pub peak_success: Vec<f64>,
    pub peak_mean: f64,
    /// Each seed's evaluation success over the held-out episodes (`eval`,
    /// deterministic, seed `EVAL_SEED`), their mean and interval.
    pub eval_success: Vec<f64>,
    pub eval_mean: f64,
    pub eval_ci: (f64, f64),
    /// The same with the exploration noise on (`eval --stochastic`; empty for SAC).
    pub eval_stochastic_success: Vec<f64>,
    pub eval_stochastic_mean: f64,
    pub eval_stochastic_ci: (f64, f64),
    /// Each seed's mean tilt where its policy's mean reached the zone (deg;
    /// None: it never did).
    pub eval_tilt_deg: Vec<Option<f64>>,
    /// Env steps at which each seed's smoothed curve first reached 0.8 (None: never).
    pub steps_to_80: Vec<Option<f64>>,
    /// Mean wall-clock of a run (s) and its env steps per second.
    pub wall_s: f64,
    pub env_steps_per_s: f64,
    /// The paper's Table A1 figure for the learner, and its env steps per second.
    pub paper_wall_s: Option<f64>,
    pub paper_env_steps_per_s: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ExperimentReport {
    pub experiment: Experiment,
    pub steps: u64,
    pub eval_episodes: usize,
    pub arms: Vec<ArmReport>,
    pub out: PathBuf,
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
        .map(|arm| arm_report(arm, &curves, opts))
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
    let runs_dir = opts.out.join(RUNS);
    let name = format!("{}-seed{seed}", arm.name);
    let run = runs_dir.join(&name);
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
        let resume = run.join("checkpoints/latest").exists();
        let train = super::train::TrainOptions {
            name: Some(name.clone()),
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
        super::train::train(&arm.config, &train, &mut |s| on_run(&name, seed, s)).with_context(|| format!("run {name}"))?;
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
    let opts = super::eval::EvalOptions {
        checkpoint: run.to_path_buf(),
        episodes,
        speed_mps: None,
        object: None,
        stochastic,
        perception: super::eval::PerceptionMode::Config,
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
    let report = super::eval::evaluate(config, &opts)?;
    write_file(&file, serde_json::to_string_pretty(&report)? + "\n")?;
    Ok(Some(EvalSummary { success: report.success_rate, tilt_deg: report.mean_tilt_at_reach_deg }))
}

/// A run's smoothed success curve with its wall-clock, from metrics.csv.
fn read_run(run: &Path, arm: &str, seed: u64) -> anyhow::Result<RunCurve> {
    let csv = run.join("metrics.csv");
    let success = learn::read_curve(&csv, "charts/success_rate").with_context(|| format!("reading {}", csv.display()))?;
    let wall = learn::read_curve(&csv, "time/wall_s").with_context(|| format!("reading {}", csv.display()))?;
    let smoothed = super::train::smooth(&success, 10);
    let points = smoothed.iter().map(|&(step, v)| (step, interpolate(&wall, step).unwrap_or(f64::NAN), v)).collect();
    Ok(RunCurve { arm: arm.to_string(), seed, points, eval_success: None, eval_stochastic: None, eval_tilt_deg: None })
}

fn arm_report(arm: &Arm, curves: &[RunCurve], opts: &ExperimentOptions) -> ArmReport {
    let mine: Vec<&RunCurve> = curves.iter().filter(|c| c.arm == arm.name).collect();
    let steps: Vec<Vec<(f64, f64)>> = mine.iter().map(|c| c.points.iter().map(|p| (p.0, p.2)).collect()).collect();
    let walls: Vec<Vec<(f64, f64)>> =
        mine.iter().map(|c| c.points.iter().filter(|p| p.1.is_finite()).map(|p| (p.1, p.2)).collect()).collect();
    let seeds: Vec<u64> = mine.iter().map(|c| c.seed).collect();
    let seed = seeds.iter().fold(0xF16_u64, |a, s| a.wrapping_mul(31).wrapping_add(*s));
    let final_success: Vec<f64> = mine.iter().map(|c| c.points.last().map_or(f64::NAN, |p| p.2)).collect();
    let final_ci = bootstrap_ci(&final_success, 2_000, seed);
    let peak_success: Vec<f64> = mine.iter().map(|c| c.points.iter().map(|p| p.2).fold(f64::NAN, f64::max)).collect();
    let eval_success: Vec<f64> = mine.iter().filter_map(|c| c.eval_success).collect();
    let eval_ci = bootstrap_ci(&eval_success, 2_000, seed ^ 0xE7A1);
    let eval_stochastic_success: Vec<f64> = mine.iter().filter_map(|c| c.eval_stochastic).collect();
    let eval_stochastic_ci = bootstrap_ci(&eval_stochastic_success, 2_000, seed ^ 0x57AC);
    let wall_s = mean(&mine.iter().map(|c| c.points.last().map_or(f64::NAN, |p| p.1)).collect::<Vec<_>>());
    let algo = arm.config.algo;
    let paper_wall_s = arm.paper_wall_s;
    ArmReport {
        arm: arm.name.clone(),
        algo: algo.name(),
        paper: arm.paper.clone(),
        seeds,
        by_steps: band(&steps, opts.grid_points, Spacing::Linear, BandEnd::Shortest, seed),
        by_wall_s: band(&walls, opts.grid_points, Spacing::Log, BandEnd::LongestHeld, seed),
        final_mean: mean(&final_success),
        final_success,
        final_ci,
        peak_mean: mean(&peak_success),
        peak_success,
        eval_mean: mean(&eval_success),
        eval_success,
        eval_ci,
        eval_stochastic_mean: mean(&eval_stochastic_success),
        eval_stochastic_success,
        eval_stochastic_ci,
        eval_tilt_deg: mine.iter().filter(|c| c.eval_success.is_some()).map(|c| c.eval_tilt_deg).collect(),
        steps_to_80: mine.iter().map(|c| c.points.iter().find(|p| p.2 >= 0.8).map(|p| p.0)).collect(),
        wall_s,
        env_steps_per_s: opts.steps as f64 / wall_s,
        paper_wall_s,
        paper_env_steps_per_s: paper_wall_s.map(|w| PAPER_STEPS / w),
    }
}

/// The CSV (every band point and every run's curve), the JSON report, the
/// markdown table and the figure, staged and merged into `out` together.
fn write_outputs(r: &ExperimentReport, curves: &[RunCurve], out: &Path) -> anyhow::Result<()> {
    let staged = StagedDir::new(out)?;
    let dir = staged.path();
    let mut csv = String::from("kind,arm,seed,axis,x,mean,lo,hi\n");
    for a in &r.arms {
        for (axis, b) in [("env_steps", &a.by_steps), ("wall_s", &a.by_wall_s)] {
            for k in 0..b.x.len() {
                csv += &format!("band,{},,{axis},{},{},{},{}\n", a.arm, b.x[k], b.mean[k], b.lo[k], b.hi[k]);
            }
        }
    }
    for c in curves {
        for p in &c.points {
            csv += &format!("run,{},{},env_steps,{},{},,\n", c.arm, c.seed, p.0, p.2);
        }
    }
    write_file(&dir.join(format!("{}.csv", r.experiment)), csv)?;
    write_file(&dir.join(format!("{}.json", r.experiment)), serde_json::to_string_pretty(r)? + "\n")?;
    write_file(&dir.join(format!("{}.md", r.experiment)), markdown(r))?;
    plot(r, &dir.join(format!("{}.png", r.experiment))).map_err(|e| anyhow::anyhow!("{}.png: {e}", r.experiment))?;
    staged.commit(Commit::Merge)?;
    Ok(())
}

/// The results table: each arm's final success with its interval, the steps
/// to 80 %, its wall-clock and throughput beside the paper's Table A1.
pub fn markdown(r: &ExperimentReport) -> String {
    let mut s = format!(
        "# {}: {} env steps per run, {} held-out evaluation episodes per run (seed {EVAL_SEED})\n\nTraining success: the last point of each run's curve (episodes with exploration noise, smoothed over 10 updates); its peak: the highest point of each run's curve. Evaluation: the held-out episodes on the policy's mean, and again with its exploration noise (none for SAC); the mean over seeds, its 95 % bootstrap interval, then each seed's value. Tilt: the gripper's mean angle from vertical where the policy's mean reached the zone; past the scripted cycle's `max_grasp_tilt_deg` it backs out and re-approaches from above.\n\n| arm | learner | seeds | training success at the end (95 % CI) | peak training success (seeds) | evaluation success (95 % CI: seeds) | evaluation with noise (95 % CI: seeds) | tilt entering the zone (deg, seeds) | steps to 80 % | wall-clock per run | env steps/s | paper | paper: wall-clock for ~24M steps | paper env steps/s |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        r.experiment, r.steps, r.eval_episodes
    );
    for a in &r.arms {
        let to80: Vec<String> = a.steps_to_80.iter().map(|s| s.map_or("never".into(), |v| format!("{:.0}k", v / 1e3))).collect();
        let paper = a.paper_wall_s.map_or("-".into(), |w| format!("{:.1} h", w / 3600.0));
        let paper_sps = a.paper_env_steps_per_s.map_or("-".into(), |v| format!("{v:.0}"));
        let eval = spread(&a.eval_success, a.eval_mean, a.eval_ci);
        let noisy = spread(&a.eval_stochastic_success, a.eval_stochastic_mean, a.eval_stochastic_ci);
        let tilts: Vec<String> = a.eval_tilt_deg.iter().map(|t| t.map_or("-".into(), |t| format!("{t:.0}"))).collect();
        let tilts = if tilts.is_empty() { "-".into() } else { tilts.join(", ") };
        let peaks: Vec<String> = a.peak_success.iter().map(|v| format!("{v:.2}")).collect();
        let peak = format!("{:.2} ({})", a.peak_mean, peaks.join(", "));
        s += &format!(
            "| {} | {} | {} | {:.2} ({:.2}-{:.2}) | {peak} | {eval} | {noisy} | {tilts} | {} | {:.0} s | {:.0} | {} | {paper} | {paper_sps} |\n",
            a.arm,
            a.algo,
            a.seeds.len(),
            a.final_mean,
            a.final_ci.0,
            a.final_ci.1,
            to80.join(", "),
            a.wall_s,
            a.env_steps_per_s,
            a.paper
        );
    }
    s
}

/// "mean (lo-hi: v1, v2, ...)", or "-" for no values.
pub(crate) fn spread(values: &[f64], mean: f64, ci: (f64, f64)) -> String {
    if values.is_empty() {
        return "-".into();
    }
    let each: Vec<String> = values.iter().map(|v| format!("{v:.2}")).collect();
    format!("{mean:.2} ({:.2}-{:.2}: {})", ci.0, ci.1, each.join(", "))
}

fn plot(r: &ExperimentReport, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    crate::util::ensure_font()?;
    let root = BitMapBackend::new(path, (1300, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let panels = root.split_evenly((1, 2));
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    // Wall-clock on a log scale (learners differ by 10x and more): x is drawn at log10(s).
    let steps_x = |x: f64| x;
    let wall_x = |x: f64| x.max(1.0).log10();
    let steps_label = |v: &f64| if *v >= 1e6 { format!("{:.1}M", v / 1e6) } else { format!("{:.0}k", v / 1e3) };
    let wall_label = |v: &f64| {
        let s = 10f64.powf(*v);
        let unit = 10f64.powf(s.log10().floor() - 1.0).max(1.0); // two significant digits
        format!("{:.0}", (s / unit).round() * unit)
    };
    // (axis, caption, the x axis's description, x as drawn, its tick labels)
    type Axis<'a> = (&'a str, &'a str, &'a str, &'a dyn Fn(f64) -> f64, &'a dyn Fn(&f64) -> String);
    let axes: [Axis; 2] = [
        ("env_steps", "environment steps", "environment steps", &steps_x, &steps_label),
        (
            "wall_s",
            "wall-clock (s, log scale)",
            "wall-clock (s, log scale; a run that ended sooner holds its last value)",
            &wall_x,
            &wall_label,
        ),
    ];
    for (panel, (axis, label, desc, to_x, x_label)) in panels.iter().zip(axes) {
        let bands: Vec<&Band> = r.arms.iter().map(|a| if axis == "env_steps" { &a.by_steps } else { &a.by_wall_s }).collect();
        let max_x = bands.iter().filter_map(|b| b.x.last().copied()).fold(10.0, f64::max);
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("{}: success rate against {label}", r.experiment), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(to_x(0.0)..to_x(max_x), 0.0..1.0)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(desc)
            .x_label_formatter(x_label)
            .y_desc("success rate (mean, 95 % CI)")
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, (a, b)) in r.arms.iter().zip(&bands).enumerate() {
            let color = colors[k % colors.len()];
            let upper = b.x.iter().zip(&b.hi).map(|(x, y)| (to_x(*x), *y));
            let lower = b.x.iter().zip(&b.lo).rev().map(|(x, y)| (to_x(*x), *y));
            chart
                .draw_series(std::iter::once(Polygon::new(upper.chain(lower).collect::<Vec<_>>(), color.mix(0.15))))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(LineSeries::new(b.x.iter().zip(&b.mean).map(|(x, y)| (to_x(*x), *y)), color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(format!("{} ({} seeds)", a.arm, a.seeds.len()))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}
