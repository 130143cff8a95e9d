//! The PPO loss of cleanrl's ppo_continuous_action (clipped surrogate,
//! value loss, entropy bonus) and its gradient, two ways:
//!
//! - `autograd`: the loss built as cleanrl writes it, then `backward()`;
//!   the gradients land in each parameter's `.grad`. Easy to change.
//! - `analytic`: the same loss, its gradient written out by hand (chain rule
//!   through both MLPs, no autograd graph) and returned flat. The default:
//!   these networks are so small that autograd's per-node bookkeeping, not
//!   arithmetic, is most of an update (about 3x the time here).
//!
//! Both give the same loss values and, up to float rounding, the same
//! gradients (tests below hold them to 1e-5 relative).
use tch::{Kind, Tensor};

use super::agent::{Agent, Mlp};

/// One minibatch, gathered from the rollout.
pub struct Minibatch {
    pub obs: Tensor,
    pub actions: Tensor,
    pub old_logp: Tensor,
    pub advantages: Tensor,
    pub returns: Tensor,
}

/// Loss coefficients (`[ppo]`).
#[derive(Debug, Clone, Copy)]
pub struct Coefs {
    pub clip: f64,
    pub ent: f64,
    pub vf: f64,
}

/// What an update logs, per minibatch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossTerms {
    pub pg_loss: f64,
    pub v_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clipfrac: f64,
}

/// Advantages normalized over the minibatch (cleanrl's norm_adv).
fn normalized(adv: &Tensor) -> Tensor {
    if adv.size()[0] > 1 {
        (adv - adv.mean(Kind::Float)) / (adv.std(true) + 1e-8)
    } else {
        adv.shallow_clone()
    }
}

/// approx_kl ((r - 1) - log r, Schulman's k3 estimator) and the clipped fraction.
fn kl_clipfrac(logratio: &Tensor, ratio: &Tensor, clip: f64) -> (f64, f64) {
    tch::no_grad(|| {
        let kl = ((ratio - 1.0) - logratio).mean(Kind::Float).double_value(&[]);
        let cf = (ratio - 1.0).abs().gt(clip).to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
        (kl, cf)
    })
}

/// The loss as cleanrl writes it; `backward()` fills the parameters' `.grad`
/// (which the caller zeroes first).
pub fn autograd(agent: &Agent, mb: &Minibatch, c: Coefs) -> LossTerms {
    let (newlogp, entropy) = agent.log_prob_entropy(&mb.obs, &mb.actions);
    let newvalue = agent.value(&mb.obs);
    let logratio = &newlogp - &mb.old_logp;
    let ratio = logratio.exp();
    let (approx_kl, clipfrac) = kl_clipfrac(&logratio, &ratio, c.clip);
    let adv = normalized(&mb.advantages);
    let pg1 = -&adv * &ratio;
    let pg2 = -&adv * ratio.clamp(1.0 - c.clip, 1.0 + c.clip);
    let pg_loss = pg1.max_other(&pg2).mean(Kind::Float);
    let v_loss = (&newvalue - &mb.returns).square().mean(Kind::Float) * 0.5;
    let ent = entropy.mean(Kind::Float);
    let loss = &pg_loss - &ent * c.ent + &v_loss * c.vf;
    loss.backward();
    LossTerms {
        pg_loss: pg_loss.double_value(&[]),
        v_loss: v_loss.double_value(&[]),
        entropy: ent.double_value(&[]),
        approx_kl,
        clipfrac,
    }
}

/// The same loss and its gradient by hand, flat in `Agent::parameters` order
/// (actor, critic, log_std). No autograd graph is built.
pub fn analytic(agent: &Agent, mb: &Minibatch, c: Coefs) -> (LossTerms, Tensor) {
    let ActorGradient { pg_loss, approx_kl, clipfrac, layers: g_actor, log_std: d_log_std } = actor_gradient(agent, mb, c);
    let (v_loss, g_critic) = critic_gradient(&agent.critic, &mb.obs, &mb.returns, c.vf);
    let flat: Vec<Tensor> = g_actor.iter().chain(&g_critic).chain(std::iter::once(&d_log_std)).map(|g| g.reshape([-1])).collect();
    let entropy = tch::no_grad(|| agent.entropy().double_value(&[]));
    (LossTerms { pg_loss, v_loss, entropy, approx_kl, clipfrac }, Tensor::cat(&flat, 0))
}

struct ActorGradient {
    pg_loss: f64,
    approx_kl: f64,
    clipfrac: f64,
    layers: [Tensor; 6],
    log_std: Tensor,
}

/// The surrogate and entropy terms' gradient for the actor and the log-std.
fn actor_gradient(agent: &Agent, mb: &Minibatch, c: Coefs) -> ActorGradient {
    tch::no_grad(|| {
        let b = mb.obs.size()[0] as f64;
        let actor = agent.actor.trace(&mb.obs);
        let mean = &actor.out;
        let (newlogp, z) = agent.log_prob_of(mean, &mb.actions);
        let logratio = &newlogp - &mb.old_logp;
        let ratio = logratio.exp();
        let (approx_kl, clipfrac) = kl_clipfrac(&logratio, &ratio, c.clip);
        let adv = normalized(&mb.advantages);
        let pg1 = -&adv * &ratio;
        let pg2 = -&adv * ratio.clamp(1.0 - c.clip, 1.0 + c.clip);
        let pg_loss = pg1.max_other(&pg2).mean(Kind::Float).double_value(&[]);
        // max(pg1, pg2) passes its gradient through pg1 where pg1 is larger,
        // and in full where they tie (inside the clip range, where the clamp
        // passes it too); where pg2 is larger the clamp is active: zero.
        let d_logp = (-&adv * &ratio * pg1.ge_tensor(&pg2).to_kind(Kind::Float) / b).unsqueeze(-1);
        // logp = sum(-z^2 / 2 - log_std) - const, z = (a - mean) / std:
        // dlogp/dmean = z / std, dlogp/dlog_std = z^2 - 1; entropy adds 1 per dim.
        let d_mean = &d_logp * &z / agent.log_std.exp();
        let log_std = (&d_logp * (z.square() - 1.0)).sum_dim_intlist(0, false, Kind::Float) - c.ent;
        let d_pre = d_mean * (1.0 - mean.square());
        let layers = agent.actor.backward(&mb.obs, &actor, &d_pre);
        ActorGradient { pg_loss, approx_kl, clipfrac, layers, log_std }
    })
}

/// The value loss, 0.5 * mean((v - ret)^2), and the gradient of vf * that.
fn critic_gradient(critic: &Mlp, obs: &Tensor, returns: &Tensor, vf: f64) -> (f64, [Tensor; 6]) {
    tch::no_grad(|| {
        let b = obs.size()[0] as f64;
        let trace = critic.trace(obs);
        let err = trace.out.squeeze_dim(-1) - returns;
        let v_loss = (err.square().mean(Kind::Float) * 0.5).double_value(&[]);
        let d_value = (err * (vf / b)).unsqueeze(-1);
        (v_loss, critic.backward(obs, &trace, &d_value))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::adam::Adam;
    use crate::rl::agent::AgentShape;

    fn minibatch(rows: i64, obs_dim: i64, act_dim: i64, agent: &Agent, spread: f64) -> Minibatch {
        let f = (Kind::Float, tch::Device::Cpu);
        let obs = Tensor::randn([rows, obs_dim], f);
        // Actions near the mean, old log-probs shifted so that some ratios
        // fall outside the clip range on both sides.
        let actions = tch::no_grad(|| agent.mean(&obs) + Tensor::randn([rows, act_dim], f) * 0.7);
        let (logp, _) = tch::no_grad(|| agent.log_prob_entropy(&obs, &actions));
        let old_logp = &logp + Tensor::randn([rows], f) * spread;
        Minibatch { obs, actions, old_logp, advantages: Tensor::randn([rows], f), returns: Tensor::randn([rows], f) }
    }

    fn autograd_flat(agent: &Agent, mb: &Minibatch, c: Coefs) -> (LossTerms, Tensor) {
        let params = agent.parameters();
        Adam::zero_grad(&params);
        let terms = autograd(agent, mb, c);
        let g: Vec<Tensor> = params.iter().map(|(_, p)| p.grad().reshape([-1])).collect();
        (terms, Tensor::cat(&g, 0))
    }

    fn assert_terms_close(a: &LossTerms, b: &LossTerms) {
        for (name, x, y) in [("pg", a.pg_loss, b.pg_loss), ("v", a.v_loss, b.v_loss), ("ent", a.entropy, b.entropy), ("kl", a.approx_kl, b.approx_kl), ("clipfrac", a.clipfrac, b.clipfrac)] {
            assert!((x - y).abs() <= 1e-6 * x.abs().max(1.0), "{name}: {x} vs {y}");
        }
    }

    #[test]
    fn analytic_gradient_equals_autograd() {
        tch::manual_seed(3);
        let agent = Agent::new(AgentShape { obs_dim: 15, act_dim: 7, hidden: 64 }, -0.3);
        // Move the initial weights off SB3's near-zero actor head so every
        // layer's gradient is non-trivial.
        tch::no_grad(|| {
            for (_, mut p) in agent.parameters() {
                let _ = p.g_add_(&(p.randn_like() * 0.3));
            }
        });
        for (spread, ent) in [(0.05, 0.0), (0.5, 0.01), (2.0, 0.1)] {
            let c = Coefs { clip: 0.2, ent, vf: 0.5 };
            let mb = minibatch(256, 15, 7, &agent, spread);
            let (ta, ga) = autograd_flat(&agent, &mb, c);
            let (tn, gn) = analytic(&agent, &mb, c);
            assert_terms_close(&ta, &tn);
            assert!(ta.clipfrac > 0.0 || spread < 0.1, "the clipped branch is exercised");
            let scale = ga.abs().max().double_value(&[]);
            let diff = (&ga - &gn).abs().max().double_value(&[]);
            assert!(scale > 1e-3, "gradient not trivial");
            assert!(diff <= 1e-5 * scale, "spread {spread}: max |analytic - autograd| {diff} vs max |grad| {scale}");
            // Every parameter gets a gradient somewhere.
            let mut off = 0;
            for (name, p) in agent.parameters() {
                let n = p.numel() as i64;
                let part = gn.narrow(0, off, n).abs().max().double_value(&[]);
                assert!(part > 0.0, "{name}: zero gradient");
                off += n;
            }
        }
    }

    #[test]
    fn a_single_row_minibatch_skips_advantage_normalization() {
        tch::manual_seed(4);
        let agent = Agent::new(AgentShape { obs_dim: 3, act_dim: 2, hidden: 8 }, 0.0);
        let mb = minibatch(1, 3, 2, &agent, 0.1);
        let c = Coefs { clip: 0.2, ent: 0.0, vf: 0.5 };
        let (ta, ga) = autograd_flat(&agent, &mb, c);
        let (tn, gn) = analytic(&agent, &mb, c);
        assert_terms_close(&ta, &tn);
        assert!((&ga - &gn).abs().max().double_value(&[]) < 1e-6);
    }
}
