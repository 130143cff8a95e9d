//! The run configuration: typed, with defaults embedded from
//! configs/default.toml, overridable by `--config FILE`. Every error names
//! the file and the field.
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::env::EnvConfig;
use crate::physics::WorldParams;
use crate::render::RenderConfig;
use crate::rl::PpoConfig;
use crate::scene::SceneConfig;
use crate::task::PickPlaceParams;
use crate::util::Validate;

/// The default configuration, embedded in the binary.
pub const DEFAULT_TOML: &str = include_str!("../configs/default.toml");

/// `[physics] profile = "fast"`: the settings `reproduce physics` found
/// cheapest whose Stage 1 policies keep their success under PyBullet's
/// (results/README.md): 10 solver iterations and a 1/120 s step with the
/// motors' gains rescaled to keep the 1/240 s arm's response per second (the
/// longer step without them trains policies that fail under parity). A key
/// the file sets itself wins; unless the file sets `[env] substeps`, they are
/// set to keep the default control period (60 Hz) at the profile's step.
pub const FAST_PHYSICS: [(&str, toml::Value); 3] = [
    ("solver_iterations", toml::Value::Integer(10)),
    ("dt_s", toml::Value::Float(1.0 / 120.0)),
    ("motor_gain_dt_s", toml::Value::Float(1.0 / 240.0)),
];

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config {path}: {error}")]
    Read { path: PathBuf, error: std::io::Error },
    #[error("invalid config {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("invalid config {path}: field {field}: {reason}")]
    Field { path: PathBuf, field: String, reason: String },
}

/// Where the project's assets are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AssetsConfig {
    /// Panda URDF; relative paths are taken from the assets folder
    /// (default "franka_panda/panda.urdf").
    pub panda_urdf: PathBuf,
}

impl Default for AssetsConfig {
    fn default() -> Self {
        AssetsConfig { panda_urdf: PathBuf::from("franka_panda/panda.urdf") }
    }
}

impl AssetsConfig {
    /// The Panda URDF path, resolved against the assets folder.
    pub fn panda_urdf_path(&self) -> PathBuf {
        if self.panda_urdf.is_absolute() {
            self.panda_urdf.clone()
        } else {
            crate::robot::assets_dir().join(&self.panda_urdf)
        }
    }
}

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// The learner `train` runs (`train --algo`).
    pub algo: crate::rl::Algo,
    /// Engine settings (PyBullet 3.2.7's by default).
    pub physics: WorldParams,
    pub assets: AssetsConfig,
    /// The conveyor cell's randomization.
    pub scene: SceneConfig,
    /// The scripted grasp-lift-place cycle.
    pub pick_place: PickPlaceParams,
    /// The grasping environment (control rate, reward, perception).
    pub env: EnvConfig,
    /// PPO.
    pub ppo: PpoConfig,
    /// SAC, TD3 and DDPG.
    pub offpolicy: crate::rl::OffPolicyConfig,
    /// The camera and the renderer.
    pub render: RenderConfig,
    /// The detector's dataset (labels, augmentation, split, export).
    pub dataset: crate::dataset::DatasetConfig,
}

impl Config {
    /// The embedded default.
    pub fn embedded() -> Config {
        Config::parse(Path::new("<embedded configs/default.toml>"), DEFAULT_TOML).expect("embedded config is valid")
    }

    /// Reads and validates a TOML file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Read { path: path.to_path_buf(), error })?;
        Config::parse(path, &text)
    }

    /// Parses and validates TOML text; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Config, ConfigError> {
        let parse_error =
            |e: toml::de::Error| ConfigError::Parse { path: path.to_path_buf(), message: e.to_string().trim_end().to_string() };
        let mut config: Config = toml::from_str(text).map_err(parse_error)?;
        if config.physics.profile == crate::physics::PhysicsProfile::Fast {
            config = Config::with_fast_physics(text).map_err(|message| ConfigError::Parse { path: path.to_path_buf(), message })?;
        }
        config.physics.validate().map_err(|e| ConfigError::Field {
            path: path.to_path_buf(),
            field: match &e {
                crate::physics::PhysicsError::Invalid { field, .. } => format!("physics.{field}"),
                _ => "physics".to_string(),
            },
            reason: e.to_string(),
        })?;
        fn check<T: Validate>(path: &Path, section: &T) -> Result<(), ConfigError> {
            section.validate().map_err(|e| ConfigError::Field { path: path.to_path_buf(), field: e.path(), reason: e.reason })
        }
        check(path, &config.scene)?;
        check(path, &config.env)?;
        check(path, &config.ppo)?;
        check(path, &config.offpolicy)?;
        check(path, &config.pick_place)?;
        check(path, &config.dataset)?;
        check(path, &config.render)?;
        Ok(config)
    }

    /// `text` (already parsed once) with `FAST_PHYSICS` in the `[physics]`
    /// keys it leaves unset, and `[env] substeps`, when unset, keeping the
    /// default control period at the resolved step.
    fn with_fast_physics(text: &str) -> Result<Config, String> {
        let mut table: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        let physics = table.get_mut("physics").and_then(toml::Value::as_table_mut).expect("the fast profile was read from [physics]");
        for (key, value) in FAST_PHYSICS {
            physics.entry(key).or_insert(value);
        }
        let env_sets_substeps = table.get("env").and_then(toml::Value::as_table).is_some_and(|env| env.contains_key("substeps"));
        let mut config: Config = toml::Table::try_into(table).map_err(|e| e.to_string())?;
        if !env_sets_substeps {
            let defaults = Config::default();
            let period = defaults.env.control_dt_s(defaults.physics.dt_s);
            config.env.substeps = crate::env::EnvConfig::substeps_for(period, config.physics.dt_s)
                .map_err(|e| format!("[physics] profile = \"fast\" with dt_s = {}: {e}; set [env] substeps", config.physics.dt_s))?;
        }
        Ok(config)
    }

    /// The four sections an environment is made of.
    pub fn env_spec(&self) -> crate::env::EnvSpec {
        crate::env::EnvSpec { physics: self.physics.clone(), scene: self.scene.clone(), env: self.env.clone(), pick: self.pick_place }
    }

    /// Where the learner clips its normalized observations: a policy acts on
    /// them clipped so.
    pub fn clip_obs(&self) -> f64 {
        match self.algo {
            crate::rl::Algo::Ppo => self.ppo.clip_obs,
            _ => self.offpolicy.clip_obs,
        }
    }

    /// The resolved configuration as TOML, to be saved next to outputs.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("config serializes")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::ObjectKind;

    #[test]
    fn embedded_config_is_pybullet_defaults() {
        let c = Config::embedded();
        assert_eq!(c.physics, WorldParams::default());
        assert_eq!(c.physics.solver_iterations, 50);
        assert!((c.physics.dt_s - 1.0 / 240.0).abs() < 1e-15);
    }

    #[test]
    fn bad_fields_are_named() {
        let p = Path::new("my.toml");
        let err = Config::parse(p, "[physics]\ndt_s = -1.0\n").unwrap_err().to_string();
        assert!(err.contains("my.toml") && err.contains("physics.dt_s"), "{err}");
        let err = Config::parse(p, "[physics]\nsolver_iters = 3\n").unwrap_err().to_string();
        assert!(err.contains("my.toml") && err.contains("solver_iters"), "{err}");
        let err = Config::parse(p, "[render]\nwidth_px = 0\n").unwrap_err().to_string();
        assert!(err.contains("my.toml") && err.contains("render.width_px"), "{err}");
        let err = Config::parse(p, "[pick_place]\nclose_time_s = -0.35\n").unwrap_err().to_string();
        assert!(err.contains("my.toml") && err.contains("pick_place.close_time_s"), "{err}");
        let err = Config::parse(p, "[pick_place]\nmax_grasp_tilt_deg = 120.0\n").unwrap_err().to_string();
        assert!(err.contains("pick_place.max_grasp_tilt_deg"), "{err}");
        let err = Config::parse(p, "[pick_place]\nmax_grasp_yaw_error_deg = 0.0\n").unwrap_err().to_string();
        assert!(err.contains("pick_place.max_grasp_yaw_error_deg"), "{err}");
        let err = Config::parse(p, "[pick_place.grasp_below_top_for]\nprism = -0.05\n").unwrap_err().to_string();
        assert!(err.contains("my.toml") && err.contains("pick_place.grasp_below_top_for.prism"), "{err}");
        let err = Config::parse(p, "[pick_place.grasp_below_top_for]\nbanana = 0.05\n").unwrap_err().to_string();
        assert!(err.contains("my.toml") && err.contains("banana"), "{err}");
        let err = Config::parse(p, "[physics\n").unwrap_err().to_string();
        assert!(err.contains("my.toml"), "{err}");
    }

    #[test]
    fn an_object_with_its_own_grasp_depth_keeps_it_through_a_saved_config() {
        let p = Path::new("prism.toml");
        let c = Config::parse(p, "[pick_place]\ngrasp_below_top_m = 0.03\n[pick_place.grasp_below_top_for]\nprism = 0.05\n").unwrap();
        assert_eq!(c.pick_place.grasp_below_top(ObjectKind::Prism), 0.05);
        assert_eq!(c.pick_place.grasp_below_top(ObjectKind::Can), 0.03, "the others keep the common depth");
        assert_eq!(Config::parse(p, &c.to_toml()).unwrap(), c);
        assert_eq!(Config::default().pick_place.grasp_below_top(ObjectKind::Prism), 0.035);
    }

    #[test]
    fn the_fast_profile_fills_the_keys_a_file_leaves_unset() {
        let p = Path::new("fast.toml");
        let fast = Config::parse(p, "[physics]\nprofile = \"fast\"\n").unwrap();
        assert_eq!(fast.physics.solver_iterations, 10);
        assert_eq!((fast.physics.dt_s, fast.physics.motor_gain_dt_s), (1.0 / 120.0, Some(1.0 / 240.0)));
        let parity = Config::default();
        assert_eq!(
            WorldParams {
                solver_iterations: parity.physics.solver_iterations,
                profile: parity.physics.profile,
                dt_s: parity.physics.dt_s,
                motor_gain_dt_s: None,
                ..fast.physics.clone()
            },
            parity.physics,
            "the rest stays PyBullet's"
        );
        // Half the substeps at twice the step: the control period stays 1/60 s.
        assert_eq!((parity.env.substeps, fast.env.substeps), (4, 2));
        assert_eq!(fast.env.control_dt_s(fast.physics.dt_s), parity.env.control_dt_s(parity.physics.dt_s));
        let own = Config::parse(p, "[physics]\nprofile = \"fast\"\nsolver_iterations = 20\ndt_s = 0.004166666666666667\n").unwrap();
        assert_eq!(own.physics.solver_iterations, 20, "the file's own keys win");
        assert_eq!((own.physics.dt_s, own.env.substeps), (parity.physics.dt_s, 4), "the substeps follow the file's step");
        let own_substeps = Config::parse(p, "[physics]\nprofile = \"fast\"\n\n[env]\nsubsteps = 6\n").unwrap();
        assert_eq!(own_substeps.env.substeps, 6, "the file's own substeps win");
        let err = Config::parse(p, "[physics]\nprofile = \"fast\"\ndt_s = 0.007\n").unwrap_err().to_string();
        assert!(err.contains("fast.toml") && err.contains("substeps"), "{err}");
        assert_eq!(Config::parse(p, &fast.to_toml()).unwrap(), fast, "the resolved config reads back the same");
        let err = Config::parse(p, "[physics]\nprofile = \"quick\"\n").unwrap_err().to_string();
        assert!(err.contains("fast.toml") && err.contains("quick") && err.contains("parity"), "{err}");
        assert_eq!(Config::embedded().physics.profile, crate::physics::PhysicsProfile::Parity);
    }

    #[test]
    fn resolved_config_round_trips() {
        let c = Config::embedded();
        assert_eq!(Config::parse(Path::new("x"), &c.to_toml()).unwrap(), c);
    }
}
