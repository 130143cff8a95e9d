//! The camera pipeline's running sums, the part of it that turns each
//! frame's and observation's errors into `PipelineStats`' means.
use super::stats::PipelineStats;

/// The running sums behind `PipelineStats`' means, each divided by the count
/// it has always been divided by; every `add_*` updates the figures it feeds.
#[derive(Debug, Clone, Default)]
pub(super) struct Tally {
    /// Observations with a detection behind them, and their sums: the
    /// policy's error (m), its speed error and offset (m/s).
    observed: usize,
    error_m: f64,
    speed_error_mps: f64,
    speed_offset_mps: f64,
    /// Over the detected frames whose truth was known (divided by all detected frames).
    located_error_m: f64,
    located_offset_m: nalgebra::Vector3<f64>,
    /// Frames of objects that are not round, and their summed yaw errors (deg).
    yaw_frames: usize,
    yaw_error_deg: f64,
    /// Episodes begun, and the hidden share achieved summed over them.
    episodes: usize,
    occlusion: f64,
    /// Summed per-frame times (ms) of rendering, detecting and the rest.
    render_ms: f64,
    detect_ms: f64,
    localize_ms: f64,
}

impl Tally {
    /// An observation after a detection: `speed_offset_mps` = seen - belt speed, `error_m` = |seen - truth|.
    pub(super) fn add_observation(&mut self, stats: &mut PipelineStats, speed_offset_mps: f64, error_m: f64) {
        self.observed += 1;
        self.speed_error_mps += speed_offset_mps.abs();
        self.speed_offset_mps += speed_offset_mps;
        stats.mean_speed_error_mps = self.speed_error_mps / self.observed as f64;
        stats.mean_speed_offset_mps = self.speed_offset_mps / self.observed as f64;
        self.error_m += error_m;
        stats.mean_error_m = self.error_m / self.observed as f64;
        stats.max_error_m = stats.max_error_m.max(error_m);
    }

    /// A located point of a detected frame whose truth is known: located - truth (m).
    /// `stats.detected` already counts this frame.
    pub(super) fn add_located(&mut self, stats: &mut PipelineStats, offset_m: nalgebra::Vector3<f64>) {
        let e = offset_m.norm();
        self.located_error_m += e;
        self.located_offset_m += offset_m;
        stats.located_mean_offset_m = (self.located_offset_m / stats.detected as f64).into();
        stats.located_mean_error_m = self.located_error_m / stats.detected as f64;
        stats.located_max_error_m = stats.located_max_error_m.max(e);
    }

    /// The yaw error of a frame of an object that is not round (deg, its magnitude).
    pub(super) fn add_yaw(&mut self, stats: &mut PipelineStats, error_deg: f64) {
        self.yaw_frames += 1;
        self.yaw_error_deg += error_deg;
        stats.mean_yaw_error_deg = self.yaw_error_deg / self.yaw_frames as f64;
        stats.max_yaw_error_deg = stats.max_yaw_error_deg.max(error_deg);
    }

    /// An episode begins.
    pub(super) fn add_episode(&mut self) {
        self.episodes += 1;
    }

    /// The hidden share the occluder achieved on this episode's object.
    pub(super) fn add_occlusion(&mut self, hidden: f64) {
        self.occlusion += hidden;
    }

    /// The mean hidden share over the episodes begun.
    pub(super) fn update_occlusion(&self, stats: &mut PipelineStats) {
        stats.occlusion_achieved = self.occlusion / self.episodes as f64;
    }

    /// A frame's times (ms); `stats.frames` already counts it.
    pub(super) fn add_frame_times(&mut self, stats: &mut PipelineStats, render_ms: f64, detect_ms: f64, localize_ms: f64) {
        self.render_ms += render_ms;
        self.detect_ms += detect_ms;
        self.localize_ms += localize_ms;
        let n = stats.frames as f64;
        (stats.render_ms, stats.detect_ms, stats.localize_ms) = (self.render_ms / n, self.detect_ms / n, self.localize_ms / n);
    }
}
