//! Scenes built in a physics world. For now: the reference scene every
//! parity test and benchmark uses. Scenes own handles, never the world.

pub mod reference;

pub use reference::{ReferenceScene, SceneError};
