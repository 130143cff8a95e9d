//! The detector: a frame in, oriented boxes out (PAPER.md pipeline step 2).
//!
//! - [`letterbox`]: Ultralytics' letterbox with OpenCV's bilinear resize, bit-exact;
//! - [`decode`]: a detection, and the decoding and rotated NMS of the raw
//!   head output as Ultralytics does them (pure, torch-free);
//! - `model`: the YOLOv8n-OBB TorchScript export through `tch::CModule`
//!   (the whole file is the `torch` feature's).
//!
//! Never localizes, renders or steps physics: pixels in, boxes out.
mod decode;
mod letterbox;
#[cfg(feature = "torch")]
mod model;

pub use decode::{decode, probiou, Detection, DEFAULT_CONF, DEFAULT_IOU};
pub use letterbox::{resize_linear_u8c3, Letterbox};
#[cfg(feature = "torch")]
pub use model::{Detector, DetectorError};
