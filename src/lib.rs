//! beltgrasp: a simulator and trainer for vision-based robotic grasping of
//! objects moving on a conveyor (Franka Panda, Bullet physics, PPO).
//!
//! Layers, from the bottom: [`util`] (atomic outputs, config field errors),
//! [`physics`] (safe Bullet), [`robot`] (URDF, Panda, kinematics), [`scene`]
//! (the reference cell and the conveyor cell), [`render`] (the OSMesa RGB-D
//! camera), [`dataset`] (the detector's labelled, augmented dataset),
//! [`task`] (the scripted grasp-lift-place), [`detect`] (the detector:
//! frames to boxes), [`track`] (the belt's line through the located points),
//! [`localize`] (boxes and depth to points, calibration), [`env`] (the
//! Gymnasium-style env and what the policy is told about the object),
//! [`pipeline`] (the camera in the loop, a perception model of the env),
//! [`rl`] (the torch-free half of the learner: config, checkpoints, the
//! policy in plain Rust), `learn` (PPO, SAC, TD3, DDPG in tch; the `torch`
//! feature), [`app`] (the orchestrators behind the commands). See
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
pub mod detect;
pub mod env;
#[cfg(feature = "torch")]
pub mod learn;
pub mod localize;
pub mod pipeline;
pub mod render;
pub mod rl;
pub mod robot;
pub mod scene;
pub mod task;
pub mod track;
pub mod util;
