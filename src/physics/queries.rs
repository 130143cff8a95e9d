//! Contact points, closest points and ray tests.
use bullet_sys as sys;
use nalgebra::{Point3, Vector3};

use super::bodies::BodyHandle;
use super::multibody::MultiBodyHandle;
use super::world::{check, World};
use super::{PhysicsError, Result};

/// A collision object: a rigid body, or a multibody link (-1 = base).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ColliderRef {
    Body(BodyHandle),
    Link(MultiBodyHandle, i32),
}

impl ColliderRef {
    fn from_raw(kind: i32, body: i32, link: i32) -> ColliderRef {
        if kind == 1 {
            ColliderRef::Link(MultiBodyHandle(body), link)
        } else {
            ColliderRef::Body(BodyHandle(body))
        }
    }

    fn to_raw(self) -> (i32, i32, i32) {
        match self {
            ColliderRef::Body(b) => (0, b.0, -1),
            ColliderRef::Link(mb, l) => (1, mb.0, l),
        }
    }

    /// True when this collider belongs to the multibody `mb`.
    pub fn is_part_of(&self, mb: MultiBodyHandle) -> bool {
        matches!(self, ColliderRef::Link(m, _) if *m == mb)
    }
}

/// One contact point, PyBullet's `getContactPoints` layout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub a: ColliderRef,
    pub b: ColliderRef,
    pub position_on_a: Point3<f64>,
    pub position_on_b: Point3<f64>,
    /// Contact normal on B, pointing from B to A.
    pub normal_on_b: Vector3<f64>,
    /// Signed distance in m (negative: penetration).
    pub distance_m: f64,
    /// Normal force in N (applied impulse / dt); 0 for closest-point queries.
    pub normal_force_n: f64,
    pub friction1_n: f64,
    pub friction_dir1: Vector3<f64>,
    pub friction2_n: f64,
    pub friction_dir2: Vector3<f64>,
}

impl Contact {
    fn from_raw(c: &sys::bs_contact) -> Contact {
        Contact {
            a: ColliderRef::from_raw(c.kind_a, c.body_a, c.link_a),
            b: ColliderRef::from_raw(c.kind_b, c.body_b, c.link_b),
            position_on_a: Point3::from(c.position_on_a),
            position_on_b: Point3::from(c.position_on_b),
            normal_on_b: Vector3::from(c.normal_on_b),
            distance_m: c.distance,
            normal_force_n: c.normal_force,
            friction1_n: c.lateral_friction1,
            friction_dir1: Vector3::from(c.lateral_dir1),
            friction2_n: c.lateral_friction2,
            friction_dir2: Vector3::from(c.lateral_dir2),
        }
    }

    /// The same contact seen from the other side (A and B swapped).
    pub fn swapped(&self) -> Contact {
        Contact {
            a: self.b,
            b: self.a,
            position_on_a: self.position_on_b,
            position_on_b: self.position_on_a,
            normal_on_b: -self.normal_on_b,
            ..*self
        }
    }
}

/// The first hit of a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    pub collider: ColliderRef,
    /// Fraction of the way from `from` to `to`.
    pub fraction: f64,
    pub position: Point3<f64>,
    pub normal: Vector3<f64>,
}

impl World {
    /// All contact points of the last step, in Bullet's dispatcher order.
    /// `out` is cleared and refilled; its capacity is reused across calls.
    pub fn contacts(&self, out: &mut Vec<Contact>) -> Result<()> {
        let mut raw: Vec<sys::bs_contact> = Vec::with_capacity(out.capacity().max(64));
        loop {
            let mut total = 0;
            // SAFETY: world live; raw has capacity for raw.capacity() entries,
            // and the shim writes at most that many.
            check("bs_contacts", unsafe { sys::bs_contacts(self.ptr(), raw.as_mut_ptr(), raw.capacity() as i32, &mut total) })?;
            let total = total as usize;
            if total <= raw.capacity() {
                // SAFETY: the shim initialised the first `total` entries.
                unsafe { raw.set_len(total) };
                break;
            }
            raw.reserve(total);
        }
        out.clear();
        out.extend(raw.iter().map(Contact::from_raw));
        Ok(())
    }

    /// Closest points between two colliders within `max_distance_m`
    /// (PyBullet's `getClosestPoints`), seen from `a`.
    pub fn closest_points(&mut self, a: ColliderRef, b: ColliderRef, max_distance_m: f64) -> Result<Vec<Contact>> {
        if !(max_distance_m >= 0.0) {
            return Err(PhysicsError::invalid("max_distance_m", "must be >= 0"));
        }
        let (ka, ba, la) = a.to_raw();
        let (kb, bb, lb) = b.to_raw();
        let mut cap = 16usize;
        loop {
            let mut raw: Vec<sys::bs_contact> = Vec::with_capacity(cap);
            let mut total = 0;
            // SAFETY: world live; raw has room for `cap` entries.
            check("bs_closest_points", unsafe {
                sys::bs_closest_points(self.ptr(), ka, ba, la, kb, bb, lb, max_distance_m, raw.as_mut_ptr(), cap as i32, &mut total)
            })?;
            let total = total as usize;
            if total <= cap {
                // SAFETY: the shim initialised the first `total` entries.
                unsafe { raw.set_len(total) };
                return Ok(raw.iter().map(Contact::from_raw).collect());
            }
            cap = total;
        }
    }

    /// The closest hit along the segment `from` -> `to`, if any.
    pub fn ray_test(&self, from: Point3<f64>, to: Point3<f64>) -> Result<Option<RayHit>> {
        let (f, t) = ([from.x, from.y, from.z], [to.x, to.y, to.z]);
        let mut hit = sys::bs_ray_hit::default();
        // SAFETY: world live; f, t and hit are locals.
        check("bs_ray_test", unsafe { sys::bs_ray_test(self.ptr(), f.as_ptr(), t.as_ptr(), &mut hit) })?;
        Ok((hit.hit != 0).then(|| RayHit {
            collider: ColliderRef::from_raw(hit.kind, hit.body, hit.link),
            fraction: hit.fraction,
            position: Point3::from(hit.position),
            normal: Vector3::from(hit.normal),
        }))
    }
}
