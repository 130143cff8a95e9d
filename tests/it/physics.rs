//! Behaviour of the physics layer and the robot module that the parity
//! goldens do not cover: threads, queries, kinematic bodies, typed errors,
//! kinematics against Bullet, determinism, memory.
use std::path::Path;

use beltgrasp::physics::{BodyKind, ColliderRef, ControlMode, MotorCommand, PhysicsError, RigidBodyDesc, ShapeDesc, World, WorldParams};
use beltgrasp::robot::READY_Q;
use beltgrasp::robot::{jacobian, link_frames, IkParams};
use beltgrasp::robot::{Panda, RobotError, RobotModel};
use beltgrasp::scene::ReferenceScene;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

fn panda() -> Panda {
    Panda::load_default().expect("Panda assets missing: run tools/setup.sh")
}

/// Joint angles after `steps` steps of the reference scene holding a target.
fn run_reference(panda: &Panda, steps: usize) -> Vec<[f64; 7]> {
    let (mut world, mut scene) = ReferenceScene::new_world(panda, &WorldParams::default()).unwrap();
    let target = [0.2, -0.5, 0.1, -2.0, 0.1, 1.8, 0.5];
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        scene.panda.command_arm(&mut world, &target).unwrap();
        world.step().unwrap();
        out.push(scene.panda.arm_q(&world).unwrap());
    }
    out
}

#[test]
fn worlds_step_independently_on_threads_and_match_a_single_thread_run() {
    let panda = panda();
    let reference = run_reference(&panda, 300);
    let results: Vec<Vec<[f64; 7]>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..4).map(|_| s.spawn(|| run_reference(&panda, 300))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for r in results {
        // Same build, same inputs: bit-identical, whatever thread ran it.
        assert_eq!(r, reference);
    }
}

#[test]
fn a_world_can_move_to_another_thread() {
    let panda = panda();
    let (world, scene) = ReferenceScene::new_world(&panda, &WorldParams::default()).unwrap();
    let moved = std::thread::spawn(move || {
        let mut world = world;
        for _ in 0..10 {
            scene.hold_ready(&mut world).unwrap();
            world.step().unwrap();
        }
        world.steps_taken()
    })
    .join()
    .unwrap();
    assert_eq!(moved, 10);
}

#[test]
fn ray_test_hits_the_nearest_body_with_its_normal() {
    let mut world = World::with_defaults().unwrap();
    let s = world.add_shape(&ShapeDesc::Box { half_extents_m: Vector3::new(0.1, 0.1, 0.1) }).unwrap();
    let b = world.add_body(&RigidBodyDesc::new(s, BodyKind::Static, 0.0, Isometry3::translation(0.0, 0.0, 0.5))).unwrap();
    let hit = world.ray_test(Point3::new(0.0, 0.0, 2.0), Point3::new(0.0, 0.0, 0.0)).unwrap().expect("hit");
    assert_eq!(hit.collider, ColliderRef::Body(b));
    // Top face at z = 0.6: 1.4 m of the 2 m ray.
    assert!((hit.position.z - 0.6).abs() < 1e-9, "{:?}", hit.position);
    assert!((hit.fraction - 0.7).abs() < 1e-9);
    assert!((hit.normal - Vector3::z()).norm() < 1e-9);
    assert!(world.ray_test(Point3::new(1.0, 0.0, 2.0), Point3::new(1.0, 0.0, 0.0)).unwrap().is_none());
}

#[test]
fn closest_points_report_the_gap_between_separated_bodies() {
    let mut world = World::with_defaults().unwrap();
    let s = world.add_shape(&ShapeDesc::Sphere { radius_m: 0.05 }).unwrap();
    let a = world.add_body(&RigidBodyDesc::new(s, BodyKind::Static, 0.0, Isometry3::translation(0.0, 0.0, 0.0))).unwrap();
    let b = world.add_body(&RigidBodyDesc::new(s, BodyKind::Static, 0.0, Isometry3::translation(0.3, 0.0, 0.0))).unwrap();
    let pts = world.closest_points(ColliderRef::Body(a), ColliderRef::Body(b), 0.5).unwrap();
    assert!(!pts.is_empty());
    // Centres 0.3 m apart, radii 0.05: a 0.2 m gap (margins are inside the radius).
    assert!((pts[0].distance_m - 0.2).abs() < 1e-6, "{}", pts[0].distance_m);
    assert!(pts[0].position_on_a.x > pts[0].position_on_b.x - 0.2 - 1e-6);
    assert!(world.closest_points(ColliderRef::Body(a), ColliderRef::Body(b), 0.1).unwrap().is_empty());
}

#[test]
fn kinematic_body_moves_where_it_is_put_and_pushes_a_dynamic_one() {
    let mut world = World::with_defaults().unwrap();
    world.set_gravity(Vector3::zeros()).unwrap();
    let s = world.add_shape(&ShapeDesc::Box { half_extents_m: Vector3::repeat(0.05) }).unwrap();
    let pusher = world.add_body(&RigidBodyDesc::new(s, BodyKind::Kinematic, 0.0, Isometry3::translation(-0.2, 0.0, 0.0))).unwrap();
    let free = world.add_body(&RigidBodyDesc::new(s, BodyKind::Dynamic, 0.5, Isometry3::translation(0.0, 0.0, 0.0))).unwrap();
    for k in 1..=240 {
        let x = -0.2 + 0.5 * k as f64 / 240.0;
        world.set_body_pose(pusher, &Isometry3::translation(x, 0.0, 0.0)).unwrap();
        world.step().unwrap();
    }
    let p = world.body_pose(pusher).unwrap().translation.x;
    assert!((p - 0.3).abs() < 1e-12, "kinematic body at {p}");
    let (mass, _) = world.body_mass_inertia(pusher).unwrap();
    assert_eq!(mass, 0.0);
    // The free box ends ahead of the pusher (it was pushed, not passed through).
    let q = world.body_pose(free).unwrap().translation.x;
    assert!(q > p + 0.09, "free box at {q}, pusher at {p}");
}

#[test]
fn removed_bodies_leave_the_world_and_their_handles_fail() {
    let mut world = World::with_defaults().unwrap();
    let s = world.add_shape(&ShapeDesc::Sphere { radius_m: 0.05 }).unwrap();
    let b = world.add_body(&RigidBodyDesc::new(s, BodyKind::Dynamic, 1.0, Isometry3::identity())).unwrap();
    world.remove_body(b).unwrap();
    world.step().unwrap();
    assert!(matches!(world.body_pose(b), Err(PhysicsError::NotFound { .. })));
    assert!(matches!(world.remove_body(b), Err(PhysicsError::NotFound { .. })));
}

#[test]
fn bad_physics_arguments_are_typed_errors_not_crashes() {
    let mut world = World::with_defaults().unwrap();
    assert!(matches!(
        world.add_shape(&ShapeDesc::Box { half_extents_m: Vector3::new(0.1, -0.1, 0.1) }),
        Err(PhysicsError::InvalidArgument { .. })
    ));
    assert!(world.add_shape(&ShapeDesc::ConvexHull { points_m: vec![Point3::origin(); 2] }).is_err());
    let s = world.add_shape(&ShapeDesc::Sphere { radius_m: 0.1 }).unwrap();
    let negative = RigidBodyDesc::new(s, BodyKind::Dynamic, -1.0, Isometry3::identity());
    assert!(matches!(world.add_body(&negative), Err(PhysicsError::Invalid { field: "mass_kg", .. })));
    let p = world.add_shape(&ShapeDesc::Plane { normal: Vector3::z(), constant_m: 0.0 }).unwrap();
    assert!(world.add_body(&RigidBodyDesc::new(p, BodyKind::Dynamic, 1.0, Isometry3::identity())).is_err());
    let bad = WorldParams { dt_s: -1.0, ..WorldParams::default() };
    assert!(matches!(World::new(&bad), Err(PhysicsError::Invalid { field: "dt_s", .. })));
    let panda = panda();
    let inst = panda.spawn(&mut world, Isometry3::identity()).unwrap();
    // Link 7 (panda_joint8) is fixed: it has no motor.
    let cmd = MotorCommand {
        mode: ControlMode::Position,
        links: &[7],
        target_q: Some(&[0.0]),
        target_qd: None,
        kp: None,
        kd: None,
        max_force: &[1.0],
    };
    let err = world.motor_control(inst.spawned.handle, &cmd).unwrap_err();
    assert!(matches!(err, PhysicsError::NotFound { .. }), "{err}");
    assert!(err.to_string().contains("link 7"), "{err}");
}

#[test]
fn velocity_control_drives_a_joint_at_the_commanded_speed() {
    let panda = panda();
    let mut world = World::with_defaults().unwrap();
    let inst = panda.spawn(&mut world, Isometry3::identity()).unwrap();
    world.set_gravity(Vector3::zeros()).unwrap();
    let cmd = MotorCommand {
        mode: ControlMode::Velocity,
        links: &[0],
        target_q: None,
        target_qd: Some(&[0.5]),
        kp: None,
        kd: Some(&[1.0]),
        max_force: &[87.0],
    };
    world.motor_control(inst.spawned.handle, &cmd).unwrap();
    for _ in 0..120 {
        world.step().unwrap();
    }
    let mut qd = vec![0.0; 12];
    world.joint_velocities(inst.spawned.handle, &mut qd).unwrap();
    assert!((qd[0] - 0.5).abs() < 1e-3, "joint 1 at {} rad/s", qd[0]);
}

#[test]
fn forward_kinematics_matches_bullet_link_frames() {
    let panda = panda();
    let mut world = World::with_defaults().unwrap();
    let base = Isometry3::new(Vector3::new(0.1, -0.2, 0.05), Vector3::new(0.0, 0.0, 0.3));
    let mut inst = panda.spawn(&mut world, base).unwrap();
    let configs = [READY_Q, [0.5, 0.3, -0.4, -1.5, 0.7, 2.0, -0.3], [-1.2, -1.0, 1.5, -2.5, -1.0, 0.5, 2.0]];
    for arm in configs {
        inst.reset(&mut world, &arm, 0.02).unwrap();
        let ours = link_frames(&panda.model, &base, &panda.full_q(&arm, 0.02));
        let bullet = inst.link_frames(&world).unwrap();
        for (i, (a, b)) in ours.iter().zip(&bullet).enumerate() {
            let dp = (a.translation.vector - b.translation.vector).norm();
            let dr = a.rotation.angle_to(&b.rotation);
            assert!(dp < 1e-12 && dr < 1e-12, "link {} ({}): {dp} m, {dr} rad", i, panda.model.links[i].name);
        }
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    let panda = panda();
    let base = Isometry3::identity();
    let arm = [0.3, -0.4, 0.2, -2.0, 0.3, 1.7, 0.6];
    let q = panda.full_q(&arm, 0.04);
    let frames = link_frames(&panda.model, &base, &q);
    let point = Point3::new(0.01, 0.02, 0.03);
    let jac = jacobian(&panda.model, &frames, panda.grasp_link, &point, &panda.arm);
    let h = 1e-7;
    for (c, &j) in panda.arm.iter().enumerate() {
        let mut qp = q.clone();
        qp[j] += h;
        let fp = link_frames(&panda.model, &base, &qp);
        let dp = (fp[panda.grasp_link] * point - frames[panda.grasp_link] * point) / h;
        let dr = (fp[panda.grasp_link].rotation * frames[panda.grasp_link].rotation.inverse()).scaled_axis() / h;
        for r in 0..3 {
            assert!((jac[(r, c)] - dp[r]).abs() < 1e-5, "linear row {r} joint {c}");
            assert!((jac[(r + 3, c)] - dr[r]).abs() < 1e-5, "angular row {r} joint {c}");
        }
    }
}

#[test]
fn ik_reaches_points_over_the_belt_and_bullet_agrees() {
    let panda = panda();
    let base = Isometry3::identity();
    let down = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    let mut world = World::with_defaults().unwrap();
    let mut inst = panda.spawn(&mut world, base).unwrap();
    for target in [Point3::new(0.45, 0.0, 0.20), Point3::new(0.55, 0.15, 0.15), Point3::new(0.40, -0.2, 0.30)] {
        let sol = panda.solve_grasp_ik(&base, &READY_Q, target, Some(down), &IkParams::default());
        assert!(sol.converged, "{target:?}: {} m after {} iterations", sol.position_error_m, sol.iterations);
        let arm: [f64; 7] = std::array::from_fn(|k| sol.q[panda.arm[k]]);
        for (k, &j) in panda.arm.iter().enumerate() {
            let joint = &panda.model.joints[j];
            assert!(arm[k] >= joint.lower && arm[k] <= joint.upper);
        }
        inst.reset(&mut world, &arm, 0.04).unwrap();
        let grasp = inst.link_frames(&world).unwrap()[panda.grasp_link];
        assert!((grasp.translation.vector - target.coords).norm() < 1e-4);
        assert!(grasp.rotation.angle_to(&down) < 1e-3);
    }
}

#[test]
fn missing_or_malformed_robot_files_are_typed_errors_naming_the_file() {
    let err = Panda::load("/nonexistent/panda.urdf").unwrap_err();
    assert!(matches!(err, RobotError::Read { .. }));
    assert!(err.to_string().contains("/nonexistent/panda.urdf"));

    let dir = std::env::temp_dir().join(format!("beltgrasp-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad_mesh = dir.join("bad_mesh.urdf");
    std::fs::write(dir.join("broken.obj"), "v 0 0 0\nv 1 0 0\nf 1 2 7\n").unwrap();
    std::fs::write(
        &bad_mesh,
        r#"<robot name="r"><link name="a"><collision><geometry><mesh filename="broken.obj"/></geometry></collision></link></robot>"#,
    )
    .unwrap();
    let err = RobotModel::load(&bad_mesh).unwrap_err();
    assert!(matches!(err, RobotError::Mesh { .. }), "{err}");
    assert!(err.to_string().contains("broken.obj"), "{err}");

    // A valid robot that is not a Panda: the missing joint is named.
    let not_panda = dir.join("not_panda.urdf");
    std::fs::write(&not_panda, r#"<robot name="r"><link name="a"/></robot>"#).unwrap();
    let err = Panda::load(&not_panda).unwrap_err();
    assert!(matches!(err, RobotError::UnknownName { kind: "joint", .. }), "{err}");
    assert!(err.to_string().contains("panda_joint1"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
    assert!(Path::new("/nonexistent").metadata().is_err());
}

/// Three boxes on a chain, each overlapping its parent and its grandparent.
const OVERLAPPING_CHAIN: &str = r#"<robot name="chain">
  <link name="l0"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <collision><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
  <link name="l1"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <collision><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
  <link name="l2"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <collision><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="l0"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.05"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
</robot>"#;

fn self_contacts(self_collision: bool) -> Vec<(i32, i32)> {
    let model = RobotModel::from_str(Path::new("chain.urdf"), OVERLAPPING_CHAIN).unwrap();
    let mut world = World::with_defaults().unwrap();
    world.set_gravity(Vector3::zeros()).unwrap();
    let opts = beltgrasp::robot::SpawnOptions { base_pose: Isometry3::identity(), fixed_base: true, self_collision };
    let r = model.spawn(&mut world, &opts).unwrap();
    world.step().unwrap();
    let mut contacts = Vec::new();
    world.contacts(&mut contacts).unwrap();
    let mut pairs: Vec<(i32, i32)> = contacts
        .iter()
        .filter_map(|c| match (c.a, c.b) {
            (ColliderRef::Link(a, la), ColliderRef::Link(b, lb)) if a == r.handle && b == r.handle => Some((la.min(lb), la.max(lb))),
            _ => None,
        })
        .collect();
    pairs.sort();
    pairs.dedup();
    pairs
}

#[test]
fn links_of_one_robot_never_collide_unless_self_collision_is_asked() {
    // PyBullet's default (no URDF_USE_SELF_COLLISION): no pair at all.
    assert!(self_contacts(false).is_empty());
    // With self-collision, parent-child pairs stay excluded: only base (-1) vs link 1.
    assert_eq!(self_contacts(true), vec![(-1, 1)]);
}

/// The arm's joint angles every 0.1 s over 1 s, holding a target from the ready pose.
fn response_per_second(panda: &Panda, params: &WorldParams) -> Vec<[f64; 7]> {
    let (mut world, mut scene) = ReferenceScene::new_world(panda, params).unwrap();
    let target = [0.4, -0.3, 0.2, -1.8, 0.2, 2.0, 0.3];
    let steps = (1.0 / params.dt_s).round() as usize;
    let every = steps / 10;
    let mut out = Vec::new();
    for k in 1..=steps {
        scene.panda.command_arm(&mut world, &target).unwrap();
        world.step().unwrap();
        if k % every == 0 {
            out.push(scene.panda.arm_q(&world).unwrap());
        }
    }
    out
}

#[test]
fn gains_rescaled_to_a_longer_step_keep_the_arms_response_per_second() {
    let panda = panda();
    let parity = WorldParams::default();
    // Unset, or set to the world's own step, the gain is PyBullet's bit for bit.
    assert_eq!(parity.position_gain(0.1), 0.1);
    assert_eq!(WorldParams { motor_gain_dt_s: Some(parity.dt_s), ..parity.clone() }.position_gain(0.1), 0.1);
    let unscaled = WorldParams { dt_s: 1.0 / 120.0, ..parity.clone() };
    let scaled = WorldParams { motor_gain_dt_s: Some(parity.dt_s), ..unscaled.clone() };
    // Two steps of 0.1 leave 0.81 of the error: one step of 0.19 does.
    assert!((scaled.position_gain(0.1) - 0.19).abs() < 1e-12);
    let reference = response_per_second(&panda, &parity);
    let gap = |run: &[[f64; 7]]| -> f64 {
        run.iter().zip(&reference).flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs())).fold(0.0, f64::max)
    };
    let (gap_unscaled, gap_scaled) = (gap(&response_per_second(&panda, &unscaled)), gap(&response_per_second(&panda, &scaled)));
    eprintln!("largest joint gap to the 1/240 s arm over 1 s: unscaled {gap_unscaled:.4} rad, scaled {gap_scaled:.4} rad");
    assert!(gap_scaled < 0.3 * gap_unscaled, "unscaled {gap_unscaled} rad, scaled {gap_scaled} rad");
    assert!(WorldParams { motor_gain_dt_s: Some(0.0), ..parity }.validate().is_err());
}
