//! The dataset's typed configuration: label thresholds, PAPER.md's
//! augmentation, the split fractions and export switches. Plain data with
//! defaults (PAPER.md "Detection" where the paper gives a number) and a
//! `validate` that names the offending field. Nothing here does any work.
use serde::{Deserialize, Serialize};

use crate::util::{FieldError, Validate};

/// An invalid dataset config: a field out of range, or a file that does not parse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DatasetConfigError {
    #[error(transparent)]
    Field(#[from] FieldError),
    #[error("invalid dataset config {origin}: {message}")]
    Parse { origin: String, message: String },
}

/// Which instances get a label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LabelConfig {
    /// Fewest visible pixels an instance needs to be labelled, in pixels
    /// (default 64, an 8 x 8 patch; applied to source and augmented images).
    pub min_visible_pixels: u32,
    /// Least visible fraction of the instance (visible pixels over the pixels
    /// it would cover unoccluded), 0-1 (default 0.25). Applied only where the
    /// renderer supplies the unoccluded pixel count.
    pub min_visibility_fraction: f64,
}

impl Default for LabelConfig {
    fn default() -> Self {
        LabelConfig { min_visible_pixels: 64, min_visibility_fraction: 0.25 }
    }
}

/// The augmentation of PAPER.md "Detection", per augmented copy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AugmentConfig {
    /// Augmented copies per source image (default 2: 190 sources -> 570 images).
    pub copies_per_source: usize,
    /// Probability of a horizontal flip, 0-1 (default 0.5).
    pub hflip_probability: f64,
    /// Probability of a vertical flip, 0-1 (default 0.5).
    pub vflip_probability: f64,
    /// Draw one of {none, 90 deg cw, 90 deg ccw, 180 deg} with equal
    /// probability (default true). A quarter turn swaps width and height.
    pub quarter_turns: bool,
    /// Rotation about the image centre, uniform in +-this, degrees (default 15).
    pub max_rotation_deg: f64,
    /// Horizontal shear angle, uniform in +-this, degrees (default 15).
    pub max_shear_x_deg: f64,
    /// Vertical shear angle, uniform in +-this, degrees (default 15).
    pub max_shear_y_deg: f64,
    /// Exposure: every channel times (1 + u), u uniform in +-this, as a
    /// fraction (default 0.10).
    pub max_exposure_fraction: f64,
    /// Gaussian blur sigma, uniform in [0, this], pixels (default 2.0).
    pub max_blur_sigma_px: f64,
    /// Fraction of pixels set to salt (white) or pepper (black), 0-1
    /// (default 0.0125 = 1.25 %).
    pub noise_pixel_fraction: f64,
    /// Border rule: an augmented instance is dropped when fewer than this
    /// fraction of the pixels it would have (source visible pixels times the
    /// map's area scale) remain inside the image, 0-1 (default 0.5).
    pub min_kept_fraction_at_border: f64,
    /// Colour of the image area that the warp brings in from outside the
    /// source, RGB (default black, as the paper's tool fills).
    pub fill_rgb: [u8; 3],
}

impl Default for AugmentConfig {
    fn default() -> Self {
        AugmentConfig {
            copies_per_source: 2,
            hflip_probability: 0.5,
            vflip_probability: 0.5,
            quarter_turns: true,
            max_rotation_deg: 15.0,
            max_shear_x_deg: 15.0,
            max_shear_y_deg: 15.0,
            max_exposure_fraction: 0.10,
            max_blur_sigma_px: 2.0,
            noise_pixel_fraction: 0.0125,
            min_kept_fraction_at_border: 0.5,
            fill_rgb: [0, 0, 0],
        }
    }
}

/// Train / val / test fractions of the source images (PAPER.md 50/20/30).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SplitConfig {
    /// Fraction of sources in train, 0-1 (default 0.5).
    pub train_fraction: f64,
    /// Fraction of sources in val, 0-1 (default 0.2).
    pub val_fraction: f64,
    /// Fraction of sources in test, 0-1 (default 0.3).
    pub test_fraction: f64,
}

impl Default for SplitConfig {
    fn default() -> Self {
        SplitConfig { train_fraction: 0.5, val_fraction: 0.2, test_fraction: 0.3 }
    }
}

/// What the export writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExportConfig {
    /// Also write the axis-aligned `detect/` tree for plain YOLOv8n (default true).
    pub detect_tree: bool,
    /// Decimal places of the normalised coordinates in label files (default 6).
    pub label_decimals: usize,
}

impl Default for ExportConfig {
    fn default() -> Self {
        ExportConfig { detect_tree: true, label_decimals: 6 }
    }
}

/// The whole dataset configuration (saved as `dataset_config.toml` in every dataset).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DatasetConfig {
    pub labels: LabelConfig,
    pub augment: AugmentConfig,
    pub split: SplitConfig,
    pub export: ExportConfig,
}

fn field_error(field: &str, reason: impl Into<String>) -> FieldError {
    DatasetConfig::invalid(field, reason)
}

fn check_unit(field: &str, value: f64) -> Result<(), FieldError> {
    if value.is_finite() && (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(field_error(field, format!("must lie in [0, 1], got {value}")))
    }
}

fn check_angle(field: &str, value_deg: f64, max_deg: f64) -> Result<(), FieldError> {
    if value_deg.is_finite() && (0.0..max_deg).contains(&value_deg) {
        Ok(())
    } else {
        Err(field_error(field, format!("must lie in [0, {max_deg}) degrees, got {value_deg}")))
    }
}

impl Validate for DatasetConfig {
    const SECTION: &'static str = "dataset";

    /// Checks every field's range; the error names the first bad field.
    fn validate(&self) -> Result<(), FieldError> {
        check_unit("labels.min_visibility_fraction", self.labels.min_visibility_fraction)?;
        let a = &self.augment;
        check_unit("augment.hflip_probability", a.hflip_probability)?;
        check_unit("augment.vflip_probability", a.vflip_probability)?;
        check_angle("augment.max_rotation_deg", a.max_rotation_deg, 180.0)?;
        check_angle("augment.max_shear_x_deg", a.max_shear_x_deg, 45.0)?;
        check_angle("augment.max_shear_y_deg", a.max_shear_y_deg, 45.0)?;
        if !(a.max_exposure_fraction.is_finite() && (0.0..1.0).contains(&a.max_exposure_fraction)) {
            return Err(field_error("augment.max_exposure_fraction", format!("must lie in [0, 1), got {}", a.max_exposure_fraction)));
        }
        if !(a.max_blur_sigma_px.is_finite() && (0.0..=20.0).contains(&a.max_blur_sigma_px)) {
            return Err(field_error("augment.max_blur_sigma_px", format!("must lie in [0, 20] pixels, got {}", a.max_blur_sigma_px)));
        }
        check_unit("augment.noise_pixel_fraction", a.noise_pixel_fraction)?;
        check_unit("augment.min_kept_fraction_at_border", a.min_kept_fraction_at_border)?;
        let s = &self.split;
        check_unit("split.train_fraction", s.train_fraction)?;
        check_unit("split.val_fraction", s.val_fraction)?;
        check_unit("split.test_fraction", s.test_fraction)?;
        let sum = s.train_fraction + s.val_fraction + s.test_fraction;
        if (sum - 1.0).abs() > 1e-9 {
            return Err(field_error("split", format!("train_fraction + val_fraction + test_fraction must be 1, got {sum}")));
        }
        if !(1..=12).contains(&self.export.label_decimals) {
            return Err(field_error("export.label_decimals", format!("must lie in 1-12, got {}", self.export.label_decimals)));
        }
        Ok(())
    }
}

impl DatasetConfig {
    /// Parses a TOML text (any subset of the fields) and validates it; `origin`
    /// names the file in the error.
    pub fn from_toml(origin: &str, text: &str) -> Result<DatasetConfig, DatasetConfigError> {
        let cfg: DatasetConfig =
            toml::from_str(text).map_err(|e| DatasetConfigError::Parse { origin: origin.to_string(), message: e.message().to_string() })?;
        cfg.validate()?;
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers_numbers_and_valid() {
        let cfg = DatasetConfig::default();
        cfg.validate().unwrap();
        assert_eq!(cfg.augment.copies_per_source, 2);
        assert_eq!(cfg.augment.max_rotation_deg, 15.0);
        assert_eq!(cfg.augment.noise_pixel_fraction, 0.0125);
        assert_eq!((cfg.split.train_fraction, cfg.split.val_fraction, cfg.split.test_fraction), (0.5, 0.2, 0.3));
    }

    #[test]
    fn bad_field_is_named() {
        let mut cfg = DatasetConfig::default();
        cfg.split.val_fraction = 0.3;
        assert_eq!(cfg.validate().unwrap_err().field, "split");
        cfg = DatasetConfig::default();
        cfg.augment.hflip_probability = 1.5;
        let e = cfg.validate().unwrap_err();
        assert_eq!(e.to_string(), "dataset.augment.hflip_probability: must lie in [0, 1], got 1.5");
    }

    #[test]
    fn toml_round_trip_and_unknown_field_rejected() {
        let text = toml::to_string(&DatasetConfig::default()).unwrap();
        assert_eq!(DatasetConfig::from_toml("x.toml", &text).unwrap(), DatasetConfig::default());
        let e = DatasetConfig::from_toml("x.toml", "[augment]\nmax_rotaton_deg = 3\n").unwrap_err();
        assert!(e.to_string().starts_with("invalid dataset config x.toml: unknown field `max_rotaton_deg`"), "{e}");
    }
}
