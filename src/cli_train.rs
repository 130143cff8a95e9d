//! The learning commands of the CLI: `train`, `eval --checkpoint`,
//! `bench env`, `bench ppo`. Flags are validated here, then the env and rl
//! layers do the work.
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::cli::{load_panda, parse_object, print_json, EnvBenchArgs, EvalArgs, PpoBenchArgs, TrainArgs};
use crate::config::Config;
use crate::env::{GraspEnv, VecEnv, ACT_DIM};
use crate::rl::{self, TrainSetup, UpdateStats};
use crate::scene::Range;
use crate::task::pick_place::MissReason;
use crate::task::Outcome;

/// The config as saved with checkpoints: `ppo.total_steps` does not take part
/// (a run may be extended on resume).
fn identity_toml(config: &Config) -> String {
    let mut c = config.clone();
    c.ppo.total_steps = 0;
    c.to_toml()
}

/// The training setup of a config: everything but where it runs and how it starts.
fn train_setup<'a>(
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
        physics: config.physics.clone(),
        scene: config.scene.clone(),
        env: config.env.clone(),
        pick: config.pick_place,
        ppo: config.ppo.clone(),
        seed,
        run_dir,
        config_toml: identity_toml(config),
        resume,
        init,
        on_update,
    }
}

fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming into {}", path.display()))?;
    Ok(())
}

pub fn train(config: &Config, config_path: Option<&Path>, seed: u64, a: &TrainArgs) -> anyhow::Result<()> {
    let mut config = config.clone();
    if let Some(t) = a.total_steps {
        if t == 0 {
            bail!("--total-steps must be at least 1");
        }
        config.ppo.total_steps = t;
    }
    if let Some(cal) = &a.noise_model {
        // Training sees the errors the real pipeline makes (`calibrate`'s fit).
        if !(0.0..0.05).contains(&a.noise_floor_m) {
            bail!("--noise-floor-m must be in [0, 0.05) m, got {}", a.noise_floor_m);
        }
        let cal = crate::perception::Calibration::load(cal)?;
        let mut p = crate::env::PerceptionConfig::from_error_model(&cal.error_model);
        p.noise_std_m = p.noise_std_m.map(|s| s.max(a.noise_floor_m));
        config.env.perception = p;
    }
    let name = a
        .name
        .clone()
        .or_else(|| config_path.and_then(|p| p.file_stem()).map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "default".into());
    if name.is_empty() || name.contains('/') || name.starts_with('.') {
        bail!("--name {name:?}: a run name is one plain folder name");
    }
    // Without --name (and without --resume) a new run never collides with an
    // old one: default, default-2, default-3, ...
    let name = if a.name.is_none() && !a.resume {
        let mut candidate = name.clone();
        let mut k = 2;
        while a.runs_dir.join(&candidate).join("checkpoints").join("latest").exists() {
            candidate = format!("{name}-{k}");
            k += 1;
        }
        candidate
    } else {
        name
    };
    let run_dir = a.runs_dir.join(&name);
    let has_checkpoint = run_dir.join("checkpoints").join("latest").exists();
    if a.resume && !has_checkpoint {
        bail!("--resume: {} has no checkpoint to resume from", run_dir.display());
    }
    if !a.resume && run_dir.exists() && has_checkpoint {
        bail!("{} already holds a run: pass --resume to continue it or --name for a new one", run_dir.display());
    }
    if a.resume && a.init.is_some() {
        bail!("--resume and --init exclude each other");
    }
    std::fs::create_dir_all(&run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
    if !a.resume {
        write_atomic(&run_dir.join("config.toml"), &config.to_toml())?;
        write_atomic(&run_dir.join("command.txt"), &format!("{}\nseed {seed}\n", std::env::args().collect::<Vec<_>>().join(" ")))?;
    }
    let panda = Arc::new(load_panda(&config)?);
    let total = config.ppo.total_steps;
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:32} {pos:>9}/{len} steps  {msg}  {elapsed} (eta {eta})").expect("template"),
    );
    let started = Instant::now();
    let mut smoothed: Option<f64> = None;
    let mut on_update = |s: &UpdateStats| {
        bar.set_position(s.global_step.min(total));
        if s.success_rate.is_finite() {
            smoothed = Some(smoothed.map_or(s.success_rate, |m| 0.8 * m + 0.2 * s.success_rate));
        }
        bar.set_message(format!("{:>6.0} steps/s  success {:>5.1}%", s.sps, 100.0 * smoothed.unwrap_or(0.0)));
    };
    let summary = rl::train(train_setup(&config, panda, seed, run_dir.clone(), a.resume, a.init.clone(), &mut on_update))?;
    bar.finish_and_clear();
    let curve = rl::logger::read_curve(&run_dir.join("metrics.csv"), "charts/success_rate").context("reading metrics.csv")?;
    let smoothed_curve = smooth(&curve, 10);
    let png = run_dir.join("learning_curve.png");
    rl::logger::plot_curve(&smoothed_curve, &format!("{name}: success rate (10-update mean)"), &png)
        .map_err(|e| anyhow::anyhow!("plotting {}: {e}", png.display()))?;
    #[derive(Serialize)]
    struct Done<'a> {
        run: &'a Path,
        updates: u64,
        global_step: u64,
        wall_s: f64,
        this_session_s: f64,
        last_checkpoint: &'a Path,
        final_success_rate: Option<f64>,
    }
    print_json(
        &Done {
            run: &run_dir,
            updates: summary.updates,
            global_step: summary.global_step,
            wall_s: summary.wall_s,
            this_session_s: started.elapsed().as_secs_f64(),
            last_checkpoint: &summary.last_checkpoint,
            final_success_rate: smoothed_curve.last().map(|p| p.1),
        },
        true,
    )
}

fn smooth(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    (0..points.len())
        .map(|i| {
            let lo = i.saturating_sub(window - 1);
            let s = &points[lo..=i];
            (points[i].0, s.iter().map(|p| p.1).sum::<f64>() / s.len() as f64)
        })
        .collect()
}

fn parse_speed(s: &str) -> anyhow::Result<Range> {
    let parts: Vec<&str> = s.split('-').collect();
    let nums = parts.iter().map(|p| p.trim().parse::<f64>()).collect::<Result<Vec<_>, _>>();
    match (parts.len(), nums) {
        (1, Ok(v)) => Ok(Range::fixed(v[0])),
        (2, Ok(v)) => Ok(Range::new(v[0], v[1])),
        _ => bail!("--speed {s:?}: expected a speed like 0.05 or a range like 0.03-0.05 (m/s)"),
    }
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
    pub collisions_by_kind: std::collections::BTreeMap<String, usize>,
    /// Zone reached, then why the scripted grasp-lift-place missed (collision kinds
    /// as in `collisions_by_kind`, `not_lifted`, `object_lost`, `timeout`).
    pub grasp_misses_by_reason: std::collections::BTreeMap<String, usize>,
    /// Episodes truncated by the time limit or because the object left the belt.
    pub truncated_rate: f64,
    pub perception: crate::cli::PerceptionMode,
    /// The camera pipeline's figures (--perception full).
    pub pipeline: Option<crate::env::camera_pipeline::PipelineStats>,
    pub wall_s: f64,
}

pub fn eval_policy(config: &Config, seed: u64, a: &EvalArgs) -> anyhow::Result<()> {
    let Some(ckpt) = &a.checkpoint else {
        bail!("eval needs --checkpoint FILE (or `eval scripted` for the scripted baseline)");
    };
    if a.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let (agent, rms, state, dir) = rl::load_policy(ckpt)?;
    let run_config =
        Config::parse(&dir.join("state.json"), &state.config_toml).with_context(|| format!("the config saved in {}", dir.display()))?;
    let mut scene = run_config.scene.clone();
    if let Some(s) = &a.speed {
        scene.speed_mps = parse_speed(s)?;
    }
    if let Some(o) = &a.object {
        scene.objects = vec![parse_object(o)?];
    }
    scene.validate().map_err(|e| anyhow::anyhow!("--speed/--object: {e}"))?;
    let mut env_cfg = run_config.env.clone();
    env_cfg.pick_place_on_success = true;
    let panda = Arc::new(load_panda(config)?);
    use crate::cli::PerceptionMode;
    if a.occlusion != 0.0 && a.perception != PerceptionMode::Full {
        bail!("--occlusion needs --perception full (the occluder hides the object from the camera)");
    }
    if a.track && a.perception != PerceptionMode::Full {
        bail!("--track needs --perception full (the track follows the camera's located points)");
    }
    let mut pipeline = None;
    match a.perception {
        PerceptionMode::Config => {}
        PerceptionMode::Oracle => env_cfg.perception = crate::env::PerceptionConfig::default(),
        PerceptionMode::Noise => {
            let cal = crate::perception::Calibration::load(&a.calibration)?;
            env_cfg.perception = crate::env::PerceptionConfig::from_error_model(&cal.error_model);
        }
        PerceptionMode::Full => {
            let cal = crate::perception::Calibration::load(&a.calibration)?;
            let det = crate::perception::Detector::load(&a.detector, &crate::scene::objects::DETECTOR_LABELS)?;
            env_cfg.perception = crate::env::PerceptionConfig::default();
            pipeline = Some(crate::env::camera_pipeline::CameraPipeline::new(
                config,
                &panda,
                cal,
                det,
                run_config.pick_place,
                a.occlusion,
                a.track.then(crate::perception::track::TrackParams::default),
            )?);
        }
    }
    let pick = run_config.pick_place;
    let mut env = GraspEnv::new(panda, &config.physics, scene.clone(), env_cfg, run_config.pick_place)?;
    let mut see = |env: &GraspEnv, obs: &mut [f32; crate::env::OBS_DIM]| -> anyhow::Result<()> {
        if let Some(p) = pipeline.as_mut() {
            let truth = env.cell().object_state()?.map(|s| crate::task::pick_place::grasp_point(&s, &pick));
            p.observe(env.cell(), truth, obs)?;
        }
        Ok(())
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xE7A1);
    let wall = Instant::now();
    let (mut reached, mut succeeded, mut placed, mut collided, mut truncated) = (0usize, 0usize, 0usize, 0usize, 0usize);
    let mut kinds = std::collections::BTreeMap::new();
    let mut grasp_misses = std::collections::BTreeMap::new();
    let (mut reach_times, mut errors, mut offsets, mut tilts) = (Vec::new(), Vec::new(), Vec::<[f64; 3]>::new(), Vec::new());
    let std: Vec<f32> = Vec::<f32>::try_from(agent.log_std.exp()).unwrap_or_default();
    for ep in 0..a.episodes {
        let (mut obs, _) = env.reset(crate::env::vec_env::episode_seed(seed, usize::MAX, ep as u64))?;
        see(&env, &mut obs)?;
        loop {
            let mut act = rl::policy_action(&agent, rms.as_ref(), run_config.ppo.clip_obs, &obs);
            if a.stochastic {
                for (k, v) in act.iter_mut().enumerate() {
                    let z: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut rng);
                    *v += std.get(k).copied().unwrap_or(1.0) * z as f32;
                }
            }
            let act: [f32; ACT_DIM] = act.map(|v| v.clamp(-1.0, 1.0));
            let s = env.step(&act)?;
            obs = s.obs;
            if !(s.terminated || s.truncated) {
                see(&env, &mut obs)?;
            }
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
                break;
            }
        }
    }
    let _ = rng.random::<u8>();
    let n = a.episodes as f64;
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let report = EvalReport {
        eval: "policy",
        checkpoint: dir,
        episodes: a.episodes,
        seed,
        deterministic: !a.stochastic,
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
        perception: a.perception,
        pipeline: pipeline.map(|p| p.stats),
        wall_s: wall.elapsed().as_secs_f64(),
    };
    if a.json {
        print_json(&report, true)
    } else {
        print_json(&report, false)
    }
}

pub fn bench_env(config: &Config, seed: u64, a: &EnvBenchArgs) -> anyhow::Result<()> {
    if a.envs == 0 || a.threads == 0 || a.steps == 0 {
        bail!("--envs, --threads and --steps must be at least 1");
    }
    let mut env_cfg = config.env.clone();
    if let Some(s) = a.substeps {
        env_cfg.substeps = s;
    }
    env_cfg.validate().map_err(|e| anyhow::anyhow!("--substeps: {e}"))?;
    let panda = Arc::new(load_panda(config)?);
    let mut vec = VecEnv::new(panda, &config.physics, &config.scene, &env_cfg, &config.pick_place, a.envs, a.threads, seed)?;
    vec.reset()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut actions = vec![0.0f32; a.envs * ACT_DIM];
    let mut run = |steps: usize| -> anyhow::Result<(f64, usize)> {
        let t = Instant::now();
        let mut episodes = 0;
        for _ in 0..steps {
            actions.iter_mut().for_each(|v| *v = rng.random_range(-1.0..=1.0));
            vec.step(&actions)?;
            episodes += vec.finished.len();
        }
        Ok((t.elapsed().as_secs_f64(), episodes))
    };
    run(50)?;
    let (secs, episodes) = run(a.steps)?;
    let steps = (a.steps * a.envs) as f64;
    #[derive(Serialize)]
    struct Report {
        bench: &'static str,
        env_steps_per_s: f64,
        us_per_env_step: f64,
        envs: usize,
        threads: usize,
        substeps: u32,
        control_hz: f64,
        episodes_finished: usize,
        git_rev: &'static str,
    }
    print_json(
        &Report {
            bench: "env",
            env_steps_per_s: steps / secs,
            us_per_env_step: secs * 1e6 / steps,
            envs: a.envs,
            threads: a.threads,
            substeps: env_cfg.substeps,
            control_hz: 1.0 / env_cfg.control_dt_s(config.physics.dt_s),
            episodes_finished: episodes,
            git_rev: env!("BELTGRASP_GIT_REV"),
        },
        a.json,
    )
}

pub fn bench_ppo(config: &Config, seed: u64, a: &PpoBenchArgs) -> anyhow::Result<()> {
    if a.envs == 0 || a.threads == 0 || a.updates == 0 {
        bail!("--envs, --threads and --updates must be at least 1");
    }
    let mut config = config.clone();
    if let Some(s) = a.substeps {
        config.env.substeps = s;
    }
    config.ppo.num_envs = a.envs;
    config.ppo.threads = a.threads;
    config.ppo.steps_per_update = (config.ppo.steps_per_update / a.envs).max(1) * a.envs;
    config.ppo.total_steps = a.updates * config.ppo.steps_per_update as u64;
    config.ppo.checkpoint_every = u64::MAX / 2;
    config.env.validate().map_err(|e| anyhow::anyhow!("--substeps: {e}"))?;
    config.ppo.validate().map_err(|e| anyhow::anyhow!("--envs: {e}"))?;
    let dir = std::env::temp_dir().join(format!("beltgrasp-bench-ppo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let panda = Arc::new(load_panda(&config)?);
    let (mut env_s, mut physics_s, mut forward_s, mut update_s, mut steps) = (0.0, 0.0, 0.0, 0.0, 0u64);
    let mut first = true;
    let mut on_update = |s: &UpdateStats| {
        // The first update warms caches up; it is not timed.
        if !first {
            env_s += s.env_s;
            physics_s += s.physics_s;
            forward_s += s.forward_s;
            update_s += s.update_s;
            steps += config.ppo.steps_per_update as u64;
        }
        first = false;
    };
    let wall = Instant::now();
    rl::train(train_setup(&config, panda, seed, dir.clone(), false, None, &mut on_update))?;
    let _ = std::fs::remove_dir_all(&dir);
    if steps == 0 {
        bail!("--updates must be at least 2 (the first one is a warm-up)");
    }
    #[derive(Serialize)]
    struct Report {
        bench: &'static str,
        env_steps_per_s: f64,
        updates_timed: u64,
        env_steps_timed: u64,
        /// Rollout time, of which stepping the vectorized env (physics + env logic)
        /// and the policy's forward passes; the rest is bookkeeping.
        rollout_s: f64,
        env_step_s: f64,
        policy_forward_s: f64,
        update_s: f64,
        rollout_share: f64,
        envs: usize,
        threads: usize,
        substeps: u32,
        control_hz: f64,
        wall_s: f64,
        git_rev: &'static str,
    }
    print_json(
        &Report {
            bench: "ppo",
            env_steps_per_s: steps as f64 / (env_s + update_s),
            updates_timed: a.updates - 1,
            env_steps_timed: steps,
            rollout_s: env_s,
            env_step_s: physics_s,
            policy_forward_s: forward_s,
            update_s,
            rollout_share: env_s / (env_s + update_s),
            envs: a.envs,
            threads: a.threads,
            substeps: config.env.substeps,
            control_hz: 1.0 / config.env.control_dt_s(config.physics.dt_s),
            wall_s: wall.elapsed().as_secs_f64(),
            git_rev: env!("BELTGRASP_GIT_REV"),
        },
        a.json,
    )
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
