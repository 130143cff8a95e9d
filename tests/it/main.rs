//! The integration tests, one binary (one link of libtorch, Bullet and
//! OSMesa for all of them). tests/memory.rs has its own binary: it measures
//! the process's resident memory, which other tests would disturb.
mod cell;
mod cli;
mod dataset;
mod env;
mod fuzz;
mod kills;
mod parity;
mod perception;
mod physics;
mod record;
mod render;
mod train;
mod ultralytics;
