//! The task above the scene: the scripted grasp-lift-place cycle (and its
//! scripted approach), and the success tables it produces. Uses the scene
//! and the robot; nothing below reaches up to it.

pub mod pick_place;
pub mod trials;

pub use pick_place::{run_scripted_cycle, CycleReport, MissReason, Outcome, Phase, PhaseEvent, PickPlace, PickPlaceParams};
