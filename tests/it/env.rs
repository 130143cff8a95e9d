//! The environment's contract, in the spirit of Gymnasium's check_env, and
//! the vectorized environment's determinism.
use std::sync::Arc;

use beltgrasp::env::{AutoReset, Blowup, EnvConfig, EnvError, EnvSpec, GraspEnv, ObsLayout, Observation, VecEnv, ACT_DIM};
use beltgrasp::robot::IkParams;
use beltgrasp::robot::Panda;
use beltgrasp::scene::{ObjectKind, Range, SceneConfig};
use beltgrasp::task::down_with_yaw;
use beltgrasp::task::Outcome;
use nalgebra::{Isometry3, Point3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn panda() -> Arc<Panda> {
    Arc::new(Panda::load_default().expect("Panda assets missing: run tools/setup.sh"))
}

fn env_with(panda: &Arc<Panda>, cfg: EnvConfig, scene: SceneConfig) -> GraspEnv {
    GraspEnv::new(panda.clone(), &EnvSpec { scene, env: cfg, ..EnvSpec::default() }).unwrap()
}

fn random_action(rng: &mut ChaCha8Rng, spread: f32) -> [f32; ACT_DIM] {
    std::array::from_fn(|_| rng.random_range(-spread..=spread))
}

#[test]
fn same_seed_gives_the_same_observations_and_rewards_and_another_seed_other_ones() {
    let panda = panda();
    // Stage 2's randomization: the episode seed draws speed, object, pose and size.
    let scene =
        SceneConfig { speed_mps: Range::new(0.03, 0.22), objects: vec![ObjectKind::Can, ObjectKind::Carton], ..SceneConfig::default() };
    let run = |seed: u64| {
        let mut env = env_with(&panda, EnvConfig::default(), scene.clone());
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (obs0, _) = env.reset(seed).unwrap();
        let mut trace = vec![obs0.to_vec(ObsLayout::Speed)];
        for _ in 0..100 {
            let s = env.step(&random_action(&mut rng, 1.0)).unwrap();
            trace.push(s.obs.to_vec(ObsLayout::Speed));
            trace.push(vec![s.reward as f32]);
            if s.terminated || s.truncated {
                break;
            }
        }
        trace
    };
    assert_eq!(run(42), run(42));
    assert_ne!(run(42), run(43), "another episode seed, another episode");
}

#[test]
fn observations_stay_in_the_space_and_nothing_is_nan_over_10000_random_steps() {
    let panda = panda();
    let scene = SceneConfig {
        objects: vec![ObjectKind::Can, ObjectKind::Carton, ObjectKind::Apple, ObjectKind::Prism],
        speed_mps: Range::new(0.03, 0.22),
        ..SceneConfig::default()
    };
    // The longer layout: its speed is checked as well.
    let mut env = env_with(&panda, EnvConfig { observation: ObsLayout::Speed, ..EnvConfig::default() }, scene);
    let space = env.observation_space();
    assert_eq!(space.low.len(), 16);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (mut obs, info) = env.reset(0).unwrap();
    assert!((f64::from(obs.object_speed_mps) - info.speed_mps).abs() < 1e-6);
    let mut episodes = 1;
    let mut speed_checked = 0;
    for _ in 0..10_000 {
        assert!(space.contains(&obs.to_vec(ObsLayout::Speed)), "observation out of space: {obs:?}");
        let s = env.step(&random_action(&mut rng, 1.0)).unwrap();
        assert!(s.reward.is_finite());
        assert!(s.obs.to_vec(ObsLayout::Speed).iter().all(|v| v.is_finite()));
        obs = s.obs;
        if s.terminated || s.truncated {
            let (o, info) = env.reset(episodes).unwrap();
            // The oracle reports the belt's speed the object starts at.
            assert!((f64::from(o.object_speed_mps) - info.speed_mps).abs() < 1e-6, "{} vs {}", o.object_speed_mps, info.speed_mps);
            speed_checked += 1;
            obs = o;
            episodes += 1;
        }
    }
    assert!(speed_checked > 10, "{speed_checked} episodes");
    assert!(episodes > 10);
}

#[test]
fn out_of_range_actions_are_clipped_and_flagged_and_bad_ones_refused() {
    let panda = panda();
    let mut a = env_with(&panda, EnvConfig::default(), SceneConfig::default());
    let mut b = env_with(&panda, EnvConfig::default(), SceneConfig::default());
    a.reset(1).unwrap();
    b.reset(1).unwrap();
    let big = a.step(&[5.0, -3.0, 1.0, 0.5, -7.0, 2.0, 0.0]).unwrap();
    let clipped = b.step(&[1.0, -1.0, 1.0, 0.5, -1.0, 1.0, 0.0]).unwrap();
    assert!(big.info.action_clipped);
    assert!(!clipped.info.action_clipped);
    assert_eq!(big.obs, clipped.obs, "clipping gives the same transition");
    assert!(matches!(a.step(&[0.0; 3]), Err(EnvError::ActionSize { got: 3 })));
    assert!(matches!(a.step(&[0.0, f32::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]), Err(EnvError::ActionNotFinite { index: 1 })));
}

/// Actions that follow IK to the object's target point: a scripted policy.
fn scripted_action(panda: &Panda, obs: &Observation, scale: f64) -> [f32; ACT_DIM] {
    let q: [f64; 7] = obs.joints_rad.map(f64::from);
    let [x, y, z] = obs.object_m.map(f64::from);
    let target = Point3::new(x, y, z);
    let sol = panda.solve_grasp_ik(&Isometry3::identity(), &q, target, Some(down_with_yaw(0.0)), &IkParams::default());
    std::array::from_fn(|k| (((sol.q[panda.arm[k]] - q[k]) / scale) as f32).clamp(-1.0, 1.0))
}

#[test]
fn a_scripted_policy_reaches_the_zone_and_the_grasp_then_places_the_can() {
    let panda = panda();
    let cfg = EnvConfig { pick_place_on_success: true, ..EnvConfig::default() };
    let mut env = env_with(&panda, cfg.clone(), SceneConfig::default());
    let (mut obs, info) = env.reset(7).unwrap();
    assert_eq!(info.object, ObjectKind::Can);
    let mut total = 0.0;
    loop {
        let s = env.step(&scripted_action(&panda, &obs, cfg.action_scale_rad)).unwrap();
        total += s.reward;
        obs = s.obs;
        if s.terminated || s.truncated {
            assert!(s.info.success, "{:?}", s.info);
            assert!(s.terminated && !s.truncated);
            assert!(s.info.distance_m < 0.03);
            assert_eq!(s.info.lifted, Some(true));
            assert_eq!(s.info.pick_place, Some(Outcome::Placed));
            // Success bonus, time bonus for the steps left, distance closed.
            assert!(s.reward > 3000.0, "{}", s.reward);
            break;
        }
    }
    assert!(total > 3000.0);
    // After termination: step() refuses, reset() starts again.
    assert!(matches!(env.step(&[0.0; ACT_DIM]), Err(EnvError::StepAfterDone)));
    assert!(env.reset(8).is_ok());
}

#[test]
fn driving_into_the_belt_is_a_penalised_terminal_collision() {
    let panda = panda();
    let mut env = env_with(&panda, EnvConfig::default(), SceneConfig::default());
    let (mut obs, _) = env.reset(9).unwrap();
    // IK towards a point 5 cm inside the belt, beside the can.
    for _ in 0..200 {
        let o = Observation { object_m: [0.45, 0.1, 0.05], ..obs };
        let s = env.step(&scripted_action(&panda, &o, 0.03)).unwrap();
        obs = s.obs;
        if s.terminated {
            let c = s.info.collision.expect("a collision ended it");
            assert_eq!(c.kind, beltgrasp::robot::CollisionKind::Belt);
            assert!(!s.info.success);
            assert!(s.reward < -50.0, "{}", s.reward);
            return;
        }
        assert!(!s.truncated, "no collision before the time limit; obs {obs:?}");
    }
    panic!("no collision");
}

#[test]
fn an_actuation_delay_holds_the_arm_until_the_first_action_arrives() {
    // 50 ms = 12 physics steps = 3 actions: the first three actions reach the
    // motors only after them; the arm holds its start pose until then.
    let panda = panda();
    let joint0 = |delay_s: f64| {
        let mut env = env_with(&panda, EnvConfig { actuation_delay_s: delay_s, ..EnvConfig::default() }, SceneConfig::default());
        let (obs, _) = env.reset(10).unwrap();
        let start = obs.joints_rad[0];
        let mut action = [0.0; ACT_DIM];
        action[0] = 1.0;
        (0..8).map(|_| env.step(&action).unwrap().obs.joints_rad[0] - start).collect::<Vec<f32>>()
    };
    let (now, late) = (joint0(0.0), joint0(0.05));
    assert!(now[2] > 0.02, "{now:?}");
    assert!(late[..3].iter().all(|d| d.abs() < 2e-3), "held for three actions: {late:?}");
    assert!(late[3] > 0.005 && late[7] > 0.02, "moving after: {late:?}");
    let bad = EnvConfig { actuation_delay_s: 0.7, ..EnvConfig::default() };
    let err = beltgrasp::util::Validate::validate(&bad).unwrap_err().to_string();
    assert!(err.contains("actuation_delay_s"), "{err}");
}

#[test]
fn the_time_limit_truncates() {
    let panda = panda();
    let cfg = EnvConfig { max_steps: 25, ..EnvConfig::default() };
    let mut env = env_with(&panda, cfg, SceneConfig::default());
    env.reset(10).unwrap();
    for k in 1..=25 {
        let s = env.step(&[0.0; ACT_DIM]).unwrap();
        assert_eq!(s.truncated, k == 25);
        assert!(!s.terminated);
    }
}

#[test]
fn vec_env_is_deterministic_for_a_seed_and_n_whatever_the_threads() {
    let panda = panda();
    let run = |threads: usize| {
        let spec = EnvSpec { env: EnvConfig { max_steps: 30, ..EnvConfig::default() }, ..EnvSpec::default() };
        let mut v = VecEnv::new(panda.clone(), &spec, 4, threads, 11).unwrap();
        v.reset().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut trace = Vec::new();
        for _ in 0..80 {
            let actions: Vec<f32> = (0..4 * ACT_DIM).map(|_| rng.random_range(-1.0..=1.0)).collect();
            v.step(&actions).unwrap();
            trace.extend_from_slice(&v.obs);
            trace.extend_from_slice(&v.rewards);
        }
        (trace, v.episode_counts().to_vec())
    };
    let (a, ea) = run(1);
    let (b, eb) = run(2);
    assert_eq!(ea, eb);
    assert!(ea.iter().all(|e| *e >= 3), "episodes auto-reset: {ea:?}");
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
}

#[test]
fn a_fresh_vec_env_replays_the_episodes_in_flight_and_goes_on_as_the_first() {
    let panda = panda();
    let spec = EnvSpec { env: EnvConfig { max_steps: 30, ..EnvConfig::default() }, ..EnvSpec::default() };
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut actions = || -> Vec<f32> { (0..3 * ACT_DIM).map(|_| rng.random_range(-1.0..=1.0)).collect() };
    let mut first = VecEnv::new(panda.clone(), &spec, 3, 2, 4).unwrap();
    first.reset().unwrap();
    // 260 steps: each env has played eight episodes in its world and is inside the next.
    for _ in 0..260 {
        first.step(&actions()).unwrap();
    }
    assert!(first.episode_counts().iter().all(|&c| c >= 9), "{:?}", first.episode_counts());
    assert!(first.episode_actions().iter().all(|t| !t.is_empty()));
    let mut second = VecEnv::new(panda.clone(), &spec, 3, 1, 4).unwrap();
    let diverged = second.replay(first.episode_counts(), first.episode_actions()).unwrap();
    assert_eq!(diverged, 0);
    assert_eq!((second.obs.clone(), second.episode_counts()), (first.obs.clone(), first.episode_counts()));
    // Both go on alike, to the bit, through the ends of these episodes and
    // the next ones, the fresh worlds as the ones with a history.
    for _ in 0..60 {
        let a = actions();
        first.step(&a).unwrap();
        second.step(&a).unwrap();
        assert_eq!((&first.obs, &first.rewards, &first.terminated), (&second.obs, &second.rewards, &second.terminated));
        let returns = |v: &VecEnv| v.finished.iter().map(|e| (e.env, e.return_.to_bits(), e.length)).collect::<Vec<_>>();
        assert_eq!(returns(&first), returns(&second));
    }
    // A trail that ends its episode (here a whole episode's worth, which
    // the time limit cuts) diverged: that env starts its next episode.
    let mut long = first.episode_actions().to_vec();
    long[1] = (0..30 * ACT_DIM).map(|_| 0.0).collect();
    let mut third = VecEnv::new(panda.clone(), &spec, 3, 1, 4).unwrap();
    assert_eq!(third.replay(first.episode_counts(), &long).unwrap(), 1);
    let counts = first.episode_counts();
    assert_eq!(third.episode_counts(), [counts[0], counts[1] + 1, counts[2]]);
    assert!(third.episode_actions()[1].is_empty() && third.reset_infos[1].is_some());
}

#[test]
fn next_step_autoreset_plays_the_same_episodes_one_step_later_at_each_end() {
    // Zero actions: the episodes do not depend on which step an action
    // came at, only on their seeds, so the two modes must play the same ones.
    let panda = panda();
    let spec = EnvSpec { env: EnvConfig { max_steps: 7, ..EnvConfig::default() }, ..EnvSpec::default() };
    let mut same = VecEnv::new(panda.clone(), &spec, 2, 2, 3).unwrap();
    let mut next = VecEnv::new(panda.clone(), &spec, 2, 2, 3).unwrap().with_autoreset(AutoReset::NextStep);
    same.reset().unwrap();
    next.reset().unwrap();
    assert_eq!(same.obs, next.obs);
    assert!(next.reset_infos.iter().all(Option::is_some));
    let zeros = vec![0.0f32; 2 * ACT_DIM];
    let mut ends = 0;
    for _ in 0..3 {
        for _ in 0..7 {
            same.step(&zeros).unwrap();
            next.step(&zeros).unwrap();
            assert_eq!((&same.rewards, &same.final_obs), (&next.rewards, &next.final_obs));
            assert!(next.infos.iter().all(Option::is_some));
        }
        // Both ended each episode at its 7th step (truncated); SAME_STEP shows the next one's start already.
        assert!(same.truncated.iter().all(|t| *t) && next.truncated.iter().all(|t| *t));
        assert_eq!(same.finished.len(), 2);
        assert_eq!(next.finished.len(), 2);
        assert_eq!(next.obs, next.final_obs, "NEXT_STEP returns the last observation");
        assert!(same.reset_infos.iter().all(Option::is_some) && next.reset_infos.iter().all(Option::is_none));
        let started = same.obs.clone();
        next.step(&[1.0f32; 2 * ACT_DIM]).unwrap();
        assert_eq!(next.obs, started, "the reset step starts the same episodes, its actions ignored");
        assert_eq!((next.rewards.clone(), next.terminated.clone(), next.truncated.clone()), (vec![0.0; 2], vec![false; 2], vec![false; 2]));
        assert!(next.infos.iter().all(Option::is_none) && next.reset_infos.iter().all(Option::is_some));
        ends += 1;
    }
    assert_eq!(same.episode_counts(), next.episode_counts());
    // Reseeding starts the episode seeds over: the first episode again.
    let first = {
        let mut v = VecEnv::new(panda.clone(), &spec, 2, 1, 3).unwrap();
        v.reset().unwrap();
        v.obs.clone()
    };
    same.reseed(3);
    same.reset().unwrap();
    assert_eq!((same.obs.clone(), ends), (first, 3));
}

#[test]
fn a_blown_up_world_truncates_the_episode_with_a_flag_and_the_next_reset_works() {
    let panda = panda();
    let mut env = env_with(&panda, EnvConfig::default(), SceneConfig::default());
    for (seed, velocity) in [(21, nalgebra::Vector3::new(0.0, 1e6, 0.0)), (22, nalgebra::Vector3::new(f64::NAN, 0.0, 0.0))] {
        let (obs0, _) = env.reset(seed).unwrap();
        let s = env.step(&[0.0; ACT_DIM]).unwrap();
        assert!(s.info.blowup.is_none() && !s.truncated);
        // An absurd velocity pushed into the object: the solver's state runs away.
        let body = env.cell().object().unwrap().body;
        env.cell_mut().world.set_body_velocity(body, velocity, nalgebra::Vector3::zeros()).unwrap();
        let s = env.step(&[0.0; ACT_DIM]).unwrap();
        let b = s.info.blowup.expect("the blow-up is flagged");
        assert!(matches!(b, Blowup::ObjectTooFast { .. } | Blowup::NotFinite), "{b:?}");
        assert!(s.truncated && !s.terminated && !s.info.success);
        assert_eq!(s.reward, 0.0);
        assert!(s.obs.to_vec(ObsLayout::Speed).iter().all(|v| v.is_finite()), "the last sane observation: {:?}", s.obs);
        assert!(matches!(env.step(&[0.0; ACT_DIM]), Err(EnvError::StepAfterDone)));
        // A new world: the next episode steps normally and starts as a fresh env's.
        let (obs, _) = env.reset(seed).unwrap();
        assert_eq!(obs, obs0);
        for _ in 0..20 {
            let s = env.step(&[0.1; ACT_DIM]).unwrap();
            assert!(s.info.blowup.is_none() && s.obs.to_vec(ObsLayout::Speed).iter().all(|v| v.is_finite()));
        }
    }
}
