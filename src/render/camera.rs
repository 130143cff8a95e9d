//! The camera model: pinhole intrinsics of the simulated RealSense D435i
//! colour camera, its pose, the pinhole `project` / `deproject` pair that
//! localization uses, and the OpenGL projection the renderer draws with,
//! built from the same intrinsics (tests hold the two to 1e-9 px). Also the
//! depth-buffer linearization (the reference of the renderer's depth tests). Pure maths: nothing
//! here touches GL or a world.
//!
//! Frames and pixels (OpenCV / RealSense conventions): the camera's optical
//! frame has x right, y down, z forward (along the optical axis); pixel
//! (column u, row v) has its centre at integer (u, v), row 0 at the top of
//! the image. Depth is the z coordinate in the optical frame (what a
//! RealSense reports), not the range along the ray.
//!
//! Field of view: the D435i colour sensor (OV2740) sees 69 x 42 deg (H x V)
//! at 16:9. A 1280 x 960 (4:3) frame is taken as the centred 4:3 crop of that
//! sensor scaled to 1280 x 960, so the vertical FOV of 42 deg is kept and the
//! horizontal one follows from square pixels: 2 atan(4/3 tan 21 deg) = 54.2
//! deg, fx = fy = 480 / tan(21 deg) = 1250.44 px. Stretching the 69 deg to
//! 4:3 instead would invent a 55 deg vertical FOV the sensor does not have.
use nalgebra::{Isometry3, Matrix4, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::RenderError;

/// Vertical field of view kept for the D435i colour camera (deg).
pub const D435I_COLOR_VFOV_DEG: f64 = 42.0;
/// Image size of the paper's camera (PAPER.md: 1280 x 960).
pub const PAPER_WIDTH_PX: u32 = 1280;
pub const PAPER_HEIGHT_PX: u32 = 960;
/// Frame rate of the paper's camera (Hz).
pub const PAPER_FRAME_RATE_HZ: f64 = 20.0;

/// The part of the belt where grasps happen: its full width (world x 0.30
/// to 0.70 m) over belt y in [-0.5, 0.5] m, the stretch within the Panda's
/// reach (0.855 m), from the belt top up to 0.12 m above it (the tallest
/// object). The default camera sees all of it.
pub const GRASP_REGION_MIN_M: [f64; 3] = [0.30, -0.50, 0.10];
pub const GRASP_REGION_MAX_M: [f64; 3] = [0.70, 0.50, 0.22];

/// Pinhole intrinsics (px). No distortion: the D435i colour stream is
/// rectified (Brown-Conrady coefficients near zero).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub width_px: u32,
    pub height_px: u32,
    /// Focal lengths (px).
    pub fx: f64,
    pub fy: f64,
    /// Principal point (px, pixel centres at integers).
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// Square pixels, principal point at the image centre, the given
    /// vertical field of view (deg).
    pub fn from_vertical_fov(width_px: u32, height_px: u32, vertical_fov_deg: f64) -> Result<Intrinsics, RenderError> {
        if width_px == 0 || height_px == 0 {
            return Err(RenderError::invalid("image size", format!("{width_px} x {height_px} px")));
        }
        if !(vertical_fov_deg > 1.0 && vertical_fov_deg < 170.0) {
            return Err(RenderError::invalid("vertical_fov_deg", format!("{vertical_fov_deg} is not in (1, 170)")));
        }
        let fy = 0.5 * height_px as f64 / (0.5 * vertical_fov_deg.to_radians()).tan();
        Ok(Intrinsics { width_px, height_px, fx: fy, fy, cx: (width_px as f64 - 1.0) / 2.0, cy: (height_px as f64 - 1.0) / 2.0 })
    }

    /// The D435i colour camera at 1280 x 960 (see the module header).
    pub fn d435i_color_1280x960() -> Intrinsics {
        Intrinsics::from_vertical_fov(PAPER_WIDTH_PX, PAPER_HEIGHT_PX, D435I_COLOR_VFOV_DEG).expect("valid constants")
    }

    /// Horizontal field of view (deg) across the whole image.
    pub fn horizontal_fov_deg(&self) -> f64 {
        2.0 * (0.5 * self.width_px as f64 / self.fx).atan().to_degrees()
    }

    /// Vertical field of view (deg).
    pub fn vertical_fov_deg(&self) -> f64 {
        2.0 * (0.5 * self.height_px as f64 / self.fy).atan().to_degrees()
    }

    /// Pixel of a point in the optical frame: u = fx x / z + cx,
    /// v = fy y / z + cy. None behind the camera (z <= 0).
    pub fn project(&self, p_camera: &Point3<f64>) -> Option<Point2<f64>> {
        (p_camera.z > 0.0).then(|| Point2::new(self.fx * p_camera.x / p_camera.z + self.cx, self.fy * p_camera.y / p_camera.z + self.cy))
    }

    /// The point of pixel (u, v) at depth `depth_m` (optical z), in the
    /// optical frame: x = (u - cx) d / fx, y = (v - cy) d / fy, z = d
    /// (PAPER.md, localization step 3).
    pub fn deproject(&self, u: f64, v: f64, depth_m: f64) -> Point3<f64> {
        Point3::new((u - self.cx) * depth_m / self.fx, (v - self.cy) * depth_m / self.fy, depth_m)
    }

    /// True when a pixel position lies on the image (pixel areas included:
    /// [-0.5, w - 0.5) x [-0.5, h - 0.5)).
    pub fn contains(&self, px: &Point2<f64>) -> bool {
        px.x >= -0.5 && px.y >= -0.5 && px.x < self.width_px as f64 - 0.5 && px.y < self.height_px as f64 - 0.5
    }

    /// OpenGL clip-from-optical matrix for planes `near_m`, `far_m`. For a
    /// point p: clip w = p.z; NDC x = 2 (u + 0.5) / W - 1 and NDC y = 1 - 2
    /// (v + 0.5) / H with (u, v) = `project(p)` (GL's window origin is the
    /// bottom-left corner, image rows run top-down, pixel centres sit at
    /// +0.5 in GL); NDC z maps near -> -1, far -> +1.
    pub fn gl_projection(&self, near_m: f64, far_m: f64) -> Matrix4<f64> {
        let (w, h) = (self.width_px as f64, self.height_px as f64);
        let (n, f) = (near_m, far_m);
        Matrix4::new(
            2.0 * self.fx / w,
            0.0,
            2.0 * (self.cx + 0.5) / w - 1.0,
            0.0,
            0.0,
            -2.0 * self.fy / h,
            1.0 - 2.0 * (self.cy + 0.5) / h,
            0.0,
            0.0,
            0.0,
            (f + n) / (f - n),
            -2.0 * f * n / (f - n),
            0.0,
            0.0,
            1.0,
            0.0,
        )
    }
}

/// Metric depth (optical z, m) from a depth-buffer value `d` in [0, 1] of a
/// projection with planes `near_m`, `far_m`: 2 n f / (f + n - (2 d - 1)(f - n)).
/// The reference the renderer's depth read-back is tested against.
#[cfg(test)]
pub fn linearize_depth(d: f64, near_m: f64, far_m: f64) -> f64 {
    2.0 * near_m * far_m / (far_m + near_m - (2.0 * d - 1.0) * (far_m - near_m))
}

/// A camera: intrinsics, pose and clipping planes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub intrinsics: Intrinsics,
    /// Pose of the optical frame (x right, y down, z forward) in the world,
    /// which is also the robot base frame (the Panda stands at the origin).
    pub world_from_camera: Isometry3<f64>,
    /// Clipping planes along the optical axis (m).
    pub near_m: f64,
    pub far_m: f64,
}

/// The optical frame at `eye` looking at `target`, image "up" towards
/// world +z (the image's y axis points away from +z).
pub fn look_at(eye: &Point3<f64>, target: &Point3<f64>) -> Result<Isometry3<f64>, RenderError> {
    let forward = target - eye;
    if !(forward.norm() > 1e-9) {
        return Err(RenderError::invalid("camera pose", "eye and target coincide"));
    }
    let z = forward.normalize();
    let x = z.cross(&Vector3::z());
    if x.norm() < 1e-9 {
        return Err(RenderError::invalid("camera pose", "the camera looks straight up or down; tilt it"));
    }
    let x = x.normalize();
    let y = z.cross(&x);
    let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
    Ok(Isometry3::from_parts(Translation3::from(eye.coords), UnitQuaternion::from_rotation_matrix(&rot)))
}

impl Camera {
    /// Checks the planes.
    pub fn new(intrinsics: Intrinsics, world_from_camera: Isometry3<f64>, near_m: f64, far_m: f64) -> Result<Camera, RenderError> {
        if !(near_m > 0.0 && far_m > near_m && far_m.is_finite()) {
            return Err(RenderError::invalid("near_m / far_m", format!("need 0 < near < far, got {near_m}, {far_m}")));
        }
        Ok(Camera { intrinsics, world_from_camera, near_m, far_m })
    }

    /// A world point in the optical frame.
    pub fn to_camera(&self, p_world: &Point3<f64>) -> Point3<f64> {
        self.world_from_camera.inverse_transform_point(p_world)
    }

    /// Pixel and depth (optical z, m) of a world point; None behind the camera.
    pub fn project_world(&self, p_world: &Point3<f64>) -> Option<(Point2<f64>, f64)> {
        let p = self.to_camera(p_world);
        self.intrinsics.project(&p).map(|px| (px, p.z))
    }

    /// The world point seen at pixel (u, v) with depth `depth_m`.
    pub fn deproject_world(&self, u: f64, v: f64, depth_m: f64) -> Point3<f64> {
        self.world_from_camera * self.intrinsics.deproject(u, v, depth_m)
    }

    /// Clip-from-world matrix the renderer draws with.
    pub fn gl_clip_from_world(&self) -> Matrix4<f64> {
        self.intrinsics.gl_projection(self.near_m, self.far_m) * self.world_from_camera.inverse().to_homogeneous()
    }

    /// Camera centre in the world.
    pub fn position(&self) -> Point3<f64> {
        Point3::from(self.world_from_camera.translation.vector)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        let pose = look_at(&Point3::new(1.55, 0.1, 1.25), &Point3::new(0.45, 0.0, 0.12)).unwrap();
        Camera::new(Intrinsics::d435i_color_1280x960(), pose, 0.1, 5.0).unwrap()
    }

    #[test]
    fn d435i_intrinsics_keep_the_sensor_vertical_fov() {
        let k = Intrinsics::d435i_color_1280x960();
        assert!((k.vertical_fov_deg() - 42.0).abs() < 1e-9);
        assert!((k.horizontal_fov_deg() - 54.21).abs() < 0.01, "{}", k.horizontal_fov_deg());
        assert!((k.fx - 1250.44).abs() < 0.01 && k.fx == k.fy, "{}", k.fx);
        assert_eq!((k.cx, k.cy), (639.5, 479.5));
    }

    #[test]
    fn project_and_deproject_are_inverse() {
        let k = Intrinsics::d435i_color_1280x960();
        for (u, v, d) in [(0.0, 0.0, 0.3), (639.5, 479.5, 1.0), (1279.0, 959.0, 2.5), (100.25, 800.75, 1.7)] {
            let p = k.deproject(u, v, d);
            assert_eq!(p.z, d);
            let px = k.project(&p).unwrap();
            assert!((px.x - u).abs() < 1e-9 && (px.y - v).abs() < 1e-9);
        }
        assert!(k.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
        // The optical axis hits the principal point.
        let px = k.project(&Point3::new(0.0, 0.0, 2.0)).unwrap();
        assert_eq!((px.x, px.y), (k.cx, k.cy));
    }

    #[test]
    fn gl_projection_is_the_pinhole_model() {
        let cam = camera();
        let k = cam.intrinsics;
        let clip = cam.gl_clip_from_world();
        let (w, h) = (k.width_px as f64, k.height_px as f64);
        for p in [Point3::new(0.5, 0.0, 0.1), Point3::new(0.3, -0.5, 0.2), Point3::new(0.7, 0.5, 0.0), Point3::new(0.0, 0.2, 0.8)] {
            let (px, depth) = cam.project_world(&p).unwrap();
            let c = clip * p.to_homogeneous();
            let (ndc_x, ndc_y, ndc_z) = (c.x / c.w, c.y / c.w, c.z / c.w);
            // GL window coordinates -> image pixel (centres at +0.5, rows flipped).
            let u = (ndc_x + 1.0) / 2.0 * w - 0.5;
            let v = (1.0 - ndc_y) / 2.0 * h - 0.5;
            assert!((u - px.x).abs() < 1e-9 && (v - px.y).abs() < 1e-9, "{u} {v} vs {px}");
            assert!((c.w - depth).abs() < 1e-12);
            // The depth buffer value linearizes back to the optical depth.
            let d = (ndc_z + 1.0) / 2.0;
            assert!((linearize_depth(d, cam.near_m, cam.far_m) - depth).abs() < 1e-9);
        }
    }

    #[test]
    fn look_at_keeps_image_up_towards_world_up() {
        let cam = camera();
        let r = cam.world_from_camera.rotation;
        let (x, y, z) = (r * Vector3::x(), r * Vector3::y(), r * Vector3::z());
        assert!(x.z.abs() < 1e-12, "image rows are level");
        assert!(y.z < 0.0, "image y points down");
        let toward = (Point3::new(0.45, 0.0, 0.12) - cam.position()).normalize();
        assert!((z - toward).norm() < 1e-12);
        assert!(look_at(&Point3::new(0.0, 0.0, 2.0), &Point3::origin()).is_err());
    }

    #[test]
    fn linearization_hits_the_planes() {
        assert!((linearize_depth(0.0, 0.1, 5.0) - 0.1).abs() < 1e-12);
        assert!((linearize_depth(1.0, 0.1, 5.0) - 5.0).abs() < 1e-9);
    }

    #[test]
    fn bad_camera_settings_are_errors() {
        assert!(Intrinsics::from_vertical_fov(0, 960, 42.0).is_err());
        assert!(Intrinsics::from_vertical_fov(1280, 960, 0.0).is_err());
        let k = Intrinsics::d435i_color_1280x960();
        assert!(Camera::new(k, Isometry3::identity(), 0.5, 0.1).is_err());
        assert!(Camera::new(k, Isometry3::identity(), 0.0, 1.0).is_err());
    }
}
