//! How the camera pipeline runs besides its parts (torch-free: the commands
//! that ask for a camera describe it in every build).
use std::path::Path;

use crate::track::TrackParams;

/// How the pipeline runs besides its parts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PipelineOptions {
    /// Share of the object hidden by a plate on the camera's side, in [0, 0.95).
    pub occlusion: f64,
    /// The track's settings, or None to pass each located point on as it is.
    pub track: Option<TrackParams>,
    /// Run the detector on one frame in this many (1: every frame) while the
    /// track holds a fit; the frames between localize the last box carried
    /// along the track's motion (the detector runs whenever that fails).
    pub detect_every: usize,
    /// Time from taking a frame to its result reaching the policy (s).
    pub latency_s: f64,
    /// Frames taken in this window of each episode (s) see nothing: the
    /// object fully hidden, for tests of what carries it through.
    pub hidden_s: Option<(f64, f64)>,
}

/// The files a camera in the loop is built from: the calibration, the
/// detector, and whether the calibration's bias regression is left out.
#[derive(Debug, Clone, Copy)]
pub struct CameraFiles<'a> {
    pub calibration: &'a Path,
    pub detector: &'a Path,
    pub raw_localization: bool,
}
