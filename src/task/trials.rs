//! Seeded trials of the scripted cycle over objects and belt-speed bins
//! (the layout of PAPER.md Table 4), run on worker threads. Each trial gets
//! a fresh cell and a seed derived from (seed, object, bin, trial), so the
//! table does not depend on the number of threads.
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::pick_place::{run_scripted_cycle, CycleReport, Outcome, PickPlaceParams};
use crate::physics::WorldParams;
use crate::robot::Panda;
use crate::scene::{Cell, ObjectKind, Range, SceneConfig, SceneError};

/// PAPER.md Table 4 speed bins (m/s).
pub const PAPER_SPEED_BINS: [(f64, f64); 8] =
    [(0.03, 0.05), (0.05, 0.07), (0.07, 0.09), (0.09, 0.11), (0.11, 0.13), (0.13, 0.15), (0.15, 0.18), (0.18, 0.22)];

/// PAPER.md Table 4 success (%) of the learned policy: (soda can, carton).
pub const PAPER_TABLE4: [(f64, f64); 8] =
    [(80.0, 85.0), (86.0, 81.0), (79.0, 54.0), (80.0, 53.0), (82.0, 50.0), (72.0, 51.0), (50.0, 37.0), (2.0, 0.0)];

/// PAPER.md Table 4's success (%) for `kind` in the speed bin `bin`, if the
/// paper has the cell (can and carton in its eight bins).
pub fn paper_table4_pct(kind: ObjectKind, bin: (f64, f64)) -> Option<f64> {
    let i = PAPER_SPEED_BINS.iter().position(|b| *b == bin)?;
    match kind {
        ObjectKind::Can => Some(PAPER_TABLE4[i].0),
        ObjectKind::Carton => Some(PAPER_TABLE4[i].1),
        _ => None,
    }
}

/// One cell of the table.
#[derive(Debug, Clone, Serialize)]
pub struct TrialCell {
    pub object: ObjectKind,
    pub speed_min_mps: f64,
    pub speed_max_mps: f64,
    pub trials: usize,
    pub placed: usize,
    pub dropped: usize,
    pub missed: usize,
    /// Cycles whose gripper reached the pre-grasp zone.
    pub reached: usize,
    pub success_pct: f64,
    /// The paper's figure for this cell (can and carton only).
    pub paper_pct: Option<f64>,
}

/// What to run.
#[derive(Debug, Clone)]
pub struct TrialPlan {
    pub objects: Vec<ObjectKind>,
    pub speed_bins: Vec<(f64, f64)>,
    pub trials_per_cell: usize,
    pub seed: u64,
    pub threads: usize,
    /// Base scene settings; speed and object are set per cell. The carton's
    /// yaw is limited to `carton_yaw_deg` (PAPER.md: 0-20 deg study).
    pub scene: SceneConfig,
    pub carton_yaw_deg: Range,
    pub params: PickPlaceParams,
    pub physics: WorldParams,
}

/// SplitMix64 finalizer: decorrelates neighbouring seeds (used for every
/// derived seed: trials here, episodes in env::vec_env).
pub fn mix_seed(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Seed of one trial.
pub fn trial_seed(seed: u64, object: usize, bin: usize, trial: usize) -> u64 {
    mix_seed(mix_seed(mix_seed(seed ^ (object as u64) << 40) ^ (bin as u64) << 20) ^ trial as u64)
}

/// Scene config of one table cell.
pub fn cell_config(plan: &TrialPlan, kind: ObjectKind, bin: (f64, f64)) -> SceneConfig {
    let mut cfg = plan.scene.at_speed(Range::new(bin.0, bin.1));
    cfg.objects = vec![kind];
    if kind == ObjectKind::Carton {
        cfg.yaw_deg = plan.carton_yaw_deg;
    }
    cfg
}

/// One seeded trial in a fresh cell.
pub fn run_trial(panda: &Panda, plan: &TrialPlan, kind: ObjectKind, bin: (f64, f64), seed: u64) -> Result<CycleReport, SceneError> {
    let cfg = cell_config(plan, kind, bin);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let episode = cfg.sample(&mut rng);
    let mut cell = Cell::new(panda, &plan.physics)?;
    cell.reset(&episode)?;
    run_scripted_cycle(panda, &mut cell, &plan.params, |_| {})
}

/// Runs the whole plan; `progress` is called after every finished trial.
pub fn run_plan(panda: &Panda, plan: &TrialPlan, progress: &(dyn Fn() + Sync)) -> Result<Vec<TrialCell>, SceneError> {
    let jobs: Vec<(usize, usize, usize)> = (0..plan.objects.len())
        .flat_map(|o| (0..plan.speed_bins.len()).flat_map(move |b| (0..plan.trials_per_cell).map(move |t| (o, b, t))))
        .collect();
    let outcomes = crate::util::try_map(&jobs, plan.threads, |&(o, b, t)| {
        let seed = trial_seed(plan.seed, o, b, t);
        let report = run_trial(panda, plan, plan.objects[o], plan.speed_bins[b], seed)?;
        progress();
        Ok::<_, SceneError>((report.outcome, report.reached_s.is_some()))
    })?;
    let mut table = Vec::new();
    for (o, &kind) in plan.objects.iter().enumerate() {
        for (b, &bin) in plan.speed_bins.iter().enumerate() {
            let cell: Vec<(Outcome, bool)> =
                jobs.iter().zip(&outcomes).filter(|((jo, jb, _), _)| *jo == o && *jb == b).map(|(_, r)| *r).collect();
            let count = |x: Outcome| cell.iter().filter(|(o, _)| *o == x).count();
            let placed = count(Outcome::Placed);
            let paper_pct = paper_table4_pct(kind, bin);
            table.push(TrialCell {
                object: kind,
                speed_min_mps: bin.0,
                speed_max_mps: bin.1,
                trials: cell.len(),
                placed,
                dropped: count(Outcome::Dropped),
                missed: count(Outcome::Missed),
                reached: cell.iter().filter(|(_, r)| *r).count(),
                success_pct: 100.0 * placed as f64 / cell.len().max(1) as f64,
                paper_pct,
            });
        }
    }
    Ok(table)
}
