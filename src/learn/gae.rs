//! Generalized advantage estimation (Schulman et al. 2016), as cleanrl's
//! ppo_continuous_action computes it. Pure: plain slices in, vectors out.

/// The transitions GAE reads, `steps` x `envs`, row-major by step.
/// `terminated[i]` ends an episode with no bootstrap; `truncated_values[i]`
/// is the value of the final observation of an episode truncated at row `i`
/// (0 otherwise), bootstrapped as SB3 does for time limits.
#[derive(Debug, Clone, Copy)]
pub struct Transitions<'a> {
    pub envs: usize,
    pub rewards: &'a [f32],
    pub values: &'a [f32],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
    pub truncated_values: &'a [f32],
}

/// Advantages and returns of `tr`; `last_values` are the values of the
/// observations after the last step.
pub fn gae(tr: &Transitions, last_values: &[f32], gamma: f32, lambda: f32) -> (Vec<f32>, Vec<f32>) {
    let Transitions { envs, rewards, values, terminated, truncated, truncated_values } = *tr;
    let steps = rewards.len() / envs;
    let mut adv = vec![0.0f32; rewards.len()];
    let mut last_gae = vec![0.0f32; envs];
    for t in (0..steps).rev() {
        for e in 0..envs {
            let i = t * envs + e;
            let next_value = if t + 1 < steps { values[i + envs] } else { last_values[e] };
            // A time-limit truncation bootstraps from the final observation
            // and cuts the GAE chain; a termination has no future at all.
            let ended = terminated[i] || truncated[i];
            let reward = rewards[i] + if truncated[i] && !terminated[i] { gamma * truncated_values[i] } else { 0.0 };
            let next = if ended { 0.0 } else { next_value };
            let delta = reward + gamma * next - values[i];
            last_gae[e] = delta + if ended { 0.0 } else { gamma * lambda * last_gae[e] };
            adv[i] = last_gae[e];
        }
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, returns)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rollout given as plain slices.
    fn tr<'a>(r: &'a [f32], v: &'a [f32], term: &'a [bool], trunc: &'a [bool], tv: &'a [f32], envs: usize) -> Transitions<'a> {
        Transitions { envs, rewards: r, values: v, terminated: term, truncated: trunc, truncated_values: tv }
    }

    #[test]
    fn three_steps_one_env_by_hand() {
        // r = [1, 2, 3], V = [0.5, 1.0, 1.5], V(last) = 2, gamma 0.9, lambda 0.8.
        // delta2 = 3 + 0.9*2 - 1.5 = 3.3            A2 = 3.3
        // delta1 = 2 + 0.9*1.5 - 1.0 = 2.35         A1 = 2.35 + 0.72*3.3 = 4.726
        // delta0 = 1 + 0.9*1.0 - 0.5 = 1.4          A0 = 1.4 + 0.72*4.726 = 4.80272
        let (adv, ret) = gae(&tr(&[1.0, 2.0, 3.0], &[0.5, 1.0, 1.5], &[false; 3], &[false; 3], &[0.0; 3], 1), &[2.0], 0.9, 0.8);
        let expect = [4.80272, 4.726, 3.3];
        for (a, e) in adv.iter().zip(expect) {
            assert!((a - e).abs() < 1e-5, "{adv:?}");
        }
        assert!((ret[0] - 5.30272).abs() < 1e-5);
    }

    #[test]
    fn termination_cuts_the_chain_and_truncation_bootstraps() {
        // Step 0 terminates: A0 = r0 - V0 = 1 - 0.5; step 1 continues to last value.
        let (adv, _) = gae(&tr(&[1.0, 2.0], &[0.5, 1.0], &[true, false], &[false, false], &[0.0, 0.0], 1), &[3.0], 0.9, 0.8);
        assert!((adv[0] - 0.5).abs() < 1e-6);
        assert!((adv[1] - (2.0 + 0.9 * 3.0 - 1.0)).abs() < 1e-6);
        // Step 0 truncated with V(final obs) = 4: A0 = 1 + 0.9*4 - 0.5, chain cut.
        let (adv, _) = gae(&tr(&[1.0, 2.0], &[0.5, 1.0], &[false, false], &[true, false], &[4.0, 0.0], 1), &[3.0], 0.9, 0.8);
        assert!((adv[0] - (1.0 + 3.6 - 0.5)).abs() < 1e-6);
    }

    #[test]
    fn envs_are_independent_columns() {
        let (adv, _) = gae(&tr(&[1.0, 10.0, 2.0, 20.0], &[0.0; 4], &[false; 4], &[false; 4], &[0.0; 4], 2), &[0.0, 0.0], 1.0, 1.0);
        assert_eq!(adv, vec![3.0, 30.0, 2.0, 20.0]);
    }
}
