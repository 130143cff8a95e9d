//! beltgrasp: a simulator and trainer for vision-based robotic grasping of
//! objects moving on a conveyor (Franka Panda, Bullet physics, PPO).
//!
//! Layers, from the bottom: [`physics`] (safe Bullet), [`robot`] (URDF,
//! Panda, kinematics), [`scene`] (the reference cell and the conveyor
//! cell), [`render`] (the OSMesa RGB-D camera), [`dataset`] (the detector's
//! labelled, augmented dataset), [`bench`].
//! See ARCHITECTURE.md for the map.
#![deny(unsafe_code)]

#[allow(unsafe_code)]
pub mod physics;

pub mod bench;
pub mod calibrate;
pub mod cli;
mod cli_perception;
mod cli_train;
pub mod config;
pub mod dataset;
pub mod env;
pub mod gen_dataset;
pub mod perception;
pub mod plot;
pub mod render;
pub mod rl;
pub mod robot;
pub mod scene;
pub mod task;
