//! The actor-critic: separate actor and critic MLPs (2 x 64, ReLU; PAPER.md
//! Table 2), tanh on the actor's mean, a state-independent log-std, SB3's
//! orthogonal initialization (gain sqrt 2 hidden, 0.01 actor head, 1 critic head).
//!
//! Each MLP keeps its three layers so that `loss` can run the backward
//! pass by hand (`Mlp::trace` and `Mlp::backward`) as well as through autograd.
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use crate::rl::checkpoint::AgentShape;
use crate::rl::{Dense, PolicySnapshot};

/// Torch's random generator is global to the process. Whoever seeds it and
/// draws from it (weight initialisation, tests) holds this lock, so that
/// concurrent users (tests of one binary, two runs in one process) do not
/// interleave their draws and each gets what its seed says.
pub fn torch_rng() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// ln(2 pi), as `(2.0 * PI).ln()` gives it.
pub(crate) const LOG_2PI: f64 = 1.837_877_066_409_345_3;

/// Three linear layers with ReLU between them, and tanh on the output when
/// `tanh_out` (the actor's mean).
pub struct Mlp {
    pub layers: [nn::Linear; 3],
    pub tanh_out: bool,
}

/// The activations of one forward pass that the backward pass needs.
pub struct MlpTrace {
    /// Outputs of the two hidden ReLUs.
    pub hidden: [Tensor; 2],
    /// The network's output (after tanh when `tanh_out`).
    pub out: Tensor,
}

impl Mlp {
    /// The same network, sharing its parameters (tensors are Send, not Sync:
    /// another thread gets its own handles).
    pub fn shallow_clone(&self) -> Mlp {
        let layer = |l: &nn::Linear| nn::Linear { ws: l.ws.shallow_clone(), bs: l.bs.as_ref().map(Tensor::shallow_clone) };
        Mlp { layers: self.layers.each_ref().map(layer), tanh_out: self.tanh_out }
    }

    pub fn forward(&self, x: &Tensor) -> Tensor {
        self.trace(x).out
    }

    /// Forward pass keeping the hidden activations.
    pub fn trace(&self, x: &Tensor) -> MlpTrace {
        let [l0, l1, l2] = &self.layers;
        let h0 = l0.forward(x).relu();
        let h1 = l1.forward(&h0).relu();
        let y = l2.forward(&h1);
        let out = if self.tanh_out { y.tanh() } else { y };
        MlpTrace { hidden: [h0, h1], out }
    }

    /// Gradients of the six parameters given `d_pre`, dL/d(output layer's
    /// pre-activation), for the batch `x` traced in `trace`. Order: bias 0,
    /// weight 0, bias 1, weight 1, bias 2, weight 2 (the parameters' name order).
    pub fn backward(&self, x: &Tensor, trace: &MlpTrace, d_pre: &Tensor) -> [Tensor; 6] {
        let [_, l1, l2] = &self.layers;
        let [h0, h1] = &trace.hidden;
        let bias = |d: &Tensor| d.sum_dim_intlist(0, false, Kind::Float);
        let d2 = d_pre;
        let d1 = h1.threshold_backward(&d2.mm(&l2.ws), 0.0);
        let d0 = h0.threshold_backward(&d1.mm(&l1.ws), 0.0);
        [bias(&d0), d0.tr().mm(x), bias(&d1), d1.tr().mm(h0), bias(d2), d2.tr().mm(h1)]
    }
}

/// A torch layer's parameters as `Dense` takes them.
fn dense(l: &nn::Linear) -> Dense {
    let (outputs, inputs) = (l.ws.size()[0] as usize, l.ws.size()[1] as usize);
    let w = Vec::<f32>::try_from(l.ws.flatten(0, -1)).expect("float weight");
    let b = match &l.bs {
        Some(b) => Vec::<f32>::try_from(b.shallow_clone()).expect("float bias"),
        None => vec![0.0; outputs],
    };
    Dense::new(inputs, outputs, &w, b)
}

/// Actor and critic over one VarStore.
pub struct Agent {
    pub vs: nn::VarStore,
    pub shape: AgentShape,
    pub actor: Mlp,
    pub critic: Mlp,
    pub log_std: Tensor,
    /// Every parameter, flat in `parameters()` order; each parameter's data is
    /// a view into it, so an optimizer step is one operation on this tensor.
    pub flat: Tensor,
}

/// Copies `params` into one flat tensor and makes each parameter's data a
/// view of its slice (PyTorch's `param.data = flat[a:b].view(...)`), so that
/// an optimizer step is one operation on the flat tensor.
pub(crate) fn alias_flat(params: &[(String, Tensor)]) -> Tensor {
    let n: i64 = params.iter().map(|(_, p)| p.numel() as i64).sum();
    let flat = Tensor::zeros([n], (Kind::Float, tch::Device::Cpu));
    let mut offset = 0i64;
    tch::no_grad(|| {
        for (_, p) in params {
            let mut p = p.shallow_clone();
            let k = p.numel() as i64;
            let mut slice = flat.narrow(0, offset, k).view(p.size().as_slice());
            slice.copy_(&p);
            p.set_data(&slice);
            offset += k;
        }
    });
    flat
}

fn linear(p: nn::Path, i: i64, o: i64, gain: f64) -> nn::Linear {
    let cfg = nn::LinearConfig { ws_init: nn::Init::Orthogonal { gain }, bs_init: Some(nn::Init::Const(0.0)), bias: true };
    nn::linear(p, i, o, cfg)
}

impl Agent {
    /// A freshly initialised agent (torch's RNG must be seeded before, under
    /// `torch_rng()`).
    pub fn new(shape: AgentShape, log_std_init: f64) -> Agent {
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let root = vs.root();
        let h = shape.hidden;
        let g = std::f64::consts::SQRT_2;
        let a = root.clone() / "actor";
        let actor = Mlp {
            layers: [linear(&a / "l0", shape.obs_dim, h, g), linear(&a / "l1", h, h, g), linear(&a / "mean", h, shape.act_dim, 0.01)],
            tanh_out: true,
        };
        let c = root.clone() / "critic";
        let critic = Mlp {
            layers: [linear(&c / "l0", shape.obs_dim, h, g), linear(&c / "l1", h, h, g), linear(&c / "value", h, 1, 1.0)],
            tanh_out: false,
        };
        let log_std = root.var("log_std", &[shape.act_dim], nn::Init::Const(log_std_init));
        let flat = Tensor::zeros([0], (Kind::Float, tch::Device::Cpu));
        let mut agent = Agent { vs, shape, actor, critic, log_std, flat };
        agent.flat = agent.alias_parameters();
        agent
    }

    /// Copies `from`'s parameters into this agent, whose first layers may
    /// take more inputs than `from`'s (same hidden and action sizes): their
    /// extra input columns are zeroed, so the widened networks compute what
    /// `from`'s did until training finds a use for the new inputs.
    pub fn copy_widened(&mut self, from: &Agent) -> Result<(), String> {
        let (a, b) = (from.shape, self.shape);
        if a.hidden != b.hidden || a.act_dim != b.act_dim || a.obs_dim > b.obs_dim {
            return Err(format!("network {a:?} cannot be widened into {b:?}"));
        }
        let src = from.vs.variables();
        tch::no_grad(|| {
            for (name, dst) in self.vs.variables() {
                let s = src.get(&name).ok_or_else(|| format!("no parameter {name}"))?;
                let (ds, ss) = (dst.size(), s.size());
                if ds == ss {
                    dst.shallow_clone().copy_(s);
                } else if ds.len() == 2 && ss.len() == 2 && ds[0] == ss[0] && ds[1] > ss[1] {
                    dst.narrow(1, 0, ss[1]).copy_(s);
                    let _ = dst.narrow(1, ss[1], ds[1] - ss[1]).zero_();
                } else {
                    return Err(format!("parameter {name} is {ss:?}, this network's {ds:?}"));
                }
            }
            Ok(())
        })
    }

    fn alias_parameters(&self) -> Tensor {
        alias_flat(&self.parameters())
    }

    /// The networks' weights as they are now, for `PolicySnapshot`'s forward.
    pub fn snapshot(&self) -> PolicySnapshot {
        let layers = |m: &Mlp| m.layers.each_ref().map(dense);
        PolicySnapshot { actor: layers(&self.actor), critic: layers(&self.critic) }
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
        let (logp, _) = self.log_prob_of(&self.mean(obs), actions);
        let batch = obs.size()[0];
        (logp, self.entropy().expand([batch], false))
    }

    /// Log-probability of `actions` under N(mean, exp(log_std)), summed over
    /// dimensions, and the standardized residual z = (actions - mean) / std.
    pub fn log_prob_of(&self, mean: &Tensor, actions: &Tensor) -> (Tensor, Tensor) {
        let z = (actions - mean) / self.log_std.exp();
        let logp = (z.square() * -0.5 - &self.log_std - 0.5 * LOG_2PI).sum_dim_intlist(-1, false, Kind::Float);
        (logp, z)
    }

    /// Entropy of the Gaussian (the same for every observation).
    pub fn entropy(&self) -> Tensor {
        (&self.log_std + 0.5 * (1.0 + LOG_2PI)).sum(Kind::Float)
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
        let _rng = torch_rng();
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

    #[test]
    fn the_snapshot_forward_equals_torch() {
        let _rng = torch_rng();
        tch::manual_seed(5);
        let agent = Agent::new(AgentShape { obs_dim: 15, act_dim: 7, hidden: 64 }, 0.0);
        // Weights and biases off their initial values, so every term counts.
        crate::learn::loss::tests::perturb(&agent, 0.2);
        let snap = agent.snapshot();
        for rows in [1i64, 3, 16, 256] {
            let obs = Tensor::randn([rows, 15], (Kind::Float, tch::Device::Cpu)) * 2.0;
            let flat = Vec::<f32>::try_from(obs.flatten(0, -1)).unwrap();
            let (mean, value) = tch::no_grad(|| (agent.mean(&obs), agent.value(&obs)));
            for (ours, torch) in [(snap.mean(&flat), mean), (snap.value(&flat), value)] {
                let torch = Vec::<f32>::try_from(torch.flatten(0, -1)).unwrap();
                assert_eq!(ours.len(), torch.len());
                let scale = torch.iter().fold(0.0f32, |a, v| a.max(v.abs()));
                let diff = ours.iter().zip(&torch).fold(0.0f32, |a, (x, y)| a.max((x - y).abs()));
                assert!(scale > 0.1 && diff <= 1e-5 * scale, "{rows} rows: max difference {diff}, scale {scale}");
            }
        }
        // A snapshot does not follow later changes to the weights.
        let obs = vec![0.5f32; 15];
        let before = snap.mean(&obs);
        tch::no_grad(|| {
            let _ = agent.flat.shallow_clone().g_add_scalar_(0.1);
        });
        assert_eq!(snap.mean(&obs), before);
        assert_ne!(agent.snapshot().mean(&obs), before);
    }

    #[test]
    fn a_widened_agent_acts_as_its_source_whatever_the_new_input() {
        let _rng = torch_rng();
        tch::manual_seed(6);
        let small = Agent::new(AgentShape { obs_dim: 15, act_dim: 7, hidden: 64 }, -0.5);
        crate::learn::loss::tests::perturb(&small, 0.2);
        let mut wide = Agent::new(AgentShape { obs_dim: 16, act_dim: 7, hidden: 64 }, 0.0);
        wide.copy_widened(&small).unwrap();
        let obs = Tensor::randn([8, 15], (Kind::Float, tch::Device::Cpu));
        for extra in [0.0, 3.0, -7.0] {
            let wide_obs = Tensor::cat(&[obs.shallow_clone(), Tensor::full([8, 1], extra, (Kind::Float, tch::Device::Cpu))], 1);
            tch::no_grad(|| {
                assert!(wide.mean(&wide_obs).allclose(&small.mean(&obs), 1e-6, 1e-6, false), "extra input {extra}");
                assert!(wide.value(&wide_obs).allclose(&small.value(&obs), 1e-5, 1e-5, false), "extra input {extra}");
            });
        }
        assert!(wide.log_std.allclose(&small.log_std, 0.0, 0.0, false));
        // The flat copy the optimizer steps still aliases the parameters.
        tch::no_grad(|| {
            let _ = wide.flat.shallow_clone().g_add_scalar_(0.5);
        });
        assert!(!wide.log_std.allclose(&small.log_std, 1e-3, 1e-3, false));
        // Narrowing, or another hidden size, is refused.
        let mut narrow = Agent::new(AgentShape { obs_dim: 15, act_dim: 7, hidden: 64 }, 0.0);
        assert!(narrow.copy_widened(&wide).unwrap_err().contains("cannot be widened"));
        let mut other = Agent::new(AgentShape { obs_dim: 16, act_dim: 7, hidden: 32 }, 0.0);
        assert!(other.copy_widened(&small).is_err());
    }

    #[test]
    fn a_checkpoint_read_without_torch_acts_as_its_torch_agent() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/stage1");
        let (agent, rms, _, _) = crate::learn::load_policy(&dir).unwrap();
        let policy = crate::rl::Policy::load(&dir).unwrap().policy;
        assert_eq!(policy.obs_rms, rms);
        let std = Vec::<f32>::try_from(agent.log_std.exp()).unwrap();
        assert_eq!(policy.std, Some(std));
        let rms = rms.unwrap();
        for k in 0..20 {
            // Around the statistics' mean, within a few sigmas.
            let obs: [f32; 15] = std::array::from_fn(|i| (rms.mean[i] + ((k * 7 + i) % 5) as f64 * 0.7 * rms.var[i].sqrt()) as f32);
            let ours = policy.act(&obs, 10.0);
            let mut o = obs.to_vec();
            rms.normalize(&mut o, 10.0);
            let torch = Vec::<f32>::try_from(tch::no_grad(|| agent.mean(&Tensor::from_slice(&o).view([1, 15]))).flatten(0, -1)).unwrap();
            for (a, b) in ours.iter().zip(&torch) {
                assert!((a - b).abs() <= 1e-5, "obs {k}: {ours:?} against {torch:?}");
            }
        }
    }

    #[test]
    fn log_2pi_is_what_the_float_formula_gives() {
        assert_eq!(LOG_2PI, (2.0 * std::f64::consts::PI).ln());
    }

    #[test]
    fn parameters_are_views_of_the_flat_tensor() {
        let _rng = torch_rng();
        tch::manual_seed(1);
        let mut agent = Agent::new(AgentShape { obs_dim: 4, act_dim: 2, hidden: 8 }, -0.5);
        let params = agent.parameters();
        let n: i64 = params.iter().map(|(_, p)| p.numel() as i64).sum();
        assert_eq!(agent.flat.size(), vec![n]);
        // The initialisation survived the copy.
        assert_eq!(params.last().unwrap().1.double_value(&[0]), -0.5);
        let obs = Tensor::from_slice(&[0.3f32, -0.1, 0.2, 0.5]).view([1, 4]);
        let before = agent.mean(&obs);
        // One in-place step on the flat tensor moves every parameter.
        tch::no_grad(|| {
            let _ = agent.flat.g_sub_(&Tensor::ones([n], (Kind::Float, tch::Device::Cpu)));
        });
        assert!((params.last().unwrap().1.double_value(&[0]) + 1.5).abs() < 1e-6);
        assert!((agent.mean(&obs) - before).abs().max().double_value(&[]) > 1e-3);
        // Gradients still reach the parameters as leaves.
        let (logp, _) = agent.log_prob_entropy(&obs, &Tensor::zeros([1, 2], (Kind::Float, tch::Device::Cpu)));
        (logp.sum(Kind::Float) + agent.value(&obs).sum(Kind::Float)).backward();
        for (name, p) in &params {
            assert!(p.grad().defined(), "{name} has no gradient");
        }
    }
}
