//! `bench perception`: the per-frame latency of each stage of the camera
//! loop (render, detector pre-processing / inference / NMS, localization,
//! the policy's decision).
use std::path::PathBuf;

use crate::detect::Detector;
use crate::scene::DETECTOR_LABELS;

/// `bench perception`'s settings.
#[derive(Debug, Clone)]
pub struct PerceptionBenchOptions {
    /// Frames measured (after 5 warm-up frames).
    pub frames: usize,
    pub detector: PathBuf,
    pub calibration: PathBuf,
    /// The policy whose decision is timed.
    pub checkpoint: PathBuf,
    /// Torch intra-op threads for the detector (default: torch's own choice).
    pub torch_threads: Option<i32>,
    /// Episodes of the pipeline in the loop per setting (0: none), and the
    /// detector's one-in-N setting compared with every frame.
    pub pipeline_episodes: usize,
    pub detect_every: usize,
}

/// The camera pipeline in the loop: `episodes` evaluation episodes with the
/// detector on every frame and on one in `every`, alternating episode by
/// episode (the machine's drift falls on both alike); per setting the
/// amortized per-frame cost of each stage and the wall time per frame.
fn pipeline_in_the_loop(config: &crate::config::Config, seed: u64, a: &PerceptionBenchOptions) -> anyhow::Result<serde_json::Value> {
    use crate::app::eval::{evaluate, EvalOptions, PerceptionMode};
    /// Totals over a setting's episodes: frames, detector frames, and ms of each stage and of the wall.
    #[derive(Default)]
    struct Totals {
        frames: f64,
        detector_frames: f64,
        render_ms: f64,
        detect_ms: f64,
        localize_ms: f64,
        wall_ms: f64,
    }
    let settings = [1, a.detect_every];
    let mut totals = [Totals::default(), Totals::default()];
    for episode in 0..a.pipeline_episodes as u64 {
        for (t, every) in totals.iter_mut().zip(settings) {
            let opts = EvalOptions {
                checkpoint: a.checkpoint.clone(),
                episodes: 1,
                speed_mps: None,
                object: None,
                stochastic: false,
                perception: PerceptionMode::Full,
                calibration: a.calibration.clone(),
                detector: a.detector.clone(),
                occlusion: 0.0,
                track: true,
                latency_s: 0.0,
                hidden_s: None,
                detect_every: every,
                actuation_delay_s: None,
                seed,
                vibration: None,
                raw_localization: false,
                first_episode: episode,
            };
            let r = evaluate(config, &opts)?;
            let p = r.pipeline.as_ref().ok_or_else(|| anyhow::anyhow!("the pipeline reported no statistics"))?;
            let n = p.frames as f64;
            t.frames += n;
            t.detector_frames += p.detector_frames as f64;
            t.render_ms += p.render_ms * n;
            t.detect_ms += p.detect_ms * n;
            t.localize_ms += p.localize_ms * n;
            t.wall_ms += r.wall_s * 1e3;
        }
    }
    let report = |t: &Totals, every: usize| {
        let n = t.frames.max(1.0);
        serde_json::json!({
            "detect_every": every, "frames": t.frames, "detector_frames": t.detector_frames,
            "render_ms": t.render_ms / n, "detector_ms": t.detect_ms / n, "localization_ms": t.localize_ms / n,
            "pipeline_ms": (t.render_ms + t.detect_ms + t.localize_ms) / n, "wall_per_frame_ms": t.wall_ms / n,
        })
    };
    Ok(serde_json::json!({
        "episodes": a.pipeline_episodes,
        "every_frame": report(&totals[0], 1),
        "skipping": report(&totals[1], a.detect_every),
    }))
}

/// Median and mean of a series (ms).
fn summary(v: &mut [f64]) -> serde_json::Value {
    v.sort_by(f64::total_cmp);
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    serde_json::json!({"median": v.get(v.len() / 2).copied().unwrap_or(0.0), "mean": mean})
}

/// `bench perception`: per-frame latency of each stage of the camera loop.
pub fn perception(config: &crate::config::Config, seed: u64, a: &PerceptionBenchOptions) -> anyhow::Result<serde_json::Value> {
    use crate::localize::Calibration;
    use crate::render::{cell_scene, Frame, Renderer, RobotVisuals};
    use rand::SeedableRng;
    use std::time::Instant;
    if let Some(t) = a.torch_threads {
        tch::set_num_threads(t);
    }
    let panda = crate::app::load_panda(config)?;
    let cal = Calibration::load(&a.calibration)?;
    let mut det = Detector::load(&a.detector, &DETECTOR_LABELS)?;
    let crate::rl::SavedPolicy { policy: agent, state, .. } = crate::rl::Policy::load(&a.checkpoint)?;
    let run_config = crate::config::Config::parse(&a.checkpoint, &state.config_toml)?;
    let (clip_obs, layout) = (run_config.clip_obs(), run_config.env.observation);
    let localizer = cal.localizer();
    let visuals = RobotVisuals::load(&panda.model, config.render.robot_simplify_error_m)?;
    let mut renderer = Renderer::configured(&config.render)?;
    let mut cell = crate::scene::Cell::new(&panda, &config.physics)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let episode = config.scene.sample(&mut rng);
    cell.reset(&episode)?;
    renderer.set_scene(&cell_scene(&cell, &visuals)?)?;
    let mut frame = Frame::default();
    // Frames at the camera's rate in simulated time, the first after one period.
    let mut clock = crate::env::FrameClock::new(config.render.frame_rate_hz);
    clock.tick(0.0);
    let (mut render, mut pre, mut inf, mut post, mut loc, mut policy, mut cycle) = (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut detected = 0;
    for k in 0..a.frames + 5 {
        loop {
            cell.step()?;
            if clock.tick(cell.time_s()) {
                break;
            }
        }
        cell.world.forward_kinematics(cell.panda.spawned.handle)?;
        let t0 = Instant::now();
        renderer.render(&cell.world, cell.conveyor.travel_m(), &mut frame)?;
        let t1 = Instant::now();
        let dets = det.detect(&frame.rgb, frame.width, frame.height)?;
        let t2 = Instant::now();
        let l = dets.first().and_then(|d| localizer.localize(d, true, &frame.depth_m)).map(|l| cal.correction.apply(&l.robot_point));
        let t3 = Instant::now();
        let mut obs = crate::env::Observation::default();
        if let Some(p) = l {
            obs.object_m = [p.x as f32, p.y as f32, p.z as f32];
        }
        let act = agent.act(&obs.to_vec(layout), clip_obs);
        let t4 = Instant::now();
        std::hint::black_box(act);
        if k < 5 {
            continue;
        }
        detected += l.is_some() as usize;
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        render.push(ms(t0, t1));
        pre.push(det.last_timing.preprocess_ms);
        inf.push(det.last_timing.inference_ms);
        post.push(det.last_timing.postprocess_ms);
        loc.push(ms(t2, t3));
        policy.push(ms(t3, t4));
        cycle.push(ms(t0, t4));
    }
    let mut detector: Vec<f64> = pre.iter().zip(&inf).zip(&post).map(|((a, b), c)| a + b + c).collect();
    let out = serde_json::json!({
        "bench": "perception", "frames": a.frames, "detected_frames": detected,
        "width": frame.width, "height": frame.height, "detector_imgsz": det.imgsz,
        "render_ms": summary(&mut render),
        "detector_ms": summary(&mut detector),
        "detector_preprocess_ms": summary(&mut pre), "detector_inference_ms": summary(&mut inf), "detector_nms_ms": summary(&mut post),
        "localization_ms": summary(&mut loc), "policy_ms": summary(&mut policy), "cycle_ms": summary(&mut cycle),
        "paper": {"detector_ms": 35.0, "policy_ms": 2.0, "cycle_ms": 90.0, "hardware": "i7-11800H + RTX 3060 laptop"},
        "torch_threads": tch::get_num_threads(), "cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "git_rev": env!("BELTGRASP_GIT_REV"),
    });
    let mut out = out;
    if a.pipeline_episodes > 0 {
        out["pipeline"] = pipeline_in_the_loop(config, seed, a)?;
    }
    Ok(out)
}
