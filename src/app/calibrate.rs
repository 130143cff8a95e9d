//! `calibrate`: the perception chain measured and calibrated the way a real
//! cell would be, in the simulator.
//!
//! 1. Hand-eye (eye-to-hand): a magenta sphere marker mounted 3 cm beyond
//!    the fingertips on the tool axis is moved by the arm to `poses` random
//!    points over the belt; each frame gives the marker in the camera frame
//!    (its pixels found by colour, centroid, median depth plus the median
//!    depth offset of a sphere, r / sqrt 2); forward kinematics gives it in
//!    the robot frame; Kabsch fits the camera pose. Views where the marker
//!    is partly hidden (fewer pixels than its disc should have) are dropped.
//!    The simulator's true camera pose is used only to report the error.
//! 2. Localization study (PAPER.md): study cylinders (r 0.02-0.03 m, h
//!    0.08-0.12 m) riding the belt at 0.03-0.22 m/s, one per frame; the
//!    detector, the box-median depth and the calibrated camera pose give the
//!    raw point; the truth is the object's footprint centre at its centre of
//!    mass's height. The first `fit` instances fit the per-axis regression,
//!    the others validate it.
//! 3. Outputs (DIR staged as .DIR.tmp-<pid> beside it and renamed into place):
//!    calibration.json (camera pose, regression, error model), report.json,
//!    instances.csv, table1.md (PAPER.md Table 1 side by side), fig4.png and
//!    fig5.png (PAPER.md Figures 4 and 5), noise_model.toml (the fitted error
//!    model as an `[env.perception]` table for training configs).
use std::path::{Path, PathBuf};

use anyhow::Context;
use nalgebra::{Isometry3, Point3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::config::Config;
use crate::detect::{Detection, Detector};
use crate::env::PerceptionConfig;
use crate::localize::{axis_stats, rmse};
use crate::localize::{kabsch, pose_error};
use crate::localize::{AxisStats, BiasCorrection, Localizer, Method};
use crate::localize::{Calibration, ErrorModel, CALIBRATION_VERSION};
use crate::render::sphere_mesh;
use crate::render::{cell_scene, Frame, Renderer, RobotVisuals};
use crate::render::{DrawSpec, Material, PoseSource};
use crate::robot::Panda;
use crate::robot::{link_frames, IkParams};
use crate::robot::{FINGERS_OPEN_M, READY_Q};
use crate::scene::DETECTOR_LABELS;
use crate::scene::{Cell, EpisodeSpec, ObjectKind, ObjectState, Range, SceneConfig};
use crate::task::down_with_yaw;
use crate::util::{Commit, StagedDir};

/// The marker: radius, and its centre's distance beyond the grasp point on the tool axis (m).
pub const MARKER_RADIUS_M: f64 = 0.02;
pub const MARKER_BEYOND_M: f64 = 0.03;
const MARKER_RGBA: [f32; 4] = [0.95, 0.05, 0.85, 1.0];
/// Share of the marker's expected disc that must be seen.
const MARKER_MIN_VISIBLE: f64 = 0.85;

/// PAPER.md's figures for the comparison.
pub const PAPER_RMSE_RAW_M: f64 = 0.0487;
pub const PAPER_RMSE_CORRECTED_M: f64 = 0.0056;
pub const PAPER_TABLE1: [(f64, f64); 3] = [(-3.9e-4, 2.6e-3), (-1.1e-3, 4.7e-3), (2.1e-5, 1.3e-3)];

pub struct CalibrateOptions<'a> {
    pub out: &'a Path,
    pub detector: &'a Path,
    pub instances: usize,
    pub fit: usize,
    pub poses: usize,
    pub method: Method,
    /// Cartons of the yaw study (0: none).
    pub yaw_instances: usize,
    pub seed: u64,
    pub overwrite: bool,
    /// Called after each study frame (progress).
    pub on_frame: &'a dyn Fn(),
}

/// Cartons at random yaw: how well the top face gives the yaw (modulo
/// 180 deg) and the centre (surface fit, uncorrected: the regression is
/// fitted on cylinders).
#[derive(Debug, Clone, Serialize)]
pub struct YawReport {
    pub instances: usize,
    pub frames_without_detection: usize,
    pub mean_abs_yaw_error_deg: f64,
    pub p90_abs_yaw_error_deg: f64,
    pub rms_yaw_error_deg: f64,
    pub position_rmse_m: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct HandEyeReport {
    pub poses_used: usize,
    pub poses_rejected: usize,
    pub fit_rms_m: f64,
    pub fit_max_m: f64,
    pub translation_error_m: f64,
    pub rotation_error_deg: f64,
}

/// One grasp instance of the study.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StudyInstance {
    pub truth: [f64; 3],
    pub raw: [f64; 3],
    pub corrected: [f64; 3],
    /// PAPER.md's box-median localization of the same frame, raw and corrected by its own regression.
    pub raw_box_median: [f64; 3],
    pub corrected_box_median: [f64; 3],
    pub class: usize,
    pub confidence: f32,
    pub speed_mps: f64,
    pub radius_m: f64,
    pub height_m: f64,
    /// The detection's box (frame px) and the median depth (m).
    pub box_w_px: f32,
    pub box_h_px: f32,
    pub box_angle_rad: f32,
    pub depth_m: f64,
    pub fit_set: bool,
}

/// The other method's figures on the same frames.
#[derive(Debug, Clone, Serialize)]
pub struct MethodReport {
    pub method: Method,
    pub rmse_raw_m: f64,
    pub rmse_corrected_m: f64,
    pub validation_corrected: [AxisStats; 3],
}

#[derive(Debug, Clone, Serialize)]
pub struct CalibrationReport {
    pub method: Method,
    pub rmse_raw_m: f64,
    pub rmse_corrected_m: f64,
    pub paper_rmse_raw_m: f64,
    pub paper_rmse_corrected_m: f64,
    pub rmse_corrected_fit_set_m: f64,
    pub validation_raw: [AxisStats; 3],
    pub validation_corrected: [AxisStats; 3],
    pub instances: usize,
    pub fit_instances: usize,
    pub frames_without_detection: usize,
    pub misclassified: usize,
    pub hand_eye: HandEyeReport,
    pub correction: BiasCorrection,
    /// PAPER.md's method (box centre at the median depth) on the same frames.
    pub box_median: MethodReport,
    pub carton_yaw: Option<YawReport>,
    pub out: PathBuf,
    /// The D435i-like depth noise of [render.depth_noise] was applied to every frame.
    pub depth_noise: bool,
    pub seed: u64,
    pub seconds: f64,
}

fn p3(a: [f64; 3]) -> Point3<f64> {
    Point3::from(a)
}

/// The marker as one frame shows it: its pixels found by colour.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MarkerView {
    /// Centroid of the marker's pixels (px).
    centroid_u_px: f64,
    centroid_v_px: f64,
    /// How many pixels it covers.
    pixel_count: usize,
    /// Median depth of those pixels (m): the sphere's front, not its centre.
    median_depth_m: f64,
}

/// Marker pixels by colour: centroid, count, median depth (None under 10 pixels).
fn find_marker(frame: &Frame) -> Option<MarkerView> {
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0usize);
    let mut depths = Vec::new();
    for v in 0..frame.height {
        for u in 0..frame.width {
            let i = frame.index(u, v);
            let (r, g, b) = (frame.rgb[3 * i] as u32, frame.rgb[3 * i + 1] as u32, frame.rgb[3 * i + 2] as u32);
            if r > 60 && b > 60 && 3 * g < r.min(b) && frame.depth_m[i] > 0.0 {
                su += u as f64;
                sv += v as f64;
                n += 1;
                depths.push(frame.depth_m[i]);
            }
        }
    }
    if n < 10 {
        return None;
    }
    depths.sort_by(f32::total_cmp);
    Some(MarkerView { centroid_u_px: su / n as f64, centroid_v_px: sv / n as f64, pixel_count: n, median_depth_m: depths[n / 2] as f64 })
}

/// The fitted camera pose, and how well it fits.
struct HandEye {
    robot_from_camera: Isometry3<f64>,
    report: HandEyeReport,
}

/// Hand-eye calibration (step 1 of the module header): the marker moved
/// to `poses` random IK targets, seen, and Kabsch-fitted to the camera pose.
fn hand_eye(
    config: &Config,
    panda: &Panda,
    cell: &mut Cell,
    visuals: &RobotVisuals,
    renderer: &mut Renderer,
    poses: usize,
    rng: &mut ChaCha8Rng,
) -> anyhow::Result<HandEye> {
    let hand =
        panda.model.links.iter().position(|l| l.name == "panda_hand").context("the robot model has no panda_hand link for the marker")?;
    let base = cell.panda.base_pose;
    let marker_at = |q: &[f64; 7]| panda.grasp_pose(&base, q) * Point3::new(0.0, 0.0, MARKER_BEYOND_M);
    let frames = link_frames(&panda.model, &base, &panda.full_q(&READY_Q, FINGERS_OPEN_M));
    let m = marker_at(&READY_Q);
    let link_from_marker = frames[hand].inverse() * Isometry3::translation(m.x, m.y, m.z);
    let mut spec = cell_scene(cell, visuals)?;
    spec.parts.push(DrawSpec {
        name: "marker".into(),
        role: "other",
        mesh: std::sync::Arc::new(sphere_mesh(MARKER_RADIUS_M, 32, 16, false, MARKER_RGBA)),
        texture: None,
        texture_repeats: false,
        pose: PoseSource::LinkCom { multibody: cell.panda.spawned.handle, link: hand },
        local: panda.model.links[hand].inertial.inverse() * link_from_marker,
        material: Material::MATTE,
        scroll: None,
        seg: None,
    });
    renderer.set_scene(&spec)?;
    let k = renderer.camera().intrinsics;
    let mut frame = Frame::default();
    let (mut cam, mut rob) = (Vec::new(), Vec::new());
    let mut rejected = 0;
    for _ in 0..poses {
        let target = Point3::new(rng.random_range(0.35..0.65), rng.random_range(-0.35..0.35), rng.random_range(0.20..0.45));
        let sol = panda.solve_grasp_ik(&base, &READY_Q, target, Some(down_with_yaw(rng.random_range(-1.5..1.5))), &IkParams::default());
        if !sol.converged {
            rejected += 1;
            continue;
        }
        let q: [f64; 7] = std::array::from_fn(|j| sol.q[panda.arm[j]]);
        cell.panda.reset(&mut cell.world, &q, FINGERS_OPEN_M)?;
        cell.world.forward_kinematics(cell.panda.spawned.handle)?;
        renderer.render(&cell.world, cell.conveyor.travel_m(), &mut frame)?;
        crate::render::apply_depth_noise(
            &mut frame.depth_m,
            frame.width as usize,
            frame.height as usize,
            &k,
            &config.render.depth_noise,
            rng,
        );
        let Some(marker) = find_marker(&frame) else {
            rejected += 1;
            continue;
        };
        let disc = std::f64::consts::PI * (k.fx * MARKER_RADIUS_M / marker.median_depth_m).powi(2);
        if (marker.pixel_count as f64) < MARKER_MIN_VISIBLE * disc {
            rejected += 1;
            continue;
        }
        let centre_depth_m = marker.median_depth_m + MARKER_RADIUS_M / std::f64::consts::SQRT_2;
        cam.push(k.deproject(marker.centroid_u_px, marker.centroid_v_px, centre_depth_m));
        rob.push(marker_at(&q));
    }
    let fit =
        kabsch(&cam, &rob).with_context(|| format!("hand-eye: {} usable marker views of {poses}: too few or degenerate", cam.len()))?;
    let truth = config.render.camera()?.world_from_camera;
    let (dt, dr) = pose_error(&fit.transform, &truth);
    let report = HandEyeReport {
        poses_used: cam.len(),
        poses_rejected: rejected,
        fit_rms_m: fit.rms_m,
        fit_max_m: fit.max_m,
        translation_error_m: dt,
        rotation_error_deg: dr,
    };
    Ok(HandEye { robot_from_camera: fit.transform, report })
}

/// Runs the calibration and writes its outputs.
pub fn calibrate(config: &Config, panda: &Panda, opts: &CalibrateOptions<'_>) -> anyhow::Result<CalibrationReport> {
    opts.check()?;
    let t0 = std::time::Instant::now();
    let mut detector = Detector::load(opts.detector, &DETECTOR_LABELS)?;
    let visuals = RobotVisuals::load(&panda.model, config.render.robot_simplify_error_m)?;
    let camera = config.render.camera()?;
    let mut renderer = Renderer::configured(&config.render)?;
    let mut cell = Cell::new(panda, &config.physics)?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let hand_eye = hand_eye(config, panda, &mut cell, &visuals, &mut renderer, opts.poses, &mut rng)?;
    let localizer = Localizer {
        intrinsics: camera.intrinsics,
        robot_from_camera: hand_eye.robot_from_camera,
        belt_z_m: crate::scene::BELT_TOP_Z_M,
        method: opts.method,
    };
    let mut frame = Frame::default();
    let mut ctx = StudyContext {
        config,
        cell: &mut cell,
        visuals: &visuals,
        renderer: &mut renderer,
        detector: &mut detector,
        frame: &mut frame,
        rng: &mut rng,
        on_frame: opts.on_frame,
    };
    let mut study = cylinder_study(&mut ctx, &localizer, opts)?;
    let correction = correct_study(&mut study.instances, opts.fit)?;
    let mut report = study_report(config, opts, &study, hand_eye.report, correction);
    let mut calibration = Calibration {
        version: CALIBRATION_VERSION,
        robot_from_camera_translation_m: [0.0; 3],
        robot_from_camera_quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
        intrinsics: camera.intrinsics,
        method: opts.method,
        belt_z_m: crate::scene::BELT_TOP_Z_M,
        depth_noise: config.render.depth_noise.enabled,
        correction,
        error_model: ErrorModel {
            bias_m: report.validation_corrected.map(|s| s.mean_m),
            std_m: report.validation_corrected.map(|s| s.std_m),
            detection_rate: study.instances.len() as f64 / (study.instances.len() + study.misses) as f64,
            yaw_std_deg: 0.0,
        },
        detector: opts.detector.to_path_buf(),
    };
    calibration.set_robot_from_camera(&hand_eye.robot_from_camera);
    if opts.yaw_instances > 0 {
        let yaw = yaw_study(&mut ctx, &localizer, opts.yaw_instances)?;
        calibration.error_model.yaw_std_deg = yaw.rms_yaw_error_deg;
        report.carton_yaw = Some(yaw);
    }
    report.seconds = t0.elapsed().as_secs_f64();
    write_outputs(opts.out, &calibration, &report, &study.instances)?;
    Ok(report)
}

/// Fewest study instances, fit instances and hand-eye marker poses.
pub const MIN_INSTANCES: usize = 8;
pub const MIN_FIT: usize = 4;
pub const MIN_POSES: usize = 4;

/// Calibration options that cannot run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CalibrateOptionsError {
    /// Fewer than `MIN_INSTANCES` instances, or a fit set under `MIN_FIT`
    /// or leaving none to validate.
    #[error(
        "a localization study of {instances} instances, {fit} of them fitting the regression: it needs at least {MIN_INSTANCES}, \
         and {MIN_FIT} or more fitting with at least one left to validate"
    )]
    StudySize { instances: usize, fit: usize },
    #[error("the hand-eye calibration needs at least {MIN_POSES} marker poses, got {0}")]
    TooFewPoses(usize),
    /// The output folder is there and replacing it was not asked for.
    #[error("{}: exists, and replacing it was not asked for", .0.display())]
    OutExists(PathBuf),
}

impl CalibrateOptions<'_> {
    /// Refuses study sizes too small to fit and validate, too few marker
    /// poses, and an existing output folder unless asked to replace it.
    pub fn check(&self) -> Result<(), CalibrateOptionsError> {
        if self.instances < MIN_INSTANCES || self.fit < MIN_FIT || self.fit >= self.instances {
            return Err(CalibrateOptionsError::StudySize { instances: self.instances, fit: self.fit });
        }
        if self.poses < MIN_POSES {
            return Err(CalibrateOptionsError::TooFewPoses(self.poses));
        }
        if self.out.exists() && !self.overwrite {
            return Err(CalibrateOptionsError::OutExists(self.out.to_path_buf()));
        }
        Ok(())
    }
}

/// The localization study's instances, and the frames it could not use.
struct Study {
    instances: Vec<StudyInstance>,
    /// Frames where nothing was detected or localized.
    misses: usize,
    /// Instances the detector gave another class than cylinder.
    misclassified: usize,
}

/// The localization study: `opts.instances` frames of a cylinder riding
/// the belt, each localized by `localizer` and by PAPER.md's box median
/// (corrected points left at zero until the regression is fitted).
fn cylinder_study(ctx: &mut StudyContext<'_>, localizer: &Localizer, opts: &CalibrateOptions<'_>) -> anyhow::Result<Study> {
    let paper_localizer = Localizer { method: Method::BoxMedian, ..*localizer };
    let mut scene = ctx.config.scene.at_speed(Range::new(0.03, 0.22));
    scene.objects = vec![ObjectKind::Cylinder];
    scene.spawn_along_m = Range::new(-0.60, 0.30);
    scene.spawn_lateral_m = Range::new(-0.12, 0.12);
    scene = scene.still();
    let cylinder = DETECTOR_LABELS.iter().position(|l| *l == ObjectKind::Cylinder.label()).expect("listed");
    let mut study: Vec<StudyInstance> = Vec::with_capacity(opts.instances);
    let (mut misses, mut misclassified) = (0, 0);
    while study.len() < opts.instances {
        if misses > opts.instances {
            anyhow::bail!(
                "the detector missed {misses} of {} frames: is {} trained on this camera?",
                misses + study.len(),
                opts.detector.display()
            );
        }
        let shot = ctx.capture_riding(&scene)?;
        let frame = &*ctx.frame;
        let Some(det) = shot.detections.first() else {
            misses += 1;
            continue;
        };
        let (Some(loc), Some(paper)) = (localizer.localize(det, true, &frame.depth_m), paper_localizer.localize(det, true, &frame.depth_m))
        else {
            misses += 1;
            continue;
        };
        if det.class != cylinder {
            misclassified += 1;
        }
        let (radius_m, height_m) = match shot.episode.object.shape {
            crate::scene::ObjectShape::Cylinder { radius_m, height_m } => (radius_m, height_m),
            _ => (0.0, 0.0),
        };
        study.push(StudyInstance {
            truth: shot.state.grasp_center.coords.into(),
            raw: loc.robot_point.coords.into(),
            corrected: [0.0; 3],
            raw_box_median: paper.robot_point.coords.into(),
            corrected_box_median: [0.0; 3],
            class: det.class,
            confidence: det.confidence,
            speed_mps: shot.episode.speed_mps,
            radius_m,
            height_m,
            box_w_px: det.w,
            box_h_px: det.h,
            box_angle_rad: det.angle_rad,
            depth_m: loc.depth_m,
            fit_set: study.len() < opts.fit,
        });
    }
    Ok(Study { instances: study, misses, misclassified })
}

/// Fits the per-axis regressions of both methods on the first `fit`
/// instances and fills in every instance's corrected points; the
/// regression of the chosen method.
fn correct_study(study: &mut [StudyInstance], fit: usize) -> anyhow::Result<BiasCorrection> {
    let fit = &study[..fit];
    let raw = fit.iter().map(|i| p3(i.raw)).collect::<Vec<_>>();
    let truth = fit.iter().map(|i| p3(i.truth)).collect::<Vec<_>>();
    let correction =
        BiasCorrection::fit(&raw, &truth).context("the bias regression is degenerate (the fit instances do not span the belt)")?;
    let raw_bm = fit.iter().map(|i| p3(i.raw_box_median)).collect::<Vec<_>>();
    let correction_bm = BiasCorrection::fit(&raw_bm, &truth).context("the box-median regression is degenerate")?;
    for s in study.iter_mut() {
        s.corrected = correction.apply(&p3(s.raw)).coords.into();
        s.corrected_box_median = correction_bm.apply(&p3(s.raw_box_median)).coords.into();
    }
    Ok(correction)
}

/// The study's figures, raw and corrected, on the validation instances
/// (and the corrected RMSE on the fit set), for both methods; no yaw study
/// and no time yet.
fn study_report(
    config: &Config,
    opts: &CalibrateOptions<'_>,
    study: &Study,
    hand_eye: HandEyeReport,
    correction: BiasCorrection,
) -> CalibrationReport {
    let (fit, val) = study.instances.split_at(opts.fit);
    let raw = |s: &[StudyInstance]| s.iter().map(|i| p3(i.raw)).collect::<Vec<_>>();
    let truth = |s: &[StudyInstance]| s.iter().map(|i| p3(i.truth)).collect::<Vec<_>>();
    let raw_bm = |s: &[StudyInstance]| s.iter().map(|i| p3(i.raw_box_median)).collect::<Vec<_>>();
    let corrected = |s: &[StudyInstance]| s.iter().map(|i| p3(i.corrected)).collect::<Vec<_>>();
    let cor_bm = |s: &[StudyInstance]| s.iter().map(|i| p3(i.corrected_box_median)).collect::<Vec<_>>();
    let box_median = MethodReport {
        method: Method::BoxMedian,
        rmse_raw_m: rmse(&raw_bm(val), &truth(val)),
        rmse_corrected_m: rmse(&cor_bm(val), &truth(val)),
        validation_corrected: axis_stats(&cor_bm(val), &truth(val)),
    };
    CalibrationReport {
        method: opts.method,
        rmse_raw_m: rmse(&raw(val), &truth(val)),
        rmse_corrected_m: rmse(&corrected(val), &truth(val)),
        paper_rmse_raw_m: PAPER_RMSE_RAW_M,
        paper_rmse_corrected_m: PAPER_RMSE_CORRECTED_M,
        rmse_corrected_fit_set_m: rmse(&corrected(fit), &truth(fit)),
        validation_raw: axis_stats(&raw(val), &truth(val)),
        validation_corrected: axis_stats(&corrected(val), &truth(val)),
        instances: study.instances.len(),
        fit_instances: fit.len(),
        frames_without_detection: study.misses,
        misclassified: study.misclassified,
        hand_eye,
        correction,
        box_median,
        carton_yaw: None,
        out: opts.out.to_path_buf(),
        depth_noise: config.render.depth_noise.enabled,
        seed: opts.seed,
        seconds: 0.0,
    }
}

/// What every study frame uses: the cell, its renderer and detector, the
/// frame they fill, and the study's RNG.
struct StudyContext<'a> {
    config: &'a Config,
    cell: &'a mut Cell,
    visuals: &'a RobotVisuals,
    renderer: &'a mut Renderer,
    detector: &'a mut Detector,
    frame: &'a mut Frame,
    rng: &'a mut ChaCha8Rng,
    on_frame: &'a dyn Fn(),
}

/// One study frame's truth and detections (the frame itself stays in
/// [`StudyContext::frame`]).
struct StudyShot {
    episode: EpisodeSpec,
    /// The object's true state when the frame was rendered.
    state: ObjectState,
    /// Best first.
    detections: Vec<Detection>,
}

impl StudyContext<'_> {
    /// One study frame: an episode of `scene` sampled and reset, the object
    /// carried 0.3-1 s by the belt, then rendered (with the configured depth
    /// noise) and detected; the frame stays in `self.frame`.
    fn capture_riding(&mut self, scene: &SceneConfig) -> anyhow::Result<StudyShot> {
        (self.on_frame)();
        let episode = scene.sample(self.rng);
        self.cell.reset(&episode)?;
        let ride = self.rng.random_range(0.3..1.0);
        let steps_per_s = (1.0 / self.config.physics.dt_s).round() as usize;
        for _ in 0..(ride * steps_per_s as f64) as usize {
            self.cell.step()?;
        }
        self.cell.world.forward_kinematics(self.cell.panda.spawned.handle)?;
        let state = self.cell.object_state()?.with_context(|| format!("the study {} fell off the belt", episode.object.kind.label()))?;
        self.renderer.set_scene(&cell_scene(self.cell, self.visuals)?)?;
        self.renderer.render(&self.cell.world, self.cell.conveyor.travel_m(), self.frame)?;
        let k = self.renderer.camera().intrinsics;
        let f = &mut *self.frame;
        crate::render::apply_depth_noise(
            &mut f.depth_m,
            f.width as usize,
            f.height as usize,
            &k,
            &self.config.render.depth_noise,
            self.rng,
        );
        let detections = self.detector.detect(&f.rgb, f.width, f.height)?;
        Ok(StudyShot { episode, state, detections })
    }
}

/// The carton yaw study: `instances` cartons at random yaw, localized by
/// surface fit, their yaw and centre errors.
fn yaw_study(c: &mut StudyContext<'_>, localizer: &Localizer, instances: usize) -> anyhow::Result<YawReport> {
    let mut scene = c.config.scene.at_speed(Range::new(0.03, 0.22));
    scene.objects = vec![ObjectKind::Carton];
    scene.spawn_along_m = Range::new(-0.60, 0.30);
    scene.spawn_lateral_m = Range::new(-0.12, 0.12);
    scene.yaw_deg = Range::new(0.0, 360.0);
    let scene = scene.still();
    let fit_localizer = Localizer { method: Method::SurfaceFit, ..*localizer };
    let (mut yaw_err, mut sq, mut misses) = (Vec::new(), 0.0, 0);
    while yaw_err.len() < instances && misses <= instances {
        let shot = c.capture_riding(&scene)?;
        let Some(loc) = shot.detections.first().and_then(|d| fit_localizer.localize(d, false, &c.frame.depth_m)) else {
            misses += 1;
            continue;
        };
        let d = (loc.yaw_rad - shot.state.yaw_rad).rem_euclid(std::f64::consts::PI);
        yaw_err.push(d.min(std::f64::consts::PI - d).to_degrees());
        sq += (loc.robot_point - shot.state.grasp_center).norm_squared();
    }
    let n = yaw_err.len().max(1) as f64;
    let mut sorted = yaw_err.clone();
    sorted.sort_by(f64::total_cmp);
    Ok(YawReport {
        instances: yaw_err.len(),
        frames_without_detection: misses,
        mean_abs_yaw_error_deg: yaw_err.iter().sum::<f64>() / n,
        p90_abs_yaw_error_deg: sorted.get(((sorted.len() as f64 - 1.0) * 0.9).round() as usize).copied().unwrap_or(f64::NAN),
        rms_yaw_error_deg: (yaw_err.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        position_rmse_m: (sq / n).sqrt(),
    })
}

/// Writes calibration.json, report.json, instances.csv, table1.md,
/// noise_model.toml and the two figures, staged and renamed into place.
fn write_outputs(out: &Path, calibration: &Calibration, report: &CalibrationReport, study: &[StudyInstance]) -> anyhow::Result<()> {
    // Dropped on an error, the staged folder is removed.
    let staged = StagedDir::new(out)?;
    let tmp = staged.path();
    let w =
        |name: &str, text: String| std::fs::write(tmp.join(name), text).with_context(|| format!("writing {}", tmp.join(name).display()));
    w("calibration.json", serde_json::to_string_pretty(calibration)? + "\n")?;
    w("report.json", serde_json::to_string_pretty(report)? + "\n")?;
    let mut csv = String::from("set,truth_x,truth_y,truth_z,raw_x,raw_y,raw_z,corrected_x,corrected_y,corrected_z,box_median_raw_x,box_median_raw_y,box_median_raw_z,box_median_corrected_x,box_median_corrected_y,box_median_corrected_z,class,confidence,speed_mps,radius_m,height_m,box_w_px,box_h_px,box_angle_rad,depth_m\n");
    for s in study {
        let f = |a: [f64; 3]| format!("{:.6},{:.6},{:.6}", a[0], a[1], a[2]);
        csv += &format!(
            "{},{},{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.2},{:.2},{:.4},{:.5}\n",
            if s.fit_set { "fit" } else { "validation" },
            f(s.truth),
            f(s.raw),
            f(s.corrected),
            f(s.raw_box_median),
            f(s.corrected_box_median),
            s.class,
            s.confidence,
            s.speed_mps,
            s.radius_m,
            s.height_m,
            s.box_w_px,
            s.box_h_px,
            s.box_angle_rad,
            s.depth_m
        );
    }
    w("instances.csv", csv)?;
    w("table1.md", table1(report))?;
    w("noise_model.toml", noise_model_toml(&calibration.error_model))?;
    let val: Vec<[[f64; 3]; 3]> = study.iter().filter(|s| !s.fit_set).map(|s| [s.truth, s.raw, s.corrected]).collect();
    crate::localize::figure4(&val, &tmp.join("fig4.png")).map_err(|e| anyhow::anyhow!("fig4.png: {e}"))?;
    crate::localize::figure5(&val, &tmp.join("fig5.png")).map_err(|e| anyhow::anyhow!("fig5.png: {e}"))?;
    staged.commit(Commit::Replace)?;
    Ok(())
}

/// The fitted error model as the `[env.perception]` table a training config takes.
fn noise_model_toml(e: &ErrorModel) -> String {
    #[derive(Serialize)]
    struct Env {
        perception: PerceptionConfig,
    }
    #[derive(Serialize)]
    struct File {
        env: Env,
    }
    let table =
        toml::to_string(&File { env: Env { perception: PerceptionConfig::from_error_model(e) } }).expect("a perception config serializes");
    format!("# Fitted by `beltgrasp calibrate` from the corrected validation errors (bias = prediction - truth).\n{table}")
}

/// A length in millimetres to three significant digits ("36.5 mm", "0.00140 mm").
fn mm(m: f64) -> String {
    let v = m * 1e3;
    if v == 0.0 || !v.is_finite() {
        return format!("{v} mm");
    }
    let decimals = (2 - v.abs().log10().floor() as i32).clamp(0, 9) as usize;
    format!("{v:.decimals$} mm")
}

fn table1(r: &CalibrationReport) -> String {
    let mut s = String::from(
        "# Localization after bias correction, validation set (PAPER.md Table 1 layout)\n\n\
         bias = prediction - truth, metres.\n\n\
         | axis | bias (ours) | std (ours) | bias (paper) | std (paper) | raw bias (ours) | raw std (ours) |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for (k, axis) in ["X", "Y", "Z"].iter().enumerate() {
        let (c, w) = (&r.validation_corrected[k], &r.validation_raw[k]);
        s += &format!(
            "| {axis} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} |\n",
            c.mean_m, c.std_m, PAPER_TABLE1[k].0, PAPER_TABLE1[k].1, w.mean_m, w.std_m
        );
    }
    s += &format!(
        "\nMethod: {:?}. PAPER.md's box-median localization on the same frames: raw {} -> corrected {}.\n",
        r.method,
        mm(r.box_median.rmse_raw_m),
        mm(r.box_median.rmse_corrected_m)
    );
    s += &format!(
        "\nEuclidean RMSE, validation (N = {}): raw {} -> corrected {} (paper: {} -> {}).\n\
         Hand-eye: {} marker views, fit RMS {}, camera pose error {} / {:.3} deg.\n",
        r.instances - r.fit_instances,
        mm(r.rmse_raw_m),
        mm(r.rmse_corrected_m),
        mm(PAPER_RMSE_RAW_M),
        mm(PAPER_RMSE_CORRECTED_M),
        r.hand_eye.poses_used,
        mm(r.hand_eye.fit_rms_m),
        mm(r.hand_eye.translation_error_m),
        r.hand_eye.rotation_error_deg
    );
    if let Some(y) = &r.carton_yaw {
        s += &format!(
            "Cartons at random yaw (N = {}): yaw error (mod 180 deg) mean {:.2} deg, 90th percentile {:.2} deg; centre RMSE {} uncorrected.\n",
            y.instances,
            y.mean_abs_yaw_error_deg,
            y.p90_abs_yaw_error_deg,
            mm(y.position_rmse_m)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::{mm, CalibrateOptions, CalibrateOptionsError, Method};
    use std::path::Path;

    fn options<'a>(out: &'a Path, instances: usize, fit: usize, poses: usize, on_frame: &'a dyn Fn()) -> CalibrateOptions<'a> {
        CalibrateOptions {
            out,
            detector: Path::new("detector.torchscript"),
            instances,
            fit,
            poses,
            method: Method::SurfaceFit,
            yaw_instances: 0,
            seed: 0,
            overwrite: false,
            on_frame,
        }
    }

    #[test]
    fn options_that_cannot_run_are_refused_in_the_apps_own_terms() {
        let free = std::env::temp_dir().join(format!("beltgrasp-calibrate-check-{}", std::process::id()));
        let on_frame = || {};
        let check = |out: &Path, instances, fit, poses| options(out, instances, fit, poses, &on_frame).check();
        assert_eq!(check(&free, 200, 100, 40), Ok(()));
        assert_eq!(check(&free, 10, 10, 40), Err(CalibrateOptionsError::StudySize { instances: 10, fit: 10 }));
        assert_eq!(check(&free, 7, 4, 40), Err(CalibrateOptionsError::StudySize { instances: 7, fit: 4 }));
        assert_eq!(check(&free, 200, 3, 40), Err(CalibrateOptionsError::StudySize { instances: 200, fit: 3 }));
        assert_eq!(check(&free, 200, 100, 3), Err(CalibrateOptionsError::TooFewPoses(3)));
        let there = std::env::temp_dir();
        let e = check(&there, 200, 100, 40).unwrap_err();
        assert_eq!(e, CalibrateOptionsError::OutExists(there.clone()));
        assert!(!e.to_string().contains("--"), "{e}");
        let mut replace = options(&there, 200, 100, 40, &on_frame);
        replace.overwrite = true;
        assert_eq!(replace.check(), Ok(()));
    }

    #[test]
    fn lengths_print_in_millimetres_to_three_digits() {
        assert_eq!(mm(0.0365), "36.5 mm");
        assert_eq!(mm(0.00021), "0.210 mm");
        assert_eq!(mm(1.4e-6), "0.00140 mm");
        assert_eq!(mm(0.0056), "5.60 mm");
        assert_eq!(mm(0.0), "0 mm");
    }
}
