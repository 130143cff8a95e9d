//! How the policy sees the object: a perception model behind a trait, a
//! component the env owns. Here, for training: the oracle (truth) and the
//! oracle with an error model (bias and Gaussian noise per axis, camera
//! frames at a fixed rate held between frames, occlusion dropouts). The
//! camera in the loop (`crate::pipeline::CameraPipeline`) implements the same
//! trait, so evaluation, training and the bindings get it the same way.
use std::any::Any;
use std::collections::VecDeque;

use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::config::PerceptionConfig;
use super::error::EnvError;
use crate::scene::Cell;
use crate::track::{Track, TrackParams};

/// What perception reports about the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percept {
    /// Class id of the object (`ObjectKind::class_id`).
    pub class_id: u8,
    /// The object's grasp point in the robot (world) frame, m.
    pub position: Point3<f64>,
    /// Yaw about z, rad.
    pub yaw_rad: f64,
    /// Speed along the belt (+y), m/s.
    pub speed_mps: f64,
}

/// The object's speed along the belt as the frames seen report it: with a
/// track its fitted speed (Theil-Sen over its window), without one the
/// difference of the last two frames seen (0 before the second). What the
/// noise model and the camera pipeline both report.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SeenSpeed {
    last: Option<(f64, f64)>,
    difference_mps: f64,
}

impl SeenSpeed {
    /// A new episode: nothing seen.
    pub fn reset(&mut self) {
        *self = SeenSpeed::default();
    }

    /// A frame taken at `taken_s` saw the object at `y` (m along the belt's direction).
    pub fn add(&mut self, taken_s: f64, y: f64) {
        if let Some((t0, y0)) = self.last {
            if taken_s > t0 {
                self.difference_mps = (y - y0) / (taken_s - t0);
            }
        }
        self.last = Some((taken_s, y));
    }

    /// The speed to report: the track's when there is one.
    pub fn speed_mps(&self, track: Option<&Track>) -> f64 {
        match track {
            Some(t) => t.speed_mps().unwrap_or(0.0),
            None => self.difference_mps,
        }
    }
}

/// A perception model. `observe` is called after every reset and every
/// step with the cell as it is then; it returns what the policy gets.
pub trait Perception: Send {
    /// A new episode begins (called before its first `observe`).
    fn reset(&mut self);
    /// What the policy is told now. `truth` is the object as the simulator
    /// knows it (what the oracle models start from; a camera looks at `cell`
    /// instead). `ended`: the episode has just ended, so nothing will act on
    /// this observation.
    fn observe(&mut self, cell: &Cell, truth: &Percept, ended: bool, rng: &mut ChaCha8Rng) -> Result<Percept, EnvError>;
    /// The model itself, for reports that need its own figures.
    fn as_any(&self) -> &dyn Any;
}

/// When camera frames are taken, in simulated time: one every `1 / rate`
/// seconds from the episode's start, a frame due when its time has come
/// (1 ns of slack for float drift). The one clock of every camera model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameClock {
    period_s: f64,
    next_s: f64,
}

impl FrameClock {
    pub fn new(rate_hz: f64) -> FrameClock {
        FrameClock { period_s: 1.0 / rate_hz, next_s: 0.0 }
    }

    /// Back to the episode's start: the next frame is due at once.
    pub fn reset(&mut self) {
        self.next_s = 0.0;
    }

    /// True when a frame is due at `time_s`.
    pub fn is_due(&self, time_s: f64) -> bool {
        time_s + 1e-9 >= self.next_s
    }

    /// Takes the frame of `time_s`: the next one is a period later (or a
    /// period after `time_s`, when frames were skipped).
    pub fn advance(&mut self, time_s: f64) {
        self.next_s += self.period_s;
        if self.next_s <= time_s {
            self.next_s = time_s + self.period_s;
        }
    }

    /// `is_due`, then `advance` if it was.
    pub fn tick(&mut self, time_s: f64) -> bool {
        let due = self.is_due(time_s);
        if due {
            self.advance(time_s);
        }
        due
    }
}

/// A yaw wrapped into [-pi, pi).
pub fn wrap_yaw(yaw_rad: f64) -> f64 {
    (yaw_rad + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// The truth, every step.
#[derive(Debug, Clone, Default)]
pub struct Oracle;

impl Perception for Oracle {
    fn reset(&mut self) {}
    fn observe(&mut self, _cell: &Cell, truth: &Percept, _ended: bool, _rng: &mut ChaCha8Rng) -> Result<Percept, EnvError> {
        Ok(Percept { yaw_rad: wrap_yaw(truth.yaw_rad), ..*truth })
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// The truth plus an error model, sampled at the camera rate, each frame
/// seen `latency_s` after it was taken (the episode's first at once: the
/// object was in view before the episode began), optionally through the
/// camera pipeline's track.
#[derive(Debug, Clone)]
pub struct NoisyOracle {
    cfg: PerceptionConfig,
    clock: FrameClock,
    occluded_until_s: f64,
    /// The last frame seen.
    held: Option<Percept>,
    /// Frames taken and not yet seen, with when they were taken, oldest first.
    pending: VecDeque<(f64, Option<Percept>)>,
    track: Option<Track>,
    speed: SeenSpeed,
}

impl NoisyOracle {
    pub fn new(cfg: PerceptionConfig) -> NoisyOracle {
        let track = cfg.track.then(|| Track::new(TrackParams::default()));
        NoisyOracle {
            cfg,
            clock: FrameClock::new(cfg.rate_hz),
            occluded_until_s: -1.0,
            held: None,
            pending: VecDeque::new(),
            track,
            speed: SeenSpeed::default(),
        }
    }

    /// The model at `time_s` (the part of `observe` that needs no cell).
    fn sample(&mut self, time_s: f64, truth: &Percept, rng: &mut ChaCha8Rng) -> Percept {
        if self.clock.is_due(time_s) || self.held.is_none() {
            self.clock.advance(time_s);
            let frame = self.frame(time_s, truth, rng);
            self.pending.push_back((time_s, frame));
        }
        let first = self.held.is_none();
        while let Some(&(taken_s, frame)) = self.pending.front() {
            if !(first || taken_s + self.cfg.latency_s <= time_s + 1e-9) {
                break;
            }
            self.pending.pop_front();
            if let Some(f) = frame {
                if let Some(track) = &mut self.track {
                    track.add(taken_s, f.position);
                }
                self.speed.add(taken_s, f.position.y);
                self.held = Some(f);
            }
            if first {
                break;
            }
        }
        let held = self.held.expect("the first frame is never occluded");
        let speed_mps = self.speed.speed_mps(self.track.as_ref());
        match self.track.as_ref().and_then(|t| t.estimate(time_s)) {
            Some(position) => Percept { position, speed_mps, ..held },
            None => Percept { speed_mps, ..held },
        }
    }

    /// One camera frame of `truth`: the object with its error, or None when occluded.
    fn frame(&mut self, time_s: f64, truth: &Percept, rng: &mut ChaCha8Rng) -> Option<Percept> {
        if self.cfg.dropout_prob > 0.0 && time_s >= self.occluded_until_s && rng.random::<f64>() < self.cfg.dropout_prob {
            self.occluded_until_s = time_s + self.cfg.dropout_s;
        }
        if time_s < self.occluded_until_s && self.held.is_some() {
            return None;
        }
        let mut n = |s: f64| {
            if s > 0.0 {
                let z: f64 = StandardNormal.sample(rng);
                s * z
            } else {
                0.0
            }
        };
        let c = &self.cfg;
        let err = Vector3::new(c.bias_m[0] + n(c.noise_std_m[0]), c.bias_m[1] + n(c.noise_std_m[1]), c.bias_m[2] + n(c.noise_std_m[2]));
        let yaw = truth.yaw_rad + n(c.yaw_noise_deg.to_radians());
        Some(Percept { class_id: truth.class_id, position: truth.position + err, yaw_rad: yaw, speed_mps: truth.speed_mps })
    }
}

impl Perception for NoisyOracle {
    fn reset(&mut self) {
        self.clock.reset();
        self.occluded_until_s = -1.0;
        self.held = None;
        self.pending.clear();
        self.speed.reset();
        if let Some(track) = &mut self.track {
            track.reset();
        }
    }

    fn observe(&mut self, cell: &Cell, truth: &Percept, _ended: bool, rng: &mut ChaCha8Rng) -> Result<Percept, EnvError> {
        let p = self.sample(cell.time_s(), truth, rng);
        Ok(Percept { yaw_rad: wrap_yaw(p.yaw_rad), ..p })
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// The model a config describes: the oracle when it has no error at all.
pub fn from_config(cfg: &PerceptionConfig) -> Box<dyn Perception> {
    let exact = cfg.bias_m == [0.0; 3]
        && cfg.noise_std_m == [0.0; 3]
        && cfg.yaw_noise_deg == 0.0
        && cfg.dropout_prob == 0.0
        && cfg.latency_s == 0.0
        && !cfg.track;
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
            let truth = Percept { class_id: 3, position: Point3::new(0.5, t * 0.1, 0.15), yaw_rad: 0.0, speed_mps: 0.0 };
            seen.push(p.sample(t, &truth, &mut rng));
        }
        for f in 0..4 {
            assert_eq!(seen[3 * f], seen[3 * f + 1]);
            assert_eq!(seen[3 * f], seen[3 * f + 2]);
        }
        assert_ne!(seen[0], seen[3]);
        assert!(seen.iter().all(|s| (s.position.x - 0.51).abs() < 1e-12));
    }

    #[test]
    fn a_frame_is_seen_its_latency_after_it_was_taken() {
        // 60 Hz control, 20 Hz camera, 70 ms latency: the frame of t = 0.05
        // is seen from t = 0.12 on (the episode's first at once).
        let cfg = PerceptionConfig { latency_s: 0.07, rate_hz: 20.0, ..Default::default() };
        let mut p = NoisyOracle::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let truth = |t: f64| Percept { class_id: 3, position: Point3::new(0.5, t, 0.15), yaw_rad: 0.0, speed_mps: 0.0 };
        let seen: Vec<f64> = (0..12).map(|k| k as f64 / 60.0).map(|t| p.sample(t, &truth(t), &mut rng).position.y).collect();
        let frame_of = |k: usize| (k as f64 / 60.0, seen[k]);
        assert_eq!(frame_of(0), (0.0, 0.0));
        // Up to 0.12 s the first frame is held, then the one of 0.05 s, from 0.17 s the one of 0.10 s.
        for k in 0..=6 {
            let (t, y) = frame_of(k);
            let expect = if t + 1e-9 < 0.12 { 0.0 } else { 0.05 };
            assert!((y - expect).abs() < 1e-12, "t {t}: saw the frame of {y}");
        }
        assert!((seen[10] - 0.05).abs() < 1e-12 && (seen[11] - 0.10).abs() < 1e-12, "{seen:?}");
    }

    #[test]
    fn with_the_track_the_model_predicts_past_its_latency() {
        let cfg = PerceptionConfig { latency_s: 0.1, track: true, noise_std_m: [0.001; 3], ..Default::default() };
        let mut p = NoisyOracle::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let truth = |t: f64| Percept { class_id: 3, position: Point3::new(0.5, -0.3 + 0.2 * t, 0.15), yaw_rad: 0.0, speed_mps: 0.0 };
        let mut worst = 0.0f64;
        for k in 0..180 {
            let t = k as f64 / 60.0;
            let seen = p.sample(t, &truth(t), &mut rng);
            if t > 1.0 {
                worst = worst.max((seen.position - truth(t).position).norm());
                assert!((seen.speed_mps - 0.2).abs() < 0.01, "t {t}: the track's speed {}", seen.speed_mps);
            }
        }
        // 0.1 s at 0.2 m/s is 2 cm of lag without the prediction.
        assert!(worst < 0.004, "worst error {worst}");
    }

    #[test]
    fn without_the_track_the_speed_is_the_difference_of_the_last_two_frames_seen() {
        // 60 Hz control, 20 Hz camera, exact frames of an object at 0.1 m/s.
        let cfg = PerceptionConfig { rate_hz: 20.0, latency_s: 0.05, ..Default::default() };
        let mut p = NoisyOracle::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let truth = |t: f64| Percept { class_id: 3, position: Point3::new(0.5, 0.1 * t, 0.15), yaw_rad: 0.0, speed_mps: 0.1 };
        let speeds: Vec<f64> = (0..12).map(|k| k as f64 / 60.0).map(|t| p.sample(t, &truth(t), &mut rng).speed_mps).collect();
        // Only the episode's first frame is seen before 0.10 s (the one of 0.05 s arrives then).
        assert!(speeds[..6].iter().all(|s| *s == 0.0), "{speeds:?}");
        assert!(speeds[6..].iter().all(|s| (s - 0.1).abs() < 1e-9), "{speeds:?}");
        p.reset();
        assert_eq!(p.sample(0.0, &truth(0.0), &mut rng).speed_mps, 0.0, "a new episode has seen one frame");
    }

    #[test]
    fn the_frame_clock_ticks_at_its_rate_and_catches_up_after_a_gap() {
        let mut c = FrameClock::new(20.0);
        let ticks: Vec<bool> = (0..7).map(|k| c.tick(k as f64 / 60.0)).collect();
        assert_eq!(ticks, [true, false, false, true, false, false, true]);
        // A gap of several periods: the next frame is a period after the late one.
        assert!(c.tick(1.0));
        assert!(!c.tick(1.04) && c.tick(1.05));
        c.reset();
        assert!(c.tick(0.0));
    }

    #[test]
    fn occlusion_holds_the_last_seen_value() {
        let cfg = PerceptionConfig { dropout_prob: 1.0, dropout_s: 10.0, noise_std_m: [0.001; 3], ..Default::default() };
        let mut p = NoisyOracle::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let first = p.sample(0.0, &Percept { class_id: 3, position: Point3::origin(), yaw_rad: 0.0, speed_mps: 0.0 }, &mut rng);
        for k in 1..30 {
            let t = k as f64 / 60.0;
            let o = p.sample(t, &Percept { class_id: 3, position: Point3::new(1.0, 1.0, 1.0), yaw_rad: 1.0, speed_mps: 0.0 }, &mut rng);
            assert_eq!(o, first, "occluded: the first frame is held");
        }
    }
}
