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
use crate::physics::{BodyHandle, ColliderRef};
use crate::render::object_spec;
use crate::render::{cell_scene, Frame, Renderer, RobotVisuals, SceneSpec};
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
    let renderer = Renderer::configured(&config.render)?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut maker =
        SourceMaker { panda, config, visuals, renderer, rng: ChaCha8Rng::seed_from_u64(opts.seed ^ 0x5CE4E), frame: Frame::default() };
    let mut failure: Option<anyhow::Error> = None;
    let mut made = 0usize;
    let sources = std::iter::from_fn(|| {
        if made >= opts.sources || failure.is_some() {
            return None;
        }
        made += 1;
        let r = maker.next_source();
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

/// An object chosen for a source image, before it is added to the world.
struct Placement {
    /// On the belt's top plane (world, m).
    position_m: Point3<f64>,
    kind: ObjectKind,
    spec: ObjectSpec,
}

/// Samples and renders source images one after another: the scene RNG
/// (every draw of a source in a fixed order), the renderer and its frame.
struct SourceMaker<'a> {
    panda: &'a Panda,
    config: &'a Config,
    visuals: RobotVisuals,
    renderer: Renderer,
    rng: ChaCha8Rng,
    frame: Frame,
}

impl SourceMaker<'_> {
    /// Samples the next scene, renders it and labels its pixels.
    fn next_source(&mut self) -> anyhow::Result<SourceImage> {
        let panda = self.panda;
        let mut cell = Cell::new(panda, &self.config.physics)?;
        let placed = self.place_objects();
        let arm = self.arm_pose(&cell);
        cell.panda.reset(&mut cell.world, &arm, FINGERS_OPEN_M)?;
        cell.world.forward_kinematics(cell.panda.spawned.handle)?;
        let mut spec = cell_scene(&cell, &self.visuals)?;
        let mut instances = Vec::new();
        let mut bodies = Vec::new();
        for (i, placement) in placed.iter().enumerate() {
            let (p, obj) = (placement.position_m, &placement.spec);
            let z = BELT_TOP_Z_M + obj.shape.bottom_offset_m();
            let yaw = self.rng.random_range(0.0..std::f64::consts::TAU);
            let pose = Isometry3::from_parts(Translation3::new(p.x, p.y, z), UnitQuaternion::from_euler_angles(0.0, 0.0, yaw));
            let (body, _) = crate::scene::add_object_body(&mut cell.world, obj, &pose)?;
            spec.parts.push(object_spec(obj, body)?);
            bodies.push(body);
            instances.push(Instance { id: i as u32 + 1, kind: placement.kind, total_pixels_unoccluded: None });
        }
        self.jitter_camera_and_lights()?;
        self.render_labelled(&cell, &spec, &bodies, instances)
    }

    /// One to three objects (1: 50 %, 2: 35 %, 3: 15 %) of evenly drawn
    /// kinds on the part of the belt the camera sees, 9 cm apart.
    fn place_objects(&mut self) -> Vec<Placement> {
        let rng = &mut self.rng;
        let n = match rng.random::<f64>() {
            x if x < 0.5 => 1,
            x if x < 0.85 => 2,
            _ => 3,
        };
        let mut placed: Vec<Placement> = Vec::new();
        let mut tries = 0;
        while placed.len() < n && tries < 200 {
            tries += 1;
            let kind = KINDS[rng.random_range(0..KINDS.len())];
            let p = belt_to_world(rng.random_range(-0.55..0.55), rng.random_range(-0.15..0.15), 0.0);
            if placed.iter().any(|q| (q.position_m - p).norm() < 0.09) {
                continue;
            }
            placed.push(Placement { position_m: p, kind, spec: sample_object(kind, &self.config.scene, rng) });
        }
        placed
    }

    /// The arm's joint angles (rad): the ready pose, or half the time an IK
    /// solution reaching down over the belt to a random point.
    fn arm_pose(&mut self, cell: &Cell) -> [f64; 7] {
        let (panda, rng) = (self.panda, &mut self.rng);
        let mut arm = READY_Q;
        if rng.random::<f64>() < 0.5 {
            let target = belt_to_world(rng.random_range(-0.4..0.4), rng.random_range(-0.15..0.15), rng.random_range(0.12..0.35));
            let sol = panda.solve_grasp_ik(
                &cell.panda.base_pose,
                &READY_Q,
                target,
                Some(down_with_yaw(rng.random_range(-1.5..1.5))),
                &IkParams::default(),
            );
            arm = std::array::from_fn(|k| sol.q[panda.arm[k]]);
        }
        arm
    }

    /// A small camera jitter per image, and the lighting randomized: each
    /// light's intensity x [0.7, 1.3], a warm or cool tint of up to 10 %,
    /// its direction tilted; ambient x [0.8, 1.2].
    fn jitter_camera_and_lights(&mut self) -> anyhow::Result<()> {
        let (render_cfg, rng) = (&self.config.render, &mut self.rng);
        let mut rc = render_cfg.clone();
        for k in 0..3 {
            rc.camera_eye_m[k] += rng.random_range(-0.03..0.03);
            rc.camera_target_m[k] += rng.random_range(-0.04..0.04);
        }
        self.renderer.set_camera(rc.camera()?)?;
        let mut light = render_cfg.lighting.clone();
        let ambient = rng.random_range(0.8f32..1.2);
        light.ambient_rgb.iter_mut().for_each(|c| *c = (*c * ambient).min(1.0));
        for l in light.lights.iter_mut() {
            l.intensity *= rng.random_range(0.7f32..1.3);
            let tint = rng.random_range(-0.1f32..0.1);
            l.color_rgb[0] = (l.color_rgb[0] * (1.0 + tint)).min(1.0);
            l.color_rgb[2] = (l.color_rgb[2] * (1.0 - tint)).min(1.0);
            for d in l.direction_to_light.iter_mut() {
                *d += rng.random_range(-0.25..0.25);
            }
        }
        self.renderer.set_lighting(light)?;
        Ok(())
    }

    /// Renders each object alone (its unoccluded pixel count gives the
    /// visibility fraction of the full render, labels.min_visibility_fraction),
    /// then the whole scene, and maps its segmentation to instance ids
    /// (everything else is background, 0).
    fn render_labelled(
        &mut self,
        cell: &Cell,
        spec: &SceneSpec,
        bodies: &[BodyHandle],
        mut instances: Vec<Instance>,
    ) -> anyhow::Result<SourceImage> {
        let (renderer, frame) = (&mut self.renderer, &mut self.frame);
        let first_object = spec.parts.len() - bodies.len();
        for (k, part) in spec.parts[first_object..].iter().enumerate() {
            renderer.set_scene(&SceneSpec { parts: vec![part.clone()] })?;
            renderer.render(&cell.world, cell.conveyor.travel_m(), frame)?;
            let own = crate::render::encode_seg_id(ColliderRef::Body(bodies[k]))?;
            let alone = frame.seg.iter().filter(|id| **id == own).count() as u32;
            instances[k].total_pixels_unoccluded = Some(alone);
        }
        renderer.set_scene(spec)?;
        renderer.render(&cell.world, cell.conveyor.travel_m(), frame)?;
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
    }
}
