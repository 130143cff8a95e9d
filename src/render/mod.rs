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
pub mod context;

pub mod camera;
pub mod config;
mod error;
pub mod mesh;
pub mod noise;
pub mod output;
pub mod renderer;
pub mod scene_draw;
pub mod segmentation;
pub mod texture;

pub use camera::{Camera, FrameClock, Intrinsics};
pub use config::{DirectionalLight, Lighting, RenderConfig};
pub use context::{ContextOptions, GlContext};
pub use error::RenderError;
pub use noise::DepthNoise;
pub use renderer::{Frame, Renderer};
pub use scene_draw::{cell_scene, reference_scene, RobotVisuals, SceneSpec};
