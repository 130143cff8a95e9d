//! camera.rs's stand-in in a build without the detector (no `torch`
//! feature): no env sees through the camera, and asking for it is refused.
use std::sync::Arc;

use crate::config::Config;
use crate::detect::Detection;
use crate::env::Perception;
use crate::pipeline::{CameraFiles, PipelineOptions, PipelineStats};
use crate::robot::Panda;
use crate::task::PickPlaceParams;

/// Refused: the camera pipeline runs the detector, which this build leaves out.
pub fn pipeline(
    _: &Config,
    _: &Arc<Panda>,
    _: PickPlaceParams,
    _: &CameraFiles<'_>,
    _: PipelineOptions,
) -> anyhow::Result<Box<dyn Perception>> {
    anyhow::bail!("the camera pipeline needs the detector, which this build leaves out: build with the `torch` feature (the default)")
}

/// None: without the detector no env sees through the camera.
pub fn stats(_: &dyn Perception) -> Option<PipelineStats> {
    None
}

/// None: without the detector no env sees through the camera.
pub fn last_box(_: &dyn Perception) -> Option<(Detection, (u32, u32))> {
    None
}

/// No libtorch in this build: no threads of its to set.
pub fn set_torch_threads(_: i32) {}
