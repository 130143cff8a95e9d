//! Reinforcement learning in tch: PPO (ppo.rs, read top to bottom like
//! cleanrl), the actor-critic, our Adam (its state is checkpointed), GAE,
//! running normalization, checkpoints and run logs. Never touches Bullet
//! directly: it sees only the vectorized environment. Built without the
//! `torch` feature: `config` (the `[ppo]` settings), the checkpoint layout,
//! the normalization statistics and `policy` (a checkpoint's policy in plain
//! Rust, what `eval` acts through).

#[cfg(feature = "torch")]
mod adam;
#[cfg(feature = "torch")]
mod agent;
mod checkpoint;
mod config;
#[cfg(feature = "torch")]
mod gae;
#[cfg(feature = "torch")]
mod logger;
#[cfg(feature = "torch")]
mod loss;
mod normalize;
#[cfg(feature = "torch")]
pub mod offpolicy;
mod policy;
#[cfg(feature = "torch")]
mod ppo;
mod replay;
#[cfg(feature = "torch")]
mod rollout;
#[cfg(feature = "torch")]
mod update;
#[cfg(feature = "torch")]
mod weights;

pub use checkpoint::{CheckpointError, TrainState};
pub use config::{Gradients, PpoConfig};
#[cfg(feature = "torch")]
pub use logger::{plot_curve, read_curve, read_scalars};
pub use normalize::RunningMeanStd;
pub use policy::{AgentShape, Policy, PolicySnapshot, SavedPolicy};
#[cfg(feature = "torch")]
pub use ppo::{load_policy, train, TrainError, TrainSetup, TrainSummary, UpdateStats};
pub use replay::{Batch, ReplayBuffer};
