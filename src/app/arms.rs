//! The learning experiments' arms (torch-free, so the CLI parses them in
//! every build): which experiment, each arm's name and the config its runs
//! train (`Arm`), Fig. 14's learners, Fig. 15's transfers, Fig. 16's reward
//! terms and the physics experiment's settings, parsed once from their names.
//! learning.rs runs them.
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::config::Config;
use crate::physics::WorldParams;
use crate::rl::Algo;
use crate::scene::{ObjectKind, Range};

/// PAPER.md Table A1: each learner's training time on the paper's CPU for
/// ~24M env steps (s), and Fig. 14's reading (PPO passed 80 % after ~6M
/// steps; the baselines peaked below 40 %).
pub const PAPER_TABLE_A1: [(Algo, f64); 4] = [(Algo::Ppo, 13_140.0), (Algo::Ddpg, 33_300.0), (Algo::Td3, 31_860.0), (Algo::Sac, 33_660.0)];
pub const PAPER_STEPS: f64 = 24e6;

/// The learning experiments: each names its folder under results/ and its files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Experiment {
    Fig14,
    Fig15,
    Fig16,
    Physics,
}

impl Experiment {
    pub fn name(self) -> &'static str {
        match self {
            Experiment::Fig14 => "fig14",
            Experiment::Fig15 => "fig15",
            Experiment::Fig16 => "fig16",
            Experiment::Physics => "physics",
        }
    }
}

impl std::fmt::Display for Experiment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One arm: a name, the config its runs train, and the checkpoint they start from.
#[derive(Debug, Clone)]
pub struct Arm {
    pub name: String,
    pub config: Config,
    pub init: Option<PathBuf>,
    /// What PAPER.md reports for it, in words.
    pub paper: String,
    /// Its Table A1 training time (s, ~24M steps); only Fig. 14's arms have one.
    pub paper_wall_s: Option<f64>,
    /// The physics its finished runs are evaluated under (None: the arm's own).
    pub eval_physics: Option<WorldParams>,
}

impl Arm {
    fn new(name: impl Into<String>, config: Config, init: Option<PathBuf>, paper: impl Into<String>) -> Arm {
        Arm { name: name.into(), config, init, paper: paper.into(), paper_wall_s: None, eval_physics: None }
    }

    /// The config its finished runs are evaluated with.
    pub fn eval_config(&self) -> Config {
        let mut c = self.config.clone();
        if let Some(p) = &self.eval_physics {
            c.physics = p.clone();
        }
        c
    }
}

/// Fig. 14: one arm per learner on `base`'s stage.
pub fn fig14_arms(base: &Config, algos: &[Algo]) -> Vec<Arm> {
    algos
        .iter()
        .map(|&algo| {
            let mut config = base.clone();
            config.algo = algo;
            let paper = if algo == Algo::Ppo { "passed 80 % after ~6M steps" } else { "peaked below 40 %" };
            let paper_wall_s = PAPER_TABLE_A1.iter().find(|(a, _)| *a == algo).map(|p| p.1);
            Arm { paper_wall_s, ..Arm::new(algo.name(), config, None, paper) }
        })
        .collect()
}

/// Fig. 15's arms: the paper's transfer, no transfer, and the transfer with
/// the Stage 1 observation statistics' count restarted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fig15Arm {
    FromStage1,
    FromScratch,
    FromStage1FreshStats,
}

impl Fig15Arm {
    pub const ALL: [Fig15Arm; 3] = [Fig15Arm::FromStage1, Fig15Arm::FromScratch, Fig15Arm::FromStage1FreshStats];

    /// Its name: its runs' folders and its row in the report.
    pub fn name(self) -> &'static str {
        match self {
            Fig15Arm::FromStage1 => "from-stage1",
            Fig15Arm::FromScratch => "from-scratch",
            Fig15Arm::FromStage1FreshStats => "from-stage1-fresh-stats",
        }
    }

    /// The arm of this name, if one has it.
    pub fn from_name(name: &str) -> Option<Fig15Arm> {
        Fig15Arm::ALL.into_iter().find(|a| a.name() == name)
    }
}

/// Fig. 15: Stage 2 (the can or the carton, 0.03-0.22 m/s, the carton's yaw
/// and size drawn) from the Stage 1 checkpoint `init` (`from-stage1`), from
/// scratch, and from `init` with its observation statistics counting as one
/// update's batch (`from-stage1-fresh-stats`, `[ppo] init_obs_count`): Stage
/// 1 saw one class id and one grasp height, and its million-step statistics
/// would clip Stage 2's cartons for hundreds of thousands of steps.
pub fn fig15_arms(base: &Config, init: &Path, arms: &[Fig15Arm]) -> Vec<Arm> {
    let mut config = base.clone();
    config.scene.objects = vec![ObjectKind::Can, ObjectKind::Carton];
    config.scene.speed_mps = Range::new(0.03, 0.22);
    let init = Some(init.to_path_buf());
    arms.iter()
        .map(|&arm| {
            let name = arm.name();
            match arm {
                Fig15Arm::FromStage1 => Arm::new(name, config.clone(), init.clone(), "Stage 2 after the transfer plateaued at about 50 %"),
                Fig15Arm::FromScratch => Arm::new(name, config.clone(), None, "-"),
                Fig15Arm::FromStage1FreshStats => {
                    let mut c = config.clone();
                    c.ppo.init_obs_count = Some(c.ppo.steps_per_update as f64);
                    Arm::new(name, c, init.clone(), "- (not in the paper)")
                }
            }
        })
        .collect()
}

/// Fig. 16's arms, the paper's five and the tilt term beside them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fig16Arm {
    Base,
    Dist,
    Align,
    TLeft,
    Curriculum,
    Tilt,
}

impl Fig16Arm {
    pub const ALL: [Fig16Arm; 6] = [Fig16Arm::Base, Fig16Arm::Dist, Fig16Arm::Align, Fig16Arm::TLeft, Fig16Arm::Curriculum, Fig16Arm::Tilt];

    /// Its name: its runs' folders and its row in the report.
    pub fn name(self) -> &'static str {
        match self {
            Fig16Arm::Base => "base",
            Fig16Arm::Dist => "dist",
            Fig16Arm::Align => "align",
            Fig16Arm::TLeft => "t_left",
            Fig16Arm::Curriculum => "curriculum",
            Fig16Arm::Tilt => "tilt",
        }
    }

    /// The arm of this name, if one has it.
    pub fn from_name(name: &str) -> Option<Fig16Arm> {
        Fig16Arm::ALL.into_iter().find(|a| a.name() == name)
    }
}

/// Fig. 16: the reward terms added one by one on the carton at 0.05-0.07 m/s
/// (yaw and size drawn as Stage 2 draws them): `base` (success and collision
/// only), `dist` (+ R_dist), `align` (+ R_align), `t_left` (+ R_t_left: all of
/// Eq. 14), `curriculum` (Eq. 14 from the Stage 1 checkpoint `init`), and
/// `tilt` (Eq. 14 + the tilt term, from scratch, to hold against `t_left`).
pub fn fig16_arms(base: &Config, init: &Path, arms: &[Fig16Arm]) -> Vec<Arm> {
    let mut config = base.clone();
    config.scene.objects = vec![ObjectKind::Carton];
    config.scene.speed_mps = Range::new(0.05, 0.07);
    let r = &mut config.env.reward;
    (r.distance, r.align, r.time_bonus, r.tilt) = (false, false, false, false);
    let mut out = Vec::new();
    for &arm in arms {
        let mut c = config.clone();
        let r = &mut c.env.reward;
        let (paper, init) = match arm {
            Fig16Arm::Base => ("does not learn", None),
            Fig16Arm::Dist => {
                r.distance = true;
                ("learns", None)
            }
            Fig16Arm::Align => {
                (r.distance, r.align) = (true, true);
                ("improves on + R_dist", None)
            }
            Fig16Arm::TLeft | Fig16Arm::Curriculum | Fig16Arm::Tilt => {
                (r.distance, r.align, r.time_bonus) = (true, true, true);
                r.tilt = arm == Fig16Arm::Tilt;
                match arm {
                    Fig16Arm::TLeft => ("improves on + R_align", None),
                    Fig16Arm::Curriculum => ("best, at about 90 %", Some(init.to_path_buf())),
                    _ => ("- (not in the paper)", None),
                }
            }
        };
        out.push(Arm::new(arm.name(), c, init, paper));
    }
    out
}

/// One setting of the physics experiment: "parity" (no change), or parts
/// joined by '-': `itN` (N solver iterations), `dtN` (time step 1/N s, the
/// substeps rescaled so that the control period stays the base's), `resE`
/// (residual threshold 1e-E), `kp` (the motors' position gains rescaled to
/// keep the base's response per second, `WorldParams::motor_gain_dt_s`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PhysicsSetting {
    /// As written: the arm's name (its runs' folders).
    pub name: String,
    pub solver_iterations: Option<u32>,
    /// N of a 1/N s time step.
    pub steps_per_s: Option<u32>,
    /// E of a 1e-E residual threshold.
    pub residual_exponent: Option<u32>,
    pub rescaled_gains: bool,
}

/// A part of a physics setting that is none of its forms.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{setting:?}: {part:?} is not itN, dtN, resE or kp (e.g. it10, dt120, res5) or parity")]
pub struct PhysicsSettingError {
    pub setting: String,
    pub part: String,
}

impl std::str::FromStr for PhysicsSetting {
    type Err = PhysicsSettingError;

    fn from_str(name: &str) -> Result<PhysicsSetting, PhysicsSettingError> {
        let mut s = PhysicsSetting {
            name: name.to_string(),
            solver_iterations: None,
            steps_per_s: None,
            residual_exponent: None,
            rescaled_gains: false,
        };
        if name == "parity" {
            return Ok(s);
        }
        for part in name.split('-') {
            let number = |prefix: &str| part.strip_prefix(prefix).and_then(|v| v.parse::<u32>().ok()).filter(|&v| v > 0);
            if part == "kp" {
                s.rescaled_gains = true;
            } else if let Some(n) = number("it") {
                s.solver_iterations = Some(n);
            } else if let Some(n) = number("dt") {
                s.steps_per_s = Some(n);
            } else if let Some(e) = number("res") {
                s.residual_exponent = Some(e);
            } else {
                return Err(PhysicsSettingError { setting: name.to_string(), part: part.to_string() });
            }
        }
        Ok(s)
    }
}

/// The physics experiment (issue: a fast physics profile for training): one
/// arm per setting, each trained on `base` with its physics changed and
/// evaluated under `base`'s (parity).
pub fn physics_arms(base: &Config, settings: &[PhysicsSetting]) -> anyhow::Result<Vec<Arm>> {
    let period = base.env.control_dt_s(base.physics.dt_s);
    let mut arms = Vec::new();
    for setting in settings {
        let name = &setting.name;
        let mut c = base.clone();
        if setting.rescaled_gains {
            c.physics.motor_gain_dt_s = Some(base.physics.dt_s);
        }
        if let Some(n) = setting.solver_iterations {
            c.physics.solver_iterations = n;
        }
        if let Some(n) = setting.steps_per_s {
            c.physics.dt_s = 1.0 / n as f64;
            c.env.substeps = crate::env::EnvConfig::substeps_for(period, c.physics.dt_s)
                .map_err(|e| anyhow::anyhow!("physics setting {name:?}: {e}"))?;
        }
        if let Some(e) = setting.residual_exponent {
            c.physics.residual_threshold = 10f64.powi(-(e as i32));
        }
        c.physics.validate().map_err(|e| anyhow::anyhow!("physics setting {name:?}: {e}"))?;
        let mut arm = Arm::new(name.clone(), c, None, "-");
        arm.eval_physics = Some(base.physics.clone());
        arms.push(arm);
    }
    Ok(arms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn physics_settings_parse_once_and_set_what_their_parts_name() {
        let s: PhysicsSetting = "dt120-it10-kp".parse().unwrap();
        assert_eq!((s.steps_per_s, s.solver_iterations, s.residual_exponent, s.rescaled_gains), (Some(120), Some(10), None, true));
        let base = Config::embedded();
        let arms = physics_arms(&base, &[s, "parity".parse().unwrap(), "res5".parse().unwrap()]).unwrap();
        assert_eq!(arms[0].name, "dt120-it10-kp");
        assert_eq!((arms[0].config.physics.solver_iterations, arms[0].config.physics.dt_s), (10, 1.0 / 120.0));
        assert_eq!(arms[0].config.physics.motor_gain_dt_s, Some(base.physics.dt_s));
        // The control period stays the base's: half the substeps at twice the step.
        assert_eq!(arms[0].config.env.substeps * 2, base.env.substeps);
        assert_eq!(arms[1].config.physics, base.physics);
        assert_eq!(arms[2].config.physics.residual_threshold, 1e-5);
        let e = "it10-fast".parse::<PhysicsSetting>().unwrap_err();
        assert_eq!(e.to_string(), "\"it10-fast\": \"fast\" is not itN, dtN, resE or kp (e.g. it10, dt120, res5) or parity");
        assert!("it0".parse::<PhysicsSetting>().is_err());
    }

    #[test]
    fn arms_are_found_by_their_names_and_only_by_them() {
        for arm in Fig15Arm::ALL {
            assert_eq!(Fig15Arm::from_name(arm.name()), Some(arm));
        }
        for arm in Fig16Arm::ALL {
            assert_eq!(Fig16Arm::from_name(arm.name()), Some(arm));
        }
        assert_eq!(Fig16Arm::from_name("t-left"), None);
        assert_eq!(Experiment::Physics.to_string(), "physics");
    }
}
