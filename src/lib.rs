//! beltgrasp: a simulator and trainer for vision-based robotic grasping of
//! objects moving on a conveyor (Franka Panda, Bullet physics, PPO).
//!
//! Layers, from the bottom: [`util`] (atomic outputs, config field errors),
//! [`physics`] (safe Bullet), [`robot`] (URDF, Panda, kinematics), [`scene`]
//! (the reference cell and the conveyor cell), [`render`] (the OSMesa RGB-D
//! camera), [`dataset`] (the detector's labelled, augmented dataset),
//! [`task`] (the scripted grasp-lift-place), [`perception`] (detector,
//! localization, calibration), [`env`] (the Gymnasium-style env), [`rl`]
//! (PPO), [`vision`] (the camera in the loop, a perception model of the env),
//! [`app`] (the orchestrators behind the commands). See
//! ARCHITECTURE.md for the map.
#![deny(unsafe_code)]
// `!(x >= 0.0)` is how the config checks refuse NaN along with the values out
// of range; `partial_cmp` would say the same less plainly.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

#[allow(unsafe_code)]
pub mod physics;

pub mod app;
pub mod config;
pub mod dataset;
pub mod env;
pub mod perception;
pub mod render;
pub mod rl;
pub mod robot;
pub mod scene;
pub mod task;
pub mod util;
pub mod vision;
