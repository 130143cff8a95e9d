//! A robot model added to a world the way PyBullet's loadURDF does: one
//! multibody, each link's collider built as BulletUrdfImporter builds it.
use std::sync::Arc;

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

use super::error::RobotError;
use super::kinematics::link_frames;
use super::model::{CollisionModel, Geometry, JointType, LinkModel, RobotModel};
use super::urdf::mesh_hulls;
use crate::physics::{JointKind, LinkDesc, MultiBodyDesc, MultiBodyHandle, ShapeDesc, ShapeHandle, World};

/// How to add a model to a world (PyBullet's loadURDF arguments).
#[derive(Debug, Clone, Copy)]
pub struct SpawnOptions {
    /// Pose of the root's URDF link frame in the world.
    pub base_pose: Isometry3<f64>,
    /// Fix the base (base mass becomes 0).
    pub fixed_base: bool,
    /// URDF_USE_SELF_COLLISION.
    pub self_collision: bool,
}

/// A model added to a world: its handle and what is needed to read link frames.
#[derive(Debug, Clone)]
pub struct SpawnedRobot {
    pub handle: MultiBodyHandle,
    /// Inertial frame of each link (index 0 = base), to turn Bullet's COM
    /// frames into URDF link frames: `link = com * inertial^-1`.
    pub inertials: Vec<Isometry3<f64>>,
    /// Mass and inertia diagonal Bullet uses for each link (index 0 = base).
    pub masses_kg: Vec<f64>,
    pub inertias_kgm2: Vec<Vector3<f64>>,
}

impl RobotModel {
    /// Adds the model to a world as one multibody, the way loadURDF does.
    pub fn spawn(&self, world: &mut World, opts: &SpawnOptions) -> Result<SpawnedRobot, RobotError> {
        let mut shapes = Vec::with_capacity(self.links.len());
        let mut masses = Vec::with_capacity(self.links.len());
        let mut inertias = Vec::with_capacity(self.links.len());
        for (i, link) in self.links.iter().enumerate() {
            let shape = link_shape(world, link)?;
            let mass = if i == 0 && opts.fixed_base { 0.0 } else { link.mass_kg };
            let inertia = if mass != 0.0 { world.shape_local_inertia(shape, mass)? } else { Vector3::zeros() };
            shapes.push(shape);
            masses.push(mass);
            inertias.push(inertia);
        }
        // URDF2Bullet inserts each collider at the link frame for q = 0.
        let zero_frames = link_frames(self, &opts.base_pose, &vec![0.0; self.joints.len()]);
        let mut links = Vec::with_capacity(self.joints.len());
        for (j, joint) in self.joints.iter().enumerate() {
            let child = j + 1;
            let parent_inertial = &self.links[joint.parent].inertial;
            let child_inertial = &self.links[child].inertial;
            let offset_in_a = parent_inertial.inverse() * joint.origin;
            let offset_in_b = child_inertial.inverse();
            let rot = offset_in_b.rotation * offset_in_a.rotation.inverse();
            links.push(LinkDesc {
                joint: match joint.kind {
                    JointType::Revolute | JointType::Continuous => JointKind::Revolute,
                    JointType::Prismatic => JointKind::Prismatic,
                    JointType::Fixed => JointKind::Fixed,
                },
                parent: joint.parent as i32 - 1,
                mass_kg: masses[child],
                inertia_kgm2: inertias[child],
                rot_parent_to_this: rot,
                axis: offset_in_b.rotation * joint.axis,
                parent_com_to_pivot_m: offset_in_a.translation.vector,
                pivot_to_com_m: -offset_in_b.translation.vector,
                disable_parent_collision: true,
                joint_damping: joint.damping,
                joint_friction: joint.friction,
                lower: if joint.has_limits() { joint.lower } else { 0.0 },
                upper: if joint.has_limits() { joint.upper } else { -1.0 },
                max_force: joint.effort,
                max_velocity: joint.velocity,
                collider: Some((shapes[child], self.links[child].material)),
                collider_initial_pose: zero_frames[child],
            });
        }
        let desc = MultiBodyDesc {
            fixed_base: masses[0] == 0.0,
            base_mass_kg: masses[0],
            base_inertia_kgm2: inertias[0],
            base_com_pose: opts.base_pose * self.links[0].inertial,
            base_collider: Some((shapes[0], self.links[0].material)),
            base_collider_initial_pose: zero_frames[0],
            links,
            self_collision: opts.self_collision,
        };
        let handle = world.add_multibody(&desc)?;
        Ok(SpawnedRobot { handle, inertials: self.links.iter().map(|l| l.inertial).collect(), masses_kg: masses, inertias_kgm2: inertias })
    }
}

/// PyBullet's hull of a URDF cylinder: 32 points on each cap.
fn cylinder_hull_points(radius: f64, length: f64) -> Vec<Point3<f64>> {
    let half = 0.5 * length;
    (0..32)
        .flat_map(|i| {
            // The angle fraction is computed in f32 in BulletUrdfImporter.
            let a = std::f64::consts::TAU * f64::from(i as f32 / 32.0f32);
            let (x, y) = (radius * a.sin(), radius * a.cos());
            [Point3::new(x, y, half), Point3::new(x, y, -half)]
        })
        .collect()
}

/// The collision shape of one element, as BulletUrdfImporter builds it.
fn element_shape(world: &mut World, element: &CollisionModel) -> Result<ShapeHandle, RobotError> {
    Ok(match &element.geometry {
        Geometry::Box { size_m } => world.add_shape(&ShapeDesc::Box { half_extents_m: size_m * 0.5 })?,
        Geometry::Sphere { radius_m } => world.add_shape(&ShapeDesc::Sphere { radius_m: *radius_m })?,
        Geometry::Capsule { radius_m, length_m } => world.add_shape(&ShapeDesc::CapsuleZ { radius_m: *radius_m, height_m: *length_m })?,
        Geometry::Cylinder { radius_m, length_m } => {
            world.add_shape(&ShapeDesc::ConvexHull { points_m: cylinder_hull_points(*radius_m, *length_m) })?
        }
        Geometry::Mesh { path, scale } => {
            let sets = match &element.hull_points {
                Some(sets) => sets.clone(),
                None => Arc::new(mesh_hulls(path, scale)?),
            };
            let mut hulls = Vec::with_capacity(sets.len());
            for points in sets.iter() {
                hulls.push((world.add_shape(&ShapeDesc::ConvexHull { points_m: points.clone() })?, Isometry3::identity()));
            }
            world.add_compound(&hulls)?
        }
    })
}

/// The link's collider: a compound of its elements at inertial^-1 * origin,
/// or the single element itself when it sits at the identity (URDF2Bullet).
fn link_shape(world: &mut World, link: &LinkModel) -> Result<ShapeHandle, RobotError> {
    let inv = link.inertial.inverse();
    let mut children = Vec::with_capacity(link.collisions.len());
    for c in &link.collisions {
        children.push((element_shape(world, c)?, inv * c.origin));
    }
    if children.len() == 1 && is_identity(&children[0].1) {
        return Ok(children[0].0);
    }
    Ok(world.add_compound(&children)?)
}

fn is_identity(p: &Isometry3<f64>) -> bool {
    p.translation.vector == Vector3::zeros() && p.rotation == UnitQuaternion::identity()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::urdf::tests::TWO_LINK;
    use std::path::Path;

    #[test]
    fn urdf_cylinder_is_a_64_point_hull() {
        let pts = cylinder_hull_points(0.05, 0.5);
        assert_eq!(pts.len(), 64);
        assert!(pts.iter().all(|p| ((p.x * p.x + p.y * p.y).sqrt() - 0.05).abs() < 1e-12));
        assert_eq!(pts[0], Point3::new(0.0, 0.05, 0.25));
    }

    #[test]
    fn spawned_model_gets_inertia_from_its_shapes() {
        let m = RobotModel::from_str(Path::new("two.urdf"), TWO_LINK).unwrap();
        let mut world = World::with_defaults().unwrap();
        let opts = SpawnOptions { base_pose: Isometry3::identity(), fixed_base: true, self_collision: false };
        let r = m.spawn(&mut world, &opts).unwrap();
        assert_eq!(world.num_links(r.handle).unwrap(), 2);
        assert_eq!(r.masses_kg[0], 0.0);
        // Link "arm": the file has no inertia; Bullet's box formula on the hull's AABB.
        assert!(r.inertias_kgm2[1].x > 0.0 && r.inertias_kgm2[1].x < 1.0);
        assert_eq!(r.inertias_kgm2[2], Vector3::zeros());
    }
}
