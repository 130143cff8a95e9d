//! The full perception pipeline in the loop (PAPER.md steps 2-5), a
//! perception model of the env (`env::Perception`): at the camera's rate the
//! cell is rendered, the detector finds the object, localization and the
//! calibrated camera pose give its point in the robot frame, the bias
//! regression corrects it, and the policy is told what was seen (class id,
//! grasp point, yaw), held between frames and while the object is not
//! detected. No simulator truth reaches the policy; the truth is read only
//! for the error statistics.
//!
//! The pipeline estimates the object's footprint centre at its centre of
//! mass's height (what `calibrate` fits); the grasp point follows from the
//! detected class's nominal shape as the task defines it (`grasp_point`).
//! Before the first detection the observation holds a prior: the belt's
//! centre line at the spawn position (no truth reaches the policy).
//!
//! The frames get the D435i-like depth noise exactly when the calibration
//! was made with it (`Calibration::depth_noise`).
//!
//! Latency: a frame's result reaches the policy `latency_s` after the frame
//! was taken (the pipeline's processing time; frames are taken at the
//! camera's rate all the same, several in flight).
//!
//! With a track (`track`: the belt's constant-velocity line
//! fitted robustly over the last second of located points), the policy sees
//! the track's prediction for the current step, not the held point: it
//! makes up for the latency and carries the object through missed frames
//! and full occlusion.
//!
//! Occlusion: an optional camera-facing plate, drawn only (no physics),
//! follows the object on the camera's side; its height is set on each
//! episode's first frame so that the asked share of the object's pixels is
//! hidden (measured with the segmentation, by bisection).
use std::any::Any;
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use nalgebra::{Point3, Vector3};
use rand_chacha::ChaCha8Rng;

use super::options::PipelineOptions;
use super::stats::PipelineStats;
use super::tally::Tally;
use crate::detect::{Detection, Detector, DetectorError};
use crate::env::EnvError;
use crate::env::{FrameClock, Percept, Perception, SeenSpeed};
use crate::localize::{Calibration, Localizer, Plan};
use crate::physics::{BodyHandle, ColliderRef};
use crate::render::box_mesh;
use crate::render::BoxUv;
use crate::render::RenderError;
use crate::render::{cell_scene, Frame, RenderConfig, Renderer, RobotVisuals};
use crate::render::{DrawSpec, Material, PoseSource};
use crate::robot::Panda;
use crate::scene::SceneError;
use crate::scene::DETECTOR_LABELS;
use crate::scene::{belt_to_world, BELT_TOP_Z_M};
use crate::scene::{Cell, ObjectKind, ObjectSpec};
use crate::task::grasp_point;
use crate::task::PickPlaceParams;
use crate::track::Track;

/// What can go wrong between a frame and a percept.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Detector(#[from] DetectorError),
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Physics(#[from] crate::physics::PhysicsError),
    #[error(transparent)]
    Robot(#[from] crate::robot::RobotError),
    /// The pipeline's pieces do not fit together (a calibration for another
    /// camera, an occlusion out of range).
    #[error("{0}")]
    Setup(String),
}

pub struct CameraPipeline {
    renderer: Renderer,
    visuals: RobotVisuals,
    detector: Detector,
    localizer: Localizer,
    calibration: Calibration,
    pick: PickPlaceParams,
    grasp_link: usize,
    frame: Frame,
    clock: FrameClock,
    /// `reset` was called: the next observation starts an episode.
    new_episode: bool,
    object: Option<BodyHandle>,
    held: Option<(u8, Point3<f64>, f64)>,
    /// Frames processed but not yet seen (latency), oldest first.
    pending: VecDeque<Pending>,
    latency_s: f64,
    hidden_s: Option<(f64, f64)>,
    occlusion: f64,
    track: Option<Track>,
    speed: SeenSpeed,
    detect_every: usize,
    /// The last box localized, its kind, the raw point it gave, when; and
    /// frames since the detector last ran.
    last_box: Option<(Detection, ObjectKind, Point3<f64>, f64)>,
    since_detector: usize,
    /// The detector's confidences summed per class over the episode: one
    /// object rides the belt at a time, so its class is the vote's winner,
    /// not each frame's (a frame's apple seen as a can is localized, and
    /// told the policy, as an apple).
    class_votes: [f32; DETECTOR_LABELS.len()],
    plate_height_m: f64,
    depth_noise: crate::render::DepthNoise,
    noise_rng: rand_chacha::ChaCha8Rng,
    pub stats: PipelineStats,
    /// The running sums behind `stats`' means.
    tally: Tally,
}

/// A frame's result on its way to the policy.
#[derive(Debug, Clone, Copy)]
struct Pending {
    /// When the frame was taken, and when its result is seen.
    taken_s: f64,
    seen_s: f64,
    /// Kind, grasp point and yaw located, if the object was.
    located: Option<(ObjectKind, Point3<f64>, f64)>,
}

fn kind_of_label(class: usize) -> Option<ObjectKind> {
    let label = DETECTOR_LABELS.get(class)?;
    ObjectKind::ALL.into_iter().find(|k| k.label() == *label)
}

/// The class with the most summed confidence; `current` (this frame's) on a
/// tie, and when it is no class the detector knows.
fn voted_class(votes: &[f32], current: usize) -> usize {
    if current >= votes.len() {
        return current;
    }
    (0..votes.len()).fold(current, |a, c| if votes[c] > votes[a] { c } else { a })
}

/// The grasp point of an object of `kind` (nominal shape) whose footprint
/// centre at its centre of mass's height is `center`.
fn grasp_point_of(kind: ObjectKind, center: &Point3<f64>, pick: &PickPlaceParams) -> Point3<f64> {
    let top_above_center = ObjectSpec::nominal(kind).shape.bottom_offset_m();
    Point3::new(center.x, center.y, pick.grasp_z(kind, center.z + top_above_center))
}

/// The apple (`scene::apple_hull`: a 12-sided hull of an ellipsoid of semi-axes 23, 23 and
/// 40.5 mm, cut flat 34.5 mm below its centre) is 21-23 mm in radius, 22 on average, within
/// 12 mm of its equator, 34.5 mm above the belt: the band its circle is fitted in, and that radius.
const APPLE_EQUATOR_BAND_M: (f64, f64) = (0.0225, 0.0465);
const APPLE_EQUATOR_RADIUS_M: f64 = 0.022;

impl CameraPipeline {
    /// The last box localized (detected, or carried along the track), in
    /// the pipeline's frame's pixels, and that frame's size.
    pub fn last_box(&self) -> Option<(Detection, (u32, u32))> {
        self.last_box.map(|(det, ..)| (det, (self.frame.width, self.frame.height)))
    }

    /// The pipeline of the `render` camera.
    pub fn new(
        render: &RenderConfig,
        panda: &Panda,
        calibration: Calibration,
        detector: Detector,
        pick: PickPlaceParams,
        options: PipelineOptions,
    ) -> Result<CameraPipeline, PipelineError> {
        let PipelineOptions { occlusion, track, latency_s, hidden_s, detect_every } = options;
        if detect_every == 0 {
            return Err(PipelineError::Setup("detect_every 0: the detector must run on one frame in N >= 1".into()));
        }
        if !(0.0..0.95).contains(&occlusion) {
            return Err(PipelineError::Setup(format!("occlusion {occlusion}: the hidden share must be in [0, 0.95)")));
        }
        if !(0.0..=1.0).contains(&latency_s) {
            return Err(PipelineError::Setup(format!("latency {latency_s} s: must be in [0, 1] s")));
        }
        let camera = render.camera()?;
        if camera.intrinsics != calibration.intrinsics {
            return Err(PipelineError::Setup(format!(
                "the calibration holds for intrinsics {:?}, the [render] camera has {:?}: run `beltgrasp calibrate` for this camera",
                calibration.intrinsics, camera.intrinsics
            )));
        }
        let renderer = Renderer::configured(render)?;
        let visuals = RobotVisuals::load(&panda.model, render.robot_simplify_error_m)?;
        let localizer = calibration.localizer();
        let depth_noise = crate::render::DepthNoise { enabled: calibration.depth_noise, ..render.depth_noise.clone() };
        Ok(CameraPipeline {
            renderer,
            visuals,
            detector,
            localizer,
            calibration,
            pick,
            grasp_link: panda.grasp_link,
            frame: Frame::default(),
            clock: FrameClock::new(render.frame_rate_hz),
            new_episode: true,
            object: None,
            held: None,
            pending: VecDeque::new(),
            latency_s,
            hidden_s,
            occlusion,
            track: track.map(Track::new),
            speed: SeenSpeed::default(),
            detect_every,
            last_box: None,
            since_detector: 0,
            class_votes: [0.0; DETECTOR_LABELS.len()],
            plate_height_m: 0.0,
            depth_noise,
            noise_rng: rand::SeedableRng::seed_from_u64(0xD435),
            tally: Tally::default(),
            stats: PipelineStats { occlusion_asked: occlusion, latency_ms: latency_s * 1e3, ..Default::default() },
        })
    }

    /// The scene to draw: the cell, plus the occluding plate if asked for.
    fn scene(&self, cell: &Cell, plate_height_m: f64) -> Result<crate::render::SceneSpec, PipelineError> {
        let mut spec = cell_scene(cell, &self.visuals)?;
        if self.occlusion > 0.0 {
            if let Some(obj) = cell.object() {
                // A plate 0.16 m wide, 1 cm thick, standing on the belt 6 cm
                // from the object's centre towards the camera (horizontally).
                let cam = self.renderer.camera().position();
                let state_xy = cell.object_state()?.map(|s| s.position).unwrap_or_else(Point3::origin);
                let mut toward = Vector3::new(cam.x - state_xy.x, cam.y - state_xy.y, 0.0);
                toward /= toward.norm().max(1e-9);
                let yaw = toward.y.atan2(toward.x);
                let h = plate_height_m.max(1e-4);
                let local_t = toward * 0.06;
                let rot = nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
                spec.parts.push(DrawSpec {
                    name: "occluder".into(),
                    role: "other",
                    mesh: Arc::new(box_mesh([0.01, 0.16, h], BoxUv::None, [0.25, 0.27, 0.30, 1.0])),
                    texture: None,
                    texture_repeats: false,
                    pose: PoseSource::FollowXy { body: obj.body, z_m: BELT_TOP_Z_M + h / 2.0 },
                    local: nalgebra::Isometry3::from_parts(nalgebra::Translation3::from(local_t), rot),
                    material: Material::MATTE,
                    scroll: None,
                    seg: None,
                });
            }
        }
        Ok(spec)
    }

    /// Object pixels in the current render (segmentation).
    fn object_pixels(&mut self, cell: &Cell, plate_height_m: f64) -> Result<usize, PipelineError> {
        let spec = self.scene(cell, plate_height_m)?;
        self.renderer.set_scene(&spec)?;
        self.renderer.render(&cell.world, cell.conveyor.travel_m(), &mut self.frame)?;
        let Some(obj) = cell.object() else { return Ok(0) };
        let id = crate::render::encode_seg_id(ColliderRef::Body(obj.body))?;
        Ok(self.frame.seg.iter().filter(|s| **s == id).count())
    }

    /// Sets the plate's height for this episode's object by bisection on the hidden share.
    fn fit_occluder(&mut self, cell: &Cell) -> Result<(), PipelineError> {
        let full = self.object_pixels(cell, 0.0)? as f64;
        if full == 0.0 {
            self.plate_height_m = 0.0;
            return Ok(());
        }
        let (mut lo, mut hi) = (0.0, 0.3);
        for _ in 0..12 {
            let mid = 0.5 * (lo + hi);
            let hidden = 1.0 - self.object_pixels(cell, mid)? as f64 / full;
            if hidden < self.occlusion {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        self.plate_height_m = hi;
        let hidden = 1.0 - self.object_pixels(cell, hi)? as f64 / full;
        self.tally.add_occlusion(hidden);
        Ok(())
    }

    /// What the camera sees now: a frame when one is due, the held
    /// detection between frames, the prior before the first one.
    fn see(&mut self, cell: &Cell) -> Result<Percept, PipelineError> {
        let t = cell.time_s();
        let current = cell.object().map(|o| o.body);
        if self.new_episode || current != self.object || t == 0.0 {
            self.new_episode = false;
            self.object = current;
            self.clock.reset();
            self.held = None;
            self.last_box = None;
            self.class_votes = [0.0; DETECTOR_LABELS.len()];
            self.pending.clear();
            self.speed.reset();
            if let Some(track) = &mut self.track {
                track.reset();
            }
            self.tally.add_episode();
            if self.occlusion > 0.0 {
                self.fit_occluder(cell)?;
                self.tally.update_occlusion(&mut self.stats);
            }
            let spec = self.scene(cell, self.plate_height_m)?;
            self.renderer.set_scene(&spec)?;
        }
        // The true grasp point for the error statistics only, read from the
        // cell (the env's truth carries the observation-mode vibration offset,
        // which `capture` adds to what the camera reports).
        let truth = cell.object_state()?.map(|s| grasp_point(&s, &self.pick));
        if self.clock.tick(t) {
            self.capture(cell, truth)?;
        }
        while self.pending.front().is_some_and(|p| p.seen_s <= t + 1e-9) {
            let p = self.pending.pop_front().expect("checked");
            self.take(cell, p);
        }
        let seen = self.held_or_prior(cell);
        if let (Some(truth), true) = (truth, self.held.is_some()) {
            let dv = seen.speed_mps - cell.conveyor.speed_mps();
            self.tally.add_observation(&mut self.stats, dv, (seen.position - truth).norm());
        }
        Ok(seen)
    }

    /// A frame's result reaches the policy: the held point, and the track.
    fn take(&mut self, cell: &Cell, p: Pending) {
        let Some((kind, located, yaw)) = p.located else { return };
        if Some(kind) != cell.object().map(|o| o.spec.kind) {
            self.stats.misclassified += 1;
        }
        if let Some(track) = &mut self.track {
            track.add(p.taken_s, located);
            self.stats.refused_by_track = track.refused_total;
        }
        self.speed.add(p.taken_s, located.y);
        self.held = Some((kind.class_id(), located, yaw));
    }

    /// The held detection (its point the track's prediction for now, with a
    /// track), or before the first one the prior: the belt's centre line at
    /// the spawn position, at can height.
    fn held_or_prior(&self, cell: &Cell) -> Percept {
        let predicted = self.track.as_ref().and_then(|t| t.estimate(cell.time_s()));
        let (class_id, position, yaw_rad) = self.held.map(|(c, p, y)| (c, predicted.unwrap_or(p), y)).unwrap_or_else(|| {
            let along = cell.episode().map(|e| e.along_m).unwrap_or(0.0);
            let c = belt_to_world(along, 0.0, ObjectSpec::nominal(ObjectKind::Can).shape.bottom_offset_m());
            (ObjectKind::Can.class_id(), grasp_point_of(ObjectKind::Can, &c, &self.pick), 0.0)
        });
        Percept { class_id, position, yaw_rad, speed_mps: self.speed.speed_mps(self.track.as_ref()) }
    }

    /// The last box carried to time `t` along the track's motion, when the
    /// detector may skip this frame: the track holds a fit and the detector
    /// ran fewer than `detect_every` frames ago.
    fn carried_box(&self, t: f64) -> Option<(Detection, ObjectKind)> {
        if self.since_detector + 1 >= self.detect_every {
            return None;
        }
        let (det, kind, point, t0) = self.last_box?;
        let track = self.track.as_ref()?;
        let motion = track.estimate(t)? - track.estimate(t0)?;
        Some((self.localizer.moved(&det, &point, &(point + motion))?, kind))
    }

    /// Localizes `det` in the current frame, the depth noise applied first
    /// to exactly the pixels localization reads (each pixel's noise is its
    /// own, so the rest of the frame needs none); the noise's time goes to `noise_ms`.
    fn locate(
        &mut self,
        det: &Detection,
        kind: ObjectKind,
        hand: Option<&nalgebra::Isometry3<f64>>,
        noise_ms: &mut f64,
    ) -> Option<(Detection, ObjectKind, crate::localize::Localization)> {
        let t = Instant::now();
        let (w, h) = (self.frame.width as usize, self.frame.height as usize);
        let k = self.calibration.intrinsics;
        let rect = self.localizer.reads(det);
        crate::render::apply_depth_noise_in(&mut self.frame.depth_m, w, h, rect, &k, &self.depth_noise, &mut self.noise_rng);
        *noise_ms += t.elapsed().as_secs_f64() * 1e3;
        // The can's radius is known (the study cylinders' is not): it holds the fit of a half-hidden can.
        // The apple's sides curve: only the band about its equator has one radius.
        let plan = match (kind, ObjectSpec::nominal(kind).shape) {
            (ObjectKind::Can, crate::scene::ObjectShape::Cylinder { radius_m, .. }) => {
                Plan::Round { radius_m: Some(radius_m), side_band_m: None }
            }
            (ObjectKind::Apple, _) => Plan::Round { radius_m: Some(APPLE_EQUATOR_RADIUS_M), side_band_m: Some(APPLE_EQUATOR_BAND_M) },
            (ObjectKind::Prism, _) => Plan::Triangle,
            (k, _) if k.is_round() => Plan::Round { radius_m: None, side_band_m: None },
            _ => Plan::Rectangle,
        };
        let loc = self.localizer.localize_masked(det, plan, &self.frame.depth_m, hand)?;
        Some((*det, kind, loc))
    }

    fn capture(&mut self, cell: &Cell, truth_grasp: Option<Point3<f64>>) -> Result<(), PipelineError> {
        let t0 = Instant::now();
        let t = cell.time_s();
        let hand = cell.panda.link_frames(&cell.world)?.get(self.grasp_link).copied();
        // A carried box needs only the pixels localization reads; the detector, the whole frame.
        let carried = self.carried_box(t);
        match &carried {
            Some((det, _)) => {
                let rect = self.localizer.reads(det);
                self.renderer.render_region(&cell.world, cell.conveyor.travel_m(), &mut self.frame, rect)?
            }
            None => self.renderer.render(&cell.world, cell.conveyor.travel_m(), &mut self.frame)?,
        }
        let (mut render_ms, mut detector_ms) = (t0.elapsed().as_secs_f64() * 1e3, 0.0);
        let mut found = carried.and_then(|(det, kind)| self.locate(&det, kind, hand.as_ref(), &mut render_ms));
        if found.is_some() {
            self.since_detector += 1;
        } else {
            if carried.is_some() {
                // The carried box's pixels have their noise and the rest is old: a whole new frame.
                let tr = Instant::now();
                self.renderer.render(&cell.world, cell.conveyor.travel_m(), &mut self.frame)?;
                render_ms += tr.elapsed().as_secs_f64() * 1e3;
            }
            let td = Instant::now();
            let dets = self.detector.detect(&self.frame.rgb, self.frame.width, self.frame.height)?;
            detector_ms = td.elapsed().as_secs_f64() * 1e3;
            self.stats.detector_frames += 1;
            self.since_detector = 0;
            found = match dets.first() {
                Some(det) => {
                    if let Some(v) = self.class_votes.get_mut(det.class) {
                        *v += det.confidence;
                    }
                    let class = voted_class(&self.class_votes, det.class);
                    kind_of_label(class).and_then(|kind| self.locate(det, kind, hand.as_ref(), &mut render_ms))
                }
                None => None,
            };
        }
        self.stats.frames += 1;
        let mut localized = None;
        if let Some((det, kind, loc)) = found {
            self.last_box = Some((det, kind, loc.robot_point, t));
            let center = self.calibration.correction.apply(&loc.robot_point);
            // Observation-mode vibration (PAPER.md Table 5's "position
            // error"): what the camera reports shakes, the object does not.
            let p = grasp_point_of(kind, &center, &self.pick) + cell.observation_offset();
            localized = Some((kind, p, loc.yaw_rad));
        }
        let t3 = Instant::now();
        let localize_ms = (t3 - t0).as_secs_f64() * 1e3 - render_ms - detector_ms;
        self.tally.add_frame_times(&mut self.stats, render_ms, detector_ms, localize_ms);
        if let Some((kind, located, yaw)) = localized {
            self.stats.detected += 1;
            if let Some(truth) = truth_grasp {
                self.tally.add_located(&mut self.stats, located - truth);
            }
            // A box looks the same turned by half a turn: its yaw error is taken modulo pi.
            if let (false, Some(state)) = (kind.is_round(), cell.object_state()?) {
                let e = (yaw - state.yaw_rad + std::f64::consts::FRAC_PI_2).rem_euclid(std::f64::consts::PI) - std::f64::consts::FRAC_PI_2;
                self.tally.add_yaw(&mut self.stats, e.abs().to_degrees());
            }
        }
        let taken_s = cell.time_s();
        let hidden = self.hidden_s.is_some_and(|(a, b)| (a..b).contains(&taken_s));
        let located = if hidden { None } else { localized };
        self.pending.push_back(Pending { taken_s, seen_s: taken_s + self.latency_s, located });
        Ok(())
    }
}

impl Perception for CameraPipeline {
    fn reset(&mut self) {
        self.new_episode = true;
    }

    /// No frame is processed for an episode's last observation (nothing acts on it).
    fn observe(&mut self, cell: &Cell, _truth: &Percept, ended: bool, _rng: &mut ChaCha8Rng) -> Result<Percept, EnvError> {
        if ended {
            return Ok(self.held_or_prior(cell));
        }
        self.see(cell).map_err(|e| EnvError::Perception(Box::new(e)))
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_episode_class_is_the_vote_winner_and_a_tie_keeps_the_frame_class() {
        assert_eq!(voted_class(&[0.9, 0.0, 0.0, 0.4, 0.0], 3), 0);
        assert_eq!(voted_class(&[0.5, 0.0, 0.0, 0.5, 0.0], 3), 3);
        assert_eq!(voted_class(&[0.5, 0.0, 0.0, 0.5, 0.0], 0), 0);
        assert_eq!(voted_class(&[0.0; 5], 9), 9, "an unknown class stays itself (and is refused by kind_of_label)");
    }

    #[test]
    fn labels_map_to_kinds_and_the_grasp_point_sits_below_the_top() {
        assert_eq!(kind_of_label(3), Some(ObjectKind::Can));
        assert_eq!(kind_of_label(2), Some(ObjectKind::Cylinder));
        assert_eq!(kind_of_label(9), None);
        let pick = PickPlaceParams::default();
        let h = match ObjectSpec::nominal(ObjectKind::Can).shape {
            crate::scene::ObjectShape::Cylinder { height_m, .. } => height_m,
            _ => unreachable!(),
        };
        let c = Point3::new(0.5, 0.1, BELT_TOP_Z_M + h / 2.0);
        let g = grasp_point_of(ObjectKind::Can, &c, &pick);
        assert!((g.z - (BELT_TOP_Z_M + h - pick.grasp_below_top_m)).abs() < 1e-12);
        assert_eq!((g.x, g.y), (0.5, 0.1));
    }
}
