//! Rigid bodies: static, dynamic and kinematic, built as PyBullet's
//! `createMultiBody(useMaximalCoordinates=True)` builds them.
use bullet_sys as sys;
use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::pose::{pose_from_raw, pose_to_raw};
use super::shapes::ShapeHandle;
use super::world::{check, World};
use super::{PhysicsError, Result};

/// A rigid body owned by a [`World`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BodyHandle(pub(crate) i32);

impl BodyHandle {
    /// A handle that names no body of any world, for tests of code that
    /// only compares handles.
    #[doc(hidden)]
    pub fn for_tests(index: i32) -> BodyHandle {
        BodyHandle(index)
    }
}

/// How a rigid body moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyKind {
    /// Moved by forces and contacts.
    Dynamic,
    /// Never moves (mass 0).
    Static,
    /// Moved by the caller's poses; pushes others but is not pushed.
    Kinematic,
}

/// Contact material of a collision object. `Default` is PyBullet's
/// (lateral friction 0.5, everything else 0, rigid contact).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Material {
    /// Coulomb friction coefficient (default 0.5). Bullet multiplies the two sides'.
    pub lateral_friction: f64,
    /// Rolling friction (default 0).
    pub rolling_friction: f64,
    /// Spinning (torsional) friction (default 0).
    pub spinning_friction: f64,
    /// Restitution (default 0).
    pub restitution: f64,
    /// Soft-contact stiffness in N/m; `None` means a rigid contact (default).
    pub contact_stiffness: Option<f64>,
    /// Soft-contact damping in N s/m (used with a stiffness; PyBullet default 1).
    pub contact_damping: f64,
    /// Bullet's friction anchor flag (default false).
    pub friction_anchor: bool,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            lateral_friction: 0.5,
            rolling_friction: 0.0,
            spinning_friction: 0.0,
            restitution: 0.0,
            contact_stiffness: None,
            contact_damping: 1.0,
            friction_anchor: false,
        }
    }
}

impl Material {
    pub(crate) fn to_raw(self) -> sys::bs_material {
        sys::bs_material {
            lateral_friction: self.lateral_friction,
            rolling_friction: self.rolling_friction,
            spinning_friction: self.spinning_friction,
            restitution: self.restitution,
            contact_stiffness: self.contact_stiffness.unwrap_or(-1.0),
            contact_damping: self.contact_damping,
            friction_anchor: self.friction_anchor as i32,
        }
    }
}

/// Everything needed to create a rigid body.
#[derive(Debug, Clone)]
pub struct RigidBodyDesc {
    pub shape: ShapeHandle,
    pub kind: BodyKind,
    /// Mass in kg (ignored unless dynamic).
    pub mass_kg: f64,
    /// Local inertia diagonal in kg m^2; `None`: from the shape, as PyBullet does.
    pub inertia_kgm2: Option<Vector3<f64>>,
    /// World pose of the centre of mass.
    pub pose: Isometry3<f64>,
    pub material: Material,
    /// Linear and angular damping (default 0, as PyBullet's rigid bodies).
    pub linear_damping: f64,
    pub angular_damping: f64,
    /// Collision group and mask; `None`: Bullet's defaults for the kind.
    pub filter: Option<(i32, i32)>,
}

impl RigidBodyDesc {
    /// A body of `kind` at `pose` with PyBullet's defaults for the rest.
    pub fn new(shape: ShapeHandle, kind: BodyKind, mass_kg: f64, pose: Isometry3<f64>) -> Self {
        RigidBodyDesc {
            shape,
            kind,
            mass_kg,
            inertia_kgm2: None,
            pose,
            material: Material::default(),
            linear_damping: 0.0,
            angular_damping: 0.0,
            filter: None,
        }
    }
}

impl World {
    /// Creates a rigid body.
    pub fn add_body(&mut self, desc: &RigidBodyDesc) -> Result<BodyHandle> {
        if desc.kind == BodyKind::Dynamic && !(desc.mass_kg > 0.0 && desc.mass_kg.is_finite()) {
            return Err(PhysicsError::invalid("mass_kg", format!("{} kg: a dynamic body needs mass > 0", desc.mass_kg)));
        }
        let inertia = desc.inertia_kgm2.map(|i| [i.x, i.y, i.z]).unwrap_or([-1.0; 3]);
        let (group, mask) = desc.filter.unwrap_or((-1, -1));
        let raw = sys::bs_rigid_desc {
            shape: desc.shape.0,
            kind: match desc.kind {
                BodyKind::Dynamic => sys::BS_BODY_DYNAMIC as i32,
                BodyKind::Static => sys::BS_BODY_STATIC as i32,
                BodyKind::Kinematic => sys::BS_BODY_KINEMATIC as i32,
            },
            mass: desc.mass_kg,
            inertia,
            pose: pose_to_raw(&desc.pose),
            material: desc.material.to_raw(),
            linear_damping: desc.linear_damping,
            angular_damping: desc.angular_damping,
            group,
            mask,
        };
        let mut out = -1;
        // SAFETY: raw and out are locals that outlive the call; world is live.
        check("bs_body_create", unsafe { sys::bs_body_create(self.ptr(), &raw, &mut out) })?;
        Ok(BodyHandle(out))
    }

    /// Removes a body from the world; its handle becomes invalid.
    pub fn remove_body(&mut self, body: BodyHandle) -> Result<()> {
        // SAFETY: world live; the shim checks the handle.
        check("bs_body_remove", unsafe { sys::bs_body_remove(self.ptr(), body.0) })
    }

    /// World pose of the body's centre of mass.
    pub fn body_pose(&self, body: BodyHandle) -> Result<Isometry3<f64>> {
        let mut raw = [0.0; 7];
        // SAFETY: world live; raw is a local [f64; 7].
        check("bs_body_pose", unsafe { sys::bs_body_pose(self.ptr(), body.0, raw.as_mut_ptr()) })?;
        Ok(pose_from_raw(&raw))
    }

    /// Sets the pose; zeroes the velocity unless kinematic (PyBullet's
    /// `resetBasePositionAndOrientation`).
    pub fn set_body_pose(&mut self, body: BodyHandle, pose: &Isometry3<f64>) -> Result<()> {
        let raw = pose_to_raw(pose);
        // SAFETY: world live; raw is a local [f64; 7].
        check("bs_body_set_pose", unsafe { sys::bs_body_set_pose(self.ptr(), body.0, raw.as_ptr()) })
    }

    /// Moves a body to `pose` with zero velocity; a kinematic body jumps there
    /// instead of sweeping (its next step's velocity starts from this pose).
    pub fn teleport_body(&mut self, body: BodyHandle, pose: &Isometry3<f64>) -> Result<()> {
        let raw = pose_to_raw(pose);
        // SAFETY: world live; raw is a local [f64; 7].
        check("bs_body_teleport", unsafe { sys::bs_body_teleport(self.ptr(), body.0, raw.as_ptr()) })
    }

    /// Linear (m/s) and angular (rad/s) velocity in the world frame.
    pub fn body_velocity(&self, body: BodyHandle) -> Result<(Vector3<f64>, Vector3<f64>)> {
        let mut v = [0.0; 6];
        // SAFETY: world live; v is a local [f64; 6].
        check("bs_body_velocity", unsafe { sys::bs_body_velocity(self.ptr(), body.0, v.as_mut_ptr()) })?;
        Ok((Vector3::new(v[0], v[1], v[2]), Vector3::new(v[3], v[4], v[5])))
    }

    /// Sets linear (m/s) and angular (rad/s) velocity in the world frame.
    pub fn set_body_velocity(&mut self, body: BodyHandle, linear: Vector3<f64>, angular: Vector3<f64>) -> Result<()> {
        let v = [linear.x, linear.y, linear.z, angular.x, angular.y, angular.z];
        // SAFETY: world live; v is a local [f64; 6].
        check("bs_body_set_velocity", unsafe { sys::bs_body_set_velocity(self.ptr(), body.0, v.as_ptr()) })
    }

    /// Replaces the body's contact material.
    pub fn set_body_material(&mut self, body: BodyHandle, material: &Material) -> Result<()> {
        let raw = material.to_raw();
        // SAFETY: world live; raw is local.
        check("bs_body_set_material", unsafe { sys::bs_body_set_material(self.ptr(), body.0, &raw) })
    }

    /// Mass (kg, 0 for static/kinematic) and local inertia diagonal (kg m^2).
    pub fn body_mass_inertia(&self, body: BodyHandle) -> Result<(f64, Vector3<f64>)> {
        let (mut m, mut i) = (0.0, [0.0; 3]);
        // SAFETY: world live; m and i are locals.
        check("bs_body_mass_inertia", unsafe { sys::bs_body_mass_inertia(self.ptr(), body.0, &mut m, i.as_mut_ptr()) })?;
        Ok((m, Vector3::from(i)))
    }

    /// Applies a force (N, world frame) at a world point for the next step.
    pub fn apply_force(&mut self, body: BodyHandle, force_n: Vector3<f64>, point: Point3<f64>) -> Result<()> {
        let (f, p) = ([force_n.x, force_n.y, force_n.z], [point.x, point.y, point.z]);
        // SAFETY: world live; f and p are locals.
        check("bs_body_apply_force", unsafe { sys::bs_body_apply_force(self.ptr(), body.0, f.as_ptr(), p.as_ptr()) })
    }
}
