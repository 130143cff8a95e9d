//! Featherstone multibodies with a fixed or floating base, built link by
//! link, with PyBullet's joint limits, default motors and motor control.
use bullet_sys as sys;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use super::bodies::Material;
use super::pose::{pose_from_raw, pose_to_raw};
use super::shapes::ShapeHandle;
use super::world::{check, World};
use super::{PhysicsError, Result};

/// A multibody owned by a [`World`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MultiBodyHandle(pub(crate) i32);

impl MultiBodyHandle {
    /// A handle that names no multibody of any world, for tests of code that
    /// only compares handles.
    #[doc(hidden)]
    pub fn for_tests(index: i32) -> MultiBodyHandle {
        MultiBodyHandle(index)
    }
}

/// The joint joining a link to its parent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Prismatic,
    Fixed,
}

/// One link, in Bullet's terms (frames are centre-of-mass frames).
#[derive(Debug, Clone)]
pub struct LinkDesc {
    pub joint: JointKind,
    /// Parent link index, -1 for the base; must be below this link's index.
    pub parent: i32,
    pub mass_kg: f64,
    /// Inertia diagonal in the link's COM frame, kg m^2.
    pub inertia_kgm2: Vector3<f64>,
    /// Rotation taking parent-COM-frame vectors into this link's COM frame at q = 0.
    pub rot_parent_to_this: UnitQuaternion<f64>,
    /// Joint axis in this link's COM frame.
    pub axis: Vector3<f64>,
    /// From the parent's COM to the joint pivot, in the parent's COM frame (m).
    pub parent_com_to_pivot_m: Vector3<f64>,
    /// From the pivot to this link's COM, in this link's COM frame (m).
    pub pivot_to_com_m: Vector3<f64>,
    pub disable_parent_collision: bool,
    /// Viscous joint damping (N m s/rad), applied as PyBullet does before each step.
    pub joint_damping: f64,
    /// Joint friction, stored only (no effect in PyBullet's dynamics).
    pub joint_friction: f64,
    /// Limits (rad or m); `lower <= upper` adds a limit constraint.
    pub lower: f64,
    pub upper: f64,
    /// Effort and velocity limits from the model, stored only.
    pub max_force: f64,
    pub max_velocity: f64,
    /// Collision shape and material; `None`: no collider.
    pub collider: Option<(ShapeHandle, Material)>,
    /// World pose the collider is first inserted at (PyBullet: the URDF link
    /// frame at q = 0). It only shapes the broadphase tree, and so the order
    /// in which contacts are solved.
    pub collider_initial_pose: Isometry3<f64>,
}

/// A whole multibody.
#[derive(Debug, Clone)]
pub struct MultiBodyDesc {
    pub fixed_base: bool,
    pub base_mass_kg: f64,
    pub base_inertia_kgm2: Vector3<f64>,
    /// World pose of the base's COM frame.
    pub base_com_pose: Isometry3<f64>,
    pub base_collider: Option<(ShapeHandle, Material)>,
    /// See [`LinkDesc::collider_initial_pose`].
    pub base_collider_initial_pose: Isometry3<f64>,
    pub links: Vec<LinkDesc>,
    /// Collisions between links of this body (PyBullet: off unless asked).
    pub self_collision: bool,
}

/// Motor control mode, PyBullet's `POSITION_CONTROL` and `VELOCITY_CONTROL`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlMode {
    Position,
    Velocity,
}

/// PyBullet's POSITION_CONTROL gain when none is given (the shim's too).
pub const DEFAULT_POSITION_GAIN: f64 = 0.1;

/// Motor command for a set of links, as `setJointMotorControlArray`.
#[derive(Debug, Clone, Copy)]
pub struct MotorCommand<'a> {
    pub mode: ControlMode,
    pub links: &'a [i32],
    /// Target positions (position mode), rad or m.
    pub target_q: Option<&'a [f64]>,
    /// Target velocities; `None`: zero.
    pub target_qd: Option<&'a [f64]>,
    /// Position gains; `None`: [`DEFAULT_POSITION_GAIN`] each. Meant at the
    /// world's `motor_gain_dt_s` when its params set one (rescaled to its
    /// step, `WorldParams::position_gain`), else per step as PyBullet's.
    pub kp: Option<&'a [f64]>,
    /// Velocity gains; `None`: 1.0 each.
    pub kd: Option<&'a [f64]>,
    /// Max force/torque per link (N or N m); max impulse = force * dt.
    pub max_force: &'a [f64],
}

fn check_len(field: &'static str, got: Option<&[f64]>, n: usize) -> Result<()> {
    match got {
        Some(v) if v.len() != n => Err(PhysicsError::invalid(field, format!("{} values for {} links", v.len(), n))),
        _ => Ok(()),
    }
}

impl World {
    /// Builds and adds a multibody: colliders in link order (base first), then
    /// joint limits, then PyBullet's default motors (braking, max impulse 1).
    pub fn add_multibody(&mut self, desc: &MultiBodyDesc) -> Result<MultiBodyHandle> {
        let n = desc.links.len() as i32;
        let bi = [desc.base_inertia_kgm2.x, desc.base_inertia_kgm2.y, desc.base_inertia_kgm2.z];
        let mut mb = -1;
        // SAFETY: world live and exclusively borrowed; bi and mb are locals.
        check("bs_mb_create", unsafe {
            sys::bs_mb_create(self.ptr(), n, desc.base_mass_kg, bi.as_ptr(), desc.fixed_base as i32, &mut mb)
        })?;
        let handle = MultiBodyHandle(mb);
        let built = self.fill_multibody(handle, desc);
        if built.is_err() {
            // SAFETY: world live; mb was created above and is removed once.
            unsafe { sys::bs_mb_remove(self.ptr(), mb) };
        }
        built.map(|_| handle)
    }

    fn fill_multibody(&mut self, mb: MultiBodyHandle, desc: &MultiBodyDesc) -> Result<()> {
        for (i, l) in desc.links.iter().enumerate() {
            let q = l.rot_parent_to_this.quaternion();
            let raw = sys::bs_link_desc {
                joint_type: match l.joint {
                    JointKind::Revolute => sys::BS_JOINT_REVOLUTE as i32,
                    JointKind::Prismatic => sys::BS_JOINT_PRISMATIC as i32,
                    JointKind::Fixed => sys::BS_JOINT_FIXED as i32,
                },
                parent: l.parent,
                mass: l.mass_kg,
                inertia: [l.inertia_kgm2.x, l.inertia_kgm2.y, l.inertia_kgm2.z],
                rot_parent_to_this: [q.i, q.j, q.k, q.w],
                axis: [l.axis.x, l.axis.y, l.axis.z],
                parent_com_to_pivot: [l.parent_com_to_pivot_m.x, l.parent_com_to_pivot_m.y, l.parent_com_to_pivot_m.z],
                pivot_to_com: [l.pivot_to_com_m.x, l.pivot_to_com_m.y, l.pivot_to_com_m.z],
                disable_parent_collision: l.disable_parent_collision as i32,
                joint_damping: l.joint_damping,
                joint_friction: l.joint_friction,
                lower: l.lower,
                upper: l.upper,
                max_force: l.max_force,
                max_velocity: l.max_velocity,
            };
            // SAFETY: world live; raw is a local plain struct.
            check("bs_mb_setup_link", unsafe { sys::bs_mb_setup_link(self.ptr(), mb.0, i as i32, &raw) })?;
        }
        let colliders = std::iter::once((-1, &desc.base_collider, &desc.base_collider_initial_pose))
            .chain(desc.links.iter().enumerate().map(|(i, l)| (i as i32, &l.collider, &l.collider_initial_pose)));
        for (link, collider, start) in colliders {
            if let Some((shape, material)) = collider {
                let m = material.to_raw();
                let start = pose_to_raw(start);
                // SAFETY: world live; m and start are locals; handles checked by the shim.
                check("bs_mb_add_collider", unsafe {
                    sys::bs_mb_add_collider(self.ptr(), mb.0, link, shape.0, &m, -1, -1, start.as_ptr())
                })?;
            }
        }
        let base = pose_to_raw(&desc.base_com_pose);
        // SAFETY: world live; base is a local [f64; 7].
        check("bs_mb_finalize", unsafe { sys::bs_mb_finalize(self.ptr(), mb.0, desc.self_collision as i32, base.as_ptr()) })
    }

    /// Removes a multibody with its colliders, limits and motors.
    pub fn remove_multibody(&mut self, mb: MultiBodyHandle) -> Result<()> {
        // SAFETY: world live; the shim checks the handle.
        check("bs_mb_remove", unsafe { sys::bs_mb_remove(self.ptr(), mb.0) })
    }

    /// Number of links (the base not counted).
    pub fn num_links(&self, mb: MultiBodyHandle) -> Result<usize> {
        let mut n = 0;
        // SAFETY: world live; n is local.
        check("bs_mb_num_links", unsafe { sys::bs_mb_num_links(self.ptr(), mb.0, &mut n) })?;
        Ok(n as usize)
    }

    /// Joint positions of every link (0 for fixed links) into `out`.
    pub fn joint_positions(&self, mb: MultiBodyHandle, out: &mut [f64]) -> Result<()> {
        // SAFETY: world live; out is a valid slice of out.len() doubles.
        check("bs_mb_joint_positions", unsafe { sys::bs_mb_joint_positions(self.ptr(), mb.0, out.as_mut_ptr(), out.len() as i32) })
    }

    /// Joint velocities of every link (0 for fixed links) into `out`.
    pub fn joint_velocities(&self, mb: MultiBodyHandle, out: &mut [f64]) -> Result<()> {
        // SAFETY: world live; out is a valid slice of out.len() doubles.
        check("bs_mb_joint_velocities", unsafe { sys::bs_mb_joint_velocities(self.ptr(), mb.0, out.as_mut_ptr(), out.len() as i32) })
    }

    /// PyBullet's `resetJointState` for every link at once; values of fixed
    /// links are ignored. `qd = None` sets zero velocities.
    pub fn reset_joints(&mut self, mb: MultiBodyHandle, q: &[f64], qd: Option<&[f64]>) -> Result<()> {
        if let Some(v) = qd {
            if v.len() != q.len() {
                return Err(PhysicsError::invalid("qd", "needs as many values as q"));
            }
        }
        let qd_ptr = qd.map_or(std::ptr::null(), |v| v.as_ptr());
        // SAFETY: world live; q (and qd when given) hold q.len() doubles.
        check("bs_mb_reset_joints", unsafe { sys::bs_mb_reset_joints(self.ptr(), mb.0, q.as_ptr(), qd_ptr, q.len() as i32) })
    }

    /// PyBullet's `resetJointState` of one link (zero velocity unless given).
    pub fn reset_joint(&mut self, mb: MultiBodyHandle, link: i32, q: f64, qd: f64) -> Result<()> {
        // SAFETY: world live and exclusively borrowed.
        check("bs_mb_reset_joint", unsafe { sys::bs_mb_reset_joint(self.ptr(), mb.0, link, q, qd) })
    }

    /// World poses of the base and every link's COM frame, from the last
    /// forward kinematics (start of the last step, or the last reset).
    pub fn link_com_poses(&self, mb: MultiBodyHandle, out: &mut Vec<Isometry3<f64>>) -> Result<()> {
        let n = self.num_links(mb)? + 1;
        let mut raw = vec![0.0; 7 * n];
        // SAFETY: world live; raw holds 7 * n doubles as the shim expects.
        check("bs_mb_link_com_poses", unsafe { sys::bs_mb_link_com_poses(self.ptr(), mb.0, raw.as_mut_ptr(), n as i32) })?;
        out.clear();
        out.extend(raw.chunks_exact(7).map(pose_from_raw));
        Ok(())
    }

    /// Recomputes link poses from the current joint positions.
    pub fn forward_kinematics(&mut self, mb: MultiBodyHandle) -> Result<()> {
        // SAFETY: world live and exclusively borrowed.
        check("bs_mb_forward_kinematics", unsafe { sys::bs_mb_forward_kinematics(self.ptr(), mb.0) })
    }

    /// Sets motor targets for several links in one call.
    pub fn motor_control(&mut self, mb: MultiBodyHandle, cmd: &MotorCommand<'_>) -> Result<()> {
        let n = cmd.links.len();
        if cmd.max_force.len() != n {
            return Err(PhysicsError::invalid("max_force", format!("{} values for {} links", cmd.max_force.len(), n)));
        }
        check_len("target_q", cmd.target_q, n)?;
        check_len("target_qd", cmd.target_qd, n)?;
        check_len("kp", cmd.kp, n)?;
        check_len("kd", cmd.kd, n)?;
        let mode = match cmd.mode {
            ControlMode::Position => {
                if cmd.target_q.is_none() {
                    return Err(PhysicsError::invalid("target_q", "position control needs targets"));
                }
                sys::BS_CONTROL_POSITION as i32
            }
            ControlMode::Velocity => sys::BS_CONTROL_VELOCITY as i32,
        };
        let zeros;
        let target_qd = match (cmd.mode, cmd.target_qd) {
            (_, Some(v)) => v.as_ptr(),
            (ControlMode::Velocity, None) => {
                zeros = vec![0.0; n];
                zeros.as_ptr()
            }
            (ControlMode::Position, None) => std::ptr::null(),
        };
        // Gains meant at another step than this world's, rescaled to it.
        let params = self.params();
        let rescaled: Option<Vec<f64>> = params.gain_ratio().map(|_| match cmd.kp {
            Some(kp) => kp.iter().map(|&k| params.position_gain(k)).collect(),
            None => vec![params.position_gain(DEFAULT_POSITION_GAIN); n],
        });
        let kp = rescaled.as_deref().or(cmd.kp);
        let opt = |v: Option<&[f64]>| v.map_or(std::ptr::null(), |s| s.as_ptr());
        // SAFETY: world live; every non-null pointer addresses n doubles (checked
        // above) or n ints (links) that outlive the call.
        check("bs_mb_motor_control", unsafe {
            sys::bs_mb_motor_control(
                self.ptr(),
                mb.0,
                mode,
                cmd.links.as_ptr(),
                n as i32,
                opt(cmd.target_q),
                target_qd,
                opt(kp),
                opt(cmd.kd),
                cmd.max_force.as_ptr(),
            )
        })
    }

    /// Motor forces of the last step (impulse / dt) per link, 0 without a motor.
    pub fn motor_forces(&self, mb: MultiBodyHandle, out: &mut [f64]) -> Result<()> {
        // SAFETY: world live; out holds out.len() doubles.
        check("bs_mb_motor_forces", unsafe { sys::bs_mb_motor_forces(self.ptr(), mb.0, out.as_mut_ptr(), out.len() as i32) })
    }
}
