//! Safe Rust over `bullet-sys`: a [`World`] that owns one Bullet world with
//! PyBullet 3.2.7's settings, shapes, rigid bodies and multibodies behind
//! small `Copy` handles, joint motors with PyBullet's control semantics, and
//! contact, closest-point and ray queries.
//!
//! This module and `bullet-sys` are the only places that touch raw pointers;
//! every `unsafe` block here carries a `// SAFETY:` line. Nothing here knows
//! about robots, URDF files or tasks.

mod bodies;
mod error;
mod multibody;
mod pose;
mod queries;
mod shapes;
mod world;

pub use bodies::{BodyHandle, BodyKind, Material, RigidBodyDesc};
pub use error::PhysicsError;
pub use multibody::{ControlMode, JointKind, LinkDesc, MotorCommand, MultiBodyDesc, MultiBodyHandle, DEFAULT_POSITION_GAIN};
pub use pose::{pose_from_raw, pose_to_raw};
pub use queries::{ColliderRef, Contact, RayHit};
pub use shapes::{ShapeDesc, ShapeHandle};
pub use world::{PhysicsProfile, World, WorldParams};

/// Result of a physics call.
pub type Result<T> = std::result::Result<T, PhysicsError>;
