//! Segmentation ids: what each pixel of the segmentation image names, as a
//! `u32` that encodes the physics layer's [`ColliderRef`] (a rigid body, or
//! one link of a multibody), 0 for the background; the colour code of
//! seg.png and its legend. Pure: no GL, no world.
//!
//! Layout: bits 31-30 the kind (01 rigid body, 10 multibody link); for a
//! body, bits 29-0 its index; for a link, bits 29-12 the multibody index and
//! bits 11-0 the link index + 1 (0 = the base, Bullet's link -1).
use serde::Serialize;

use super::RenderError;
use crate::physics::{BodyHandle, ColliderRef, MultiBodyHandle};

/// The id of pixels that show no body.
pub const BACKGROUND_ID: u32 = 0;
const KIND_BODY: u32 = 1 << 30;
const KIND_LINK: u32 = 2 << 30;
const KIND_MASK: u32 = 3 << 30;
const MAX_BODY: i32 = (1 << 30) - 1;
const MAX_MULTIBODY: i32 = (1 << 18) - 1;
const MAX_LINK: i32 = (1 << 12) - 2;

/// The id of a collider.
pub fn encode_seg_id(collider: ColliderRef) -> Result<u32, RenderError> {
    match collider {
        ColliderRef::Body(BodyHandle(b)) => {
            if !(0..=MAX_BODY).contains(&b) {
                return Err(RenderError::invalid("segmentation id", format!("body index {b} is not in 0..={MAX_BODY}")));
            }
            Ok(KIND_BODY | b as u32)
        }
        ColliderRef::Link(MultiBodyHandle(m), link) => {
            if !(0..=MAX_MULTIBODY).contains(&m) || !(-1..=MAX_LINK).contains(&link) {
                return Err(RenderError::invalid("segmentation id", format!("multibody {m} link {link} is out of range")));
            }
            Ok(KIND_LINK | (m as u32) << 12 | (link + 1) as u32)
        }
    }
}

/// What an id names: `Some(None)` for the background, `None` for a value
/// no collider encodes to.
pub fn decode_seg_id(id: u32) -> Option<Option<ColliderRef>> {
    if id == BACKGROUND_ID {
        return Some(None);
    }
    match id & KIND_MASK {
        KIND_BODY => Some(Some(ColliderRef::Body(BodyHandle((id & !KIND_MASK) as i32)))),
        KIND_LINK => {
            let m = ((id & !KIND_MASK) >> 12) as i32;
            let link = (id & 0xfff) as i32 - 1;
            Some(Some(ColliderRef::Link(MultiBodyHandle(m), link)))
        }
        _ => None,
    }
}

/// Colour of the `index`-th legend entry in seg.png (index 0 = background,
/// black): golden-ratio hues at two saturations and two values, distinct
/// for the first 256 entries.
pub fn palette_rgb(index: usize) -> [u8; 3] {
    if index == 0 {
        return [0, 0, 0];
    }
    let k = index - 1;
    let hue = (k as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let (s, v) = match (k / 7) % 4 {
        0 => (0.85, 1.0),
        1 => (0.55, 0.85),
        2 => (0.95, 0.7),
        _ => (0.4, 1.0),
    };
    let c = v * s;
    let x = c * (1.0 - ((hue % 2.0) - 1.0).abs());
    let (r, g, b) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [((r + m) * 255.0).round() as u8, ((g + m) * 255.0).round() as u8, ((b + m) * 255.0).round() as u8]
}

/// One entry of seg.json's legend.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegEntry {
    /// The id in the segmentation image.
    pub id: u32,
    /// Its colour in seg.png.
    pub rgb: [u8; 3],
    /// "body" or "link".
    pub kind: &'static str,
    /// Rigid-body or multibody index (the physics handle's number).
    pub body: i32,
    /// Bullet link index (-1 = base) for links.
    pub link: Option<i32>,
    /// The part's name (e.g. "panda_link3", "belt", "can").
    pub name: String,
    /// Its role in the cell: robot, belt, table, bin, object.
    pub role: String,
}

/// The legend of named colliders: entry `k` gets `palette_rgb(k + 1)`.
/// Colliders named twice keep their first name.
pub fn legend(parts: &[(ColliderRef, String, String)]) -> Result<Vec<SegEntry>, RenderError> {
    let mut out: Vec<SegEntry> = Vec::new();
    for (collider, name, role) in parts {
        let id = encode_seg_id(*collider)?;
        if out.iter().any(|e| e.id == id) {
            continue;
        }
        let (kind, body, link) = match collider {
            ColliderRef::Body(b) => ("body", b.0, None),
            ColliderRef::Link(m, l) => ("link", m.0, Some(*l)),
        };
        out.push(SegEntry { id, rgb: palette_rgb(out.len() + 1), kind, body, link, name: name.clone(), role: role.clone() });
    }
    Ok(out)
}

/// The colour-coded segmentation image (RGB8, row-major) for a legend;
/// ids missing from the legend are drawn white.
pub fn colorize(ids: &[u32], legend: &[SegEntry], out: &mut Vec<u8>) {
    out.clear();
    out.reserve(ids.len() * 3);
    let mut last = (u32::MAX, [255u8; 3]);
    for &id in ids {
        if id != last.0 {
            let rgb =
                if id == BACKGROUND_ID { [0, 0, 0] } else { legend.iter().find(|e| e.id == id).map(|e| e.rgb).unwrap_or([255, 255, 255]) };
            last = (id, rgb);
        }
        out.extend_from_slice(&last.1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip_for_bodies_and_links() {
        for c in [
            ColliderRef::Body(BodyHandle(0)),
            ColliderRef::Body(BodyHandle(12345)),
            ColliderRef::Link(MultiBodyHandle(0), -1),
            ColliderRef::Link(MultiBodyHandle(3), 10),
        ] {
            let id = encode_seg_id(c).unwrap();
            assert_ne!(id, BACKGROUND_ID);
            assert_eq!(decode_seg_id(id), Some(Some(c)));
        }
        assert_eq!(decode_seg_id(0), Some(None));
        assert_eq!(decode_seg_id(3 << 30), None);
        assert!(encode_seg_id(ColliderRef::Body(BodyHandle(-1))).is_err());
        assert!(encode_seg_id(ColliderRef::Link(MultiBodyHandle(0), -2)).is_err());
        // Base and first link of a multibody differ from a body of the same number.
        let a = encode_seg_id(ColliderRef::Link(MultiBodyHandle(1), -1)).unwrap();
        let b = encode_seg_id(ColliderRef::Body(BodyHandle(1))).unwrap();
        assert_ne!(a, b);
    }

    #[test]
    fn palette_colours_are_distinct() {
        let mut seen = std::collections::HashSet::new();
        for k in 0..256 {
            assert!(seen.insert(palette_rgb(k)), "entry {k} repeats {:?}", palette_rgb(k));
        }
    }

    #[test]
    fn colorize_uses_the_legend() {
        let parts = vec![
            (ColliderRef::Body(BodyHandle(2)), "belt".to_string(), "belt".to_string()),
            (ColliderRef::Link(MultiBodyHandle(0), 3), "panda_link4".to_string(), "robot".to_string()),
        ];
        let legend = legend(&parts).unwrap();
        assert_eq!(legend.len(), 2);
        let ids = [0, legend[1].id, legend[0].id, 77];
        let mut rgb = Vec::new();
        colorize(&ids, &legend, &mut rgb);
        assert_eq!(&rgb[0..3], &[0, 0, 0]);
        assert_eq!(&rgb[3..6], &legend[1].rgb);
        assert_eq!(&rgb[6..9], &legend[0].rgb);
        assert_eq!(&rgb[9..12], &[255, 255, 255]);
    }
}
