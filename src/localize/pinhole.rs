//! Localization (PAPER.md Eq. 1-2): a detection and the depth image give the
//! point in the camera frame by the pinhole model, x = (u - cx) d / fx,
//! y = (v - cy) d / fy, z = d, with d a median over the box's inner pixels
//! (not one pixel: edges and holes would throw it), then the robot frame by
//! the hand-eye transform. The yaw about z comes from the box's first side
//! (Ultralytics' `w` at angle r) projected onto the horizontal plane through
//! the point, modulo pi (cartons and prisms look the same turned by 180 deg);
//! for round classes (apple, can, cylinder) it is 0.
//!
//! Two methods (`Method`): `BoxMedian` is PAPER.md's (the ray through the
//! box centre at the median depth: a point on the visible front surface,
//! whose offset from the object's centre the regression must absorb), and
//! `SurfaceFit`, which uses the depth image as a point cloud: the box's
//! pixels, each read through a 5 x 5 median, are deprojected into the robot
//! frame, those standing above the belt plane (the cell's known geometry)
//! near the box-median point are the object's visible surface; its top is
//! their 97th height percentile; a round object's axis is the least-squares
//! circle (Kasa) through its side points in plan (RANSAC, so an occluder or
//! a finger is ignored; refitted with the radius when it is known), another
//! object's top face is the smallest trimmed rectangle around its points,
//! whose centre and long side give the centre and the yaw; the centre's
//! height is halfway between belt and top. The study in `calibrate` reports both.
use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::detect::Detection;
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

/// How a detection becomes a point (see the module notes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    BoxMedian,
    SurfaceFit,
}

/// What an object looks like from above, for the surface fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Plan {
    /// A circle (can, cylinder, apple): the centre by a circle fit through
    /// the side points (those of `side_band_m`, heights above the belt, when
    /// given: where the radius is the same), refitted with the radius when it
    /// is known; no yaw.
    Round { radius_m: Option<f64>, side_band_m: Option<(f64, f64)> },
    /// A rectangle (carton): the smallest trimmed rectangle.
    Rectangle,
    /// A triangle standing on its end (the prism): its principal axes give
    /// the yaw, its trimmed extents the centroid.
    Triangle,
}

impl Plan {
    pub fn is_round(self) -> bool {
        matches!(self, Plan::Round { .. })
    }
}

/// Points higher than this above the belt are not an object (the tallest is 0.12 m).
const MAX_OBJECT_HEIGHT_M: f64 = 0.15;
/// The gripper's volume in its grasp frame (origin between the fingertips,
/// z along the fingers towards the tips): points inside are the robot's own
/// (self-filtering with the arm's known pose, as point-cloud pipelines do).
const HAND_HALF_X_M: f64 = 0.05;
const HAND_HALF_Y_M: f64 = 0.12;
const HAND_Z_M: (f64, f64) = (-0.13, 0.015);

/// The surface fit reads each pixel's depth as the median of the
/// (2 r + 1)^2 window around it: a spatial filter (as RealSense's
/// post-processing has) that keeps edges and cuts stereo noise about
/// fourfold; without it a height band selects the points whose noise
/// brought them up and towards the camera, and the fit leans that way
/// (measured: 5 mm towards the camera on cartons).
const FILTER_RADIUS_PX: i64 = 2;

/// Half of each box side the surface fit reads (a little more than the box).
const SURFACE_BOX: f32 = 0.55;

/// Points closer to the belt than this are the belt (m).
const ABOVE_BELT_M: f64 = 0.006;
/// Surface points farther than this (horizontally) from the box-median point are something else (m).
const NEAR_M: f64 = 0.10;

/// Pinhole intrinsics, the (calibrated) camera pose in the robot frame, the
/// belt plane's height in that frame, and the method.
#[derive(Debug, Clone, Copy)]
pub struct Localizer {
    pub intrinsics: Intrinsics,
    pub robot_from_camera: Isometry3<f64>,
    pub belt_z_m: f64,
    pub method: Method,
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// A circle through plan points that ignores what is not on it (an
/// occluder, a finger): RANSAC over point triples with a plausible radius
/// (1.5-4.5 cm), 3 mm inlier band, deterministic sampling, then the
/// least-squares fit of the best triple's inliers. None without a consensus
/// of a third of the points.
fn robust_circle(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    const BAND_M: f64 = 0.003;
    let on = |p: &(f64, f64), c: &(f64, f64, f64)| ((p.0 - c.0).hypot(p.1 - c.1) - c.2).abs() < BAND_M;
    let n = pts.len();
    let mut state = 0x9E37_79B9_7F4A_7C15u64 ^ n as u64;
    let mut next = || {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((state >> 33) as usize) % n
    };
    let mut best: Option<(usize, (f64, f64, f64))> = None;
    for _ in 0..200 {
        let (a, b, c) = (pts[next()], pts[next()], pts[next()]);
        let Some(circle) = fit_circle(&[a, b, c]) else { continue };
        if !(0.015..0.045).contains(&circle.2) {
            continue;
        }
        let inliers = pts.iter().filter(|p| on(p, &circle)).count();
        if best.is_none_or(|(k, _)| inliers > k) {
            best = Some((inliers, circle));
        }
    }
    let (count, c) = best?;
    if count * 3 < n {
        return None;
    }
    let inliers: Vec<(f64, f64)> = pts.iter().copied().filter(|p| on(p, &c)).collect();
    fit_circle(&inliers)
}

/// The centre of the circle of known radius `r` through the points of
/// `fit` (those within its inlier band), by Gauss-Newton from `fit`'s
/// centre: a short arc (the visible half of an occluded can) leaves the
/// free radius loose and the centre with it, the known radius does not.
fn circle_of_radius(pts: &[(f64, f64)], fit: (f64, f64, f64), r: f64) -> (f64, f64) {
    const BAND_M: f64 = 0.003;
    let arc: Vec<(f64, f64)> = pts.iter().copied().filter(|p| ((p.0 - fit.0).hypot(p.1 - fit.1) - fit.2).abs() < BAND_M).collect();
    let (mut cx, mut cy) = (fit.0, fit.1);
    if arc.len() < 3 {
        return (cx, cy);
    }
    for _ in 0..20 {
        let (mut jtj, mut jtr) = (nalgebra::Matrix2::<f64>::zeros(), nalgebra::Vector2::<f64>::zeros());
        for p in &arc {
            let (dx, dy) = (p.0 - cx, p.1 - cy);
            let d = dx.hypot(dy).max(1e-9);
            let j = nalgebra::Vector2::new(-dx / d, -dy / d);
            jtj += j * j.transpose();
            jtr += j * (d - r);
        }
        let Some(step) = jtj.lu().solve(&-jtr) else { break };
        cx += step.x;
        cy += step.y;
        if step.norm() < 1e-7 {
            break;
        }
    }
    (cx, cy)
}

/// Least-squares circle through plan points (Kasa): centre and radius.
fn fit_circle(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let (mx, my) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (mx / pts.len() as f64, my / pts.len() as f64);
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for &(x, y) in pts {
        let (x, y) = (x - mx, y - my);
        let row = Vector3::new(x, y, 1.0);
        ata += row * row.transpose();
        atb += row * -(x * x + y * y);
    }
    let sol = ata.lu().solve(&atb)?;
    let (cx, cy) = (-sol.x / 2.0, -sol.y / 2.0);
    let r2 = cx * cx + cy * cy - sol.z;
    (r2 > 0.0).then(|| (cx + mx, cy + my, r2.sqrt()))
}

/// Share of a top face's points left out at each end of its extent (noise, stray points).
const EXTENT_TRIM: f64 = 0.01;

/// The extent of `pts` along the unit direction (c, s): its trimmed low and high ends.
fn extent(pts: &[(f64, f64)], c: f64, s: f64, buf: &mut Vec<f64>) -> (f64, f64) {
    buf.clear();
    buf.extend(pts.iter().map(|p| p.0 * c + p.1 * s));
    let last = buf.len() - 1;
    let k = (last as f64 * EXTENT_TRIM).round() as usize;
    let lo = *buf.select_nth_unstable_by(k, f64::total_cmp).1;
    let hi = *buf.select_nth_unstable_by(last - k, f64::total_cmp).1;
    (lo, hi)
}

/// The second moments (xx, yy, xy) of points in plan about their mean.
fn second_moments(pts: &[(f64, f64)]) -> (f64, f64, f64) {
    let n = pts.len() as f64;
    let (mx, my) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p.0 - mx, p.1 - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    (sxx, syy, sxy)
}

/// The rectangle a box's top face is, from its points in plan: the
/// orientation whose trimmed bounding box is smallest (searched about the
/// principal axis, then finer), its centre the middle of both extents, its
/// yaw the long side's direction in [0, pi). The middle of the extents, not
/// the mean, because the camera also sees the top band of the sides facing
/// it: those points lie on the face's edge, so they move the mean but not
/// the extent.
fn top_rectangle(pts: &[(f64, f64)]) -> (f64, f64, f64) {
    let (sxx, syy, sxy) = second_moments(pts);
    let mut buf = Vec::with_capacity(pts.len());
    let mut area = |a: f64| {
        let (c, s) = (a.cos(), a.sin());
        let (l0, l1) = extent(pts, c, s, &mut buf);
        let (w0, w1) = extent(pts, -s, c, &mut buf);
        (l1 - l0) * (w1 - w0)
    };
    let mut best = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let mut best_area = area(best);
    for step_deg in [3.0f64, 0.5, 0.1] {
        let step = step_deg.to_radians();
        let centre = best;
        for k in (-6..=6).filter(|k| *k != 0) {
            let a = centre + k as f64 * step;
            let v = area(a);
            if v < best_area {
                (best, best_area) = (a, v);
            }
        }
    }
    let (c, s) = (best.cos(), best.sin());
    let (l0, l1) = extent(pts, c, s, &mut buf);
    let (w0, w1) = extent(pts, -s, c, &mut buf);
    let (u, v) = (0.5 * (l0 + l1), 0.5 * (w0 + w1));
    let (x, y) = (u * c - v * s, u * s + v * c);
    let yaw = if l1 - l0 >= w1 - w0 { best } else { best + std::f64::consts::FRAC_PI_2 };
    (x, y, yaw.rem_euclid(std::f64::consts::PI))
}

/// The triangle a prism's top face is, from its points in plan: an
/// isosceles triangle's points spread more along its height than along its
/// base (h^2/18 against b^2/24 for the prism's b = h), so the minor principal
/// axis is the base's direction, the object's x (its yaw, in [0, pi)); no
/// rectangle can say that, as the three edge-aligned rectangles of such a
/// triangle have the same area. The centre: the middle of the trimmed
/// extents along both axes, halfway between base and apex, where the
/// fingers close on a prism (`ObjectSpec::grasp_center_local`).
fn top_triangle(pts: &[(f64, f64)]) -> (f64, f64, f64) {
    let (sxx, syy, sxy) = second_moments(pts);
    // The major axis's angle; the base runs across it.
    let major = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let yaw = major + std::f64::consts::FRAC_PI_2;
    let (c, s) = (yaw.cos(), yaw.sin());
    let mut buf = Vec::with_capacity(pts.len());
    let (b0, b1) = extent(pts, c, s, &mut buf);
    let (h0, h1) = extent(pts, -s, c, &mut buf);
    let h = 0.5 * (h0 + h1);
    let u = 0.5 * (b0 + b1);
    (u * c - h * s, u * s + h * c, yaw.rem_euclid(std::f64::consts::PI))
}

/// The median of the valid depths (> 0, finite) in the (2r+1)^2 window at
/// (u, v); 0 when the centre pixel is a hole.
fn median_depth(depth: &[f32], w: i64, h: i64, u: i64, v: i64, r: i64, window: &mut Vec<f32>) -> f32 {
    let d = depth[(v * w + u) as usize];
    if !(d > 0.0 && d.is_finite()) {
        return 0.0;
    }
    window.clear();
    for y in (v - r).max(0)..=(v + r).min(h - 1) {
        for x in (u - r).max(0)..=(u + r).min(w - 1) {
            let d = depth[(y * w + x) as usize];
            if d > 0.0 && d.is_finite() {
                window.push(d);
            }
        }
    }
    let m = window.len() / 2;
    *window.select_nth_unstable_by(m, f32::total_cmp).1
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

    /// Localizes `det` (frame pixels) with the depth image (m, rows top-down)
    /// by the localizer's method; `round`: the object is round in plan
    /// (apple, can, cylinder). A surface fit with too few points falls back
    /// to the box median.
    pub fn localize(&self, det: &Detection, round: bool, depth_m: &[f32]) -> Option<Localization> {
        let plan = if round { Plan::Round { radius_m: None, side_band_m: None } } else { Plan::Rectangle };
        self.localize_masked(det, plan, depth_m, None)
    }

    /// `localize`, with the surface fit ignoring the points inside the
    /// gripper at `grasp_frame` (the robot knows where its hand is).
    pub fn localize_masked(
        &self,
        det: &Detection,
        plan: Plan,
        depth_m: &[f32],
        grasp_frame: Option<&Isometry3<f64>>,
    ) -> Option<Localization> {
        let round = plan.is_round();
        let (w, h) = (self.intrinsics.width_px, self.intrinsics.height_px);
        let (d, n) = Self::box_depth(det, depth_m, w, h)?;
        let camera_point = self.intrinsics.deproject(det.cx as f64, det.cy as f64, d);
        let robot_point = self.robot_from_camera * camera_point;
        let yaw_rad = if round { 0.0 } else { self.yaw(det, d, robot_point.z) };
        let median = Localization { camera_point, robot_point, yaw_rad, depth_m: d, depth_pixels: n };
        match self.method {
            Method::BoxMedian => Some(median),
            Method::SurfaceFit => Some(self.surface_fit(det, plan, depth_m, &median, grasp_frame).unwrap_or(median)),
        }
    }

    fn surface_fit(
        &self,
        det: &Detection,
        plan: Plan,
        depth_m: &[f32],
        seed: &Localization,
        hand: Option<&Isometry3<f64>>,
    ) -> Option<Localization> {
        let own = |p: &Point3<f64>| {
            hand.is_some_and(|h| {
                let q = h.inverse_transform_point(p);
                q.x.abs() < HAND_HALF_X_M && q.y.abs() < HAND_HALF_Y_M && q.z > HAND_Z_M.0 && q.z < HAND_Z_M.1
            })
        };
        let (w, h) = (self.intrinsics.width_px as i64, self.intrinsics.height_px as i64);
        let (c, s) = (det.angle_rad.cos(), det.angle_rad.sin());
        let (hw, hh) = (det.w * SURFACE_BOX, det.h * SURFACE_BOX);
        let r = hw.hypot(hh).ceil() as i64 + 1;
        let (u0, v0) = (det.cx.round() as i64, det.cy.round() as i64);
        let mut pts: Vec<Point3<f64>> = Vec::new();
        let mut window = Vec::with_capacity(25);
        for v in (v0 - r).max(0)..=(v0 + r).min(h - 1) {
            for u in (u0 - r).max(0)..=(u0 + r).min(w - 1) {
                let (dx, dy) = (u as f32 - det.cx, v as f32 - det.cy);
                if (dx * c + dy * s).abs() > hw || (-dx * s + dy * c).abs() > hh {
                    continue;
                }
                let d = median_depth(depth_m, w, h, u, v, FILTER_RADIUS_PX, &mut window);
                if !(d > 0.0 && d.is_finite()) {
                    continue;
                }
                let p = self.robot_from_camera * self.intrinsics.deproject(u as f64, v as f64, d as f64);
                if p.z > self.belt_z_m + ABOVE_BELT_M
                    && p.z < self.belt_z_m + MAX_OBJECT_HEIGHT_M
                    && (p.x - seed.robot_point.x).hypot(p.y - seed.robot_point.y) < NEAR_M
                    && !own(&p)
                {
                    pts.push(p);
                }
            }
        }
        if pts.len() < 30 {
            return None;
        }
        let top = percentile(&mut pts.iter().map(|p| p.z).collect::<Vec<_>>(), 0.97);
        let z = 0.5 * (self.belt_z_m + top);
        let (x, y, yaw) = if let Plan::Round { radius_m, side_band_m } = plan {
            let (lo, hi) = side_band_m.map_or((self.belt_z_m + 0.01, top - 0.008), |(a, b)| (self.belt_z_m + a, self.belt_z_m + b));
            let side: Vec<(f64, f64)> = pts.iter().filter(|p| p.z > lo && p.z < hi).map(|p| (p.x, p.y)).collect();
            if side.len() < 20 {
                return None;
            }
            // Without a consensus (noisy depth spreads the side beyond the band) all points count.
            let (x, y, radius) = robust_circle(&side).or_else(|| fit_circle(&side))?;
            if !(0.005..0.08).contains(&radius) {
                return None;
            }
            match radius_m {
                Some(r) => {
                    let (x, y) = circle_of_radius(&side, (x, y, radius), r);
                    (x, y, 0.0)
                }
                None => (x, y, 0.0),
            }
        } else {
            let face: Vec<(f64, f64)> = pts.iter().filter(|p| p.z > top - 0.006).map(|p| (p.x, p.y)).collect();
            if face.len() < 10 {
                return None;
            }
            if plan == Plan::Triangle {
                top_triangle(&face)
            } else {
                top_rectangle(&face)
            }
        };
        let robot_point = Point3::new(x, y, z);
        let camera_point = self.robot_from_camera.inverse_transform_point(&robot_point);
        Some(Localization { camera_point, robot_point, yaw_rad: yaw, depth_m: seed.depth_m, depth_pixels: pts.len() })
    }

    /// The pixels `localize` reads for `det` (the surface fit's box, its
    /// filter's margin around it), clipped to the image.
    pub fn reads(&self, det: &Detection) -> crate::render::PixelRect {
        let r = (det.w * SURFACE_BOX).hypot(det.h * SURFACE_BOX).ceil() as i64 + 2 + FILTER_RADIUS_PX;
        let (u0, v0) = (det.cx.round() as i64, det.cy.round() as i64);
        let clip = |a: i64, n: u32| a.clamp(0, n as i64) as usize;
        let (w, h) = (self.intrinsics.width_px, self.intrinsics.height_px);
        crate::render::PixelRect { x0: clip(u0 - r, w), y0: clip(v0 - r, h), x1: clip(u0 + r + 1, w), y1: clip(v0 + r + 1, h) }
    }

    /// `det` moved in the image as an object at `from` (robot frame) moves to
    /// `to`: its centre shifted by the difference of the two points'
    /// projections, its size and angle kept (a detection carried forward to
    /// a frame the detector skips). None when either point is behind the camera.
    pub fn moved(&self, det: &Detection, from: &Point3<f64>, to: &Point3<f64>) -> Option<Detection> {
        let px = |p: &Point3<f64>| self.intrinsics.project(&self.robot_from_camera.inverse_transform_point(p));
        let (a, b) = (px(from)?, px(to)?);
        Some(Detection { cx: det.cx + (b.x - a.x) as f32, cy: det.cy + (b.y - a.y) as f32, ..*det })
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
    fn a_circle_through_an_arc_is_found() {
        let pts: Vec<(f64, f64)> = (0..40)
            .map(|k| {
                let a = -1.4 + 2.8 * k as f64 / 39.0;
                (0.5 + 0.025 * a.cos(), -0.2 + 0.025 * a.sin())
            })
            .collect();
        let (x, y, r) = fit_circle(&pts).expect("circle");
        assert!((x - 0.5).abs() < 1e-9 && (y + 0.2).abs() < 1e-9 && (r - 0.025).abs() < 1e-9, "{x} {y} {r}");
    }

    #[test]
    fn a_known_radius_fixes_the_centre_of_a_short_noisy_arc() {
        // A third of a 2.25 cm circle, with 1 mm of deterministic ripple.
        let pts: Vec<(f64, f64)> = (0..60)
            .map(|k| {
                let a = -1.05 + 2.1 * k as f64 / 59.0;
                let r = 0.0225 + 0.001 * (7.0 * a).sin();
                (0.5 + r * a.cos(), -0.2 + r * a.sin())
            })
            .collect();
        let free = fit_circle(&pts).expect("circle");
        let (x, y) = circle_of_radius(&pts, free, 0.0225);
        assert!((x - 0.5).hypot(y + 0.2) < 0.6e-3, "known radius: ({x}, {y})");
        assert!((x - 0.5).hypot(y + 0.2) < (free.0 - 0.5).hypot(free.1 + 0.2), "free {free:?}");
    }

    #[test]
    fn the_robust_circle_ignores_a_plate_in_front() {
        let mut pts: Vec<(f64, f64)> = (0..60)
            .map(|k| {
                let a = -1.4 + 2.8 * k as f64 / 59.0;
                (0.5 + 0.025 * a.cos(), -0.2 + 0.025 * a.sin())
            })
            .collect();
        // A plate 6 cm towards +x, as many points as the arc.
        pts.extend((0..60).map(|k| (0.56, -0.25 + 0.1 * k as f64 / 59.0)));
        let (x, y, r) = robust_circle(&pts).expect("circle");
        assert!((x - 0.5).abs() < 1e-6 && (y + 0.2).abs() < 1e-6 && (r - 0.025).abs() < 1e-6, "{x} {y} {r}");
    }

    #[test]
    fn a_top_face_with_a_side_band_gives_its_centre_and_long_side() {
        // A 6 x 4 cm face at (0.5, -0.2) turned 30 deg, sampled on a 2 mm
        // grid, plus a 6 mm band of the long side facing +x (y' = -2 cm),
        // denser (the side's upper band as the camera sees it).
        let (yaw, (cx, cy)) = (30f64.to_radians(), (0.5, -0.2));
        let (c, s) = (yaw.cos(), yaw.sin());
        let at = |u: f64, v: f64| (cx + u * c - v * s, cy + u * s + v * c);
        let mut pts: Vec<(f64, f64)> = (0..=30)
            .flat_map(|i| (0..=20).map(move |j| (-0.03 + 0.002 * i as f64, -0.02 + 0.002 * j as f64)))
            .map(|(u, v)| at(u, v))
            .collect();
        pts.extend(
            (0..=60).flat_map(|i| (0..4).map(move |j| (-0.03 + 0.001 * i as f64, -0.02 + 0.0002 * j as f64))).map(|(u, v)| at(u, v)),
        );
        let (x, y, got) = top_rectangle(&pts);
        assert!((x - cx).hypot(y - cy) < 5e-4, "centre ({x}, {y})");
        assert!((got - yaw).abs() < 0.5f64.to_radians(), "yaw {} deg", got.to_degrees());
    }

    #[test]
    fn a_triangular_top_face_gives_its_centroid_and_the_base_direction() {
        // The prism's 5 x 5 cm triangle (base along the object's x, centroid at
        // the origin: base at y' = -h/3, apex at 2h/3), on a 1 mm grid, turned;
        // a 6 mm band of one slanted side, denser, as the camera sees it. Its
        // grasp centre is halfway between base and apex: y' = h/6.
        for yaw_deg in [0.0f64, 50.0, 200.0, 290.0] {
            let (yaw, (cx, cy), (b, h)) = (yaw_deg.to_radians(), (0.45, 0.1), (0.05, 0.05));
            let (c, s) = (yaw.cos(), yaw.sin());
            let at = |u: f64, v: f64| (cx + u * c - v * s, cy + u * s + v * c);
            let inside = |u: f64, v: f64| v >= -h / 3.0 && v <= 2.0 * h / 3.0 && u.abs() <= b / 2.0 * (2.0 * h / 3.0 - v) / h;
            let mut pts: Vec<(f64, f64)> = (0..=50)
                .flat_map(|i| (0..=50).map(move |j| (-0.025 + 0.001 * i as f64, -h / 3.0 + 0.001 * j as f64)))
                .filter(|&(u, v)| inside(u, v))
                .map(|(u, v)| at(u, v))
                .collect();
            pts.extend((0..=50).map(|i| i as f64 / 50.0).map(|t| (b / 2.0 * (1.0 - t), -h / 3.0 + h * t)).map(|(u, v)| at(u, v)));
            let (x, y, got) = top_triangle(&pts);
            let (gx, gy) = at(0.0, h / 6.0);
            // The trim takes more length off the thin apex than off the base.
            assert!((x - gx).hypot(y - gy) < 2.5e-3, "{yaw_deg} deg: centre ({x}, {y})");
            let e = (got - yaw).rem_euclid(std::f64::consts::PI);
            assert!(e.min(std::f64::consts::PI - e) < 3f64.to_radians(), "{yaw_deg} deg: yaw {} deg", got.to_degrees());
        }
    }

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
        assert!((40..=49).contains(&n), "{n}");
    }

    #[test]
    fn a_pixel_and_its_depth_come_back_to_the_point() {
        let k = Intrinsics::d435i_color_1280x960();
        let pose = crate::render::look_at(&Point3::new(1.6, 0.0, 1.55), &Point3::new(0.35, 0.0, 0.3)).expect("pose");
        let loc = Localizer { intrinsics: k, robot_from_camera: pose, belt_z_m: 0.10, method: Method::BoxMedian };
        let p = Point3::new(0.5, 0.1, 0.15);
        let pc = pose.inverse_transform_point(&p);
        let px = k.project(&pc).expect("in view");
        let depth = vec![pc.z as f32; (k.width_px * k.height_px) as usize];
        let det = Detection { class: 0, confidence: 1.0, cx: px.x as f32, cy: px.y as f32, w: 20.0, h: 40.0, angle_rad: 0.0 };
        let l = loc.localize(&det, true, &depth).expect("localized");
        assert!((l.robot_point - p).norm() < 1e-4, "{:?}", l.robot_point);
    }
}
