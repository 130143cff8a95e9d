//! Running statistics for observation and reward normalization, with
//! Stable-Baselines3 VecNormalize semantics (Welford/Chan parallel update,
//! epsilon 1e-8, clip 10; rewards scaled by the std of the discounted return).
use serde::{Deserialize, Serialize};

/// Running mean and variance of a vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
}

impl RunningMeanStd {
    pub fn new(dim: usize) -> RunningMeanStd {
        RunningMeanStd { mean: vec![0.0; dim], var: vec![1.0; dim], count: 1e-4 }
    }

    /// These statistics with more dimensions after the existing ones, of
    /// the given means and variances (for a network widened to new inputs).
    pub fn widened(&self, mean: &[f64], var: &[f64]) -> RunningMeanStd {
        assert_eq!(mean.len(), var.len(), "one variance per mean");
        let mut w = self.clone();
        w.mean.extend_from_slice(mean);
        w.var.extend_from_slice(var);
        w
    }

    /// Folds in a batch of rows of `dim` values.
    pub fn update(&mut self, batch: &[f64]) {
        let dim = self.mean.len();
        let n = (batch.len() / dim) as f64;
        if n == 0.0 {
            return;
        }
        let mut bmean = vec![0.0; dim];
        for row in batch.chunks(dim) {
            for (m, v) in bmean.iter_mut().zip(row) {
                *m += v / n;
            }
        }
        let mut bvar = vec![0.0; dim];
        for row in batch.chunks(dim) {
            for ((s, v), m) in bvar.iter_mut().zip(row).zip(&bmean) {
                *s += (v - m) * (v - m) / n;
            }
        }
        let total = self.count + n;
        for k in 0..dim {
            let delta = bmean[k] - self.mean[k];
            let m2 = self.var[k] * self.count + bvar[k] * n + delta * delta * self.count * n / total;
            self.mean[k] += delta * n / total;
            self.var[k] = m2 / total;
        }
        self.count = total;
    }

    /// (x - mean) / sqrt(var + 1e-8), clipped to +-clip.
    pub fn normalize(&self, x: &mut [f32], clip: f64) {
        let dim = self.mean.len();
        for row in x.chunks_mut(dim) {
            for (k, v) in row.iter_mut().enumerate() {
                let z = (f64::from(*v) - self.mean[k]) / (self.var[k] + 1e-8).sqrt();
                *v = z.clamp(-clip, clip) as f32;
            }
        }
    }
}

/// Reward scaling by the running std of the discounted return per env.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardScaler {
    pub returns: Vec<f64>,
    pub stats: RunningMeanStd,
    pub gamma: f64,
}

impl RewardScaler {
    pub fn new(envs: usize, gamma: f64) -> RewardScaler {
        RewardScaler { returns: vec![0.0; envs], stats: RunningMeanStd::new(1), gamma }
    }

    /// Scales one step's rewards in place; `dones` reset the running returns.
    pub fn scale(&mut self, rewards: &mut [f32], dones: &[bool], clip: f64) {
        for (r, ret) in rewards.iter().zip(self.returns.iter_mut()) {
            *ret = *ret * self.gamma + f64::from(*r);
        }
        let rets = self.returns.clone();
        self.stats.update(&rets);
        let std = (self.stats.var[0] + 1e-8).sqrt();
        for r in rewards.iter_mut() {
            *r = (f64::from(*r) / std).clamp(-clip, clip) as f32;
        }
        for (ret, d) in self.returns.iter_mut().zip(dones) {
            if *d {
                *ret = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_come_back_from_json_to_the_bit() {
        // A checkpoint's state.json holds them; a resumed run must read the
        // very values it saved (serde_json's `float_roundtrip`).
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut s = RunningMeanStd::new(500);
        s.mean.iter_mut().for_each(|m| *m = rng.random_range(-3.0..3.0) * 10f64.powi(rng.random_range(-6..4)));
        s.var.iter_mut().for_each(|v| *v = rng.random_range(0.0..1.0) * 10f64.powi(rng.random_range(-12..4)));
        s.count = 1e6 + 1e-4;
        let back: RunningMeanStd = serde_json::from_str(&serde_json::to_string_pretty(&s).unwrap()).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!((bits(&back.mean), bits(&back.var), back.count.to_bits()), (bits(&s.mean), bits(&s.var), s.count.to_bits()));
    }

    #[test]
    fn running_stats_match_the_batch_statistics() {
        let mut s = RunningMeanStd::new(2);
        let data: Vec<f64> = (0..100).flat_map(|i| [i as f64, 2.0 * i as f64 + 1.0]).collect();
        for chunk in data.chunks(20) {
            s.update(chunk);
        }
        // Mean of 0..99 = 49.5, population variance = 833.25.
        assert!((s.mean[0] - 49.5).abs() < 1e-3);
        assert!((s.var[0] - 833.25).abs() < 0.5);
        assert!((s.mean[1] - 100.0).abs() < 1e-3);
        let mut x = [49.5f32, 100.0];
        s.normalize(&mut x, 10.0);
        assert!(x[0].abs() < 1e-3 && x[1].abs() < 1e-3);
    }
}
