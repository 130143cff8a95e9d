//! What can go wrong in an episode.
use super::space::ACT_DIM;
use crate::scene::SceneError;

/// Errors of the environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("action has {got} values, expected {ACT_DIM}")]
    ActionSize { got: usize },
    #[error("action component {index} is not a number")]
    ActionNotFinite { index: usize },
    #[error("step() after the episode ended: call reset()")]
    StepAfterDone,
    /// The perception model failed (a camera frame that could not be
    /// rendered, a detector error).
    #[error("perception: {0}")]
    Perception(Box<dyn std::error::Error + Send + Sync>),
}

impl From<crate::robot::RobotError> for EnvError {
    fn from(e: crate::robot::RobotError) -> Self {
        EnvError::Scene(SceneError::Robot(e))
    }
}
