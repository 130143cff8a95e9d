//! The actor-critic: separate actor and critic MLPs (2 x 64, ReLU; PAPER.md
//! Table 2), tanh on the actor's mean, a state-independent log-std, SB3's
//! orthogonal initialization (gain sqrt 2 hidden, 0.01 actor head, 1 critic head).
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

/// Network sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct AgentShape {
    pub obs_dim: i64,
    pub act_dim: i64,
    pub hidden: i64,
}

/// Actor and critic over one VarStore.
pub struct Agent {
    pub vs: nn::VarStore,
    pub shape: AgentShape,
    actor: nn::Sequential,
    critic: nn::Sequential,
    pub log_std: Tensor,
}

fn linear(p: nn::Path, i: i64, o: i64, gain: f64) -> nn::Linear {
    let cfg = nn::LinearConfig { ws_init: nn::Init::Orthogonal { gain }, bs_init: Some(nn::Init::Const(0.0)), bias: true };
    nn::linear(p, i, o, cfg)
}

impl Agent {
    /// A freshly initialised agent (torch's RNG must be seeded before).
    pub fn new(shape: AgentShape, log_std_init: f64) -> Agent {
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let root = vs.root();
        let h = shape.hidden;
        let g = std::f64::consts::SQRT_2;
        let a = root.clone() / "actor";
        let actor = nn::seq()
            .add(linear(&a / "l0", shape.obs_dim, h, g))
            .add_fn(|x| x.relu())
            .add(linear(&a / "l1", h, h, g))
            .add_fn(|x| x.relu())
            .add(linear(&a / "mean", h, shape.act_dim, 0.01))
            .add_fn(|x| x.tanh());
        let c = root.clone() / "critic";
        let critic = nn::seq()
            .add(linear(&c / "l0", shape.obs_dim, h, g))
            .add_fn(|x| x.relu())
            .add(linear(&c / "l1", h, h, g))
            .add_fn(|x| x.relu())
            .add(linear(&c / "value", h, 1, 1.0));
        let log_std = root.var("log_std", &[shape.act_dim], nn::Init::Const(log_std_init));
        Agent { vs, shape, actor, critic, log_std }
    }

    /// Mean action (tanh-bounded) for a batch of observations.
    pub fn mean(&self, obs: &Tensor) -> Tensor {
        self.actor.forward(obs)
    }

    /// State values, shape [batch].
    pub fn value(&self, obs: &Tensor) -> Tensor {
        self.critic.forward(obs).squeeze_dim(-1)
    }

    /// Log-probability of `actions` (summed over dimensions) and the entropy,
    /// under the diagonal Gaussian N(mean(obs), exp(log_std)).
    pub fn log_prob_entropy(&self, obs: &Tensor, actions: &Tensor) -> (Tensor, Tensor) {
        let mean = self.mean(obs);
        let std = self.log_std.exp();
        let z = (actions - &mean) / &std;
        let log2pi = (2.0 * std::f64::consts::PI).ln();
        let logp = (z.square() * -0.5 - &self.log_std - 0.5 * log2pi).sum_dim_intlist(-1, false, Kind::Float);
        let ent = (&self.log_std + 0.5 * (1.0 + log2pi)).sum(Kind::Float);
        let batch = obs.size()[0];
        (logp, ent.expand([batch], false))
    }

    /// Trainable parameters in a fixed order (actor, critic, log_std).
    pub fn parameters(&self) -> Vec<(String, Tensor)> {
        let mut v: Vec<(String, Tensor)> = self.vs.variables().into_iter().collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_prob_matches_the_gaussian_density() {
        tch::manual_seed(0);
        let agent = Agent::new(AgentShape { obs_dim: 3, act_dim: 2, hidden: 8 }, -0.5);
        let obs = Tensor::from_slice(&[0.1f32, -0.2, 0.3]).view([1, 3]);
        let mean = agent.mean(&obs);
        let act = &mean + 0.3;
        let (logp, ent) = agent.log_prob_entropy(&obs, &act);
        // Two dims, sigma = e^-0.5, each z = 0.3 / sigma.
        let sigma = (-0.5f64).exp();
        let z = 0.3 / sigma;
        let expect = 2.0 * (-0.5 * z * z - sigma.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln());
        assert!((logp.double_value(&[0]) - expect).abs() < 1e-5);
        let ent_expect = 2.0 * (-0.5 + 0.5 * (1.0 + (2.0 * std::f64::consts::PI).ln()));
        assert!((ent.double_value(&[0]) - ent_expect).abs() < 1e-5);
        assert!(mean.abs().max().double_value(&[]) < 1.0, "tanh-bounded mean");
    }
}
