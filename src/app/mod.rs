//! The application layer: the orchestrators behind the commands. Each takes
//! typed options and the resolved config, does the work through the library
//! layers below and returns a serializable report; the CLI only parses flags,
//! shows progress and prints. Errors here are `anyhow` with context (this is
//! the shell around the typed library). Without the `torch` feature it holds
//! what needs no network: demo, render, gen-dataset, eval with oracle or
//! noise-model perception, and the simulator's benches.

pub mod arms;
pub mod bands;
pub mod bench;
#[cfg(feature = "torch")]
pub mod calibrate;
// The camera in the loop (eval, record): with the detector, or its stand-in without.
#[cfg_attr(feature = "torch", path = "camera.rs")]
#[cfg_attr(not(feature = "torch"), path = "camera_absent.rs")]
mod camera;
pub mod demo;
#[cfg(feature = "torch")]
pub mod detector;
pub mod eval;
pub mod gen_dataset;
#[cfg(feature = "torch")]
pub mod learning;
pub mod record;
pub mod render;
pub mod reproduce;
#[cfg(feature = "torch")]
pub mod tradeoff;
#[cfg(feature = "torch")]
pub mod train;

use crate::config::Config;
use crate::robot::Panda;

/// The config's Panda, with a hint at the setup step when its files are missing.
pub fn load_panda(config: &Config) -> anyhow::Result<Panda> {
    use anyhow::Context;
    let path = config.assets.panda_urdf_path();
    Panda::load(&path)
        .with_context(|| format!("loading the Panda (run tools/setup.sh to install the assets; assets.panda_urdf = {})", path.display()))
}

/// Worker threads by default: the available cores.
pub fn available_threads() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}
