//! `beltgrasp gen-dataset`: the detector's dataset, rendered and exported.
use std::path::PathBuf;

use clap::Args;

use beltgrasp::app::gen_dataset::{generate, GenOptions};

use super::values::count;
use super::{print_json, Context};

#[derive(Debug, Args)]
pub struct GenDatasetArgs {
    /// Source images to render (the paper: 190 -> 570 with 2 augmented copies each).
    #[arg(long, default_value_t = 190, value_parser = count(1..=1_000_000))]
    sources: usize,
    /// Output folder (staged beside it as .<name>.tmp-<pid> and renamed into place).
    #[arg(long, default_value = "datasets/beltgrasp-obb")]
    out: PathBuf,
    /// Replace an existing dataset at --out.
    #[arg(long)]
    overwrite: bool,
    /// Also write N images with their boxes drawn, under preview/.
    #[arg(long, default_value_t = 0)]
    preview: usize,
}

pub fn run(cx: &Context, a: &GenDatasetArgs) -> anyhow::Result<()> {
    let panda = beltgrasp::app::load_panda(&cx.config)?;
    let bar = cx.progress(a.sources as u64, "{bar:40} {pos}/{len} sources  {elapsed} (eta {eta})", false);
    let on_source = || bar.inc(1);
    let opts =
        GenOptions { sources: a.sources, out: &a.out, overwrite: a.overwrite, preview: a.preview, seed: cx.seed, on_source: &on_source };
    let report = generate(&cx.config, &panda, &opts);
    bar.finish();
    print_json(&report?, true)
}
