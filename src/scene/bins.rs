//! Placement bins, one per object class, on the table beside the conveyor
//! within the Panda's reach, and the test of whether an object lies in one.
use nalgebra::{Isometry3, Point3, Vector3};

use super::objects::ObjectKind;
use crate::physics::{BodyHandle, BodyKind, Result, RigidBodyDesc, ShapeDesc, World};

/// Inner footprint (m, square), wall height and thickness (m).
pub const BIN_INNER_M: f64 = 0.16;
pub const BIN_WALL_HEIGHT_M: f64 = 0.08;
pub const BIN_WALL_THICKNESS_M: f64 = 0.006;
/// Distance of every bin centre from the robot base (m).
pub const BIN_RADIUS_M: f64 = 0.45;

/// Bin direction (deg about z from the robot's x axis) per class: beside and
/// behind the robot, clear of the belt (x < 0.30) and within joint 1's +-170 deg.
pub fn bin_angle_deg(kind: ObjectKind) -> f64 {
    match kind {
        ObjectKind::Can => 70.0,
        ObjectKind::Carton => -70.0,
        ObjectKind::Apple => 115.0,
        ObjectKind::Prism => -115.0,
        ObjectKind::Cylinder => 160.0,
    }
}

/// One bin in a world.
#[derive(Debug, Clone, Copy)]
pub struct Bin {
    pub kind: ObjectKind,
    pub body: BodyHandle,
    /// Centre of the bin's floor on the table (world).
    pub center: Point3<f64>,
}

impl Bin {
    /// World centre of the bin for a class.
    pub fn center_of(kind: ObjectKind) -> Point3<f64> {
        let a = bin_angle_deg(kind).to_radians();
        Point3::new(BIN_RADIUS_M * a.cos(), BIN_RADIUS_M * a.sin(), 0.0)
    }

    /// Adds a static bin (floor + four walls, one compound) for a class.
    pub fn build(world: &mut World, kind: ObjectKind) -> Result<Bin> {
        let t = BIN_WALL_THICKNESS_M;
        let half_in = BIN_INNER_M / 2.0;
        let floor = world.add_shape(&ShapeDesc::Box { half_extents_m: Vector3::new(half_in + t, half_in + t, t / 2.0) })?;
        let wall_x = world.add_shape(&ShapeDesc::Box { half_extents_m: Vector3::new(t / 2.0, half_in + t, BIN_WALL_HEIGHT_M / 2.0) })?;
        let wall_y = world.add_shape(&ShapeDesc::Box { half_extents_m: Vector3::new(half_in + t, t / 2.0, BIN_WALL_HEIGHT_M / 2.0) })?;
        let h = BIN_WALL_HEIGHT_M / 2.0;
        let off = half_in + t / 2.0;
        let compound = world.add_compound(&[
            (floor, Isometry3::translation(0.0, 0.0, t / 2.0)),
            (wall_x, Isometry3::translation(off, 0.0, h)),
            (wall_x, Isometry3::translation(-off, 0.0, h)),
            (wall_y, Isometry3::translation(0.0, off, h)),
            (wall_y, Isometry3::translation(0.0, -off, h)),
        ])?;
        let center = Bin::center_of(kind);
        let body = world.add_body(&RigidBodyDesc::new(compound, BodyKind::Static, 0.0, Isometry3::translation(center.x, center.y, 0.0)))?;
        Ok(Bin { kind, body, center })
    }

    /// True when a point (an object's centre) is inside the bin's walls and
    /// below their top.
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        let half_in = BIN_INNER_M / 2.0;
        (p.x - self.center.x).abs() < half_in && (p.y - self.center.y).abs() < half_in && p.z < BIN_WALL_HEIGHT_M + 0.05 && p.z > 0.0
    }
}
