//! Scenes built in a physics world: the reference scene of the parity tests
//! and benchmarks, and the conveyor cell (belt, object catalogue,
//! randomization, bins). Scenes own handles into their world; they know
//! nothing of learning or of the scripted task.

pub mod bins;
pub mod cell;
pub mod config;
pub mod conveyor;
pub mod objects;
pub mod reference;

pub use cell::{Cell, CellObject, ObjectState, SpawnVelocity};
pub use config::{EpisodeSpec, Range, SceneConfig};
pub use objects::{ObjectKind, ObjectShape, ObjectSpec};
pub use reference::ReferenceScene;

use crate::physics::PhysicsError;
use crate::robot::RobotError;

/// Errors of scene building and stepping.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error(transparent)]
    Physics(#[from] PhysicsError),
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error("the cell has no object (reset it with an episode first)")]
    NoObject,
}
