//! Localization: a box and the depth image in, a point in the robot frame
//! out (PAPER.md pipeline steps 3-4), and the calibration that makes it so.
//!
//! - [`pinhole`]: box + depth -> camera frame (pinhole, median depth) ->
//!   robot frame, and the yaw about z;
//! - [`handeye`]: the camera pose from marker observations (Kabsch / SVD);
//! - [`correction`]: the per-axis linear bias regression (PAPER.md Eq. 3)
//!   and the error statistics the training noise model is fitted from;
//! - [`calibration`]: the calibration files `calibrate` writes (camera pose,
//!   intrinsics, correction, error model);
//! - [`figures`]: the localization study's Figures 4 and 5.
//!
//! Torch-free. Never detects, renders or steps physics: boxes and depths in,
//! points out.
mod calibration;
mod correction;
mod figures;
mod handeye;
mod pinhole;

pub use calibration::{Calibration, ErrorModel, CALIBRATION_VERSION};
pub use correction::{axis_stats, rmse, AxisStats, BiasCorrection};
pub use figures::{figure4, figure5};
pub use handeye::{kabsch, pose_error, RigidFit};
pub use pinhole::{Localization, Localizer, Method, Plan};
