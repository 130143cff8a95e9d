//! The observation (PAPER.md's 15 floats) with named fields, its space, and
//! its one conversion to and from the flat vector the learner stores.
use super::grasp_env::BoxSpace;

/// Length of the flat observation vector.
pub const OBS_DIM: usize = 15;

/// What the policy sees each step. The object's fields are what perception
/// reports (the truth only under the oracle).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Observation {
    /// The 7 measured arm joint angles (rad).
    pub joints_rad: [f32; 7],
    /// The gripper's grasp target, robot frame (m).
    pub gripper_m: [f32; 3],
    /// The perceived object's class id (0-4, `ObjectKind::class_id`).
    pub class_id: f32,
    /// The perceived object's grasp point, robot frame (m).
    pub object_m: [f32; 3],
    /// The perceived object's yaw about z (rad, in [-pi, pi)).
    pub object_yaw_rad: f32,
}

impl Observation {
    /// The flat vector, in PAPER.md's order: joints, gripper, class id,
    /// object point, object yaw.
    pub fn to_array(&self) -> [f32; OBS_DIM] {
        let mut v = [0.0f32; OBS_DIM];
        v[0..7].copy_from_slice(&self.joints_rad);
        v[7..10].copy_from_slice(&self.gripper_m);
        v[10] = self.class_id;
        v[11..14].copy_from_slice(&self.object_m);
        v[14] = self.object_yaw_rad;
        v
    }

    /// The inverse of [`Observation::to_array`].
    pub fn from_array(v: &[f32; OBS_DIM]) -> Observation {
        let mut o = Observation { class_id: v[10], object_yaw_rad: v[14], ..Default::default() };
        o.joints_rad.copy_from_slice(&v[0..7]);
        o.gripper_m.copy_from_slice(&v[7..10]);
        o.object_m.copy_from_slice(&v[11..14]);
        o
    }

    /// The observation space: the joint limits widened by 0.05 rad, a
    /// generous workspace box for the points, class ids 0-4, yaw in [-pi, pi].
    pub fn space(joint_low_rad: &[f64; 7], joint_high_rad: &[f64; 7]) -> BoxSpace {
        let joints = |q: &[f64; 7], pad: f32| q.map(|v| v as f32 + pad);
        let point = |xy: f32, z: f32| [xy, xy, z];
        let low = Observation {
            joints_rad: joints(joint_low_rad, -0.05),
            gripper_m: point(-1.5, -0.5),
            class_id: 0.0,
            object_m: point(-1.5, -0.5),
            object_yaw_rad: -std::f32::consts::PI,
        };
        let high = Observation {
            joints_rad: joints(joint_high_rad, 0.05),
            gripper_m: point(1.5, 1.5),
            class_id: 4.0,
            object_m: point(1.5, 1.5),
            object_yaw_rad: std::f32::consts::PI,
        };
        BoxSpace { low: low.to_array().to_vec(), high: high.to_array().to_vec() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flat_vector_keeps_the_papers_order_and_round_trips() {
        let o = Observation {
            joints_rad: [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            gripper_m: [7.0, 8.0, 9.0],
            class_id: 10.0,
            object_m: [11.0, 12.0, 13.0],
            object_yaw_rad: 14.0,
        };
        let v = o.to_array();
        assert!(v.iter().enumerate().all(|(k, x)| *x == k as f32), "{v:?}");
        assert_eq!(Observation::from_array(&v), o);
    }

    #[test]
    fn the_space_bounds_points_and_yaw() {
        let s = Observation::space(&[-1.0; 7], &[1.0; 7]);
        let (lo, hi) =
            (Observation::from_array(&s.low.clone().try_into().unwrap()), Observation::from_array(&s.high.clone().try_into().unwrap()));
        assert_eq!((lo.joints_rad[0], hi.joints_rad[6]), (-1.05, 1.05));
        assert_eq!((lo.object_m[2], hi.object_m[2], lo.gripper_m[0]), (-0.5, 1.5, -1.5));
        assert_eq!((lo.class_id, hi.class_id), (0.0, 4.0));
    }
}
