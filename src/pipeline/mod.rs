//! The camera in the loop: the pipeline that runs the detector, the
//! localization and the track on every frame, as a perception model of the
//! env (`env::Perception`), so that evaluation, training and the bindings put
//! the camera in the loop the same way. Renders the cell it is given; never
//! steps or changes it.
//!
//! - `camera`: `CameraPipeline` itself (it runs the detector: the whole file
//!   is the `torch` feature's);
//! - [`options`]: how it runs besides its parts (occluder, track, cadence,
//!   latency);
//! - [`stats`]: what the pipeline did over a run, as reports show it;
//! - `tally`: the running sums behind those figures (with `camera`).
//!
//! `options` and `stats` are torch-free, so that the commands and reports
//! that describe a camera do so in every build.
#[cfg(feature = "torch")]
mod camera;
mod options;
mod stats;
#[cfg(feature = "torch")]
mod tally;

#[cfg(feature = "torch")]
pub use camera::{CameraPipeline, PipelineError};
pub use options::{CameraFiles, PipelineOptions};
pub use stats::PipelineStats;
