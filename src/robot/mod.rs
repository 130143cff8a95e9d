//! Robots: URDF import following PyBullet's rules, the Panda, and
//! kinematics (forward, Jacobian, damped-least-squares IK) in nalgebra.
//! This module owns no world; it adds models to the worlds it is given.

pub mod collision;
mod error;
pub mod kinematics;
pub mod panda;
pub mod urdf;

pub use error::RobotError;
pub use panda::{Panda, PandaInstance};
pub use urdf::{Geometry, JointModel, JointType, LinkModel, RobotModel, SpawnOptions, SpawnedRobot, VisualModel};
