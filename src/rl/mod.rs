//! The torch-free half of the learner: the `[ppo]` and `[offpolicy]`
//! settings, the checkpoint layout (files, state.json, the f32 conversion of
//! its tensors), the observation and reward normalization statistics, the
//! off-policy replay buffer, and `policy` (a checkpoint's policy in plain
//! Rust: what `eval`, `record` and `bench perception` act through, in every
//! build). The learner itself (PPO, SAC, TD3, DDPG in tch) is `crate::learn`.
//! Never touches Bullet or the env.

pub mod checkpoint;
mod config;
mod normalize;
mod policy;
mod replay;

pub use config::{Algo, DeterministicConfig, Gradients, OffPolicyConfig, PpoConfig, SacConfig};
pub use normalize::{RewardScaler, RunningMeanStd};
pub use policy::{Dense, Policy, PolicySnapshot, SavedPolicy};
pub use replay::{Batch, ReplayBuffer};
