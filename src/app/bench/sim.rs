//! Throughput and memory figures of the physics layer, and frame times of
//! the renderer, on the reference scene. Returns plain reports; the CLI prints them as JSON. Timing uses
//! the wall clock here only, never inside the simulation.
use std::sync::Barrier;
use std::time::Instant;

use serde::Serialize;

use crate::physics::WorldParams;
use crate::robot::Panda;
use crate::scene::{ReferenceScene, SceneError};
use crate::util::median;

/// Options of `beltgrasp bench physics`.
#[derive(Debug, Clone)]
pub struct PhysicsBenchOptions {
    /// Independent worlds stepped in parallel, one per thread (default 1).
    pub threads: usize,
    /// Timed runs; the median is reported (default 5).
    pub runs: usize,
    /// Steps per timed run (default 5000).
    pub steps_per_run: usize,
    /// Untimed steps before the first run (default 1000).
    pub warmup_steps: usize,
    /// Send the arm and finger motor commands before every step (default
    /// true); false sends them once before timing.
    pub control_every_step: bool,
    pub params: WorldParams,
}

impl Default for PhysicsBenchOptions {
    fn default() -> Self {
        PhysicsBenchOptions {
            threads: 1,
            runs: 5,
            steps_per_run: 5000,
            warmup_steps: 1000,
            control_every_step: true,
            params: WorldParams::default(),
        }
    }
}

/// `{"bench":"physics",...}`.
#[derive(Debug, Clone, Serialize)]
pub struct PhysicsBenchReport {
    pub bench: &'static str,
    pub scene: &'static str,
    /// Total steps per second over all threads (median run).
    pub steps_per_s: f64,
    /// Wall time of one step of one world, median run (us).
    pub us_per_step: f64,
    pub threads: usize,
    /// Per-run us per step (thread 0's runs; with several threads, each
    /// entry is the slowest thread of that run).
    pub runs_us: Vec<f64>,
    pub steps_per_run: usize,
    pub warmup_steps: usize,
    pub control_every_step: bool,
    /// Contact points in the scene at the end (a check that contacts exist).
    pub contacts_at_end: usize,
    pub precision: &'static str,
    pub git_rev: &'static str,
}

/// Steps the reference scene in `threads` independent worlds.
pub fn physics(panda: &Panda, opts: &PhysicsBenchOptions) -> Result<PhysicsBenchReport, SceneError> {
    let threads = opts.threads.max(1);
    let runs = opts.runs.max(1);
    let barrier = Barrier::new(threads);
    let results: Vec<Result<(Vec<f64>, usize), SceneError>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                let barrier = &barrier;
                s.spawn(move || -> Result<(Vec<f64>, usize), SceneError> {
                    let (mut world, scene) = ReferenceScene::new_world(panda, &opts.params)?;
                    scene.hold_ready(&mut world)?;
                    for _ in 0..opts.warmup_steps {
                        if opts.control_every_step {
                            scene.hold_ready(&mut world)?;
                        }
                        world.step()?;
                    }
                    let mut per_run = Vec::with_capacity(runs);
                    for _ in 0..runs {
                        barrier.wait();
                        let start = Instant::now();
                        for _ in 0..opts.steps_per_run {
                            if opts.control_every_step {
                                scene.hold_ready(&mut world)?;
                            }
                            world.step()?;
                        }
                        per_run.push(start.elapsed().as_secs_f64() * 1e6 / opts.steps_per_run as f64);
                    }
                    let mut contacts = Vec::new();
                    world.contacts(&mut contacts)?;
                    Ok((per_run, contacts.len()))
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("bench thread panicked")).collect()
    });
    let mut per_thread = Vec::with_capacity(threads);
    for r in results {
        per_thread.push(r?);
    }
    // Each run ends when its slowest thread ends.
    let mut runs_us: Vec<f64> = (0..runs).map(|k| per_thread.iter().map(|(r, _)| r[k]).fold(0.0, f64::max)).collect();
    let reported = runs_us.clone();
    let us = median(&mut runs_us);
    Ok(PhysicsBenchReport {
        bench: "physics",
        scene: "reference",
        steps_per_s: threads as f64 * 1e6 / us,
        us_per_step: us,
        threads,
        runs_us: reported,
        steps_per_run: opts.steps_per_run,
        warmup_steps: opts.warmup_steps,
        control_every_step: opts.control_every_step,
        contacts_at_end: per_thread[0].1,
        precision: "double",
        git_rev: env!("BELTGRASP_GIT_REV"),
    })
}

/// `{"bench":"memory",...}`: resident memory around many world lifetimes and
/// a long run with contacts.
#[derive(Debug, Clone, Serialize)]
pub struct MemoryBenchReport {
    pub bench: &'static str,
    pub worlds_created: usize,
    pub steps: usize,
    /// Resident set size (KiB) after `WARMUP_WORLDS` worlds were created and dropped.
    pub rss_start_kib: u64,
    /// After creating and dropping `worlds_created` reference worlds.
    pub rss_after_worlds_kib: u64,
    /// After a quarter and after all of `steps` steps in one world.
    pub rss_quarter_steps_kib: u64,
    pub rss_after_steps_kib: u64,
    pub contacts_during_steps: usize,
    pub git_rev: &'static str,
}

/// Resident set size of this process in KiB (Linux `/proc/self/status`).
pub fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmRSS:")).and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok())))
        .unwrap_or(0)
}

/// Worlds created and dropped before the first measurement.
pub const WARMUP_WORLDS: usize = 100;

/// Creates and drops `worlds` reference worlds, then steps one for `steps`.
pub fn memory(panda: &Panda, params: &WorldParams, worlds: usize, steps: usize) -> Result<MemoryBenchReport, SceneError> {
    // Warm allocator pools and Bullet's per-thread profiler nodes first: the
    // first worlds raise the allocator's high-water mark once.
    for _ in 0..WARMUP_WORLDS {
        let (mut world, scene) = ReferenceScene::new_world(panda, params)?;
        for _ in 0..100 {
            scene.hold_ready(&mut world)?;
            world.step()?;
        }
    }
    let rss_start_kib = rss_kib();
    for _ in 0..worlds {
        let (world, _scene) = ReferenceScene::new_world(panda, params)?;
        drop(world);
    }
    let rss_after_worlds_kib = rss_kib();
    let (mut world, scene) = ReferenceScene::new_world(panda, params)?;
    let mut contacts = Vec::new();
    let mut contacts_during_steps = 0;
    let mut rss_quarter_steps_kib = rss_kib();
    for k in 0..steps {
        scene.hold_ready(&mut world)?;
        world.step()?;
        if k == steps / 4 {
            rss_quarter_steps_kib = rss_kib();
        }
        if k % 1000 == 0 {
            world.contacts(&mut contacts)?;
            contacts_during_steps = contacts_during_steps.max(contacts.len());
        }
    }
    Ok(MemoryBenchReport {
        bench: "memory",
        worlds_created: worlds,
        steps,
        rss_start_kib,
        rss_after_worlds_kib,
        rss_quarter_steps_kib,
        rss_after_steps_kib: rss_kib(),
        contacts_during_steps,
        git_rev: env!("BELTGRASP_GIT_REV"),
    })
}

/// Options of `beltgrasp bench render`.
#[derive(Debug, Clone)]
pub struct RenderBenchOptions {
    /// Timed frames; the median is reported (default 20).
    pub frames: usize,
    /// Untimed frames first (default 3).
    pub warmup_frames: usize,
    /// Renderers drawing at once, one per thread, each with its own world
    /// (default 1).
    pub threads: usize,
    pub render: crate::render::RenderConfig,
}

/// `{"bench":"render",...}`: one frame of the reference scene at the
/// configured size with RGB + depth + segmentation read back.
#[derive(Debug, Clone, Serialize)]
pub struct RenderBenchReport {
    pub bench: &'static str,
    pub scene: &'static str,
    /// Median wall time of draw + read-back + conversion of one frame (ms;
    /// with several threads, of thread 0's frames).
    pub ms_per_frame: f64,
    /// Frames per second over all threads (frames / wall time of the timed part).
    pub frames_per_s: f64,
    pub threads: usize,
    /// 90th percentile (ms).
    pub ms_p90: f64,
    /// Medians of the parts: drawing until the GPU is done, read-back and
    /// conversion to RGB8 / metric depth / ids (ms).
    pub draw_ms: f64,
    pub readback_ms: f64,
    pub frames: usize,
    pub warmup_frames: usize,
    pub width: u32,
    pub height: u32,
    /// Triangles drawn per frame, and the Panda's before and after
    /// simplification (with the bound asked for and the error reached, m).
    pub triangles: usize,
    pub robot_source_triangles: usize,
    pub robot_triangles: usize,
    pub robot_simplify_error_m: f64,
    pub robot_achieved_error_m: f64,
    /// llvmpipe's rasterizer threads: LP_NUM_THREADS when set, else its
    /// default (one per core).
    pub lp_num_threads: usize,
    pub lp_num_threads_source: &'static str,
    pub gl_renderer: String,
    pub gl_version: String,
    /// Timings of every frame (ms).
    pub frames_ms: Vec<f64>,
    pub git_rev: &'static str,
}

/// Errors of the render bench.
#[derive(Debug, thiserror::Error)]
pub enum RenderBenchError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
}

/// llvmpipe's thread count as it will read it: `LP_NUM_THREADS`, else one
/// per core; and where the number came from.
pub fn lp_num_threads() -> (usize, &'static str) {
    match std::env::var("LP_NUM_THREADS").ok().and_then(|v| v.trim().parse::<usize>().ok()) {
        Some(n) => (n, "LP_NUM_THREADS"),
        None => (std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1), "llvmpipe default (cores)"),
    }
}

/// Per-thread timings of the render bench (ms).
struct RenderRun {
    total: Vec<f64>,
    draw: Vec<f64>,
    read: Vec<f64>,
    triangles: usize,
    width: u32,
    height: u32,
    info: crate::render::ContextInfo,
}

/// One renderer drawing the reference scene `warmup + frames` times,
/// stepping its world (untimed) between frames so poses are read fresh.
fn render_run(
    panda: &Panda,
    params: &WorldParams,
    visuals: &crate::render::RobotVisuals,
    opts: &RenderBenchOptions,
    start: &Barrier,
) -> Result<RenderRun, RenderBenchError> {
    use crate::render::{reference_scene, Frame, Renderer};
    let (mut world, scene) = ReferenceScene::new_world(panda, params)?;
    let spec = reference_scene(&scene, visuals)?;
    let mut renderer = Renderer::configured(&opts.render)?;
    renderer.set_scene(&spec)?;
    let mut frame = Frame::default();
    let (mut total, mut draw, mut read) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..opts.warmup_frames + opts.frames.max(1) {
        if k == opts.warmup_frames {
            start.wait();
        }
        scene.hold_ready(&mut world)?;
        world.step().map_err(SceneError::from)?;
        let t0 = Instant::now();
        renderer.draw(&world, 0.0)?;
        renderer.finish()?;
        let t1 = Instant::now();
        renderer.read_frame(&mut frame)?;
        let t2 = Instant::now();
        if k >= opts.warmup_frames {
            total.push((t2 - t0).as_secs_f64() * 1e3);
            draw.push((t1 - t0).as_secs_f64() * 1e3);
            read.push((t2 - t1).as_secs_f64() * 1e3);
        }
    }
    Ok(RenderRun {
        total,
        draw,
        read,
        triangles: renderer.triangles(),
        width: frame.width,
        height: frame.height,
        info: renderer.context_info().clone(),
    })
}

/// Renders the reference scene with `threads` renderers at once.
pub fn render(panda: &Panda, params: &WorldParams, opts: &RenderBenchOptions) -> Result<RenderBenchReport, RenderBenchError> {
    let visuals = crate::render::RobotVisuals::load(&panda.model, opts.render.robot_simplify_error_m)?;
    let threads = opts.threads.max(1);
    // Every thread waits here after its warm-up; the main thread too, so
    // the timed wall clock starts when all are ready.
    let start = Barrier::new(threads + 1);
    let (runs, wall_s) = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads).map(|_| s.spawn(|| render_run(panda, params, &visuals, opts, &start))).collect();
        start.wait();
        let t0 = Instant::now();
        let runs: Vec<_> = handles.into_iter().map(|h| h.join().expect("render bench thread panicked")).collect();
        (runs, t0.elapsed().as_secs_f64())
    });
    let mut runs = runs.into_iter().collect::<Result<Vec<_>, _>>()?;
    let frames_total: usize = runs.iter().map(|r| r.total.len()).sum();
    let first = runs.swap_remove(0);
    let frames_ms = first.total.clone();
    let mut sorted = first.total.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let p90 = sorted[((sorted.len() as f64 * 0.9).ceil() as usize).clamp(1, sorted.len()) - 1];
    let (lp, lp_source) = lp_num_threads();
    let (mut total, mut draw, mut read) = (first.total, first.draw, first.read);
    Ok(RenderBenchReport {
        bench: "render",
        scene: "reference",
        ms_per_frame: median(&mut total),
        frames_per_s: frames_total as f64 / wall_s,
        threads,
        ms_p90: p90,
        draw_ms: median(&mut draw),
        readback_ms: median(&mut read),
        frames: frames_ms.len(),
        warmup_frames: opts.warmup_frames,
        width: first.width,
        height: first.height,
        triangles: first.triangles,
        robot_source_triangles: visuals.source_triangles,
        robot_triangles: visuals.triangles,
        robot_simplify_error_m: visuals.simplify_error_m,
        robot_achieved_error_m: visuals.achieved_error_m,
        lp_num_threads: lp,
        lp_num_threads_source: lp_source,
        gl_renderer: first.info.gl_renderer,
        gl_version: first.info.gl_version,
        frames_ms,
        git_rev: env!("BELTGRASP_GIT_REV"),
    })
}
