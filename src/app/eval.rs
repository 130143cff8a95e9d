//! `eval --checkpoint`: a trained policy's deterministic (or sampled) actions
//! over seeded episodes, with the scripted grasp-lift-place after each success,
//! and the report of what happened: success, reach, pick-and-place,
//! collisions by kind, grasp misses by reason, where and how tilted the zone
//! was entered, and with the camera in the loop what the pipeline saw.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::config::Config;
use crate::env::{EnvSpec, GraspEnv, PerceptionConfig, Step, StepInfo, ACT_DIM};
use crate::localize::Calibration;
use crate::pipeline::PipelineStats;
use crate::rl;
use crate::scene::{ObjectKind, Range, SceneConfig};
use crate::task::MissReason;
use crate::task::Outcome;
use crate::util::Validate;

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
    /// Pass the located points through the track (`Full`).
    pub track: bool,
    /// Frame-to-policy latency of the pipeline (`Full`), s.
    pub latency_s: f64,
    /// A window of each episode (s) in which the camera sees nothing (`Full`).
    pub hidden_s: Option<Range>,
    /// The detector runs on one frame in this many while the track holds (`Full` with `track`).
    pub detect_every: usize,
    /// An actuation delay in place of the checkpoint's config's (s).
    pub actuation_delay_s: Option<f64>,
    pub seed: u64,
    /// A vibration in place of the checkpoint's config's (PAPER.md Table 5).
    pub vibration: Option<crate::scene::Vibration>,
    /// The pipeline's localization without the bias regression (`Full`).
    pub raw_localization: bool,
    /// Index of the first episode (episodes `first_episode..first_episode + episodes`):
    /// `--first-episode K --episodes 1` replays episode K of a longer run.
    pub first_episode: u64,
}

/// An evaluation option only the camera in the loop (`PerceptionMode::Full`)
/// honours: `occlusion`, `track`, `hidden_s`, `raw_localization`, `latency_s`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraOption {
    Occlusion,
    Track,
    HiddenWindow,
    RawLocalization,
    Latency,
}

impl CameraOption {
    /// Why only the camera honours it.
    pub fn why(self) -> &'static str {
        match self {
            CameraOption::Occlusion => "the occluder hides the object from the camera",
            CameraOption::Track => "the track follows the camera's located points",
            CameraOption::HiddenWindow => "it hides the object from the camera",
            CameraOption::RawLocalization => "it removes the pipeline's bias regression",
            CameraOption::Latency => "the noise model's latency is [env.perception] latency_s",
        }
    }
}

/// Evaluation options that do not fit together.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EvalOptionsError {
    #[error("{option:?} needs the camera in the loop, perception full ({why})", option = .0, why = .0.why())]
    NeedsCamera(CameraOption),
    /// `detect_every` other than 1 without `track`.
    #[error("a detector cadence of one frame in several needs the track (the frames the detector skips follow the track's motion)")]
    CadenceNeedsTrack,
    /// `episodes` is 0 (`evaluate`).
    #[error("an evaluation needs at least one episode")]
    NoEpisodes,
}

impl EvalOptions {
    /// Whether the options fit together (the first that does not, if not).
    pub fn check(&self) -> Result<(), EvalOptionsError> {
        let camera = self.perception == PerceptionMode::Full;
        let asked = [
            (self.occlusion != 0.0, CameraOption::Occlusion),
            (self.track, CameraOption::Track),
            (self.hidden_s.is_some(), CameraOption::HiddenWindow),
            (self.raw_localization, CameraOption::RawLocalization),
            (self.latency_s != 0.0, CameraOption::Latency),
        ];
        if let Some((_, option)) = asked.iter().find(|(on, _)| *on && !camera) {
            return Err(EvalOptionsError::NeedsCamera(*option));
        }
        if self.detect_every != 1 && !self.track {
            return Err(EvalOptionsError::CadenceNeedsTrack);
        }
        Ok(())
    }
}

/// Failing episodes a report names, at most.
pub const NAMED_FAILURES: usize = 5;

/// One failed episode, to replay with `eval --first-episode EPISODE --episodes 1`.
#[derive(Debug, Clone, Serialize)]
pub struct Failure {
    pub episode: u64,
    /// What went wrong: `collision:<kind>` before the zone, `grasp:<reason>`
    /// after it, `truncated` (time limit or the object left the belt) or `blowup`.
    pub what: String,
    pub time_s: f64,
    /// The robot link of a collision (`panda_hand`, `panda_leftfinger`, ...).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link: Option<String>,
    /// The gripper's distance to the grasp point at the end (m).
    pub distance_m: f64,
    /// |what the policy was told - the true grasp point| at the end (m), for
    /// a failure before the zone (after it the grasp cycle has moved the object).
    pub perception_error_m: Option<f64>,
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
    pub first_episode: u64,
    /// Failed episodes, and the first `NAMED_FAILURES` of them.
    pub failed: usize,
    pub failures: Vec<Failure>,
    pub wall_s: f64,
}

/// What an evaluation runs: the checkpoint's policy and its config, the
/// Panda, and the env of the evaluated scene with its perception model.
pub struct EvalSetup {
    pub policy: rl::Policy,
    /// The checkpoint folder the path resolved to.
    pub dir: PathBuf,
    pub run_config: Config,
    pub panda: Arc<crate::robot::Panda>,
    pub env: GraspEnv,
    pub layout: crate::env::ObsLayout,
    pub scene: crate::scene::SceneConfig,
}

/// Checks `opts` and builds what `evaluate` (and `record`) run; with
/// `pick_place_in_env` the env runs the scripted grasp after a success itself.
pub fn eval_setup(config: &Config, opts: &EvalOptions, pick_place_in_env: bool) -> anyhow::Result<EvalSetup> {
    opts.check()?;
    let rl::SavedPolicy { policy, state, dir } = rl::Policy::load(&opts.checkpoint)?;
    let run_config =
        Config::parse(&dir.join("state.json"), &state.config_toml).with_context(|| format!("the config saved in {}", dir.display()))?;
    let mut scene = run_config.scene.clone();
    if let Some(speed) = opts.speed_mps {
        scene = scene.at_speed(speed);
    }
    if let Some(o) = opts.object {
        scene.objects = vec![o];
    }
    // A training run's random vibrations are not evaluated: the vibration is `--vibration`'s, or the checkpoint's fixed one.
    scene.vibration_random = None;
    if opts.vibration.is_some() {
        scene.vibration = opts.vibration;
    }
    scene.validate().map_err(|e| anyhow::anyhow!("the evaluated speeds and objects: {e}"))?;
    let mut env_cfg = run_config.env.clone();
    // The policy acts at the control rate it was trained at, whatever time step `config`'s physics takes.
    env_cfg.substeps = crate::env::EnvConfig::substeps_for(run_config.env.control_dt_s(run_config.physics.dt_s), config.physics.dt_s)
        .map_err(|e| {
            anyhow::anyhow!(
                "{}: trained at [physics] dt_s = {} s, evaluated at {} s: {e}",
                dir.display(),
                run_config.physics.dt_s,
                config.physics.dt_s
            )
        })?;
    env_cfg.pick_place_on_success = pick_place_in_env;
    if let Some(d) = opts.actuation_delay_s {
        env_cfg.actuation_delay_s = d;
    }
    env_cfg.validate().map_err(|e| anyhow::anyhow!("the evaluated actuation delay: {e}"))?;
    let panda = Arc::new(super::load_panda(config)?);
    let camera = perception(config, opts, &panda, run_config.pick_place, &mut env_cfg)?;
    let layout = env_cfg.observation;
    if policy.obs_dim() != layout.dim() {
        bail!(
            "{}: the policy takes {} observation floats, its config's [env] observation = {layout:?} gives {}",
            dir.display(),
            policy.obs_dim(),
            layout.dim()
        );
    }
    let spec = EnvSpec { physics: config.physics.clone(), scene: scene.clone(), env: env_cfg, pick: run_config.pick_place };
    let mut env = GraspEnv::new(panda.clone(), &spec)?;
    if let Some(camera) = camera {
        env.set_perception(camera);
    }
    Ok(EvalSetup { policy, dir, run_config, panda, env, layout, scene })
}

/// How the evaluated policy sees the object (`opts.perception`): the
/// oracle or a calibration's noise model set in `env_cfg`, or the camera
/// in the loop, returned to stand in for the env's own perception.
fn perception(
    config: &Config,
    opts: &EvalOptions,
    panda: &Arc<crate::robot::Panda>,
    pick: crate::task::PickPlaceParams,
    env_cfg: &mut crate::env::EnvConfig,
) -> anyhow::Result<Option<Box<dyn crate::env::Perception>>> {
    match opts.perception {
        PerceptionMode::Config => {}
        PerceptionMode::Oracle => env_cfg.perception = PerceptionConfig::default(),
        PerceptionMode::Noise => {
            let cal = Calibration::load(&opts.calibration)?;
            env_cfg.perception = PerceptionConfig::from_error_model(&cal.error_model);
        }
        PerceptionMode::Full => {
            let files = crate::pipeline::CameraFiles {
                calibration: &opts.calibration,
                detector: &opts.detector,
                raw_localization: opts.raw_localization,
            };
            let options = crate::pipeline::PipelineOptions {
                occlusion: opts.occlusion,
                track: opts.track.then(crate::track::TrackParams::default),
                latency_s: opts.latency_s,
                hidden_s: opts.hidden_s.map(|r| (r.min, r.max)),
                detect_every: opts.detect_every,
            };
            return Ok(Some(super::camera::pipeline(config, panda, pick, &files, options)?));
        }
    }
    Ok(None)
}

/// Runs `opts.episodes` seeded episodes of the checkpoint's policy.
/// `config` gives the physics, the assets and the camera; the checkpoint's
/// own config gives the scene, the env, the grasp cycle and the normalization.
pub fn evaluate(config: &Config, opts: &EvalOptions) -> anyhow::Result<EvalReport> {
    evaluate_counting(config, opts, &|| {})
}

/// `evaluate`, calling `episode_done` after each episode (a caller's progress).
pub fn evaluate_counting(config: &Config, opts: &EvalOptions, episode_done: &dyn Fn()) -> anyhow::Result<EvalReport> {
    let seed = opts.seed;
    if opts.episodes == 0 {
        return Err(EvalOptionsError::NoEpisodes.into());
    }
    let EvalSetup { policy, dir, run_config, mut env, layout, scene, panda } = eval_setup(config, opts, true)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xE7A1);
    let wall = Instant::now();
    let actor = Actor::new(&policy, layout, run_config.clip_obs(), opts.stochastic, &dir)?;
    let mut tally = Tally::default();
    for ep in opts.first_episode..opts.first_episode + opts.episodes as u64 {
        let last = run_episode(&mut env, &actor, &mut rng, seed, ep)?;
        tally.count(&last.info, last.truncated);
        if let (Some(what), true) = (failure_of(&last.info), tally.failures.len() < NAMED_FAILURES) {
            tally.failures.push(name_failure(&env, &panda, ep, &last, what)?);
        }
        episode_done();
    }
    let _ = rng.random::<u8>();
    let pipeline = super::camera::stats(env.perception());
    Ok(tally.report(opts, dir, &scene, pipeline, wall.elapsed().as_secs_f64()))
}

/// The policy as the evaluation acts through it: on its mean, or sampled
/// with its exploration noise.
struct Actor<'a> {
    policy: &'a rl::Policy,
    layout: crate::env::ObsLayout,
    clip_obs: f64,
    /// The noise's standard deviation per action component, when sampled.
    noise: Option<Vec<f32>>,
}

impl<'a> Actor<'a> {
    /// Refuses to sample a SAC policy (`stochastic`), whose noise depends on
    /// the state; `dir` names it.
    fn new(policy: &'a rl::Policy, layout: crate::env::ObsLayout, clip_obs: f64, stochastic: bool, dir: &Path) -> anyhow::Result<Self> {
        let noise = match (&policy.std, stochastic) {
            (Some(std), true) => Some(std.clone()),
            (None, true) => {
                bail!(
                    "sampled actions (stochastic): {} is a SAC policy, whose noise depends on the state; evaluate its mean",
                    dir.display()
                )
            }
            (_, false) => None,
        };
        Ok(Actor { policy, layout, clip_obs, noise })
    }

    /// The action on `obs`, its noise drawn from `rng`, clamped to [-1, 1].
    fn act(&self, obs: &crate::env::Observation, rng: &mut ChaCha8Rng) -> [f32; ACT_DIM] {
        let mut act = self.policy.act(&obs.to_vec(self.layout), self.clip_obs);
        if let Some(std) = &self.noise {
            for (v, sd) in act.iter_mut().zip(std) {
                let z: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, rng);
                *v += sd * z as f32;
            }
        }
        act.map(|v| v.clamp(-1.0, 1.0))
    }
}

/// Episode `ep` of the evaluation seeded `seed`, acted to its end; its last step.
fn run_episode(env: &mut GraspEnv, actor: &Actor<'_>, rng: &mut ChaCha8Rng, seed: u64, ep: u64) -> anyhow::Result<Step> {
    let (mut obs, _) = env.reset(crate::env::episode_seed(seed, usize::MAX, ep))?;
    loop {
        let s = env.step(&actor.act(&obs, rng))?;
        if s.terminated || s.truncated {
            return Ok(s);
        }
        obs = s.obs;
    }
}

/// What went wrong in an episode that ended with `info`, as `Failure::what`
/// says it; None for a success. A failure is an episode the success rate
/// does not count: a lifted object whose carry or placing missed is a success.
fn failure_of(info: &StepInfo) -> Option<String> {
    if info.success && info.lifted == Some(true) {
        None
    } else if info.blowup.is_some() {
        Some("blowup".to_string())
    } else if let Some(c) = info.collision {
        Some(format!("collision:{}", word(&c.kind)))
    } else if info.success {
        Some(format!("grasp:{}", info.pick_place_miss.map_or_else(|| "not_lifted".to_string(), miss_reason_name)))
    } else {
        Some("truncated".to_string())
    }
}

/// The failure of episode `ep`, which ended in `last`: where it was, and
/// before the zone how far what the policy was told lay from the truth.
fn name_failure(env: &GraspEnv, panda: &crate::robot::Panda, ep: u64, last: &Step, what: String) -> anyhow::Result<Failure> {
    let info = &last.info;
    let told = nalgebra::Point3::from(last.obs.object_m.map(f64::from));
    let before_zone = !info.success;
    let perception_error_m = env.true_grasp_point()?.filter(|_| before_zone).map(|t| (told - t).norm());
    let link = info.collision.map(|c| panda.link_name(c.link).to_string());
    Ok(Failure { episode: ep, what, time_s: info.time_s, link, distance_m: info.distance_m, perception_error_m })
}

/// The evaluation's counts so far, and the figures behind its means.
#[derive(Default)]
struct Tally {
    reached: usize,
    succeeded: usize,
    placed: usize,
    collided: usize,
    truncated: usize,
    blowups: usize,
    collisions_by_kind: BTreeMap<String, usize>,
    grasp_misses_by_reason: BTreeMap<String, usize>,
    /// Of each episode that reached the zone: when, how far, from where and how tilted.
    reach_times: Vec<f64>,
    errors: Vec<f64>,
    offsets: Vec<[f64; 3]>,
    tilts: Vec<f64>,
    /// The first `NAMED_FAILURES` failed episodes.
    failures: Vec<Failure>,
}

impl Tally {
    /// Counts an episode that ended with `info` (`truncated`: by the time
    /// limit, the object leaving the belt or a blowup).
    fn count(&mut self, info: &StepInfo, truncated: bool) {
        if info.success {
            self.reached += 1;
            self.reach_times.push(info.time_s);
            self.errors.push(info.distance_m);
            self.offsets.push(info.offset_m);
            self.tilts.push(info.tilt_deg);
            if info.lifted == Some(true) {
                self.succeeded += 1;
            }
            if info.pick_place == Some(Outcome::Placed) {
                self.placed += 1;
            }
            if let Some(reason) = info.pick_place_miss {
                *self.grasp_misses_by_reason.entry(miss_reason_name(reason)).or_insert(0) += 1;
            }
        }
        if let Some(c) = info.collision {
            self.collided += 1;
            *self.collisions_by_kind.entry(word(&c.kind)).or_insert(0) += 1;
        }
        self.truncated += truncated as usize;
        self.blowups += info.blowup.is_some() as usize;
    }

    /// The report of the evaluation `opts` asked for, of the checkpoint in
    /// `dir` on `scene`, which took `wall_s`.
    fn report(self, opts: &EvalOptions, dir: PathBuf, scene: &SceneConfig, pipeline: Option<PipelineStats>, wall_s: f64) -> EvalReport {
        let n = opts.episodes as f64;
        let offsets = &self.offsets;
        EvalReport {
            eval: "policy",
            checkpoint: dir,
            episodes: opts.episodes,
            seed: opts.seed,
            deterministic: !opts.stochastic,
            success_rate: self.succeeded as f64 / n,
            reach_rate: self.reached as f64 / n,
            pick_place_rate: self.placed as f64 / n,
            collision_rate: self.collided as f64 / n,
            mean_time_to_reach_s: mean_of(&self.reach_times),
            mean_error_at_success_m: mean_of(&self.errors),
            mean_offset_at_reach_m: (!offsets.is_empty())
                .then(|| [0, 1, 2].map(|k| offsets.iter().map(|o| o[k]).sum::<f64>() / offsets.len() as f64)),
            mean_tilt_at_reach_deg: mean_of(&self.tilts),
            max_tilt_at_reach_deg: self.tilts.iter().copied().reduce(f64::max),
            speed_mps: scene.speed_mps,
            objects: scene.objects.iter().map(|o| o.name().to_string()).collect(),
            collisions_by_kind: self.collisions_by_kind,
            grasp_misses_by_reason: self.grasp_misses_by_reason,
            truncated_rate: self.truncated as f64 / n,
            physics_blowups: self.blowups,
            perception: opts.perception,
            pipeline,
            first_episode: opts.first_episode,
            failed: opts.episodes - self.succeeded,
            failures: self.failures,
            wall_s,
        }
    }
}

/// The mean of `v`; None for no values.
fn mean_of(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// A unit-like enum value as its serialized word ("belt", "not_lifted").
pub fn word(v: &impl Serialize) -> String {
    serde_json::to_value(v).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default()
}

/// A miss reason as one word: the collision's kind (as `collisions_by_kind`), or the reason.
fn miss_reason_name(r: MissReason) -> String {
    match r {
        MissReason::Collision(c) => word(&c.kind),
        other => word(&other),
    }
}
