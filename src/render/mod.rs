//! A GPU-free RGB-D camera: offscreen OpenGL on OSMesa (Mesa's llvmpipe, no
//! GPU, no display) drawing the physics scene as the simulated RealSense
//! D435i sees it, with RGB, metric depth and segmentation ids per frame.
//!
//! - [`context`]: the OSMesa context and a small safe GL API (the only file
//!   of this module with `unsafe`);
//! - [`camera`]: intrinsics, pose, the pinhole `project` / `deproject` used
//!   by both rendering and localization, depth linearization, 20 Hz clock;
//! - [`mesh`], [`texture`]: CPU meshes (primitives, OBJ), images
//!   (files, procedural labels, belt and table);
//! - [`scene_draw`]: what to draw and where its pose comes from;
//! - [`renderer`]: upload once, one pass per frame, read-back;
//! - [`segmentation`], [`noise`], [`output`]: ids and legend, the optional
//!   depth noise, the files of a frame.
//!
//! This layer reads worlds and never steps or changes them.
#[allow(unsafe_code)]
mod context;

mod camera;
mod config;
mod error;
mod mesh;
mod noise;
mod output;
mod renderer;
mod scene_draw;
mod segmentation;
mod texture;

pub use camera::{look_at, Camera, Intrinsics, GRASP_REGION_MAX_M, GRASP_REGION_MIN_M};
pub use config::{DirectionalLight, Lighting, RenderConfig};
pub use context::{ContextInfo, ContextOptions, GlContext};
pub use error::RenderError;
pub use mesh::{box_mesh, sphere_mesh, BoxUv};
pub use noise::{apply_depth_noise, apply_depth_noise_in, DepthNoise, PixelRect};
pub use output::write_frame_dir;
pub use renderer::{Frame, Renderer};
pub use scene_draw::{
    cell_scene, object_spec, primitive_spec, reference_scene, DrawSpec, Material, PoseSource, RobotVisuals, SceneSpec, BELT_PERIOD_M,
};
pub use segmentation::{decode_seg_id, encode_seg_id};
