//! Forward kinematics, geometric Jacobians and damped-least-squares inverse
//! kinematics over a [`RobotModel`]'s joint tree, in nalgebra. Pure
//! functions: no world, no Bullet. Checked against Bullet's link poses in
//! the tests.
use nalgebra::{DMatrix, DVector, Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

use super::model::{JointType, RobotModel};

/// URDF link frames of every link (index 0 = root) for joint positions `q`
/// (one value per joint, ignored for fixed joints), with the root at `base`.
pub fn link_frames(model: &RobotModel, base: &Isometry3<f64>, q: &[f64]) -> Vec<Isometry3<f64>> {
    assert_eq!(q.len(), model.joints.len(), "one joint position per joint");
    let mut frames = Vec::with_capacity(model.links.len());
    frames.push(*base);
    for (j, joint) in model.joints.iter().enumerate() {
        // Links are in pre-order, so the parent's frame is already known.
        let parent = frames[joint.parent];
        let motion = joint_motion(joint.kind, &joint.axis, q[j]);
        frames.push(parent * joint.origin * motion);
    }
    frames
}

fn joint_motion(kind: JointType, axis: &Vector3<f64>, q: f64) -> Isometry3<f64> {
    match kind {
        JointType::Revolute | JointType::Continuous => {
            Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&Unit::new_normalize(*axis), q))
        }
        JointType::Prismatic => Isometry3::translation(axis.x * q, axis.y * q, axis.z * q),
        JointType::Fixed => Isometry3::identity(),
    }
}

/// Joints on the path from the root to `link`, root first.
pub fn chain_to(model: &RobotModel, link: usize) -> Vec<usize> {
    let mut chain = Vec::new();
    let mut l = link;
    while l > 0 {
        let j = l - 1;
        chain.push(j);
        l = model.joints[j].parent;
    }
    chain.reverse();
    chain
}

/// The 6 x n geometric Jacobian (rows: linear xyz, angular xyz, world frame)
/// of the point `point_in_link` of `link`, with respect to `columns` (joint
/// indices). Joints not on the link's chain give zero columns.
pub fn jacobian(
    model: &RobotModel,
    frames: &[Isometry3<f64>],
    link: usize,
    point_in_link: &Point3<f64>,
    columns: &[usize],
) -> DMatrix<f64> {
    let p = frames[link] * point_in_link;
    let chain = chain_to(model, link);
    let mut jac = DMatrix::zeros(6, columns.len());
    for (c, &j) in columns.iter().enumerate() {
        if !chain.contains(&j) {
            continue;
        }
        let joint = &model.joints[j];
        // The joint frame is the parent's frame times the joint origin.
        let joint_frame = frames[joint.parent] * joint.origin;
        let axis = joint_frame.rotation * joint.axis.normalize();
        match joint.kind {
            JointType::Revolute | JointType::Continuous => {
                let lin = axis.cross(&(p - Point3::from(joint_frame.translation.vector)));
                jac.fixed_view_mut::<3, 1>(0, c).copy_from(&lin);
                jac.fixed_view_mut::<3, 1>(3, c).copy_from(&axis);
            }
            JointType::Prismatic => jac.fixed_view_mut::<3, 1>(0, c).copy_from(&axis),
            JointType::Fixed => {}
        }
    }
    jac
}

/// Settings of the damped-least-squares solver.
#[derive(Debug, Clone, Copy)]
pub struct IkParams {
    /// Damping lambda (default 0.05).
    pub damping: f64,
    /// Iteration cap (default 200).
    pub max_iterations: usize,
    /// Position tolerance in m (default 1e-5).
    pub position_tolerance_m: f64,
    /// Orientation tolerance in rad (default 1e-4).
    pub orientation_tolerance_rad: f64,
    /// Largest joint change per iteration in rad (default 0.2).
    pub max_step_rad: f64,
}

impl Default for IkParams {
    fn default() -> Self {
        IkParams { damping: 0.05, max_iterations: 200, position_tolerance_m: 1e-5, orientation_tolerance_rad: 1e-4, max_step_rad: 0.2 }
    }
}

/// What the IK is asked to reach with a point of a link.
#[derive(Debug, Clone, Copy)]
pub struct IkTarget {
    pub link: usize,
    /// The point of the link (in its URDF frame) that must reach `position`.
    pub point_in_link: Point3<f64>,
    pub position: Point3<f64>,
    /// Desired link orientation in the world; `None`: position only.
    pub orientation: Option<UnitQuaternion<f64>>,
}

/// The solver's answer.
#[derive(Debug, Clone)]
pub struct IkSolution {
    /// Joint positions for every joint (the input with `active` joints solved).
    pub q: Vec<f64>,
    pub position_error_m: f64,
    pub orientation_error_rad: f64,
    pub iterations: usize,
    pub converged: bool,
}

/// Damped least squares: `dq = J^T (J J^T + lambda^2 I)^-1 e`, joints clamped
/// to their limits. `active` names the joints the solver may move.
pub fn solve_ik(
    model: &RobotModel,
    base: &Isometry3<f64>,
    q_start: &[f64],
    active: &[usize],
    target: &IkTarget,
    params: &IkParams,
) -> IkSolution {
    let mut q = q_start.to_vec();
    let rows = if target.orientation.is_some() { 6 } else { 3 };
    let mut iterations = 0;
    loop {
        let frames = link_frames(model, base, &q);
        let tip = frames[target.link];
        let e_pos = target.position - tip * target.point_in_link;
        let e_rot = target.orientation.map(|r| (r * tip.rotation.inverse()).scaled_axis()).unwrap_or_else(Vector3::zeros);
        let pos_err = e_pos.norm();
        let rot_err = e_rot.norm();
        let done = pos_err < params.position_tolerance_m && (target.orientation.is_none() || rot_err < params.orientation_tolerance_rad);
        if done || iterations >= params.max_iterations {
            return IkSolution { q, position_error_m: pos_err, orientation_error_rad: rot_err, iterations, converged: done };
        }
        let full = jacobian(model, &frames, target.link, &target.point_in_link, active);
        let jac = full.rows(0, rows).into_owned();
        let mut e = DVector::zeros(rows);
        e.fixed_rows_mut::<3>(0).copy_from(&e_pos);
        if rows == 6 {
            e.fixed_rows_mut::<3>(3).copy_from(&e_rot);
        }
        let jjt = &jac * jac.transpose() + DMatrix::identity(rows, rows) * params.damping.powi(2);
        let Some(solved) = jjt.lu().solve(&e) else {
            return IkSolution { q, position_error_m: pos_err, orientation_error_rad: rot_err, iterations, converged: false };
        };
        let mut dq = jac.transpose() * solved;
        let largest = dq.amax();
        if largest > params.max_step_rad {
            dq *= params.max_step_rad / largest;
        }
        for (c, &j) in active.iter().enumerate() {
            let joint = &model.joints[j];
            let mut v = q[j] + dq[c];
            if joint.has_limits() {
                v = v.clamp(joint.lower, joint.upper);
            }
            q[j] = v;
        }
        iterations += 1;
    }
}
