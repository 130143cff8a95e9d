//! Conversions between nalgebra poses and the shim's `[x y z qx qy qz qw]`.
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

/// Pose as the shim's seven doubles (translation, then quaternion xyzw).
pub fn pose_to_raw(pose: &Isometry3<f64>) -> [f64; 7] {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
}

/// Pose from the shim's seven doubles.
pub fn pose_from_raw(raw: &[f64]) -> Isometry3<f64> {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(raw[6], raw[3], raw[4], raw[5]));
    Isometry3::from_parts(Translation3::new(raw[0], raw[1], raw[2]), q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn raw_pose_round_trips() {
        let p = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.3, 0.2, -0.1));
        let back = pose_from_raw(&pose_to_raw(&p));
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-15);
        assert!(back.rotation.angle_to(&p.rotation) < 1e-12);
    }
}
