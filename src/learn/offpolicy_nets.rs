//! The off-policy learners' networks, as cleanrl builds them: an actor of
//! two hidden layers of ReLU units with a tanh-bounded action (SAC's with a
//! second, log-std head), Q-networks over (observation, action), a target
//! copy of each, and SAC's log-temperature, all in one VarStore so that a
//! checkpoint is one file. The actor's names are PPO's (`actor.l0`,
//! `actor.l1`, `actor.mean`), so `Policy` and `eval` read an off-policy
//! checkpoint as they read PPO's. Each trained group (actor, critics,
//! temperature) is one flat tensor under its own Adam.
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use super::adam::Adam;
use super::agent::alias_flat;
use super::loss::to_vec;
use super::offpolicy;
use crate::rl::Algo;

/// cleanrl's bounds on SAC's log-std.
const LOG_STD_MIN: f64 = -5.0;
const LOG_STD_MAX: f64 = 2.0;

/// PyTorch's default `nn.Linear` initialisation (what cleanrl's networks
/// start from): weight and bias uniform in +-1/sqrt(inputs).
fn linear(p: nn::Path, inputs: i64, outputs: i64) -> nn::Linear {
    let bound = 1.0 / (inputs as f64).sqrt();
    let init = nn::Init::Uniform { lo: -bound, up: bound };
    nn::linear(p, inputs, outputs, nn::LinearConfig { ws_init: init, bs_init: Some(init), bias: true })
}

/// The actor: obs -> 2 x hidden ReLU -> tanh(mean); SAC's also -> log-std.
pub struct Actor {
    l0: nn::Linear,
    l1: nn::Linear,
    mean: nn::Linear,
    log_std: Option<nn::Linear>,
}

impl Actor {
    fn new(p: nn::Path, obs_dim: i64, act_dim: i64, hidden: i64, stochastic: bool) -> Actor {
        Actor {
            l0: linear(&p / "l0", obs_dim, hidden),
            l1: linear(&p / "l1", hidden, hidden),
            mean: linear(&p / "mean", hidden, act_dim),
            log_std: stochastic.then(|| linear(&p / "log_std_head", hidden, act_dim)),
        }
    }

    fn hidden(&self, obs: &Tensor) -> Tensor {
        self.l1.forward(&self.l0.forward(obs).relu()).relu()
    }

    /// The deterministic action in [-1, 1] (TD3, DDPG; SAC's evaluation action).
    pub fn action(&self, obs: &Tensor) -> Tensor {
        self.mean.forward(&self.hidden(obs)).tanh()
    }

    /// SAC's sampled action and its log-probability, from the standard
    /// normal draws `eps` (cleanrl's `get_action`): log-std squashed into
    /// [LOG_STD_MIN, LOG_STD_MAX] by a tanh, then `offpolicy::squashed_gaussian`.
    pub fn sample(&self, obs: &Tensor, eps: &Tensor) -> (Tensor, Tensor) {
        let h = self.hidden(obs);
        let head = self.log_std.as_ref().expect("SAC's actor has a log-std head");
        let log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (head.forward(&h).tanh() + 1.0);
        offpolicy::squashed_gaussian(&self.mean.forward(&h), &log_std, eps)
    }
}

/// A Q-network: (obs, action) -> 2 x hidden ReLU -> Q.
pub struct QNet {
    l0: nn::Linear,
    l1: nn::Linear,
    q: nn::Linear,
}

impl QNet {
    fn new(p: nn::Path, obs_dim: i64, act_dim: i64, hidden: i64) -> QNet {
        QNet { l0: linear(&p / "l0", obs_dim + act_dim, hidden), l1: linear(&p / "l1", hidden, hidden), q: linear(&p / "q", hidden, 1) }
    }

    /// Q(s, a), shape [batch, 1].
    pub fn q(&self, obs: &Tensor, act: &Tensor) -> Tensor {
        let x = Tensor::cat(&[obs, act], 1);
        self.q.forward(&self.l1.forward(&self.l0.forward(&x).relu()).relu())
    }
}

/// One trained group of parameters (sorted by name), flat under its Adam.
pub struct Group {
    pub params: Vec<(String, Tensor)>,
    pub flat: Tensor,
    pub adam: Adam,
}

impl Group {
    fn new(vs: &nn::VarStore, prefixes: &[&str], lr: f64) -> Group {
        let params = named(vs, prefixes);
        let flat = alias_flat(&params);
        let mut adam = Adam::new(&params, lr);
        // PyTorch's Adam default, which cleanrl keeps.
        adam.eps = 1e-8;
        Group { params, flat, adam }
    }

    /// Zeroes the group's gradients, back-propagates `loss`, steps Adam
    /// (no clipping, as cleanrl). Gradients other groups received from
    /// `loss` stay until their own step zeroes them.
    pub fn minimize(&mut self, loss: &Tensor) {
        Adam::zero_grad(&self.params);
        loss.backward();
        self.adam.step_clipped(&self.params, &mut self.flat, f64::INFINITY);
    }

    /// The group's Adam moments as (name, tensor) pairs for a checkpoint.
    pub fn moments(&self, name: &str) -> [(String, Tensor); 2] {
        [(format!("{name}.m"), Tensor::from_slice(&self.adam.m)), (format!("{name}.v"), Tensor::from_slice(&self.adam.v))]
    }

    /// Restores the moments `moments` wrote; the error says what is wrong.
    pub fn set_moments(&mut self, name: &str, tensors: &[(String, Tensor)], step: i64) -> Result<(), String> {
        for (field, slot) in [("m", &mut self.adam.m), ("v", &mut self.adam.v)] {
            let key = format!("{name}.{field}");
            let t = tensors.iter().find(|(n, _)| *n == key).map(|(_, t)| t).ok_or_else(|| format!("no tensor {key}"))?;
            if t.size() != [slot.len() as i64] || t.kind() != Kind::Float {
                return Err(format!("{key} has shape {:?} ({:?}), expected [{}] (Float)", t.size(), t.kind(), slot.len()));
            }
            *slot = to_vec(t);
        }
        self.adam.step = step;
        Ok(())
    }
}

/// The variables of `vs` under any of `prefixes` (`"q1."`), sorted by name.
fn named(vs: &nn::VarStore, prefixes: &[&str]) -> Vec<(String, Tensor)> {
    let mut v: Vec<(String, Tensor)> = vs.variables().into_iter().filter(|(n, _)| prefixes.iter().any(|p| n.starts_with(p))).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// Everything an off-policy learner trains and targets.
pub struct Nets {
    pub vs: nn::VarStore,
    pub actor: Actor,
    pub q1: QNet,
    /// TD3's and SAC's second critic (DDPG has one).
    pub q2: Option<QNet>,
    /// TD3's and DDPG's target actor (SAC's targets are its critics only).
    pub target_actor: Option<Actor>,
    pub target_q1: QNet,
    pub target_q2: Option<QNet>,
    /// SAC's log-temperature, shape [1].
    pub log_alpha: Option<Tensor>,
    pub actor_group: Group,
    pub critic_group: Group,
    pub alpha_group: Option<Group>,
    /// (target, source) parameter lists, in matching order.
    target_critics: (Vec<Tensor>, Vec<Tensor>),
    target_actors: (Vec<Tensor>, Vec<Tensor>),
}

impl Nets {
    /// Fresh networks, the targets equal to their sources (torch's RNG must
    /// be seeded before, under `agent::torch_rng()`). `exploration_noise`
    /// is saved as `log_std` for TD3 and DDPG, so that `eval --stochastic`
    /// adds the noise they were trained with; `alpha` is SAC's initial temperature.
    pub fn new(algo: Algo, obs_dim: i64, act_dim: i64, hidden: i64, lr: f64, exploration_noise: f64, alpha: f64) -> Nets {
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let root = vs.root();
        let sac = algo == Algo::Sac;
        let twin = algo != Algo::Ddpg;
        let actor = Actor::new(&root / "actor", obs_dim, act_dim, hidden, sac);
        let q1 = QNet::new(&root / "q1", obs_dim, act_dim, hidden);
        let q2 = twin.then(|| QNet::new(&root / "q2", obs_dim, act_dim, hidden));
        let target_actor = (!sac).then(|| Actor::new(&root / "target_actor", obs_dim, act_dim, hidden, false));
        let target_q1 = QNet::new(&root / "target_q1", obs_dim, act_dim, hidden);
        let target_q2 = twin.then(|| QNet::new(&root / "target_q2", obs_dim, act_dim, hidden));
        let log_alpha = sac.then(|| root.var("log_alpha", &[1], nn::Init::Const(alpha.ln())));
        if !sac {
            let _ = root.var("log_std", &[act_dim], nn::Init::Const(exploration_noise.max(1e-8).ln())).set_requires_grad(false);
        }
        let actor_group = Group::new(&vs, &["actor."], lr);
        let critic_group = Group::new(&vs, &["q1.", "q2."], lr);
        let alpha_group = sac.then(|| Group::new(&vs, &["log_alpha"], lr));
        let pairs = |target: &[&str], source: &[&str]| {
            let t: Vec<Tensor> = named(&vs, target).into_iter().map(|(_, t)| t).collect();
            let s: Vec<Tensor> = named(&vs, source).into_iter().map(|(_, t)| t).collect();
            (t, s)
        };
        let target_critics = pairs(&["target_q1.", "target_q2."], &["q1.", "q2."]);
        let target_actors = if sac { (Vec::new(), Vec::new()) } else { pairs(&["target_actor."], &["actor."]) };
        let mut nets = Nets {
            vs,
            actor,
            q1,
            q2,
            target_actor,
            target_q1,
            target_q2,
            log_alpha,
            actor_group,
            critic_group,
            alpha_group,
            target_critics,
            target_actors,
        };
        nets.soft_update_critics(1.0);
        nets.soft_update_actor(1.0);
        nets
    }

    /// Polyak steps of the target critics and the target actor.
    pub fn soft_update_critics(&mut self, tau: f64) {
        offpolicy::soft_update(&mut self.target_critics.0, &self.target_critics.1, tau);
    }

    pub fn soft_update_actor(&mut self, tau: f64) {
        offpolicy::soft_update(&mut self.target_actors.0, &self.target_actors.1, tau);
    }

    /// The current temperature (SAC).
    pub fn alpha(&self) -> f64 {
        self.log_alpha.as_ref().map_or(0.0, |a| a.double_value(&[0]).exp())
    }

    /// The deterministic actions for a batch of (normalized) observations.
    pub fn act(&self, obs: &[f32], obs_dim: i64) -> Vec<f32> {
        let t = Tensor::from_slice(obs).view([obs.len() as i64 / obs_dim, obs_dim]);
        tch::no_grad(|| to_vec(&self.actor.action(&t)))
    }

    /// SAC's sampled actions for a batch of (normalized) observations.
    pub fn sample(&self, obs: &[f32], eps: &[f32], obs_dim: i64) -> Vec<f32> {
        let rows = obs.len() as i64 / obs_dim;
        let t = Tensor::from_slice(obs).view([rows, obs_dim]);
        let e = Tensor::from_slice(eps).view([rows, eps.len() as i64 / rows]);
        tch::no_grad(|| to_vec(&self.actor.sample(&t, &e).0))
    }

    /// All optimizer moments, for a checkpoint.
    pub fn moments(&self) -> Vec<(String, Tensor)> {
        let mut v: Vec<(String, Tensor)> =
            self.actor_group.moments("actor").into_iter().chain(self.critic_group.moments("critic")).collect();
        if let Some(g) = &self.alpha_group {
            v.extend(g.moments("alpha"));
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nets(algo: Algo) -> Nets {
        let _rng = super::super::agent::torch_rng();
        tch::manual_seed(3);
        Nets::new(algo, 5, 2, 16, 1e-3, 0.1, 0.2)
    }

    #[test]
    fn each_algorithm_has_its_networks_and_the_targets_start_equal() {
        for (algo, twin, target_actor) in [(Algo::Sac, true, false), (Algo::Td3, true, true), (Algo::Ddpg, false, true)] {
            let n = nets(algo);
            assert_eq!(n.q2.is_some(), twin, "{algo:?}");
            assert_eq!(n.target_actor.is_some(), target_actor, "{algo:?}");
            let obs = Tensor::randn([4, 5], (Kind::Float, tch::Device::Cpu));
            let act = Tensor::randn([4, 2], (Kind::Float, tch::Device::Cpu)).tanh();
            tch::no_grad(|| {
                assert!(n.q1.q(&obs, &act).allclose(&n.target_q1.q(&obs, &act), 0.0, 0.0, false));
                if let Some(t) = &n.target_actor {
                    assert!(t.action(&obs).allclose(&n.actor.action(&obs), 0.0, 0.0, false));
                }
            });
            // The groups own their parameters: the actor's 6 (SAC's 8), the critics' 6 each.
            assert_eq!(n.actor_group.params.len(), if algo == Algo::Sac { 8 } else { 6 });
            assert_eq!(n.critic_group.params.len(), if twin { 12 } else { 6 });
            assert!(n.critic_group.params.iter().all(|(name, _)| name.starts_with('q')));
        }
    }

    #[test]
    fn a_critic_step_moves_the_critics_only_and_the_target_follows_by_tau() {
        let mut n = nets(Algo::Td3);
        let obs = Tensor::randn([8, 5], (Kind::Float, tch::Device::Cpu));
        let act = Tensor::randn([8, 2], (Kind::Float, tch::Device::Cpu)).tanh();
        let actor_before = n.actor_group.flat.copy();
        let (q_before, t_before) = tch::no_grad(|| (n.q1.q(&obs, &act), n.target_q1.q(&obs, &act)));
        let loss = (n.q1.q(&obs, &act) - 10.0).square().mean(Kind::Float);
        n.critic_group.minimize(&loss);
        let q_after = tch::no_grad(|| n.q1.q(&obs, &act));
        assert!((q_after - &q_before).abs().max().double_value(&[]) > 1e-4, "the critic moved");
        assert!(n.actor_group.flat.allclose(&actor_before, 0.0, 0.0, false), "the actor did not");
        n.soft_update_critics(0.5);
        let t_half = tch::no_grad(|| n.target_q1.q(&obs, &act));
        assert!(!t_half.allclose(&t_before, 1e-6, 1e-6, false), "the target moved half way");
    }

    #[test]
    fn sac_samples_in_bounds_and_its_log_std_stays_in_cleanrls_range() {
        let n = nets(Algo::Sac);
        let obs = Tensor::randn([64, 5], (Kind::Float, tch::Device::Cpu)) * 10.0;
        let eps = Tensor::randn([64, 2], (Kind::Float, tch::Device::Cpu));
        let (a, logp) = tch::no_grad(|| n.actor.sample(&obs, &eps));
        assert!(a.abs().max().double_value(&[]) <= 1.0);
        assert_eq!(logp.size(), vec![64, 1]);
        assert!(bool::try_from(logp.isfinite().all()).unwrap());
        assert!((n.alpha() - 0.2).abs() < 1e-6);
    }
}
