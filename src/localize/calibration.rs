//! The calibration file (`calibrate --out DIR` writes DIR/calibration.json):
//! the camera pose found by hand-eye calibration, the intrinsics it holds
//! for, the bias regression, and the error model fitted from the corrected
//! validation errors for training-time perception.
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use super::correction::BiasCorrection;
use super::pinhole::{Localizer, Method};
use crate::render::Intrinsics;

pub const CALIBRATION_VERSION: u32 = 1;

/// What the real pipeline gets wrong, per camera frame, after correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorModel {
    /// Mean of prediction - truth per axis (m).
    pub bias_m: [f64; 3],
    /// Standard deviation per axis (m).
    pub std_m: [f64; 3],
    /// Share of frames in which the object was detected and localized.
    pub detection_rate: f64,
    /// Root mean square of a box's yaw error (deg, modulo 180), from the
    /// carton yaw study (0 without one).
    #[serde(default)]
    pub yaw_std_deg: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    pub version: u32,
    /// The camera's optical frame in the robot (world) frame: x right, y down, z forward.
    pub robot_from_camera_translation_m: [f64; 3],
    pub robot_from_camera_quaternion_xyzw: [f64; 4],
    pub intrinsics: Intrinsics,
    /// How detections become points, and the belt plane's height it uses (m).
    pub method: Method,
    pub belt_z_m: f64,
    /// The frames had the D435i-like depth noise ([render.depth_noise]); the
    /// camera pipeline applies it exactly when this is set, so the
    /// regression meets the depth it was fitted on.
    #[serde(default)]
    pub depth_noise: bool,
    pub correction: BiasCorrection,
    pub error_model: ErrorModel,
    /// The detector the localization study ran.
    pub detector: PathBuf,
}

#[derive(Debug, thiserror::Error)]
#[error("{path}: {msg}")]
pub struct CalibrationError {
    pub path: PathBuf,
    pub msg: String,
}

impl Calibration {
    pub fn robot_from_camera(&self) -> Isometry3<f64> {
        let [x, y, z, w] = self.robot_from_camera_quaternion_xyzw;
        Isometry3::from_parts(
            Translation3::from(self.robot_from_camera_translation_m),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        )
    }

    /// The localizer this calibration holds for.
    pub fn localizer(&self) -> Localizer {
        Localizer { intrinsics: self.intrinsics, robot_from_camera: self.robot_from_camera(), belt_z_m: self.belt_z_m, method: self.method }
    }

    pub fn set_robot_from_camera(&mut self, pose: &Isometry3<f64>) {
        let q = pose.rotation.coords;
        self.robot_from_camera_translation_m = pose.translation.vector.into();
        self.robot_from_camera_quaternion_xyzw = [q.x, q.y, q.z, q.w];
    }

    /// Reads and checks a calibration file (a directory means its calibration.json).
    pub fn load(path: &Path) -> Result<Calibration, CalibrationError> {
        let file = if path.is_dir() { path.join("calibration.json") } else { path.to_path_buf() };
        let err = |msg: String| CalibrationError { path: file.clone(), msg };
        let text = std::fs::read_to_string(&file)
            .map_err(|e| err(format!("cannot read the calibration ({e}); `beltgrasp calibrate --out DIR` writes one")))?;
        let c: Calibration = serde_json::from_str(&text).map_err(|e| err(format!("not a calibration file: {e}")))?;
        if c.version != CALIBRATION_VERSION {
            return Err(err(format!("version {}: this build reads version {CALIBRATION_VERSION}", c.version)));
        }
        let q = c.robot_from_camera_quaternion_xyzw;
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm - 1.0).abs().lt(&1e-6) || c.robot_from_camera_translation_m.iter().any(|v| !v.is_finite()) {
            return Err(err(format!("robot_from_camera: quaternion norm {norm} (must be 1) or a non-finite translation")));
        }
        if c.correction.coefficients.iter().flatten().any(|v| !v.is_finite()) {
            return Err(err("correction.coefficients: must be finite".into()));
        }
        let e = &c.error_model;
        if e.std_m.iter().chain(&e.bias_m).any(|v| !v.is_finite())
            || e.std_m.iter().any(|v| *v < 0.0)
            || !(0.0..=1.0).contains(&e.detection_rate)
        {
            return Err(err("error_model: std_m must be >= 0, bias_m finite, detection_rate in [0, 1]".into()));
        }
        Ok(c)
    }
}
