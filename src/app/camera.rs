//! The camera in the loop for the commands that evaluate or record a policy
//! through it: the pipeline built from an evaluation's options, and what the
//! reports read back from it. Built with the detector (the `torch` feature);
//! camera_absent.rs stands in for it without.
use std::sync::Arc;

use crate::config::Config;
use crate::detect::{Detection, Detector};
use crate::env::Perception;
use crate::localize::{BiasCorrection, Calibration};
use crate::pipeline::{CameraFiles, CameraPipeline, PipelineOptions, PipelineStats};
use crate::robot::Panda;
use crate::scene::DETECTOR_LABELS;
use crate::task::PickPlaceParams;

/// The camera -> detector -> localization -> correction pipeline.
pub fn pipeline(
    config: &Config,
    panda: &Arc<Panda>,
    pick: PickPlaceParams,
    files: &CameraFiles<'_>,
    options: PipelineOptions,
) -> anyhow::Result<Box<dyn Perception>> {
    let mut cal = Calibration::load(files.calibration)?;
    if files.raw_localization {
        cal.correction = BiasCorrection::default();
    }
    let det = Detector::load(files.detector, &DETECTOR_LABELS)?;
    Ok(Box::new(CameraPipeline::new(&config.render, panda, cal, det, pick, options)?))
}

/// The camera pipeline's figures, if the env sees through it.
pub fn stats(perception: &dyn Perception) -> Option<PipelineStats> {
    perception.as_any().downcast_ref::<CameraPipeline>().map(|p| p.stats.clone())
}

/// The pipeline's last box in its own frame's pixels and that frame's size,
/// if the env sees through it.
pub fn last_box(perception: &dyn Perception) -> Option<(Detection, (u32, u32))> {
    perception.as_any().downcast_ref::<CameraPipeline>().and_then(|p| p.last_box())
}

/// Sets libtorch's intra-op threads (the detector's): one per worker where
/// several workers share the cores.
pub fn set_torch_threads(n: i32) {
    tch::set_num_threads(n);
}
