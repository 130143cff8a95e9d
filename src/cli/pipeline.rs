//! The camera pipeline's flags, one set with one set of defaults for `eval`,
//! `record` and `reproduce table4|table5`: the reference system's, which
//! Table 4 is reproduced under (track on, 67 ms latency, the detector on one
//! frame in 4, the D435i-like calibration). `--no-track --latency-ms 0
//! --calibration models/calibration` is what `eval` did before it shared them.
use std::path::PathBuf;

use clap::Args;

use super::values::{count, number_in};

/// `--calibration`'s default: the hand-eye calibration with the D435i-like depth noise.
pub(super) const DEFAULT_CALIBRATION: &str = "models/calibration-d435i";
/// `--detector`'s default.
pub(super) const DEFAULT_DETECTOR: &str = "models/detector/detector.torchscript";
/// `--latency-ms`'s default: `bench perception` measured 67 ms per frame on this project's 2-core machine.
pub(super) const DEFAULT_LATENCY_MS: f64 = 67.0;
/// `--detect-every`'s default while the track holds a fit.
pub(super) const DEFAULT_DETECT_EVERY: usize = 4;

#[derive(Debug, Args)]
pub(super) struct PipelineArgs {
    /// Calibration folder or file (`calibrate --out`), for --perception noise|full; the default
    /// has the D435i-like depth noise.
    #[arg(long, value_name = "PATH", default_value = DEFAULT_CALIBRATION)]
    pub(super) calibration: PathBuf,
    /// The detector (a YOLOv8n-OBB TorchScript export) for --perception full.
    #[arg(long, value_name = "PATH", default_value = DEFAULT_DETECTOR)]
    pub(super) detector: PathBuf,
    /// Show the policy the located points as they are, not the track's prediction
    /// (--perception full; the track is on by default).
    #[arg(long, overrides_with = "track")]
    pub(super) no_track: bool,
    /// Pass the located points through the track (the belt's line fitted over the last second)
    /// and show the policy its prediction for each step: the default, spelled out.
    #[arg(long, overrides_with = "no_track")]
    pub(super) track: bool,
    /// Time from a camera frame to its result reaching the policy, ms (--perception full)
    /// [default: 67, what `bench perception` measured per frame on a 2-core machine].
    #[arg(long, value_name = "MS", value_parser = number_in(0.0, 1000.0, false, " ms"))]
    pub(super) latency_ms: Option<f64>,
    /// Run the detector on one frame in N while the track holds a fit; the frames between
    /// localize the last box carried along the track's motion (--perception full)
    /// [default: 4; 1 with --no-track].
    #[arg(long, value_name = "N", value_parser = count(1..=100))]
    pub(super) detect_every: Option<usize>,
}

/// What the pipeline flags ask for, the defaults filled in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct PipelineSettings {
    pub(super) track: bool,
    pub(super) latency_s: f64,
    pub(super) detect_every: usize,
}

impl PipelineArgs {
    /// The settings of the camera in the loop: what the flags give, else the defaults.
    pub(super) fn camera(&self) -> PipelineSettings {
        let track = !self.no_track;
        PipelineSettings {
            track,
            latency_s: self.latency_ms.unwrap_or(DEFAULT_LATENCY_MS) / 1e3,
            detect_every: self.detect_every.unwrap_or(if track { DEFAULT_DETECT_EVERY } else { 1 }),
        }
    }

    /// The settings without the camera: none of the defaults apply, and only what a flag
    /// asks for explicitly is kept, for the evaluation to refuse it.
    pub(super) fn no_camera(&self) -> PipelineSettings {
        PipelineSettings {
            track: self.track,
            latency_s: self.latency_ms.unwrap_or(0.0) / 1e3,
            detect_every: self.detect_every.unwrap_or(1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct P {
        #[command(flatten)]
        p: PipelineArgs,
    }

    fn parse(line: &str) -> PipelineArgs {
        P::try_parse_from(std::iter::once("p").chain(line.split_whitespace())).expect(line).p
    }

    #[test]
    fn the_defaults_are_the_reference_systems_and_the_old_ones_are_flags_away() {
        let p = parse("");
        assert_eq!(p.camera(), PipelineSettings { track: true, latency_s: 0.067, detect_every: 4 });
        assert_eq!(p.calibration, PathBuf::from("models/calibration-d435i"));
        assert_eq!(p.no_camera(), PipelineSettings { track: false, latency_s: 0.0, detect_every: 1 });
        let old = parse("--no-track --latency-ms 0 --calibration models/calibration");
        assert_eq!(old.camera(), PipelineSettings { track: false, latency_s: 0.0, detect_every: 1 });
        // The last of --track and --no-track wins; a replay line's --track is the default.
        assert!(parse("--no-track --track").camera().track && !parse("--track --no-track").camera().track);
        assert_eq!(
            parse("--track --detect-every 1 --latency-ms 67").camera(),
            PipelineSettings { track: true, latency_s: 0.067, detect_every: 1 }
        );
        // Asked for explicitly without the camera: kept, for eval to refuse.
        assert_eq!(parse("--track --latency-ms 5").no_camera(), PipelineSettings { track: true, latency_s: 0.005, detect_every: 1 });
    }
}
