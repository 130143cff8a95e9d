//! What the camera pipeline did over a run, as reports show it (torch-free,
//! so that a report type holds it in every build).

/// What the pipeline did over a run.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct PipelineStats {
    pub frames: usize,
    /// Frames the detector ran on (the others carried the last box forward along the track).
    pub detector_frames: usize,
    pub detected: usize,
    /// Frames whose best detection was of the wrong class.
    pub misclassified: usize,
    /// |grasp point the policy sees - true grasp point now| over the
    /// observations after the first detection (m): latency, hold and track included.
    pub mean_error_m: f64,
    pub max_error_m: f64,
    /// |speed along the belt the policy sees - the belt's| over the same
    /// observations (m/s): what `[env] observation = "speed"` gets wrong.
    pub mean_speed_error_mps: f64,
    /// Mean (reported - belt) speed (m/s): its bias.
    pub mean_speed_offset_mps: f64,
    /// |located point - true grasp point| when its frame was taken, over detected frames.
    pub located_mean_error_m: f64,
    pub located_max_error_m: f64,
    /// Mean located point - true grasp point, world frame (m): the bias the regression left.
    pub located_mean_offset_m: [f64; 3],
    /// |located yaw - true yaw| modulo half a turn, over the frames of objects that are not round (deg).
    pub mean_yaw_error_deg: f64,
    pub max_yaw_error_deg: f64,
    /// Located points the track's gate refused (the fit's median ignores them).
    pub refused_by_track: usize,
    /// Time from a frame to its result reaching the policy (ms).
    pub latency_ms: f64,
    /// Hidden share of the object's pixels asked for and achieved (mean over episodes).
    pub occlusion_asked: f64,
    pub occlusion_achieved: f64,
    /// Mean per-frame latency (ms).
    pub render_ms: f64,
    pub detect_ms: f64,
    pub localize_ms: f64,
}
