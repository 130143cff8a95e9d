//! How the policy sees the object: a perception model behind a trait. For
//! training: the oracle (truth) and the oracle with an error model (bias and
//! Gaussian noise per axis, camera frames at a fixed rate held between
//! frames, occlusion dropouts). The detector pipeline implements the same
//! trait later.
use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::config::PerceptionConfig;

/// What perception reports about the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percept {
    /// The object's grasp point in the robot (world) frame, m.
    pub position: Point3<f64>,
    /// Yaw about z, rad.
    pub yaw_rad: f64,
}

/// A perception model. `observe` is called every control step with the
/// simulated time and the truth; it returns what the policy gets.
pub trait Perception: Send {
    fn reset(&mut self);
    fn observe(&mut self, time_s: f64, truth: &Percept, rng: &mut ChaCha8Rng) -> Percept;
}

/// The truth, every step.
#[derive(Debug, Clone, Default)]
pub struct Oracle;

impl Perception for Oracle {
    fn reset(&mut self) {}
    fn observe(&mut self, _time_s: f64, truth: &Percept, _rng: &mut ChaCha8Rng) -> Percept {
        *truth
    }
}

/// The truth plus an error model, sampled at the camera rate.
#[derive(Debug, Clone)]
pub struct NoisyOracle {
    cfg: PerceptionConfig,
    next_frame_s: f64,
    occluded_until_s: f64,
    held: Option<Percept>,
}

impl NoisyOracle {
    pub fn new(cfg: PerceptionConfig) -> NoisyOracle {
        NoisyOracle { cfg, next_frame_s: 0.0, occluded_until_s: -1.0, held: None }
    }
}

impl Perception for NoisyOracle {
    fn reset(&mut self) {
        self.next_frame_s = 0.0;
        self.occluded_until_s = -1.0;
        self.held = None;
    }

    fn observe(&mut self, time_s: f64, truth: &Percept, rng: &mut ChaCha8Rng) -> Percept {
        // A new camera frame when its time has come (small epsilon for float drift).
        if time_s + 1e-9 >= self.next_frame_s || self.held.is_none() {
            self.next_frame_s += 1.0 / self.cfg.rate_hz;
            if self.next_frame_s <= time_s {
                self.next_frame_s = time_s + 1.0 / self.cfg.rate_hz;
            }
            if self.cfg.dropout_prob > 0.0 && time_s >= self.occluded_until_s && rng.random::<f64>() < self.cfg.dropout_prob {
                self.occluded_until_s = time_s + self.cfg.dropout_s;
            }
            let occluded = time_s < self.occluded_until_s && self.held.is_some();
            if !occluded {
                let mut n = |s: f64| {
                    if s > 0.0 {
                        let z: f64 = StandardNormal.sample(rng);
                        s * z
                    } else {
                        0.0
                    }
                };
                let c = &self.cfg;
                let err =
                    Vector3::new(c.bias_m[0] + n(c.noise_std_m[0]), c.bias_m[1] + n(c.noise_std_m[1]), c.bias_m[2] + n(c.noise_std_m[2]));
                let yaw = truth.yaw_rad + n(c.yaw_noise_deg.to_radians());
                self.held = Some(Percept { position: truth.position + err, yaw_rad: yaw });
            }
        }
        self.held.expect("set above")
    }
}

/// The model a config describes: the oracle when it has no error at all.
pub fn from_config(cfg: &PerceptionConfig) -> Box<dyn Perception> {
    let exact = cfg.bias_m == [0.0; 3] && cfg.noise_std_m == [0.0; 3] && cfg.yaw_noise_deg == 0.0 && cfg.dropout_prob == 0.0;
    if exact {
        Box::new(Oracle)
    } else {
        Box::new(NoisyOracle::new(*cfg))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn noisy_oracle_holds_between_frames_and_adds_its_bias() {
        let cfg = PerceptionConfig { bias_m: [0.01, 0.0, 0.0], noise_std_m: [0.0, 0.002, 0.0], rate_hz: 20.0, ..Default::default() };
        let mut p = NoisyOracle::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut seen = Vec::new();
        // 60 Hz control, 20 Hz camera: each frame is held for 3 steps.
        for k in 0..12 {
            let t = k as f64 / 60.0;
            let truth = Percept { position: Point3::new(0.5, t * 0.1, 0.15), yaw_rad: 0.0 };
            seen.push(p.observe(t, &truth, &mut rng));
        }
        for f in 0..4 {
            assert_eq!(seen[3 * f], seen[3 * f + 1]);
            assert_eq!(seen[3 * f], seen[3 * f + 2]);
        }
        assert_ne!(seen[0], seen[3]);
        assert!(seen.iter().all(|s| (s.position.x - 0.51).abs() < 1e-12));
    }

    #[test]
    fn occlusion_holds_the_last_seen_value() {
        let cfg = PerceptionConfig { dropout_prob: 1.0, dropout_s: 10.0, noise_std_m: [0.001; 3], ..Default::default() };
        let mut p = NoisyOracle::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let first = p.observe(0.0, &Percept { position: Point3::origin(), yaw_rad: 0.0 }, &mut rng);
        for k in 1..30 {
            let t = k as f64 / 60.0;
            let o = p.observe(t, &Percept { position: Point3::new(1.0, 1.0, 1.0), yaw_rad: 1.0 }, &mut rng);
            assert_eq!(o, first, "occluded: the first frame is held");
        }
    }
}
