//! Localization (PAPER.md Eq. 1-2): a detection and the depth image give the
//! point in the camera frame by the pinhole model, x = (u - cx) d / fx,
//! y = (v - cy) d / fy, z = d, with d a median over the box's inner pixels
//! (not one pixel: edges and holes would throw it), then the robot frame by
//! the hand-eye transform. The yaw about z comes from the box's first side
//! (Ultralytics' `w` at angle r) projected onto the horizontal plane through
//! the point, modulo pi (cartons and prisms look the same turned by 180 deg);
//! for round classes (apple, can, cylinder) it is 0.
use nalgebra::{Isometry3, Point3, Vector3};

use super::detector::Detection;
use crate::render::Intrinsics;

/// Share of each box side whose pixels give the depth (the inner part).
pub const INNER_FRACTION: f32 = 0.5;

/// Where one detection is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Localization {
    pub camera_point: Point3<f64>,
    pub robot_point: Point3<f64>,
    pub yaw_rad: f64,
    pub depth_m: f64,
    /// Pixels the depth median was taken over.
    pub depth_pixels: usize,
}

/// Pinhole intrinsics and the (calibrated) camera pose in the robot frame.
#[derive(Debug, Clone, Copy)]
pub struct Localizer {
    pub intrinsics: Intrinsics,
    pub robot_from_camera: Isometry3<f64>,
}

impl Localizer {
    /// Median depth (m) over the pixels inside the box shrunk to
    /// `INNER_FRACTION` of its sides, ignoring holes (0); None when fewer
    /// than 3 pixels have depth.
    pub fn box_depth(det: &Detection, depth_m: &[f32], width: u32, height: u32) -> Option<(f64, usize)> {
        let (c, s) = (det.angle_rad.cos(), det.angle_rad.sin());
        let (hw, hh) = (det.w * INNER_FRACTION / 2.0, det.h * INNER_FRACTION / 2.0);
        let r = hw.hypot(hh).ceil() as i64 + 1;
        let (u0, v0) = (det.cx.round() as i64, det.cy.round() as i64);
        let mut vals = Vec::new();
        for v in (v0 - r).max(0)..=(v0 + r).min(height as i64 - 1) {
            for u in (u0 - r).max(0)..=(u0 + r).min(width as i64 - 1) {
                let (dx, dy) = (u as f32 - det.cx, v as f32 - det.cy);
                let (a, b) = (dx * c + dy * s, -dx * s + dy * c);
                if a.abs() <= hw && b.abs() <= hh {
                    let d = depth_m[v as usize * width as usize + u as usize];
                    if d > 0.0 && d.is_finite() {
                        vals.push(d);
                    }
                }
            }
        }
        if vals.len() < 3 {
            return None;
        }
        vals.sort_by(f32::total_cmp);
        let m = vals.len();
        let med = if m % 2 == 1 { vals[m / 2] as f64 } else { (vals[m / 2 - 1] as f64 + vals[m / 2] as f64) / 2.0 };
        Some((med, m))
    }

    /// Localizes `det` (frame pixels) with the depth image (m, rows top-down).
    pub fn localize(&self, det: &Detection, round: bool, depth_m: &[f32]) -> Option<Localization> {
        let (w, h) = (self.intrinsics.width_px, self.intrinsics.height_px);
        let (d, n) = Self::box_depth(det, depth_m, w, h)?;
        let camera_point = self.intrinsics.deproject(det.cx as f64, det.cy as f64, d);
        let robot_point = self.robot_from_camera * camera_point;
        let yaw_rad = if round { 0.0 } else { self.yaw(det, d, robot_point.z) };
        Some(Localization { camera_point, robot_point, yaw_rad, depth_m: d, depth_pixels: n })
    }

    /// The direction of the box's first side on the plane z = `plane_z`, as
    /// a yaw in [0, pi).
    fn yaw(&self, det: &Detection, depth: f64, plane_z: f64) -> f64 {
        let (c, s) = (det.angle_rad.cos() as f64, det.angle_rad.sin() as f64);
        let half = det.w as f64 / 2.0;
        let on_plane = |u: f64, v: f64| -> Option<Point3<f64>> {
            let o = self.robot_from_camera * Point3::origin();
            let p = self.robot_from_camera * self.intrinsics.deproject(u, v, depth);
            let dir: Vector3<f64> = p - o;
            (dir.z.abs() > 1e-9).then(|| o + dir * ((plane_z - o.z) / dir.z))
        };
        let (cx, cy) = (det.cx as f64, det.cy as f64);
        match (on_plane(cx + half * c, cy + half * s), on_plane(cx - half * c, cy - half * s)) {
            (Some(a), Some(b)) => (a.y - b.y).atan2(a.x - b.x).rem_euclid(std::f64::consts::PI),
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_depth_ignores_holes_and_the_outer_ring() {
        let (w, h) = (40u32, 30u32);
        let mut depth = vec![2.0f32; (w * h) as usize];
        // A 12 x 12 box at (20, 15): inner 6 x 6 at 1.0 m, with a hole; its rim at 1.5 m.
        for v in 9..=21 {
            for u in 14..=26 {
                depth[(v * w + u) as usize] = if (u as i32 - 20).abs() <= 3 && (v as i32 - 15).abs() <= 3 { 1.0 } else { 1.5 };
            }
        }
        depth[(15 * w + 20) as usize] = 0.0;
        let det = Detection { class: 0, confidence: 1.0, cx: 20.0, cy: 15.0, w: 12.0, h: 12.0, angle_rad: 0.0 };
        let (d, n) = Localizer::box_depth(&det, &depth, w, h).expect("depth");
        assert_eq!(d, 1.0);
        assert!(n >= 40 && n <= 49, "{n}");
    }

    #[test]
    fn a_pixel_and_its_depth_come_back_to_the_point() {
        let k = Intrinsics::d435i_color_1280x960();
        let pose = crate::render::camera::look_at(&Point3::new(1.6, 0.0, 1.55), &Point3::new(0.35, 0.0, 0.3)).expect("pose");
        let loc = Localizer { intrinsics: k, robot_from_camera: pose };
        let p = Point3::new(0.5, 0.1, 0.15);
        let pc = pose.inverse_transform_point(&p);
        let px = k.project(&pc).expect("in view");
        let depth = vec![pc.z as f32; (k.width_px * k.height_px) as usize];
        let det = Detection { class: 0, confidence: 1.0, cx: px.x as f32, cy: px.y as f32, w: 20.0, h: 40.0, angle_rad: 0.0 };
        let l = loc.localize(&det, true, &depth).expect("localized");
        assert!((l.robot_point - p).norm() < 1e-4, "{:?}", l.robot_point);
    }
}
