//! The PPO loss of cleanrl's ppo_continuous_action (clipped surrogate,
//! value loss, entropy bonus) and its gradient, two ways:
//!
//! - `autograd`: the loss built as cleanrl writes it, then `backward()`;
//!   the gradients land in each parameter's `.grad`. Easy to change.
//! - `analytic`: the same loss, its gradient written out by hand and returned
//!   flat. The default: these networks are so small that per-operation
//!   overhead, not arithmetic, is most of an update, and this way the MLPs
//!   are the only tensor work (their forward and backward: a few matrix
//!   products); the per-sample terms of the loss are plain loops over the
//!   minibatch's rows.
//!
//! Both give the same loss values and, up to float rounding, the same
//! gradients (tests below hold them to 1e-5 relative).
use tch::{Kind, Tensor};

use super::agent::{Agent, Mlp, LOG_2PI};

/// One minibatch gathered from the rollout: the observations as a tensor
/// (the networks' input), the rest as plain rows.
pub struct Minibatch {
    /// [rows, obs_dim].
    pub obs: Tensor,
    /// rows x act_dim, row-major.
    pub actions: Vec<f32>,
    pub old_logp: Vec<f32>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
}

impl Minibatch {
    /// The rows `idx` of a rollout (`obs_all` is its [rows, obs_dim] tensor).
    pub fn gather(obs_all: &Tensor, actions: &[f32], logp: &[f32], advantages: &[f32], returns: &[f32], idx: &[i64]) -> Minibatch {
        let act_dim = actions.len() / logp.len();
        Minibatch {
            obs: obs_all.index_select(0, &Tensor::from_slice(idx)),
            actions: gather_rows(actions, idx, act_dim),
            old_logp: gather_rows(logp, idx, 1),
            advantages: gather_rows(advantages, idx, 1),
            returns: gather_rows(returns, idx, 1),
        }
    }

    fn rows(&self) -> usize {
        self.old_logp.len()
    }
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
    let actions = Tensor::from_slice(&mb.actions).view([mb.rows() as i64, -1]);
    let (old_logp, advantages, returns) =
        (Tensor::from_slice(&mb.old_logp), Tensor::from_slice(&mb.advantages), Tensor::from_slice(&mb.returns));
    let (newlogp, entropy) = agent.log_prob_entropy(&mb.obs, &actions);
    let newvalue = agent.value(&mb.obs);
    let logratio = &newlogp - &old_logp;
    let ratio = logratio.exp();
    let (approx_kl, clipfrac) = kl_clipfrac(&logratio, &ratio, c.clip);
    let adv = normalized(&advantages);
    let pg1 = -&adv * &ratio;
    let pg2 = -&adv * ratio.clamp(1.0 - c.clip, 1.0 + c.clip);
    let pg_loss = pg1.max_other(&pg2).mean(Kind::Float);
    let v_loss = (&newvalue - &returns).square().mean(Kind::Float) * 0.5;
    let ent = entropy.mean(Kind::Float);
    let loss = &pg_loss - &ent * c.ent + &v_loss * c.vf;
    loss.backward();
    LossTerms { pg_loss: pg_loss.double_value(&[]), v_loss: v_loss.double_value(&[]), entropy: ent.double_value(&[]), approx_kl, clipfrac }
}

/// The same loss and its gradient by hand, flat in `Agent::parameters` order
/// (actor, critic, log_std). No autograd graph is built. Training steps by
/// halves (analytic.rs); this whole gradient is the tests' reference.
#[cfg(test)]
pub fn analytic(agent: &Agent, mb: &Minibatch, c: Coefs) -> (LossTerms, Tensor) {
    let a = actor_gradient(&agent.actor, &agent.log_std, &mb.obs, &mb.actions, &mb.old_logp, &mb.advantages, c);
    let (v_loss, g_critic) = critic_gradient(&agent.critic, &mb.obs, &mb.returns, c);
    let flat: Vec<f32> = a.weights.iter().chain(&g_critic).chain(&a.log_std).copied().collect();
    (LossTerms { v_loss, ..a.terms }, Tensor::from_slice(&flat))
}

/// The rows `idx` of row-major data `width` values wide, in that order.
pub(crate) fn gather_rows(v: &[f32], idx: &[i64], width: usize) -> Vec<f32> {
    idx.iter().flat_map(|&i| v[i as usize * width..(i as usize + 1) * width].iter().copied()).collect()
}

/// A float tensor's values, flat.
pub(crate) fn to_vec(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.flatten(0, -1)).expect("float tensor")
}

/// The actor's half of the analytic gradient.
pub(crate) struct ActorGradient {
    /// Every term but `v_loss` (zero here).
    pub terms: LossTerms,
    /// The actor MLP's parameters' gradient, flat in their name order.
    pub weights: Vec<f32>,
    pub log_std: Vec<f32>,
}

/// The surrogate, KL, clip fraction and entropy over a minibatch (rows of
/// `obs`, with their actions, old log-probabilities and advantages) and their
/// gradient with respect to the actor and the log-std.
pub(crate) fn actor_gradient(
    actor: &Mlp,
    log_std: &Tensor,
    obs: &Tensor,
    actions: &[f32],
    old_logp: &[f32],
    advantages: &[f32],
    c: Coefs,
) -> ActorGradient {
    tch::no_grad(|| {
        let trace = actor.trace(obs);
        let mean = to_vec(&trace.out);
        let log_std = to_vec(log_std);
        let (b, a) = (old_logp.len(), log_std.len());
        let bf = b as f64;
        let std: Vec<f64> = log_std.iter().map(|&s| f64::from(s).exp()).collect();
        let sum_log_std: f64 = log_std.iter().map(|&s| f64::from(s)).sum();
        let adv = normalized_rows(advantages);
        let (mut kl, mut clipped, mut pg_sum) = (0.0, 0.0, 0.0);
        let mut d_mean_pre = vec![0.0f32; b * a];
        let mut d_log_std = vec![0.0f64; a];
        let mut z = vec![0.0f64; a];
        for i in 0..b {
            // logp = sum(-z^2 / 2 - log_std - ln(2 pi) / 2), z = (a - mean) / std.
            let mut logp = -sum_log_std - 0.5 * LOG_2PI * a as f64;
            for k in 0..a {
                z[k] = (f64::from(actions[i * a + k]) - f64::from(mean[i * a + k])) / std[k];
                logp -= 0.5 * z[k] * z[k];
            }
            let logratio = logp - f64::from(old_logp[i]);
            let ratio = logratio.exp();
            kl += (ratio - 1.0) - logratio;
            clipped += f64::from(u8::from((ratio - 1.0).abs() > c.clip));
            let pg1 = -adv[i] * ratio;
            let pg2 = -adv[i] * ratio.clamp(1.0 - c.clip, 1.0 + c.clip);
            pg_sum += pg1.max(pg2);
            // max(pg1, pg2) passes its gradient through pg1 where pg1 is
            // larger, and in full where they tie (inside the clip range, where
            // the clamp passes it too); where pg2 is larger the clamp is
            // active: zero. dlogp/dmean = z / std, dlogp/dlog_std = z^2 - 1.
            let d_logp = if pg1 >= pg2 { -adv[i] * ratio / bf } else { 0.0 };
            for k in 0..a {
                let m = f64::from(mean[i * a + k]);
                d_mean_pre[i * a + k] = (d_logp * z[k] / std[k] * (1.0 - m * m)) as f32;
                d_log_std[k] += d_logp * (z[k] * z[k] - 1.0);
            }
        }
        let d_pre = Tensor::from_slice(&d_mean_pre).view([b as i64, a as i64]);
        let weights = actor.backward(obs, &trace, &d_pre).iter().flat_map(to_vec).collect();
        // The entropy, sum(log_std) + const, adds -ent_coef to each log-std's gradient.
        let entropy = sum_log_std + 0.5 * (1.0 + LOG_2PI) * a as f64;
        ActorGradient {
            terms: LossTerms { pg_loss: pg_sum / bf, v_loss: 0.0, entropy, approx_kl: kl / bf, clipfrac: clipped / bf },
            weights,
            log_std: d_log_std.iter().map(|g| (g - c.ent) as f32).collect(),
        }
    })
}

/// The value loss, 0.5 * mean((v - ret)^2), and its gradient with respect to
/// the critic (weighted by vf_coef), flat in the parameters' name order.
pub(crate) fn critic_gradient(critic: &Mlp, obs: &Tensor, returns: &[f32], c: Coefs) -> (f64, Vec<f32>) {
    tch::no_grad(|| {
        let trace = critic.trace(obs);
        let value = to_vec(&trace.out);
        let bf = returns.len() as f64;
        let (mut v_sum, mut d_value) = (0.0, vec![0.0f32; returns.len()]);
        for i in 0..returns.len() {
            let err = f64::from(value[i]) - f64::from(returns[i]);
            v_sum += err * err;
            d_value[i] = (c.vf * err / bf) as f32;
        }
        let d_value = Tensor::from_slice(&d_value).view([returns.len() as i64, 1]);
        let g = critic.backward(obs, &trace, &d_value).iter().flat_map(to_vec).collect();
        (0.5 * v_sum / bf, g)
    })
}

/// Advantages normalized over the minibatch as `normalized` does (unbiased std).
fn normalized_rows(adv: &[f32]) -> Vec<f64> {
    let n = adv.len();
    if n < 2 {
        return adv.iter().map(|&x| f64::from(x)).collect();
    }
    let mean = adv.iter().map(|&x| f64::from(x)).sum::<f64>() / n as f64;
    let var = adv.iter().map(|&x| (f64::from(x) - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let denom = var.sqrt() + 1e-8;
    adv.iter().map(|&x| (f64::from(x) - mean) / denom).collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::learn::adam::Adam;
    use crate::rl::checkpoint::AgentShape;

    /// Moves every parameter by N(0, scale), off SB3's near-zero actor head,
    /// so that every layer's gradient is non-trivial (the caller holds
    /// `torch_rng` and has seeded).
    pub(crate) fn perturb(agent: &Agent, scale: f64) {
        tch::no_grad(|| {
            for (_, mut p) in agent.parameters() {
                let _ = p.g_add_(&(p.randn_like() * scale));
            }
        });
    }

    /// A random minibatch for `agent` (the caller holds `torch_rng`).
    pub(crate) fn minibatch(rows: i64, obs_dim: i64, act_dim: i64, agent: &Agent, spread: f64) -> Minibatch {
        let f = (Kind::Float, tch::Device::Cpu);
        let obs = Tensor::randn([rows, obs_dim], f);
        // Actions near the mean, old log-probs shifted so that some ratios
        // fall outside the clip range on both sides.
        let actions = tch::no_grad(|| agent.mean(&obs) + Tensor::randn([rows, act_dim], f) * 0.7);
        let (logp, _) = tch::no_grad(|| agent.log_prob_entropy(&obs, &actions));
        let old_logp = &logp + Tensor::randn([rows], f) * spread;
        Minibatch {
            obs,
            actions: to_vec(&actions),
            old_logp: to_vec(&old_logp),
            advantages: to_vec(&Tensor::randn([rows], f)),
            returns: to_vec(&Tensor::randn([rows], f)),
        }
    }

    fn autograd_flat(agent: &Agent, mb: &Minibatch, c: Coefs) -> (LossTerms, Tensor) {
        let params = agent.parameters();
        Adam::zero_grad(&params);
        let terms = autograd(agent, mb, c);
        let g: Vec<Tensor> = params.iter().map(|(_, p)| p.grad().reshape([-1])).collect();
        (terms, Tensor::cat(&g, 0))
    }

    fn assert_terms_close(a: &LossTerms, b: &LossTerms) {
        for (name, x, y) in [
            ("pg", a.pg_loss, b.pg_loss),
            ("v", a.v_loss, b.v_loss),
            ("ent", a.entropy, b.entropy),
            ("kl", a.approx_kl, b.approx_kl),
            ("clipfrac", a.clipfrac, b.clipfrac),
        ] {
            assert!((x - y).abs() <= 1e-6 * x.abs().max(1.0), "{name}: {x} vs {y}");
        }
    }

    #[test]
    fn analytic_gradient_equals_autograd() {
        let _rng = crate::learn::agent::torch_rng();
        tch::manual_seed(3);
        let agent = Agent::new(AgentShape { obs_dim: 15, act_dim: 7, hidden: 64 }, -0.3);
        perturb(&agent, 0.3);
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
                // And each parameter's gradient is right relative to its own size.
                let d = (gn.narrow(0, off, n) - ga.narrow(0, off, n)).abs().max().double_value(&[]);
                assert!(d <= 1e-5 * part, "spread {spread}, {name}: max |analytic - autograd| {d} vs max |grad| {part}");
                off += n;
            }
        }
    }

    #[test]
    fn a_single_row_minibatch_skips_advantage_normalization() {
        let _rng = crate::learn::agent::torch_rng();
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
