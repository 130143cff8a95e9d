//! The scene's randomization config (`[scene]` in TOML) and the seeded
//! sampling of one episode from it. Everything random goes through one
//! `ChaCha8Rng` passed in explicitly.
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::util::{FieldError, Validate};

use super::objects::{ObjectKind, ObjectSpec};

/// A closed interval `[min, max]`; `min == max` is a fixed value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

impl Range {
    pub const fn fixed(v: f64) -> Range {
        Range { min: v, max: v }
    }

    pub const fn new(min: f64, max: f64) -> Range {
        Range { min, max }
    }

    /// The middle of the range.
    pub fn mid(&self) -> f64 {
        0.5 * (self.min + self.max)
    }

    /// A uniform sample (the fixed value without touching the RNG).
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> f64 {
        if self.min == self.max {
            self.min
        } else {
            rng.random_range(self.min..=self.max)
        }
    }

    fn check(&self, field: &str, lo: f64, hi: f64) -> Result<(), FieldError> {
        let bad = |reason: String| Err(FieldError::new("scene", field, reason));
        if !self.min.is_finite() || !self.max.is_finite() {
            return bad("bounds must be finite".into());
        }
        if self.min > self.max {
            return bad(format!("min {} exceeds max {}", self.min, self.max));
        }
        if self.min < lo || self.max > hi {
            return bad(format!("[{}, {}] is outside the allowed [{lo}, {hi}]", self.min, self.max));
        }
        Ok(())
    }
}

/// Which axis a vibration shakes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

/// What a vibration moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VibrationMode {
    /// Only what the camera and the perception see (PAPER.md Table 5:
    /// "sinusoidal position error"); the body rides the belt undisturbed.
    Observation,
    /// The belt surface itself shakes on the axis, and friction and contact
    /// carry the object with it (or let it slip): a physical disturbance.
    Body,
}

/// A 2 Hz (by default) sinusoid of some amplitude on one axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vibration {
    pub axis: Axis,
    /// Amplitude in m (PAPER.md: 0.01 and 0.02).
    pub amplitude_m: f64,
    /// Frequency in Hz (default 2).
    #[serde(default = "default_vibration_hz")]
    pub frequency_hz: f64,
    #[serde(default = "default_vibration_mode")]
    pub mode: VibrationMode,
}

impl Vibration {
    /// The displacement at time `t_s` (s) with phase `phase_rad`, on its axis (m).
    pub fn offset(&self, t_s: f64, phase_rad: f64) -> nalgebra::Vector3<f64> {
        let s = self.amplitude_m * (std::f64::consts::TAU * self.frequency_hz * t_s + phase_rad).sin();
        match self.axis {
            Axis::X => nalgebra::Vector3::new(s, 0.0, 0.0),
            Axis::Y => nalgebra::Vector3::new(0.0, s, 0.0),
            Axis::Z => nalgebra::Vector3::new(0.0, 0.0, s),
        }
    }
}

fn default_vibration_hz() -> f64 {
    2.0
}

fn default_vibration_mode() -> VibrationMode {
    VibrationMode::Observation
}

/// Vibrations drawn per episode, for training a policy that copes with
/// them (PAPER.md Table 5's rows as a distribution rather than one setting).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomVibration {
    /// Chance that an episode shakes at all.
    pub probability: f64,
    /// Amplitude in m, uniform (PAPER.md: 0.01 and 0.02).
    pub amplitude_m: Range,
    /// Frequency in Hz (default 2).
    #[serde(default = "default_vibration_hz")]
    pub frequency_hz: f64,
    /// Axes drawn uniformly.
    pub axes: Vec<Axis>,
    /// What shakes, drawn uniformly (both readings of PAPER.md by default).
    #[serde(default = "both_vibration_modes")]
    pub modes: Vec<VibrationMode>,
}

fn both_vibration_modes() -> Vec<VibrationMode> {
    vec![VibrationMode::Observation, VibrationMode::Body]
}

impl RandomVibration {
    /// One episode's vibration, or None (the draw order is fixed: whether, amplitude, axis, mode).
    fn sample(&self, rng: &mut ChaCha8Rng) -> Option<Vibration> {
        let shakes = rng.random::<f64>() < self.probability;
        let amplitude_m = self.amplitude_m.sample(rng);
        let axis = self.axes[rng.random_range(0..self.axes.len())];
        let mode = self.modes[rng.random_range(0..self.modes.len())];
        shakes.then_some(Vibration { axis, amplitude_m, frequency_hz: self.frequency_hz, mode })
    }
}

/// A speed range drawn instead of `speed_mps` in a share of the episodes:
/// the emphasis a curriculum puts on the speeds a policy does worst at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedBand {
    pub min: f64,
    pub max: f64,
    /// Chance that an episode's speed comes from this band.
    pub probability: f64,
}

/// Randomization of the conveyor cell. Defaults: PAPER.md Stage 1 (can,
/// 0.05 m/s), spawned 0.30 m upstream of the robot's y, on the belt centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneConfig {
    /// Belt speed in m/s (default fixed 0.05; PAPER.md range 0.03-0.22).
    pub speed_mps: Range,
    /// Bands drawn instead of `speed_mps`, each with its probability (their
    /// sum at most 1; default none).
    pub speed_mix: Vec<SpeedBand>,
    /// Object kinds drawn uniformly (default ["can"]).
    pub objects: Vec<ObjectKind>,
    /// Spawn position along the belt, m in the belt frame (default -0.30: upstream).
    pub spawn_along_m: Range,
    /// Lateral offset from the belt centre line, m (default 0).
    pub spawn_lateral_m: Range,
    /// Yaw on the belt in degrees (default 0-360; PAPER.md carton study 0-20).
    pub yaw_deg: Range,
    /// Carton length (x) and width (y) in m (PAPER.md Stage 2: 0.05-0.06, 0.03-0.045).
    pub carton_length_m: Range,
    pub carton_width_m: Range,
    /// Localization-study cylinders: radius and height in m (0.02-0.03, 0.08-0.12).
    pub cylinder_radius_m: Range,
    pub cylinder_height_m: Range,
    /// Randomize object colours around their nominal ones (default true).
    pub randomize_colors: bool,
    /// Optional vibration (PAPER.md Table 5).
    pub vibration: Option<Vibration>,
    /// Optional vibrations drawn per episode (exclusive with `vibration`).
    pub vibration_random: Option<RandomVibration>,
}

impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig {
            speed_mps: Range::fixed(0.05),
            speed_mix: Vec::new(),
            objects: vec![ObjectKind::Can],
            spawn_along_m: Range::fixed(-0.30),
            spawn_lateral_m: Range::fixed(0.0),
            yaw_deg: Range::new(0.0, 360.0),
            carton_length_m: Range::new(0.05, 0.06),
            carton_width_m: Range::new(0.03, 0.045),
            cylinder_radius_m: Range::new(0.02, 0.03),
            cylinder_height_m: Range::new(0.08, 0.12),
            randomize_colors: true,
            vibration: None,
            vibration_random: None,
        }
    }
}

/// Largest belt speed accepted (m/s): far above the paper's 0.22, below absurd.
pub const MAX_SPEED_MPS: f64 = 1.0;

impl Validate for SceneConfig {
    const SECTION: &'static str = "scene";

    /// Checks every field; the error names the field.
    fn validate(&self) -> Result<(), FieldError> {
        self.speed_mps.check("speed_mps", 0.0, MAX_SPEED_MPS)?;
        for (i, b) in self.speed_mix.iter().enumerate() {
            Range::new(b.min, b.max).check(&format!("speed_mix[{i}]"), 0.0, MAX_SPEED_MPS)?;
            if !(0.0..=1.0).contains(&b.probability) {
                return Err(SceneConfig::invalid(format!("speed_mix[{i}].probability"), format!("{} is outside [0, 1]", b.probability)));
            }
        }
        let total: f64 = self.speed_mix.iter().map(|b| b.probability).sum();
        if total > 1.0 + 1e-9 {
            return Err(SceneConfig::invalid("speed_mix", format!("the probabilities add up to {total}, more than 1")));
        }
        if self.objects.is_empty() {
            return Err(SceneConfig::invalid("objects", "needs at least one object kind"));
        }
        self.spawn_along_m.check("spawn_along_m", -0.9, 0.9)?;
        self.spawn_lateral_m.check("spawn_lateral_m", -0.15, 0.15)?;
        self.yaw_deg.check("yaw_deg", -360.0, 720.0)?;
        self.carton_length_m.check("carton_length_m", 0.02, 0.075)?;
        self.carton_width_m.check("carton_width_m", 0.02, 0.075)?;
        self.cylinder_radius_m.check("cylinder_radius_m", 0.01, 0.037)?;
        self.cylinder_height_m.check("cylinder_height_m", 0.03, 0.2)?;
        if let Some(v) = &self.vibration {
            let field = |f: &str| format!("vibration.{f}");
            if !(v.amplitude_m >= 0.0 && v.amplitude_m <= 0.1) {
                return Err(SceneConfig::invalid(field("amplitude_m"), format!("{} m is not in [0, 0.1]", v.amplitude_m)));
            }
            if !(v.frequency_hz > 0.0 && v.frequency_hz <= 30.0) {
                return Err(SceneConfig::invalid(field("frequency_hz"), format!("{} Hz is not in (0, 30]", v.frequency_hz)));
            }
        }
        if let Some(r) = &self.vibration_random {
            let bad = |f: &str, reason: String| Err(SceneConfig::invalid(format!("vibration_random.{f}"), reason));
            if self.vibration.is_some() {
                return bad("probability", "vibration and vibration_random are exclusive".into());
            }
            if !(0.0..=1.0).contains(&r.probability) {
                return bad("probability", format!("{} is not in [0, 1]", r.probability));
            }
            r.amplitude_m.check("vibration_random.amplitude_m", 0.0, 0.1)?;
            if !(r.frequency_hz > 0.0 && r.frequency_hz <= 30.0) {
                return bad("frequency_hz", format!("{} Hz is not in (0, 30]", r.frequency_hz));
            }
            if r.axes.is_empty() || r.modes.is_empty() {
                return bad(if r.axes.is_empty() { "axes" } else { "modes" }, "needs at least one".into());
            }
        }
        Ok(())
    }
}

impl SceneConfig {
    /// The same randomization with no vibration at all (neither the fixed
    /// one nor the random ones): what studies and datasets sample.
    pub fn still(&self) -> SceneConfig {
        SceneConfig { vibration: None, vibration_random: None, ..self.clone() }
    }

    /// The same randomization at belt speeds drawn from `speed` alone (its
    /// `speed_mix` bands dropped): what an evaluation at a chosen speed runs.
    pub fn at_speed(&self, speed: Range) -> SceneConfig {
        SceneConfig { speed_mps: speed, speed_mix: Vec::new(), ..self.clone() }
    }

    /// One episode's belt speed: from `speed_mps`, or from a band of
    /// `speed_mix` (one more draw, made only when there are bands).
    fn sample_speed(&self, rng: &mut ChaCha8Rng) -> f64 {
        if self.speed_mix.is_empty() {
            return self.speed_mps.sample(rng);
        }
        let mut u = rng.random::<f64>();
        for b in &self.speed_mix {
            if u < b.probability {
                return Range::new(b.min, b.max).sample(rng);
            }
            u -= b.probability;
        }
        self.speed_mps.sample(rng)
    }

    /// Samples one episode. The draw order is fixed (speed, kind, pose,
    /// sizes, colours, vibration phase, then the random vibration's draws if
    /// configured) so a seed always gives the same episode.
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> EpisodeSpec {
        let speed_mps = self.sample_speed(rng);
        let kind = self.objects[rng.random_range(0..self.objects.len())];
        let along_m = self.spawn_along_m.sample(rng);
        let lateral_m = self.spawn_lateral_m.sample(rng);
        let yaw_rad = self.yaw_deg.sample(rng).to_radians();
        let mut object = match kind {
            ObjectKind::Carton => {
                let l = self.carton_length_m.sample(rng);
                let w = self.carton_width_m.sample(rng);
                ObjectSpec::carton(l, w)
            }
            ObjectKind::Cylinder => {
                let r = self.cylinder_radius_m.sample(rng);
                let h = self.cylinder_height_m.sample(rng);
                ObjectSpec::cylinder(r, h)
            }
            other => ObjectSpec::nominal(other),
        };
        if self.randomize_colors {
            for c in object.appearance.base_rgba.iter_mut().take(3) {
                *c = (*c + rng.random_range(-0.12f32..=0.12f32)).clamp(0.0, 1.0);
            }
        }
        let vibration_phase_rad = rng.random_range(0.0..std::f64::consts::TAU);
        let vibration = match &self.vibration_random {
            Some(r) => r.sample(rng),
            None => self.vibration,
        };
        EpisodeSpec { speed_mps, object, along_m, lateral_m, yaw_rad, vibration, vibration_phase_rad }
    }
}

/// One sampled episode: everything the cell needs to set itself up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSpec {
    pub speed_mps: f64,
    pub object: ObjectSpec,
    /// Spawn position in the belt frame (m).
    pub along_m: f64,
    pub lateral_m: f64,
    /// Yaw about z in the belt frame (rad).
    pub yaw_rad: f64,
    pub vibration: Option<Vibration>,
    pub vibration_phase_rad: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn same_seed_same_episode() {
        let cfg =
            SceneConfig { speed_mps: Range::new(0.03, 0.22), objects: vec![ObjectKind::Can, ObjectKind::Carton], ..SceneConfig::default() };
        let a: Vec<EpisodeSpec> = {
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            (0..20).map(|_| cfg.sample(&mut rng)).collect()
        };
        let b: Vec<EpisodeSpec> = {
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            (0..20).map(|_| cfg.sample(&mut rng)).collect()
        };
        assert_eq!(a, b);
        assert!(a.iter().all(|e| (0.03..=0.22).contains(&e.speed_mps)));
        assert!(a.iter().any(|e| e.object.kind == ObjectKind::Carton) && a.iter().any(|e| e.object.kind == ObjectKind::Can));
        for e in a.iter().filter(|e| e.object.kind == ObjectKind::Carton) {
            let w = e.object.grip_width_m();
            assert!((0.03..=0.045).contains(&w));
        }
    }

    #[test]
    fn nonsense_values_name_their_field() {
        let bad = |cfg: SceneConfig| cfg.validate().unwrap_err().field;
        assert_eq!(bad(SceneConfig { speed_mps: Range::fixed(-0.1), ..Default::default() }), "speed_mps");
        assert_eq!(bad(SceneConfig { speed_mps: Range::new(0.2, 0.1), ..Default::default() }), "speed_mps");
        assert_eq!(bad(SceneConfig { speed_mps: Range::fixed(50.0), ..Default::default() }), "speed_mps");
        assert_eq!(bad(SceneConfig { objects: vec![], ..Default::default() }), "objects");
        assert_eq!(bad(SceneConfig { carton_width_m: Range::new(0.05, 0.04), ..Default::default() }), "carton_width_m");
        let vib = Vibration { axis: Axis::Z, amplitude_m: -1.0, frequency_hz: 2.0, mode: VibrationMode::Body };
        assert_eq!(bad(SceneConfig { vibration: Some(vib), ..Default::default() }), "vibration.amplitude_m");
        assert!(SceneConfig::default().validate().is_ok());
        let band = |min, max, probability| SpeedBand { min, max, probability };
        assert_eq!(bad(SceneConfig { speed_mix: vec![band(0.1, 0.05, 0.5)], ..Default::default() }), "speed_mix[0]");
        assert_eq!(bad(SceneConfig { speed_mix: vec![band(0.03, 0.05, f64::NAN)], ..Default::default() }), "speed_mix[0].probability");
        assert_eq!(bad(SceneConfig { speed_mix: vec![band(0.03, 0.05, 0.6), band(0.1, 0.2, 0.6)], ..Default::default() }), "speed_mix");
    }

    #[test]
    fn speed_bands_take_their_share_and_leave_the_draws_alone_when_absent() {
        let plain = SceneConfig { speed_mps: Range::new(0.03, 0.22), ..SceneConfig::default() };
        let mixed = SceneConfig { speed_mix: vec![SpeedBand { min: 0.03, max: 0.05, probability: 0.5 }], ..plain.clone() };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 4000;
        let slow = (0..n).filter(|_| mixed.sample(&mut rng).speed_mps <= 0.05).count() as f64 / n as f64;
        // 0.5 from the band, and 0.5 x 2/19 of the rest from the uniform range.
        let expected = 0.5 + 0.5 * 0.02 / 0.19;
        assert!((slow - expected).abs() < 0.03, "{slow} against {expected}");
        let empty = SceneConfig { speed_mix: Vec::new(), ..plain.clone() };
        let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(9), ChaCha8Rng::seed_from_u64(9));
        assert_eq!(plain.sample(&mut a), empty.sample(&mut b));
        assert!(mixed.at_speed(Range::fixed(0.2)).speed_mix.is_empty(), "a chosen speed drops the bands");
        let parsed: SceneConfig = toml::from_str("speed_mix = [{ min = 0.03, max = 0.07, probability = 0.4 }]").unwrap();
        assert_eq!(parsed.speed_mix, vec![SpeedBand { min: 0.03, max: 0.07, probability: 0.4 }]);
    }

    #[test]
    fn random_vibrations_are_drawn_per_episode_and_leave_other_draws_alone() {
        let plain = SceneConfig { speed_mps: Range::new(0.03, 0.22), ..SceneConfig::default() };
        let random = SceneConfig {
            vibration_random: Some(RandomVibration {
                probability: 0.5,
                amplitude_m: Range::new(0.005, 0.02),
                frequency_hz: 2.0,
                axes: vec![Axis::X, Axis::Y, Axis::Z],
                modes: both_vibration_modes(),
            }),
            ..plain.clone()
        };
        let draw = |cfg: &SceneConfig| -> Vec<EpisodeSpec> {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            (0..400).map(|_| cfg.sample(&mut rng)).collect()
        };
        let (a, b) = (draw(&plain), draw(&random));
        // The first episode's draws before the vibration's are the same.
        assert_eq!((a[0].speed_mps, a[0].yaw_rad), (b[0].speed_mps, b[0].yaw_rad));
        let shaken: Vec<Vibration> = b.iter().filter_map(|e| e.vibration).collect();
        assert!((150..250).contains(&shaken.len()), "{} of 400 shake", shaken.len());
        assert!(shaken.iter().all(|v| (0.005..=0.02).contains(&v.amplitude_m) && v.frequency_hz == 2.0));
        for axis in [Axis::X, Axis::Y, Axis::Z] {
            assert!(shaken.iter().any(|v| v.axis == axis), "{axis:?} drawn");
        }
        assert!(shaken.iter().any(|v| v.mode == VibrationMode::Body) && shaken.iter().any(|v| v.mode == VibrationMode::Observation));
        let bad = |cfg: SceneConfig| cfg.validate().unwrap_err().field;
        let with = |f: &dyn Fn(&mut RandomVibration)| {
            let mut c = random.clone();
            f(c.vibration_random.as_mut().unwrap());
            c
        };
        assert_eq!(bad(with(&|r| r.probability = 1.5)), "vibration_random.probability");
        assert_eq!(bad(with(&|r| r.axes.clear())), "vibration_random.axes");
        assert_eq!(bad(with(&|r| r.amplitude_m = Range::new(0.0, 0.5))), "vibration_random.amplitude_m");
        let both = SceneConfig {
            vibration: Some(Vibration { axis: Axis::Z, amplitude_m: 0.01, frequency_hz: 2.0, mode: VibrationMode::Body }),
            ..random.clone()
        };
        assert!(both.validate().unwrap_err().reason.contains("exclusive"));
        assert!(random.validate().is_ok());
    }

    #[test]
    fn unknown_object_in_toml_is_rejected_by_name() {
        let err = toml::from_str::<SceneConfig>("objects = [\"banana\"]").unwrap_err().to_string();
        assert!(err.contains("banana"), "{err}");
    }
}
