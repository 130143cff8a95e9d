//! Scenes built in a physics world: the reference scene of the parity tests
//! and benchmarks, and the conveyor cell (belt, object catalogue,
//! randomization, bins). Scenes own handles into their world; they know
//! nothing of learning or of the scripted task.

mod bins;
mod cell;
mod config;
mod conveyor;
mod objects;
mod reference;

pub use cell::{add_object_body, Cell, CellObject, ObjectState, SpawnVelocity};
pub use config::{Axis, EpisodeSpec, RandomVibration, Range, SceneConfig, SpeedBand, Vibration, VibrationMode, MAX_SPEED_MPS};
pub use objects::{apple_hull, detector_class, prism_hull, ObjectKind, ObjectShape, ObjectSpec, Texture, DETECTOR_LABELS};
pub use reference::{ReferenceScene, CAN_HEIGHT_M, CAN_RADIUS_M};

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
pub use bins::{BIN_INNER_M, BIN_WALL_HEIGHT_M, BIN_WALL_THICKNESS_M};
pub use conveyor::{belt_to_world, BELT_LENGTH_M, BELT_TOP_Z_M, BELT_WIDTH_M, SURFACE_LENGTH_M};
