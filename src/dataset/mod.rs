//! The detector's dataset (PAPER.md "Detection", issue 5): labels from a
//! renderer's segmentation, PAPER.md's augmentation, a leak-free split by
//! source, and the Ultralytics OBB and detect trees. It owns everything
//! from a rendered [`SourceImage`] to a finished dataset folder; it never
//! renders, samples scenes or touches a physics world.
//!
//! The entry point is [`build_dataset`]; the pure parts (geometry, labels,
//! augmentation maths, split) are public for tests and for the detector.

mod augment;
mod config;
mod error;
mod export;
mod geometry;
mod labels;
mod pipeline;
mod preview;
mod read;
mod source;
mod split;

pub use augment::{
    apply_augmentation, apply_exposure, augment, gaussian_blur, gaussian_kernel, geometric_map, hflip_map, noise_pixel_count,
    quarter_turn_map, rotation_map, salt_and_pepper, shear_map, vflip_map, warp_ids_bilinear_vote, warp_ids_nearest, warp_rgb_bilinear,
    AugmentParams, AugmentedImage, GeometricMap, QuarterTurn,
};
pub use config::{AugmentConfig, DatasetConfig, DatasetConfigError, ExportConfig, LabelConfig, SplitConfig};
pub use error::DatasetError;
pub use export::{data_yaml, images_dir, labels_dir, ClassCounts, DatasetReport, RngState, SplitCounts};
pub use geometry::{clip_to_box, convex_hull, min_area_rect, signed_area_px2, OrientedRect, PixelAffine, PixelPoint};
pub use labels::{
    detect_label_text, detect_line, footprints, label_augmented, label_image, obb_label_text, obb_line, offset_convex, outline_margin_px,
    AxisBox, DropReason, DroppedInstance, Footprint, ImageLabels, InstanceLabel, RowSpan,
};
pub use pipeline::{build_dataset, BuildOptions};
pub use preview::{draw_labels, draw_polygon, draw_segment, CLASS_COLORS};
pub use read::{parse_labels, read_tree, DatasetReadError, LabelFormat, LabelLine, LineProblem, TreeCounts};
pub use source::{Instance, SourceError, SourceImage};
pub use split::{assign_splits, split_counts, Split};
