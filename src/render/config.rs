//! The render settings (`[render]` in TOML): image size, field of view,
//! camera pose, clipping planes, frame rate, lights, depth noise. Plain data
//! with defaults and units; `validate` names the bad field.
use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use super::camera::{look_at, Camera, Intrinsics, D435I_COLOR_VFOV_DEG, PAPER_FRAME_RATE_HZ, PAPER_HEIGHT_PX, PAPER_WIDTH_PX};
use super::noise::DepthNoise;
use super::RenderError;
use crate::util::{FieldError, Validate};

/// Lights the shader takes at most.
pub const MAX_LIGHTS: usize = 2;

/// One directional light.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DirectionalLight {
    /// Direction from the scene towards the light, world frame (normalised
    /// on use; need not be unit).
    pub direction_to_light: [f64; 3],
    /// Linear RGB colour, multiplied by `intensity`.
    pub color_rgb: [f32; 3],
    /// Scale of the colour (1 = full strength on a face turned to it).
    pub intensity: f32,
}

/// Ambient + diffuse + Blinn-Phong specular from up to two directional lights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Lighting {
    /// Ambient light, linear RGB (default 0.32 grey).
    pub ambient_rgb: [f32; 3],
    /// Up to two lights (default: a key light from above the belt's far
    /// side, a weaker fill from behind the robot).
    pub lights: Vec<DirectionalLight>,
}

impl Default for Lighting {
    fn default() -> Self {
        Lighting {
            ambient_rgb: [0.32, 0.32, 0.33],
            lights: vec![
                DirectionalLight { direction_to_light: [0.45, 0.25, 1.0], color_rgb: [1.0, 0.98, 0.94], intensity: 0.72 },
                DirectionalLight { direction_to_light: [-0.7, -0.4, 0.5], color_rgb: [0.85, 0.9, 1.0], intensity: 0.22 },
            ],
        }
    }
}

impl Lighting {
    /// Checks counts and values; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        let bad = |field: String, reason: String| Err(RenderConfig::invalid(field, reason));
        if self.lights.len() > MAX_LIGHTS {
            return bad("lighting.lights".into(), format!("{} lights, at most {MAX_LIGHTS}", self.lights.len()));
        }
        if self.ambient_rgb.iter().any(|c| !(c.is_finite() && *c >= 0.0)) {
            return bad("lighting.ambient_rgb".into(), "components must be finite and >= 0".into());
        }
        for (k, l) in self.lights.iter().enumerate() {
            let d = l.direction_to_light;
            if !d.iter().all(|c| c.is_finite()) || (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) < 1e-12 {
                return bad(format!("lighting.lights[{k}].direction_to_light"), "must be a finite non-zero vector".into());
            }
            if !(l.intensity.is_finite() && l.intensity >= 0.0) || l.color_rgb.iter().any(|c| !(c.is_finite() && *c >= 0.0)) {
                return bad(format!("lighting.lights[{k}]"), "colour and intensity must be finite and >= 0".into());
            }
        }
        Ok(())
    }
}

/// The camera and renderer settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RenderConfig {
    /// Image width in px (default 1280, PAPER.md).
    pub width_px: u32,
    /// Image height in px (default 960, PAPER.md).
    pub height_px: u32,
    /// Vertical field of view in deg (default 42: the D435i colour sensor's;
    /// see render/camera.rs for why not 69 deg horizontal).
    pub vertical_fov_deg: f64,
    /// Camera centre in the world (robot base) frame, m (default
    /// [1.60, 0, 1.55]: above the far side of the belt, outside the reach).
    pub camera_eye_m: [f64; 3],
    /// Point the optical axis goes through, m (default [0.35, 0, 0.30]).
    pub camera_target_m: [f64; 3],
    /// Near clipping plane along the optical axis, m (default 0.1).
    pub near_m: f64,
    /// Far clipping plane, m (default 6.0); farther surfaces read depth 0.
    pub far_m: f64,
    /// Frames per simulated second (default 20, PAPER.md).
    pub frame_rate_hz: f64,
    /// Colour of pixels that show nothing, linear RGB (default a pale grey).
    pub background_rgb: [f32; 3],
    /// Largest surface error of the Panda's simplified visual meshes, m
    /// (default 0.0005, a third of a pixel at the robot's 2 m; 0 keeps the
    /// 102k source triangles). See docs/design/render.md.
    pub robot_simplify_error_m: f64,
    pub lighting: Lighting,
    /// D435i-like depth noise (default off).
    pub depth_noise: DepthNoise,
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            width_px: PAPER_WIDTH_PX,
            height_px: PAPER_HEIGHT_PX,
            vertical_fov_deg: D435I_COLOR_VFOV_DEG,
            camera_eye_m: [1.60, 0.0, 1.55],
            camera_target_m: [0.35, 0.0, 0.30],
            near_m: 0.1,
            far_m: 6.0,
            frame_rate_hz: PAPER_FRAME_RATE_HZ,
            background_rgb: [0.70, 0.72, 0.75],
            robot_simplify_error_m: 0.0005,
            lighting: Lighting::default(),
            depth_noise: DepthNoise::default(),
        }
    }
}

/// Largest image side accepted (px).
pub const MAX_SIDE_PX: u32 = 8192;

impl Validate for RenderConfig {
    const SECTION: &'static str = "render";

    /// Checks every field; the error names it.
    fn validate(&self) -> Result<(), FieldError> {
        let bad = |field: &str, reason: String| Err(RenderConfig::invalid(field, reason));
        for (field, v) in [("width_px", self.width_px), ("height_px", self.height_px)] {
            if v == 0 || v > MAX_SIDE_PX {
                return bad(field, format!("{v} px is not in 1..={MAX_SIDE_PX}"));
            }
        }
        if !(self.vertical_fov_deg > 1.0 && self.vertical_fov_deg < 170.0) {
            return bad("vertical_fov_deg", format!("{} is not in (1, 170)", self.vertical_fov_deg));
        }
        if !(self.near_m > 0.0 && self.far_m > self.near_m && self.far_m <= 1000.0) {
            return bad("near_m", format!("need 0 < near_m < far_m <= 1000, got {} and {}", self.near_m, self.far_m));
        }
        if !(self.frame_rate_hz > 0.0 && self.frame_rate_hz <= 1000.0) {
            return bad("frame_rate_hz", format!("{} is not in (0, 1000]", self.frame_rate_hz));
        }
        if !(self.robot_simplify_error_m >= 0.0 && self.robot_simplify_error_m <= 0.01) {
            return bad("robot_simplify_error_m", format!("{} is not in [0, 0.01]", self.robot_simplify_error_m));
        }
        if self.background_rgb.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return bad("background_rgb", "components must be in [0, 1]".into());
        }
        let finite = |v: &[f64; 3]| v.iter().all(|c| c.is_finite());
        if !finite(&self.camera_eye_m) || !finite(&self.camera_target_m) {
            return bad("camera_eye_m", "must be finite".into());
        }
        if let Err(e) = look_at(&Point3::from(self.camera_eye_m), &Point3::from(self.camera_target_m)) {
            return bad("camera_target_m", e.to_string());
        }
        self.lighting.validate()?;
        self.depth_noise.validate().map_err(|reason| RenderConfig::invalid("depth_noise", reason))?;
        Ok(())
    }
}

impl RenderConfig {
    /// The camera these settings describe.
    pub fn camera(&self) -> Result<Camera, RenderError> {
        let k = Intrinsics::from_vertical_fov(self.width_px, self.height_px, self.vertical_fov_deg)?;
        let pose = look_at(&Point3::from(self.camera_eye_m), &Point3::from(self.camera_target_m))?;
        Camera::new(k, pose, self.near_m, self.far_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_name_their_field() {
        assert!(RenderConfig::default().validate().is_ok());
        let field = |c: RenderConfig| c.validate().unwrap_err().field;
        assert_eq!(field(RenderConfig { width_px: 0, ..Default::default() }), "width_px");
        assert_eq!(field(RenderConfig { far_m: 0.05, ..Default::default() }), "near_m");
        assert_eq!(field(RenderConfig { camera_target_m: [1.60, 0.0, 1.55], ..Default::default() }), "camera_target_m");
        let mut c = RenderConfig::default();
        c.lighting.lights.push(c.lighting.lights[0]);
        assert_eq!(field(c), "lighting.lights");
        let mut c = RenderConfig::default();
        c.lighting.lights[1].direction_to_light = [0.0; 3];
        assert_eq!(field(c), "lighting.lights[1].direction_to_light");
    }
}
