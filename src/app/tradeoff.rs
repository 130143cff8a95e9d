//! The physics experiment's trade-off: each setting's training throughput
//! (`bench ppo`, the settings interleaved round by round in one process, so
//! that the machine's drift falls on all of them alike) against what its
//! policies keep of their success under parity physics. Written beside
//! physics.md as tradeoff.json, .md and .png.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::Serialize;

use super::arms::Arm;
use super::bench::{self, PpoBenchOptions};
use super::learning::{spread, ExperimentReport};
use crate::util::{median, write_file, Commit, StagedDir};

/// One setting: its throughput in every round and their median, against
/// its runs' evaluation under parity.
#[derive(Debug, Clone, Serialize)]
pub struct SettingPoint {
    pub setting: String,
    pub env_steps_per_s: Vec<f64>,
    pub median_env_steps_per_s: f64,
    /// The median over parity's (None: no parity arm).
    pub over_parity: Option<f64>,
    /// Each seed's held-out success on the policy's mean, their mean and
    /// 95 % bootstrap interval (empty: no run of the setting finished).
    pub eval_success: Vec<f64>,
    pub eval_mean: f64,
    pub eval_ci: (f64, f64),
}

#[derive(Debug, Clone, Serialize)]
pub struct TradeoffReport {
    pub bench: &'static str,
    pub rounds: usize,
    pub envs: usize,
    pub threads: usize,
    pub updates: u64,
    pub points: Vec<SettingPoint>,
    pub out: PathBuf,
}

/// `bench ppo` of every arm's config, `rounds` times over in turn; the
/// finished runs' evaluations from `report`.
pub fn measure(
    arms: &[Arm],
    report: &ExperimentReport,
    seed: u64,
    rounds: usize,
    opts: &PpoBenchOptions,
) -> anyhow::Result<TradeoffReport> {
    if rounds == 0 {
        anyhow::bail!("the trade-off bench needs at least 1 round");
    }
    let mut speeds = vec![Vec::with_capacity(rounds); arms.len()];
    for _ in 0..rounds {
        for (arm, speed) in arms.iter().zip(&mut speeds) {
            let b = bench::ppo(&arm.config, seed, opts).with_context(|| format!("bench ppo of setting {}", arm.name))?;
            speed.push(b.env_steps_per_s);
        }
    }
    let medians: Vec<f64> = speeds.iter().map(|s| median(&mut s.clone())).collect();
    let parity = arms.iter().position(|a| a.name == "parity").map(|k| medians[k]);
    let points = arms
        .iter()
        .zip(speeds)
        .zip(&medians)
        .map(|((arm, env_steps_per_s), &m)| {
            let evaluated = report.arms.iter().find(|a| a.arm == arm.name);
            SettingPoint {
                setting: arm.name.clone(),
                env_steps_per_s,
                median_env_steps_per_s: m,
                over_parity: parity.map(|p| m / p),
                eval_success: evaluated.map_or(Vec::new(), |a| a.eval_success.clone()),
                eval_mean: evaluated.map_or(f64::NAN, |a| a.eval_mean),
                eval_ci: evaluated.map_or((f64::NAN, f64::NAN), |a| a.eval_ci),
            }
        })
        .collect();
    Ok(TradeoffReport {
        bench: "physics_tradeoff",
        rounds,
        envs: opts.envs,
        threads: opts.threads,
        updates: opts.updates,
        points,
        out: report.out.clone(),
    })
}

pub fn markdown(r: &TradeoffReport) -> String {
    let mut s = format!(
        "# physics: speed against transferred success\n\n`bench ppo` ({} envs, {} threads, {} updates, the first untimed) of each setting, the settings in turn over {} rounds in one process, the median; against each setting's runs evaluated under parity physics (held out, the policy's mean; mean over seeds, 95 % bootstrap interval, each seed).\n\n| setting | env steps/s (median) | x parity | rounds | evaluation under parity (95 % CI: seeds) |\n|---|---|---|---|---|\n",
        r.envs,
        r.threads,
        r.updates,
        r.rounds
    );
    for p in &r.points {
        let rounds: Vec<String> = p.env_steps_per_s.iter().map(|v| format!("{v:.0}")).collect();
        let ratio = p.over_parity.map_or("-".into(), |v| format!("{v:.2}"));
        let eval = spread(&p.eval_success, p.eval_mean, p.eval_ci);
        s += &format!("| {} | {:.0} | {ratio} | {} | {eval} |\n", p.setting, p.median_env_steps_per_s, rounds.join(" / "));
    }
    s
}

/// tradeoff.json, .md and .png into `out` (staged, then merged in).
pub fn write(r: &TradeoffReport, out: &Path) -> anyhow::Result<()> {
    let staged = StagedDir::new(out)?;
    let dir = staged.path();
    write_file(&dir.join("tradeoff.json"), serde_json::to_string_pretty(r)? + "\n")?;
    write_file(&dir.join("tradeoff.md"), markdown(r))?;
    plot(r, &dir.join("tradeoff.png")).map_err(|e| anyhow::anyhow!("tradeoff.png: {e}"))?;
    staged.commit(Commit::Merge)?;
    Ok(())
}

/// Success under parity (mean and interval, each seed a dot) against
/// env steps/s, one labelled point per setting.
fn plot(r: &TradeoffReport, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    crate::util::ensure_font()?;
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let max_x = r.points.iter().map(|p| p.median_env_steps_per_s).fold(1.0, f64::max) * 1.35; // room for the labels
    let mut chart = ChartBuilder::on(&root)
        .caption("physics: training speed against success under parity", ("sans-serif", 20))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..max_x, -0.02..1.05)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_label_formatter(&|v| format!("{v:.0}"))
        .x_desc(format!("bench ppo env steps/s (median of {} rounds, {} envs, {} threads)", r.rounds, r.envs, r.threads))
        .y_desc("held-out success under parity (mean, 95 % CI; dots: seeds)")
        .draw()
        .map_err(|e| e.to_string())?;
    for p in r.points.iter().filter(|p| !p.eval_success.is_empty()) {
        let x = p.median_env_steps_per_s;
        chart.draw_series(p.eval_success.iter().map(|&y| Circle::new((x, y), 4, BLUE.mix(0.6).filled()))).map_err(|e| e.to_string())?;
        let (lo, hi) = p.eval_ci;
        let cap = max_x * 0.006;
        let bar = [vec![(x, lo), (x, hi)], vec![(x - cap, lo), (x + cap, lo)], vec![(x - cap, hi), (x + cap, hi)]];
        chart.draw_series(bar.into_iter().map(|line| PathElement::new(line, BLACK.stroke_width(2)))).map_err(|e| e.to_string())?;
        chart.draw_series(std::iter::once(Circle::new((x, p.eval_mean), 5, RED.filled()))).map_err(|e| e.to_string())?;
        let label = match p.over_parity {
            Some(v) => format!("{} ({v:.2}x)", p.setting),
            None => p.setting.clone(),
        };
        let label = EmptyElement::at((x, p.eval_mean)) + Text::new(label, (8, 4), ("sans-serif", 14).into_font());
        chart.draw_series(std::iter::once(label)).map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}
