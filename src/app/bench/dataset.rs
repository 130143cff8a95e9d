//! `bench dataset`: the dataset rendered, augmented and exported into a
//! temporary folder, timed.
use std::time::Instant;

use serde::Serialize;

use crate::app::gen_dataset::{generate, GenOptions};
use crate::config::Config;

#[derive(Debug, Clone, Serialize)]
pub struct DatasetBenchReport {
    pub bench: &'static str,
    pub sources: usize,
    pub images: usize,
    pub seconds: f64,
    pub images_per_s: f64,
    pub width: u32,
    pub height: u32,
    pub threads: usize,
    pub git_rev: &'static str,
}

/// Generates `sources` source images (and their augmented copies) into a
/// temporary folder that is removed afterwards.
pub fn dataset(config: &Config, seed: u64, sources: usize) -> anyhow::Result<DatasetBenchReport> {
    let panda = crate::app::load_panda(config)?;
    let dir = std::env::temp_dir().join(format!("beltgrasp-bench-dataset-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let opts = GenOptions { sources, out: &dir, overwrite: true, preview: 0, seed, on_source: &|| {} };
    let t = Instant::now();
    let report = generate(config, &panda, &opts);
    let seconds = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    let report = report?;
    let images = report.images.train + report.images.val + report.images.test;
    Ok(DatasetBenchReport {
        bench: "dataset",
        sources,
        images,
        seconds,
        images_per_s: images as f64 / seconds,
        width: config.render.width_px,
        height: config.render.height_px,
        threads: rayon::current_num_threads(),
        git_rev: env!("BELTGRASP_GIT_REV"),
    })
}
