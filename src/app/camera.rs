//! The camera in the loop for the commands that evaluate or record a policy
//! through it: the pipeline built from an evaluation's options, and what the
//! reports read back from it. Built with the detector (the `torch` feature);
//! camera_absent.rs stands in for it without.
use std::sync::Arc;

use super::eval::EvalOptions;
use crate::config::Config;
use crate::detect::{Detection, Detector};
use crate::env::Perception;
use crate::localize::{BiasCorrection, Calibration};
use crate::pipeline::{CameraPipeline, PipelineOptions, PipelineStats};
use crate::robot::Panda;
use crate::scene::DETECTOR_LABELS;
use crate::task::PickPlaceParams;
use crate::track::TrackParams;

/// The camera -> detector -> localization -> correction pipeline an
/// evaluation's options describe.
pub fn pipeline(config: &Config, opts: &EvalOptions, panda: &Arc<Panda>, pick: PickPlaceParams) -> anyhow::Result<Box<dyn Perception>> {
    let mut cal = Calibration::load(&opts.calibration)?;
    if opts.raw_localization {
        cal.correction = BiasCorrection::default();
    }
    let det = Detector::load(&opts.detector, &DETECTOR_LABELS)?;
    let options = PipelineOptions {
        occlusion: opts.occlusion,
        track: opts.track.then(TrackParams::default),
        latency_s: opts.latency_s,
        hidden_s: opts.hidden_s.map(|r| (r.min, r.max)),
        detect_every: opts.detect_every,
    };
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
