//! The Franka Emika Panda of pybullet_data (`franka_panda/panda.urdf`,
//! Apache-2.0, placed under assets/ by tools/setup.sh): joint and link names,
//! the ready pose, and the arm and gripper controls the task uses.
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3};

use super::error::RobotError;
use super::kinematics::{link_frames, solve_ik, IkParams, IkSolution, IkTarget};
use super::model::RobotModel;
use super::spawn::{SpawnOptions, SpawnedRobot};
use crate::physics::{ControlMode, MotorCommand, World};

/// The seven arm joints, in order.
pub const ARM_JOINTS: [&str; 7] =
    ["panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4", "panda_joint5", "panda_joint6", "panda_joint7"];
/// The two finger joints (prismatic, 0..0.04 m each; `<mimic>` is not enforced).
pub const FINGER_JOINTS: [&str; 2] = ["panda_finger_joint1", "panda_finger_joint2"];
/// The hand link and the grasp-target frame between the fingertips.
pub const HAND_LINK: &str = "panda_hand";
pub const GRASP_TARGET_LINK: &str = "panda_grasptarget";
/// Ready pose (rad) of the reference scene.
pub const READY_Q: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
/// Finger opening of the reference scene, m per finger.
pub const FINGERS_OPEN_M: f64 = 0.04;
/// PyBullet's default POSITION_CONTROL gains (meant per step of the world's
/// `motor_gain_dt_s` where it sets one: `World::motor_control` rescales them).
pub const DEFAULT_KP: f64 = crate::physics::DEFAULT_POSITION_GAIN;
pub const DEFAULT_KD: f64 = 1.0;

/// Folder holding the project's assets: `$BELTGRASP_ASSETS`, else `assets/`
/// of the source tree.
pub fn assets_dir() -> PathBuf {
    std::env::var_os("BELTGRASP_ASSETS").map(PathBuf::from).unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("assets"))
}

/// Default location of the Panda URDF.
pub fn default_urdf() -> PathBuf {
    assets_dir().join("franka_panda").join("panda.urdf")
}

/// The Panda model with the indices the task needs.
#[derive(Debug, Clone)]
pub struct Panda {
    pub model: RobotModel,
    /// Joint indices of the arm (also the Bullet link indices they drive).
    pub arm: [usize; 7],
    pub fingers: [usize; 2],
    /// Link indices in [`RobotModel::links`] (0 = panda_link0).
    pub hand_link: usize,
    pub grasp_link: usize,
    /// Effort limits from the URDF (N m, N).
    pub arm_effort: [f64; 7],
    pub finger_effort: [f64; 2],
}

impl Panda {
    /// Loads the Panda from a URDF and checks that it has the expected names.
    pub fn load(path: impl AsRef<Path>) -> Result<Panda, RobotError> {
        let model = RobotModel::load(path)?;
        Panda::from_model(model)
    }

    /// Loads the Panda from the project's assets.
    pub fn load_default() -> Result<Panda, RobotError> {
        Panda::load(default_urdf())
    }

    /// The name of a Bullet link index (-1 = the base, `panda_link0`).
    pub fn link_name(&self, bullet_link: i32) -> &str {
        usize::try_from(bullet_link + 1).ok().and_then(|i| self.model.links.get(i)).map_or("unknown", |l| l.name.as_str())
    }

    pub fn from_model(model: RobotModel) -> Result<Panda, RobotError> {
        let mut arm = [0; 7];
        for (slot, name) in arm.iter_mut().zip(ARM_JOINTS) {
            *slot = model.joint_index(name)?;
        }
        let mut fingers = [0; 2];
        for (slot, name) in fingers.iter_mut().zip(FINGER_JOINTS) {
            *slot = model.joint_index(name)?;
        }
        let hand_link = model.link_index(HAND_LINK)?;
        let grasp_link = model.link_index(GRASP_TARGET_LINK)?;
        let arm_effort = arm.map(|j| model.joints[j].effort);
        let finger_effort = fingers.map(|j| model.joints[j].effort);
        Ok(Panda { model, arm, fingers, hand_link, grasp_link, arm_effort, finger_effort })
    }

    /// Adds the Panda to a world with a fixed base at `base_pose`, at the
    /// ready pose with the fingers open.
    pub fn spawn(&self, world: &mut World, base_pose: Isometry3<f64>) -> Result<PandaInstance, RobotError> {
        let opts = SpawnOptions { base_pose, fixed_base: true, self_collision: false };
        let spawned = self.model.spawn(world, &opts)?;
        let inst = PandaInstance {
            spawned,
            base_pose,
            arm_links: self.arm.map(|j| j as i32),
            finger_links: self.fingers.map(|j| j as i32),
            arm_effort: self.arm_effort,
            finger_effort: self.finger_effort,
            q_scratch: vec![0.0; self.model.joints.len()],
        };
        // Joint by joint, as a PyBullet script does with resetJointState.
        for (k, &l) in inst.arm_links.iter().enumerate() {
            world.reset_joint(inst.spawned.handle, l, READY_Q[k], 0.0)?;
        }
        for &l in &inst.finger_links {
            world.reset_joint(inst.spawned.handle, l, FINGERS_OPEN_M, 0.0)?;
        }
        Ok(inst)
    }

    /// Joint vector (one per joint) with the arm at `arm_q` and fingers at `finger_m`.
    pub fn full_q(&self, arm_q: &[f64; 7], finger_m: f64) -> Vec<f64> {
        let mut q = vec![0.0; self.model.joints.len()];
        for (k, &j) in self.arm.iter().enumerate() {
            q[j] = arm_q[k];
        }
        for &j in &self.fingers {
            q[j] = finger_m;
        }
        q
    }

    /// World pose of the grasp target for arm angles, by forward kinematics.
    pub fn grasp_pose(&self, base: &Isometry3<f64>, arm_q: &[f64; 7]) -> Isometry3<f64> {
        link_frames(&self.model, base, &self.full_q(arm_q, FINGERS_OPEN_M))[self.grasp_link]
    }

    /// Arm angles that put the grasp target at `target` (and orientation, if given).
    pub fn solve_grasp_ik(
        &self,
        base: &Isometry3<f64>,
        arm_start: &[f64; 7],
        target: Point3<f64>,
        orientation: Option<nalgebra::UnitQuaternion<f64>>,
        params: &IkParams,
    ) -> IkSolution {
        let q0 = self.full_q(arm_start, FINGERS_OPEN_M);
        let t = IkTarget { link: self.grasp_link, point_in_link: Point3::origin(), position: target, orientation };
        solve_ik(&self.model, base, &q0, &self.arm, &t, params)
    }
}

/// A Panda in one world.
#[derive(Debug, Clone)]
pub struct PandaInstance {
    pub spawned: SpawnedRobot,
    pub base_pose: Isometry3<f64>,
    arm_links: [i32; 7],
    finger_links: [i32; 2],
    pub arm_effort: [f64; 7],
    pub finger_effort: [f64; 2],
    q_scratch: Vec<f64>,
}

impl PandaInstance {
    /// resetJointState of the arm and both fingers (velocities zero).
    pub fn reset(&mut self, world: &mut World, arm_q: &[f64; 7], finger_m: f64) -> Result<(), RobotError> {
        self.q_scratch.iter_mut().for_each(|v| *v = 0.0);
        for (k, &l) in self.arm_links.iter().enumerate() {
            self.q_scratch[l as usize] = arm_q[k];
        }
        for &l in &self.finger_links {
            self.q_scratch[l as usize] = finger_m;
        }
        world.reset_joints(self.spawned.handle, &self.q_scratch, None)?;
        Ok(())
    }

    /// POSITION_CONTROL of the seven arm joints with the URDF effort limits
    /// and PyBullet's default gains, in one call.
    pub fn command_arm(&self, world: &mut World, targets: &[f64; 7]) -> Result<(), RobotError> {
        self.command_arm_with(world, targets, &[DEFAULT_KP; 7], &[DEFAULT_KD; 7], &self.arm_effort)
    }

    /// POSITION_CONTROL of the arm with explicit gains and forces.
    pub fn command_arm_with(
        &self,
        world: &mut World,
        targets: &[f64; 7],
        kp: &[f64; 7],
        kd: &[f64; 7],
        max_force: &[f64; 7],
    ) -> Result<(), RobotError> {
        self.command_arm_position(world, targets, None, kp, kd, max_force)
    }

    /// POSITION_CONTROL of the arm towards `targets` moving at `target_qd`
    /// (rad/s), so a moving target is followed without lag.
    pub fn command_arm_tracking(&self, world: &mut World, targets: &[f64; 7], target_qd: &[f64; 7]) -> Result<(), RobotError> {
        self.command_arm_position(world, targets, Some(target_qd), &[DEFAULT_KP; 7], &[DEFAULT_KD; 7], &self.arm_effort)
    }

    fn command_arm_position(
        &self,
        world: &mut World,
        targets: &[f64; 7],
        target_qd: Option<&[f64; 7]>,
        kp: &[f64; 7],
        kd: &[f64; 7],
        max_force: &[f64; 7],
    ) -> Result<(), RobotError> {
        world.motor_control(
            self.spawned.handle,
            &MotorCommand {
                mode: ControlMode::Position,
                links: &self.arm_links,
                target_q: Some(targets),
                target_qd: target_qd.map(|v| v.as_slice()),
                kp: Some(kp),
                kd: Some(kd),
                max_force,
            },
        )?;
        Ok(())
    }

    /// POSITION_CONTROL of both fingers to `opening_m` each, with a force limit (N).
    pub fn command_fingers(&self, world: &mut World, opening_m: f64, max_force_n: f64) -> Result<(), RobotError> {
        world.motor_control(
            self.spawned.handle,
            &MotorCommand {
                mode: ControlMode::Position,
                links: &self.finger_links,
                target_q: Some(&[opening_m; 2]),
                target_qd: None,
                kp: Some(&[DEFAULT_KP; 2]),
                kd: Some(&[DEFAULT_KD; 2]),
                max_force: &[max_force_n; 2],
            },
        )?;
        Ok(())
    }

    /// The seven arm angles (rad).
    pub fn arm_q(&mut self, world: &World) -> Result<[f64; 7], RobotError> {
        world.joint_positions(self.spawned.handle, &mut self.q_scratch)?;
        Ok(self.arm_links.map(|l| self.q_scratch[l as usize]))
    }

    /// The seven arm joint velocities (rad/s).
    pub fn arm_qd(&mut self, world: &World) -> Result<[f64; 7], RobotError> {
        world.joint_velocities(self.spawned.handle, &mut self.q_scratch)?;
        Ok(self.arm_links.map(|l| self.q_scratch[l as usize]))
    }

    /// The two finger positions (m).
    pub fn finger_q(&mut self, world: &World) -> Result<[f64; 2], RobotError> {
        world.joint_positions(self.spawned.handle, &mut self.q_scratch)?;
        Ok(self.finger_links.map(|l| self.q_scratch[l as usize]))
    }

    /// URDF frames of every link (index 0 = base) from Bullet's COM frames.
    pub fn link_frames(&self, world: &World) -> Result<Vec<Isometry3<f64>>, RobotError> {
        let mut com = Vec::new();
        world.link_com_poses(self.spawned.handle, &mut com)?;
        Ok(com.iter().zip(&self.spawned.inertials).map(|(c, i)| c * i.inverse()).collect())
    }
}
