//! What the dataset takes in: one rendered source image with its per-pixel
//! instance ids and the kind of each instance. This is the seam to the
//! renderer; it owns the input contract and its checks, and never renders.
use image::RgbImage;

use crate::scene::ObjectKind;

/// One object instance that may appear in a source image.
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    /// The id this instance has in `SourceImage::seg_ids` (never 0).
    pub id: u32,
    /// Its kind; the label is `scene::detector_class(kind)`.
    pub kind: ObjectKind,
    /// Pixels the instance would cover with nothing in front of it (the
    /// renderer's count from a render of the instance alone), if known. Gives
    /// the visibility fraction; without it the visibility rule is skipped.
    pub total_pixels_unoccluded: Option<u32>,
}

/// One rendered source image.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceImage {
    /// The colour image, width x height.
    pub rgb: RgbImage,
    /// Instance id per pixel, row-major (index = row * width + col), 0 =
    /// background or anything that is not a listed instance (belt, arm).
    pub seg_ids: Vec<u32>,
    /// The instances; ids in `seg_ids` other than 0 must be listed. A listed
    /// instance with no pixel is reported as not visible.
    pub instances: Vec<Instance>,
}

/// A source image that breaks the contract above.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SourceError {
    #[error("image is {width_px} x {height_px} pixels; both sides must be at least 10 (Ultralytics' minimum)")]
    TooSmall { width_px: u32, height_px: u32 },
    #[error("seg_ids has {got} entries, the {width_px} x {height_px} image needs {expected}")]
    SegLength { width_px: u32, height_px: u32, expected: usize, got: usize },
    #[error("instances: id 0 is reserved for the background")]
    ZeroInstanceId,
    #[error("instances: id {id} is listed twice")]
    DuplicateInstanceId { id: u32 },
    #[error("seg_ids: id {id} at pixel (col {col}, row {row}) is not in instances")]
    UnknownSegId { id: u32, col: u32, row: u32 },
    #[error("instance {id}: {visible_pixels} visible pixels but total_pixels_unoccluded is {total_pixels_unoccluded}")]
    VisibleExceedsUnoccluded { id: u32, visible_pixels: u32, total_pixels_unoccluded: u32 },
}

impl SourceImage {
    /// Width in pixels.
    pub fn width_px(&self) -> u32 {
        self.rgb.width()
    }

    /// Height in pixels.
    pub fn height_px(&self) -> u32 {
        self.rgb.height()
    }

    /// Checks the contract: sizes agree, ids are unique, non-zero and listed,
    /// and no instance shows more pixels than it has unoccluded.
    pub fn validate(&self) -> Result<(), SourceError> {
        let (width_px, height_px) = (self.width_px(), self.height_px());
        if width_px < 10 || height_px < 10 {
            return Err(SourceError::TooSmall { width_px, height_px });
        }
        let expected = width_px as usize * height_px as usize;
        if self.seg_ids.len() != expected {
            return Err(SourceError::SegLength { width_px, height_px, expected, got: self.seg_ids.len() });
        }
        let mut ids: Vec<u32> = self.instances.iter().map(|i| i.id).collect();
        ids.sort_unstable();
        if ids.first() == Some(&0) {
            return Err(SourceError::ZeroInstanceId);
        }
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(SourceError::DuplicateInstanceId { id: w[0] });
        }
        let mut counts = vec![0u32; ids.len()];
        let mut last: Option<(u32, usize)> = None; // ids come in runs: skip the search
        for (index, &id) in self.seg_ids.iter().enumerate() {
            if id == 0 {
                continue;
            }
            let slot = match last {
                Some((last_id, slot)) if last_id == id => slot,
                _ => match ids.binary_search(&id) {
                    Ok(slot) => slot,
                    Err(_) => {
                        return Err(SourceError::UnknownSegId {
                            id,
                            col: (index % width_px as usize) as u32,
                            row: (index / width_px as usize) as u32,
                        })
                    }
                },
            };
            last = Some((id, slot));
            counts[slot] += 1;
        }
        for instance in &self.instances {
            if let (Some(total), Ok(slot)) = (instance.total_pixels_unoccluded, ids.binary_search(&instance.id)) {
                if counts[slot] > total {
                    return Err(SourceError::VisibleExceedsUnoccluded {
                        id: instance.id,
                        visible_pixels: counts[slot],
                        total_pixels_unoccluded: total,
                    });
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source(seg_ids: Vec<u32>, instances: Vec<Instance>) -> SourceImage {
        SourceImage { rgb: RgbImage::new(10, 10), seg_ids, instances }
    }

    fn inst(id: u32, total: Option<u32>) -> Instance {
        Instance { id, kind: ObjectKind::Can, total_pixels_unoccluded: total }
    }

    #[test]
    fn contract_violations_are_named() {
        let mut seg = vec![0u32; 100];
        seg[23] = 7;
        assert_eq!(source(seg.clone(), vec![inst(7, Some(1))]).validate(), Ok(()));
        assert_eq!(source(seg.clone(), vec![]).validate(), Err(SourceError::UnknownSegId { id: 7, col: 3, row: 2 }));
        assert_eq!(
            source(vec![0; 99], vec![]).validate().unwrap_err(),
            SourceError::SegLength { width_px: 10, height_px: 10, expected: 100, got: 99 }
        );
        assert_eq!(source(seg.clone(), vec![inst(7, None), inst(7, None)]).validate(), Err(SourceError::DuplicateInstanceId { id: 7 }));
        assert_eq!(source(seg.clone(), vec![inst(0, None), inst(7, None)]).validate(), Err(SourceError::ZeroInstanceId));
        seg[24] = 7;
        assert!(matches!(
            source(seg, vec![inst(7, Some(1))]).validate(),
            Err(SourceError::VisibleExceedsUnoccluded { id: 7, visible_pixels: 2, .. })
        ));
        let tiny = SourceImage { rgb: RgbImage::new(9, 20), seg_ids: vec![0; 180], instances: vec![] };
        assert!(matches!(tiny.validate(), Err(SourceError::TooSmall { .. })));
    }
}
