//! Typed errors of robot loading and kinematics.
use std::path::PathBuf;

use crate::physics::PhysicsError;

#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The URDF file could not be read.
    #[error("cannot read URDF {path}: {error}")]
    Read { path: PathBuf, error: std::io::Error },
    /// The URDF is not well-formed or not a URDF.
    #[error("malformed URDF {path}: {reason}")]
    Parse { path: PathBuf, reason: String },
    /// The URDF parses but its tree is unusable (no root, loops, unknown links).
    #[error("invalid URDF {path}: {reason}")]
    Structure { path: PathBuf, reason: String },
    /// A value in the URDF is out of range (negative mass, zero axis, ...).
    #[error("invalid URDF {path}: {element}: {reason}")]
    Value { path: PathBuf, element: String, reason: String },
    /// A mesh named by the URDF does not exist.
    #[error("URDF {urdf}: mesh {mesh} not found (looked for {resolved})")]
    MeshNotFound { urdf: PathBuf, mesh: String, resolved: PathBuf },
    /// A mesh exists but cannot be loaded.
    #[error("cannot load mesh {path}: {reason}")]
    Mesh { path: PathBuf, reason: String },
    /// Geometry the importer does not support.
    #[error("URDF {path}: link {link}: unsupported {what}")]
    Unsupported { path: PathBuf, link: String, what: String },
    /// A joint or link name that the model does not have.
    #[error("robot {robot} has no {kind} named {name}")]
    UnknownName { robot: String, kind: &'static str, name: String },
    /// Bullet refused the model.
    #[error(transparent)]
    Physics(#[from] PhysicsError),
}
