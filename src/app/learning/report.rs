//! What an experiment reports: each run's curve and evaluations, and each
//! arm's statistics over its seeds (bands, final and peak success,
//! evaluation, steps to 80 %, throughput beside the paper's).
use std::path::PathBuf;

use serde::Serialize;

use crate::app::arms::{Arm, Experiment, PAPER_STEPS};
use crate::app::bands::{band, bootstrap_ci, mean, Band, BandEnd, Spacing};

/// Seed of the held-out evaluation episodes (no training run uses it: runs
/// take the experiment's seeds, 0 and up by default).
pub const EVAL_SEED: u64 = 1_000_003;

/// One point of a run's curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    pub env_steps: f64,
    /// Wall-clock at those env steps (s; NaN where the run's metrics have none).
    pub wall_s: f64,
    /// Success rate smoothed over 10 rows.
    pub success: f64,
}

/// As the triple (env steps, wall-clock s, success) the curve's points
/// have always serialized as.
impl Serialize for CurvePoint {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        (self.env_steps, self.wall_s, self.success).serialize(serializer)
    }
}

/// One run's curve and its held-out evaluations.
#[derive(Debug, Clone, Serialize)]
pub struct RunCurve {
    pub arm: String,
    pub seed: u64,
    pub points: Vec<CurvePoint>,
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

/// `arm`'s report from the runs among `curves` that are its own, its
/// bands on a grid of `grid_points`, each run of `steps` env steps.
pub(super) fn arm_report(arm: &Arm, curves: &[RunCurve], grid_points: usize, steps: u64) -> ArmReport {
    let mine: Vec<&RunCurve> = curves.iter().filter(|c| c.arm == arm.name).collect();
    let by_steps: Vec<Vec<(f64, f64)>> = mine.iter().map(|c| c.points.iter().map(|p| (p.env_steps, p.success)).collect()).collect();
    let walls: Vec<Vec<(f64, f64)>> =
        mine.iter().map(|c| c.points.iter().filter(|p| p.wall_s.is_finite()).map(|p| (p.wall_s, p.success)).collect()).collect();
    let seeds: Vec<u64> = mine.iter().map(|c| c.seed).collect();
    let seed = seeds.iter().fold(0xF16_u64, |a, s| a.wrapping_mul(31).wrapping_add(*s));
    let final_success: Vec<f64> = mine.iter().map(|c| c.points.last().map_or(f64::NAN, |p| p.success)).collect();
    let final_ci = bootstrap_ci(&final_success, 2_000, seed);
    let peak_success: Vec<f64> = mine.iter().map(|c| c.points.iter().map(|p| p.success).fold(f64::NAN, f64::max)).collect();
    let eval_success: Vec<f64> = mine.iter().filter_map(|c| c.eval_success).collect();
    let eval_ci = bootstrap_ci(&eval_success, 2_000, seed ^ 0xE7A1);
    let eval_stochastic_success: Vec<f64> = mine.iter().filter_map(|c| c.eval_stochastic).collect();
    let eval_stochastic_ci = bootstrap_ci(&eval_stochastic_success, 2_000, seed ^ 0x57AC);
    let wall_s = mean(&mine.iter().map(|c| c.points.last().map_or(f64::NAN, |p| p.wall_s)).collect::<Vec<_>>());
    let algo = arm.config.algo;
    let paper_wall_s = arm.paper_wall_s;
    ArmReport {
        arm: arm.name.clone(),
        algo: algo.name(),
        paper: arm.paper.clone(),
        seeds,
        by_steps: band(&by_steps, grid_points, Spacing::Linear, BandEnd::Shortest, seed),
        by_wall_s: band(&walls, grid_points, Spacing::Log, BandEnd::LongestHeld, seed),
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
        steps_to_80: mine.iter().map(|c| c.points.iter().find(|p| p.success >= 0.8).map(|p| p.env_steps)).collect(),
        wall_s,
        env_steps_per_s: steps as f64 / wall_s,
        paper_wall_s,
        paper_env_steps_per_s: paper_wall_s.map(|w| PAPER_STEPS / w),
    }
}

#[cfg(test)]
mod tests {
    use super::CurvePoint;

    #[test]
    fn a_curve_point_serializes_as_the_triple_it_was() {
        let p = CurvePoint { env_steps: 4096.0, wall_s: 12.5, success: 0.25 };
        let triple = (4096.0, 12.5, 0.25);
        assert_eq!(serde_json::to_string(&p).unwrap(), serde_json::to_string(&triple).unwrap());
        assert_eq!(serde_json::to_string(&vec![p]).unwrap(), "[[4096.0,12.5,0.25]]");
    }
}
