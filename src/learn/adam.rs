//! Adam (Kingma and Ba) over the agent's parameters, with its state held
//! here so a checkpoint can save and restore it exactly. Two ways in, one
//! per gradient path: `step_clipped` over the gradients autograd left in
//! `.grad`, and `schedule()`'s `AdamStep`s applied to any slice of the flat
//! parameters with its moments (the analytic path's halves).
use tch::Tensor;

use super::loss::to_vec;

/// Adam with bias correction over all parameters as one flat vector (a
/// handful of tensor operations per step instead of a dozen per parameter);
/// `eps` 1e-5 as Stable-Baselines3's PPO.
pub struct Adam {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub step: i64,
    /// First and second moments, flat, in the order of the parameters.
    pub m: Vec<f32>,
    pub v: Vec<f32>,
}

impl Adam {
    pub fn new(params: &[(String, Tensor)], lr: f64) -> Adam {
        let n: usize = params.iter().map(|(_, p)| p.numel()).sum();
        Adam { lr, beta1: 0.9, beta2: 0.999, eps: 1e-5, step: 0, m: vec![0.0; n], v: vec![0.0; n] }
    }

    /// Zeroes the gradients.
    pub fn zero_grad(params: &[(String, Tensor)]) {
        for (_, p) in params {
            let mut g = p.grad();
            if g.defined() {
                let _ = g.zero_();
            }
        }
    }

    /// One update: the gradients are gathered, their global L2 norm clipped
    /// to `max_grad_norm` (PyTorch's clip_grad_norm_), then Adam steps.
    /// Returns the norm before clipping.
    pub fn step_clipped(&mut self, params: &[(String, Tensor)], flat: &mut Tensor, max_grad_norm: f64) -> f64 {
        let g = tch::no_grad(|| {
            let grads: Vec<Tensor> = params
                .iter()
                .map(|(_, p)| {
                    let g = p.grad();
                    if g.defined() {
                        g.reshape([-1])
                    } else {
                        p.zeros_like().reshape([-1])
                    }
                })
                .collect();
            Tensor::cat(&grads, 0)
        });
        self.step_tensors(flat, g, max_grad_norm)
    }

    /// The step as tensor operations: the path runs made with `autograd` have
    /// always taken, kept so that they reproduce bit for bit.
    fn step_tensors(&mut self, params: &mut Tensor, mut g: Tensor, max_grad_norm: f64) -> f64 {
        tch::no_grad(|| {
            let norm = g.norm().double_value(&[]);
            let coef = max_grad_norm / (norm + 1e-6);
            if coef < 1.0 {
                let _ = g.g_mul_scalar_(coef);
            }
            self.step += 1;
            let (b1, b2) = (self.beta1, self.beta2);
            let bc1 = 1.0 - b1.powi(self.step as i32);
            let bc2 = 1.0 - b2.powi(self.step as i32);
            let (m, v) = (Tensor::from_slice(&self.m), Tensor::from_slice(&self.v));
            let m = m * b1 + &g * (1.0 - b1);
            let v = v * b2 + g.square() * (1.0 - b2);
            let upd = (&m / bc1) / ((&v / bc2).sqrt() + self.eps) * self.lr;
            let _ = params.g_sub_(&upd);
            (self.m, self.v) = (to_vec(&m), to_vec(&v));
            norm
        })
    }

    /// One update from a gradient already flat in the parameters' order
    /// (`loss::analytic`), on the parameters flat (`Agent::flat`, whose
    /// views they are), by `AdamStep::apply`. Returns the norm before
    /// clipping. Training steps Adam by halves (analytic.rs); this whole-vector
    /// step is the reference the tests hold both to.
    #[cfg(test)]
    pub(crate) fn step_flat(&mut self, params: &mut Tensor, g: Tensor, max_grad_norm: f64) -> f64 {
        tch::no_grad(|| {
            // The norm as clip_grad_norm_ takes it (torch's reduction order).
            let norm = g.norm().double_value(&[]);
            let coef = max_grad_norm / (norm + 1e-6);
            let mut g = to_vec(&g);
            if coef < 1.0 {
                let c = coef as f32;
                g.iter_mut().for_each(|x| *x *= c);
            }
            let k = self.schedule().next(0);
            self.step += 1;
            let mut p = to_vec(params);
            k.apply(&mut p, &g, &mut self.m, &mut self.v);
            params.copy_(&Tensor::from_slice(&p));
            norm
        })
    }

    /// The constants of the steps after the current one, as a value apart
    /// from Adam (whose moments can then be stepped in parts).
    pub fn schedule(&self) -> Schedule {
        Schedule { lr: self.lr, beta1: self.beta1, beta2: self.beta2, eps: self.eps, step: self.step }
    }
}

/// Adam's settings at its step `step`.
#[derive(Debug, Clone, Copy)]
pub struct Schedule {
    lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    step: i64,
}

impl Schedule {
    /// The constants of the `k`-th step from here (0: the next one).
    pub fn next(&self, k: usize) -> AdamStep {
        self.constants(self.step + 1 + k as i64)
    }

    fn constants(&self, step: i64) -> AdamStep {
        let (b1, b2) = (self.beta1, self.beta2);
        AdamStep {
            b1: b1 as f32,
            b2: b2 as f32,
            a1: (1.0 - b1) as f32,
            a2: (1.0 - b2) as f32,
            bc1: (1.0 - b1.powi(step as i32)) as f32,
            bc2: (1.0 - b2.powi(step as i32)) as f32,
            eps: self.eps as f32,
            lr: self.lr as f32,
        }
    }
}

/// One Adam step's constants, each rounded to f32 as torch rounds a Python
/// scalar against a float tensor.
#[derive(Debug, Clone, Copy)]
pub struct AdamStep {
    b1: f32,
    b2: f32,
    a1: f32,
    a2: f32,
    bc1: f32,
    bc2: f32,
    eps: f32,
    lr: f32,
}

impl AdamStep {
    /// The Adam arithmetic in f32, one element at a time, in the order of
    /// `Adam::step_tensors`' expression (`m = m * b1 + g * (1 - b1)`, ...):
    /// a sixth of its time on these small vectors. The moments come out the
    /// same to the bit, the parameters within the rounding of the update
    /// (tested on every CPU: a few elements in 10,000 per step differ by an
    /// ulp, how many depends on the kernels torch dispatches to). Any slice
    /// of the parameters with its moments can be stepped on its own.
    pub fn apply(&self, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
        assert!(p.len() == g.len() && p.len() == m.len() && p.len() == v.len(), "mismatched Adam slices");
        let k = *self;
        for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
            *m = *m * k.b1 + g * k.a1;
            *v = *v * k.b2 + (g * g) * k.a2;
            *p -= (*m / k.bc1) / ((*v / k.bc2).sqrt() + k.eps) * k.lr;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_clipping_caps_the_global_norm() {
        let x = Tensor::from_slice(&[0.0f32, 0.0]).set_requires_grad(true);
        let params = vec![("x".to_string(), x.shallow_clone())];
        let mut opt = Adam::new(&params, 0.1);
        // Gradient (3, 4): norm 5; clipped to 1 the first Adam step is still
        // lr * sign (bias-corrected m / sqrt(v) = +-1), direction kept.
        let loss = (&x * Tensor::from_slice(&[3.0f32, 4.0])).sum(tch::Kind::Float);
        loss.backward();
        let norm = opt.step_clipped(&params, &mut x.shallow_clone(), 1.0);
        assert!((norm - 5.0).abs() < 1e-5);
        let v: Vec<f32> = Vec::<f32>::try_from(&x).unwrap();
        assert!((v[0] + 0.1).abs() < 1e-3 && (v[1] + 0.1).abs() < 1e-3, "{v:?}");
    }

    /// One ulp of `x` (the gap to the next float away from zero).
    fn ulp(x: f32) -> f32 {
        let a = x.abs();
        f32::from_bits(a.to_bits() + 1) - a
    }

    /// Why the two steps may differ, and by how much, on any CPU: the moments
    /// are the same three IEEE operations per element in the same order (a
    /// product, a product, a sum), whichever vector width torch's kernels
    /// use, so they agree to the bit (1 ulp allowed for a kernel that fuses
    /// the sum). The update `(m / bc1) / (sqrt(v / bc2) + eps) * lr` may be
    /// rounded differently at each of its five operations (torch divides by a
    /// scalar as a multiplication by its reciprocal, some kernels fuse), one
    /// ulp each of a value at most ~3.2 lr (|m^| / sqrt(v^) <= (1 - b1) /
    /// sqrt(1 - b2) for these betas), plus one ulp of the parameter in its
    /// own subtraction: |dp| <= ulp(p) + 16 eps lr.
    fn step_bound(p: f32, lr: f32) -> f32 {
        ulp(p) + 16.0 * f32::EPSILON * lr
    }

    #[test]
    fn the_native_step_matches_the_tensor_expression_to_rounding_on_any_cpu() {
        let _rng = crate::learn::agent::torch_rng();
        tch::manual_seed(7);
        let n = 10_895;
        let f = (tch::Kind::Float, tch::Device::Cpu);
        let start = Tensor::randn([n], f);
        let params = [("x".to_string(), start.shallow_clone())];
        let lr = 3e-4;
        let (mut native, mut tensors, mut free) = (Adam::new(&params, lr), Adam::new(&params, lr), Adam::new(&params, lr));
        let (mut p_native, mut p_free) = (start.copy(), start.copy());
        let mut drift_bound = vec![0.0f32; n as usize];
        for step in 1..=20 {
            // Gradients of growing scale: clipped from the third step on.
            let g = Tensor::randn([n], f) * (0.001 * (step * step) as f64);
            // One step of each from the native path's state.
            let before = to_vec(&p_native);
            let mut p_tensors = p_native.copy();
            (tensors.m, tensors.v, tensors.step) = (native.m.clone(), native.v.clone(), native.step);
            let a = native.step_flat(&mut p_native, g.copy(), 0.5);
            let b = tensors.step_tensors(&mut p_tensors, g.copy(), 0.5);
            assert_eq!(a, b, "the norm before clipping is the same torch reduction");
            for (x, y) in native.m.iter().chain(&native.v).zip(tensors.m.iter().chain(&tensors.v)) {
                assert!((x - y).abs() <= ulp(*y), "step {step}: a moment {x} against {y}");
            }
            for ((x, y), p0) in to_vec(&p_native).iter().zip(&to_vec(&p_tensors)).zip(&before) {
                assert!((x - y).abs() <= step_bound(*p0, lr as f32), "step {step}: parameter {x} against {y}");
            }
            for (d, p0) in drift_bound.iter_mut().zip(&before) {
                *d += step_bound(*p0, lr as f32);
            }
            // The tensor expression left to run on its own: the moments stay
            // equal, so the parameters drift apart by at most the sum of the bounds.
            free.step_tensors(&mut p_free, g, 0.5);
        }
        for ((x, y), d) in to_vec(&p_native).iter().zip(&to_vec(&p_free)).zip(&drift_bound) {
            assert!((x - y).abs() <= *d, "after 20 steps: {x} against {y}");
        }
    }

    #[test]
    fn adam_minimises_a_quadratic() {
        let x = Tensor::from_slice(&[3.0f32, -2.0]).set_requires_grad(true);
        let params = vec![("x".to_string(), x.shallow_clone())];
        let mut opt = Adam::new(&params, 0.1);
        for _ in 0..500 {
            Adam::zero_grad(&params);
            let loss = (&x - Tensor::from_slice(&[1.0f32, 0.5])).square().sum(tch::Kind::Float);
            loss.backward();
            opt.step_clipped(&params, &mut x.shallow_clone(), 1e9);
        }
        let v: Vec<f32> = Vec::<f32>::try_from(&x).unwrap();
        assert!((v[0] - 1.0).abs() < 1e-2 && (v[1] - 0.5).abs() < 1e-2, "{v:?}");
    }
}
