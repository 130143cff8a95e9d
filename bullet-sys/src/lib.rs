//! Raw bindings to beltgrasp's C shim over Debian's Bullet (double precision).
//!
//! Everything here is `unsafe` to call and speaks the shim's C API
//! (`shim/bs.h`): opaque world pointer, integer handles, status codes with a
//! thread-local last-error message. The safe layer is `beltgrasp::physics`.
#![allow(non_upper_case_globals, non_camel_case_types, non_snake_case)]

include!(concat!(env!("OUT_DIR"), "/bindings.rs"));
