//! The environment's typed config (`[env]` in TOML): control rate, action
//! scale, episode length, the Eq. 14 reward terms (each switchable for the
//! ablations) and the perception model.
use serde::{Deserialize, Serialize};

use crate::util::{FieldError, Validate};

/// Reward of PAPER.md Eq. 14. Each term can be switched off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// +`success_bonus` when the gripper is within the zone with no collision (3000).
    pub success: bool,
    pub success_bonus: f64,
    /// +`distance_scale` * (last distance - distance) every step (1000 per m).
    pub distance: bool,
    pub distance_scale: f64,
    /// +`time_bonus` * steps left, on success (0.5).
    pub time_bonus: bool,
    pub time_bonus_per_step: f64,
    /// -`align_penalty` * |gripper yaw - object yaw| in degrees, for cartons (0.01).
    pub align: bool,
    pub align_penalty_per_deg: f64,
    /// -`collision_penalty` on any collision, which ends the episode (100).
    pub collision: bool,
    pub collision_penalty: f64,
    /// Not in Eq. 14, off by default: -`tilt_penalty_per_deg` * the gripper's
    /// tilt from pointing straight down, in degrees, every step the gripper is
    /// within `tilt_radius_m` of the grasp point (0.5 per degree, 0.10 m), so
    /// that a policy learns to enter the zone ready to grasp.
    pub tilt: bool,
    pub tilt_penalty_per_deg: f64,
    pub tilt_radius_m: f64,
}

impl RewardConfig {
    /// The reward of one step's gripper tilt (<= 0).
    pub fn tilt_reward(&self, tilt_deg: f64, distance_m: f64) -> f64 {
        if self.tilt && distance_m < self.tilt_radius_m {
            -self.tilt_penalty_per_deg * tilt_deg
        } else {
            0.0
        }
    }

    fn validate(&self) -> Result<(), (&'static str, String)> {
        let scales = [
            ("success_bonus", self.success_bonus),
            ("distance_scale", self.distance_scale),
            ("time_bonus_per_step", self.time_bonus_per_step),
            ("align_penalty_per_deg", self.align_penalty_per_deg),
            ("collision_penalty", self.collision_penalty),
            ("tilt_penalty_per_deg", self.tilt_penalty_per_deg),
            ("tilt_radius_m", self.tilt_radius_m),
        ];
        match scales.into_iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
            Some((field, v)) => Err((field, format!("{v} is not a finite number >= 0"))),
            None => Ok(()),
        }
    }
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            success: true,
            success_bonus: 3000.0,
            distance: true,
            distance_scale: 1000.0,
            time_bonus: true,
            time_bonus_per_step: 0.5,
            align: true,
            align_penalty_per_deg: 0.01,
            collision: true,
            collision_penalty: 100.0,
            tilt: false,
            tilt_penalty_per_deg: 0.5,
            tilt_radius_m: 0.10,
        }
    }
}

/// What the policy is told about the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionConfig {
    /// Constant error added to the observed position, m per axis (default 0).
    pub bias_m: [f64; 3],
    /// Standard deviation of the Gaussian error per camera frame, m per axis (default 0).
    pub noise_std_m: [f64; 3],
    /// Standard deviation of the yaw error per frame (deg, default 0).
    pub yaw_noise_deg: f64,
    /// Camera rate (Hz): the observation is held between frames (default 20).
    pub rate_hz: f64,
    /// Chance per frame that an occlusion starts (default 0).
    pub dropout_prob: f64,
    /// Length of an occlusion (s), during which the last seen value is held (default 0.25).
    pub dropout_s: f64,
    /// Report the yaw of round objects (can, cylinder, apple) as it is (default true). A
    /// camera cannot see it, and the camera pipeline reports 0; with false the model does too.
    pub yaw_of_round_objects: bool,
    /// Time from a frame to its result reaching the policy (s, default 0): the
    /// camera pipeline's processing time (`bench perception`).
    pub latency_s: f64,
    /// Pass the frames through the camera pipeline's track (`perception::Track`)
    /// and report its prediction for each step, as `eval --perception full --track`
    /// does (default false).
    pub track: bool,
}

impl PerceptionConfig {
    /// The training-time model of what the real pipeline gets wrong
    /// (`calibrate`'s fit): its bias and noise per axis at 20 Hz, and its
    /// missed frames as one-frame dropouts.
    pub fn from_error_model(e: &crate::localize::ErrorModel) -> PerceptionConfig {
        PerceptionConfig {
            bias_m: e.bias_m,
            noise_std_m: e.std_m,
            yaw_noise_deg: e.yaw_std_deg,
            rate_hz: 20.0,
            dropout_prob: 1.0 - e.detection_rate,
            dropout_s: 0.05,
            yaw_of_round_objects: false,
            latency_s: 0.0,
            track: false,
        }
    }
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        PerceptionConfig {
            bias_m: [0.0; 3],
            noise_std_m: [0.0; 3],
            yaw_noise_deg: 0.0,
            rate_hz: 20.0,
            dropout_prob: 0.0,
            dropout_s: 0.25,
            yaw_of_round_objects: true,
            latency_s: 0.0,
            track: false,
        }
    }
}

/// Everything one environment is made of: the engine settings, the scene's
/// randomization, the env itself and the scripted grasp cycle (the four
/// sections of a run's config that the env reads).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EnvSpec {
    pub physics: crate::physics::WorldParams,
    pub scene: crate::scene::SceneConfig,
    pub env: EnvConfig,
    pub pick: crate::task::PickPlaceParams,
}

/// The environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// Physics steps of 1/240 s per action (default 4: 60 Hz control).
    pub substeps: u32,
    /// Joint increment at action 1.0, rad (default 0.03: 1.8 rad/s at 60 Hz).
    pub action_scale_rad: f64,
    /// Actions per episode before truncation (default 200: 3.3 s at 60 Hz).
    pub max_steps: u32,
    /// Pre-grasp zone radius (m, PAPER.md 0.03).
    pub zone_m: f64,
    pub reward: RewardConfig,
    pub perception: PerceptionConfig,
    /// Run the scripted grasp-lift-place after a success and report its
    /// outcome in `info` (slow: seconds of simulated time; on in eval).
    pub pick_place_on_success: bool,
    /// Time from an action to its joint targets reaching the motors (s,
    /// default 0), in whole physics steps; until then the previous targets hold.
    pub actuation_delay_s: f64,
    /// Which floats the policy gets: "paper" (PAPER.md's 15, the default) or
    /// "speed" (those and the object's speed along the belt as perceived).
    pub observation: super::observation::ObsLayout,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            substeps: 4,
            action_scale_rad: 0.03,
            max_steps: 200,
            zone_m: 0.03,
            reward: RewardConfig::default(),
            perception: PerceptionConfig::default(),
            pick_place_on_success: false,
            actuation_delay_s: 0.0,
            observation: super::observation::ObsLayout::Paper,
        }
    }
}

impl Validate for EnvConfig {
    const SECTION: &'static str = "env";

    fn validate(&self) -> Result<(), FieldError> {
        let bad = |field: &str, reason: String| Err(EnvConfig::invalid(field, reason));
        if self.substeps == 0 || self.substeps > 240 {
            return bad("substeps", format!("{} is not in 1..=240", self.substeps));
        }
        if !(self.action_scale_rad > 0.0 && self.action_scale_rad <= 0.5) {
            return bad("action_scale_rad", format!("{} is not in (0, 0.5]", self.action_scale_rad));
        }
        if self.max_steps == 0 || self.max_steps > 100_000 {
            return bad("max_steps", format!("{} is not in 1..=100000", self.max_steps));
        }
        if !(self.zone_m > 0.0 && self.zone_m <= 0.2) {
            return bad("zone_m", format!("{} is not in (0, 0.2]", self.zone_m));
        }
        if !(0.0..=0.5).contains(&self.actuation_delay_s) {
            return bad("actuation_delay_s", format!("{} is not in [0, 0.5] s", self.actuation_delay_s));
        }
        if let Err((field, reason)) = self.reward.validate() {
            return bad(&format!("reward.{field}"), reason);
        }
        let p = &self.perception;
        if !(p.rate_hz > 0.0 && p.rate_hz <= 1000.0) {
            return bad("perception.rate_hz", format!("{} is not in (0, 1000]", p.rate_hz));
        }
        if !(0.0..=1.0).contains(&p.dropout_prob) {
            return bad("perception.dropout_prob", format!("{} is not in [0, 1]", p.dropout_prob));
        }
        if !(p.dropout_s >= 0.0) || p.noise_std_m.iter().any(|s| !(*s >= 0.0)) || !(p.yaw_noise_deg >= 0.0) {
            return bad("perception", "durations and standard deviations must be >= 0".into());
        }
        if !(0.0..=1.0).contains(&p.latency_s) {
            return bad("perception.latency_s", format!("{} is not in [0, 1]", p.latency_s));
        }
        if p.bias_m.iter().any(|b| !b.is_finite()) {
            return bad("perception.bias_m", "must be finite".into());
        }
        Ok(())
    }
}

impl EnvConfig {
    /// Control period (s).
    pub fn control_dt_s(&self, physics_dt_s: f64) -> f64 {
        self.substeps as f64 * physics_dt_s
    }

    /// The substeps that keep the control period `control_dt_s` at physics
    /// steps of `physics_dt_s`: a policy acts at the rate it was trained at
    /// whatever time step it is evaluated under. Err when the period is not a
    /// whole number of those steps.
    pub fn substeps_for(control_dt_s: f64, physics_dt_s: f64) -> Result<u32, String> {
        let n = (control_dt_s / physics_dt_s).round();
        if !(1.0..=240.0).contains(&n) || (n * physics_dt_s - control_dt_s).abs() > 1e-9 {
            return Err(format!("a control period of {control_dt_s} s is not a whole number of physics steps of {physics_dt_s} s"));
        }
        Ok(n as u32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substeps_keep_the_control_period_across_time_steps() {
        let period = EnvConfig::default().control_dt_s(1.0 / 240.0);
        assert_eq!(EnvConfig::substeps_for(period, 1.0 / 240.0), Ok(4));
        assert_eq!(EnvConfig::substeps_for(period, 1.0 / 120.0), Ok(2));
        assert_eq!(EnvConfig::substeps_for(period, 1.0 / 60.0), Ok(1));
        assert!(EnvConfig::substeps_for(period, 1.0 / 100.0).unwrap_err().contains("whole number"));
        assert!(EnvConfig::substeps_for(period, 1.0 / 30.0).is_err(), "longer than the period");
    }

    #[test]
    fn the_tilt_term_is_off_by_default_and_counts_only_near_the_grasp_point() {
        let off = RewardConfig::default();
        assert_eq!(off.tilt_reward(30.0, 0.05), 0.0);
        let on = RewardConfig { tilt: true, ..off };
        assert_eq!(on.tilt_reward(30.0, 0.05), -15.0);
        assert_eq!(on.tilt_reward(30.0, 0.10), 0.0, "the radius is exclusive");
        assert_eq!(on.tilt_reward(0.0, 0.01), 0.0);
    }

    #[test]
    fn a_reward_scale_that_is_not_a_finite_non_negative_number_is_refused_by_name() {
        for (field, set) in [
            ("reward.tilt_penalty_per_deg", (|r: &mut RewardConfig| r.tilt_penalty_per_deg = f64::NAN) as fn(&mut RewardConfig)),
            ("reward.tilt_radius_m", |r| r.tilt_radius_m = -0.1),
            ("reward.success_bonus", |r| r.success_bonus = f64::INFINITY),
        ] {
            let mut cfg = EnvConfig::default();
            set(&mut cfg.reward);
            let err = cfg.validate().expect_err(field).to_string();
            assert!(err.contains(field), "{err}");
        }
        EnvConfig::default().validate().unwrap();
    }
}
