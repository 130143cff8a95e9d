//! Gymnasium-style grasping environment over the conveyor cell, its
//! perception models, and the vectorized version stepped on worker threads.
//! Knows nothing of the learner.

mod config;
mod grasp_env;
mod observation;
mod perception;
mod vec_env;

pub use config::{EnvConfig, EnvSpec, PerceptionConfig, RewardConfig};
pub use grasp_env::{
    Blowup, BoxSpace, EnvError, GraspEnv, ResetInfo, Step, StepInfo, ACT_DIM, MAX_JOINT_SPEED_RAD_S, MAX_OBJECT_SPEED_MPS,
};
pub use observation::{ObsLayout, Observation, MAX_OBS_DIM, OBS_DIM, SPEED_BOUND_MPS};
pub use perception::{FrameClock, Percept, Perception, SeenSpeed};
pub use vec_env::{episode_seed, AutoReset, EpisodeEnd, VecEnv};
