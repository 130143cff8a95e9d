//! Vision in the loop: the camera -> detector -> localization -> correction
//! pipeline as a perception model of the env (`env::Perception`), so that
//! evaluation, training and the bindings put the camera in the loop the same
//! way. Renders the cell it is given; never steps or changes it. The
//! pipeline needs the detector (the `torch` feature); its statistics do not.

#[cfg(feature = "torch")]
mod pipeline;
mod stats;

#[cfg(feature = "torch")]
pub use pipeline::{CameraPipeline, PipelineOptions};
pub use stats::PipelineStats;

#[cfg(feature = "torch")]
use crate::perception::DetectorError;
#[cfg(feature = "torch")]
use crate::render::RenderError;
#[cfg(feature = "torch")]
use crate::scene::SceneError;

/// What can go wrong between a frame and a percept.
#[cfg(feature = "torch")]
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Detector(#[from] DetectorError),
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Physics(#[from] crate::physics::PhysicsError),
    #[error(transparent)]
    Robot(#[from] crate::robot::RobotError),
    /// The pipeline's pieces do not fit together (a calibration for another
    /// camera, an occlusion out of range).
    #[error("{0}")]
    Setup(String),
}
