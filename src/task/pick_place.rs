//! The scripted part of the cycle (PAPER.md Pipeline step 7), classical
//! control: once the gripper is within the pre-grasp zone of the object,
//! keep tracking it while the fingers close, lift vertically by a fixed
//! distance, carry it by IK through interpolated waypoints to the bin of its
//! class, open, and judge the outcome. A scripted approach (hover over the
//! object, descend onto it) is included for tests, demos and as the
//! baseline the learned policy is judged against.
//!
//! The controller commands the arm with POSITION_CONTROL targets from
//! damped-least-squares IK every physics step, with the IK solution's rate
//! as the target velocity (so a moving target is tracked without lag).
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::robot::IkParams;
use crate::robot::Panda;
use crate::robot::FINGERS_OPEN_M;
use crate::robot::{classify, Collision};
use crate::scene::BELT_TOP_Z_M;
use crate::scene::BIN_WALL_HEIGHT_M;
use crate::scene::{Cell, ObjectKind, ObjectState, SceneError};
use crate::util::{FieldError, Validate};

/// Settings of the scripted cycle. Every length in m, time in s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PickPlaceParams {
    /// Pre-grasp zone radius (PAPER.md: 0.03).
    pub zone_m: f64,
    /// Height of the hover point above the grasp point during the approach.
    pub hover_m: f64,
    /// Horizontal error below which the scripted approach starts descending.
    pub align_tolerance_m: f64,
    /// Fastest speed of the commanded gripper point (m/s), relative to the object.
    pub max_speed_mps: f64,
    /// Descent speed onto the object (m/s).
    pub descend_speed_mps: f64,
    /// Grasp point below the object's top (m), kept above the belt by `min_clearance_m`.
    pub grasp_below_top_m: f64,
    /// Per-object grasp depths that replace `grasp_below_top_m` for their object.
    pub grasp_below_top_for: GraspDepths,
    pub min_clearance_m: f64,
    /// Finger force limit (N per finger; the URDF's effort limit is 20).
    pub close_force_n: f64,
    /// Time the fingers get to close while tracking the object.
    pub close_time_s: f64,
    /// Vertical lift and its duration.
    pub lift_m: f64,
    pub lift_time_s: f64,
    /// Height of the carry waypoint, its duration, and the final descent into the bin.
    pub carry_height_m: f64,
    pub carry_time_s: f64,
    pub lower_time_s: f64,
    /// Clearance of the object's bottom above the bin's walls at release.
    pub release_clearance_m: f64,
    pub release_time_s: f64,
    pub settle_time_s: f64,
    /// Approach phases give up after this long.
    pub approach_timeout_s: f64,
    /// The fingers close only with the gripper pointing down within this
    /// (deg). A learned approach that enters the zone more tilted hands over
    /// to the scripted approach first: up to the hover point, turned down,
    /// then the descent (PAPER.md is silent on the gripper's orientation).
    pub max_grasp_tilt_deg: f64,
    /// The scripted approach (from the start or after a retreat) descends
    /// onto an object that is not round, and closes the fingers on it, only
    /// with the gripper's yaw within this of the object's (deg): a wrist
    /// still turning strikes the object with a finger.
    pub max_grasp_yaw_error_deg: f64,
    /// Fastest turn of the commanded gripper orientation (rad/s).
    pub max_turn_rate_rad_s: f64,
    /// How far a too-tilted gripper backs out along its axis before it turns
    /// down and re-approaches.
    pub retreat_m: f64,
}

impl Default for PickPlaceParams {
    fn default() -> Self {
        PickPlaceParams {
            zone_m: 0.03,
            hover_m: 0.08,
            align_tolerance_m: 0.008,
            max_speed_mps: 0.6,
            descend_speed_mps: 0.25,
            grasp_below_top_m: 0.035,
            grasp_below_top_for: GraspDepths::default(),
            min_clearance_m: 0.022,
            close_force_n: 20.0,
            close_time_s: 0.35,
            lift_m: 0.15,
            lift_time_s: 0.5,
            carry_height_m: 0.32,
            carry_time_s: 1.6,
            lower_time_s: 0.5,
            release_clearance_m: 0.02,
            release_time_s: 0.4,
            settle_time_s: 0.8,
            approach_timeout_s: 8.0,
            max_grasp_tilt_deg: 15.0,
            max_grasp_yaw_error_deg: 5.0,
            max_turn_rate_rad_s: 3.0,
            retreat_m: 0.05,
        }
    }
}

impl Validate for PickPlaceParams {
    const SECTION: &'static str = "pick_place";

    /// Every length, time, force and rate must be finite and positive
    /// (clearances may be zero); the tilt is an angle in (0, 90].
    fn validate(&self) -> Result<(), FieldError> {
        let positive = [
            ("zone_m", self.zone_m),
            ("hover_m", self.hover_m),
            ("align_tolerance_m", self.align_tolerance_m),
            ("max_speed_mps", self.max_speed_mps),
            ("descend_speed_mps", self.descend_speed_mps),
            ("close_force_n", self.close_force_n),
            ("close_time_s", self.close_time_s),
            ("lift_m", self.lift_m),
            ("lift_time_s", self.lift_time_s),
            ("carry_height_m", self.carry_height_m),
            ("carry_time_s", self.carry_time_s),
            ("lower_time_s", self.lower_time_s),
            ("release_time_s", self.release_time_s),
            ("settle_time_s", self.settle_time_s),
            ("approach_timeout_s", self.approach_timeout_s),
            ("max_turn_rate_rad_s", self.max_turn_rate_rad_s),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(PickPlaceParams::invalid(field, format!("{v} must be a positive number")));
            }
        }
        let non_negative = [
            ("grasp_below_top_m", self.grasp_below_top_m),
            ("min_clearance_m", self.min_clearance_m),
            ("release_clearance_m", self.release_clearance_m),
            ("retreat_m", self.retreat_m),
        ];
        for (field, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PickPlaceParams::invalid(field, format!("{v} must be zero or more")));
            }
        }
        for kind in ObjectKind::ALL {
            if let Some(v) = self.grasp_below_top_for.get(kind).filter(|v| !(v.is_finite() && *v >= 0.0)) {
                let field = format!("grasp_below_top_for.{}", kind.name());
                return Err(PickPlaceParams::invalid(field, format!("{v} must be zero or more")));
            }
        }
        let angles = [("max_grasp_tilt_deg", self.max_grasp_tilt_deg), ("max_grasp_yaw_error_deg", self.max_grasp_yaw_error_deg)];
        for (field, v) in angles {
            if !(v > 0.0 && v <= 90.0) {
                return Err(PickPlaceParams::invalid(field, format!("{v} is not in (0, 90]")));
            }
        }
        Ok(())
    }
}

/// Grasp depths below the top (m) of the objects that have their own
/// (`[pick_place.grasp_below_top_for]`, for example `prism = 0.05`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GraspDepths {
    pub can: Option<f64>,
    pub carton: Option<f64>,
    pub apple: Option<f64>,
    pub prism: Option<f64>,
    pub cylinder: Option<f64>,
}

impl GraspDepths {
    pub fn get(&self, kind: ObjectKind) -> Option<f64> {
        match kind {
            ObjectKind::Can => self.can,
            ObjectKind::Carton => self.carton,
            ObjectKind::Apple => self.apple,
            ObjectKind::Prism => self.prism,
            ObjectKind::Cylinder => self.cylinder,
        }
    }
}

impl PickPlaceParams {
    /// The grasp point's depth below the top of an object of `kind`.
    pub fn grasp_below_top(&self, kind: ObjectKind) -> f64 {
        self.grasp_below_top_for.get(kind).unwrap_or(self.grasp_below_top_m)
    }

    /// The grasp point's height for an object of `kind` whose top is at
    /// `top_z_m`: its depth below the top, never closer to the belt than
    /// `min_clearance_m`.
    pub fn grasp_z(&self, kind: ObjectKind, top_z_m: f64) -> f64 {
        (top_z_m - self.grasp_below_top(kind)).max(BELT_TOP_Z_M + self.min_clearance_m)
    }
}

/// Phases of the cycle, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// After a learned approach that entered the zone too tilted to grasp:
    /// back out along the gripper's own axis, orientation held.
    Retreat,
    /// Scripted approach: follow a hover point over the object.
    Approach,
    /// Scripted approach: descend onto the grasp point.
    Descend,
    /// In the zone: track the object while the fingers close.
    Grasp,
    Lift,
    Carry,
    Lower,
    Release,
    Settle,
}

impl Phase {
    /// From the lift on the object is held: until then collisions end the
    /// cycle and a lost object is a miss.
    pub fn holds(self) -> bool {
        !matches!(self, Phase::Retreat | Phase::Approach | Phase::Descend | Phase::Grasp)
    }

    pub fn name(self) -> &'static str {
        match self {
            Phase::Retreat => "retreat",
            Phase::Approach => "approach",
            Phase::Descend => "descend",
            Phase::Grasp => "grasp",
            Phase::Lift => "lift",
            Phase::Carry => "carry",
            Phase::Lower => "lower",
            Phase::Release => "release",
            Phase::Settle => "settle",
        }
    }
}

/// How a cycle ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The object lies in the bin of its class.
    Placed,
    /// It was lifted but did not end in its bin.
    Dropped,
    /// It was never lifted (collision, empty grasp, lost object, time-out).
    Missed,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Placed => "placed",
            Outcome::Dropped => "dropped",
            Outcome::Missed => "missed",
        }
    }
}

/// Why a cycle missed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MissReason {
    Collision(Collision),
    NotLifted,
    ObjectLost,
    Timeout,
}

/// A phase change, for progress output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhaseEvent {
    pub phase: Phase,
    pub time_s: f64,
}

/// The result of one cycle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CycleReport {
    pub outcome: Outcome,
    pub miss_reason: Option<MissReason>,
    /// Phase changes with their simulated time.
    pub phases: Vec<PhaseEvent>,
    /// Simulated time when the gripper entered the zone (s).
    pub reached_s: Option<f64>,
    pub duration_s: f64,
}

/// The scripted controller. Call [`PickPlace::control`] before each step.
pub struct PickPlace {
    params: PickPlaceParams,
    ik: IkParams,
    phase: Phase,
    phase_start_s: f64,
    phases: Vec<PhaseEvent>,
    /// Last commanded gripper point and orientation (turning towards
    /// "down with `yaw`" at most `max_turn_rate_rad_s`), and the arm solution.
    point: Point3<f64>,
    yaw: f64,
    rotation: UnitQuaternion<f64>,
    q_des: [f64; 7],
    reached_s: Option<f64>,
    /// Set when the grasp closes: grasp point height above the object's bottom.
    hold_offset_m: f64,
    object_z_at_grasp: f64,
    carry_from: Point3<f64>,
    /// Where the retreat ends, relative to the moving grasp point.
    retreat_offset: Vector3<f64>,
    done: Option<(Outcome, Option<MissReason>)>,
}

/// What [`PickPlace::control`] reads once at the start of a step.
struct StepInput {
    t_s: f64,
    dt_s: f64,
    /// Time since the current phase began (s).
    in_phase_s: f64,
    /// The grasp frame now, and its origin.
    grasp: Isometry3<f64>,
    gripper: Point3<f64>,
    state: Option<ObjectState>,
}

/// What a phase asks for after its step: the finger opening to command
/// (m), or nothing, the cycle having ended.
enum PhaseStep {
    Command { fingers_m: f64 },
    Finished,
}

/// Yaw of the gripper (rad) from a grasp-target orientation: the angle of its
/// x axis in the world's xy plane. Pointing down, the fingers close along its y.
pub fn gripper_yaw(rotation: &UnitQuaternion<f64>) -> f64 {
    let x = rotation * Vector3::x();
    x.y.atan2(x.x)
}

/// Angle between a gripper orientation's approach axis (its z) and straight down (deg).
pub fn tilt_deg(rotation: &UnitQuaternion<f64>) -> f64 {
    (-(rotation * Vector3::z()).z).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Gripper orientation pointing down with a yaw: Rz(yaw) * Rx(pi).
pub fn down_with_yaw(yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(0.0, 0.0, yaw) * UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0)
}

/// The yaw equal to `target` modulo pi (the gripper is symmetric) closest to `current`.
pub fn nearest_symmetric_yaw(target: f64, current: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let mut y = target;
    while y - current > pi / 2.0 {
        y -= pi;
    }
    while y - current < -pi / 2.0 {
        y += pi;
    }
    y
}

/// Angle between the gripper's yaw and the object's, modulo a half turn
/// (the gripper is symmetric), in degrees within [0, 90].
pub fn yaw_error_deg(gripper_yaw: f64, object_yaw: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let d = (gripper_yaw - object_yaw).rem_euclid(pi);
    d.min(pi - d).to_degrees()
}

/// Whether a gripper at `gripper_yaw` is turned to within `max_deg` of an
/// object of `kind` at `object_yaw` (rad); a round object's yaw does not matter.
fn turned_to(gripper_yaw: f64, object_yaw: f64, kind: ObjectKind, max_deg: f64) -> bool {
    kind.is_round() || yaw_error_deg(gripper_yaw, object_yaw) <= max_deg
}

/// The grasp point of an object: its footprint's centre in xy, a little
/// below its top in z, never closer to the belt than `min_clearance_m`. This
/// is the task's target point (PAPER.md: "the target").
pub fn grasp_point(s: &ObjectState, p: &PickPlaceParams) -> Point3<f64> {
    Point3::new(s.grasp_center.x, s.grasp_center.y, p.grasp_z(s.kind, s.top_z_m))
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl PickPlace {
    /// A controller starting with the scripted approach from the current arm pose.
    pub fn with_approach(params: PickPlaceParams, panda: &Panda, cell: &mut Cell) -> Result<PickPlace, SceneError> {
        PickPlace::starting_at(params, panda, cell, Phase::Approach)
    }

    /// A controller taking over in the zone (after a learned approach): it
    /// grasps from there, or, with the gripper tilted more than
    /// `max_grasp_tilt_deg` or (a carton, a prism) turned more than
    /// `max_grasp_yaw_error_deg` from the object's yaw, backs out along the
    /// gripper's axis and re-approaches from the hover point first.
    pub fn from_zone(params: PickPlaceParams, panda: &Panda, cell: &mut Cell) -> Result<PickPlace, SceneError> {
        let q = cell.panda.arm_q(&cell.world)?;
        let grasp = panda.grasp_pose(&cell.panda.base_pose, &q);
        let s = cell.object_state()?.ok_or(SceneError::NoObject)?;
        let upright = tilt_deg(&grasp.rotation) <= params.max_grasp_tilt_deg;
        let turned = turned_to(gripper_yaw(&grasp.rotation), s.yaw_rad, s.kind, params.max_grasp_yaw_error_deg);
        let phase = if upright && turned { Phase::Grasp } else { Phase::Retreat };
        let mut pp = PickPlace::starting_at(params, panda, cell, phase)?;
        pp.reached_s = Some(cell.time_s());
        if phase == Phase::Retreat {
            pp.retreat_offset =
                Point3::from(grasp.translation.vector) - grasp_point(&s, &params) - grasp.rotation * Vector3::z() * params.retreat_m;
        }
        Ok(pp)
    }

    fn starting_at(params: PickPlaceParams, panda: &Panda, cell: &mut Cell, phase: Phase) -> Result<PickPlace, SceneError> {
        let q = cell.panda.arm_q(&cell.world)?;
        let grasp = panda.grasp_pose(&cell.panda.base_pose, &q);
        let t = cell.time_s();
        let mut pp = PickPlace {
            params,
            ik: IkParams { max_iterations: 30, position_tolerance_m: 2e-5, orientation_tolerance_rad: 2e-4, ..IkParams::default() },
            phase,
            phase_start_s: t,
            phases: vec![PhaseEvent { phase, time_s: t }],
            point: Point3::from(grasp.translation.vector),
            yaw: gripper_yaw(&grasp.rotation),
            rotation: grasp.rotation,
            q_des: q,
            reached_s: if phase == Phase::Grasp { Some(t) } else { None },
            hold_offset_m: 0.0,
            object_z_at_grasp: 0.0,
            carry_from: Point3::origin(),
            retreat_offset: Vector3::zeros(),
            done: None,
        };
        if phase == Phase::Grasp {
            pp.begin_grasp(cell)?;
        }
        Ok(pp)
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The grasp point of the object (see [`grasp_point`]).
    pub fn grasp_point(&self, s: &ObjectState) -> Point3<f64> {
        grasp_point(s, &self.params)
    }

    fn set_phase(&mut self, phase: Phase, t: f64) {
        self.phase = phase;
        self.phase_start_s = t;
        self.phases.push(PhaseEvent { phase, time_s: t });
    }

    fn begin_grasp(&mut self, cell: &Cell) -> Result<(), SceneError> {
        let s = cell.object_state()?.ok_or(SceneError::NoObject)?;
        self.object_z_at_grasp = s.position.z;
        let bottom = s.position.z - cell.object().map(|o| o.spec.shape.bottom_offset_m()).unwrap_or(0.0);
        self.hold_offset_m = self.grasp_point(&s).z - bottom;
        Ok(())
    }

    fn finish(&mut self, outcome: Outcome, reason: Option<MissReason>) {
        if self.done.is_none() {
            self.done = Some((outcome, reason));
        }
    }

    /// Moves the commanded point towards `goal` (moving with `goal_velocity`)
    /// at most `max_speed_mps` faster than the goal.
    fn steer(&mut self, goal: Point3<f64>, goal_velocity: Vector3<f64>, dt: f64, max_speed: f64) {
        let carried = self.point + goal_velocity * dt;
        let err = goal - carried;
        let step = max_speed * dt;
        self.point = if err.norm() > step { carried + err * (step / err.norm()) } else { goal };
    }

    /// Sets the arm and finger commands for the next step. Returns the report
    /// once the cycle is over.
    pub fn control(&mut self, panda: &Panda, cell: &mut Cell) -> Result<Option<CycleReport>, SceneError> {
        if let Some((outcome, miss_reason)) = self.done {
            return Ok(Some(CycleReport {
                outcome,
                miss_reason,
                phases: self.phases.clone(),
                reached_s: self.reached_s,
                duration_s: cell.time_s() - self.phases[0].time_s,
            }));
        }
        let now = self.read(panda, cell)?;
        if self.ended_before_hold(cell, &now)? {
            return self.control(panda, cell);
        }
        let step = match self.phase {
            Phase::Retreat | Phase::Approach | Phase::Descend | Phase::Grasp => self.reach(cell, &now)?,
            Phase::Lift | Phase::Carry | Phase::Lower => self.lift_and_carry(cell, &now)?,
            Phase::Release | Phase::Settle => self.release_and_settle(cell, &now)?,
        };
        match step {
            PhaseStep::Command { fingers_m } => {
                self.command(panda, cell, fingers_m)?;
                Ok(None)
            }
            PhaseStep::Finished => self.control(panda, cell),
        }
    }

    /// The clock, the gripper and the object at the start of a step.
    fn read(&self, panda: &Panda, cell: &mut Cell) -> Result<StepInput, SceneError> {
        let t_s = cell.time_s();
        let dt_s = cell.world.dt_s();
        let in_phase_s = t_s - self.phase_start_s;
        let q_now = cell.panda.arm_q(&cell.world)?;
        let grasp = panda.grasp_pose(&cell.panda.base_pose, &q_now);
        let gripper = Point3::from(grasp.translation.vector);
        let state = cell.object_state()?;
        Ok(StepInput { t_s, dt_s, in_phase_s, grasp, gripper, state })
    }

    /// Until the object is held, a collision or a lost object ends the
    /// cycle as a miss; true when it did.
    fn ended_before_hold(&mut self, cell: &mut Cell, now: &StepInput) -> Result<bool, SceneError> {
        let p = self.params;
        if !self.phase.holds() && cell.time_s() > 0.0 {
            let mut contacts = Vec::new();
            cell.contacts(&mut contacts)?;
            let in_zone = now.state.map(|s| (now.gripper - self.grasp_point(&s)).norm() < p.zone_m).unwrap_or(false);
            let allowed = in_zone || matches!(self.phase, Phase::Retreat | Phase::Grasp);
            if let Some(c) = classify(&contacts, |r| cell.role_of(r), allowed) {
                self.finish(Outcome::Missed, Some(MissReason::Collision(c)));
                return Ok(true);
            }
        }
        if !self.phase.holds() && cell.object_lost()? {
            self.finish(Outcome::Missed, Some(MissReason::ObjectLost));
            return Ok(true);
        }
        Ok(false)
    }

    /// Retreat, approach, descend and grasp: the phases that steer to the
    /// moving object, until the fingers have closed on it.
    fn reach(&mut self, cell: &Cell, now: &StepInput) -> Result<PhaseStep, SceneError> {
        let (t, dt, in_phase, gripper, p) = (now.t_s, now.dt_s, now.in_phase_s, now.gripper, self.params);
        let mut fingers = FINGERS_OPEN_M;
        match self.phase {
            Phase::Retreat => {
                let s = now.state.ok_or(SceneError::NoObject)?;
                let goal = self.grasp_point(&s) + self.retreat_offset;
                self.steer(goal, s.velocity_mps, dt, p.descend_speed_mps);
                let done = (gripper - goal).norm() < 0.005 || in_phase > p.retreat_m / p.descend_speed_mps + 0.2;
                if done {
                    self.set_phase(Phase::Approach, t);
                }
            }
            Phase::Approach | Phase::Descend => {
                let s = now.state.ok_or(SceneError::NoObject)?;
                if in_phase > p.approach_timeout_s {
                    self.finish(Outcome::Missed, Some(MissReason::Timeout));
                    return Ok(PhaseStep::Finished);
                }
                let target = self.grasp_point(&s);
                if !s.kind.is_round() {
                    self.yaw = nearest_symmetric_yaw(s.yaw_rad, self.yaw);
                }
                let turned = turned_to(gripper_yaw(&now.grasp.rotation), self.yaw, s.kind, p.max_grasp_yaw_error_deg);
                if self.phase == Phase::Approach {
                    let hover = target + Vector3::new(0.0, 0.0, p.hover_m);
                    self.steer(hover, s.velocity_mps, dt, p.max_speed_mps);
                    let horizontal = Vector3::new(gripper.x - target.x, gripper.y - target.y, 0.0).norm();
                    if horizontal < p.align_tolerance_m && (gripper.z - hover.z).abs() < 0.02 && turned {
                        self.set_phase(Phase::Descend, t);
                    }
                } else {
                    self.steer(target, s.velocity_mps, dt, p.descend_speed_mps);
                }
                if (gripper - target).norm() < p.zone_m && tilt_deg(&now.grasp.rotation) <= p.max_grasp_tilt_deg && turned {
                    self.reached_s.get_or_insert(t);
                    self.set_phase(Phase::Grasp, t);
                    self.begin_grasp(cell)?;
                }
            }
            _ => {
                // Grasp: follow the grasp point while the fingers close.
                let s = now.state.ok_or(SceneError::NoObject)?;
                self.steer(self.grasp_point(&s), s.velocity_mps, dt, p.max_speed_mps);
                fingers = 0.0;
                if in_phase >= p.close_time_s {
                    self.carry_from = self.point;
                    self.set_phase(Phase::Lift, t);
                }
            }
        }
        Ok(PhaseStep::Command { fingers_m: fingers })
    }

    /// Lift, carry and lower, fingers closed: up from the grasp, around the
    /// base to above the bin, down to the release height.
    fn lift_and_carry(&mut self, cell: &Cell, now: &StepInput) -> Result<PhaseStep, SceneError> {
        let (t, in_phase, p) = (now.t_s, now.in_phase_s, self.params);
        if self.phase == Phase::Lift {
            let a = smoothstep(in_phase / p.lift_time_s);
            self.point = self.carry_from + Vector3::new(0.0, 0.0, p.lift_m * a);
            if in_phase >= p.lift_time_s {
                let lifted = now.state.map(|s| s.position.z - self.object_z_at_grasp).unwrap_or(0.0);
                if lifted < 0.5 * p.lift_m {
                    // Keep the fingers closed: nothing is held, nothing to place.
                    self.finish(Outcome::Missed, Some(MissReason::NotLifted));
                    return Ok(PhaseStep::Finished);
                }
                self.carry_from = self.point;
                self.set_phase(Phase::Carry, t);
            }
            return Ok(PhaseStep::Command { fingers_m: 0.0 });
        }
        let kind = cell.object().map(|o| o.spec.kind).ok_or(SceneError::NoObject)?;
        let bin = cell.bin_for(kind).center;
        let above_bin_z = p.carry_height_m.max(self.carry_from.z);
        let release_z = BIN_WALL_HEIGHT_M + p.release_clearance_m + self.hold_offset_m;
        if self.phase == Phase::Carry {
            // Interpolate around the base (angle, radius, height) so
            // the path never crosses the robot's own column.
            let a = smoothstep(in_phase / p.carry_time_s);
            let (r0, th0) = (self.carry_from.coords.xy().norm(), self.carry_from.y.atan2(self.carry_from.x));
            let (r1, th1) = (bin.coords.xy().norm(), bin.y.atan2(bin.x));
            let (r, th) = (r0 + (r1 - r0) * a, th0 + (th1 - th0) * a);
            let z = self.carry_from.z + (above_bin_z - self.carry_from.z) * smoothstep(2.0 * a);
            self.point = Point3::new(r * th.cos(), r * th.sin(), z);
            if in_phase >= p.carry_time_s {
                self.carry_from = self.point;
                self.set_phase(Phase::Lower, t);
            }
        } else {
            let a = smoothstep(in_phase / p.lower_time_s);
            self.point = Point3::new(bin.x, bin.y, self.carry_from.z + (release_z - self.carry_from.z) * a);
            if in_phase >= p.lower_time_s {
                self.set_phase(Phase::Release, t);
            }
        }
        Ok(PhaseStep::Command { fingers_m: 0.0 })
    }

    /// Release and settle, fingers open: back up off the object, then judge
    /// whether it lies in the bin of its class.
    fn release_and_settle(&mut self, cell: &Cell, now: &StepInput) -> Result<PhaseStep, SceneError> {
        let (t, in_phase, p) = (now.t_s, now.in_phase_s, self.params);
        if self.phase == Phase::Release {
            if in_phase >= p.release_time_s {
                let up = self.point + Vector3::new(0.0, 0.0, 0.1);
                self.point = up;
                self.set_phase(Phase::Settle, t);
            }
        } else if in_phase >= p.settle_time_s {
            let s = now.state.ok_or(SceneError::NoObject)?;
            let kind = cell.object().map(|o| o.spec.kind).ok_or(SceneError::NoObject)?;
            let outcome = if cell.bin_for(kind).contains(&s.position) { Outcome::Placed } else { Outcome::Dropped };
            self.finish(outcome, None);
            return Ok(PhaseStep::Finished);
        }
        Ok(PhaseStep::Command { fingers_m: FINGERS_OPEN_M })
    }

    /// IK for the commanded point and yaw, then the arm and finger commands.
    fn command(&mut self, panda: &Panda, cell: &mut Cell, fingers: f64) -> Result<(), SceneError> {
        let base = cell.panda.base_pose;
        let dt = cell.world.dt_s();
        // The orientation holds while backing out, then turns down.
        let goal = if self.phase == Phase::Retreat { self.rotation } else { down_with_yaw(self.yaw) };
        let max_turn = self.params.max_turn_rate_rad_s * dt;
        let angle = self.rotation.angle_to(&goal);
        self.rotation = if angle <= max_turn { goal } else { self.rotation.slerp(&goal, max_turn / angle) };
        let sol = panda.solve_grasp_ik(&base, &self.q_des, self.point, Some(self.rotation), &self.ik);
        let q: [f64; 7] = std::array::from_fn(|k| sol.q[panda.arm[k]]);
        let qd: [f64; 7] = std::array::from_fn(|k| ((q[k] - self.q_des[k]) / dt).clamp(-2.0, 2.0));
        self.q_des = q;
        cell.panda.command_arm_tracking(&mut cell.world, &q, &qd)?;
        cell.panda.command_fingers(&mut cell.world, fingers, self.params.close_force_n)?;
        Ok(())
    }

    /// Where the gripper is asked to be (world).
    pub fn commanded_point(&self) -> Isometry3<f64> {
        Isometry3::from_parts(nalgebra::Translation3::from(self.point.coords), self.rotation)
    }
}

/// Runs one whole scripted cycle (approach + grasp-lift-place) in a cell
/// that has been reset, calling `on_phase` at every phase change.
pub fn run_scripted_cycle(
    panda: &Panda,
    cell: &mut Cell,
    params: &PickPlaceParams,
    mut on_phase: impl FnMut(PhaseEvent),
) -> Result<CycleReport, SceneError> {
    let mut pp = PickPlace::with_approach(*params, panda, cell)?;
    let mut seen = 0;
    let limit_s = params.approach_timeout_s
        + params.close_time_s
        + params.lift_time_s
        + params.carry_time_s
        + params.lower_time_s
        + params.release_time_s
        + params.settle_time_s
        + 1.0;
    loop {
        if let Some(report) = pp.control(panda, cell)? {
            for ev in &report.phases[seen..] {
                on_phase(*ev);
            }
            return Ok(report);
        }
        while seen < pp.phases.len() {
            on_phase(pp.phases[seen]);
            seen += 1;
        }
        cell.step()?;
        if cell.time_s() > limit_s {
            pp.finish(Outcome::Missed, Some(MissReason::Timeout));
        }
    }
}
