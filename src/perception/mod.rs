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
pub mod calibration;
pub mod correction;
pub mod detection;
#[cfg(feature = "torch")]
pub mod detector;
pub mod figures;
pub mod handeye;
pub mod letterbox;
pub mod localize;
pub mod track;

pub use calibration::{Calibration, ErrorModel};
pub use correction::{AxisStats, BiasCorrection};
pub use detection::{Detection, DEFAULT_CONF, DEFAULT_IOU};
#[cfg(feature = "torch")]
pub use detector::{Detector, DetectorError};
pub use handeye::{kabsch, RigidFit};
pub use localize::{Localization, Localizer, Method};
