//! The task above the scene: the scripted grasp-lift-place cycle (and its
//! scripted approach), and the success tables it produces. Uses the scene
//! and the robot; nothing below reaches up to it.

mod pick_place;
mod trials;

pub use pick_place::{
    down_with_yaw, grasp_point, gripper_yaw, nearest_symmetric_yaw, run_scripted_cycle, tilt_deg, yaw_error_deg, CycleReport, GraspDepths,
    MissReason, Outcome, Phase, PhaseEvent, PickPlace, PickPlaceParams,
};
pub use trials::{mix_seed, paper_table4_pct, run_plan, TrialPlan, PAPER_SPEED_BINS};
