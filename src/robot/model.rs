//! A robot as a model: links, joints and their shapes as the URDF gives
//! them with PyBullet's import rules applied (urdf.rs fills it; spawn.rs adds
//! it to a world; kinematics.rs reads it).
use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Vector3};

use super::error::RobotError;
use crate::physics::Material;

/// URDF joint types that beltgrasp imports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointType {
    Revolute,
    /// Revolute without limits.
    Continuous,
    Prismatic,
    Fixed,
}

/// Geometry of a collision or visual element, with resolved mesh paths.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    Box { size_m: Vector3<f64> },
    Cylinder { radius_m: f64, length_m: f64 },
    Capsule { radius_m: f64, length_m: f64 },
    Sphere { radius_m: f64 },
    Mesh { path: PathBuf, scale: Vector3<f64> },
}

/// A visual element, kept for the renderer.
#[derive(Debug, Clone, PartialEq)]
pub struct VisualModel {
    /// Pose in the URDF link frame.
    pub origin: Isometry3<f64>,
    pub geometry: Geometry,
    /// RGBA from the material (white when none, as PyBullet).
    pub rgba: [f64; 4],
    /// Texture file of the material, if any.
    pub texture: Option<PathBuf>,
}

/// A collision element.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionModel {
    /// Pose in the URDF link frame.
    pub origin: Isometry3<f64>,
    pub geometry: Geometry,
    /// For meshes: the points of one convex hull per OBJ group, read once at
    /// load so that spawning into many worlds does not touch the disk.
    pub hull_points: Option<Arc<Vec<Vec<Point3<f64>>>>>,
}

/// One link of the model, in Bullet order (index 0 = the root).
#[derive(Debug, Clone)]
pub struct LinkModel {
    pub name: String,
    /// Mass in kg (1 when `<inertial>` is missing, as PyBullet).
    pub mass_kg: f64,
    /// Inertial (COM) frame in the URDF link frame, from `<inertial><origin>`.
    pub inertial: Isometry3<f64>,
    pub collisions: Vec<CollisionModel>,
    pub visuals: Vec<VisualModel>,
    /// Contact material: PyBullet's `<contact>` block or its defaults.
    pub material: Material,
}

/// One joint; joint `j` moves link `j + 1`.
#[derive(Debug, Clone)]
pub struct JointModel {
    pub name: String,
    pub kind: JointType,
    /// Index of the parent link in [`RobotModel::links`].
    pub parent: usize,
    /// Index of the child link (always this joint's index + 1).
    pub child: usize,
    /// Joint frame in the parent's URDF link frame.
    pub origin: Isometry3<f64>,
    /// Axis in the joint frame (not normalised, as PyBullet).
    pub axis: Vector3<f64>,
    /// Limits (rad or m). `lower > upper` means unlimited (PyBullet: 0, -1 when absent).
    pub lower: f64,
    pub upper: f64,
    /// Effort limit (N or N m) and velocity limit from `<limit>`.
    pub effort: f64,
    pub velocity: f64,
    pub damping: f64,
    pub friction: f64,
}

impl JointModel {
    /// True when the joint has one degree of freedom.
    pub fn is_movable(&self) -> bool {
        self.kind != JointType::Fixed
    }

    /// True when `lower <= upper`, i.e. Bullet gets a limit constraint.
    pub fn has_limits(&self) -> bool {
        self.kind != JointType::Continuous && self.lower <= self.upper
    }
}

/// A parsed robot, ready to be added to any number of worlds.
#[derive(Debug, Clone)]
pub struct RobotModel {
    pub name: String,
    /// Links in Bullet order: the root first, then depth-first pre-order with
    /// children in the order their joints are declared.
    pub links: Vec<LinkModel>,
    /// `joints[j]` joins `links[joints[j].parent]` to `links[j + 1]`.
    pub joints: Vec<JointModel>,
    /// The file the model came from.
    pub source: PathBuf,
}

impl RobotModel {
    /// Index of the joint with this name.
    pub fn joint_index(&self, name: &str) -> Result<usize, RobotError> {
        self.joints.iter().position(|j| j.name == name).ok_or_else(|| RobotError::UnknownName {
            robot: self.name.clone(),
            kind: "joint",
            name: name.to_string(),
        })
    }

    /// Index of the link with this name (0 = root).
    pub fn link_index(&self, name: &str) -> Result<usize, RobotError> {
        self.links.iter().position(|l| l.name == name).ok_or_else(|| RobotError::UnknownName {
            robot: self.name.clone(),
            kind: "link",
            name: name.to_string(),
        })
    }
}
