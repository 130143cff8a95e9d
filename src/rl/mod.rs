//! Reinforcement learning in tch: PPO (ppo.rs, read top to bottom like
//! cleanrl), the actor-critic, our Adam (its state is checkpointed), GAE,
//! running normalization, checkpoints and run logs. Never touches Bullet
//! directly: it sees only the vectorized environment. Only `config` (the
//! `[ppo]` settings) is built without the `torch` feature.

#[cfg(feature = "torch")]
pub mod adam;
#[cfg(feature = "torch")]
pub mod agent;
#[cfg(feature = "torch")]
pub mod checkpoint;
pub mod config;
pub mod gae;
#[cfg(feature = "torch")]
pub mod logger;
#[cfg(feature = "torch")]
pub mod loss;
pub mod normalize;
#[cfg(feature = "torch")]
pub mod ppo;
#[cfg(feature = "torch")]
pub mod rollout;
#[cfg(feature = "torch")]
pub mod update;

pub use config::{Gradients, PpoConfig};
#[cfg(feature = "torch")]
pub use ppo::{load_policy, policy_action, train, TrainError, TrainSetup, TrainSummary, UpdateStats};
