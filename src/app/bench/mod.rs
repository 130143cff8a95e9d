//! The benches behind `beltgrasp bench ...`: each returns its report, which
//! the CLI prints as JSON. Figures are measured here, never asserted in tests.

mod dataset;
#[cfg(feature = "torch")]
mod learn;
#[cfg(feature = "torch")]
mod perception;
mod sim;
mod soak;
mod startup;

pub use dataset::{dataset, DatasetBenchReport};
#[cfg(feature = "torch")]
pub use learn::{
    env, offpolicy, ppo, EnvBenchOptions, EnvBenchReport, OffPolicyBenchOptions, OffPolicyBenchReport, OffPolicyBenchRow, PpoBenchOptions,
    PpoBenchReport,
};
#[cfg(feature = "torch")]
pub use perception::{perception, PerceptionBenchOptions};
pub use sim::{
    lp_num_threads, memory, physics, render, rss_kib, MemoryBenchReport, PhysicsBenchOptions, PhysicsBenchReport, RenderBenchError,
    RenderBenchOptions, RenderBenchReport,
};
pub use soak::{soak, SoakOptions, SoakReport};
pub use startup::{probe, startup, BinaryStartup, StartupReport, StartupRun};
