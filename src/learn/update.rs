//! The analytic PPO update (`gradients = "analytic"`) with the actor's and
//! the critic's halves on two threads.
//!
//! The two networks share no parameter, so each minibatch's gradient splits
//! into an actor half (the surrogate, KL and entropy terms: actor MLP and
//! log-std) and a critic half (the value loss), and Adam is elementwise. The
//! one coupling is the global gradient-norm clip: each half publishes its
//! squared norm, both wait for the other's, and both scale by the same
//! coefficient. With one thread the halves run one after the other through
//! the same code, so a run is the same bit for bit with one thread or two.
//!
//! The rendezvous spins (the update keeps both cores busy for ~30 ms, and
//! waking a parked thread on this VM costs as much as a critic half).
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use tch::Tensor;

use super::adam::Adam;
use super::agent::{Agent, Mlp};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::loss::{actor_gradient, autograd, critic_gradient, gather_rows, to_vec, ActorGradient, Coefs, LossTerms, Minibatch};
use crate::rl::Gradients;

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

/// What the update logs: sums over its minibatches, and their number.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sums {
    pub pg_loss: f64,
    pub v_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clipfrac: f64,
    pub minibatches: usize,
}

impl Sums {
    /// Adds one minibatch's terms.
    pub fn add(&mut self, t: &LossTerms) {
        self.pg_loss += t.pg_loss;
        self.v_loss += t.v_loss;
        self.entropy += t.entropy;
        self.approx_kl += t.approx_kl;
        self.clipfrac += t.clipfrac;
        self.minibatches += 1;
    }
}

/// Settings of one update.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub coefs: Coefs,
    pub max_grad_norm: f64,
    /// Stop after the minibatch whose approx_kl exceeds this.
    pub target_kl: Option<f64>,
    pub two_threads: bool,
    /// Passes over the rollout, and rows per minibatch.
    pub epochs: usize,
    pub minibatch_size: usize,
    pub gradients: Gradients,
}

/// One PPO update over `batch`: `epochs` passes in an order drawn from
/// `rng` (one shuffle per epoch), Adam stepped after every minibatch, the
/// gradient computed as `s.gradients` says. Returns the sums to log.
pub fn update(agent: &mut Agent, adam: &mut Adam, batch: &Batch, rng: &mut ChaCha8Rng, s: Settings) -> Sums {
    let mut order: Vec<i64> = (0..batch.logprobs.len() as i64).collect();
    match s.gradients {
        Gradients::Analytic => {
            // Every epoch's order is drawn first (the same draws as one
            // shuffle per epoch, unless target_kl stops the update early).
            let epochs: Vec<Vec<Vec<i64>>> = (0..s.epochs)
                .map(|_| {
                    order.shuffle(rng);
                    order.chunks(s.minibatch_size).map(<[i64]>::to_vec).collect()
                })
                .collect();
            analytic(agent, adam, batch, &epochs, s)
        }
        Gradients::Autograd => {
            let params = agent.parameters();
            let mut sums = Sums::default();
            'epochs: for _ in 0..s.epochs {
                order.shuffle(rng);
                for mb in order.chunks(s.minibatch_size) {
                    let minibatch = Minibatch::gather(batch.obs, batch.actions, batch.logprobs, batch.advantages, batch.returns, mb);
                    Adam::zero_grad(&params);
                    let terms = autograd(agent, &minibatch, s.coefs);
                    adam.step_clipped(&params, &mut agent.flat, s.max_grad_norm);
                    sums.add(&terms);
                    if s.target_kl.is_some_and(|t| terms.approx_kl > t) {
                        break 'epochs;
                    }
                }
            }
            sums
        }
    }
}

/// Runs the minibatches of `epochs` (row indices, in order) and steps Adam
/// after each; the parameters in `agent.flat` move in place.
pub fn analytic(agent: &mut Agent, adam: &mut Adam, batch: &Batch, epochs: &[Vec<Vec<i64>>], s: Settings) -> Sums {
    let (na, nc, nl) = layout(agent);
    let minibatches: Vec<&[i64]> = epochs.iter().flatten().map(Vec::as_slice).collect();
    let step0 = adam.step;
    let consts: Vec<_> = (1..=minibatches.len() as i64).map(|k| adam.constants(step0 + k)).collect();
    let (m_actor, m_rest) = adam.m.split_at_mut(na);
    let (m_critic, m_log_std) = m_rest.split_at_mut(nc);
    let (v_actor, v_rest) = adam.v.split_at_mut(na);
    let (v_critic, v_log_std) = v_rest.split_at_mut(nc);
    let flat = &agent.flat;
    let mut actor = ActorHalf {
        mlp: agent.actor.shallow_clone(),
        log_std: agent.log_std.shallow_clone(),
        obs: batch.obs.shallow_clone(),
        batch: (batch.actions, batch.logprobs, batch.advantages),
        params: Slot::new(flat, 0, na, m_actor, v_actor),
        log_std_params: Slot::new(flat, na + nc, nl, m_log_std, v_log_std),
        coefs: s.coefs,
        target_kl: s.target_kl,
        sums: Sums::default(),
    };
    let mut critic = CriticHalf {
        mlp: agent.critic.shallow_clone(),
        obs: batch.obs.shallow_clone(),
        returns: batch.returns,
        params: Slot::new(flat, na, nc, m_critic, v_critic),
        coefs: s.coefs,
        v_loss: 0.0,
    };
    let coef = |norm2: f64| {
        let coef = s.max_grad_norm / (norm2.sqrt() + 1e-6);
        (coef < 1.0).then_some(coef as f32)
    };
    let done = if s.two_threads {
        let exchange = Exchange::default();
        std::thread::scope(|scope| {
            let helper = scope.spawn(|| {
                let _flag = exchange.flag_panic(1);
                tch::set_num_threads(1);
                for (k, idx) in minibatches.iter().enumerate() {
                    let (g, own) = critic.gradient(idx);
                    let (other, stop) = exchange.trade(1, k, own, false);
                    critic.apply(&consts[k], g, coef(other + own));
                    if stop {
                        break;
                    }
                }
            });
            let _flag = exchange.flag_panic(0);
            let mut done = 0;
            for (k, idx) in minibatches.iter().enumerate() {
                let (g, own, stop) = actor.gradient(idx);
                let (other, _) = exchange.trade(0, k, own, stop);
                actor.apply(&consts[k], g, coef(own + other));
                done = k + 1;
                if stop {
                    break;
                }
            }
            helper.join().expect("the critic's half of the update panicked");
            done
        })
    } else {
        let mut done = 0;
        for (k, idx) in minibatches.iter().enumerate() {
            let (ga, a, stop) = actor.gradient(idx);
            let (gc, c) = critic.gradient(idx);
            actor.apply(&consts[k], ga, coef(a + c));
            critic.apply(&consts[k], gc, coef(a + c));
            done = k + 1;
            if stop {
                break;
            }
        }
        done
    };
    adam.step = step0 + done as i64;
    Sums { v_loss: critic.v_loss, minibatches: done, ..actor.sums }
}

/// Sizes of the actor's, the critic's and the log-std's parameters, which
/// `Agent::flat` holds in that order.
fn layout(agent: &Agent) -> (usize, usize, usize) {
    let mut sizes = [0usize; 3];
    for (name, p) in agent.parameters() {
        let part = if name.starts_with("actor.") {
            0
        } else if name.starts_with("critic.") {
            1
        } else {
            assert_eq!(name, "log_std", "unexpected parameter");
            2
        };
        sizes[part] += p.numel();
    }
    (sizes[0], sizes[1], sizes[2])
}

/// A range of the flat parameters, their values as plain floats (the truth
/// during an update, written back after every step), and their Adam moments.
struct Slot<'a> {
    view: Tensor,
    values: Vec<f32>,
    m: &'a mut [f32],
    v: &'a mut [f32],
}

impl<'a> Slot<'a> {
    fn new(flat: &Tensor, start: usize, len: usize, m: &'a mut [f32], v: &'a mut [f32]) -> Slot<'a> {
        let view = flat.narrow(0, start as i64, len as i64);
        let values = to_vec(&view);
        Slot { view, values, m, v }
    }

    /// Clips `g` by `coef`, steps Adam, and writes the values into the tensor.
    fn step(&mut self, k: &super::adam::AdamStep, g: &mut [f32], coef: Option<f32>) {
        if let Some(c) = coef {
            g.iter_mut().for_each(|x| *x *= c);
        }
        k.apply(&mut self.values, g, self.m, self.v);
        tch::no_grad(|| {
            self.view.copy_(&Tensor::from_slice(&self.values));
        });
    }
}

fn norm2(g: &[f32]) -> f64 {
    g.iter().map(|&x| f64::from(x) * f64::from(x)).sum()
}

struct ActorHalf<'a> {
    mlp: Mlp,
    log_std: Tensor,
    obs: Tensor,
    /// Actions, old log-probabilities, advantages.
    batch: (&'a [f32], &'a [f32], &'a [f32]),
    params: Slot<'a>,
    log_std_params: Slot<'a>,
    coefs: Coefs,
    target_kl: Option<f64>,
    sums: Sums,
}

impl ActorHalf<'_> {
    /// The minibatch's gradient, its squared norm, and whether the KL calls
    /// for a stop after this step.
    fn gradient(&mut self, idx: &[i64]) -> (ActorGradient, f64, bool) {
        let (actions, logp, adv) = self.batch;
        let act_dim = actions.len() / logp.len();
        let obs = self.obs.index_select(0, &Tensor::from_slice(idx));
        let g = actor_gradient(
            &self.mlp,
            &self.log_std,
            &obs,
            &gather_rows(actions, idx, act_dim),
            &gather_rows(logp, idx, 1),
            &gather_rows(adv, idx, 1),
            self.coefs,
        );
        let LossTerms { pg_loss, entropy, approx_kl, clipfrac, .. } = g.terms;
        self.sums.pg_loss += pg_loss;
        self.sums.entropy += entropy;
        self.sums.approx_kl += approx_kl;
        self.sums.clipfrac += clipfrac;
        let n2 = norm2(&g.weights) + norm2(&g.log_std);
        (g, n2, self.target_kl.is_some_and(|t| approx_kl > t))
    }

    fn apply(&mut self, k: &super::adam::AdamStep, mut g: ActorGradient, coef: Option<f32>) {
        self.params.step(k, &mut g.weights, coef);
        self.log_std_params.step(k, &mut g.log_std, coef);
    }
}

struct CriticHalf<'a> {
    mlp: Mlp,
    obs: Tensor,
    returns: &'a [f32],
    params: Slot<'a>,
    coefs: Coefs,
    v_loss: f64,
}

impl CriticHalf<'_> {
    /// The minibatch's gradient and its squared norm.
    fn gradient(&mut self, idx: &[i64]) -> (Vec<f32>, f64) {
        let obs = self.obs.index_select(0, &Tensor::from_slice(idx));
        let (v_loss, g) = critic_gradient(&self.mlp, &obs, &gather_rows(self.returns, idx, 1), self.coefs);
        self.v_loss += v_loss;
        let n2 = norm2(&g);
        (g, n2)
    }

    fn apply(&mut self, k: &super::adam::AdamStep, mut g: Vec<f32>, coef: Option<f32>) {
        self.params.step(k, &mut g, coef);
    }
}

/// Two threads trade one f64 (and the actor's stop flag) per minibatch.
/// Each round k has its own buffer (k mod 2): a thread can be at most one
/// round ahead of the other, so the buffer it writes is never one being read.
#[derive(Default)]
struct Exchange {
    round: [AtomicU64; 2],
    value: [[AtomicU64; 2]; 2],
    stop: [AtomicBool; 2],
    /// A thread that panics says so, so that the other stops waiting for it.
    panicked: [AtomicBool; 2],
}

/// Sets `Exchange::panicked[me]` if dropped while its thread panics.
struct PanicFlag<'a>(&'a Exchange, usize);

impl Drop for PanicFlag<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.panicked[self.1].store(true, Ordering::Release);
        }
    }
}

impl Exchange {
    fn flag_panic(&self, me: usize) -> PanicFlag<'_> {
        PanicFlag(self, me)
    }

    /// Publishes `own` as thread `me`'s value of round `k` and returns the
    /// other thread's, with the stop flag of the round.
    fn trade(&self, me: usize, k: usize, own: f64, stop: bool) -> (f64, bool) {
        let slot = k % 2;
        self.value[me][slot].store(own.to_bits(), Ordering::Relaxed);
        if me == 0 {
            self.stop[slot].store(stop, Ordering::Relaxed);
        }
        self.round[me].store(k as u64 + 1, Ordering::Release);
        let other = 1 - me;
        let mut spins = 0u32;
        while self.round[other].load(Ordering::Acquire) < k as u64 + 1 {
            assert!(!self.panicked[other].load(Ordering::Acquire), "the other half of the update panicked");
            spins += 1;
            if spins < 2_000 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        (f64::from_bits(self.value[other][slot].load(Ordering::Relaxed)), self.stop[slot].load(Ordering::Relaxed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::loss::tests::{minibatch, perturb};
    use crate::learn::loss::{analytic as analytic_loss, Minibatch};
    use crate::rl::checkpoint::AgentShape;

    /// An agent off its initial weights and a rollout for it. Torch's RNG is
    /// global and tests run in parallel: the draws hold a lock, and every run
    /// starts from a copy of these.
    fn setup() -> (Agent, Minibatch) {
        let _rng = crate::learn::agent::torch_rng();
        tch::manual_seed(9);
        let agent = Agent::new(AgentShape { obs_dim: 15, act_dim: 7, hidden: 64 }, -0.3);
        perturb(&agent, 0.3);
        let r = minibatch(256, 15, 7, &agent, 0.3);
        (agent, r)
    }

    fn copy_of(agent: &Agent) -> Agent {
        let mut a = {
            let _rng = crate::learn::agent::torch_rng();
            Agent::new(agent.shape, 0.0)
        };
        a.vs.copy(&agent.vs).unwrap();
        a
    }

    fn epochs(rows: i64, n: usize) -> Vec<Vec<Vec<i64>>> {
        (0..n)
            .map(|e| (0..rows).map(|i| (i * 37 + e as i64 * 11) % rows).collect::<Vec<i64>>().chunks(64).map(<[i64]>::to_vec).collect())
            .collect()
    }

    const COEFS: Coefs = Coefs { clip: 0.2, ent: 0.01, vf: 0.5 };

    fn run(start: &Agent, r: &Minibatch, two_threads: bool, target_kl: Option<f64>) -> (Vec<f32>, Adam, Sums) {
        let mut a = copy_of(start);
        let mut adam = Adam::new(&a.parameters(), 3e-4);
        let batch = Batch { obs: &r.obs, actions: &r.actions, logprobs: &r.old_logp, advantages: &r.advantages, returns: &r.returns };
        let s = Settings {
            coefs: COEFS,
            max_grad_norm: 0.5,
            target_kl,
            two_threads,
            epochs: 3,
            minibatch_size: 64,
            gradients: Gradients::Analytic,
        };
        let sums = analytic(&mut a, &mut adam, &batch, &epochs(256, 3), s);
        (to_vec(&a.flat), adam, sums)
    }

    #[test]
    fn the_exchange_hands_each_round_its_own_values() {
        let ex = Exchange::default();
        std::thread::scope(|s| {
            s.spawn(|| {
                for k in 0..2000 {
                    let (v, stop) = ex.trade(1, k, -(k as f64), false);
                    assert_eq!((v, stop), (k as f64, k % 7 == 0), "round {k}");
                }
            });
            for k in 0..2000 {
                let (v, _) = ex.trade(0, k, k as f64, k % 7 == 0);
                assert_eq!(v, -(k as f64), "round {k}");
            }
        });
    }

    #[test]
    fn a_panicking_half_does_not_leave_the_other_waiting() {
        let ex = Exchange::default();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            std::thread::scope(|s| {
                s.spawn(|| {
                    let _flag = ex.flag_panic(1);
                    panic!("a failing critic half");
                });
                let _flag = ex.flag_panic(0);
                ex.trade(0, 0, 1.0, false);
            })
        }));
        assert!(r.is_err());
    }

    #[test]
    fn one_thread_or_two_give_the_same_bits() {
        let (start, r) = setup();
        let (p1, a1, s1) = run(&start, &r, false, None);
        let (p2, a2, s2) = run(&start, &r, true, None);
        assert_eq!(s1, s2);
        assert_eq!(s1.minibatches, 12);
        assert!(p1.iter().zip(&p2).all(|(x, y)| x.to_bits() == y.to_bits()), "parameters differ");
        assert_eq!((a1.step, &a1.m, &a1.v), (a2.step, &a2.m, &a2.v));
        // A KL target stops both halves after the same minibatch.
        let (p1, a1, s1) = run(&start, &r, false, Some(0.0));
        let (p2, a2, s2) = run(&start, &r, true, Some(0.0));
        assert_eq!((s1.minibatches, s2.minibatches, a1.step, a2.step), (1, 1, 1, 1));
        assert_eq!(p1, p2);
    }

    #[test]
    fn it_takes_the_same_steps_as_the_whole_gradient_with_one_adam() {
        // Reference: the flat analytic gradient and one Adam over all
        // parameters, minibatch by minibatch (the norm summed another way,
        // so equal within rounding).
        let (start, r) = setup();
        let mut a = copy_of(&start);
        let mut adam = Adam::new(&a.parameters(), 3e-4);
        let c = COEFS;
        let mut v_sum = 0.0;
        for mb in epochs(256, 3).iter().flatten() {
            let batch = Minibatch::gather(&r.obs, &r.actions, &r.old_logp, &r.advantages, &r.returns, mb);
            let (terms, g) = analytic_loss(&a, &batch, c);
            v_sum += terms.v_loss;
            adam.step_flat(&mut a.flat, g, 0.5);
        }
        let (p, split, sums) = run(&start, &r, true, None);
        let reference = to_vec(&a.flat);
        let worst = p.iter().zip(&reference).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "largest parameter difference {worst}");
        assert_eq!(split.step, adam.step);
        assert!((sums.v_loss - v_sum).abs() < 1e-6 * v_sum.abs().max(1.0), "{} vs {v_sum}", sums.v_loss);
    }
}
