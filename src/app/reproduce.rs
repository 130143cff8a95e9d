//! `reproduce table4` and `reproduce table5`: PAPER.md's evaluation tables
//! by one command each. Every row is an evaluation of one policy (`eval`)
//! under the row's conditions, through the camera pipeline by default, with
//! the same policy's oracle-perception figure beside it so that the cost of
//! vision shows per row; rows run on worker threads, each with its own env
//! and pipeline. Outputs: `<out>/<table>.json` (every row's whole report),
//! `<table>.md` (ours beside the paper's) and `<table>.png`, staged and
//! renamed into place.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context as _;
use serde::Serialize;

use super::eval::{evaluate_counting, word, EvalOptions, EvalReport, Failure, PerceptionMode};
use crate::config::Config;
use crate::pipeline::PipelineStats;
use crate::scene::{Axis, ObjectKind, Range, Vibration, VibrationMode};
use crate::task::paper_table4_pct;
use crate::util::{Commit, StagedDir};

/// PAPER.md Table 5 (soda can unless stated, 0.05-0.07 m/s, success %).
pub const PAPER_TABLE5: [(&str, f64); 12] = [
    ("base", 86.0),
    ("vibration z 1 cm", 71.0),
    ("vibration z 2 cm", 26.0),
    ("vibration x 1 cm", 83.0),
    ("vibration x 2 cm", 75.0),
    ("vibration y 1 cm", 53.0),
    ("vibration y 2 cm", 47.0),
    ("occlusion 20 %", 81.0),
    ("occlusion 50 %", 60.0),
    ("compensation removed", 38.0),
    ("triangular prism", 83.0),
    ("apple", 79.0),
];

/// One row of a table: what is evaluated, and the paper's figure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// The row's name ("can 0.03-0.05", "vibration z 1 cm (body)").
    pub name: String,
    pub object: ObjectKind,
    pub speed_mps: Range,
    /// Share of the object hidden by the occluder (the camera pipeline only).
    pub occlusion: f64,
    pub vibration: Option<Vibration>,
    /// The localization without the bias regression (PAPER.md Eq. 3).
    pub raw_localization: bool,
    /// PAPER.md's success for this row (%).
    pub paper_pct: Option<f64>,
}

impl Row {
    fn plain(name: String, object: ObjectKind, speed_mps: Range, paper_pct: Option<f64>) -> Row {
        Row { name, object, speed_mps, occlusion: 0.0, vibration: None, raw_localization: false, paper_pct }
    }
}

/// PAPER.md Table 4's rows for `objects` over `speeds` (the paper's figure where it has one).
pub fn table4_rows(objects: &[ObjectKind], speeds: &[(f64, f64)]) -> Vec<Row> {
    let mut rows = Vec::new();
    for &object in objects {
        for &(lo, hi) in speeds {
            let paper = paper_table4_pct(object, (lo, hi));
            rows.push(Row::plain(format!("{} {lo:.2}-{hi:.2}", object.name()), object, Range::new(lo, hi), paper));
        }
    }
    rows
}

/// How the vibration rows of Table 5 shake: what the camera sees (PAPER.md:
/// "sinusoidal position error"), the belt itself, or both sets of rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum VibrationReading {
    Observation,
    Body,
    Both,
}

/// PAPER.md Table 5's rows: the soda can at 0.05-0.07 m/s unless the row says otherwise.
pub fn table5_rows(reading: VibrationReading) -> Vec<Row> {
    let speed = Range::new(0.05, 0.07);
    let paper = |name: &str| PAPER_TABLE5.iter().find(|(n, _)| *n == name).map(|(_, p)| *p);
    let mut rows = vec![Row::plain("base".into(), ObjectKind::Can, speed, paper("base"))];
    let modes: &[VibrationMode] = match reading {
        VibrationReading::Observation => &[VibrationMode::Observation],
        VibrationReading::Body => &[VibrationMode::Body],
        VibrationReading::Both => &[VibrationMode::Observation, VibrationMode::Body],
    };
    for &mode in modes {
        for axis in [Axis::Z, Axis::X, Axis::Y] {
            for cm in [1u32, 2] {
                let key = format!("vibration {} {cm} cm", word(&axis));
                let mode_name = match mode {
                    VibrationMode::Observation => "seen",
                    VibrationMode::Body => "belt",
                };
                let vibration = Vibration { axis, amplitude_m: f64::from(cm) / 100.0, frequency_hz: 2.0, mode };
                rows.push(Row {
                    vibration: Some(vibration),
                    ..Row::plain(format!("{key} ({mode_name})"), ObjectKind::Can, speed, paper(&key))
                });
            }
        }
    }
    for pct in [20u32, 50] {
        let name = format!("occlusion {pct} %");
        rows.push(Row { occlusion: f64::from(pct) / 100.0, ..Row::plain(name.clone(), ObjectKind::Can, speed, paper(&name)) });
    }
    rows.push(Row {
        raw_localization: true,
        ..Row::plain("compensation removed".into(), ObjectKind::Can, speed, paper("compensation removed"))
    });
    rows.push(Row::plain("triangular prism".into(), ObjectKind::Prism, speed, paper("triangular prism")));
    rows.push(Row::plain("apple".into(), ObjectKind::Apple, speed, paper("apple")));
    rows
}

/// What every row shares.
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    pub checkpoint: PathBuf,
    /// Policies of their own for some objects: their rows run these in place of `checkpoint`.
    pub checkpoint_for: Vec<(ObjectKind, PathBuf)>,
    pub perception: PerceptionMode,
    pub episodes: usize,
    pub seed: u64,
    pub threads: usize,
    pub calibration: PathBuf,
    pub detector: PathBuf,
    pub track: bool,
    pub latency_s: f64,
    /// The detector runs on one frame in this many while the track holds.
    pub detect_every: usize,
    /// An actuation delay in place of the checkpoint's config's (s), for every row.
    pub actuation_delay_s: Option<f64>,
    /// Also evaluate each row with oracle perception (when `perception` is not the oracle).
    pub oracle_beside: bool,
    pub out: PathBuf,
    /// How a failed episode's evaluation is written for a user to replay it
    /// (the CLI's command line, which only the CLI knows how to spell).
    pub replay_line: fn(&EvalOptions) -> String,
}

impl ReproduceOptions {
    /// The policy that runs the rows of `object`.
    pub fn checkpoint_of(&self, object: ObjectKind) -> &Path {
        self.checkpoint_for.iter().rfind(|(k, _)| *k == object).map_or(&self.checkpoint, |(_, c)| c)
    }
}

/// One row's results.
#[derive(Debug, Serialize)]
pub struct RowReport {
    #[serde(flatten)]
    pub row: Row,
    /// The policy this row ran.
    pub checkpoint: PathBuf,
    pub success_pct: f64,
    pub reach_pct: f64,
    pub pick_place_pct: f64,
    pub collision_pct: f64,
    /// The same policy and episodes with oracle perception.
    pub oracle_success_pct: Option<f64>,
    pub collisions_by_kind: std::collections::BTreeMap<String, usize>,
    pub grasp_misses_by_reason: std::collections::BTreeMap<String, usize>,
    pub physics_blowups: usize,
    pub failed: usize,
    /// A few failed episodes with the command that replays each.
    pub failures: Vec<NamedFailure>,
    pub pipeline: Option<PipelineStats>,
    pub wall_s: f64,
}

#[derive(Debug, Serialize)]
pub struct NamedFailure {
    #[serde(flatten)]
    pub failure: Failure,
    pub replay: String,
}

#[derive(Debug, Serialize)]
pub struct TableReport {
    pub table: &'static str,
    pub checkpoint: PathBuf,
    /// The objects whose rows ran a policy of their own (by name), and it.
    pub checkpoint_for: std::collections::BTreeMap<&'static str, PathBuf>,
    pub perception: PerceptionMode,
    pub track: bool,
    pub latency_ms: f64,
    pub detect_every: usize,
    /// The actuation delay given in place of the checkpoint's (ms), if one was.
    pub actuation_delay_ms: Option<f64>,
    pub episodes: usize,
    pub seed: u64,
    pub threads: usize,
    pub rows: Vec<RowReport>,
    pub out: PathBuf,
    pub wall_s: f64,
}

/// The eval of `row` under `mode`.
fn eval_options(opts: &ReproduceOptions, row: &Row, mode: PerceptionMode) -> EvalOptions {
    let full = mode == PerceptionMode::Full;
    EvalOptions {
        checkpoint: opts.checkpoint_of(row.object).to_path_buf(),
        episodes: opts.episodes,
        speed_mps: Some(row.speed_mps),
        object: Some(row.object),
        stochastic: false,
        perception: mode,
        calibration: opts.calibration.clone(),
        detector: opts.detector.clone(),
        occlusion: if full { row.occlusion } else { 0.0 },
        track: full && opts.track,
        latency_s: if full { opts.latency_s } else { 0.0 },
        hidden_s: None,
        detect_every: if full && opts.track { opts.detect_every } else { 1 },
        actuation_delay_s: opts.actuation_delay_s,
        seed: opts.seed,
        first_episode: 0,
        vibration: row.vibration,
        raw_localization: full && row.raw_localization,
    }
}

/// Runs every row (and its oracle twin) on `opts.threads` workers; `progress`
/// is called with (episodes done, episodes of every evaluation): once before
/// the first episode, then after each, from the worker that ran it.
pub fn run_rows(
    config: &Config,
    table: &'static str,
    rows: Vec<Row>,
    opts: &ReproduceOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> anyhow::Result<TableReport> {
    if rows.is_empty() {
        anyhow::bail!("no rows to evaluate");
    }
    // What every row loads, checked once before any work starts.
    crate::rl::Policy::load(&opts.checkpoint)?;
    for (object, c) in &opts.checkpoint_for {
        crate::rl::Policy::load(c).with_context(|| format!("the {} policy", object.name()))?;
    }
    if !matches!(opts.perception, PerceptionMode::Oracle | PerceptionMode::Config) {
        crate::localize::Calibration::load(&opts.calibration)?;
    }
    if opts.perception == PerceptionMode::Full && !opts.detector.is_file() {
        anyhow::bail!("the detector {} is not there (train-detector makes one; models/detector/ is committed)", opts.detector.display());
    }
    if opts.perception == PerceptionMode::Full && opts.threads > 1 {
        // One torch thread per worker: the workers share the cores.
        super::camera::set_torch_threads(1);
    }
    let wall = Instant::now();
    let mut units: Vec<(usize, PerceptionMode)> = (0..rows.len()).map(|i| (i, opts.perception)).collect();
    let oracle = opts.oracle_beside && opts.perception != PerceptionMode::Oracle;
    if oracle {
        units.extend((0..rows.len()).map(|i| (i, PerceptionMode::Oracle)));
    }
    let (done, total) = (AtomicUsize::new(0), units.len() * opts.episodes);
    progress(0, total);
    let episode_done = || progress(done.fetch_add(1, Ordering::SeqCst) + 1, total);
    let mut reports: Vec<Option<EvalReport>> = crate::util::try_map(&units, opts.threads, |&(row, mode)| {
        evaluate_counting(config, &eval_options(opts, &rows[row], mode), &episode_done)
            .with_context(|| format!("{table} row \"{}\" ({})", rows[row].name, word(&mode)))
            .map(Some)
    })?;
    let pct = |v: f64| 100.0 * v;
    let n = rows.len();
    let mut out = Vec::new();
    for (i, row) in rows.into_iter().enumerate() {
        let r = reports[i].take().context("a row was not evaluated")?;
        // The oracle twins follow the main evaluations.
        let oracle_success_pct = oracle.then(|| reports[n + i].as_ref().map(|o| pct(o.success_rate))).flatten();
        let failures = r
            .failures
            .iter()
            .map(|f| {
                let one = EvalOptions { first_episode: f.episode, episodes: 1, ..eval_options(opts, &row, opts.perception) };
                NamedFailure { failure: f.clone(), replay: (opts.replay_line)(&one) }
            })
            .collect();
        out.push(RowReport {
            checkpoint: opts.checkpoint_of(row.object).to_path_buf(),
            success_pct: pct(r.success_rate),
            reach_pct: pct(r.reach_rate),
            pick_place_pct: pct(r.pick_place_rate),
            collision_pct: pct(r.collision_rate),
            oracle_success_pct,
            collisions_by_kind: r.collisions_by_kind,
            grasp_misses_by_reason: r.grasp_misses_by_reason,
            physics_blowups: r.physics_blowups,
            failed: r.failed,
            failures,
            pipeline: r.pipeline,
            wall_s: r.wall_s,
            row,
        });
    }
    let report = TableReport {
        table,
        checkpoint: opts.checkpoint.clone(),
        checkpoint_for: opts.checkpoint_for.iter().map(|(k, c)| (k.name(), c.clone())).collect(),
        perception: opts.perception,
        track: opts.track,
        latency_ms: opts.latency_s * 1e3,
        detect_every: opts.detect_every,
        actuation_delay_ms: opts.actuation_delay_s.map(|s| s * 1e3),
        episodes: opts.episodes,
        seed: opts.seed,
        threads: opts.threads,
        rows: out,
        out: opts.out.clone(),
        wall_s: wall.elapsed().as_secs_f64(),
    };
    write_outputs(&report)?;
    Ok(report)
}

/// The table as markdown: ours beside the paper's, the oracle beside ours.
pub fn markdown(r: &TableReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# {} through `{}` perception{}{}\n\n{} episodes per row, seed {}, checkpoint `{}`{}.\n",
        r.table,
        word(&r.perception),
        // The camera's settings where the camera is in the loop, and no other perception's.
        match (r.perception == PerceptionMode::Full, r.track, r.detect_every) {
            (false, _, _) | (true, false, _) => String::new(),
            (true, true, 1) => ", track".into(),
            (true, true, n) => format!(", track, detector on one frame in {n}"),
        },
        if r.perception == PerceptionMode::Full && r.latency_ms > 0.0 {
            format!(", {:.0} ms latency", r.latency_ms)
        } else {
            String::new()
        } + &r.actuation_delay_ms.map(|d| format!(", {d:.0} ms actuation delay")).unwrap_or_default(),
        r.episodes,
        r.seed,
        r.checkpoint.display(),
        r.checkpoint_for.iter().map(|(k, c)| format!(" ({k} rows: `{}`)", c.display())).collect::<String>()
    );
    let _ =
        writeln!(s, "| row | success % | paper % | oracle % | reach % | placed % | collisions | grasp misses | mean / max error (mm) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.0}"));
    let map = |m: &std::collections::BTreeMap<String, usize>| {
        if m.is_empty() {
            "-".to_string()
        } else {
            m.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
        }
    };
    for row in &r.rows {
        let err = row.pipeline.as_ref().map_or("-".to_string(), |p| format!("{:.1} / {:.1}", p.mean_error_m * 1e3, p.max_error_m * 1e3));
        let _ = writeln!(
            s,
            "| {} | {:.0} | {} | {} | {:.0} | {:.0} | {} | {} | {err} |",
            row.row.name,
            row.success_pct,
            opt(row.row.paper_pct),
            opt(row.oracle_success_pct),
            row.reach_pct,
            row.pick_place_pct,
            map(&row.collisions_by_kind),
            map(&row.grasp_misses_by_reason)
        );
    }
    let _ = writeln!(s, "\nWall time {:.0} s on {} threads.", r.wall_s, r.threads);
    s
}

/// `<out>/<table>.{json,md,png}`, staged and renamed into place.
fn write_outputs(r: &TableReport) -> anyhow::Result<()> {
    let staged = StagedDir::new(&r.out)?;
    let dir = staged.path();
    std::fs::write(dir.join(format!("{}.json", r.table)), serde_json::to_string_pretty(r)?)?;
    std::fs::write(dir.join(format!("{}.md", r.table)), markdown(r))?;
    plot(r, &dir.join(format!("{}.png", r.table))).map_err(|e| anyhow::anyhow!("{}.png: {e}", r.table))?;
    staged.commit(Commit::Merge)?;
    Ok(())
}

/// Success per row, ours beside the paper's: against the belt speed with
/// one line per object for Table 4, as bars per row otherwise.
fn plot(r: &TableReport, path: &Path) -> Result<(), String> {
    crate::util::ensure_font()?;
    if r.table == "table4" {
        plot_speeds(r, path)
    } else {
        plot_rows(r, path)
    }
}

fn plot_speeds(r: &TableReport, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let caption = format!("{}: ours through {} perception (solid), the paper (dashed)", r.table, word(&r.perception));
    let top = r.rows.iter().map(|x| x.row.speed_mps.max).fold(0.0, f64::max) + 0.02;
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0f64..top, 0.0f64..105.0)
        .map_err(|e| e.to_string())?;
    chart.configure_mesh().x_desc("belt speed (m/s, bin centre)").y_desc("success %").draw().map_err(|e| e.to_string())?;
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN];
    let mut objects: Vec<ObjectKind> = r.rows.iter().map(|x| x.row.object).collect();
    objects.dedup();
    for (k, object) in objects.iter().enumerate() {
        let color = colors[k % colors.len()];
        let rows = r.rows.iter().filter(|x| x.row.object == *object);
        let ours: Vec<(f64, f64)> = rows.clone().map(|x| (x.row.speed_mps.mid(), x.success_pct)).collect();
        let paper: Vec<(f64, f64)> = rows.filter_map(|x| x.row.paper_pct.map(|p| (x.row.speed_mps.mid(), p))).collect();
        chart
            .draw_series(LineSeries::new(ours.iter().copied(), color.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(format!("{} (ours)", object.name()))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        chart.draw_series(ours.iter().map(|p| Circle::new(*p, 3, color.filled()))).map_err(|e| e.to_string())?;
        chart
            .draw_series(DashedLineSeries::new(paper.iter().copied(), 6, 4, color.stroke_width(1)))
            .map_err(|e| e.to_string())?
            .label(format!("{} (paper)", object.name()))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

fn plot_rows(r: &TableReport, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let n = r.rows.len();
    let root = BitMapBackend::new(path, (900, 120 + 28 * n as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let caption = format!("{}: ours through {} perception (blue), the paper (grey)", r.table, word(&r.perception));
    let names: Vec<String> = r.rows.iter().map(|x| x.row.name.clone()).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(230)
        .build_cartesian_2d(0.0f64..105.0, -0.5f64..(n as f64 - 0.5))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("success %")
        .y_labels(n)
        .y_label_formatter(&|y| {
            let i = y.round();
            if (y - i).abs() > 1e-6 || i < 0.0 {
                return String::new();
            }
            names.get(n.saturating_sub(1 + i as usize)).cloned().unwrap_or_default()
        })
        .draw()
        .map_err(|e| e.to_string())?;
    // The first row on top.
    let y = |i: usize| (n - 1 - i) as f64;
    chart
        .draw_series(
            r.rows.iter().enumerate().map(|(i, x)| Rectangle::new([(0.0, y(i) + 0.02), (x.success_pct, y(i) + 0.38)], BLUE.filled())),
        )
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(r.rows.iter().enumerate().filter_map(|(i, x)| {
            x.row.paper_pct.map(|p| Rectangle::new([(0.0, y(i) - 0.38), (p, y(i) - 0.02)], RGBColor(150, 150, 150).filled()))
        }))
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-row table of two episodes per row through the noise model, each
    /// row with its oracle twin: tiny.
    fn tiny(out: PathBuf) -> (Vec<Row>, ReproduceOptions) {
        let rows = table4_rows(&[ObjectKind::Can], &[(0.05, 0.07), (0.18, 0.22)]);
        let opts = ReproduceOptions {
            checkpoint: PathBuf::from("models/stage2-camera-ends"),
            checkpoint_for: Vec::new(),
            perception: PerceptionMode::Noise,
            episodes: 2,
            seed: 3,
            threads: 2,
            calibration: PathBuf::from("models/calibration-d435i"),
            detector: PathBuf::from("models/detector/detector.torchscript"),
            track: false,
            latency_s: 0.0,
            detect_every: 1,
            actuation_delay_s: None,
            oracle_beside: true,
            out,
            replay_line: |_| String::new(),
        };
        (rows, opts)
    }

    /// Issue 39: the total (every row's episodes) is known from the first call, before any
    /// episode ends, and the episodes done count up to it.
    #[test]
    fn progress_counts_every_rows_episodes_from_the_first_call() {
        let out = std::env::temp_dir().join(format!("beltgrasp-reproduce-progress-{}", std::process::id()));
        let (rows, opts) = tiny(out.clone());
        let calls = std::sync::Mutex::new(Vec::new());
        let report = run_rows(&Config::embedded(), "table4", rows, &opts, &|done, total| calls.lock().unwrap().push((done, total)))
            .expect("the table runs");
        let _ = std::fs::remove_dir_all(&out);
        let calls = calls.into_inner().unwrap();
        let total = 2 * report.rows.len() * opts.episodes; // the twins' episodes too
        assert_eq!(calls.first(), Some(&(0, total)), "{calls:?}");
        assert!(calls.iter().all(|&(_, t)| t == total), "{calls:?}");
        let mut done: Vec<usize> = calls.iter().map(|&(d, _)| d).collect();
        done.sort_unstable();
        assert_eq!(done, (0..=total).collect::<Vec<_>>(), "{calls:?}");
    }

    /// The header names the camera's settings only where the camera is in the loop.
    #[test]
    fn the_header_names_only_the_settings_the_perception_uses() {
        let mut r = TableReport {
            table: "table4",
            checkpoint: PathBuf::from("models/stage2-camera-ends"),
            checkpoint_for: Default::default(),
            perception: PerceptionMode::Full,
            track: true,
            latency_ms: 67.0,
            detect_every: 4,
            actuation_delay_ms: None,
            episodes: 2,
            seed: 0,
            threads: 1,
            rows: Vec::new(),
            out: PathBuf::from("runs/table4"),
            wall_s: 0.0,
        };
        let head = |r: &TableReport| markdown(r).lines().next().unwrap_or_default().to_string();
        assert_eq!(head(&r), "# table4 through `full` perception, track, detector on one frame in 4, 67 ms latency");
        r.perception = PerceptionMode::Oracle;
        assert_eq!(head(&r), "# table4 through `oracle` perception");
        (r.perception, r.actuation_delay_ms) = (PerceptionMode::Noise, Some(30.0));
        assert_eq!(head(&r), "# table4 through `noise` perception, 30 ms actuation delay");
    }
}
