//! `gen-dataset`: samples conveyor scenes, renders them with the camera and
//! hands the images with their segmentation to `dataset::build_dataset`.
//! Sits above render, scene and dataset; owns only the scene sampling.
//!
//! Each source image: the conveyor cell with 1 to 3 objects (1: 50 %, 2: 35 %,
//! 3: 15 %, mean 1.65, as PAPER.md's test split) on the camera's part of the
//! belt, kinds drawn evenly over the five detector labels, random yaw,
//! carton and cylinder sizes and colours from `[scene]`, objects at least
//! 9 cm apart; the arm at the ready pose or, half the time, reaching over the
//! belt to a random point (so it is sometimes in front of objects); the
//! camera pose jittered by up to 3 cm (and its aim point by 4 cm); the
//! lights' intensity, tint and direction and the ambient level randomized.
use std::path::Path;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::Config;
use crate::dataset::{build_dataset, BuildOptions, DatasetReport, Instance, SourceImage};
use crate::physics::ColliderRef;
use crate::render::object_spec;
use crate::render::{cell_scene, Frame, Renderer, RobotVisuals};
use crate::robot::IkParams;
use crate::robot::Panda;
use crate::robot::{FINGERS_OPEN_M, READY_Q};
use crate::scene::{belt_to_world, BELT_TOP_Z_M};
use crate::scene::{Cell, ObjectKind, ObjectSpec, SceneConfig};
use crate::task::down_with_yaw;

/// The five label classes in equal shares.
const KINDS: [ObjectKind; 5] = [ObjectKind::Apple, ObjectKind::Carton, ObjectKind::Cylinder, ObjectKind::Can, ObjectKind::Prism];

/// What the generator was asked for.
pub struct GenOptions<'a> {
    pub sources: usize,
    pub out: &'a Path,
    pub overwrite: bool,
    pub preview: usize,
    pub seed: u64,
    /// Called after each source image is rendered (progress).
    pub on_source: &'a dyn Fn(),
}

fn sample_object(kind: ObjectKind, scene: &SceneConfig, rng: &mut ChaCha8Rng) -> ObjectSpec {
    let mut cfg = scene.still();
    cfg.objects = vec![kind];
    cfg.sample(rng).object
}

/// Renders `opts.sources` scenes and builds the dataset from them.
pub fn generate(config: &Config, panda: &Panda, opts: &GenOptions<'_>) -> anyhow::Result<DatasetReport> {
    let visuals = RobotVisuals::load(&panda.model, config.render.robot_simplify_error_m)?;
    let mut renderer = Renderer::configured(&config.render)?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut scene_rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x5CE4E);
    let mut frame = Frame::default();
    let physics = config.physics.clone();
    let scene_cfg = config.scene.clone();
    let render_cfg = config.render.clone();
    let mut failure: Option<anyhow::Error> = None;
    let mut made = 0usize;
    let sources = std::iter::from_fn(|| {
        if made >= opts.sources || failure.is_some() {
            return None;
        }
        made += 1;
        let r = (|| -> anyhow::Result<SourceImage> {
            let mut cell = Cell::new(panda, &physics)?;
            // Objects on the part of the belt the camera sees, 9 cm apart.
            let n = match scene_rng.random::<f64>() {
                x if x < 0.5 => 1,
                x if x < 0.85 => 2,
                _ => 3,
            };
            let mut placed: Vec<(Point3<f64>, ObjectKind, ObjectSpec)> = Vec::new();
            let mut tries = 0;
            while placed.len() < n && tries < 200 {
                tries += 1;
                let kind = KINDS[scene_rng.random_range(0..KINDS.len())];
                let p = belt_to_world(scene_rng.random_range(-0.55..0.55), scene_rng.random_range(-0.15..0.15), 0.0);
                if placed.iter().any(|(q, _, _)| (q - p).norm() < 0.09) {
                    continue;
                }
                placed.push((p, kind, sample_object(kind, &scene_cfg, &mut scene_rng)));
            }
            // Half the time the arm reaches over the belt.
            let mut arm = READY_Q;
            if scene_rng.random::<f64>() < 0.5 {
                let target = belt_to_world(
                    scene_rng.random_range(-0.4..0.4),
                    scene_rng.random_range(-0.15..0.15),
                    scene_rng.random_range(0.12..0.35),
                );
                let sol = panda.solve_grasp_ik(
                    &cell.panda.base_pose,
                    &READY_Q,
                    target,
                    Some(down_with_yaw(scene_rng.random_range(-1.5..1.5))),
                    &IkParams::default(),
                );
                arm = std::array::from_fn(|k| sol.q[panda.arm[k]]);
            }
            cell.panda.reset(&mut cell.world, &arm, FINGERS_OPEN_M)?;
            cell.world.forward_kinematics(cell.panda.spawned.handle)?;
            let mut spec = cell_scene(&cell, &visuals)?;
            let mut instances = Vec::new();
            let mut bodies = Vec::new();
            for (i, (p, kind, obj)) in placed.iter().enumerate() {
                let z = BELT_TOP_Z_M + obj.shape.bottom_offset_m();
                let yaw = scene_rng.random_range(0.0..std::f64::consts::TAU);
                let pose = Isometry3::from_parts(Translation3::new(p.x, p.y, z), UnitQuaternion::from_euler_angles(0.0, 0.0, yaw));
                let (body, _) = crate::scene::add_object_body(&mut cell.world, obj, &pose)?;
                spec.parts.push(object_spec(obj, body)?);
                bodies.push(body);
                instances.push(Instance { id: i as u32 + 1, kind: *kind, total_pixels_unoccluded: None });
            }
            // A small camera jitter per image.
            let mut rc = render_cfg.clone();
            for k in 0..3 {
                rc.camera_eye_m[k] += scene_rng.random_range(-0.03..0.03);
                rc.camera_target_m[k] += scene_rng.random_range(-0.04..0.04);
            }
            renderer.set_camera(rc.camera()?)?;
            // Lighting: each light's intensity x [0.7, 1.3], a warm or cool
            // tint of up to 10 %, its direction tilted; ambient x [0.8, 1.2].
            let mut light = render_cfg.lighting.clone();
            let ambient = scene_rng.random_range(0.8f32..1.2);
            light.ambient_rgb.iter_mut().for_each(|c| *c = (*c * ambient).min(1.0));
            for l in light.lights.iter_mut() {
                l.intensity *= scene_rng.random_range(0.7f32..1.3);
                let tint = scene_rng.random_range(-0.1f32..0.1);
                l.color_rgb[0] = (l.color_rgb[0] * (1.0 + tint)).min(1.0);
                l.color_rgb[2] = (l.color_rgb[2] * (1.0 - tint)).min(1.0);
                for d in l.direction_to_light.iter_mut() {
                    *d += scene_rng.random_range(-0.25..0.25);
                }
            }
            renderer.set_lighting(light)?;
            // Each object alone first: its unoccluded pixel count gives the
            // visibility fraction of the full render (labels.min_visibility_fraction).
            let first_object = spec.parts.len() - bodies.len();
            for (k, part) in spec.parts[first_object..].iter().enumerate() {
                renderer.set_scene(&crate::render::SceneSpec { parts: vec![part.clone()] })?;
                renderer.render(&cell.world, cell.conveyor.travel_m(), &mut frame)?;
                let own = crate::render::encode_seg_id(ColliderRef::Body(bodies[k]))?;
                let alone = frame.seg.iter().filter(|id| **id == own).count() as u32;
                instances[k].total_pixels_unoccluded = Some(alone);
            }
            renderer.set_scene(&spec)?;
            renderer.render(&cell.world, cell.conveyor.travel_m(), &mut frame)?;
            // Segmentation ids -> instance ids (everything else is background).
            let mut seg_ids = vec![0u32; frame.seg.len()];
            for (dst, id) in seg_ids.iter_mut().zip(&frame.seg) {
                if let Some(Some(ColliderRef::Body(b))) = crate::render::decode_seg_id(*id) {
                    if let Some(k) = bodies.iter().position(|x| *x == b) {
                        *dst = k as u32 + 1;
                    }
                }
            }
            let rgb = image::RgbImage::from_raw(frame.width, frame.height, frame.rgb.clone())
                .ok_or_else(|| anyhow::anyhow!("frame buffer size mismatch"))?;
            Ok(SourceImage { rgb, seg_ids, instances })
        })();
        (opts.on_source)();
        match r {
            Ok(s) => Some(s),
            Err(e) => {
                failure = Some(e);
                None
            }
        }
    });
    let build = BuildOptions {
        overwrite: opts.overwrite,
        preview_images: opts.preview,
        seed: Some(opts.seed),
        command: Some(std::env::args().collect::<Vec<_>>().join(" ")),
        extra_files: vec![("config.toml".into(), config.to_toml())],
    };
    let report = build_dataset(sources, &config.dataset, &build, &mut rng, opts.out);
    if let Some(e) = failure {
        // A source failed: the dataset would be short; take it away again.
        if let Ok(r) = &report {
            let _ = std::fs::remove_dir_all(&r.dataset_dir);
        }
        return Err(e.context("rendering a source image"));
    }
    Ok(report?)
}
