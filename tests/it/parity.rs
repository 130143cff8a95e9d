//! Parity with PyBullet 3.2.7: the scenes of tools/reference/record_golden.py run
//! through beltgrasp and compared with the trajectories PyBullet itself
//! recorded in tests/golden/. Regenerate the goldens with that script; never
//! edit them by hand.
use std::path::Path;

use beltgrasp::physics::{BodyHandle, BodyKind, ColliderRef, Contact, RigidBodyDesc, ShapeDesc, World};
use beltgrasp::robot::FINGERS_OPEN_M;
use beltgrasp::robot::{Panda, PandaInstance};
use nalgebra::{Isometry3, Vector3};
use serde_json::Value;

fn golden(name: &str) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).expect("golden is JSON")
}

fn panda() -> Panda {
    Panda::load_default().expect("Panda assets missing: run tools/setup.sh")
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("number")
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(f).collect()
}

fn v3(v: &Value) -> Vector3<f64> {
    let a = vec_of(v);
    Vector3::new(a[0], a[1], a[2])
}

fn plane(world: &mut World) -> BodyHandle {
    let s = world.add_shape(&ShapeDesc::Plane { normal: Vector3::z(), constant_m: 0.0 }).unwrap();
    world.add_body(&RigidBodyDesc::new(s, BodyKind::Static, 0.0, Isometry3::identity())).unwrap()
}

fn static_box(world: &mut World, half: Vector3<f64>, center: Vector3<f64>) -> BodyHandle {
    let s = world.add_shape(&ShapeDesc::Box { half_extents_m: half }).unwrap();
    world.add_body(&RigidBodyDesc::new(s, BodyKind::Static, 0.0, Isometry3::translation(center.x, center.y, center.z))).unwrap()
}

fn can(world: &mut World, center: Vector3<f64>) -> BodyHandle {
    let s = world.add_shape(&ShapeDesc::CylinderZ { radius_m: 0.0225, height_m: 0.107 }).unwrap();
    world.add_body(&RigidBodyDesc::new(s, BodyKind::Dynamic, 0.3, Isometry3::translation(center.x, center.y, center.z))).unwrap()
}

fn belt(world: &mut World) -> BodyHandle {
    static_box(world, Vector3::new(0.2, 1.0, 0.05), Vector3::new(0.5, 0.0, 0.05))
}

fn rms(errors: &[f64]) -> f64 {
    (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt()
}

fn arm_targets(g: &Value, key: &str) -> Vec<[f64; 7]> {
    g[key]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            let v = vec_of(t);
            std::array::from_fn(|i| v[i])
        })
        .collect()
}

fn control(world: &mut World, p: &PandaInstance, arm: &[f64; 7], finger: f64) {
    p.command_arm(world, arm).unwrap();
    p.command_fingers(world, finger, 20.0).unwrap();
}

#[test]
fn box_dropped_on_plane_falls_and_rests_like_pybullet() {
    let g = golden("box_drop");
    let mut world = World::with_defaults().unwrap();
    plane(&mut world);
    let s = world.add_shape(&ShapeDesc::Box { half_extents_m: Vector3::repeat(0.05) }).unwrap();
    let b = world.add_body(&RigidBodyDesc::new(s, BodyKind::Dynamic, 1.0, Isometry3::translation(0.0, 0.0, 0.5))).unwrap();
    // Inertia from the shape, as getDynamicsInfo reports it.
    let (mass, inertia) = world.body_mass_inertia(b).unwrap();
    assert_eq!(mass, 1.0);
    assert!((inertia - v3(&g["dynamics_box"]["localInertiaDiagonal"])).norm() < 1e-15);
    let expected = vec_of(&g["z"]);
    let mut z = vec![world.body_pose(b).unwrap().translation.z];
    for _ in 0..g["num_steps"].as_u64().unwrap() {
        world.step().unwrap();
        z.push(world.body_pose(b).unwrap().translation.z);
    }
    assert_eq!(z.len(), expected.len(), "one height per step and the start, as the golden");
    let errors: Vec<f64> = z.iter().zip(&expected).map(|(a, e)| a - e).collect();
    let max_err = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    // Same engine, same settings, same order: only floating-point differences
    // between Debian's build and the wheel's remain, far below 0.1 mm.
    assert!(max_err < 1e-4, "max |z - z_pybullet| = {max_err}");
    let rest = *z.last().unwrap();
    assert!((rest - f(&g["rest_height"])).abs() < 1e-3, "rest height {rest}");
    let settle = z.iter().enumerate().rev().take_while(|(_, v)| (*v - rest).abs() < 1e-4).last().unwrap().0;
    let settle_ref = g["settle_step"].as_u64().unwrap() as usize;
    assert!(settle.abs_diff(settle_ref) <= 2, "settles at step {settle}, PyBullet at {settle_ref}");
}

#[test]
fn can_slides_to_rest_with_friction_like_pybullet() {
    let g = golden("can_slide");
    let mut world = World::with_defaults().unwrap();
    plane(&mut world);
    let c = can(&mut world, Vector3::new(0.0, 0.0, 0.0535));
    let (_, inertia) = world.body_mass_inertia(c).unwrap();
    assert!((inertia - v3(&g["dynamics_can"]["localInertiaDiagonal"])).norm() < 1e-15);
    world.set_body_velocity(c, Vector3::new(1.0, 0.0, 0.0), Vector3::zeros()).unwrap();
    let expected: Vec<Vector3<f64>> = g["position"].as_array().unwrap().iter().map(v3).collect();
    assert_eq!(expected.len(), g["num_steps"].as_u64().unwrap() as usize + 1, "the start and one position per step");
    let mut errors = vec![0.0];
    for want in &expected[1..] {
        world.step().unwrap();
        let p = world.body_pose(c).unwrap().translation.vector;
        errors.push((p - want).norm());
    }
    let max_err = errors.iter().fold(0.0f64, |m, e| m.max(*e));
    // Friction 0.5 x 0.5 stops the can after ~0.2 m: a 0.1 mm bound is 0.05 %.
    assert!(max_err < 1e-4, "max position error {max_err} m");
    let rest_x = world.body_pose(c).unwrap().translation.x;
    assert!((rest_x - f(&g["rest_x"])).abs() < 1e-3, "rest x {rest_x}");
    let up = world.body_pose(c).unwrap().rotation * Vector3::z();
    assert!(up.z > 0.999, "the can tipped: up = {up:?}");
}

#[test]
fn panda_link_masses_inertias_and_joint_frames_match_pybullet() {
    let g = golden("panda_track");
    let panda = panda();
    let mut world = World::with_defaults().unwrap();
    let inst = panda.spawn(&mut world, Isometry3::identity()).unwrap();
    let links = &g["dynamics_links"];
    for bullet_link in -1i64..=11 {
        let d = &links[bullet_link.to_string()];
        let i = (bullet_link + 1) as usize;
        let name = &panda.model.links[i].name;
        assert!((inst.spawned.masses_kg[i] - f(&d["mass"])).abs() < 1e-12, "{name} mass");
        let err = (inst.spawned.inertias_kgm2[i] - v3(&d["localInertiaDiagonal"])).norm();
        // Inertia comes from the float32 hull points' AABB, as in PyBullet.
        assert!(err < 1e-9, "{name} inertia {:?} vs {}", inst.spawned.inertias_kgm2[i], d["localInertiaDiagonal"]);
        let com = inst.spawned.inertials[i].translation.vector;
        assert!((com - v3(&d["localInertialPos"])).norm() < 1e-12, "{name} inertial origin");
    }
    for (j, info) in g["joints"].as_array().unwrap().iter().enumerate() {
        let joint = &panda.model.joints[j];
        assert_eq!(joint.name, info["name"].as_str().unwrap());
        // getJointInfo's parentFramePos is the joint frame in the parent's COM frame.
        let parent_inertial = panda.model.links[joint.parent].inertial;
        let in_parent_com = (parent_inertial.inverse() * joint.origin).translation.vector;
        assert!((in_parent_com - v3(&info["parentFramePos"])).norm() < 1e-9, "{} frame", joint.name);
        assert_eq!(joint.parent as i64 - 1, info["parentIndex"].as_i64().unwrap());
        if joint.is_movable() {
            assert_eq!(joint.lower, f(&info["lower"]));
            assert_eq!(joint.upper, f(&info["upper"]));
            assert_eq!(joint.effort, f(&info["maxForce"]));
        }
    }
}

/// Joint angles over the run compared per joint; returns the RMS over all.
fn joint_rms(ours: &[[f64; 7]], theirs: &[[f64; 7]]) -> (f64, f64) {
    assert_eq!(ours.len(), theirs.len(), "one joint sample per golden sample");
    let errors: Vec<f64> = ours.iter().zip(theirs).flat_map(|(a, b)| (0..7).map(move |i| a[i] - b[i])).collect();
    (rms(&errors), errors.iter().fold(0.0f64, |m, e| m.max(e.abs())))
}

#[test]
fn panda_tracks_joint_targets_under_position_control_like_pybullet() {
    let g = golden("panda_track");
    let panda = panda();
    let mut world = World::with_defaults().unwrap();
    plane(&mut world);
    let mut p = panda.spawn(&mut world, Isometry3::identity()).unwrap();
    belt(&mut world);
    let c = can(&mut world, Vector3::new(0.5, 0.0, 0.1535));
    let targets = arm_targets(&g, "arm_targets");
    let expected = arm_targets(&g, "arm_q");
    let mut ours = vec![p.arm_q(&world).unwrap()];
    let mut grasp_err: f64 = 0.0;
    let expected_grasp: Vec<Vector3<f64>> = g["grasptarget_pos"].as_array().unwrap().iter().map(v3).collect();
    for (k, t) in targets.iter().enumerate() {
        control(&mut world, &p, t, FINGERS_OPEN_M);
        world.step().unwrap();
        ours.push(p.arm_q(&world).unwrap());
        // getLinkState(computeForwardKinematics=True): FK of the current joints.
        let fk = panda.grasp_pose(&Isometry3::identity(), ours.last().unwrap());
        grasp_err = grasp_err.max((fk.translation.vector - expected_grasp[k + 1]).norm());
    }
    let (rms_err, max_err) = joint_rms(&ours, &expected);
    // The issue asks 1e-3 rad RMS; the same solver on the same scene gives
    // agreement at the level of floating-point noise, so we hold it to 1e-6.
    assert!(rms_err < 1e-6 && max_err < 1e-5, "joint RMS {rms_err}, max {max_err}");
    // Grasp target by our FK vs PyBullet's link state (float32 on its client side).
    assert!(grasp_err < 1e-5, "grasp target error {grasp_err} m");
    let moved = (world.body_pose(c).unwrap().translation.vector - Vector3::new(0.5, 0.0, 0.1535)).norm();
    assert!(moved < 1e-3, "the can moved {moved} m");
}

#[test]
fn fingers_close_on_can_without_ejecting_or_penetrating_it_like_pybullet() {
    let g = golden("finger_close");
    let panda = panda();
    let mut world = World::with_defaults().unwrap();
    plane(&mut world);
    let mut p = panda.spawn(&mut world, Isometry3::identity()).unwrap();
    static_box(&mut world, v3(&g["pedestal_halfExtents"]), v3(&g["pedestal_position"]));
    let start = v3(&g["can_initial_pos"]);
    let c = can(&mut world, start);
    let finger_targets = vec_of(&g["finger_targets"]);
    let arm: [f64; 7] = {
        let v = vec_of(&g["arm_target"]);
        std::array::from_fn(|i| v[i])
    };
    let expected_q: Vec<Vec<f64>> = g["finger_q"].as_array().unwrap().iter().map(vec_of).collect();
    assert_eq!(expected_q.len(), finger_targets.len() + 1, "the golden's start and one sample per step");
    let mut contacts: Vec<Contact> = Vec::new();
    let (mut sum_err, mut diff_err): (f64, f64) = (0.0, 0.0);
    let mut forces = [0.0; 2];
    for (k, &ft) in finger_targets.iter().enumerate() {
        control(&mut world, &p, &arm, ft);
        world.step().unwrap();
        let q = p.finger_q(&world).unwrap();
        let e = &expected_q[k + 1];
        sum_err = sum_err.max(((q[0] + q[1]) - (e[0] + e[1])).abs());
        diff_err = diff_err.max(((q[0] - q[1]) - (e[0] - e[1])).abs());
        world.contacts(&mut contacts).unwrap();
        for (slot, link) in forces.iter_mut().zip([9, 10]) {
            *slot = contacts
                .iter()
                .map(|ct| if ct.a == ColliderRef::Body(c) { ct.swapped() } else { *ct })
                .filter(|ct| ct.a == ColliderRef::Link(p.spawned.handle, link) && ct.b == ColliderRef::Body(c))
                .map(|ct| ct.normal_force_n)
                .sum();
        }
    }
    // The grip width (sum of the fingers) is set by the motors and the soft
    // finger contact (k = 3e4): it matches PyBullet to a micrometre.
    assert!(sum_err < 2e-6, "grip width error {sum_err} m");
    // The can between two equal forces is neutrally stable sideways; from the
    // first contact on, differences below the solver's residual threshold
    // (1e-7) let the pair drift differently. PyBullet's drift is ~0.1 mm.
    assert!(diff_err < 1e-3, "finger asymmetry error {diff_err} m");
    let final_q = p.finger_q(&world).unwrap();
    assert!(final_q[0] > 0.02 && final_q[1] > 0.02, "fingers closed through the can: {final_q:?}");
    let f_ref = [f(g["finger_force_9"].as_array().unwrap().last().unwrap()), f(g["finger_force_10"].as_array().unwrap().last().unwrap())];
    for i in 0..2 {
        // Both squeeze at the 20 N motor limit; 1 % covers solver noise.
        assert!((forces[i] - f_ref[i]).abs() < 0.01 * f_ref[i], "finger {i} force {} vs {}", forces[i], f_ref[i]);
    }
    let moved = (world.body_pose(c).unwrap().translation.vector - start).norm();
    assert!(moved < 1e-3, "the can was pushed {moved} m");
}

#[test]
fn hand_pushed_into_belt_reports_finger_contacts_and_forces_like_pybullet() {
    let g = golden("hand_push");
    let panda = panda();
    let mut world = World::with_defaults().unwrap();
    plane(&mut world);
    let mut p = panda.spawn(&mut world, Isometry3::identity()).unwrap();
    let b = belt(&mut world);
    let targets = arm_targets(&g, "arm_targets");
    let expected = arm_targets(&g, "arm_q");
    let expected_force = vec_of(&g["total_normal_force"]);
    let expected_links: Vec<Vec<i64>> = g["links_in_contact"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_array().unwrap().iter().map(|v| v.as_i64().unwrap()).collect())
        .collect();
    let mut ours = vec![p.arm_q(&world).unwrap()];
    let mut contacts = Vec::new();
    let mut forces = vec![0.0];
    let mut link_sets = vec![Vec::new()];
    for t in &targets {
        control(&mut world, &p, t, FINGERS_OPEN_M);
        world.step().unwrap();
        ours.push(p.arm_q(&world).unwrap());
        world.contacts(&mut contacts).unwrap();
        let mine: Vec<Contact> = contacts
            .iter()
            .map(|ct| if ct.a == ColliderRef::Body(b) { ct.swapped() } else { *ct })
            .filter(|ct| ct.a.is_part_of(p.spawned.handle) && ct.b == ColliderRef::Body(b))
            .collect();
        forces.push(mine.iter().map(|ct| ct.normal_force_n).sum());
        let mut links: Vec<i64> = mine
            .iter()
            .map(|ct| match ct.a {
                ColliderRef::Link(_, l) => l as i64,
                ColliderRef::Body(_) => -2,
            })
            .collect();
        links.sort();
        links.dedup();
        link_sets.push(links);
    }
    let first = |f: &[f64]| f.iter().position(|v| *v > 0.0);
    let (ours_first, ref_first) = (first(&forces).unwrap(), first(&expected_force).unwrap());
    assert!(ours_first.abs_diff(ref_first) <= 1, "first contact at {ours_first}, PyBullet {ref_first}");
    // Only the fingers (links 9 and 10) touch the belt, as in PyBullet.
    assert_eq!(link_sets.len(), expected_links.len(), "one contact set per golden step");
    for (k, (a, e)) in link_sets.iter().zip(&expected_links).enumerate() {
        assert!(a.iter().all(|l| *l == 9 || *l == 10), "step {k}: links {a:?}");
        if k > ref_first + 5 {
            assert_eq!(a, e, "step {k}: links in contact");
        }
    }
    // Held against the belt the normal force settles (~305 N); within 2 %.
    let (ours_end, ref_end) = (forces.last().unwrap(), expected_force.last().unwrap());
    assert!((ours_end - ref_end).abs() < 0.02 * ref_end, "normal force {ours_end} vs {ref_end}");
    // Until the first contact the runs are the same to the last bits.
    let (before, _) = joint_rms(&ours[..ref_first], &expected[..ref_first]);
    assert!(before < 1e-12, "joint RMS before contact {before}");
    // Contact forces agree within solver tolerance right after impact.
    for k in ref_first..ref_first + 20 {
        let rel = (forces[k] - expected_force[k]).abs() / expected_force[k].max(1.0);
        assert!(rel < 1e-3, "step {k}: normal force {} vs {}", forces[k], expected_force[k]);
    }
    let (early, _) = joint_rms(&ours[ref_first..ref_first + 20], &expected[ref_first..ref_first + 20]);
    assert!(early < 1e-4, "joint RMS over the first 20 contact steps {early}");
    // Pressed on the belt, the hand's rotation about the contact normal is held
    // only by finger friction (neutrally stable): tolerance-level solver
    // differences let the wrist drift by up to ~8e-3 rad over 0.8 s.
    let (whole, _) = joint_rms(&ours, &expected);
    assert!(whole < 3e-3, "joint RMS over the run {whole}");
}
