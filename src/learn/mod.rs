//! The learner in tch (the `torch` feature: the whole module): PPO (ppo.rs,
//! read top to bottom like cleanrl), the actor-critic, our Adam (its state is
//! checkpointed), GAE, checkpoints' tensors, the episodes in flight a PPO
//! checkpoint replays on resume, run logs; SAC, TD3 and DDPG beside it
//! (offpolicy_train.rs the loop, offpolicy_nets.rs the networks,
//! offpolicy.rs the tested pieces). Sees the vectorized env and `crate::rl`
//! (settings, checkpoint layout, normalization), never Bullet.

mod adam;
mod agent;
mod gae;
mod in_flight;
mod logger;
mod loss;
pub mod offpolicy;
mod offpolicy_nets;
mod offpolicy_train;
mod ppo;
mod rollout;
mod update;
mod weights;

pub use logger::{plot_curve, read_curve, read_scalars, UpdateStats};
pub use offpolicy_train::train as train_offpolicy;
pub use ppo::{load_policy, train, TrainError, TrainSetup, TrainSummary};
