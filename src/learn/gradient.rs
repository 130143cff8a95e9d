//! The update's one step, behind one small interface (`Step`): a
//! minibatch's PPO loss, its gradient clipped to a global norm (PyTorch's
//! clip_grad_norm_), and an Adam step. Two implementations, chosen by
//! `ppo.gradients` (ppo.rs's `with_steps`):
//!
//! - `autograd` (here): the loss as cleanrl writes it, `backward()`, Adam
//!   over the gradients torch left in `.grad`. Easy to change.
//! - `analytic` (analytic.rs, the default): the same gradient by hand, the
//!   actor's and the critic's halves on two threads.
//!
//! Both take the same steps up to float rounding (analytic.rs's tests).
use tch::Tensor;

use super::adam::Adam;
use super::agent::Agent;
use super::loss::{autograd, Coefs, LossTerms, Minibatch};

/// One gradient step of the update.
pub trait Step {
    /// Steps the agent on the rollout's rows `rows` (one minibatch) and
    /// returns the minibatch's loss terms.
    fn step(&mut self, rows: &[i64]) -> LossTerms;
}

/// The rollout, flat, as the update reads it.
pub struct Batch<'a> {
    /// [rows, obs_dim].
    pub obs: &'a Tensor,
    /// rows x act_dim.
    pub actions: &'a [f32],
    pub logprobs: &'a [f32],
    pub advantages: &'a [f32],
    pub returns: &'a [f32],
}

impl Batch<'_> {
    /// The minibatch of rows `idx`.
    pub fn gather(&self, idx: &[i64]) -> Minibatch {
        Minibatch::gather(self.obs, self.actions, self.logprobs, self.advantages, self.returns, idx)
    }
}

/// Settings of every step.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub coefs: Coefs,
    pub max_grad_norm: f64,
    /// The analytic halves on two threads (the same bits as on one).
    pub two_threads: bool,
}

/// Runs `body` with autograd steps over `batch`; the agent's parameters
/// and Adam's state move with every step.
pub fn with_autograd_steps<R>(agent: &mut Agent, adam: &mut Adam, batch: &Batch, s: Settings, body: impl FnOnce(&mut dyn Step) -> R) -> R {
    let params = agent.parameters();
    body(&mut AutogradStep { agent, adam, batch, params, s })
}

/// cleanrl's step: `optimizer.zero_grad(); loss.backward();
/// clip_grad_norm_(...); optimizer.step()`.
struct AutogradStep<'a> {
    agent: &'a mut Agent,
    adam: &'a mut Adam,
    batch: &'a Batch<'a>,
    params: Vec<(String, Tensor)>,
    s: Settings,
}

impl Step for AutogradStep<'_> {
    fn step(&mut self, rows: &[i64]) -> LossTerms {
        let minibatch = self.batch.gather(rows);
        Adam::zero_grad(&self.params);
        let terms = autograd(self.agent, &minibatch, self.s.coefs);
        self.adam.step_clipped(&self.params, &mut self.agent.flat, self.s.max_grad_norm);
        terms
    }
}
