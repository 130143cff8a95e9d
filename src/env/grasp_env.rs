//! The grasping environment with Gymnasium semantics: `reset(seed) -> (obs,
//! info)`, `step(action) -> Step { obs, reward, terminated, truncated, info }`.
//!
//! Observation (PAPER.md, 15 floats, in this order): 7 arm joint angles
//! (rad), gripper (grasp-target) xyz (m, robot frame), object class id,
//! object grasp-point xyz as perceived (m), object yaw as perceived (rad).
//! Action: 7 values in [-1, 1]; joint targets = measured angles + action *
//! `action_scale_rad`, under POSITION_CONTROL with the URDF efforts, held for
//! `substeps` physics steps of 1/240 s (default 4: 60 Hz control, 0.03 rad).
//! Reward: PAPER.md Eq. 14, every term switchable (`RewardConfig`).
use std::sync::Arc;

use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::config::{EnvConfig, EnvSpec};
use super::error::EnvError;
use super::observation::{Observation, SPEED_BOUND_MPS};
use super::perception::{self, Percept, Perception};
use super::space::{BoxSpace, ACT_DIM};
use crate::physics::{Contact, WorldParams};
use crate::robot::Panda;
use crate::robot::READY_Q;
use crate::robot::{classify, Collision};
use crate::scene::{Cell, ObjectKind, ObjectState, SceneConfig, SceneError};
use crate::task::{grasp_point, gripper_yaw, tilt_deg, yaw_error_deg, MissReason};
use crate::task::{CycleReport, Outcome, PickPlace, PickPlaceParams};

/// The object's largest sane speed (m/s): the belt runs at most 1 m/s and a
/// dropped or pushed object moves a few m/s; faster is the solver blowing up.
pub const MAX_OBJECT_SPEED_MPS: f64 = 10.0;
/// The arm joints' largest sane speed (rad/s): the Panda's limits are about
/// 2.6 rad/s and a collision spikes a few times that; faster is a blow-up.
pub const MAX_JOINT_SPEED_RAD_S: f64 = 20.0;

/// Why a step's physics was judged blown up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Blowup {
    /// A position, angle or velocity of the object or the arm is NaN or infinite.
    NotFinite,
    /// The object moves faster than `MAX_OBJECT_SPEED_MPS`.
    ObjectTooFast { speed_mps: f64 },
    /// An arm joint turns faster than `MAX_JOINT_SPEED_RAD_S`.
    JointTooFast { joint: usize, speed_rad_s: f64 },
}

/// The blow-up the state shows, if any.
fn blowup(state: &ObjectState, q: &[f64; 7], qd: &[f64; 7]) -> Option<Blowup> {
    let object_finite = state.position.iter().chain(state.velocity_mps.iter()).all(|v| v.is_finite()) && state.yaw_rad.is_finite();
    if !object_finite || !q.iter().chain(qd).all(|v| v.is_finite()) {
        return Some(Blowup::NotFinite);
    }
    let speed_mps = state.velocity_mps.norm();
    if speed_mps > MAX_OBJECT_SPEED_MPS {
        return Some(Blowup::ObjectTooFast { speed_mps });
    }
    let (joint, speed) = qd.iter().map(|v| v.abs()).enumerate().fold((0, 0.0), |m, (k, v)| if v > m.1 { (k, v) } else { m });
    (speed > MAX_JOINT_SPEED_RAD_S).then_some(Blowup::JointTooFast { joint, speed_rad_s: speed })
}

/// Typed `info` of every step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepInfo {
    /// The gripper reached the zone with no collision (this step ends the episode).
    pub success: bool,
    pub collision: Option<Collision>,
    /// Gripper to the object's true grasp point (m).
    pub distance_m: f64,
    /// The gripper's position minus the grasp point's, world frame (m):
    /// where in the zone a success came from.
    pub offset_m: [f64; 3],
    /// Angle between the gripper's approach axis and straight down (deg).
    pub tilt_deg: f64,
    /// |gripper yaw - object yaw| modulo 180 deg, in [0, 90] (deg).
    pub yaw_error_deg: f64,
    pub speed_mps: f64,
    pub object: ObjectKind,
    /// Some action component was outside [-1, 1] and was clipped.
    pub action_clipped: bool,
    /// Actions taken in this episode.
    pub steps: u32,
    /// Simulated time since reset (s).
    pub time_s: f64,
    /// With `pick_place_on_success`: the scripted cycle's outcome after a success.
    pub pick_place: Option<Outcome>,
    /// With `pick_place_on_success`: the grasp held the object through the lift.
    pub lifted: Option<bool>,
    /// With `pick_place_on_success`: why the scripted cycle missed, if it did.
    pub pick_place_miss: Option<MissReason>,
    /// The object left the belt run (the episode is truncated).
    pub object_lost: bool,
    /// The physics blew up (the episode is truncated, its last observation
    /// is the last sane one, and the next reset rebuilds the cell's world).
    pub blowup: Option<Blowup>,
}

/// What `reset` returns besides the observation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResetInfo {
    pub seed: u64,
    pub speed_mps: f64,
    pub object: ObjectKind,
}

/// Where the gripper is, from the arm angles.
struct Gripper {
    point: Point3<f64>,
    yaw_rad: f64,
    tilt_deg: f64,
}

/// One transition.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub obs: Observation,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: StepInfo,
}

/// The environment: one cell (one Bullet world) and its episode state.
pub struct GraspEnv {
    panda: Arc<Panda>,
    physics: WorldParams,
    /// The last observation, returned again when the physics blows up.
    last_obs: Observation,
    /// The world blew up: the next reset builds a new one.
    rebuild: bool,
    cfg: EnvConfig,
    scene: SceneConfig,
    pick: PickPlaceParams,
    cell: Cell,
    perception: Box<dyn Perception>,
    rng: ChaCha8Rng,
    steps: u32,
    last_distance_m: f64,
    done: bool,
    contacts: Vec<Contact>,
    joint_low: [f64; 7],
    joint_high: [f64; 7],
    /// Joint targets on their way to the motors, one per physics step
    /// (`actuation_delay_s`), oldest first.
    in_flight: std::collections::VecDeque<[f64; 7]>,
}

impl GraspEnv {
    /// A new environment; call `reset` before `step`.
    pub fn new(panda: Arc<Panda>, spec: &EnvSpec) -> Result<GraspEnv, EnvError> {
        let EnvSpec { physics, scene, env: cfg, pick } = spec.clone();
        let cell = Cell::new(&panda, &physics)?;
        let perception = perception::from_config(&cfg.perception);
        let joint_low = panda.arm.map(|j| panda.model.joints[j].lower);
        let joint_high = panda.arm.map(|j| panda.model.joints[j].upper);
        Ok(GraspEnv {
            panda,
            physics,
            last_obs: Observation::default(),
            rebuild: false,
            cfg,
            scene,
            pick,
            cell,
            perception,
            rng: ChaCha8Rng::seed_from_u64(0),
            steps: 0,
            last_distance_m: 0.0,
            done: true,
            contacts: Vec::with_capacity(64),
            joint_low,
            joint_high,
            in_flight: std::collections::VecDeque::new(),
        })
    }

    /// Physics steps between an action and its targets reaching the motors.
    fn delay_steps(&self) -> usize {
        (self.cfg.actuation_delay_s / self.physics.dt_s).round() as usize
    }

    /// The observation space (`Observation::space` of the config's layout).
    pub fn observation_space(&self) -> BoxSpace {
        Observation::space(self.cfg.observation, &self.joint_low, &self.joint_high)
    }

    /// Floats in this env's flat observation.
    pub fn obs_dim(&self) -> usize {
        self.cfg.observation.dim()
    }

    /// The action space: [-1, 1]^7.
    pub fn action_space(&self) -> BoxSpace {
        BoxSpace { low: vec![-1.0; ACT_DIM], high: vec![1.0; ACT_DIM] }
    }

    /// The config this environment runs.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// Replaces the perception model (the config's oracle or noise model by
    /// default), for example by the camera pipeline; it takes effect at the
    /// next reset.
    pub fn set_perception(&mut self, perception: Box<dyn Perception>) {
        self.perception = perception;
        self.done = true;
    }

    /// The perception model, for its own figures.
    pub fn perception(&self) -> &dyn Perception {
        self.perception.as_ref()
    }

    /// The cell, for inspection (rendering, debugging).
    pub fn cell(&self) -> &Cell {
        &self.cell
    }

    /// Starts an episode drawn from the scene config with `seed`.
    pub fn reset(&mut self, seed: u64) -> Result<(Observation, ResetInfo), EnvError> {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        let episode = self.scene.sample(&mut self.rng);
        if self.rebuild {
            self.cell = Cell::new(&self.panda, &self.physics)?;
            self.rebuild = false;
        }
        self.cell.reset(&episode)?;
        self.perception.reset();
        self.steps = 0;
        self.done = false;
        let state = self.cell.object_state()?.ok_or(SceneError::NoObject)?;
        let q = self.cell.panda.arm_q(&self.cell.world)?;
        // Before the first action arrives the motors hold the start pose.
        self.in_flight.clear();
        self.in_flight.extend(std::iter::repeat_n(q, self.delay_steps()));
        let gripper = self.gripper(&q);
        self.last_distance_m = (gripper.point - grasp_point(&state, &self.pick)).norm();
        let obs = self.observe(&q, &gripper.point, &state, false)?;
        self.last_obs = obs;
        Ok((obs, ResetInfo { seed, speed_mps: episode.speed_mps, object: episode.object.kind }))
    }

    /// The object's true grasp point now (what perception's errors are measured against).
    pub fn true_grasp_point(&self) -> Result<Option<Point3<f64>>, EnvError> {
        Ok(self.cell.object_state()?.map(|s| grasp_point(&s, &self.pick)))
    }

    /// The gripper's point, yaw and tilt from the measured arm angles (one
    /// forward kinematics per step serves the reward, `info` and the observation).
    fn gripper(&self, q: &[f64; 7]) -> Gripper {
        let g = self.panda.grasp_pose(&self.cell.panda.base_pose, q);
        Gripper { point: Point3::from(g.translation.vector), yaw_rad: gripper_yaw(&g.rotation), tilt_deg: tilt_deg(&g.rotation) }
    }

    /// The observation: the arm as measured, the object as perception reports
    /// it (`ended`: the episode is over, nothing acts on it).
    fn observe(&mut self, q: &[f64; 7], g: &Point3<f64>, state: &ObjectState, ended: bool) -> Result<Observation, EnvError> {
        // Observation-mode vibration moves what the camera sees.
        let kind = self.cell.object().map(|o| o.spec.kind).ok_or(SceneError::NoObject)?;
        let yaw_rad = if kind.is_round() && !self.cfg.perception.yaw_of_round_objects { 0.0 } else { state.yaw_rad };
        let position = grasp_point(state, &self.pick) + self.cell.observation_offset();
        let truth = Percept { class_id: kind.class_id(), position, yaw_rad, speed_mps: state.velocity_mps.y };
        let p = self.perception.observe(&self.cell, &truth, ended, &mut self.rng)?;
        let bound = f64::from(SPEED_BOUND_MPS);
        Ok(Observation {
            joints_rad: q.map(|v| v as f32),
            gripper_m: [g.x as f32, g.y as f32, g.z as f32],
            class_id: f32::from(p.class_id),
            object_m: [p.position.x as f32, p.position.y as f32, p.position.z as f32],
            object_yaw_rad: p.yaw_rad as f32,
            object_speed_mps: p.speed_mps.clamp(-bound, bound) as f32,
        })
    }

    /// One action: clip, set joint targets, step the physics, score.
    pub fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        if self.done {
            return Err(EnvError::StepAfterDone);
        }
        if action.len() != ACT_DIM {
            return Err(EnvError::ActionSize { got: action.len() });
        }
        if let Some(index) = action.iter().position(|a| !a.is_finite()) {
            return Err(EnvError::ActionNotFinite { index });
        }
        let action_clipped = action.iter().any(|a| a.abs() > 1.0);
        let q = self.cell.panda.arm_q(&self.cell.world)?;
        let targets: [f64; 7] = std::array::from_fn(|k| {
            let a = f64::from(action[k].clamp(-1.0, 1.0));
            (q[k] + a * self.cfg.action_scale_rad).clamp(self.joint_low[k], self.joint_high[k])
        });
        let collision = self.actuate(&targets)?;
        self.steps += 1;
        let state = self.cell.object_state()?.ok_or(SceneError::NoObject)?;
        let q = self.cell.panda.arm_q(&self.cell.world)?;
        let qd = self.cell.panda.arm_qd(&self.cell.world)?;
        if let Some(b) = blowup(&state, &q, &qd) {
            return Ok(self.blown_up(b, action_clipped));
        }
        let gripper = self.gripper(&q);
        let (g, g_yaw) = (gripper.point, gripper.yaw_rad);
        let target = grasp_point(&state, &self.pick);
        let distance_m = (g - target).norm();
        let kind = self.cell.object().map(|o| o.spec.kind).ok_or(SceneError::NoObject)?;
        let yaw_err = if kind.is_round() { 0.0 } else { yaw_error_deg(g_yaw, state.yaw_rad) };
        let success = collision.is_none() && distance_m < self.cfg.zone_m;
        let object_lost = !success && collision.is_none() && self.cell.object_lost()?;
        let reward = self.reward(distance_m, yaw_err, kind, success, collision.is_some(), gripper.tilt_deg);
        self.last_distance_m = distance_m;

        let mut info = StepInfo {
            success,
            collision,
            distance_m,
            offset_m: (g - target).into(),
            tilt_deg: gripper.tilt_deg,
            yaw_error_deg: yaw_err,
            speed_mps: self.cell.conveyor.speed_mps(),
            object: kind,
            action_clipped,
            steps: self.steps,
            time_s: self.cell.time_s(),
            pick_place: None,
            lifted: None,
            pick_place_miss: None,
            object_lost,
            blowup: None,
        };
        if success && self.cfg.pick_place_on_success {
            let report = self.pick_and_place()?;
            info.pick_place = Some(report.outcome);
            info.pick_place_miss = report.miss_reason;
            let not_lifted = matches!(report.miss_reason, Some(MissReason::NotLifted) | Some(MissReason::Collision(_)));
            info.lifted = Some(!not_lifted);
        }
        let terminated = success || collision.is_some();
        let truncated = !terminated && (self.steps >= self.cfg.max_steps || object_lost);
        self.done = terminated || truncated;
        let obs = self.observe(&q, &g, &state, self.done)?;
        self.last_obs = obs;
        Ok(Step { obs, reward, terminated, truncated, info })
    }

    /// Holds the joint targets for `substeps` physics steps (through the
    /// actuation delay, fingers open); the first collision not allowed
    /// outside the zone ends the action early and is returned.
    fn actuate(&mut self, targets: &[f64; 7]) -> Result<Option<Collision>, EnvError> {
        let allowed = self.last_distance_m < self.cfg.zone_m;
        for _ in 0..self.cfg.substeps {
            self.in_flight.push_back(*targets);
            let arrived = self.in_flight.pop_front().expect("just pushed");
            self.cell.panda.command_arm(&mut self.cell.world, &arrived)?;
            self.cell.panda.command_fingers(&mut self.cell.world, crate::robot::FINGERS_OPEN_M, self.cell.panda.finger_effort[0])?;
            self.cell.step()?;
            self.cell.contacts(&mut self.contacts)?;
            if let Some(c) = classify(&self.contacts, |r| self.cell.role_of(r), allowed) {
                return Ok(Some(c));
            }
        }
        Ok(None)
    }

    /// The step's reward (PAPER.md Eq. 14), each term as `cfg.reward`
    /// switches it: progress from `last_distance_m` to `distance_m` (m),
    /// a carton's yaw error (deg), success and time bonuses, the collision
    /// penalty, and the tilt term.
    fn reward(&self, distance_m: f64, yaw_err_deg: f64, kind: ObjectKind, success: bool, collided: bool, gripper_tilt_deg: f64) -> f64 {
        let r = &self.cfg.reward;
        let mut reward = 0.0;
        if r.distance {
            reward += r.distance_scale * (self.last_distance_m - distance_m);
        }
        if r.align && kind == ObjectKind::Carton {
            reward -= r.align_penalty_per_deg * yaw_err_deg;
        }
        if success {
            if r.success {
                reward += r.success_bonus;
            }
            if r.time_bonus {
                reward += r.time_bonus_per_step * f64::from(self.cfg.max_steps.saturating_sub(self.steps));
            }
        }
        if collided && r.collision {
            reward -= r.collision_penalty;
        }
        reward += r.tilt_reward(gripper_tilt_deg, distance_m);
        reward
    }

    /// After a success with `pick_place_on_success`: the scripted cycle
    /// from the zone, run to its end.
    fn pick_and_place(&mut self) -> Result<CycleReport, EnvError> {
        let mut pp = PickPlace::from_zone(self.pick, &self.panda, &mut self.cell)?;
        let report = loop {
            if let Some(r) = pp.control(&self.panda, &mut self.cell)? {
                break r;
            }
            self.cell.step()?;
        };
        Ok(report)
    }

    /// Ends the episode of a blown-up step: truncated, no reward, the last
    /// sane observation, the world rebuilt at the next reset.
    fn blown_up(&mut self, b: Blowup, action_clipped: bool) -> Step {
        self.done = true;
        self.rebuild = true;
        let kind = self.cell.object().map(|o| o.spec.kind).unwrap_or(ObjectKind::Can);
        let info = StepInfo {
            success: false,
            collision: None,
            distance_m: self.last_distance_m,
            offset_m: [0.0; 3],
            tilt_deg: 0.0,
            yaw_error_deg: 0.0,
            speed_mps: self.cell.conveyor.speed_mps(),
            object: kind,
            action_clipped,
            steps: self.steps,
            time_s: self.cell.time_s(),
            pick_place: None,
            lifted: None,
            pick_place_miss: None,
            object_lost: false,
            blowup: Some(b),
        };
        Step { obs: self.last_obs, reward: 0.0, terminated: false, truncated: true, info }
    }

    /// The cell, to change it from outside (diagnostics, fault injection in
    /// tests). The env's bookkeeping assumes only `step` moves it.
    pub fn cell_mut(&mut self) -> &mut Cell {
        &mut self.cell
    }

    /// Puts the arm back at the ready pose without a new episode (for tests).
    pub fn ready_pose() -> [f64; 7] {
        READY_Q
    }
}
