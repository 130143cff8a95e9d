//! The camera in the loop: the pipeline that runs the detector, the
//! localization and the track on every frame, as a perception model of the
//! env (`env::Perception`), so that evaluation, training and the bindings put
//! the camera in the loop the same way. Renders the cell it is given; never
//! steps or changes it.
//!
//! - `camera`: `CameraPipeline` itself (it runs the detector: the whole file
//!   is the `torch` feature's);
//! - [`stats`]: what the pipeline did over a run, as reports show it
//!   (torch-free, so that a report type holds it in every build).
#[cfg(feature = "torch")]
mod camera;
mod stats;

#[cfg(feature = "torch")]
pub use camera::{CameraPipeline, PipelineError, PipelineOptions};
pub use stats::PipelineStats;
