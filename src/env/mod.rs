//! Gymnasium-style grasping environment over the conveyor cell, what the
//! policy is told about the object (its perception models), and the
//! vectorized version stepped on worker threads. Knows nothing of the learner.

mod config;
mod error;
mod grasp_env;
mod observation;
mod perception;
mod space;
mod vec_env;

pub use config::{EnvConfig, EnvSpec, PerceptionConfig, RewardConfig};
pub use error::EnvError;
pub use grasp_env::{Blowup, GraspEnv, ResetInfo, Step, StepInfo, MAX_JOINT_SPEED_RAD_S, MAX_OBJECT_SPEED_MPS};
pub use observation::{ObsLayout, Observation, MAX_OBS_DIM, OBS_DIM, SPEED_BOUND_MPS};
pub use perception::{FrameClock, Percept, Perception, SeenSpeed};
pub use space::{BoxSpace, ACT_DIM};
pub use vec_env::{episode_seed, AutoReset, EpisodeEnd, VecEnv};
