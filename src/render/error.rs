//! The render layer's typed errors.
use std::path::PathBuf;

/// What can go wrong while creating a context, loading assets or drawing.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// libOSMesa could not be loaded, or refused to create a context.
    #[error("cannot create an OSMesa context: {reason} (install libosmesa6, tools/setup.sh does it)")]
    Context { reason: String },
    /// A GL call reported an error (glGetError or a failed status).
    #[error("OpenGL error in {call}: {message}")]
    Gl { call: &'static str, message: String },
    /// A shader did not compile or link (a bug, not a user error).
    #[error("shader {stage} failed: {log}")]
    Shader { stage: &'static str, log: String },
    /// A mesh file could not be read or parsed.
    #[error("cannot read mesh {path}: {reason}")]
    Mesh { path: PathBuf, reason: String },
    /// A texture file could not be read or decoded.
    #[error("cannot read texture {path}: {reason}")]
    Texture { path: PathBuf, reason: String },
    /// A value outside what the renderer accepts (size, id, config field).
    #[error("invalid {what}: {reason}")]
    Invalid { what: String, reason: String },
    /// Reading the physics state for the poses failed.
    #[error(transparent)]
    Physics(#[from] crate::physics::PhysicsError),
    /// Writing an output file failed.
    #[error("cannot write {path}: {reason}")]
    Write { path: PathBuf, reason: String },
    /// Staging or renaming an output folder failed.
    #[error(transparent)]
    Output(#[from] crate::util::WriteError),
}

impl RenderError {
    pub(crate) fn invalid(what: impl Into<String>, reason: impl Into<String>) -> RenderError {
        RenderError::Invalid { what: what.into(), reason: reason.into() }
    }
}
