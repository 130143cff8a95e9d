//! `render`: one frame of the simulated D435i, of the conveyor cell with an
//! episode sampled from `[scene]` or of the reference scene, after some
//! simulated seconds, written with its metadata into a folder.
use std::path::{Path, PathBuf};

use anyhow::Context;
use rand::SeedableRng;

use crate::config::Config;
use crate::render::{cell_scene, reference_scene, Frame, Renderer, RobotVisuals};
use crate::scene::{Cell, ReferenceScene};

/// Which scene `render` draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RenderScene {
    /// The conveyor cell with an episode sampled from [scene] by the seed.
    Cell,
    /// The reference scene of the benchmarks (plane, Panda, belt box, can).
    Reference,
}

/// What `render` wrote.
#[derive(Debug, Clone)]
pub struct RenderReport {
    pub width: u32,
    pub height: u32,
    pub triangles: usize,
    pub segmentation_ids: usize,
    pub files: Vec<PathBuf>,
}

/// Renders `scene` after `time_s` simulated seconds into `out` (rgb.png,
/// depth.png, seg.png, seg.json, camera.json, scene.json, config.toml).
/// `noise` applies the depth noise model whatever the config says.
pub fn render_frame(config: &Config, seed: u64, scene: RenderScene, time_s: f64, noise: bool, out: &Path) -> anyhow::Result<RenderReport> {
    let panda = super::load_panda(config)?;
    let visuals = RobotVisuals::load(&panda.model, config.render.robot_simplify_error_m).context("loading the Panda's visual meshes")?;
    let camera = config.render.camera()?;
    let mut renderer = Renderer::configured(&config.render)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut frame = Frame::default();
    let steps = (time_s / config.physics.dt_s).round() as u64;
    let (spec, scene_json) = match scene {
        RenderScene::Cell => {
            let episode = config.scene.sample(&mut rng);
            let mut cell = Cell::new(&panda, &config.physics)?;
            cell.reset(&episode)?;
            for _ in 0..steps {
                cell.step()?;
            }
            cell.world.forward_kinematics(cell.panda.spawned.handle)?;
            let spec = cell_scene(&cell, &visuals)?;
            renderer.set_scene(&spec)?;
            renderer.render(&cell.world, cell.conveyor.travel_m(), &mut frame)?;
            let json = serde_json::json!({
                "scene": "cell", "seed": seed, "time_s": cell.time_s(), "episode": episode,
                "object_state": cell.object_state()?,
            });
            (spec, json)
        }
        RenderScene::Reference => {
            let (mut world, scene) = ReferenceScene::new_world(&panda, &config.physics)?;
            for _ in 0..steps {
                scene.hold_ready(&mut world)?;
                world.step()?;
            }
            world.forward_kinematics(scene.panda.spawned.handle)?;
            let spec = reference_scene(&scene, &visuals)?;
            renderer.set_scene(&spec)?;
            renderer.render(&world, 0.0, &mut frame)?;
            (spec, serde_json::json!({"scene": "reference", "seed": seed, "time_s": world.time_s()}))
        }
    };
    let mut depth_noise = config.render.depth_noise.clone();
    depth_noise.enabled |= noise;
    crate::render::apply_depth_noise(
        &mut frame.depth_m,
        frame.width as usize,
        frame.height as usize,
        &camera.intrinsics,
        &depth_noise,
        &mut rng,
    );
    let legend = spec.legend()?;
    let extra = [("scene.json", serde_json::to_vec_pretty(&scene_json)?), ("config.toml", config.to_toml().into_bytes())];
    let files = crate::render::write_frame_dir(out, &frame, &camera, config.render.frame_rate_hz, &legend, &extra)?;
    Ok(RenderReport { width: frame.width, height: frame.height, triangles: renderer.triangles(), segmentation_ids: legend.len(), files })
}
