//! `beltgrasp record`: one evaluation episode as a GIF or MP4.
use std::path::PathBuf;

use clap::Args;

use beltgrasp::app::record::{record, RecordOptions};

use super::eval::PolicyArgs;
use super::values::{count, frame_rate, video_path};
use super::{print_json, Context};

#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Checkpoint: a checkpoint folder, a run folder, or its checkpoints/ folder.
    #[arg(long)]
    checkpoint: PathBuf,
    /// The video: FILE.gif (the image crate's encoder) or FILE.mp4 (ffmpeg).
    #[arg(long, value_parser = video_path)]
    out: PathBuf,
    /// Frame width in pixels (the configured camera, scaled).
    #[arg(long, default_value_t = 640, value_parser = count(16..=4096))]
    width: usize,
    /// Frame height in pixels.
    #[arg(long, default_value_t = 480, value_parser = count(16..=4096))]
    height: usize,
    /// Frames per second of simulated time.
    #[arg(long, default_value_t = 20.0, value_parser = frame_rate)]
    fps: f64,
    /// A second view beside the camera's (from above the belt, upstream): the video is twice as wide.
    #[arg(long)]
    side: bool,
    /// The episode and how it is seen (the episode is --first-episode's, as `eval` numbers them).
    #[command(flatten)]
    policy: PolicyArgs,
    /// Print one JSON line.
    #[arg(long)]
    json: bool,
}

impl RecordArgs {
    pub fn needs_torch(&self) -> bool {
        self.policy.needs_torch()
    }
}

pub fn run(cx: &Context, a: &RecordArgs) -> anyhow::Result<()> {
    let opts = RecordOptions {
        eval: a.policy.options(a.checkpoint.clone(), 1, cx.seed)?,
        out: a.out.clone(),
        width_px: a.width as u32,
        height_px: a.height as u32,
        fps: a.fps,
        side: a.side,
    };
    print_json(&record(&cx.config, &opts)?, a.json)
}
