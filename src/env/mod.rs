//! Gymnasium-style grasping environment over the conveyor cell, its
//! perception models, and the vectorized version stepped on worker threads.
//! Knows nothing of the learner.

pub mod config;
pub mod grasp_env;
pub mod observation;
pub mod perception;
pub mod vec_env;

pub use config::{EnvConfig, EnvSpec, PerceptionConfig, RewardConfig};
pub use grasp_env::{BoxSpace, EnvError, GraspEnv, ResetInfo, Step, StepInfo, ACT_DIM};
pub use observation::{Observation, OBS_DIM};
pub use vec_env::{EpisodeEnd, VecEnv};
