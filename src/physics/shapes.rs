//! Collision shapes, created as PyBullet creates them (margin 0.001 m).
use bullet_sys as sys;
use nalgebra::{Isometry3, Point3, Vector3};

use super::pose::pose_to_raw;
use super::world::{check, World};
use super::{PhysicsError, Result};

/// A shape owned by a [`World`]; valid for that world's lifetime.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ShapeHandle(pub(crate) i32);

/// A primitive or hull shape.
#[derive(Debug, Clone, PartialEq)]
pub enum ShapeDesc {
    /// Box with half extents in m.
    Box { half_extents_m: Vector3<f64> },
    /// Sphere of a radius in m.
    Sphere { radius_m: f64 },
    /// Implicit cylinder along z (PyBullet `createCollisionShape(GEOM_CYLINDER)`).
    CylinderZ { radius_m: f64, height_m: f64 },
    /// Capsule along z; `height_m` is the length of its cylindrical part.
    CapsuleZ { radius_m: f64, height_m: f64 },
    /// Convex hull of points (m), as PyBullet builds mesh hulls.
    ConvexHull { points_m: Vec<Point3<f64>> },
    /// Static plane `normal . x = constant_m`.
    Plane { normal: Vector3<f64>, constant_m: f64 },
}

impl World {
    /// Creates a shape in this world.
    pub fn add_shape(&mut self, desc: &ShapeDesc) -> Result<ShapeHandle> {
        let w = self.ptr();
        let mut out = -1;
        // SAFETY: every pointer passed below points to local data that lives
        // across the call; the world pointer is live and exclusively borrowed.
        let status = unsafe {
            match desc {
                ShapeDesc::Box { half_extents_m: h } => {
                    let h = [h.x, h.y, h.z];
                    sys::bs_shape_box(w, h.as_ptr(), &mut out)
                }
                ShapeDesc::Sphere { radius_m } => sys::bs_shape_sphere(w, *radius_m, &mut out),
                ShapeDesc::CylinderZ { radius_m, height_m } => sys::bs_shape_cylinder_z(w, *radius_m, *height_m, &mut out),
                ShapeDesc::CapsuleZ { radius_m, height_m } => sys::bs_shape_capsule_z(w, *radius_m, *height_m, &mut out),
                ShapeDesc::ConvexHull { points_m } => {
                    let flat: Vec<f64> = points_m.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
                    sys::bs_shape_convex_hull(w, flat.as_ptr(), points_m.len() as i32, &mut out)
                }
                ShapeDesc::Plane { normal, constant_m } => {
                    let n = [normal.x, normal.y, normal.z];
                    sys::bs_shape_plane(w, n.as_ptr(), *constant_m, &mut out)
                }
            }
        };
        check("bs_shape_create", status)?;
        Ok(ShapeHandle(out))
    }

    /// A compound of children at local poses (margin 0.001 m, as PyBullet's).
    pub fn add_compound(&mut self, children: &[(ShapeHandle, Isometry3<f64>)]) -> Result<ShapeHandle> {
        let mut out = -1;
        // SAFETY: world pointer live and exclusively borrowed; out is local.
        check("bs_shape_compound", unsafe { sys::bs_shape_compound(self.ptr(), &mut out) })?;
        for (child, local) in children {
            let raw = pose_to_raw(local);
            // SAFETY: raw is a local [f64; 7]; handles are checked by the shim.
            check("bs_shape_compound_add", unsafe { sys::bs_shape_compound_add(self.ptr(), out, child.0, raw.as_ptr()) })?;
        }
        Ok(ShapeHandle(out))
    }

    /// Frees a shape no body, collider or compound uses any more.
    pub fn remove_shape(&mut self, shape: ShapeHandle) -> Result<()> {
        // SAFETY: world live; the shim checks the handle and that nothing uses it.
        check("bs_shape_remove", unsafe { sys::bs_shape_remove(self.ptr(), shape.0) })
    }

    /// Sets a shape's collision margin in m.
    pub fn set_shape_margin(&mut self, shape: ShapeHandle, margin_m: f64) -> Result<()> {
        if !(margin_m >= 0.0) {
            return Err(PhysicsError::invalid("margin_m", "must be >= 0"));
        }
        // SAFETY: world pointer live; the shim checks the handle.
        check("bs_shape_set_margin", unsafe { sys::bs_shape_set_margin(self.ptr(), shape.0, margin_m) })
    }

    /// A shape's collision margin in m.
    pub fn shape_margin(&self, shape: ShapeHandle) -> Result<f64> {
        let mut m = 0.0;
        // SAFETY: world pointer live; m is local.
        check("bs_shape_margin", unsafe { sys::bs_shape_margin(self.ptr(), shape.0, &mut m) })?;
        Ok(m)
    }

    /// Bullet's local inertia diagonal (kg m^2) of the shape for a mass in kg.
    pub fn shape_local_inertia(&self, shape: ShapeHandle, mass_kg: f64) -> Result<Vector3<f64>> {
        let mut i = [0.0; 3];
        // SAFETY: world pointer live; i is a local [f64; 3].
        check("bs_shape_local_inertia", unsafe { sys::bs_shape_local_inertia(self.ptr(), shape.0, mass_kg, i.as_mut_ptr()) })?;
        Ok(Vector3::from(i))
    }

    /// The shape's AABB at the identity pose (includes margins), in m.
    pub fn shape_aabb(&self, shape: ShapeHandle) -> Result<(Point3<f64>, Point3<f64>)> {
        let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
        // SAFETY: world pointer live; lo and hi are local [f64; 3].
        check("bs_shape_aabb", unsafe { sys::bs_shape_aabb(self.ptr(), shape.0, lo.as_mut_ptr(), hi.as_mut_ptr()) })?;
        Ok((Point3::from(lo), Point3::from(hi)))
    }
}
