//! Robots: URDF import following PyBullet's rules, the Panda, and
//! kinematics (forward, Jacobian, damped-least-squares IK) in nalgebra.
//! This module owns no world; it adds models to the worlds it is given.

mod collision;
mod error;
mod kinematics;
mod model;
mod panda;
mod spawn;
mod urdf;

pub use collision::{classify, Collision, CollisionKind, Role};
pub use error::RobotError;
pub use kinematics::{jacobian, link_frames, IkParams};
pub use model::{Geometry, JointModel, JointType, LinkModel, RobotModel, VisualModel};
pub use panda::{assets_dir, Panda, PandaInstance, FINGERS_OPEN_M, READY_Q};
pub use spawn::{SpawnOptions, SpawnedRobot};
