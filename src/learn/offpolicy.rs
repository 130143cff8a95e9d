//! The pieces SAC, TD3 and DDPG are made of, each a small function with its
//! formula beside it, as cleanrl's sac_continuous_action.py,
//! td3_continuous_action.py and ddpg_continuous_action.py write them.
use tch::{Kind, Tensor};

/// Polyak averaging of a target network: theta' <- tau theta + (1 - tau) theta'
/// for each pair (target, source), in place, outside autograd.
pub fn soft_update(targets: &mut [Tensor], sources: &[Tensor], tau: f64) {
    assert_eq!(targets.len(), sources.len(), "one target per source parameter");
    tch::no_grad(|| {
        for (t, s) in targets.iter_mut().zip(sources) {
            let mixed = s * tau + &*t * (1.0 - tau);
            t.copy_(&mixed);
        }
    });
}

/// The one-step TD target from the next state's value estimate:
/// y = r + gamma (1 - done) q_next (`done` only for terminations, see
/// `ReplayBuffer`).
pub fn td_target(rewards: &Tensor, dones: &Tensor, q_next: &Tensor, gamma: f64) -> Tensor {
    rewards + (1.0 - dones) * gamma * q_next
}

/// TD3's clipped double-Q estimate of the next state: the smaller of the two
/// target critics.
pub fn clipped_double_q(q1_next: &Tensor, q2_next: &Tensor) -> Tensor {
    q1_next.minimum(q2_next)
}

/// TD3's target policy smoothing: a' = clip(mu'(s') + clip(noise, -c, c),
/// -1, 1) with `noise` ~ N(0, policy_noise) drawn by the caller.
pub fn smoothed_target_action(target_action: &Tensor, noise: &Tensor, noise_clip: f64) -> Tensor {
    (target_action + noise.clamp(-noise_clip, noise_clip)).clamp(-1.0, 1.0)
}

/// TD3's delayed policy update: the actor and the targets move on every
/// `policy_frequency`-th critic update (counted from 1).
pub fn policy_update_due(critic_updates: u64, policy_frequency: u64) -> bool {
    critic_updates % policy_frequency.max(1) == 0
}

/// SAC's tanh-squashed Gaussian action and its log-probability:
/// u = mean + std eps, a = tanh(u),
/// log pi(a|s) = sum_i [log N(u_i; mean_i, std_i) - log(1 - tanh(u_i)^2 + 1e-6)]
/// (the change of variables through tanh; 1e-6 as cleanrl and SB3 keep the
/// log finite at |a| = 1). Returns (a, log pi) with log pi of shape [batch, 1].
pub fn squashed_gaussian(mean: &Tensor, log_std: &Tensor, eps: &Tensor) -> (Tensor, Tensor) {
    let std = log_std.exp();
    let u = mean + &std * eps;
    let action = u.tanh();
    let normal = -eps.square() * 0.5 - log_std - 0.5 * super::agent::LOG_2PI;
    let correction = (action.square().neg() + (1.0 + 1e-6)).log();
    let log_prob = (normal - correction).sum_dim_intlist(-1, true, Kind::Float);
    (action, log_prob)
}

/// SAC's entropy-temperature loss (automatic tuning, cleanrl's form):
/// L(alpha) = mean(-alpha (log pi + target_entropy)), alpha = exp(log_alpha),
/// with log pi held fixed; its gradient raises alpha while the policy's
/// entropy is below the target (-action_dim by default).
pub fn temperature_loss(log_alpha: &Tensor, log_prob: &Tensor, target_entropy: f64) -> Tensor {
    (-log_alpha.exp() * (log_prob.detach() + target_entropy)).mean(Kind::Float)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(v: &[f32]) -> Tensor {
        Tensor::from_slice(v)
    }

    fn close(a: &Tensor, b: &[f32]) {
        let a = Vec::<f32>::try_from(a.flatten(0, -1)).unwrap();
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-5, "{a:?} against {b:?}");
        }
    }

    #[test]
    fn soft_update_moves_the_target_tau_of_the_way() {
        let mut targets = [t(&[1.0, 2.0]), t(&[0.0])];
        let sources = [t(&[3.0, 6.0]), t(&[10.0])];
        soft_update(&mut targets, &sources, 0.005);
        // 0.005 * 3 + 0.995 * 1 = 1.01; 0.005 * 6 + 0.995 * 2 = 2.02; 0.005 * 10 = 0.05
        close(&targets[0], &[1.01, 2.02]);
        close(&targets[1], &[0.05]);
        soft_update(&mut targets, &sources, 1.0);
        close(&targets[0], &[3.0, 6.0]);
    }

    #[test]
    fn td3_target_takes_the_smaller_critic_and_stops_at_terminations() {
        let q = clipped_double_q(&t(&[1.0, 5.0, -2.0]), &t(&[2.0, 4.0, -3.0]));
        close(&q, &[1.0, 4.0, -3.0]);
        let y = td_target(&t(&[0.5, 1.0, 0.0]), &t(&[0.0, 1.0, 0.0]), &q, 0.99);
        // 0.5 + 0.99 * 1; 1.0 (terminated: no bootstrap); 0 + 0.99 * -3
        close(&y, &[1.49, 1.0, -2.97]);
    }

    #[test]
    fn target_smoothing_clips_the_noise_then_the_action() {
        let a = smoothed_target_action(&t(&[0.0, 0.9, -0.2, 0.3]), &t(&[0.1, 0.4, -0.9, 0.0]), 0.5);
        // 0 + 0.1; 0.9 + 0.4 -> 1 (action clip); -0.2 - 0.5 (noise clip); 0.3
        close(&a, &[0.1, 1.0, -0.7, 0.3]);
    }

    #[test]
    fn the_policy_waits_policy_frequency_critic_updates() {
        let due: Vec<u64> = (1..=7).filter(|&k| policy_update_due(k, 2)).collect();
        assert_eq!(due, vec![2, 4, 6]);
        assert!((1..=5).all(|k| policy_update_due(k, 1)), "DDPG: every update");
    }

    #[test]
    fn squashed_log_prob_is_the_gaussian_minus_the_tanh_jacobian() {
        // One action dimension, mean 0.5, log-std ln 2, eps 0.25: u = 1.0, a = tanh 1.
        let (a, lp) = squashed_gaussian(&t(&[0.5]).view([1, 1]), &t(&[2f32.ln()]).view([1, 1]), &t(&[0.25]).view([1, 1]));
        let tanh1 = 1f64.tanh();
        let normal = -0.5 * 0.0625 - 2f64.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
        let expected = normal - (1.0 - tanh1 * tanh1 + 1e-6).ln();
        close(&a, &[tanh1 as f32]);
        close(&lp, &[expected as f32]);
        // Two dimensions sum; the shape is [batch, 1].
        let (_, lp2) = squashed_gaussian(
            &Tensor::zeros([3, 2], (Kind::Float, tch::Device::Cpu)),
            &Tensor::zeros([3, 2], (Kind::Float, tch::Device::Cpu)),
            &Tensor::zeros([3, 2], (Kind::Float, tch::Device::Cpu)),
        );
        assert_eq!(lp2.size(), vec![3, 1]);
        close(&lp2, &[(-(2.0 * std::f64::consts::PI).ln() - 2.0 * (1.0f64 + 1e-6).ln()) as f32; 3]);
    }

    #[test]
    fn temperature_rises_while_the_entropy_is_below_its_target() {
        // Entropy below target: log pi + target > 0, so dL/dlog_alpha < 0 and a step raises alpha.
        let log_alpha = Tensor::from_slice(&[0.0f32]).set_requires_grad(true);
        let log_prob = t(&[1.0, 3.0]).view([2, 1]);
        let loss = temperature_loss(&log_alpha, &log_prob, -1.0);
        // mean(-(1) (1 - 1), -(1) (3 - 1)) = -1; gradient d/dlog_alpha = -exp(0) * mean(0, 2) = -1.
        close(&loss, &[-1.0]);
        loss.backward();
        close(&log_alpha.grad(), &[-1.0]);
    }
}
