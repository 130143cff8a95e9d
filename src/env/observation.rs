//! The observation (PAPER.md's 15 floats, optionally one more: the object's
//! speed along the belt) with named fields, its space, and its one
//! conversion to and from the flat vector the learner stores.
use serde::{Deserialize, Serialize};

use super::space::BoxSpace;

/// Length of PAPER.md's flat observation vector.
pub const OBS_DIM: usize = 15;

/// The longest flat observation any layout has.
pub const MAX_OBS_DIM: usize = OBS_DIM + 1;

/// Bound of the reported speed along the belt (m/s): the scene's belt runs
/// at most 1 m/s, and a noisy estimate is clipped here.
pub const SPEED_BOUND_MPS: f32 = 1.0;

/// Which floats the policy gets (`[env] observation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObsLayout {
    /// PAPER.md's 15: joints, gripper, class id, object point, object yaw.
    #[default]
    Paper,
    /// The paper's 15 and the object's speed along the belt as perception
    /// reports it (16): one approach need not serve 0.03 and 0.22 m/s alike.
    Speed,
}

impl ObsLayout {
    /// Floats in the flat vector.
    pub fn dim(self) -> usize {
        match self {
            ObsLayout::Paper => OBS_DIM,
            ObsLayout::Speed => OBS_DIM + 1,
        }
    }

    /// The layout of a flat vector of `dim` floats, if one has it.
    pub fn of_dim(dim: usize) -> Option<ObsLayout> {
        [ObsLayout::Paper, ObsLayout::Speed].into_iter().find(|l| l.dim() == dim)
    }
}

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
    /// The perceived object's speed along the belt (+y, m/s, within
    /// +-`SPEED_BOUND_MPS`); in the flat vector of `ObsLayout::Speed` only.
    pub object_speed_mps: f32,
}

impl Observation {
    /// The flat vector of `layout`, in PAPER.md's order (joints, gripper,
    /// class id, object point, object yaw), then the speed.
    pub fn to_vec(&self, layout: ObsLayout) -> Vec<f32> {
        let mut v = vec![0.0; layout.dim()];
        self.write(&mut v);
        v
    }

    /// Writes the flat vector into `out`, whose length picks the layout.
    pub fn write(&self, out: &mut [f32]) {
        assert!(ObsLayout::of_dim(out.len()).is_some(), "no observation layout has {} floats", out.len());
        out[0..7].copy_from_slice(&self.joints_rad);
        out[7..10].copy_from_slice(&self.gripper_m);
        out[10] = self.class_id;
        out[11..14].copy_from_slice(&self.object_m);
        out[14] = self.object_yaw_rad;
        if let Some(s) = out.get_mut(OBS_DIM) {
            *s = self.object_speed_mps;
        }
    }

    /// The inverse of [`Observation::write`] (the speed 0 in the paper's layout).
    pub fn from_slice(v: &[f32]) -> Observation {
        assert!(ObsLayout::of_dim(v.len()).is_some(), "no observation layout has {} floats", v.len());
        let mut o = Observation {
            class_id: v[10],
            object_yaw_rad: v[14],
            object_speed_mps: v.get(OBS_DIM).copied().unwrap_or(0.0),
            ..Default::default()
        };
        o.joints_rad.copy_from_slice(&v[0..7]);
        o.gripper_m.copy_from_slice(&v[7..10]);
        o.object_m.copy_from_slice(&v[11..14]);
        o
    }

    /// The observation space of `layout`: the joint limits widened by 0.05
    /// rad, a generous workspace box for the points, class ids 0-4, yaw in
    /// [-pi, pi], the speed within +-`SPEED_BOUND_MPS`.
    pub fn space(layout: ObsLayout, joint_low_rad: &[f64; 7], joint_high_rad: &[f64; 7]) -> BoxSpace {
        let joints = |q: &[f64; 7], pad: f32| q.map(|v| v as f32 + pad);
        let point = |xy: f32, z: f32| [xy, xy, z];
        let low = Observation {
            joints_rad: joints(joint_low_rad, -0.05),
            gripper_m: point(-1.5, -0.5),
            class_id: 0.0,
            object_m: point(-1.5, -0.5),
            object_yaw_rad: -std::f32::consts::PI,
            object_speed_mps: -SPEED_BOUND_MPS,
        };
        let high = Observation {
            joints_rad: joints(joint_high_rad, 0.05),
            gripper_m: point(1.5, 1.5),
            class_id: 4.0,
            object_m: point(1.5, 1.5),
            object_yaw_rad: std::f32::consts::PI,
            object_speed_mps: SPEED_BOUND_MPS,
        };
        BoxSpace { low: low.to_vec(layout), high: high.to_vec(layout) }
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
            object_speed_mps: 15.0,
        };
        let v = o.to_vec(ObsLayout::Speed);
        assert_eq!(v.len(), 16);
        assert!(v.iter().enumerate().all(|(k, x)| *x == k as f32), "{v:?}");
        assert_eq!(Observation::from_slice(&v), o);
        // The paper's layout is the first 15 and drops the speed.
        let paper = o.to_vec(ObsLayout::Paper);
        assert_eq!(paper[..], v[..15]);
        assert_eq!(Observation::from_slice(&paper), Observation { object_speed_mps: 0.0, ..o });
        assert_eq!(
            (ObsLayout::of_dim(15), ObsLayout::of_dim(16), ObsLayout::of_dim(14)),
            (Some(ObsLayout::Paper), Some(ObsLayout::Speed), None)
        );
    }

    #[test]
    fn the_space_bounds_points_yaw_and_speed() {
        let s = Observation::space(ObsLayout::Speed, &[-1.0; 7], &[1.0; 7]);
        let (lo, hi) = (Observation::from_slice(&s.low), Observation::from_slice(&s.high));
        assert_eq!((lo.joints_rad[0], hi.joints_rad[6]), (-1.05, 1.05));
        assert_eq!((lo.object_m[2], hi.object_m[2], lo.gripper_m[0]), (-0.5, 1.5, -1.5));
        assert_eq!((lo.class_id, hi.class_id), (0.0, 4.0));
        assert_eq!((lo.object_speed_mps, hi.object_speed_mps), (-1.0, 1.0));
        assert_eq!(Observation::space(ObsLayout::Paper, &[-1.0; 7], &[1.0; 7]).low.len(), 15);
    }
}
