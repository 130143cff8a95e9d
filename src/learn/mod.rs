//! The learner in tch (the `torch` feature: the whole module). PPO is
//! ppo.rs, read top to bottom like cleanrl (rollout, GAE, the update's
//! loop); a minibatch's gradient step is gradient.rs's `Step` (autograd
//! there, the analytic gradient on two threads in analytic.rs); our Adam
//! (adam.rs, its state checkpointed); where a run starts (resume.rs); a
//! run's setup, error and files (run.rs, logger.rs, weights.rs,
//! in_flight.rs). SAC, TD3 and DDPG beside it (offpolicy_train.rs the loop,
//! offpolicy_nets.rs the networks, offpolicy.rs the tested pieces). Sees the
//! vectorized env and `crate::rl` (settings, checkpoint layout,
//! normalization), never Bullet.

mod adam;
mod agent;
mod analytic;
mod gradient;
mod in_flight;
mod logger;
mod loss;
pub mod offpolicy;
mod offpolicy_nets;
mod offpolicy_train;
mod ppo;
mod resume;
mod rollout;
mod run;
mod weights;

pub use logger::{plot_curve, read_curve, read_scalars, UpdateStats};
pub use offpolicy_train::train as train_offpolicy;
pub use ppo::train;
pub use resume::load_policy;
pub use run::{TrainError, TrainSetup, TrainSummary};
