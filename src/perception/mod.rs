//! Perception: the camera -> detector -> 3D position -> correction chain of
//! PAPER.md (pipeline steps 2-4).
//!
//! - [`letterbox`]: Ultralytics' letterbox with OpenCV's bilinear resize, bit-exact;
//! - [`detection`]: a detection, and the decoding and rotated NMS of the raw
//!   head output as Ultralytics does them (pure);
//! - [`detector`]: the YOLOv8n-OBB TorchScript export through `tch::CModule`
//!   (the `torch` feature);
//! - [`localize`]: box + depth image -> camera frame (pinhole, median depth)
//!   -> robot frame, and the yaw about z;
//! - [`handeye`]: the camera pose from marker observations (Kabsch / SVD);
//! - [`correction`]: the per-axis linear bias regression (PAPER.md Eq. 3)
//!   and the error statistics the training noise model is fitted from.
//!
//! Nothing here renders or steps physics: frames come in, points go out.
mod calibration;
mod correction;
mod detection;
#[cfg(feature = "torch")]
mod detector;
mod figures;
mod handeye;
mod letterbox;
mod localize;
mod track;

pub use calibration::{Calibration, ErrorModel, CALIBRATION_VERSION};
pub use correction::{axis_stats, rmse, AxisStats, BiasCorrection};
pub use detection::{decode, probiou, Detection, DEFAULT_CONF, DEFAULT_IOU};
#[cfg(feature = "torch")]
pub use detector::{Detector, DetectorError};
pub use figures::{figure4, figure5};
pub use handeye::{kabsch, pose_error, RigidFit};
pub use letterbox::{resize_linear_u8c3, Letterbox};
pub use localize::{Localization, Localizer, Method, Plan};
pub use track::{Track, TrackParams};
