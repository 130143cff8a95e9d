//! The OpenGL context: one OSMesa (Mesa llvmpipe, no GPU, no display) core
//! profile 3.3 context owned by [`GlContext`], and the small safe GL API the
//! renderer draws with (programs, meshes, textures, an off-screen target with
//! colour, segmentation and depth attachments, read-back).
//!
//! This is the only file of `render/` with `unsafe`: the OSMesa calls (bound
//! by bindgen from `GL/osmesa.h` and loaded with `dlopen` at run time, see
//! build.rs) and every `glow` call, each with a `// SAFETY:` line. The safe
//! methods check sizes and ids before they reach GL, so bad input is an
//! error, never an out-of-bounds read by the driver. GPU objects live inside
//! the context and callers hold `Copy` ids; `Drop` deletes them and destroys
//! the context. A context is bound to the thread that created it (`!Send`);
//! several contexts may live in one thread (each call makes its own current)
//! or in several threads. This module knows nothing of scenes or cameras.
use std::ffi::c_void;
use std::path::PathBuf;
use std::ptr::NonNull;

use glow::HasContext;
use serde::Serialize;

use super::mesh::Vertex;
use super::RenderError;

#[allow(non_upper_case_globals, non_camel_case_types, non_snake_case, dead_code, clippy::all)]
mod ffi {
    include!(concat!(env!("OUT_DIR"), "/osmesa.rs"));
}

/// Names tried, in order, when no library path is given: Debian 12's
/// libosmesa6 ships `libOSMesa.so.8`; older Mesa shipped `.so.6`.
pub const OSMESA_LIBRARY_NAMES: [&str; 3] = ["libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"];

/// glibc's `RTLD_NODELETE` (dlfcn.h), which libloading does not export.
const RTLD_NODELETE: i32 = 0x1000;

/// How to create a context.
#[derive(Debug, Clone, Default)]
pub struct ContextOptions {
    /// The OSMesa library to load (default: [`OSMESA_LIBRARY_NAMES`] in order).
    pub library: Option<PathBuf>,
}

/// What the driver says about itself.
#[derive(Debug, Clone, Serialize)]
pub struct ContextInfo {
    /// `GL_VERSION`, e.g. "4.5 (Core Profile) Mesa 22.3.6".
    pub gl_version: String,
    /// `GL_RENDERER`, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)".
    pub gl_renderer: String,
    /// The library that was loaded.
    pub library: String,
    /// Largest render-target side the driver accepts (px).
    pub max_size_px: u32,
}

/// A linked shader program of one context.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProgramId(usize);
/// A mesh (vertex array, vertex and index buffers) of one context.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MeshId(usize);
/// An RGBA8 texture of one context.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TextureId(usize);
/// An off-screen target (RGBA8 colour, R32UI segmentation, 32-bit float depth).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TargetId(usize);
/// A uniform's location in a program.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UniformLoc(glow::NativeUniformLocation);

/// A uniform value.
#[derive(Debug, Clone, Copy)]
pub enum Uniform<'a> {
    F32(f32),
    I32(i32),
    U32(u32),
    Vec2([f32; 2]),
    Vec3([f32; 3]),
    Vec4([f32; 4]),
    /// `vec3 name[n]`: 3 n floats.
    Vec3Array(&'a [f32]),
    /// Column-major.
    Mat3(&'a [f32; 9]),
    /// Column-major.
    Mat4(&'a [f32; 16]),
}

/// How a texture is sampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sampling {
    /// Repeat outside [0, 1] (else clamp to the edge).
    pub repeat: bool,
    /// Trilinear mipmapping (else bilinear).
    pub mipmaps: bool,
}

struct MeshRec {
    vao: glow::NativeVertexArray,
    vbo: glow::NativeBuffer,
    ebo: glow::NativeBuffer,
    index_count: i32,
}

struct TargetRec {
    fbo: glow::NativeFramebuffer,
    renderbuffers: [glow::NativeRenderbuffer; 3],
    width: u32,
    height: u32,
}

/// One OSMesa context and the GL objects created in it.
pub struct GlContext {
    gl: glow::Context,
    raw: NonNull<ffi::osmesa_context>,
    lib: ffi::OsMesaLib,
    /// The 1 x 1 RGBA default framebuffer OSMesa is bound to; drawing goes
    /// to targets. Boxed so its address stays fixed while the context lives.
    default_buffer: Box<[u8; 4]>,
    info: ContextInfo,
    programs: Vec<Option<glow::NativeProgram>>,
    meshes: Vec<Option<MeshRec>>,
    textures: Vec<Option<glow::NativeTexture>>,
    targets: Vec<Option<TargetRec>>,
}

// SAFETY: OSMesa binds a context to the thread that makes it current, and
// every method of GlContext (drop included) first makes it current on the
// calling thread (`make_current`); `&mut self` keeps two threads from using
// one context at once. Moved to another thread, a context is therefore made
// current there before its next GL call. It is not `Sync`.
unsafe impl Send for GlContext {}

impl std::fmt::Debug for GlContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GlContext").field("info", &self.info).field("meshes", &self.meshes.len()).finish()
    }
}

fn load_library(options: &ContextOptions) -> Result<(ffi::OsMesaLib, String), RenderError> {
    let candidates: Vec<PathBuf> = match &options.library {
        Some(p) => vec![p.clone()],
        None => OSMESA_LIBRARY_NAMES.iter().map(PathBuf::from).collect(),
    };
    let mut failures = Vec::new();
    for name in &candidates {
        // SAFETY: dlopen of Mesa's libOSMesa runs its ELF initialisers, which
        // only set up Mesa's own state; the generated loader then resolves the
        // five symbols with the signatures bindgen read from GL/osmesa.h.
        // RTLD_NODELETE keeps Mesa mapped after the last context is gone (its
        // driver threads and atexit handlers must never outlive its code).
        let opened = unsafe {
            libloading::os::unix::Library::open(
                Some(name),
                libloading::os::unix::RTLD_NOW | libloading::os::unix::RTLD_LOCAL | RTLD_NODELETE,
            )
            .and_then(|lib| ffi::OsMesaLib::from_library(lib))
        };
        match opened {
            Ok(lib) => return Ok((lib, name.display().to_string())),
            Err(e) => failures.push(format!("{}: {e}", name.display())),
        }
    }
    Err(RenderError::Context { reason: format!("libOSMesa could not be loaded ({})", failures.join("; ")) })
}

fn gl_error_name(code: u32) -> &'static str {
    match code {
        glow::INVALID_ENUM => "GL_INVALID_ENUM",
        glow::INVALID_VALUE => "GL_INVALID_VALUE",
        glow::INVALID_OPERATION => "GL_INVALID_OPERATION",
        glow::INVALID_FRAMEBUFFER_OPERATION => "GL_INVALID_FRAMEBUFFER_OPERATION",
        glow::OUT_OF_MEMORY => "GL_OUT_OF_MEMORY",
        _ => "unknown GL error",
    }
}

impl GlContext {
    /// Loads libOSMesa and creates a core-profile 3.3 context, current on
    /// this thread. llvmpipe reads `LP_NUM_THREADS` here (see docs/design/render.md).
    pub fn new(options: &ContextOptions) -> Result<GlContext, RenderError> {
        let (lib, library) = load_library(options)?;
        let attribs: [i32; 15] = [
            ffi::OSMESA_FORMAT as i32,
            ffi::OSMESA_RGBA as i32,
            ffi::OSMESA_DEPTH_BITS as i32,
            0,
            ffi::OSMESA_STENCIL_BITS as i32,
            0,
            ffi::OSMESA_ACCUM_BITS as i32,
            0,
            ffi::OSMESA_PROFILE as i32,
            ffi::OSMESA_CORE_PROFILE as i32,
            ffi::OSMESA_CONTEXT_MAJOR_VERSION as i32,
            3,
            ffi::OSMESA_CONTEXT_MINOR_VERSION as i32,
            3,
            0,
        ];
        // SAFETY: `attribs` is a zero-terminated attribute list that outlives
        // the call; a null share list is allowed. A null result is handled.
        let raw = unsafe { lib.OSMesaCreateContextAttribs(attribs.as_ptr(), std::ptr::null_mut()) };
        let raw = NonNull::new(raw).ok_or_else(|| RenderError::Context {
            reason: format!("OSMesaCreateContextAttribs (core profile 3.3) returned null with {library}"),
        })?;
        let mut default_buffer = Box::new([0u8; 4]);
        // SAFETY: `raw` is the live context just created; the buffer is 1 x 1
        // RGBA bytes, heap-allocated and kept in the returned value (or
        // destroyed with the context below on failure).
        let ok = unsafe { lib.OSMesaMakeCurrent(raw.as_ptr(), default_buffer.as_mut_ptr().cast::<c_void>(), glow::UNSIGNED_BYTE, 1, 1) };
        if ok == 0 {
            // SAFETY: the context is live and not used after this.
            unsafe { lib.OSMesaDestroyContext(raw.as_ptr()) };
            return Err(RenderError::Context { reason: "OSMesaMakeCurrent failed".into() });
        }
        // SAFETY: the context is current on this thread, as glow's constructor
        // (which queries GL_VERSION) requires; OSMesaGetProcAddress takes a
        // NUL-terminated name and returns null for unknown functions.
        let gl = unsafe {
            glow::Context::from_loader_function_cstr(|name| {
                lib.OSMesaGetProcAddress(name.as_ptr()).map(|f| f as *const c_void).unwrap_or(std::ptr::null())
            })
        };
        // SAFETY: plain queries on the current context.
        let (gl_version, gl_renderer, major, minor, max_rb, max_vp) = unsafe {
            let mut vp = [0i32; 2];
            gl.get_parameter_i32_slice(glow::MAX_VIEWPORT_DIMS, &mut vp);
            (
                gl.get_parameter_string(glow::VERSION),
                gl.get_parameter_string(glow::RENDERER),
                gl.get_parameter_i32(glow::MAJOR_VERSION),
                gl.get_parameter_i32(glow::MINOR_VERSION),
                gl.get_parameter_i32(glow::MAX_RENDERBUFFER_SIZE),
                vp[0].min(vp[1]),
            )
        };
        let info = ContextInfo { gl_version, gl_renderer, library, max_size_px: max_rb.min(max_vp).max(0) as u32 };
        let ctx = GlContext {
            gl,
            raw,
            lib,
            default_buffer,
            info,
            programs: Vec::new(),
            meshes: Vec::new(),
            textures: Vec::new(),
            targets: Vec::new(),
        };
        if (major, minor) < (3, 3) {
            return Err(RenderError::Context {
                reason: format!("the driver gave GL {major}.{minor} ({}), 3.3 core is needed", ctx.info.gl_version),
            });
        }
        Ok(ctx)
    }

    /// What the driver reported at creation.
    pub fn info(&self) -> &ContextInfo {
        &self.info
    }

    /// Makes this context current on the calling thread if it is not already
    /// (several contexts may share a thread). Every method below calls it.
    pub fn make_current(&mut self) -> Result<(), RenderError> {
        // SAFETY: a query with no arguments.
        let current = unsafe { self.lib.OSMesaGetCurrentContext() };
        if current == self.raw.as_ptr() {
            return Ok(());
        }
        // SAFETY: `raw` is live; the 1 x 1 buffer is owned by self and outlives
        // the binding (it is dropped only after the context is destroyed).
        let ok = unsafe {
            self.lib.OSMesaMakeCurrent(self.raw.as_ptr(), self.default_buffer.as_mut_ptr().cast::<c_void>(), glow::UNSIGNED_BYTE, 1, 1)
        };
        if ok == 0 {
            return Err(RenderError::Context { reason: "OSMesaMakeCurrent failed".into() });
        }
        Ok(())
    }

    /// The first pending GL error, if any (all pending ones are cleared).
    pub fn check(&mut self, call: &'static str) -> Result<(), RenderError> {
        self.make_current()?;
        let mut first = None;
        for _ in 0..16 {
            // SAFETY: glGetError on the current context.
            let code = unsafe { self.gl.get_error() };
            if code == glow::NO_ERROR {
                break;
            }
            first.get_or_insert(code);
        }
        match first {
            None => Ok(()),
            Some(code) => Err(RenderError::Gl { call, message: format!("{} (0x{code:04x})", gl_error_name(code)) }),
        }
    }

    /// Compiles and links a vertex + fragment program.
    pub fn create_program(&mut self, vertex_src: &str, fragment_src: &str) -> Result<ProgramId, RenderError> {
        self.make_current()?;
        let gl = &self.gl;
        // SAFETY: shader and program objects are created, checked and deleted
        // on the current context; sources are plain strings glow copies.
        let program = unsafe {
            let mut shaders = Vec::with_capacity(2);
            for (stage, kind, src) in [("vertex", glow::VERTEX_SHADER, vertex_src), ("fragment", glow::FRAGMENT_SHADER, fragment_src)] {
                let shader = gl.create_shader(kind).map_err(|log| RenderError::Shader { stage, log })?;
                gl.shader_source(shader, src);
                gl.compile_shader(shader);
                if !gl.get_shader_compile_status(shader) {
                    let log = gl.get_shader_info_log(shader);
                    gl.delete_shader(shader);
                    for s in shaders {
                        gl.delete_shader(s);
                    }
                    return Err(RenderError::Shader { stage, log });
                }
                shaders.push(shader);
            }
            let program = gl.create_program().map_err(|log| RenderError::Shader { stage: "program", log })?;
            for &s in &shaders {
                gl.attach_shader(program, s);
            }
            gl.link_program(program);
            let linked = gl.get_program_link_status(program);
            for s in shaders {
                gl.detach_shader(program, s);
                gl.delete_shader(s);
            }
            if !linked {
                let log = gl.get_program_info_log(program);
                gl.delete_program(program);
                return Err(RenderError::Shader { stage: "link", log });
            }
            program
        };
        self.programs.push(Some(program));
        Ok(ProgramId(self.programs.len() - 1))
    }

    fn program(&self, id: ProgramId) -> Result<glow::NativeProgram, RenderError> {
        self.programs
            .get(id.0)
            .copied()
            .flatten()
            .ok_or_else(|| RenderError::invalid("program id", format!("{id:?} is not a program of this context")))
    }

    /// The location of a uniform (None when the program does not use it).
    pub fn uniform_location(&mut self, program: ProgramId, name: &str) -> Result<Option<UniformLoc>, RenderError> {
        let p = self.program(program)?;
        self.make_current()?;
        // SAFETY: `p` is a live program of this (current) context.
        Ok(unsafe { self.gl.get_uniform_location(p, name) }.map(UniformLoc))
    }

    /// Makes `program` the one that draws and that `set_uniform` writes to.
    pub fn use_program(&mut self, program: ProgramId) -> Result<(), RenderError> {
        let p = self.program(program)?;
        self.make_current()?;
        // SAFETY: `p` is a live program of this context.
        unsafe { self.gl.use_program(Some(p)) };
        Ok(())
    }

    /// Sets a uniform of the program in use. A `None` location is ignored.
    pub fn set_uniform(&mut self, loc: Option<UniformLoc>, value: Uniform<'_>) -> Result<(), RenderError> {
        let Some(UniformLoc(loc)) = loc else { return Ok(()) };
        if let Uniform::Vec3Array(v) = value {
            if v.len() % 3 != 0 {
                return Err(RenderError::invalid("uniform vec3 array", format!("{} floats is not a multiple of 3", v.len())));
            }
        }
        self.make_current()?;
        let l = Some(&loc);
        // SAFETY: uniform writes on the current context; slices are borrowed
        // for the call and their lengths match the declared GLSL types.
        unsafe {
            match value {
                Uniform::F32(x) => self.gl.uniform_1_f32(l, x),
                Uniform::I32(x) => self.gl.uniform_1_i32(l, x),
                Uniform::U32(x) => self.gl.uniform_1_u32(l, x),
                Uniform::Vec2(v) => self.gl.uniform_2_f32(l, v[0], v[1]),
                Uniform::Vec3(v) => self.gl.uniform_3_f32(l, v[0], v[1], v[2]),
                Uniform::Vec4(v) => self.gl.uniform_4_f32(l, v[0], v[1], v[2], v[3]),
                Uniform::Vec3Array(v) => self.gl.uniform_3_f32_slice(l, v),
                Uniform::Mat3(m) => self.gl.uniform_matrix_3_f32_slice(l, false, m),
                Uniform::Mat4(m) => self.gl.uniform_matrix_4_f32_slice(l, false, m),
            }
        }
        Ok(())
    }

    /// Uploads an indexed triangle mesh (`indices` in triples, each below
    /// `vertices.len()`).
    pub fn upload_mesh(&mut self, vertices: &[Vertex], indices: &[u32]) -> Result<MeshId, RenderError> {
        if indices.is_empty() || indices.len() % 3 != 0 {
            return Err(RenderError::invalid("mesh", format!("{} indices is not a positive multiple of 3", indices.len())));
        }
        if let Some(&bad) = indices.iter().find(|&&i| i as usize >= vertices.len()) {
            return Err(RenderError::invalid("mesh", format!("index {bad} >= {} vertices", vertices.len())));
        }
        let index_count = i32::try_from(indices.len()).map_err(|_| RenderError::invalid("mesh", "too many indices"))?;
        self.make_current()?;
        // SAFETY: Vertex is #[repr(C)] of 12 f32 (48 bytes, no padding, checked
        // below at compile time), so its slice may be read as bytes.
        let vertex_bytes = unsafe { std::slice::from_raw_parts(vertices.as_ptr().cast::<u8>(), std::mem::size_of_val(vertices)) };
        // SAFETY: u32 has no padding; read as bytes.
        let index_bytes = unsafe { std::slice::from_raw_parts(indices.as_ptr().cast::<u8>(), std::mem::size_of_val(indices)) };
        let gl = &self.gl;
        let stride = std::mem::size_of::<Vertex>() as i32;
        // SAFETY: objects are created on the current context; buffer data is
        // copied by GL during the calls; attribute offsets lie inside Vertex.
        let rec = unsafe {
            let vao = gl.create_vertex_array().map_err(|m| RenderError::Gl { call: "glGenVertexArrays", message: m })?;
            let vbo = gl.create_buffer().map_err(|m| RenderError::Gl { call: "glGenBuffers", message: m })?;
            let ebo = gl.create_buffer().map_err(|m| RenderError::Gl { call: "glGenBuffers", message: m })?;
            gl.bind_vertex_array(Some(vao));
            gl.bind_buffer(glow::ARRAY_BUFFER, Some(vbo));
            gl.buffer_data_u8_slice(glow::ARRAY_BUFFER, vertex_bytes, glow::STATIC_DRAW);
            gl.bind_buffer(glow::ELEMENT_ARRAY_BUFFER, Some(ebo));
            gl.buffer_data_u8_slice(glow::ELEMENT_ARRAY_BUFFER, index_bytes, glow::STATIC_DRAW);
            for (loc, size, offset) in [(0u32, 3i32, 0i32), (1, 3, 12), (2, 2, 24), (3, 4, 32)] {
                gl.enable_vertex_attrib_array(loc);
                gl.vertex_attrib_pointer_f32(loc, size, glow::FLOAT, false, stride, offset);
            }
            gl.bind_vertex_array(None);
            MeshRec { vao, vbo, ebo, index_count }
        };
        self.check("upload_mesh")?;
        let slot = self.meshes.iter().position(Option::is_none);
        Ok(MeshId(match slot {
            Some(i) => {
                self.meshes[i] = Some(rec);
                i
            }
            None => {
                self.meshes.push(Some(rec));
                self.meshes.len() - 1
            }
        }))
    }

    /// Frees a mesh; its id may be reused by a later upload.
    pub fn delete_mesh(&mut self, id: MeshId) -> Result<(), RenderError> {
        let rec = self
            .meshes
            .get_mut(id.0)
            .and_then(Option::take)
            .ok_or_else(|| RenderError::invalid("mesh id", format!("{id:?} is not a mesh of this context")))?;
        self.make_current()?;
        // SAFETY: the objects belong to this context and are not used again.
        unsafe {
            self.gl.delete_vertex_array(rec.vao);
            self.gl.delete_buffer(rec.vbo);
            self.gl.delete_buffer(rec.ebo);
        }
        Ok(())
    }

    /// Uploads an RGBA8 image (rows top to bottom; texture coordinate v = 0
    /// is the first row).
    pub fn upload_texture(&mut self, width: u32, height: u32, rgba: &[u8], sampling: Sampling) -> Result<TextureId, RenderError> {
        if width == 0 || height == 0 || width > self.info.max_size_px || height > self.info.max_size_px {
            return Err(RenderError::invalid("texture", format!("size {width} x {height} px is not in 1..={}", self.info.max_size_px)));
        }
        if rgba.len() != width as usize * height as usize * 4 {
            return Err(RenderError::invalid("texture", format!("{} bytes for {width} x {height} RGBA", rgba.len())));
        }
        self.make_current()?;
        let gl = &self.gl;
        // SAFETY: the texture is created on the current context; `rgba` holds
        // exactly width * height * 4 bytes (checked above) and is copied by GL
        // with unpack alignment 1.
        let tex = unsafe {
            let tex = gl.create_texture().map_err(|m| RenderError::Gl { call: "glGenTextures", message: m })?;
            gl.bind_texture(glow::TEXTURE_2D, Some(tex));
            gl.pixel_store_i32(glow::UNPACK_ALIGNMENT, 1);
            gl.tex_image_2d(
                glow::TEXTURE_2D,
                0,
                glow::RGBA8 as i32,
                width as i32,
                height as i32,
                0,
                glow::RGBA,
                glow::UNSIGNED_BYTE,
                glow::PixelUnpackData::Slice(Some(rgba)),
            );
            let wrap = if sampling.repeat { glow::REPEAT } else { glow::CLAMP_TO_EDGE } as i32;
            gl.tex_parameter_i32(glow::TEXTURE_2D, glow::TEXTURE_WRAP_S, wrap);
            gl.tex_parameter_i32(glow::TEXTURE_2D, glow::TEXTURE_WRAP_T, wrap);
            gl.tex_parameter_i32(glow::TEXTURE_2D, glow::TEXTURE_MAG_FILTER, glow::LINEAR as i32);
            if sampling.mipmaps {
                gl.generate_mipmap(glow::TEXTURE_2D);
                gl.tex_parameter_i32(glow::TEXTURE_2D, glow::TEXTURE_MIN_FILTER, glow::LINEAR_MIPMAP_LINEAR as i32);
            } else {
                gl.tex_parameter_i32(glow::TEXTURE_2D, glow::TEXTURE_MIN_FILTER, glow::LINEAR as i32);
            }
            gl.bind_texture(glow::TEXTURE_2D, None);
            tex
        };
        self.check("upload_texture")?;
        let slot = self.textures.iter().position(Option::is_none);
        Ok(TextureId(match slot {
            Some(i) => {
                self.textures[i] = Some(tex);
                i
            }
            None => {
                self.textures.push(Some(tex));
                self.textures.len() - 1
            }
        }))
    }

    /// Frees a texture; its id may be reused.
    pub fn delete_texture(&mut self, id: TextureId) -> Result<(), RenderError> {
        let tex = self
            .textures
            .get_mut(id.0)
            .and_then(Option::take)
            .ok_or_else(|| RenderError::invalid("texture id", format!("{id:?} is not a texture of this context")))?;
        self.make_current()?;
        // SAFETY: the texture belongs to this context and is not used again.
        unsafe { self.gl.delete_texture(tex) };
        Ok(())
    }

    /// Binds a texture (or none) to texture unit 0.
    pub fn bind_texture(&mut self, id: Option<TextureId>) -> Result<(), RenderError> {
        let tex = match id {
            Some(id) => Some(
                self.textures
                    .get(id.0)
                    .copied()
                    .flatten()
                    .ok_or_else(|| RenderError::invalid("texture id", format!("{id:?} is not a texture of this context")))?,
            ),
            None => None,
        };
        self.make_current()?;
        // SAFETY: the texture (if any) is live in this context.
        unsafe {
            self.gl.active_texture(glow::TEXTURE0);
            self.gl.bind_texture(glow::TEXTURE_2D, tex);
        }
        Ok(())
    }

    /// An off-screen target of `width` x `height` px: colour attachment 0
    /// RGBA8, attachment 1 R32UI (segmentation ids), 32-bit float depth.
    pub fn create_target(&mut self, width: u32, height: u32) -> Result<TargetId, RenderError> {
        if width == 0 || height == 0 || width > self.info.max_size_px || height > self.info.max_size_px {
            return Err(RenderError::invalid("image size", format!("{width} x {height} px is not in 1..={}", self.info.max_size_px)));
        }
        self.make_current()?;
        let gl = &self.gl;
        // SAFETY: framebuffer and renderbuffers are created and attached on
        // the current context with sizes checked against the driver's limits.
        let (rec, status) = unsafe {
            let fbo = gl.create_framebuffer().map_err(|m| RenderError::Gl { call: "glGenFramebuffers", message: m })?;
            gl.bind_framebuffer(glow::FRAMEBUFFER, Some(fbo));
            let mut rbs = Vec::with_capacity(3);
            for (format, attachment) in [
                (glow::RGBA8, glow::COLOR_ATTACHMENT0),
                (glow::R32UI, glow::COLOR_ATTACHMENT1),
                (glow::DEPTH_COMPONENT32F, glow::DEPTH_ATTACHMENT),
            ] {
                let rb = gl.create_renderbuffer().map_err(|m| RenderError::Gl { call: "glGenRenderbuffers", message: m })?;
                gl.bind_renderbuffer(glow::RENDERBUFFER, Some(rb));
                gl.renderbuffer_storage(glow::RENDERBUFFER, format, width as i32, height as i32);
                gl.framebuffer_renderbuffer(glow::FRAMEBUFFER, attachment, glow::RENDERBUFFER, Some(rb));
                rbs.push(rb);
            }
            gl.draw_buffers(&[glow::COLOR_ATTACHMENT0, glow::COLOR_ATTACHMENT1]);
            let status = gl.check_framebuffer_status(glow::FRAMEBUFFER);
            gl.bind_renderbuffer(glow::RENDERBUFFER, None);
            (TargetRec { fbo, renderbuffers: [rbs[0], rbs[1], rbs[2]], width, height }, status)
        };
        self.targets.push(Some(rec));
        let id = TargetId(self.targets.len() - 1);
        if status != glow::FRAMEBUFFER_COMPLETE {
            return Err(RenderError::Gl { call: "glCheckFramebufferStatus", message: format!("incomplete framebuffer (0x{status:04x})") });
        }
        self.check("create_target")?;
        Ok(id)
    }

    fn target(&self, id: TargetId) -> Result<&TargetRec, RenderError> {
        self.targets
            .get(id.0)
            .and_then(Option::as_ref)
            .ok_or_else(|| RenderError::invalid("target id", format!("{id:?} is not a target of this context")))
    }

    /// Size of a target (px).
    pub fn target_size(&self, id: TargetId) -> Result<(u32, u32), RenderError> {
        self.target(id).map(|t| (t.width, t.height))
    }

    /// Binds a target for drawing and clears it: colour to `clear_rgb`,
    /// segmentation to 0, depth to 1 (the far plane). Depth test on, back
    /// faces culled when `cull_back_faces`. With `region` (x, y, width,
    /// height in GL pixels, rows bottom-up) clearing and drawing touch only
    /// that rectangle (the scissor test), the rest of the target is kept.
    pub fn begin(&mut self, id: TargetId, clear_rgb: [f32; 3], cull_back_faces: bool, region: Option<GlRect>) -> Result<(), RenderError> {
        let (fbo, w, h) = {
            let t = self.target(id)?;
            (t.fbo, t.width, t.height)
        };
        self.make_current()?;
        let gl = &self.gl;
        // SAFETY: state changes and clears on the current context; `fbo` is
        // a live, complete framebuffer of it.
        unsafe {
            gl.bind_framebuffer(glow::FRAMEBUFFER, Some(fbo));
            gl.draw_buffers(&[glow::COLOR_ATTACHMENT0, glow::COLOR_ATTACHMENT1]);
            gl.viewport(0, 0, w as i32, h as i32);
            gl.disable(glow::BLEND);
            gl.disable(glow::DITHER);
            gl.enable(glow::DEPTH_TEST);
            gl.depth_func(glow::LESS);
            gl.depth_mask(true);
            if cull_back_faces {
                gl.enable(glow::CULL_FACE);
                gl.cull_face(glow::BACK);
                gl.front_face(glow::CCW);
            } else {
                gl.disable(glow::CULL_FACE);
            }
            match region {
                Some(r) => {
                    gl.enable(glow::SCISSOR_TEST);
                    gl.scissor(r.x as i32, r.y as i32, r.width as i32, r.height as i32);
                }
                None => gl.disable(glow::SCISSOR_TEST),
            }
            gl.clear_buffer_f32_slice(glow::COLOR, 0, &[clear_rgb[0], clear_rgb[1], clear_rgb[2], 1.0]);
            gl.clear_buffer_u32_slice(glow::COLOR, 1, &[0, 0, 0, 0]);
            gl.clear_buffer_f32_slice(glow::DEPTH, 0, &[1.0]);
        }
        Ok(())
    }

    /// Draws a mesh with the program, uniforms and texture currently set.
    pub fn draw(&mut self, id: MeshId) -> Result<(), RenderError> {
        let (vao, count) = {
            let m = self
                .meshes
                .get(id.0)
                .and_then(Option::as_ref)
                .ok_or_else(|| RenderError::invalid("mesh id", format!("{id:?} is not a mesh of this context")))?;
            (m.vao, m.index_count)
        };
        self.make_current()?;
        // SAFETY: the vertex array is live and its element buffer holds
        // `count` u32 indices, all below its vertex count (checked at upload).
        unsafe {
            self.gl.bind_vertex_array(Some(vao));
            self.gl.draw_elements(glow::TRIANGLES, count, glow::UNSIGNED_INT, 0);
        }
        Ok(())
    }

    /// Blocks until every queued GL command has finished.
    pub fn finish(&mut self) -> Result<(), RenderError> {
        self.make_current()?;
        // SAFETY: glFinish on the current context.
        unsafe { self.gl.finish() };
        Ok(())
    }

    fn read(
        &mut self,
        id: TargetId,
        region: GlRect,
        attachment: Option<u32>,
        format: u32,
        ty: u32,
        out: &mut [u8],
    ) -> Result<(), RenderError> {
        let fbo = self.target(id)?.fbo;
        let GlRect { x, y, width: w, height: h } = region;
        if out.len() != w as usize * h as usize * 4 {
            return Err(RenderError::invalid("read-back buffer", format!("{} bytes for {w} x {h} px of 4 bytes", out.len())));
        }
        self.make_current()?;
        // SAFETY: `out` holds exactly w * h pixels of 4 bytes (checked above)
        // and every format/type pair used here packs 4 bytes per pixel with
        // pack alignment 4; the framebuffer is live.
        unsafe {
            self.gl.bind_framebuffer(glow::READ_FRAMEBUFFER, Some(fbo));
            if let Some(a) = attachment {
                self.gl.read_buffer(a);
            }
            self.gl.pixel_store_i32(glow::PACK_ALIGNMENT, 4);
            self.gl.read_pixels(x as i32, y as i32, w as i32, h as i32, format, ty, glow::PixelPackData::Slice(Some(out)));
        }
        self.check("glReadPixels")
    }

    /// `region` of a target, or all of it; checked against its size.
    fn region(&self, id: TargetId, region: Option<GlRect>) -> Result<GlRect, RenderError> {
        let (w, h) = self.target_size(id)?;
        let r = region.unwrap_or(GlRect { x: 0, y: 0, width: w, height: h });
        if r.width == 0 || r.height == 0 || r.x + r.width > w || r.y + r.height > h {
            return Err(RenderError::invalid("read-back region", format!("{r:?} in a {w} x {h} target")));
        }
        Ok(r)
    }

    /// Colour attachment as RGBA8, rows bottom-up (GL order), of `region` or the whole target.
    pub fn read_rgba(&mut self, id: TargetId, region: Option<GlRect>, out: &mut Vec<u8>) -> Result<(), RenderError> {
        let r = self.region(id, region)?;
        out.resize(r.width as usize * r.height as usize * 4, 0);
        self.read(id, r, Some(glow::COLOR_ATTACHMENT0), glow::RGBA, glow::UNSIGNED_BYTE, out)
    }

    /// Depth buffer values in [0, 1], rows bottom-up.
    pub fn read_depth(&mut self, id: TargetId, region: Option<GlRect>, out: &mut Vec<f32>) -> Result<(), RenderError> {
        let r = self.region(id, region)?;
        out.resize(r.width as usize * r.height as usize, 0.0);
        // SAFETY: f32 is 4 plain bytes; the byte view covers exactly `out`.
        let bytes = unsafe { std::slice::from_raw_parts_mut(out.as_mut_ptr().cast::<u8>(), out.len() * 4) };
        self.read(id, r, None, glow::DEPTH_COMPONENT, glow::FLOAT, bytes)
    }

    /// Segmentation attachment (u32 ids), rows bottom-up.
    pub fn read_ids(&mut self, id: TargetId, region: Option<GlRect>, out: &mut Vec<u32>) -> Result<(), RenderError> {
        let r = self.region(id, region)?;
        out.resize(r.width as usize * r.height as usize, 0);
        // SAFETY: u32 is 4 plain bytes; the byte view covers exactly `out`.
        let bytes = unsafe { std::slice::from_raw_parts_mut(out.as_mut_ptr().cast::<u8>(), out.len() * 4) };
        self.read(id, r, Some(glow::COLOR_ATTACHMENT1), glow::RED_INTEGER, glow::UNSIGNED_INT, bytes)
    }
}

/// A rectangle of a render target in GL pixels (origin bottom-left).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GlRect {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

const _: () = assert!(std::mem::size_of::<Vertex>() == 48 && std::mem::align_of::<Vertex>() == 4);

impl Drop for GlContext {
    fn drop(&mut self) {
        if self.make_current().is_ok() {
            let gl = &self.gl;
            // SAFETY: every object below belongs to this context, which is
            // current; none is used after this.
            unsafe {
                gl.bind_framebuffer(glow::FRAMEBUFFER, None);
                gl.bind_vertex_array(None);
                for p in self.programs.drain(..).flatten() {
                    gl.delete_program(p);
                }
                for m in self.meshes.drain(..).flatten() {
                    gl.delete_vertex_array(m.vao);
                    gl.delete_buffer(m.vbo);
                    gl.delete_buffer(m.ebo);
                }
                for t in self.textures.drain(..).flatten() {
                    gl.delete_texture(t);
                }
                for t in self.targets.drain(..).flatten() {
                    gl.delete_framebuffer(t.fbo);
                    for rb in t.renderbuffers {
                        gl.delete_renderbuffer(rb);
                    }
                }
            }
        }
        // SAFETY: we own the context; it is destroyed once and never used
        // again; the library (a field) is unloaded only after this.
        unsafe { self.lib.OSMesaDestroyContext(self.raw.as_ptr()) };
    }
}
