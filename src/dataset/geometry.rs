//! Pure plane geometry in the image frame: convex hull, minimum-area
//! oriented rectangle (rotating calipers), polygon area and point tests, and
//! the affine maps the augmentation composes. No pixels, no randomness.
//!
//! Image frame: origin at the top-left corner of the top-left pixel, x to
//! the right, y down, in pixels; pixel (col, row) covers [col, col + 1] x
//! [row, row + 1] and its centre is (col + 0.5, row + 0.5). In this y-down
//! frame a positive shoelace area means the vertices run clockwise on screen.
use nalgebra::{Matrix3, Point2, Vector2};

/// A point in the image frame, pixels.
pub type PixelPoint = Point2<f64>;

/// z of (a - o) x (b - o): > 0 when o -> a -> b turns clockwise on screen.
fn turn(o: &PixelPoint, a: &PixelPoint, b: &PixelPoint) -> f64 {
    let (u, v) = (a - o, b - o);
    u.x * v.y - u.y * v.x
}

/// Convex hull by Andrew's monotone chain: vertices clockwise on screen
/// (positive shoelace area), no repeated or collinear vertices, starting at
/// the smallest (x, y). Fewer than 3 vertices for degenerate input (empty, one
/// point, all points on a line: then the two extremes).
pub fn convex_hull(points: &[PixelPoint]) -> Vec<PixelPoint> {
    let mut sorted: Vec<PixelPoint> = points.to_vec();
    sorted.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    sorted.dedup();
    if sorted.len() < 3 {
        return sorted;
    }
    let mut hull: Vec<PixelPoint> = Vec::with_capacity(2 * sorted.len());
    for pass in 0..2 {
        let start = hull.len();
        let ordered: Box<dyn Iterator<Item = &PixelPoint>> =
            if pass == 0 { Box::new(sorted.iter()) } else { Box::new(sorted.iter().rev()) };
        for p in ordered {
            while hull.len() >= start + 2 && turn(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop(); // the last point of each chain starts the other
    }
    if hull.len() < 3 {
        // all collinear: the chains collapse to the two extremes
        return vec![sorted[0], sorted[sorted.len() - 1]];
    }
    hull
}

/// Signed shoelace area, pixels^2: positive for clockwise-on-screen vertices.
pub fn signed_area_px2(polygon: &[PixelPoint]) -> f64 {
    let n = polygon.len();
    (0..n)
        .map(|i| {
            let (a, b) = (polygon[i], polygon[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        * 0.5
}

/// The part of a convex polygon inside the axis-aligned box [x_min, x_max] x
/// [y_min, y_max] (Sutherland-Hodgman, exact for convex input); empty when
/// nothing is inside. Keeps the input's orientation.
pub fn clip_to_box(polygon: &[PixelPoint], x_min: f64, y_min: f64, x_max: f64, y_max: f64) -> Vec<PixelPoint> {
    // each edge of the box as (inside test value, crossing point)
    let planes: [(usize, f64, bool); 4] = [(0, x_min, true), (0, x_max, false), (1, y_min, true), (1, y_max, false)];
    let mut poly: Vec<PixelPoint> = polygon.to_vec();
    for (axis, bound, keep_above) in planes {
        if poly.is_empty() {
            break;
        }
        let inside = |p: &PixelPoint| if keep_above { p[axis] >= bound } else { p[axis] <= bound };
        let mut out = Vec::with_capacity(poly.len() + 2);
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let (ina, inb) = (inside(&a), inside(&b));
            if ina {
                out.push(a);
            }
            if ina != inb {
                let t = (bound - a[axis]) / (b[axis] - a[axis]);
                let mut q = a + (b - a) * t;
                q[axis] = bound; // exactly on the edge
                out.push(q);
            }
        }
        poly = out;
    }
    poly
}

/// An oriented rectangle in the image frame. Canonical form: `angle_rad` in
/// [0, pi/2), so each rectangle (other than a square) has one description.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientedRect {
    /// Centre, pixels.
    pub center_px: PixelPoint,
    /// Side length along the axis at `angle_rad`, pixels.
    pub width_px: f64,
    /// Side length along the perpendicular axis, pixels.
    pub height_px: f64,
    /// Angle of the width axis from the image x axis towards +y (clockwise on
    /// screen), radians in [0, pi/2).
    pub angle_rad: f64,
}

impl OrientedRect {
    /// Builds the canonical form from any axis angle (radians) and side lengths.
    pub fn new(center_px: PixelPoint, width_px: f64, height_px: f64, angle_rad: f64) -> OrientedRect {
        use std::f64::consts::{FRAC_PI_2, PI};
        const SNAP_RAD: f64 = 1e-12;
        let (mut w, mut h) = (width_px, height_px);
        let mut a = angle_rad.rem_euclid(PI); // [0, pi], pi only by round-off
        if a >= FRAC_PI_2 {
            a -= FRAC_PI_2;
            std::mem::swap(&mut w, &mut h);
        }
        if a > FRAC_PI_2 - SNAP_RAD {
            a = 0.0;
            std::mem::swap(&mut w, &mut h);
        }
        if a < SNAP_RAD {
            a = 0.0;
        }
        OrientedRect { center_px, width_px: w, height_px: h, angle_rad: a }
    }

    /// Area, pixels^2.
    pub fn area_px2(&self) -> f64 {
        self.width_px * self.height_px
    }

    /// The rectangle grown by `margin_px` on every side.
    pub fn grown(&self, margin_px: f64) -> OrientedRect {
        OrientedRect { width_px: self.width_px + 2.0 * margin_px, height_px: self.height_px + 2.0 * margin_px, ..*self }
    }

    /// The four corners, clockwise on screen, starting at the top-most corner
    /// (smallest y; of two within 1e-9 px, the left one). For an axis-aligned
    /// rectangle that is top-left, top-right, bottom-right, bottom-left.
    pub fn corners_px(&self) -> [PixelPoint; 4] {
        let u = Vector2::new(self.angle_rad.cos(), self.angle_rad.sin()) * (0.5 * self.width_px);
        let v = Vector2::new(-self.angle_rad.sin(), self.angle_rad.cos()) * (0.5 * self.height_px);
        let c = self.center_px;
        // u then v is a clockwise turn on screen: this order is clockwise
        let ring = [c - u - v, c + u - v, c + u + v, c - u + v];
        let mut first = 0;
        for i in 1..4 {
            let (p, q) = (ring[i], ring[first]);
            if p.y < q.y - 1e-9 || ((p.y - q.y).abs() <= 1e-9 && p.x < q.x) {
                first = i;
            }
        }
        [ring[first], ring[(first + 1) % 4], ring[(first + 2) % 4], ring[(first + 3) % 4]]
    }

    /// Whether `p` lies inside or on the rectangle.
    pub fn contains(&self, p: &PixelPoint) -> bool {
        let d = p - self.center_px;
        let (s, c) = self.angle_rad.sin_cos();
        let along = d.x * c + d.y * s;
        let across = -d.x * s + d.y * c;
        along.abs() <= 0.5 * self.width_px + 1e-9 && across.abs() <= 0.5 * self.height_px + 1e-9
    }
}

/// The minimum-area rectangle enclosing `points`, by rotating calipers over
/// their convex hull (one side of the optimum lies on a hull edge). None for no
/// points; a zero-size rectangle for one point; a zero-height one along the
/// segment for collinear points.
pub fn min_area_rect(points: &[PixelPoint]) -> Option<OrientedRect> {
    let hull = convex_hull(points);
    match hull.len() {
        0 => None,
        1 => Some(OrientedRect::new(hull[0], 0.0, 0.0, 0.0)),
        2 => {
            let d = hull[1] - hull[0];
            Some(OrientedRect::new(nalgebra::center(&hull[0], &hull[1]), d.norm(), 0.0, d.y.atan2(d.x)))
        }
        _ => Some(rotating_calipers(&hull)),
    }
}

/// Rotating calipers over a clockwise-on-screen hull with at least 3 vertices.
/// For each edge i the rectangle has a side on it; three pointers (farthest
/// along the edge, farthest from it, farthest back along it) only move
/// forward as the edge turns, so the whole sweep is O(n).
fn rotating_calipers(hull: &[PixelPoint]) -> OrientedRect {
    let n = hull.len();
    let next = |i: usize| (i + 1) % n;
    // edge i's unit direction u and its interior normal v (turn() > 0 side)
    let frame = |i: usize| {
        let u = (hull[next(i)] - hull[i]).normalize();
        (u, Vector2::new(-u.y, u.x))
    };
    let scan_max = |f: &dyn Fn(usize) -> f64| (1..n).fold(0, |best, k| if f(k) > f(best) { k } else { best });
    // On a convex polygon a projection rises, then falls, once around; as the
    // direction turns with the edges its maximum moves forward, so from the
    // last maximum one only walks forward while the next vertex is higher.
    let advance = |ptr: &mut usize, f: &dyn Fn(usize) -> f64| {
        for _ in 0..n {
            if f(next(*ptr)) > f(*ptr) {
                *ptr = next(*ptr);
            } else {
                break;
            }
        }
    };
    let (u0, v0) = frame(0);
    let mut far_along = scan_max(&|k| hull[k].coords.dot(&u0));
    let mut far_back = scan_max(&|k| -hull[k].coords.dot(&u0));
    let mut far_across = scan_max(&|k| hull[k].coords.dot(&v0));
    let mut best: Option<(f64, OrientedRect)> = None;
    for i in 0..n {
        let (u, v) = frame(i);
        advance(&mut far_along, &|k| hull[k].coords.dot(&u));
        advance(&mut far_back, &|k| -hull[k].coords.dot(&u));
        advance(&mut far_across, &|k| hull[k].coords.dot(&v));
        let origin = hull[i];
        let max_u = (hull[far_along] - origin).dot(&u);
        let min_u = (hull[far_back] - origin).dot(&u);
        let max_v = (hull[far_across] - origin).dot(&v);
        let area = (max_u - min_u) * max_v;
        if best.as_ref().is_none_or(|(a, _)| area < *a) {
            let center = origin + u * (0.5 * (max_u + min_u)) + v * (0.5 * max_v);
            best = Some((area, OrientedRect::new(center, max_u - min_u, max_v, u.y.atan2(u.x))));
        }
    }
    match best {
        Some((_, rect)) => rect,
        None => OrientedRect::new(hull[0], 0.0, 0.0, 0.0), // unreachable: n >= 3
    }
}

/// A 2-D affine map from one image frame to another (homogeneous 3 x 3
/// matrix, last row 0 0 1). Named `<to>_from_<from>`; `c_from_b * b_from_a`
/// is `c_from_a`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelAffine {
    pub matrix: Matrix3<f64>,
}

impl std::ops::Mul for PixelAffine {
    type Output = PixelAffine;
    fn mul(self, rhs: PixelAffine) -> PixelAffine {
        PixelAffine { matrix: self.matrix * rhs.matrix }
    }
}

impl PixelAffine {
    /// The identity map.
    pub fn identity() -> PixelAffine {
        PixelAffine { matrix: Matrix3::identity() }
    }

    /// x' = a x + b y + tx, y' = c x + d y + ty.
    pub fn from_parts(a: f64, b: f64, c: f64, d: f64, tx_px: f64, ty_px: f64) -> PixelAffine {
        PixelAffine { matrix: Matrix3::new(a, b, tx_px, c, d, ty_px, 0.0, 0.0, 1.0) }
    }

    /// Translation by (dx, dy) pixels.
    pub fn translation(dx_px: f64, dy_px: f64) -> PixelAffine {
        PixelAffine::from_parts(1.0, 0.0, 0.0, 1.0, dx_px, dy_px)
    }

    /// The linear part `m` applied about `center_px`: p' = c + m (p - c).
    pub fn about(center_px: PixelPoint, a: f64, b: f64, c: f64, d: f64) -> PixelAffine {
        PixelAffine::translation(center_px.x, center_px.y)
            * PixelAffine::from_parts(a, b, c, d, 0.0, 0.0)
            * PixelAffine::translation(-center_px.x, -center_px.y)
    }

    /// Maps a point.
    pub fn apply(&self, p: &PixelPoint) -> PixelPoint {
        let m = &self.matrix;
        PixelPoint::new(m[(0, 0)] * p.x + m[(0, 1)] * p.y + m[(0, 2)], m[(1, 0)] * p.x + m[(1, 1)] * p.y + m[(1, 2)])
    }

    /// The inverse map, None when the linear part is singular.
    pub fn inverse(&self) -> Option<PixelAffine> {
        self.matrix.try_inverse().map(|matrix| PixelAffine { matrix })
    }

    /// Area scale of the map (|det| of the linear part).
    pub fn area_scale(&self) -> f64 {
        let m = &self.matrix;
        (m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)]).abs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::PI;

    fn p(x: f64, y: f64) -> PixelPoint {
        PixelPoint::new(x, y)
    }

    fn rect_points(center: PixelPoint, w: f64, h: f64, angle: f64) -> Vec<PixelPoint> {
        OrientedRect { center_px: center, width_px: w, height_px: h, angle_rad: angle }.corners_px().to_vec()
    }

    /// Brute force: the best rectangle over all hull-edge directions, O(n^2).
    fn brute_min_area(points: &[PixelPoint]) -> f64 {
        let hull = convex_hull(points);
        let n = hull.len();
        (0..n)
            .map(|i| {
                let u = (hull[(i + 1) % n] - hull[i]).normalize();
                let v = Vector2::new(-u.y, u.x);
                let pu: Vec<f64> = hull.iter().map(|q| q.coords.dot(&u)).collect();
                let pv: Vec<f64> = hull.iter().map(|q| q.coords.dot(&v)).collect();
                let span =
                    |x: &[f64]| x.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - x.iter().cloned().fold(f64::INFINITY, f64::min);
                span(&pu) * span(&pv)
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn hull_of_square_with_interior_and_collinear_points_is_its_corners_clockwise() {
        let pts = vec![p(0.0, 0.0), p(2.0, 0.0), p(1.0, 0.0), p(2.0, 2.0), p(0.0, 2.0), p(1.0, 1.0), p(0.0, 1.0), p(2.0, 2.0)];
        let hull = convex_hull(&pts);
        assert_eq!(hull.len(), 4);
        assert_eq!(hull[0], p(0.0, 0.0));
        assert!((signed_area_px2(&hull) - 4.0).abs() < 1e-12, "clockwise on screen = positive area");
    }

    #[test]
    fn hull_degenerate_cases() {
        assert!(convex_hull(&[]).is_empty());
        assert_eq!(convex_hull(&[p(1.0, 1.0), p(1.0, 1.0)]), vec![p(1.0, 1.0)]);
        assert_eq!(convex_hull(&[p(0.0, 0.0), p(3.0, 3.0), p(1.0, 1.0), p(2.0, 2.0)]), vec![p(0.0, 0.0), p(3.0, 3.0)]);
    }

    #[test]
    fn min_area_rect_recovers_analytic_rectangles_at_several_angles() {
        let center = p(50.0, 40.0);
        for deg in [0.0, 7.5, 15.0, 30.0, 44.0, 45.0, 60.0, 89.0, 90.0, 135.0, 170.0] {
            let angle = f64::to_radians(deg);
            let mut pts = rect_points(center, 30.0, 12.0, angle);
            // interior points must not matter
            pts.push(center);
            pts.push(p(52.0, 41.0));
            let r = min_area_rect(&pts).unwrap();
            assert!((r.center_px - center).norm() < 1e-9, "{deg}: centre {:?}", r.center_px);
            assert!((r.area_px2() - 360.0).abs() < 1e-7, "{deg}: area {}", r.area_px2());
            // canonical: the 30 side at the angle when it is below 90 deg (mod 180), else the 12 side
            let (w, h) = if angle.rem_euclid(PI) < PI / 2.0 - 1e-9 { (30.0, 12.0) } else { (12.0, 30.0) };
            assert!((r.width_px - w).abs() < 1e-7 && (r.height_px - h).abs() < 1e-7, "{deg}: {} x {}", r.width_px, r.height_px);
            let expect = angle.rem_euclid(PI / 2.0);
            let dang = (r.angle_rad - expect).abs();
            assert!(dang < 1e-9 || (PI / 2.0 - dang) < 1e-9, "{deg}: angle {}", r.angle_rad);
            assert!((0.0..PI / 2.0).contains(&r.angle_rad));
        }
    }

    #[test]
    fn min_area_rect_degenerate_inputs() {
        assert!(min_area_rect(&[]).is_none());
        let one = min_area_rect(&[p(3.0, 4.0)]).unwrap();
        assert_eq!((one.center_px, one.width_px, one.height_px), (p(3.0, 4.0), 0.0, 0.0));
        let seg = min_area_rect(&[p(0.0, 0.0), p(3.0, 4.0), p(6.0, 8.0)]).unwrap();
        assert!((seg.width_px.max(seg.height_px) - 10.0).abs() < 1e-12 && seg.width_px.min(seg.height_px) == 0.0);
        assert!((seg.center_px - p(3.0, 4.0)).norm() < 1e-12);
        // a right triangle: the best rectangle lies on a leg, area = legs' product
        let tri = min_area_rect(&[p(0.0, 0.0), p(4.0, 0.0), p(0.0, 3.0)]).unwrap();
        assert!((tri.area_px2() - 12.0).abs() < 1e-9);
    }

    #[test]
    fn rotating_calipers_matches_brute_force_on_random_point_clouds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..300 {
            let n = rng.random_range(3..40);
            let pts: Vec<PixelPoint> = (0..n).map(|_| p(rng.random_range(0.0..100.0), rng.random_range(0.0..60.0))).collect();
            let r = min_area_rect(&pts).unwrap();
            let brute = brute_min_area(&pts);
            assert!((r.area_px2() - brute).abs() <= 1e-7 * brute.max(1.0), "calipers {} brute {}", r.area_px2(), brute);
            for q in &pts {
                assert!(r.grown(1e-6).contains(q), "point {q:?} outside {r:?}");
            }
        }
    }

    #[test]
    fn corners_start_top_most_and_run_clockwise() {
        let r = OrientedRect::new(p(10.0, 10.0), 4.0, 2.0, 0.0);
        assert_eq!(r.corners_px(), [p(8.0, 9.0), p(12.0, 9.0), p(12.0, 11.0), p(8.0, 11.0)]);
        for deg in [10.0, 45.0, 80.0] {
            let c = OrientedRect::new(p(10.0, 10.0), 6.0, 2.0, f64::to_radians(deg)).corners_px();
            assert!(signed_area_px2(&c) > 0.0);
            assert!(c.iter().all(|q| q.y >= c[0].y - 1e-9));
        }
    }

    #[test]
    fn canonical_angle_swaps_sides_past_90_degrees() {
        let r = OrientedRect::new(p(0.0, 0.0), 10.0, 2.0, f64::to_radians(100.0));
        assert!((r.angle_rad - f64::to_radians(10.0)).abs() < 1e-12);
        assert_eq!((r.width_px, r.height_px), (2.0, 10.0));
        let r = OrientedRect::new(p(0.0, 0.0), 10.0, 2.0, -PI / 2.0);
        assert_eq!((r.angle_rad, r.width_px, r.height_px), (0.0, 2.0, 10.0));
    }

    #[test]
    fn affine_compose_inverse_and_area_scale() {
        let a = PixelAffine::about(p(5.0, 5.0), 0.0, -1.0, 1.0, 0.0);
        let b = PixelAffine::translation(3.0, -2.0);
        let q = p(7.0, 1.0);
        assert!(((b * a).apply(&q) - b.apply(&a.apply(&q))).norm() < 1e-12);
        let inv = (b * a).inverse().unwrap();
        assert!((inv.apply(&(b * a).apply(&q)) - q).norm() < 1e-12);
        assert!(((b * a).area_scale() - 1.0).abs() < 1e-12);
        assert!(PixelAffine::from_parts(1.0, 2.0, 2.0, 4.0, 0.0, 0.0).inverse().is_none());
    }

    #[test]
    fn clipping_a_square_half_outside_halves_its_area() {
        let sq = [p(-2.0, 0.0), p(2.0, 0.0), p(2.0, 4.0), p(-2.0, 4.0)];
        let clipped = clip_to_box(&sq, 0.0, 0.0, 10.0, 10.0);
        assert!((signed_area_px2(&clipped) - 8.0).abs() < 1e-12);
        assert!(clipped.iter().all(|q| q.x >= 0.0));
        assert!(clip_to_box(&sq, 5.0, 5.0, 10.0, 10.0).is_empty());
        let inside = clip_to_box(&sq, -10.0, -10.0, 10.0, 10.0);
        assert!((signed_area_px2(&inside) - 16.0).abs() < 1e-12);
        // a diamond poking out of all four sides
        let diamond = [p(5.0, -2.0), p(12.0, 5.0), p(5.0, 12.0), p(-2.0, 5.0)];
        let c = clip_to_box(&diamond, 0.0, 0.0, 10.0, 10.0);
        assert_eq!(c.len(), 8);
        assert!((signed_area_px2(&c) - (98.0 - 4.0 * 4.0)).abs() < 1e-9);
    }
}
