//! `reproduce fig14|fig15|fig16`: PAPER.md's learning experiments as arms (a
//! learner on a config, optionally started from a checkpoint) trained over
//! several seeds each, every run resumable in its own folder under
//! `--out/runs/` and evaluated at its end over held-out episodes (its curve
//! and evaluations then recorded under `--out/finished/`, which is all a
//! later report needs of it), then one
//! figure of the success rate against env steps and against wall-clock time
//! (each arm's mean over seeds with a 95 % bootstrap confidence interval),
//! the CSV behind it and a table of each arm's final training and evaluation
//! success, wall-clock and env steps per second beside the paper's (Table
//! A1). The aggregation is pure and tested on its own.
//!
//! `runner` trains, evaluates, records and writes; `report` holds the
//! records and each arm's statistics; `markdown` the table and `plots` the
//! figure.

mod markdown;
mod plots;
mod report;
mod runner;

pub use markdown::markdown;
pub(crate) use markdown::spread;
pub use report::{ArmReport, CurvePoint, ExperimentReport, RunCurve, EVAL_SEED};
pub use runner::{run, ExperimentOptions, FINISHED};
