//! The benches behind `beltgrasp bench ...`: each returns its report, which
//! the CLI prints as JSON. Figures are measured here, never asserted in tests.

mod dataset;
mod learn;
mod perception;
mod sim;
mod soak;

pub use dataset::{dataset, DatasetBenchReport};
pub use learn::{env, ppo, EnvBenchOptions, EnvBenchReport, PpoBenchOptions, PpoBenchReport};
pub use perception::{perception, PerceptionBenchOptions};
pub use sim::{
    lp_num_threads, memory, physics, render, rss_kib, MemoryBenchReport, PhysicsBenchOptions, PhysicsBenchReport, RenderBenchError,
    RenderBenchOptions, RenderBenchReport,
};
pub use soak::{soak, SoakOptions, SoakReport};
