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
mod in_flight;
#[cfg(feature = "torch")]
mod logger;
#[cfg(feature = "torch")]
mod loss;
mod normalize;
#[cfg(feature = "torch")]
pub mod offpolicy;
#[cfg(feature = "torch")]
mod offpolicy_nets;
#[cfg(feature = "torch")]
mod offpolicy_train;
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

pub use checkpoint::{latest_state, resolve as resolve_checkpoint, CheckpointError, OffPolicyState, TrainState};
pub use config::{Algo, DeterministicConfig, Gradients, OffPolicyConfig, PpoConfig, SacConfig};
#[cfg(feature = "torch")]
pub use logger::{plot_curve, read_curve, read_scalars};
pub use normalize::RunningMeanStd;
#[cfg(feature = "torch")]
pub use offpolicy_train::train as train_offpolicy;
pub use policy::{AgentShape, Policy, PolicySnapshot, SavedPolicy};
#[cfg(feature = "torch")]
pub use ppo::{load_policy, train, TrainError, TrainSetup, TrainSummary, UpdateStats};
pub use replay::{Batch, ReplayBuffer};
