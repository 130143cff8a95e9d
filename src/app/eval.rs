//! `eval --checkpoint`: a trained policy's deterministic (or sampled) actions
//! over seeded episodes, with the scripted grasp-lift-place after each success,
//! and the report of what happened: success, reach, pick-and-place,
//! collisions by kind, grasp misses by reason, where and how tilted the zone
//! was entered, and with the camera in the loop what the pipeline saw.
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::config::Config;
use crate::env::{EnvSpec, GraspEnv, PerceptionConfig, ACT_DIM};
use crate::perception::Calibration;
use crate::rl;
use crate::scene::{ObjectKind, Range};
use crate::task::MissReason;
use crate::task::Outcome;
use crate::util::Validate;
use crate::vision::PipelineStats;

/// How the policy sees the object in evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PerceptionMode {
    /// As the checkpoint's config says.
    Config,
    /// The truth.
    Oracle,
    /// The error model a calibration fitted.
    Noise,
    /// The camera -> detector -> localization -> correction pipeline at 20 Hz.
    Full,
}

/// What to evaluate and how.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// A checkpoint folder, a run folder, or its checkpoints/ folder.
    pub checkpoint: PathBuf,
    pub episodes: usize,
    /// Belt speeds and object (default: the checkpoint's config).
    pub speed_mps: Option<Range>,
    pub object: Option<ObjectKind>,
    /// Sample actions instead of taking the mean.
    pub stochastic: bool,
    pub perception: PerceptionMode,
    /// Calibration (for `Noise` and `Full`) and detector (`Full`).
    pub calibration: PathBuf,
    pub detector: PathBuf,
    /// Share of the object hidden by an occluder (`Full`).
    pub occlusion: f64,
    /// Pass the located points through the gated track (`Full`).
    pub track: bool,
    pub seed: u64,
}

/// `beltgrasp eval --checkpoint`: the paper's success rate and the rest.
#[derive(Debug, Serialize)]
pub struct EvalReport {
    pub eval: &'static str,
    pub checkpoint: PathBuf,
    pub episodes: usize,
    pub seed: u64,
    pub deterministic: bool,
    /// Zone reached with no collision and the grasp held the object through the lift.
    pub success_rate: f64,
    /// Zone reached with no collision (the grasp not counted).
    pub reach_rate: f64,
    /// Then placed in the right bin.
    pub pick_place_rate: f64,
    pub collision_rate: f64,
    pub mean_time_to_reach_s: Option<f64>,
    pub mean_error_at_success_m: Option<f64>,
    /// Mean gripper position minus grasp point when the zone was reached,
    /// world frame (m; the belt runs along +y): where the policy comes from.
    pub mean_offset_at_reach_m: Option<[f64; 3]>,
    /// Mean and largest tilt of the gripper from straight down at the reach (deg).
    pub mean_tilt_at_reach_deg: Option<f64>,
    pub max_tilt_at_reach_deg: Option<f64>,
    pub speed_mps: Range,
    pub objects: Vec<String>,
    /// Collisions by kind (belt, table, bin, object, other).
    pub collisions_by_kind: BTreeMap<String, usize>,
    /// Zone reached, then why the scripted grasp-lift-place missed (collision kinds
    /// as in `collisions_by_kind`, `not_lifted`, `object_lost`, `timeout`).
    pub grasp_misses_by_reason: BTreeMap<String, usize>,
    /// Episodes truncated by the time limit or because the object left the belt.
    pub truncated_rate: f64,
    /// Episodes truncated because the physics blew up (`env::Blowup`).
    pub physics_blowups: usize,
    pub perception: PerceptionMode,
    /// The camera pipeline's figures (--perception full).
    pub pipeline: Option<PipelineStats>,
    pub wall_s: f64,
}

/// Runs `opts.episodes` seeded episodes of the checkpoint's policy.
/// `config` gives the physics, the assets and the camera; the checkpoint's
/// own config gives the scene, the env, the grasp cycle and the normalization.
pub fn evaluate(config: &Config, opts: &EvalOptions) -> anyhow::Result<EvalReport> {
    let seed = opts.seed;
    if opts.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if opts.occlusion != 0.0 && opts.perception != PerceptionMode::Full {
        bail!("--occlusion needs --perception full (the occluder hides the object from the camera)");
    }
    if opts.track && opts.perception != PerceptionMode::Full {
        bail!("--track needs --perception full (the track follows the camera's located points)");
    }
    let rl::SavedPolicy { policy, state, dir } = rl::Policy::load(&opts.checkpoint)?;
    let run_config =
        Config::parse(&dir.join("state.json"), &state.config_toml).with_context(|| format!("the config saved in {}", dir.display()))?;
    let mut scene = run_config.scene.clone();
    if let Some(speed) = opts.speed_mps {
        scene.speed_mps = speed;
    }
    if let Some(o) = opts.object {
        scene.objects = vec![o];
    }
    scene.validate().map_err(|e| anyhow::anyhow!("--speed/--object: {e}"))?;
    let mut env_cfg = run_config.env.clone();
    env_cfg.pick_place_on_success = true;
    let panda = Arc::new(super::load_panda(config)?);
    let mut camera: Option<Box<dyn crate::env::Perception>> = None;
    match opts.perception {
        PerceptionMode::Config => {}
        PerceptionMode::Oracle => env_cfg.perception = PerceptionConfig::default(),
        PerceptionMode::Noise => {
            let cal = Calibration::load(&opts.calibration)?;
            env_cfg.perception = PerceptionConfig::from_error_model(&cal.error_model);
        }
        PerceptionMode::Full => camera = Some(camera_pipeline(config, opts, &panda, run_config.pick_place)?),
    }
    let spec = EnvSpec { physics: config.physics.clone(), scene: scene.clone(), env: env_cfg, pick: run_config.pick_place };
    let mut env = GraspEnv::new(panda, &spec)?;
    if let Some(camera) = camera {
        env.set_perception(camera);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xE7A1);
    let wall = Instant::now();
    let (mut reached, mut succeeded, mut placed, mut collided, mut truncated, mut blowups) =
        (0usize, 0usize, 0usize, 0usize, 0usize, 0usize);
    let mut kinds = BTreeMap::new();
    let mut grasp_misses = BTreeMap::new();
    let (mut reach_times, mut errors, mut offsets, mut tilts) = (Vec::new(), Vec::new(), Vec::<[f64; 3]>::new(), Vec::new());
    for ep in 0..opts.episodes {
        let (mut obs, _) = env.reset(crate::env::episode_seed(seed, usize::MAX, ep as u64))?;
        loop {
            let mut act = policy.act(&obs.to_array(), run_config.ppo.clip_obs);
            if opts.stochastic {
                for (k, v) in act.iter_mut().enumerate() {
                    let z: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut rng);
                    *v += policy.std[k] * z as f32;
                }
            }
            let act: [f32; ACT_DIM] = act.map(|v| v.clamp(-1.0, 1.0));
            let s = env.step(&act)?;
            obs = s.obs;
            if s.terminated || s.truncated {
                if s.info.success {
                    reached += 1;
                    reach_times.push(s.info.time_s);
                    errors.push(s.info.distance_m);
                    offsets.push(s.info.offset_m);
                    tilts.push(s.info.tilt_deg);
                    if s.info.lifted == Some(true) {
                        succeeded += 1;
                    }
                    if s.info.pick_place == Some(Outcome::Placed) {
                        placed += 1;
                    }
                    if let Some(reason) = s.info.pick_place_miss {
                        *grasp_misses.entry(miss_reason_name(reason)).or_insert(0) += 1;
                    }
                }
                if let Some(c) = s.info.collision {
                    collided += 1;
                    *kinds.entry(word(&c.kind)).or_insert(0) += 1;
                }
                truncated += s.truncated as usize;
                blowups += s.info.blowup.is_some() as usize;
                break;
            }
        }
    }
    let _ = rng.random::<u8>();
    let n = opts.episodes as f64;
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let report = EvalReport {
        eval: "policy",
        checkpoint: dir,
        episodes: opts.episodes,
        seed,
        deterministic: !opts.stochastic,
        success_rate: succeeded as f64 / n,
        reach_rate: reached as f64 / n,
        pick_place_rate: placed as f64 / n,
        collision_rate: collided as f64 / n,
        mean_time_to_reach_s: mean(&reach_times),
        mean_error_at_success_m: mean(&errors),
        mean_offset_at_reach_m: (!offsets.is_empty())
            .then(|| [0, 1, 2].map(|k| offsets.iter().map(|o| o[k]).sum::<f64>() / offsets.len() as f64)),
        mean_tilt_at_reach_deg: mean(&tilts),
        max_tilt_at_reach_deg: tilts.iter().copied().reduce(f64::max),
        speed_mps: scene.speed_mps,
        objects: scene.objects.iter().map(|o| o.name().to_string()).collect(),
        collisions_by_kind: kinds,
        grasp_misses_by_reason: grasp_misses,
        truncated_rate: truncated as f64 / n,
        physics_blowups: blowups,
        perception: opts.perception,
        pipeline: pipeline_stats(env.perception()),
        wall_s: wall.elapsed().as_secs_f64(),
    };
    Ok(report)
}

/// The camera -> detector -> localization -> correction pipeline of `--perception full`.
#[cfg(feature = "torch")]
fn camera_pipeline(
    config: &Config,
    opts: &EvalOptions,
    panda: &Arc<crate::robot::Panda>,
    pick: crate::task::PickPlaceParams,
) -> anyhow::Result<Box<dyn crate::env::Perception>> {
    let cal = Calibration::load(&opts.calibration)?;
    let det = crate::perception::Detector::load(&opts.detector, &crate::scene::DETECTOR_LABELS)?;
    let track = opts.track.then(crate::perception::TrackParams::default);
    Ok(Box::new(crate::vision::CameraPipeline::new(&config.render, panda, cal, det, pick, opts.occlusion, track)?))
}

#[cfg(not(feature = "torch"))]
fn camera_pipeline(
    _: &Config,
    _: &EvalOptions,
    _: &Arc<crate::robot::Panda>,
    _: crate::task::PickPlaceParams,
) -> anyhow::Result<Box<dyn crate::env::Perception>> {
    bail!("--perception full needs the detector, which this build has not: build with the `torch` feature (the default)")
}

/// The camera pipeline's figures, if the env sees through it.
fn pipeline_stats(perception: &dyn crate::env::Perception) -> Option<PipelineStats> {
    #[cfg(feature = "torch")]
    if let Some(p) = perception.as_any().downcast_ref::<crate::vision::CameraPipeline>() {
        return Some(p.stats.clone());
    }
    let _ = perception;
    None
}

/// A unit-like enum value as its serialized word ("belt", "not_lifted").
fn word(v: &impl Serialize) -> String {
    serde_json::to_value(v).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default()
}

/// A miss reason as one word: the collision's kind (as `collisions_by_kind`), or the reason.
fn miss_reason_name(r: MissReason) -> String {
    match r {
        MissReason::Collision(c) => word(&c.kind),
        other => word(&other),
    }
}
