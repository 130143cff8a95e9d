//! The experiment's results table in markdown.
use super::report::{ExperimentReport, EVAL_SEED};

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
