//! Reinforcement learning in tch: PPO (ppo.rs, read top to bottom like
//! cleanrl), the actor-critic, our Adam (its state is checkpointed), GAE,
//! running normalization, checkpoints and run logs. Never touches Bullet
//! directly: it sees only the vectorized environment.

pub mod adam;
pub mod agent;
pub mod checkpoint;
pub mod gae;
pub mod logger;
pub mod loss;
pub mod normalize;
pub mod ppo;
pub mod update;

pub use ppo::{load_policy, policy_action, train, PpoConfig, TrainError, TrainSetup, TrainSummary, UpdateStats};
