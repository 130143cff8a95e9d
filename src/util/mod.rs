//! Small pieces every layer shares, below all of them: atomic outputs
//! ([`fs`]), the config field error and its validation trait ([`field`]),
//! the plotting set-up ([`plot`]), the median ([`stats`]) and the work
//! queue of jobs run side by side ([`parallel`]). Depends on no other module of the crate.

mod field;
mod fs;
mod parallel;
mod plot;
// The one `pre_exec` (a child's death signal) is unsafe by the standard library's contract.
#[allow(unsafe_code)]
mod process;
mod stats;

pub use field::{FieldError, Validate};
pub use fs::{write_file, Commit, StagedDir, WriteError};
pub use parallel::try_map;
pub use plot::ensure_font;
pub use process::die_with_this_process;
pub use stats::median;
