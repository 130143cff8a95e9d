//! Collision classification for the task's reward: which contacts of the arm
//! count as a collision. Pure: it reads contacts and roles, nothing else.
//!
//! Rules (PAPER.md Eq. 14, "any collision ends the episode"): the arm or the
//! hand touching the belt, the table, a bin or anything else is a collision;
//! touching the object is a collision unless it is the hand or a finger while
//! the gripper is in the pre-grasp zone or grasping. Only touching points
//! count (distance <= 0): Bullet also keeps points up to 2 cm apart.
use serde::Serialize;

use crate::physics::Contact;

/// What a collider is in the task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Table,
    Belt,
    Bin,
    Object,
    /// A link of the robot (Bullet link index, -1 = base).
    Robot(i32),
    Other,
}

/// The kind of a collision, reported in the environment's `info`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CollisionKind {
    Belt,
    Table,
    Bin,
    /// The object touched outside the pre-grasp zone, or by an arm link.
    Object,
    Other,
}

/// A collision: its kind and the robot link involved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Collision {
    pub kind: CollisionKind,
    pub link: i32,
}

/// Links allowed to touch the object in the zone: the hand and the fingers
/// (Bullet link indices of the Panda: 8 hand, 9 and 10 fingers).
pub const GRIPPER_LINKS: [i32; 3] = [8, 9, 10];

/// The first collision among `contacts`, or `None`.
/// `object_contact_allowed`: the gripper is in the pre-grasp zone or grasping.
pub fn classify(
    contacts: &[Contact],
    role_of: impl Fn(crate::physics::ColliderRef) -> Role,
    object_contact_allowed: bool,
) -> Option<Collision> {
    for c in contacts {
        if c.distance_m > 0.0 {
            continue;
        }
        let (ra, rb) = (role_of(c.a), role_of(c.b));
        let (link, other) = match (ra, rb) {
            (Role::Robot(l), o) | (o, Role::Robot(l)) => (l, o),
            _ => continue,
        };
        let kind = match other {
            Role::Belt => CollisionKind::Belt,
            Role::Table => CollisionKind::Table,
            Role::Bin => CollisionKind::Bin,
            Role::Object if object_contact_allowed && GRIPPER_LINKS.contains(&link) => continue,
            Role::Object => CollisionKind::Object,
            Role::Robot(_) => continue,
            Role::Other => CollisionKind::Other,
        };
        return Some(Collision { kind, link });
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::{BodyHandle, ColliderRef, MultiBodyHandle};
    use nalgebra::{Point3, Vector3};

    fn contact(a: ColliderRef, b: ColliderRef, distance_m: f64) -> Contact {
        Contact {
            a,
            b,
            position_on_a: Point3::origin(),
            position_on_b: Point3::origin(),
            normal_on_b: Vector3::z(),
            distance_m,
            normal_force_n: 1.0,
            friction1_n: 0.0,
            friction_dir1: Vector3::x(),
            friction2_n: 0.0,
            friction_dir2: Vector3::y(),
        }
    }

    #[test]
    fn gripper_may_touch_the_object_only_in_the_zone() {
        // Handles are only compared, so any value does for the test.
        let robot = |l| ColliderRef::Link(test_mb(), l);
        let object = ColliderRef::Body(test_body(1));
        let belt = ColliderRef::Body(test_body(2));
        let role = |c: ColliderRef| match c {
            ColliderRef::Link(_, l) => Role::Robot(l),
            c if c == object => Role::Object,
            c if c == belt => Role::Belt,
            _ => Role::Other,
        };
        let finger_on_object = [contact(robot(9), object, -0.001)];
        assert_eq!(classify(&finger_on_object, role, true), None);
        assert_eq!(classify(&finger_on_object, role, false).unwrap().kind, CollisionKind::Object);
        let arm_on_object = [contact(object, robot(5), -0.001)];
        assert_eq!(classify(&arm_on_object, role, true), Some(Collision { kind: CollisionKind::Object, link: 5 }));
        let finger_on_belt = [contact(robot(10), belt, -0.0001)];
        assert_eq!(classify(&finger_on_belt, role, true).unwrap().kind, CollisionKind::Belt);
        // A manifold point 5 mm apart is not a touch.
        assert_eq!(classify(&[contact(robot(10), belt, 0.005)], role, false), None);
    }

    fn test_mb() -> MultiBodyHandle {
        MultiBodyHandle::for_tests(0)
    }

    fn test_body(i: i32) -> BodyHandle {
        BodyHandle::for_tests(i)
    }
}
