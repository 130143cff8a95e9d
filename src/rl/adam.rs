//! Adam (Kingma and Ba) over the agent's parameters, with its state held
//! here as tensors so a checkpoint can save and restore it exactly.
use tch::Tensor;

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
    pub m: Tensor,
    pub v: Tensor,
}

impl Adam {
    pub fn new(params: &[(String, Tensor)], lr: f64) -> Adam {
        let n: i64 = params.iter().map(|(_, p)| p.numel() as i64).sum();
        let zeros = || Tensor::zeros([n], (tch::Kind::Float, tch::Device::Cpu));
        Adam { lr, beta1: 0.9, beta2: 0.999, eps: 1e-5, step: 0, m: zeros(), v: zeros() }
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
                    if g.defined() { g.reshape([-1]) } else { p.zeros_like().reshape([-1]) }
                })
                .collect();
            Tensor::cat(&grads, 0)
        });
        self.step_flat(flat, g, max_grad_norm)
    }

    /// The same step from a gradient already flat in the parameters' order
    /// (`rl::loss::analytic`), on the parameters flat (`Agent::flat`, whose
    /// views they are). Returns the norm before clipping.
    pub fn step_flat(&mut self, params: &mut Tensor, mut g: Tensor, max_grad_norm: f64) -> f64 {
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
            let _ = self.m.g_mul_scalar_(b1).g_add_(&(&g * (1.0 - b1)));
            let _ = self.v.g_mul_scalar_(b2).g_add_(&(g.square() * (1.0 - b2)));
            let upd = (&self.m / bc1) / ((&self.v / bc2).sqrt() + self.eps) * self.lr;
            let _ = params.g_sub_(&upd);
            norm
        })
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
