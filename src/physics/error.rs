//! Typed errors of the physics layer.

/// A failure reported by the Bullet shim or caught before calling it.
#[derive(Debug, thiserror::Error)]
pub enum PhysicsError {
    /// The shim rejected an argument (bad value, wrong handle kind).
    #[error("bullet rejected {call}: {message}")]
    InvalidArgument { call: &'static str, message: String },
    /// A handle did not name a live object of this world.
    #[error("bullet could not find the object of {call}: {message}")]
    NotFound { call: &'static str, message: String },
    /// Bullet threw a C++ exception (caught in the shim).
    #[error("bullet failed in {call}: {message}")]
    Engine { call: &'static str, message: String },
    /// A value was rejected on the Rust side before any FFI call.
    #[error("invalid {field}: {reason}")]
    Invalid { field: &'static str, reason: String },
}

impl PhysicsError {
    pub(crate) fn invalid(field: &'static str, reason: impl Into<String>) -> Self {
        PhysicsError::Invalid { field, reason: reason.into() }
    }
}
