//! `record`: one evaluation episode as a video. The camera's view (the
//! configured camera at the recording's size) with what the policy is told
//! drawn in: the box the pipeline localized (`--perception full`), the object
//! point it reported, the true grasp point and the gripper's target; the
//! phase and time as a caption. The policy's approach, then the scripted
//! grasp-lift-place after a success, frame by frame. GIF through the image
//! crate's encoder; MP4 through ffmpeg (a clear error when it is missing).
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use nalgebra::Point3;
use plotters::prelude::*;
use serde::Serialize;

use super::eval::{eval_setup, EvalOptions, EvalSetup};
use crate::config::Config;
use crate::env::{episode_seed, Observation, ACT_DIM};
use crate::render::{cell_scene, Camera, Frame, RenderConfig, Renderer, RobotVisuals};
use crate::task::PickPlace;

/// What to record.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    /// The policy, perception and episode (`eval.first_episode`; `eval.episodes` is ignored).
    pub eval: EvalOptions,
    /// The video: `.gif` or `.mp4`.
    pub out: PathBuf,
    pub width_px: u32,
    pub height_px: u32,
    pub fps: f64,
    /// A second view beside the camera's: from above the belt, upstream of the robot.
    pub side: bool,
}

/// The side view's pose: above the belt's far edge, upstream, looking at the
/// grasp region (the robot's base is at the origin, the belt along y).
const SIDE_EYE_M: [f64; 3] = [1.15, -1.25, 1.05];
const SIDE_TARGET_M: [f64; 3] = [0.35, 0.05, 0.30];

/// What `record` wrote.
#[derive(Debug, Serialize)]
pub struct RecordReport {
    pub record: &'static str,
    pub out: PathBuf,
    pub format: &'static str,
    pub frames: usize,
    pub width_px: u32,
    pub height_px: u32,
    pub fps: f64,
    pub episode: u64,
    pub object: String,
    pub speed_mps: f64,
    /// The zone reached with no collision.
    pub reached: bool,
    /// How the episode ended: `placed`, `dropped`, `missed`, `collision:<kind>`, `truncated`.
    pub outcome: String,
    /// Simulated seconds recorded.
    pub duration_s: f64,
    pub wall_s: f64,
}

/// The fastest frame rate a video takes (frames per second of simulated time).
pub const MAX_FPS: f64 = 60.0;

/// Whether `fps` is a frame rate a video takes: in (0, `MAX_FPS`].
pub fn frame_rate_ok(fps: f64) -> bool {
    fps > 0.0 && fps <= MAX_FPS
}

/// The video format a file's extension names (.gif or .mp4), if any.
pub fn video_format(out: &Path) -> Option<Format> {
    match out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("gif") => Some(Format::Gif),
        Some("mp4") => Some(Format::Mp4),
        _ => None,
    }
}

/// Video formats by the output's extension: the image crate's GIF or ffmpeg's MP4.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Gif,
    Mp4,
}

fn format_of(out: &Path) -> anyhow::Result<Format> {
    video_format(out).ok_or_else(|| anyhow::anyhow!("{}: the video must be a .gif or an .mp4", out.display()))
}

/// ffmpeg, for MP4.
fn ffmpeg() -> anyhow::Result<PathBuf> {
    let exe = PathBuf::from(std::env::var_os("BELTGRASP_FFMPEG").unwrap_or_else(|| "ffmpeg".into()));
    match std::process::Command::new(&exe).arg("-version").output() {
        Ok(o) if o.status.success() => Ok(exe),
        _ => bail!(
            "an .mp4 needs ffmpeg, and {} does not run (apt install ffmpeg, which tools/setup.sh does; \
             BELTGRASP_FFMPEG names another), or record a .gif",
            exe.display()
        ),
    }
}

/// Frames of the recording's camera with the overlays drawn in.
struct Recorder {
    renderer: Renderer,
    /// The camera's view, then the side view if asked for.
    cameras: Vec<Camera>,
    visuals: RobotVisuals,
    frame: Frame,
    /// Each frame, the views side by side.
    frames: Vec<Vec<u8>>,
    width_px: u32,
    height_px: u32,
}

/// What a frame shows besides the scene.
struct Overlay<'a> {
    caption: String,
    /// What the policy is told (None after the approach).
    obs: Option<&'a Observation>,
    truth: Option<Point3<f64>>,
    /// The pipeline's last box in its own frame's pixels, and that frame's size.
    detection: Option<(crate::detect::Detection, (u32, u32))>,
}

impl Recorder {
    fn capture(&mut self, cell: &mut crate::scene::Cell, overlay: &Overlay<'_>) -> anyhow::Result<()> {
        cell.world.forward_kinematics(cell.panda.spawned.handle)?;
        let (w, h) = (self.width_px as usize, self.height_px as usize);
        let views = self.cameras.len();
        let mut out = vec![0u8; views * w * h * 3];
        for (i, camera) in self.cameras.clone().into_iter().enumerate() {
            if views > 1 {
                self.renderer.set_camera(camera)?;
            }
            self.renderer.render(&cell.world, cell.conveyor.travel_m(), &mut self.frame)?;
            let mut rgb = std::mem::take(&mut self.frame.rgb);
            draw(&camera, &mut rgb, (w as u32, h as u32), overlay, i == 0).map_err(|e| anyhow::anyhow!("drawing the overlay: {e}"))?;
            for (row, src) in rgb.chunks_exact(w * 3).enumerate() {
                let at = (row * views + i) * w * 3;
                out[at..at + w * 3].copy_from_slice(src);
            }
            self.frame.rgb = rgb;
        }
        self.frames.push(out);
        Ok(())
    }
}

/// Draws the overlay on one view: the points through `camera`; the box and
/// the caption on the camera's own view (`main`) only.
fn draw(camera: &Camera, rgb: &mut [u8], (w, h): (u32, u32), o: &Overlay<'_>, main: bool) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::with_buffer(rgb, (w, h)).into_drawing_area();
    let px = |p: &Point3<f64>| camera.project_world(p).map(|(uv, _)| (uv.x.round() as i32, uv.y.round() as i32));
    if let (Some((det, (fw, fh))), true) = (&o.detection, main) {
        let (sx, sy) = (w as f32 / *fw as f32, h as f32 / *fh as f32);
        let mut c: Vec<(i32, i32)> = det.corners().iter().map(|[u, v]| ((u * sx).round() as i32, (v * sy).round() as i32)).collect();
        c.push(c[0]);
        root.draw(&PathElement::new(c, YELLOW.stroke_width(2)))?;
    }
    if let Some(t) = o.truth.as_ref().and_then(px) {
        root.draw(&Circle::new(t, 3, WHITE.filled()))?;
    }
    if let Some(obs) = o.obs {
        let f = |a: [f32; 3]| Point3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2]));
        if let Some(p) = px(&f(obs.object_m)) {
            root.draw(&Cross::new(p, 6, RED.stroke_width(2)))?;
        }
        if let Some(g) = px(&f(obs.gripper_m)) {
            root.draw(&Circle::new(g, 6, GREEN.stroke_width(2)))?;
        }
    }
    if main {
        let size = (h as f64 / 24.0).clamp(10.0, 28.0);
        root.draw(&Rectangle::new([(0, 0), (w as i32, (size * 1.5) as i32)], BLACK.mix(0.55).filled()))?;
        root.draw(&Text::new(o.caption.clone(), (6, (size * 0.2) as i32), ("sans-serif", size).into_font().color(&WHITE)))?;
    }
    root.present()?;
    Ok(())
}

/// Records episode `opts.eval.first_episode` of the evaluation `opts.eval`
/// describes (the same episode `eval --first-episode K --episodes 1` runs).
pub fn record(config: &Config, opts: &RecordOptions) -> anyhow::Result<RecordReport> {
    let format = format_of(&opts.out)?;
    let ffmpeg = if format == Format::Mp4 { Some(ffmpeg()?) } else { None };
    if !frame_rate_ok(opts.fps) {
        bail!("a video of {} frames per second: the rate must be in (0, {MAX_FPS}]", opts.fps);
    }
    crate::util::ensure_font().map_err(|e| anyhow::anyhow!("the caption's font: {e}"))?;
    let wall = Instant::now();
    let EvalSetup { policy, run_config, panda, mut env, layout, .. } = eval_setup(config, &opts.eval, false)?;
    let mut render = config.render.clone();
    (render.width_px, render.height_px) = (opts.width_px, opts.height_px);
    let visuals = RobotVisuals::load(&panda.model, render.robot_simplify_error_m)?;
    let mut cameras = vec![render.camera()?];
    if opts.side {
        cameras.push(RenderConfig { camera_eye_m: SIDE_EYE_M, camera_target_m: SIDE_TARGET_M, ..render.clone() }.camera()?);
    }
    let mut rec = Recorder {
        renderer: Renderer::configured(&render)?,
        cameras,
        visuals,
        frame: Frame::default(),
        frames: Vec::new(),
        width_px: opts.width_px,
        height_px: opts.height_px,
    };
    let episode = opts.eval.first_episode;
    let (mut obs, info) = env.reset(episode_seed(opts.eval.seed, usize::MAX, episode))?;
    rec.renderer.set_scene(&cell_scene(env.cell(), &rec.visuals)?)?;
    let label = format!("{} {:.3} m/s", info.object.name(), info.speed_mps);
    let dt = env.config().control_dt_s(config.physics.dt_s);
    let every = ((1.0 / (opts.fps * dt)).round() as usize).max(1);
    let pipeline = |env: &crate::env::GraspEnv| super::camera::last_box(env.perception());
    let mut step = 0usize;
    let last = loop {
        if step % every == 0 {
            let (truth, detection) = (env.true_grasp_point()?, pipeline(&env));
            let caption = format!("{label}  t {:.2} s  approach (policy)", env.cell().time_s());
            rec.capture(env.cell_mut(), &Overlay { caption, obs: Some(&obs), truth, detection })?;
        }
        let act: [f32; ACT_DIM] = policy.act(&obs.to_vec(layout), run_config.clip_obs()).map(|v| v.clamp(-1.0, 1.0));
        let s = env.step(&act)?;
        obs = s.obs;
        step += 1;
        if s.terminated || s.truncated {
            break s;
        }
    };
    let mut outcome = match (&last.info.collision, last.info.success) {
        (Some(c), _) => format!("collision:{}", super::eval::word(&c.kind)),
        (None, true) => "reached".to_string(),
        (None, false) => "truncated".to_string(),
    };
    let physics_every = ((1.0 / (opts.fps * config.physics.dt_s)).round() as usize).max(1);
    if last.info.success {
        let cell = env.cell_mut();
        let mut pp = PickPlace::from_zone(run_config.pick_place, &panda, cell)?;
        let mut k = 0usize;
        let report = loop {
            if k % physics_every == 0 {
                let caption = format!("{label}  t {:.2} s  {} (scripted)", cell.time_s(), pp.phase().name());
                rec.capture(cell, &Overlay { caption, obs: None, truth: None, detection: None })?;
            }
            if let Some(r) = pp.control(&panda, cell)? {
                break r;
            }
            cell.step()?;
            k += 1;
        };
        outcome = report.outcome.name().to_string();
    }
    // Half a second on the outcome.
    let caption = format!("{label}  t {:.2} s  {outcome}", env.cell().time_s());
    for _ in 0..((opts.fps / 2.0).ceil() as usize) {
        rec.capture(env.cell_mut(), &Overlay { caption: caption.clone(), obs: None, truth: None, detection: None })?;
    }
    let duration_s = env.cell().time_s();
    let (w, h) = (rec.width_px * rec.cameras.len() as u32, rec.height_px);
    let bytes = match ffmpeg {
        None => encode_gif(&rec.frames, w, h, opts.fps)?,
        Some(exe) => encode_mp4(&exe, &rec.frames, w, h, opts.fps)?,
    };
    crate::util::write_file(&opts.out, bytes).with_context(|| format!("writing {}", opts.out.display()))?;
    Ok(RecordReport {
        record: "episode",
        out: opts.out.clone(),
        format: if format == Format::Gif { "gif" } else { "mp4" },
        frames: rec.frames.len(),
        width_px: w,
        height_px: h,
        fps: opts.fps,
        episode,
        object: info.object.name().to_string(),
        speed_mps: info.speed_mps,
        reached: last.info.success,
        outcome,
        duration_s,
        wall_s: wall.elapsed().as_secs_f64(),
    })
}

/// An endlessly looping GIF of RGB8 frames.
fn encode_gif(frames: &[Vec<u8>], w: u32, h: u32, fps: f64) -> anyhow::Result<Vec<u8>> {
    use image::codecs::gif::{GifEncoder, Repeat};
    let mut bytes = Vec::new();
    {
        let mut enc = GifEncoder::new_with_speed(&mut bytes, 10);
        enc.set_repeat(Repeat::Infinite)?;
        let delay = image::Delay::from_numer_denom_ms(1000, fps.round().max(1.0) as u32);
        for rgb in frames {
            let img = image::RgbImage::from_raw(w, h, rgb.clone()).context("a frame of the wrong size")?;
            let rgba = image::DynamicImage::ImageRgb8(img).into_rgba8();
            enc.encode_frame(image::Frame::from_parts(rgba, 0, 0, delay))?;
        }
    }
    Ok(bytes)
}

/// H.264 in MP4 through ffmpeg (raw RGB frames on its stdin).
fn encode_mp4(exe: &Path, frames: &[Vec<u8>], w: u32, h: u32, fps: f64) -> anyhow::Result<Vec<u8>> {
    let tmp = std::env::temp_dir().join(format!("beltgrasp-record-{}-{}.mp4", std::process::id(), frames.len()));
    let mut cmd = std::process::Command::new(exe);
    crate::util::die_with_this_process(&mut cmd);
    let mut child = cmd
        .args(["-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", &format!("{w}x{h}"), "-r", &format!("{fps}")])
        .args(["-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-movflags", "+faststart"])
        .arg(&tmp)
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {}", exe.display()))?;
    {
        let mut stdin = child.stdin.take().context("ffmpeg's stdin")?;
        for f in frames {
            stdin.write_all(f).context("writing frames to ffmpeg")?;
        }
    }
    let out = child.wait_with_output()?;
    let bytes = std::fs::read(&tmp);
    let _ = std::fs::remove_file(&tmp);
    if !out.status.success() {
        bail!("ffmpeg failed: {}", String::from_utf8_lossy(&out.stderr).trim());
    }
    bytes.with_context(|| format!("reading ffmpeg's {}", tmp.display()))
}
