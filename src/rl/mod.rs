//! Reinforcement learning in tch: PPO (ppo.rs, read top to bottom like
//! cleanrl), the actor-critic, our Adam (its state is checkpointed), GAE,
//! running normalization, checkpoints and run logs. Never touches Bullet
//! directly: it sees only the vectorized environment. Only `config` (the
//! `[ppo]` settings) is built without the `torch` feature.

#[cfg(feature = "torch")]
mod adam;
#[cfg(feature = "torch")]
mod agent;
#[cfg(feature = "torch")]
mod checkpoint;
mod config;
#[cfg(feature = "torch")]
mod gae;
#[cfg(feature = "torch")]
mod logger;
#[cfg(feature = "torch")]
mod loss;
#[cfg(feature = "torch")]
mod normalize;
#[cfg(feature = "torch")]
mod ppo;
#[cfg(feature = "torch")]
mod rollout;
#[cfg(feature = "torch")]
mod update;

pub use config::{Gradients, PpoConfig};
#[cfg(feature = "torch")]
pub use logger::{plot_curve, read_curve, read_scalars};
#[cfg(feature = "torch")]
pub use ppo::{load_policy, policy_action, train, TrainError, TrainSetup, TrainSummary, UpdateStats};
