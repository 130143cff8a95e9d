//! `beltgrasp render`: one camera frame and its metadata into a folder.
use std::path::PathBuf;

use clap::{Args, ValueEnum};

use beltgrasp::app::render::{render_frame, RenderScene};

use super::values::number_in;
use super::{set_lp_threads, Context};

/// `--scene`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SceneArg {
    /// The conveyor cell with an episode sampled from [scene] by --seed.
    Cell,
    /// The reference scene of the benchmarks (plane, Panda, belt box, can).
    Reference,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Output folder (created, or its files replaced; written through a
    /// temporary folder and renamed into place).
    #[arg(long)]
    out: PathBuf,
    /// The scene to draw.
    #[arg(long, value_enum, default_value_t = SceneArg::Cell)]
    scene: SceneArg,
    /// Simulated seconds to run before the frame (the belt carries the
    /// object; the arm holds the ready pose). Rounded to whole steps.
    #[arg(long, default_value_t = 0.0, value_parser = number_in(0.0, 600.0, false, " s"))]
    time: f64,
    /// Apply the depth noise model (as render.depth_noise.enabled = true);
    /// its RNG is seeded from --seed.
    #[arg(long)]
    noise: bool,
    /// llvmpipe rasterizer threads: sets LP_NUM_THREADS before the context
    /// is created (default: the environment's, else one per core).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=32))]
    lp_threads: Option<u32>,
}

pub fn run(cx: &Context, a: &RenderArgs) -> anyhow::Result<()> {
    set_lp_threads(a.lp_threads);
    let scene = match a.scene {
        SceneArg::Cell => RenderScene::Cell,
        SceneArg::Reference => RenderScene::Reference,
    };
    let r = render_frame(&cx.config, cx.seed, scene, a.time, a.noise, &a.out)?;
    println!("{} x {} px, {} triangles, {} segmentation ids -> {}", r.width, r.height, r.triangles, r.segmentation_ids, a.out.display());
    for f in r.files {
        println!("  {}", f.display());
    }
    Ok(())
}
