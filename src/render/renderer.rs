//! The renderer: one GL context, one shader, one off-screen target. A scene
//! is uploaded once ([`Renderer::set_scene`]); each frame reads every part's
//! pose from the physics world, draws everything in one pass that writes
//! colour (attachment 0), segmentation ids (attachment 1, `R32UI`) and depth
//! (32-bit float), then reads the three back: RGB8, metric depth (the depth
//! buffer linearized with the camera's planes) and ids, rows top-down.
//!
//! A renderer belongs to the thread that made it (`!Send`, as its context);
//! a worker that renders makes its own. It never steps or changes the world.
use std::collections::HashMap;
use std::sync::Arc;

use nalgebra::{Isometry3, Matrix3, Matrix4, Point3, Vector3};

use super::camera::Camera;
use super::config::{Lighting, RenderConfig, MAX_LIGHTS};
use super::context::{
    ContextInfo, ContextOptions, GlContext, GlRect, MeshId, ProgramId, Sampling, TargetId, TextureId, Uniform, UniformLoc,
};
use super::mesh::{MeshData, NO_UV_THRESHOLD};
use super::noise::PixelRect;
use super::scene_draw::SceneSpec;
use super::segmentation::{encode_seg_id, BACKGROUND_ID};
use super::texture::TextureData;
use super::RenderError;
use crate::physics::{MultiBodyHandle, World};

// The fragment shader's untextured test uses this value.
const _: () = assert!(NO_UV_THRESHOLD == -1.0e5);

// Lighting is evaluated per vertex (Gouraud): llvmpipe runs the fragment
// shader on every covered pixel, and per-pixel lighting cost ~30 ms per
// 1280 x 960 frame here against ~1 ms per vertex. Meshes are fine enough
// (and large flat faces are lit uniformly by directional lights anyway).
const VERTEX_SHADER: &str = r#"#version 330 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec2 a_uv;
layout(location = 3) in vec4 a_color;
uniform mat4 u_clip_from_mesh;
uniform mat4 u_world_from_mesh;
uniform mat3 u_world_normal;
uniform vec4 u_tint;
uniform vec3 u_camera_pos;
uniform vec3 u_ambient;
uniform int u_light_count;
uniform vec3 u_light_dir[2];
uniform vec3 u_light_rgb[2];
uniform float u_specular;
uniform float u_shininess;
uniform vec3 u_scroll;
out vec4 v_diffuse;
out vec3 v_specular;
out vec2 v_uv;
void main() {
    // The belt's top slides along its y by the travel, clamped to the run.
    vec3 p = a_position;
    p.y = clamp(p.y + u_scroll.x, u_scroll.y, u_scroll.z);
    vec3 world = (u_world_from_mesh * vec4(p, 1.0)).xyz;
    vec3 n = normalize(u_world_normal * a_normal);
    vec3 view = normalize(u_camera_pos - world);
    if (dot(n, view) < 0.0) {
        n = -n;
    }
    vec3 light = u_ambient;
    vec3 spec = vec3(0.0);
    for (int i = 0; i < u_light_count; ++i) {
        float d = dot(n, u_light_dir[i]);
        if (d > 0.0) {
            light += u_light_rgb[i] * d;
            spec += u_light_rgb[i] * (u_specular * pow(max(dot(n, normalize(u_light_dir[i] + view)), 0.0), u_shininess));
        }
    }
    v_diffuse = u_tint * a_color * vec4(light, 1.0);
    v_specular = spec;
    v_uv = a_uv;
    gl_Position = u_clip_from_mesh * vec4(p, 1.0);
}
"#;

/// Fragment shader of untextured parts.
const FRAGMENT_PLAIN: &str = r#"#version 330 core
in vec4 v_diffuse;
in vec3 v_specular;
in vec2 v_uv;
uniform uint u_seg_id;
layout(location = 0) out vec4 o_color;
layout(location = 1) out uint o_seg;
void main() {
    o_color = vec4(min(v_diffuse.rgb + v_specular, vec3(1.0)), 1.0);
    o_seg = u_seg_id;
}
"#;

/// Fragment shader of textured parts (vertices with uv below -1e5,
/// `mesh::NO_UV`, ignore the texture).
const FRAGMENT_TEXTURED: &str = r#"#version 330 core
in vec4 v_diffuse;
in vec3 v_specular;
in vec2 v_uv;
uniform sampler2D u_texture;
uniform uint u_seg_id;
layout(location = 0) out vec4 o_color;
layout(location = 1) out uint o_seg;
void main() {
    vec4 c = v_diffuse;
    if (v_uv.x > -1.0e5) {
        c *= texture(u_texture, v_uv);
    }
    o_color = vec4(min(c.rgb + v_specular, vec3(1.0)), 1.0);
    o_seg = u_seg_id;
}
"#;

struct Uniforms {
    clip_from_mesh: Option<UniformLoc>,
    world_from_mesh: Option<UniformLoc>,
    world_normal: Option<UniformLoc>,
    tint: Option<UniformLoc>,
    texture: Option<UniformLoc>,
    scroll: Option<UniformLoc>,
    camera_pos: Option<UniformLoc>,
    ambient: Option<UniformLoc>,
    light_count: Option<UniformLoc>,
    light_dir: Option<UniformLoc>,
    light_rgb: Option<UniformLoc>,
    specular: Option<UniformLoc>,
    shininess: Option<UniformLoc>,
    seg_id: Option<UniformLoc>,
}

impl Uniforms {
    fn of(ctx: &mut GlContext, program: ProgramId) -> Result<Uniforms, RenderError> {
        let mut loc = |name: &str| ctx.uniform_location(program, name);
        Ok(Uniforms {
            clip_from_mesh: loc("u_clip_from_mesh")?,
            world_from_mesh: loc("u_world_from_mesh")?,
            world_normal: loc("u_world_normal")?,
            tint: loc("u_tint")?,
            texture: loc("u_texture")?,
            scroll: loc("u_scroll")?,
            camera_pos: loc("u_camera_pos")?,
            ambient: loc("u_ambient")?,
            light_count: loc("u_light_count")?,
            light_dir: loc("u_light_dir")?,
            light_rgb: loc("u_light_rgb")?,
            specular: loc("u_specular")?,
            shininess: loc("u_shininess")?,
            seg_id: loc("u_seg_id")?,
        })
    }
}

/// One rendered frame, rows top-down (image convention). Reused across
/// frames: `Renderer::read_frame` resizes it once.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// RGB8, 3 bytes per pixel.
    pub rgb: Vec<u8>,
    /// Depth along the optical axis (m); 0 where nothing is in front of the
    /// far plane.
    pub depth_m: Vec<f32>,
    /// Segmentation ids (`render::segmentation`), 0 = background.
    pub seg: Vec<u32>,
}

impl Frame {
    /// Index of pixel (column x, row y).
    pub fn index(&self, x: u32, y: u32) -> usize {
        y as usize * self.width as usize + x as usize
    }
}

/// Metric depth from depth-buffer values: `camera::linearize_depth`,
/// 2 n f / (f + n - (2 d - 1)(f - n)), with the 2 cancelled:
/// n f / (f - d (f - n)), in f32 (the buffer's own precision; relative
/// error ~1e-6, 2 um at 2 m); 0 for the far plane.
#[derive(Debug, Clone, Copy)]
struct DepthLinearizer {
    nf: f32,
    f: f32,
    f_minus_n: f32,
}

impl DepthLinearizer {
    fn new(near_m: f64, far_m: f64) -> DepthLinearizer {
        DepthLinearizer { nf: (near_m * far_m) as f32, f: far_m as f32, f_minus_n: (far_m - near_m) as f32 }
    }

    #[inline]
    fn depth_m(&self, d: f32) -> f32 {
        let z = self.nf / (self.f - d * self.f_minus_n);
        if d < 1.0 {
            z
        } else {
            0.0
        }
    }
}

/// Converts GL rows (bottom-up) into image rows `first_row..` (top-down):
/// RGBA8 to RGB8, depth-buffer values to metres, ids copied.
#[allow(clippy::too_many_arguments)]
fn convert_rows(
    rgba: &[u8],
    raw_depth: &[f32],
    ids: &[u32],
    w: usize,
    h: usize,
    first_row: usize,
    rgb: &mut [u8],
    depth: &mut [f32],
    seg: &mut [u32],
    lin: &DepthLinearizer,
) {
    let rows = depth.len() / w;
    for r in 0..rows {
        let src = (h - 1 - (first_row + r)) * w;
        let dst = r * w;
        convert_row(
            (&rgba[4 * src..4 * (src + w)], &raw_depth[src..src + w], &ids[src..src + w]),
            (&mut rgb[3 * dst..3 * (dst + w)], &mut depth[dst..dst + w], &mut seg[dst..dst + w]),
            lin,
        );
    }
}

/// One row of pixels read back (RGBA8, depth-buffer values, ids) into a
/// frame's row (RGB8, metres, ids); both the same length in pixels.
fn convert_row(from: (&[u8], &[f32], &[u32]), to: (&mut [u8], &mut [f32], &mut [u32]), lin: &DepthLinearizer) {
    let ((rgba, raw_depth, ids), (rgb, depth, seg)) = (from, to);
    for (o, i) in rgb.chunks_exact_mut(3).zip(rgba.chunks_exact(4)) {
        o.copy_from_slice(&i[..3]);
    }
    for (o, &d) in depth.iter_mut().zip(raw_depth) {
        *o = lin.depth_m(d);
    }
    seg.copy_from_slice(ids);
}

/// How the GPU copy of one scene part is drawn.
struct GpuPart {
    /// None for a part with no triangles (nothing to draw).
    mesh: Option<MeshId>,
    texture: Option<TextureId>,
    seg_id: u32,
}

/// An offscreen OSMesa renderer of physics scenes.
pub struct Renderer {
    ctx: GlContext,
    /// Untextured and textured programs with their uniforms.
    programs: [(ProgramId, Uniforms); 2],
    target: TargetId,
    camera: Camera,
    lighting: Lighting,
    background_rgb: [f32; 3],
    scene: SceneSpec,
    parts: Vec<GpuPart>,
    /// GPU meshes and textures of the current scene, keyed by the address of
    /// the shared CPU data (kept alive here, so an address is never reused
    /// while its key is held).
    meshes: HashMap<usize, (Arc<MeshData>, MeshId)>,
    textures: HashMap<(usize, bool), (Arc<TextureData>, TextureId)>,
    link_scratch: HashMap<MultiBodyHandle, Vec<Isometry3<f64>>>,
    poses: Vec<Isometry3<f64>>,
    /// Draw order of the parts (front to back), rebuilt each frame.
    order: Vec<(u8, f64, usize)>,
    raw_rgba: Vec<u8>,
    raw_depth: Vec<f32>,
    raw_ids: Vec<u32>,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer").field("context", self.ctx.info()).field("parts", &self.parts.len()).finish()
    }
}

fn mat4_f32(m: &Matrix4<f64>) -> [f32; 16] {
    let mut out = [0.0f32; 16];
    for (o, v) in out.iter_mut().zip(m.as_slice()) {
        *o = *v as f32;
    }
    out
}

fn mat3_f32(m: &Matrix3<f64>) -> [f32; 9] {
    let mut out = [0.0f32; 9];
    for (o, v) in out.iter_mut().zip(m.as_slice()) {
        *o = *v as f32;
    }
    out
}

impl Renderer {
    /// The renderer of the camera `cfg` describes (its intrinsics and pose,
    /// lights and background), in a context with the default options.
    pub fn configured(cfg: &RenderConfig) -> Result<Renderer, RenderError> {
        Renderer::new(cfg.camera()?, cfg.lighting.clone(), cfg.background_rgb, &ContextOptions::default())
    }

    /// A renderer for `camera` with its own OSMesa context.
    pub fn new(camera: Camera, lighting: Lighting, background_rgb: [f32; 3], options: &ContextOptions) -> Result<Renderer, RenderError> {
        lighting.validate().map_err(|e| RenderError::invalid(e.field.clone(), e.reason))?;
        let mut ctx = GlContext::new(options)?;
        let plain = ctx.create_program(VERTEX_SHADER, FRAGMENT_PLAIN)?;
        let textured = ctx.create_program(VERTEX_SHADER, FRAGMENT_TEXTURED)?;
        let programs = [(plain, Uniforms::of(&mut ctx, plain)?), (textured, Uniforms::of(&mut ctx, textured)?)];
        let target = ctx.create_target(camera.intrinsics.width_px, camera.intrinsics.height_px)?;
        Ok(Renderer {
            ctx,
            programs,
            target,
            camera,
            lighting,
            background_rgb,
            scene: SceneSpec::default(),
            parts: Vec::new(),
            meshes: HashMap::new(),
            textures: HashMap::new(),
            link_scratch: HashMap::new(),
            poses: Vec::new(),
            order: Vec::new(),
            raw_rgba: Vec::new(),
            raw_depth: Vec::new(),
            raw_ids: Vec::new(),
        })
    }

    /// The driver's description of the context.
    pub fn context_info(&self) -> &ContextInfo {
        self.ctx.info()
    }

    /// The camera frames are taken with.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Moves the camera (a new image size gets a new target).
    pub fn set_camera(&mut self, camera: Camera) -> Result<(), RenderError> {
        let size = (camera.intrinsics.width_px, camera.intrinsics.height_px);
        if self.ctx.target_size(self.target)? != size {
            self.target = self.ctx.create_target(size.0, size.1)?;
        }
        self.camera = camera;
        Ok(())
    }

    /// Changes the lights (datasets randomize them per frame).
    pub fn set_lighting(&mut self, lighting: Lighting) -> Result<(), RenderError> {
        lighting.validate().map_err(|e| RenderError::invalid(e.field.clone(), e.reason))?;
        self.lighting = lighting;
        Ok(())
    }

    /// The scene being drawn.
    pub fn scene(&self) -> &SceneSpec {
        &self.scene
    }

    /// Triangles drawn per frame.
    pub fn triangles(&self) -> usize {
        self.scene.triangles()
    }

    /// Uploads a scene. Meshes and textures already on the GPU (the same
    /// `Arc`, e.g. the Panda's between episodes) are kept; those the new
    /// scene no longer uses are freed.
    pub fn set_scene(&mut self, scene: &SceneSpec) -> Result<(), RenderError> {
        let mut parts = Vec::with_capacity(scene.parts.len());
        let mut keep_meshes = HashMap::new();
        let mut keep_textures = HashMap::new();
        for p in &scene.parts {
            let mkey = Arc::as_ptr(&p.mesh) as usize;
            let mesh = if p.mesh.indices.is_empty() {
                None
            } else {
                let id = match keep_meshes.get(&mkey).or_else(|| self.meshes.get(&mkey)) {
                    Some((_, id)) => *id,
                    None => self.ctx.upload_mesh(&p.mesh.vertices, &p.mesh.indices)?,
                };
                keep_meshes.insert(mkey, (p.mesh.clone(), id));
                Some(id)
            };
            let texture = match &p.texture {
                Some(t) => {
                    let tkey = (Arc::as_ptr(t) as usize, p.texture_repeats);
                    let id = match keep_textures.get(&tkey).or_else(|| self.textures.get(&tkey)) {
                        Some((_, id)) => *id,
                        None => {
                            self.ctx.upload_texture(t.width, t.height, &t.rgba, Sampling { repeat: p.texture_repeats, mipmaps: true })?
                        }
                    };
                    keep_textures.insert(tkey, (t.clone(), id));
                    Some(id)
                }
                None => None,
            };
            let seg_id = match p.seg {
                Some(c) => encode_seg_id(c)?,
                None => BACKGROUND_ID,
            };
            parts.push(GpuPart { mesh, texture, seg_id });
        }
        for (key, (_, id)) in self.meshes.drain() {
            if !keep_meshes.contains_key(&key) {
                self.ctx.delete_mesh(id)?;
            }
        }
        for (key, (_, id)) in self.textures.drain() {
            if !keep_textures.contains_key(&key) {
                self.ctx.delete_texture(id)?;
            }
        }
        self.meshes = keep_meshes;
        self.textures = keep_textures;
        self.parts = parts;
        self.scene = scene.clone();
        Ok(())
    }

    /// Draws the scene at the world's current poses (rigid bodies now;
    /// multibody links as of the world's last forward kinematics, i.e. the
    /// start of the last step or the last reset). The belt's cleats are
    /// shifted by `belt_travel_m` (`Conveyor::travel_m`). Parts are drawn
    /// front to back (the belt and then the table last) so hidden pixels
    /// fail the depth test before shading. The GPU may still be working
    /// when this returns; `read_frame` waits for it.
    pub fn draw(&mut self, world: &World, belt_travel_m: f64) -> Result<(), RenderError> {
        self.draw_in(world, belt_travel_m, None)
    }

    /// `draw` into `region` only (the scissor test), the rest of the target kept.
    fn draw_in(&mut self, world: &World, belt_travel_m: f64, region: Option<GlRect>) -> Result<(), RenderError> {
        self.scene.poses(world, belt_travel_m, &mut self.link_scratch, &mut self.poses)?;
        let eye = self.camera.position();
        self.order.clear();
        for (k, (spec, pose)) in self.scene.parts.iter().zip(&self.poses).enumerate() {
            let rank = match spec.role {
                "table" => 2,
                "belt" => 1,
                _ => 0,
            };
            self.order.push((rank, (Point3::from(pose.translation.vector) - eye).norm(), k));
        }
        self.order.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));

        self.ctx.begin(self.target, self.background_rgb, true, region)?;
        let clip_from_world = self.camera.gl_clip_from_world();
        let n = self.lighting.lights.len().min(MAX_LIGHTS);
        let (mut dirs, mut rgbs) = ([0.0f32; 3 * MAX_LIGHTS], [0.0f32; 3 * MAX_LIGHTS]);
        for (k, l) in self.lighting.lights.iter().take(n).enumerate() {
            let d = Vector3::from(l.direction_to_light).normalize();
            for c in 0..3 {
                dirs[3 * k + c] = d[c] as f32;
                rgbs[3 * k + c] = l.color_rgb[c] * l.intensity;
            }
        }
        let ctx = &mut self.ctx;
        for (program, u) in &self.programs {
            ctx.use_program(*program)?;
            ctx.set_uniform(u.camera_pos, Uniform::Vec3([eye.x as f32, eye.y as f32, eye.z as f32]))?;
            ctx.set_uniform(u.ambient, Uniform::Vec3(self.lighting.ambient_rgb))?;
            ctx.set_uniform(u.light_count, Uniform::I32(n as i32))?;
            ctx.set_uniform(u.light_dir, Uniform::Vec3Array(&dirs))?;
            ctx.set_uniform(u.light_rgb, Uniform::Vec3Array(&rgbs))?;
            ctx.set_uniform(u.texture, Uniform::I32(0))?;
        }
        let mut current = usize::MAX;
        for &(_, _, k) in &self.order {
            let (part, spec, pose) = (&self.parts[k], &self.scene.parts[k], &self.poses[k]);
            let Some(mesh) = part.mesh else { continue };
            let which = part.texture.is_some() as usize;
            let (program, u) = &self.programs[which];
            if which != current {
                ctx.use_program(*program)?;
                current = which;
            }
            let world_from_mesh = pose.to_homogeneous();
            ctx.set_uniform(u.clip_from_mesh, Uniform::Mat4(&mat4_f32(&(clip_from_world * world_from_mesh))))?;
            ctx.set_uniform(u.world_from_mesh, Uniform::Mat4(&mat4_f32(&world_from_mesh)))?;
            ctx.set_uniform(u.world_normal, Uniform::Mat3(&mat3_f32(pose.rotation.to_rotation_matrix().matrix())))?;
            ctx.set_uniform(u.tint, Uniform::Vec4(spec.material.tint))?;
            ctx.set_uniform(u.specular, Uniform::F32(spec.material.specular))?;
            ctx.set_uniform(u.shininess, Uniform::F32(spec.material.shininess.max(1.0)))?;
            ctx.set_uniform(u.seg_id, Uniform::U32(part.seg_id))?;
            let scroll = match spec.scroll {
                Some(s) => [belt_travel_m.rem_euclid(s.period_m) as f32, s.min_m as f32, s.max_m as f32],
                None => [0.0, f32::MIN, f32::MAX],
            };
            ctx.set_uniform(u.scroll, Uniform::Vec3(scroll))?;
            if part.texture.is_some() {
                ctx.bind_texture(part.texture)?;
            }
            ctx.draw(mesh)?;
        }
        self.ctx.check("draw")
    }

    /// Waits until the GPU has finished the frame (for timing only:
    /// `read_frame` waits anyway).
    pub fn finish(&mut self) -> Result<(), RenderError> {
        self.ctx.finish()
    }

    /// Reads the last drawn frame into `frame`: RGB8, metric depth, ids.
    pub fn read_frame(&mut self, frame: &mut Frame) -> Result<(), RenderError> {
        self.ctx.read_rgba(self.target, None, &mut self.raw_rgba)?;
        self.ctx.read_depth(self.target, None, &mut self.raw_depth)?;
        self.ctx.read_ids(self.target, None, &mut self.raw_ids)?;
        let (w, h) = (self.camera.intrinsics.width_px as usize, self.camera.intrinsics.height_px as usize);
        frame.width = w as u32;
        frame.height = h as u32;
        frame.rgb.resize(w * h * 3, 0);
        frame.depth_m.resize(w * h, 0.0);
        frame.seg.resize(w * h, 0);
        // Two halves of the image on two threads (llvmpipe's threads are
        // idle now): the conversion costs more than the read-back itself.
        let depth = DepthLinearizer::new(self.camera.near_m, self.camera.far_m);
        let half = h / 2;
        let (rgb_top, rgb_bottom) = frame.rgb.split_at_mut(half * w * 3);
        let (depth_top, depth_bottom) = frame.depth_m.split_at_mut(half * w);
        let (seg_top, seg_bottom) = frame.seg.split_at_mut(half * w);
        let (rgba, raw_depth, ids) = (&self.raw_rgba, &self.raw_depth, &self.raw_ids);
        std::thread::scope(|s| {
            s.spawn(|| convert_rows(rgba, raw_depth, ids, w, h, 0, rgb_top, depth_top, seg_top, &depth));
            convert_rows(rgba, raw_depth, ids, w, h, half, rgb_bottom, depth_bottom, seg_bottom, &depth);
        });
        Ok(())
    }

    /// `draw` then `read_frame`.
    pub fn render(&mut self, world: &World, belt_travel_m: f64, frame: &mut Frame) -> Result<(), RenderError> {
        self.draw(world, belt_travel_m)?;
        self.read_frame(frame)
    }

    /// `render` of the pixels in `rect` only (rows top-down, clipped to the
    /// image): they are drawn, read back and written into `frame`, whose
    /// other pixels keep what an earlier render left there (a frame of
    /// another size is rendered whole). The pixels inside are those a whole
    /// render gives: the scissor test changes which fragments are written,
    /// not their values.
    pub fn render_region(&mut self, world: &World, belt_travel_m: f64, frame: &mut Frame, rect: PixelRect) -> Result<(), RenderError> {
        let (w, h) = (self.camera.intrinsics.width_px as usize, self.camera.intrinsics.height_px as usize);
        let (x0, x1, y0, y1) = (rect.x0.min(w), rect.x1.min(w), rect.y0.min(h), rect.y1.min(h));
        if frame.width as usize != w || frame.height as usize != h || frame.depth_m.len() != w * h {
            return self.render(world, belt_travel_m, frame);
        }
        if x1 <= x0 || y1 <= y0 {
            return Ok(());
        }
        let gl = GlRect { x: x0 as u32, y: (h - y1) as u32, width: (x1 - x0) as u32, height: (y1 - y0) as u32 };
        self.draw_in(world, belt_travel_m, Some(gl))?;
        self.ctx.read_rgba(self.target, Some(gl), &mut self.raw_rgba)?;
        self.ctx.read_depth(self.target, Some(gl), &mut self.raw_depth)?;
        self.ctx.read_ids(self.target, Some(gl), &mut self.raw_ids)?;
        let lin = DepthLinearizer::new(self.camera.near_m, self.camera.far_m);
        let rw = x1 - x0;
        for y in y0..y1 {
            // GL row (bottom-up) of image row y, within the region.
            let src = (y1 - 1 - y) * rw;
            let dst = y * w + x0;
            convert_row(
                (&self.raw_rgba[4 * src..4 * (src + rw)], &self.raw_depth[src..src + rw], &self.raw_ids[src..src + rw]),
                (&mut frame.rgb[3 * dst..3 * (dst + rw)], &mut frame.depth_m[dst..dst + rw], &mut frame.seg[dst..dst + rw]),
                &lin,
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::camera::linearize_depth;

    #[test]
    fn fast_linearization_is_the_formula() {
        let lin = DepthLinearizer::new(0.1, 6.0);
        for d in [0.0f32, 0.5, 0.9, 0.97, 0.99, 0.999] {
            let exact = linearize_depth(d as f64, 0.1, 6.0);
            assert!((lin.depth_m(d) as f64 - exact).abs() < 2e-6 * exact, "{d}: {} vs {exact}", lin.depth_m(d));
        }
        assert_eq!(lin.depth_m(1.0), 0.0);
    }

    #[test]
    fn conversion_flips_rows_and_drops_alpha() {
        let (w, h) = (2, 2);
        let rgba = [1, 2, 3, 255, 4, 5, 6, 255, 7, 8, 9, 255, 10, 11, 12, 255];
        let raw_depth = [1.0, 0.5, 0.0, 1.0];
        let ids = [1, 2, 3, 4];
        let (mut rgb, mut depth, mut seg) = (vec![0u8; 12], vec![0f32; 4], vec![0u32; 4]);
        convert_rows(&rgba, &raw_depth, &ids, w, h, 0, &mut rgb, &mut depth, &mut seg, &DepthLinearizer::new(0.1, 6.0));
        assert_eq!(rgb, vec![7, 8, 9, 10, 11, 12, 1, 2, 3, 4, 5, 6]);
        assert_eq!(seg, vec![3, 4, 1, 2]);
        assert_eq!(depth[1], 0.0);
        assert!((depth[0] - 0.1).abs() < 1e-6);
    }
}
