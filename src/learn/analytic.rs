//! The analytic gradient step (`gradients = "analytic"`, gradient.rs's
//! interface): the chain rule by hand (loss.rs), the actor's and the
//! critic's halves on two threads.
//!
//! The two networks share no parameter, so each minibatch's gradient splits
//! into an actor half (the surrogate, KL and entropy terms: actor MLP and
//! log-std) and a critic half (the value loss), and Adam is elementwise. The
//! one coupling is the global gradient-norm clip: each half publishes its
//! squared norm, both wait for the other's, and both scale by the same
//! coefficient. With one thread the halves run one after the other through
//! the same code, so a run is the same bit for bit with one thread or two.
//!
//! The update's loop stays the caller's: each `Step::step` posts its
//! minibatch's rows to the critic's thread, which waits for the next rows or
//! the end of the update. The rendezvous spins (the update keeps both cores
//! busy for ~30 ms, and waking a parked thread on this VM costs as much as a
//! critic half).
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;

use tch::Tensor;

use super::adam::{Adam, AdamStep, Schedule};
use super::agent::{Agent, Mlp};
use super::gradient::{Batch, Settings, Step};
use super::loss::{actor_gradient, critic_gradient, gather_rows, to_vec, ActorGradient, Coefs, LossTerms};

/// Runs `body` with analytic steps over `batch`; the agent's parameters
/// and Adam's state move with every step.
pub fn with_steps<R>(agent: &mut Agent, adam: &mut Adam, batch: &Batch, s: Settings, body: impl FnOnce(&mut dyn Step) -> R) -> R {
    let (na, nc, nl) = layout(agent);
    let schedule = adam.schedule();
    let (m_actor, m_rest) = adam.m.split_at_mut(na);
    let (m_critic, m_log_std) = m_rest.split_at_mut(nc);
    let (v_actor, v_rest) = adam.v.split_at_mut(na);
    let (v_critic, v_log_std) = v_rest.split_at_mut(nc);
    let flat = &agent.flat;
    let actor = ActorHalf {
        mlp: agent.actor.shallow_clone(),
        log_std: agent.log_std.shallow_clone(),
        obs: batch.obs.shallow_clone(),
        batch: (batch.actions, batch.logprobs, batch.advantages),
        params: Slot::new(flat, 0, na, m_actor, v_actor),
        log_std_params: Slot::new(flat, na + nc, nl, m_log_std, v_log_std),
        coefs: s.coefs,
    };
    let mut critic = CriticHalf {
        mlp: agent.critic.shallow_clone(),
        obs: batch.obs.shallow_clone(),
        returns: batch.returns,
        params: Slot::new(flat, na, nc, m_critic, v_critic),
        coefs: s.coefs,
    };
    let clip = Clip(s.max_grad_norm);
    let (steps, out) = if s.two_threads {
        let exchange = Exchange::default();
        std::thread::scope(|scope| {
            let helper = scope.spawn(|| {
                let _flag = exchange.flag_panic(1);
                tch::set_num_threads(1);
                let mut k = 0;
                while let Some(rows) = exchange.next_rows(k) {
                    let (g, own, v_loss) = critic.gradient(&rows);
                    let other = exchange.trade(1, k, own, v_loss).0;
                    critic.apply(&schedule.next(k), g, clip.coef(other + own));
                    k += 1;
                }
            });
            let _flag = exchange.flag_panic(0);
            let mut step = TwoThreads { actor, exchange: &exchange, schedule, clip, k: 0 };
            let out = body(&mut step);
            exchange.end();
            helper.join().expect("the critic's half of the update panicked");
            (step.k, out)
        })
    } else {
        let mut step = OneThread { actor, critic, schedule, clip, k: 0 };
        let out = body(&mut step);
        (step.k, out)
    };
    adam.step += steps as i64;
    out
}

/// The global norm clip (PyTorch's clip_grad_norm_) on a squared norm.
#[derive(Clone, Copy)]
struct Clip(f64);

impl Clip {
    /// The factor the gradient is scaled by (None: under the norm, as is).
    fn coef(self, norm2: f64) -> Option<f32> {
        let coef = self.0 / (norm2.sqrt() + 1e-6);
        (coef < 1.0).then_some(coef as f32)
    }
}

/// Both halves on this thread, one after the other.
struct OneThread<'a> {
    actor: ActorHalf<'a>,
    critic: CriticHalf<'a>,
    schedule: Schedule,
    clip: Clip,
    /// Steps taken.
    k: usize,
}

impl Step for OneThread<'_> {
    fn step(&mut self, rows: &[i64]) -> LossTerms {
        let (ga, a, terms) = self.actor.gradient(rows);
        let (gc, c, v_loss) = self.critic.gradient(rows);
        let adam = self.schedule.next(self.k);
        self.actor.apply(&adam, ga, self.clip.coef(a + c));
        self.critic.apply(&adam, gc, self.clip.coef(a + c));
        self.k += 1;
        LossTerms { v_loss, ..terms }
    }
}

/// The actor's half on this thread, the critic's on the helper.
struct TwoThreads<'a, 'e> {
    actor: ActorHalf<'a>,
    exchange: &'e Exchange,
    schedule: Schedule,
    clip: Clip,
    k: usize,
}

impl Step for TwoThreads<'_, '_> {
    fn step(&mut self, rows: &[i64]) -> LossTerms {
        self.exchange.post(self.k, rows);
        let (g, own, terms) = self.actor.gradient(rows);
        let (other, v_loss) = self.exchange.trade(0, self.k, own, 0.0);
        self.actor.apply(&self.schedule.next(self.k), g, self.clip.coef(own + other));
        self.k += 1;
        LossTerms { v_loss, ..terms }
    }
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
}

impl ActorHalf<'_> {
    /// The minibatch's gradient, its squared norm, and its loss terms (all
    /// but `v_loss`).
    fn gradient(&mut self, idx: &[i64]) -> (ActorGradient, f64, LossTerms) {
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
        let n2 = norm2(&g.weights) + norm2(&g.log_std);
        let terms = g.terms;
        (g, n2, terms)
    }

    fn apply(&mut self, k: &AdamStep, mut g: ActorGradient, coef: Option<f32>) {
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
}

impl CriticHalf<'_> {
    /// The minibatch's gradient, its squared norm, and its value loss.
    fn gradient(&mut self, idx: &[i64]) -> (Vec<f32>, f64, f64) {
        let obs = self.obs.index_select(0, &Tensor::from_slice(idx));
        let (v_loss, g) = critic_gradient(&self.mlp, &obs, &gather_rows(self.returns, idx, 1), self.coefs);
        let n2 = norm2(&g);
        (g, n2, v_loss)
    }

    fn apply(&mut self, k: &AdamStep, mut g: Vec<f32>, coef: Option<f32>) {
        self.params.step(k, &mut g, coef);
    }
}

/// What the two threads share. The actor's thread posts each round's rows;
/// then both publish their squared norm (the critic's thread its value loss
/// too) and wait for the other's. Each round k has its own buffers (k mod
/// 2): a thread can be at most one round ahead of the other, so a buffer it
/// writes is never one being read.
#[derive(Default)]
struct Exchange {
    /// Rounds whose rows are posted, and whether the update has ended.
    posted: AtomicU64,
    ended: AtomicBool,
    rows: [Mutex<Vec<i64>>; 2],
    /// Rounds each thread has published, and their values.
    round: [AtomicU64; 2],
    value: [[[AtomicU64; 2]; 2]; 2],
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

    /// Spins until `ready`, or panics if thread `other` has.
    fn wait(&self, other: usize, ready: impl Fn() -> bool) {
        let mut spins = 0u32;
        while !ready() {
            assert!(!self.panicked[other].load(Ordering::Acquire), "the other half of the update panicked");
            spins += 1;
            if spins < 2_000 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }

    /// The actor's thread posts round `k`'s rows.
    fn post(&self, k: usize, rows: &[i64]) {
        let mut slot = self.rows[k % 2].lock().expect("rows poisoned");
        slot.clear();
        slot.extend_from_slice(rows);
        drop(slot);
        self.posted.store(k as u64 + 1, Ordering::Release);
    }

    /// The actor's thread says no round follows.
    fn end(&self) {
        self.ended.store(true, Ordering::Release);
    }

    /// The critic's thread waits for round `k`'s rows (None: the update
    /// ended first). The actor's thread ends the update only after trading
    /// every round it posted, so an ended update has no round left to take.
    fn next_rows(&self, k: usize) -> Option<Vec<i64>> {
        let posted = || self.posted.load(Ordering::Acquire) > k as u64;
        self.wait(0, || posted() || self.ended.load(Ordering::Acquire));
        posted().then(|| self.rows[k % 2].lock().expect("rows poisoned").clone())
    }

    /// Publishes thread `me`'s values of round `k` and returns the other
    /// thread's.
    fn trade(&self, me: usize, k: usize, a: f64, b: f64) -> (f64, f64) {
        let slot = k % 2;
        self.value[me][slot][0].store(a.to_bits(), Ordering::Relaxed);
        self.value[me][slot][1].store(b.to_bits(), Ordering::Relaxed);
        self.round[me].store(k as u64 + 1, Ordering::Release);
        let other = 1 - me;
        self.wait(other, || self.round[other].load(Ordering::Acquire) > k as u64);
        let v = &self.value[other][slot];
        (f64::from_bits(v[0].load(Ordering::Relaxed)), f64::from_bits(v[1].load(Ordering::Relaxed)))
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

    /// Three epochs of 64-row minibatches over 256 rows, in a fixed order.
    fn minibatches() -> Vec<Vec<i64>> {
        (0..3)
            .flat_map(|e| {
                (0..256).map(|i| (i * 37 + e * 11) % 256).collect::<Vec<i64>>().chunks(64).map(<[i64]>::to_vec).collect::<Vec<_>>()
            })
            .collect()
    }

    const COEFS: Coefs = Coefs { clip: 0.2, ent: 0.01, vf: 0.5 };

    /// The minibatches stepped in order until one's approx_kl passes `stop_kl`.
    fn run(start: &Agent, r: &Minibatch, two_threads: bool, stop_kl: f64) -> (Vec<f32>, Adam, Vec<LossTerms>) {
        let mut a = copy_of(start);
        let mut adam = Adam::new(&a.parameters(), 3e-4);
        let batch = Batch { obs: &r.obs, actions: &r.actions, logprobs: &r.old_logp, advantages: &r.advantages, returns: &r.returns };
        let s = Settings { coefs: COEFS, max_grad_norm: 0.5, two_threads };
        let terms = with_steps(&mut a, &mut adam, &batch, s, |step| {
            let mut terms = Vec::new();
            for mb in minibatches() {
                terms.push(step.step(&mb));
                if terms.last().unwrap().approx_kl > stop_kl {
                    break;
                }
            }
            terms
        });
        (to_vec(&a.flat), adam, terms)
    }

    #[test]
    fn the_exchange_hands_each_round_its_own_rows_and_values() {
        let ex = Exchange::default();
        std::thread::scope(|s| {
            s.spawn(|| {
                let mut k = 0;
                while let Some(rows) = ex.next_rows(k) {
                    assert_eq!(rows, vec![k as i64; k % 5 + 1], "round {k}");
                    let (v, _) = ex.trade(1, k, -(k as f64), k as f64 * 2.0);
                    assert_eq!(v, k as f64, "round {k}");
                    k += 1;
                }
                assert_eq!(k, 2000, "every round posted is taken");
            });
            for k in 0..2000 {
                ex.post(k, &vec![k as i64; k % 5 + 1]);
                let (v, w) = ex.trade(0, k, k as f64, 0.0);
                assert_eq!((v, w), (-(k as f64), k as f64 * 2.0), "round {k}");
            }
            ex.end();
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
                ex.post(0, &[1, 2]);
                ex.trade(0, 0, 1.0, 0.0);
            })
        }));
        assert!(r.is_err());
    }

    #[test]
    fn one_thread_or_two_give_the_same_bits() {
        let (start, r) = setup();
        let (p1, a1, t1) = run(&start, &r, false, f64::INFINITY);
        let (p2, a2, t2) = run(&start, &r, true, f64::INFINITY);
        assert_eq!(t1, t2);
        assert_eq!(t1.len(), 12);
        assert!(p1.iter().zip(&p2).all(|(x, y)| x.to_bits() == y.to_bits()), "parameters differ");
        assert_eq!((a1.step, &a1.m, &a1.v), (a2.step, &a2.m, &a2.v));
        // A caller that stops after the first minibatch stops both halves there.
        let (p1, a1, t1) = run(&start, &r, false, -1.0);
        let (p2, a2, t2) = run(&start, &r, true, -1.0);
        assert_eq!((t1.len(), t2.len(), a1.step, a2.step), (1, 1, 1, 1));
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
        let mut v_sum = 0.0;
        for mb in minibatches() {
            let batch = Minibatch::gather(&r.obs, &r.actions, &r.old_logp, &r.advantages, &r.returns, &mb);
            let (terms, g) = analytic_loss(&a, &batch, COEFS);
            v_sum += terms.v_loss;
            adam.step_flat(&mut a.flat, g, 0.5);
        }
        let (p, split, terms) = run(&start, &r, true, f64::INFINITY);
        let reference = to_vec(&a.flat);
        let worst = p.iter().zip(&reference).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "largest parameter difference {worst}");
        assert_eq!(split.step, adam.step);
        let v_loss: f64 = terms.iter().map(|t| t.v_loss).sum();
        assert!((v_loss - v_sum).abs() < 1e-6 * v_sum.abs().max(1.0), "{v_loss} vs {v_sum}");
    }

    #[test]
    fn autograd_steps_match_analytic_steps_to_rounding() {
        let (start, r) = setup();
        let (p_analytic, _, t_analytic) = run(&start, &r, false, f64::INFINITY);
        let mut a = copy_of(&start);
        let mut adam = Adam::new(&a.parameters(), 3e-4);
        let batch = Batch { obs: &r.obs, actions: &r.actions, logprobs: &r.old_logp, advantages: &r.advantages, returns: &r.returns };
        let s = Settings { coefs: COEFS, max_grad_norm: 0.5, two_threads: false };
        let t_autograd = crate::learn::gradient::with_autograd_steps(&mut a, &mut adam, &batch, s, |step| {
            minibatches().iter().map(|mb| step.step(mb)).collect::<Vec<_>>()
        });
        assert_eq!(adam.step, 12);
        let worst = to_vec(&a.flat).iter().zip(&p_analytic).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "largest parameter difference {worst}");
        for (x, y) in t_autograd.iter().zip(&t_analytic) {
            assert!((x.pg_loss - y.pg_loss).abs() < 1e-4 && (x.v_loss - y.v_loss).abs() < 1e-4 * y.v_loss.abs().max(1.0), "{x:?} vs {y:?}");
        }
    }
}
