//! The conveyor cell: the belt carries objects by friction at the commanded
//! speed, pushes act physically, vibrations do what they say, collisions are
//! classified, and the scripted grasp-lift-place works for every object,
//! reproducibly.
use beltgrasp::physics::{Contact, WorldParams};
use beltgrasp::robot::IkParams;
use beltgrasp::robot::Panda;
use beltgrasp::robot::READY_Q;
use beltgrasp::robot::{classify, CollisionKind};
use beltgrasp::scene::{belt_to_world, BELT_TOP_Z_M};
use beltgrasp::scene::{Axis, Vibration, VibrationMode};
use beltgrasp::scene::{Cell, ObjectKind, ObjectSpec, Range, SceneConfig, SpawnVelocity};
use beltgrasp::task::down_with_yaw;
use beltgrasp::task::{run_scripted_cycle, Outcome, PickPlaceParams};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn panda() -> Panda {
    Panda::load_default().expect("Panda assets missing: run tools/setup.sh")
}

fn cell_with(panda: &Panda, kind: ObjectKind, speed: f64, seed: u64) -> Cell {
    let cfg = SceneConfig { objects: vec![kind], speed_mps: Range::fixed(speed), ..SceneConfig::default() };
    let episode = cfg.sample(&mut ChaCha8Rng::seed_from_u64(seed));
    let mut cell = Cell::new(panda, &WorldParams::default()).unwrap();
    cell.reset(&episode).unwrap();
    cell
}

fn hold(cell: &mut Cell) {
    cell.panda.command_arm(&mut cell.world, &READY_Q).unwrap();
    cell.panda.command_fingers(&mut cell.world, 0.04, 20.0).unwrap();
}

#[test]
fn can_placed_at_rest_reaches_belt_speed_within_half_a_second_and_rides_within_one_percent() {
    let panda = panda();
    for speed in [0.03, 0.05, 0.10, 0.15, 0.22] {
        let mut cell = cell_with(&panda, ObjectKind::Can, speed, 1);
        let spec = ObjectSpec::nominal(ObjectKind::Can);
        let p = belt_to_world(-0.5, 0.0, 0.0);
        let pose = Isometry3::translation(p.x, p.y, BELT_TOP_Z_M + spec.shape.bottom_offset_m() + 0.0005);
        cell.spawn_object(&spec, &pose, SpawnVelocity::Rest).unwrap();
        let mut worst: f64 = 0.0;
        for k in 1..=720 {
            hold(&mut cell);
            cell.step().unwrap();
            let s = cell.object_state().unwrap().unwrap();
            if k >= 120 {
                // From 0.5 s on: along-belt speed within 1 %, nothing sideways.
                worst = worst.max((s.velocity_mps.y - speed).abs() / speed);
                assert!(s.velocity_mps.x.abs() < 0.01 * speed, "{speed} m/s: lateral drift {}", s.velocity_mps.x);
            }
        }
        assert!(worst < 0.01, "{speed} m/s: worst relative speed error after 0.5 s is {worst}");
        let up = cell.world.body_pose(cell.object().unwrap().body).unwrap().rotation * Vector3::z();
        assert!(up.z > 0.9999, "{speed} m/s: the can tipped");
    }
}

#[test]
fn a_sideways_push_decays_by_belt_friction_while_the_belt_keeps_carrying() {
    let panda = panda();
    let speed = 0.1;
    let mut cell = cell_with(&panda, ObjectKind::Can, speed, 2);
    // A low puck (r 3 cm, h 2 cm) slides without tipping, so Coulomb's law
    // applies to it as to a block.
    let puck = ObjectSpec::cylinder(0.03, 0.02);
    let p = belt_to_world(-0.3, 0.0, 0.0);
    let pose = Isometry3::translation(p.x, p.y, BELT_TOP_Z_M + 0.01 + 0.0005);
    let body = cell.spawn_object(&puck, &pose, SpawnVelocity::Belt).unwrap();
    for _ in 0..120 {
        hold(&mut cell);
        cell.step().unwrap();
    }
    cell.world.set_body_velocity(body, Vector3::new(0.3, speed, 0.0), Vector3::zeros()).unwrap();
    let x0 = cell.object_state().unwrap().unwrap().position.x;
    let mut stop_step = None;
    for k in 1..=240 {
        hold(&mut cell);
        cell.step().unwrap();
        let s = cell.object_state().unwrap().unwrap();
        if stop_step.is_none() && s.velocity_mps.x.abs() < 0.01 {
            stop_step = Some(k);
        }
    }
    let s = cell.object_state().unwrap().unwrap();
    // Coulomb friction mu = 0.8 (belt) x 0.5 (object) = 0.4 slides it
    // v^2 / (2 mu g) = 11.5 mm and brings it below 0.01 m/s after
    // (0.3 - 0.01) / (mu g) = 74 ms.
    let slide = s.position.x - x0;
    assert!((slide - 0.0115).abs() < 0.0015, "slid {slide} m sideways");
    let t_stop = stop_step.expect("the push decays") as f64 / 240.0;
    assert!((t_stop - 0.074).abs() < 0.01, "stopped after {t_stop} s");
    assert!((s.velocity_mps.y - speed).abs() < 0.01 * speed, "belt speed afterwards {}", s.velocity_mps.y);
}

/// One physics step with the arm tracking the IK solution for the grasp
/// point `target` and orientation `rot` (from `q`, which it updates), the
/// fingers commanded to `fingers` m.
fn ik_step(
    panda: &Panda,
    cell: &mut Cell,
    q: &mut [f64; 7],
    target: Point3<f64>,
    rot: nalgebra::UnitQuaternion<f64>,
    ik: &IkParams,
    fingers: f64,
) {
    let sol = panda.solve_grasp_ik(&cell.panda.base_pose, q, target, Some(rot), ik);
    let next: [f64; 7] = std::array::from_fn(|i| sol.q[panda.arm[i]]);
    let qd: [f64; 7] = std::array::from_fn(|i| ((next[i] - q[i]) * 240.0).clamp(-2.0, 2.0));
    *q = next;
    cell.panda.command_arm_tracking(&mut cell.world, q, &qd).unwrap();
    cell.panda.command_fingers(&mut cell.world, fingers, 20.0).unwrap();
    cell.step().unwrap();
}

#[test]
fn the_arm_can_push_a_can_across_the_belt() {
    let panda = panda();
    let speed = 0.05;
    let mut cell = cell_with(&panda, ObjectKind::Can, speed, 3);
    let start = cell.object_state().unwrap().unwrap().position;
    let base = cell.panda.base_pose;
    let mut q = READY_Q;
    let down = down_with_yaw(0.0);
    let from = panda.grasp_pose(&base, &q).translation.vector;
    // Fingers closed into a paddle: over the can's robot side, down beside
    // it (6.5 cm from its axis), then swept 8 cm away from the robot, all
    // while following the belt.
    let ik = IkParams { max_iterations: 50, ..IkParams::default() };
    for k in 0..720 {
        let t = k as f64 / 240.0;
        let along = start.y + speed * t;
        let beside = Vector3::new(start.x - 0.065, along, BELT_TOP_Z_M + 0.03);
        let target = if t < 1.0 {
            let above = beside + Vector3::new(0.0, 0.0, 0.2);
            from + (above - from) * t
        } else if t < 1.5 {
            beside + Vector3::new(0.0, 0.0, 0.2 * (1.5 - t) / 0.5)
        } else {
            beside + Vector3::new(0.08 * ((t - 1.5) / 1.0).min(1.0), 0.0, 0.0)
        };
        ik_step(&panda, &mut cell, &mut q, Point3::from(target), down, &ik, 0.0);
    }
    let end = cell.object_state().unwrap().unwrap();
    // Pushed away from the robot (the paddle's face ends ~1.5 cm past where
    // the can's side was), and the belt kept it moving along.
    assert!(end.position.x - start.x > 0.005, "pushed {} m", end.position.x - start.x);
    assert!(end.position.y - start.y > 0.5 * speed * 3.0, "carried {} m", end.position.y - start.y);
    let mut contacts: Vec<Contact> = Vec::new();
    cell.contacts(&mut contacts).unwrap();
    // The push is an arm-object contact outside a grasp: a collision for the reward.
    let c = classify(&contacts, |r| cell.role_of(r), false);
    assert_eq!(c.map(|c| c.kind), Some(CollisionKind::Object));
}

#[test]
fn pressing_the_hand_into_the_belt_is_a_belt_collision() {
    let panda = panda();
    let mut cell = cell_with(&panda, ObjectKind::Can, 0.05, 4);
    cell.remove_object().unwrap();
    let base = cell.panda.base_pose;
    let target = belt_to_world(0.3, -0.1, -0.02);
    let sol = panda.solve_grasp_ik(&base, &READY_Q, target, Some(down_with_yaw(0.0)), &IkParams::default());
    let q: [f64; 7] = std::array::from_fn(|i| sol.q[panda.arm[i]]);
    let mut found = None;
    let mut contacts = Vec::new();
    for _ in 0..480 {
        cell.panda.command_arm(&mut cell.world, &q).unwrap();
        cell.step().unwrap();
        cell.contacts(&mut contacts).unwrap();
        if let Some(c) = classify(&contacts, |r| cell.role_of(r), false) {
            found = Some(c);
            break;
        }
    }
    let c = found.expect("the hand reached the belt");
    assert_eq!(c.kind, CollisionKind::Belt);
    assert!([8, 9, 10].contains(&c.link), "link {}", c.link);
}

#[test]
fn observation_vibration_moves_what_is_seen_and_body_vibration_moves_the_object() {
    let panda = panda();
    for mode in [VibrationMode::Observation, VibrationMode::Body] {
        let vib = Vibration { axis: Axis::Z, amplitude_m: 0.01, frequency_hz: 2.0, mode };
        let cfg = SceneConfig { vibration: Some(vib), ..SceneConfig::default() };
        let episode = cfg.sample(&mut ChaCha8Rng::seed_from_u64(5));
        let mut cell = Cell::new(&panda, &WorldParams::default()).unwrap();
        cell.reset(&episode).unwrap();
        let (mut true_z, mut seen_z) = (Vec::new(), Vec::new());
        for _ in 0..480 {
            hold(&mut cell);
            cell.step().unwrap();
            true_z.push(cell.object_state().unwrap().unwrap().position.z);
            seen_z.push(cell.observed_object_position().unwrap().unwrap().z);
        }
        let span =
            |v: &[f64]| v[120..].iter().cloned().fold(f64::NEG_INFINITY, f64::max) - v[120..].iter().cloned().fold(f64::INFINITY, f64::min);
        match mode {
            VibrationMode::Observation => {
                assert!(span(&true_z) < 1e-4, "the body moved {} m", span(&true_z));
                assert!((span(&seen_z) - 0.02).abs() < 1e-3, "seen span {}", span(&seen_z));
            }
            VibrationMode::Body => {
                // 2 Hz, 1 cm: peak acceleration 1.6 m/s^2 < g, the can rides the shaking belt.
                assert!((span(&true_z) - 0.02).abs() < 2e-3, "body span {}", span(&true_z));
                assert_eq!(true_z, seen_z);
            }
        }
    }
}

#[test]
fn scripted_cycle_places_every_object_kind_up_to_015_mps() {
    let panda = panda();
    let params = PickPlaceParams::default();
    for kind in [ObjectKind::Can, ObjectKind::Carton, ObjectKind::Apple, ObjectKind::Prism, ObjectKind::Cylinder] {
        for (speed, seed) in [(0.05, 11), (0.10, 12), (0.15, 13)] {
            let mut cfg = SceneConfig { objects: vec![kind], speed_mps: Range::fixed(speed), ..SceneConfig::default() };
            if kind == ObjectKind::Carton {
                cfg.yaw_deg = Range::new(0.0, 20.0);
            }
            let episode = cfg.sample(&mut ChaCha8Rng::seed_from_u64(seed));
            let mut cell = Cell::new(&panda, &WorldParams::default()).unwrap();
            cell.reset(&episode).unwrap();
            let report = run_scripted_cycle(&panda, &mut cell, &params, |_| {}).unwrap();
            assert_eq!(report.outcome, Outcome::Placed, "{kind} at {speed} m/s (seed {seed}): {report:?}");
            assert!(report.reached_s.is_some());
        }
    }
}

#[test]
fn same_seed_gives_a_bit_identical_cycle() {
    let panda = panda();
    let run = || {
        let mut cell = cell_with(&panda, ObjectKind::Carton, 0.08, 21);
        let mut pp = beltgrasp::task::PickPlace::with_approach(PickPlaceParams::default(), &panda, &mut cell).unwrap();
        let mut trace = Vec::new();
        loop {
            if let Some(r) = pp.control(&panda, &mut cell).unwrap() {
                return (trace, r.outcome);
            }
            cell.step().unwrap();
            trace.push(cell.panda.arm_q(&cell.world).unwrap());
            let s = cell.object_state().unwrap().unwrap();
            trace.push([s.position.x, s.position.y, s.position.z, s.yaw_rad, 0.0, 0.0, 0.0]);
        }
    };
    let (a, oa) = run();
    let (b, ob) = run();
    assert_eq!(oa, ob);
    assert_eq!(a.len(), b.len());
    // Every joint angle and object coordinate, compared bit for bit.
    assert!(a.iter().zip(&b).all(|(x, y)| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits())));
}

/// Drives the gripper to `offset` from the object's moving grasp point with
/// the orientation `rotation` makes of the object's yaw (IK every step,
/// fingers open), then hands over to the scripted cycle as a learned
/// approach would.
fn take_over_from(
    panda: &Panda,
    kind: ObjectKind,
    rotation: impl Fn(f64) -> nalgebra::UnitQuaternion<f64>,
    offset: Vector3<f64>,
) -> beltgrasp::task::CycleReport {
    let params = PickPlaceParams::default();
    let mut cell = cell_with(panda, kind, 0.05, 3);
    let rotation = rotation(cell.object_state().unwrap().unwrap().yaw_rad);
    let base = cell.panda.base_pose;
    let mut q = READY_Q;
    let from = panda.grasp_pose(&base, &q).translation.vector;
    let ik = IkParams { max_iterations: 50, ..IkParams::default() };
    for k in 0..360 {
        let t = k as f64 / 240.0;
        let s = cell.object_state().unwrap().unwrap();
        let goal = beltgrasp::task::grasp_point(&s, &params).coords + offset;
        // From the ready pose to 6 cm above the goal, then down onto it.
        let target = if t < 1.0 {
            from + (goal + Vector3::new(0.0, 0.0, 0.06) - from) * t
        } else {
            goal + Vector3::new(0.0, 0.0, 0.06 * (1.5 - t) / 0.5)
        };
        let rot = down_with_yaw(0.0).slerp(&rotation, t.min(1.0));
        ik_step(panda, &mut cell, &mut q, Point3::from(target), rot, &ik, 0.04);
    }
    let s = cell.object_state().unwrap().unwrap();
    let g = panda.grasp_pose(&base, &cell.panda.arm_q(&cell.world).unwrap());
    let d = (Point3::from(g.translation.vector) - beltgrasp::task::grasp_point(&s, &params)).norm();
    assert!(d < params.zone_m, "the set-up did not reach the zone: {d} m");
    let mut contacts: Vec<Contact> = Vec::new();
    cell.contacts(&mut contacts).unwrap();
    assert!(classify(&contacts, |r| cell.role_of(r), true).is_none(), "the set-up collided");
    let up = cell.world.body_pose(cell.object().unwrap().body).unwrap().rotation * Vector3::z();
    assert!(up.z > 0.99, "the set-up tipped the object");
    let t0 = cell.time_s();
    let mut pp = beltgrasp::task::PickPlace::from_zone(params, panda, &mut cell).unwrap();
    loop {
        if let Some(r) = pp.control(panda, &mut cell).unwrap() {
            assert_eq!(r.reached_s, Some(t0), "the reach is the learned approach's");
            return r;
        }
        cell.step().unwrap();
    }
}

#[test]
fn a_tilted_entry_backs_out_turns_down_and_still_places_the_can() {
    use beltgrasp::task::Phase;
    let panda = panda();
    let offset = Vector3::new(-0.012, 0.008, 0.024);
    let tilted = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 40f64.to_radians()) * down_with_yaw(0.0);
    let r = take_over_from(&panda, ObjectKind::Can, |_| tilted, offset);
    let phases: Vec<Phase> = r.phases.iter().map(|e| e.phase).collect();
    assert_eq!(&phases[..4], &[Phase::Retreat, Phase::Approach, Phase::Descend, Phase::Grasp], "{r:?}");
    assert_eq!(r.outcome, Outcome::Placed, "{r:?}");
    // Pointing down within max_grasp_tilt_deg, the grasp starts where the policy left off.
    let r = take_over_from(&panda, ObjectKind::Can, |_| down_with_yaw(0.0), offset);
    assert_eq!(r.phases[0].phase, Phase::Grasp, "{r:?}");
    assert_eq!(r.outcome, Outcome::Placed, "{r:?}");
}

#[test]
fn an_upright_entry_turned_off_a_cartons_yaw_backs_out_and_turns_before_it_grasps() {
    use beltgrasp::task::Phase;
    let panda = panda();
    let offset = Vector3::new(0.0, 0.0, 0.02);
    // Pointing down but 30 deg off the carton's yaw: closing there grips it across a corner.
    let near = |yaw: f64| beltgrasp::task::nearest_symmetric_yaw(yaw, 0.0);
    let r = take_over_from(&panda, ObjectKind::Carton, |yaw| down_with_yaw(near(yaw) + 30f64.to_radians()), offset);
    let phases: Vec<Phase> = r.phases.iter().map(|e| e.phase).collect();
    assert_eq!(&phases[..4], &[Phase::Retreat, Phase::Approach, Phase::Descend, Phase::Grasp], "{r:?}");
    assert_eq!(r.outcome, Outcome::Placed, "{r:?}");
    // Turned to it, it grasps where the policy left off.
    let r = take_over_from(&panda, ObjectKind::Carton, |yaw| down_with_yaw(near(yaw)), offset);
    assert_eq!(r.phases[0].phase, Phase::Grasp, "{r:?}");
    assert_eq!(r.outcome, Outcome::Placed, "{r:?}");
}

#[test]
fn the_scripted_approach_descends_onto_a_prism_only_once_the_wrist_has_turned_to_it() {
    use beltgrasp::task::{gripper_yaw, Phase, PickPlace};
    let panda = panda();
    // A slow wrist: the hover point is reached long before the gripper has turned to the prism.
    let params = PickPlaceParams { max_turn_rate_rad_s: 0.4, ..PickPlaceParams::default() };
    let cfg = SceneConfig {
        objects: vec![ObjectKind::Prism],
        speed_mps: Range::fixed(0.05),
        yaw_deg: Range::fixed(70.0),
        ..SceneConfig::default()
    };
    let mut cell = Cell::new(&panda, &WorldParams::default()).unwrap();
    cell.reset(&cfg.sample(&mut ChaCha8Rng::seed_from_u64(5))).unwrap();
    let mut pp = PickPlace::with_approach(params, &panda, &mut cell).unwrap();
    let mut checked = 0;
    let report = loop {
        let before = pp.phase();
        if let Some(r) = pp.control(&panda, &mut cell).unwrap() {
            break r;
        }
        if before == Phase::Approach && matches!(pp.phase(), Phase::Descend | Phase::Grasp) {
            let q = cell.panda.arm_q(&cell.world).unwrap();
            let yaw = gripper_yaw(&panda.grasp_pose(&cell.panda.base_pose, &q).rotation);
            let object = cell.object_state().unwrap().unwrap().yaw_rad;
            // The gripper is symmetric under a half turn.
            let error = ((yaw - object) / std::f64::consts::PI).fract().abs();
            let error_deg = error.min(1.0 - error) * 180.0;
            assert!(error_deg <= params.max_grasp_yaw_error_deg, "descended {error_deg:.1} deg off the prism's yaw");
            checked += 1;
        }
        cell.step().unwrap();
    };
    assert_eq!(checked, 1, "{report:?}");
    assert_eq!(report.outcome, Outcome::Placed, "{report:?}");
}
