//! Eye-to-hand calibration: the camera's pose in the robot frame from pairs
//! of one marker's position seen by the camera (camera frame) and known from
//! the arm's forward kinematics (robot frame), by the least-squares rigid
//! fit of Kabsch (SVD of the cross-covariance, reflection excluded).
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A rigid transform fitted to point pairs, with its residuals.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidFit {
    /// Maps the first point set onto the second: `b ~ transform * a`.
    pub transform: Isometry3<f64>,
    /// RMS of |transform * a - b| over the pairs (m).
    pub rms_m: f64,
    pub max_m: f64,
    pub pairs: usize,
}

/// The rigid transform T minimising sum |T a_i - b_i|^2 (at least 3
/// non-collinear pairs; None otherwise).
pub fn kabsch(a: &[Point3<f64>], b: &[Point3<f64>]) -> Option<RigidFit> {
    if a.len() != b.len() || a.len() < 3 {
        return None;
    }
    let n = a.len() as f64;
    let ca = a.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let cb = b.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let mut h = Matrix3::zeros();
    for (p, q) in a.iter().zip(b) {
        h += (p.coords - ca) * (q.coords - cb).transpose();
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    // Second-smallest singular value ~0: the points are collinear.
    let mut s = svd.singular_values.as_slice().to_vec();
    s.sort_by(|x, y| y.total_cmp(x));
    if s[1] <= 1e-12 * s[0].max(1e-300) {
        return None;
    }
    let d = (v_t.transpose() * u.transpose()).determinant().signum();
    let r = v_t.transpose() * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = cb - rot * ca;
    let transform = Isometry3::from_parts(Translation3::from(t), rot);
    let errs: Vec<f64> = a.iter().zip(b).map(|(p, q)| (transform * p - q).norm()).collect();
    let rms_m = (errs.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let max_m = errs.iter().copied().fold(0.0, f64::max);
    Some(RigidFit { transform, rms_m, max_m, pairs: a.len() })
}

/// Translation (m) and rotation (deg) between two poses.
pub fn pose_error(estimate: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    let d = truth.inverse() * estimate;
    ((estimate.translation.vector - truth.translation.vector).norm(), d.rotation.angle().to_degrees())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kabsch_recovers_a_known_transform_exactly() {
        let t = Isometry3::new(Vector3::new(1.6, 0.0, 1.55), Vector3::new(0.3, -2.0, 0.5));
        let a: Vec<Point3<f64>> = (0..10).map(|k| Point3::new((k as f64 * 0.37).sin(), (k as f64 * 0.61).cos(), 0.1 * k as f64)).collect();
        let b: Vec<Point3<f64>> = a.iter().map(|p| t * p).collect();
        let fit = kabsch(&a, &b).expect("fit");
        let (dt, dr) = pose_error(&fit.transform, &t);
        assert!(dt < 1e-12 && dr < 1e-9 && fit.rms_m < 1e-12, "{dt} {dr} {}", fit.rms_m);
    }

    #[test]
    fn collinear_or_too_few_points_are_refused() {
        let a: Vec<Point3<f64>> = (0..5).map(|k| Point3::new(k as f64, 0.0, 0.0)).collect();
        assert!(kabsch(&a, &a).is_none());
        assert!(kabsch(&a[..2], &a[..2]).is_none());
    }
}
