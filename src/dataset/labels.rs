//! Labels from a segmentation mask: per visible instance its pixel count,
//! visibility, outline, axis-aligned box and minimum-area oriented box, the
//! rules that keep or drop it (every drop reported with its reason), and the
//! Ultralytics label lines. Pure: reads ids, never colours or files.
//!
//! Outline of an instance: the convex hull of its pixel centres, offset
//! outward by a margin g that makes up for the centres lying inside the true
//! edge. By Steiner's formula a convex outline offset by g gains perimeter x g
//! of area, so g = (pixel count - hull area) / hull perimeter, clamped to
//! [0, 0.5] px. For an axis-aligned block of pixels that gives 0.5 px and the
//! block's exact outline; for a rectangle rasterised at a generic angle the
//! outermost centres lie almost on its edges and g is near 0 (a fixed half
//! pixel overshoots such a rectangle by about 1 px per side length). An
//! occluded, non-convex instance has fewer pixels than its hull holds and
//! gets g = 0. The offset rounds each corner with three points. The oriented
//! box is the minimum-area rectangle of the outline (rotating calipers), the
//! axis-aligned box its bounds.
//!
//! Augmented copies (`label_augmented`) carry each instance's outline through
//! the copy's affine map (an affine map takes a convex polygon to the convex
//! polygon of the mapped vertices, so this is exact), clip it to the image
//! and re-fit both boxes; the warped instance mask gives the pixel counts for
//! the rules. Re-fitting on the warped mask instead was measured to grow a
//! 180 x 90 px rectangle turned by 3 deg by 0.6-0.7 px per side length (1.1 %
//! of its area with a bilinear vote, 1.4 % with nearest neighbour): the mask
//! is rasterised twice and the hull catches the edge's wiggles.
use std::collections::BTreeMap;

use nalgebra::Vector2;
use serde::Serialize;

use super::config::LabelConfig;
use super::geometry::{clip_to_box, convex_hull, min_area_rect, signed_area_px2, OrientedRect, PixelAffine, PixelPoint};
use super::source::Instance;
use crate::scene::detector_class;
use crate::scene::ObjectKind;

/// An axis-aligned box, image frame, pixels (a pixel set spanning columns
/// c0..=c1 and rows r0..=r1 has the pixel box [c0, c1 + 1] x [r0, r1 + 1]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AxisBox {
    pub x_min_px: f64,
    pub y_min_px: f64,
    pub x_max_px: f64,
    pub y_max_px: f64,
}

impl AxisBox {
    /// The bounds of some points; None for none.
    pub fn bounding(points: &[PixelPoint]) -> Option<AxisBox> {
        let first = points.first()?;
        let mut b = AxisBox { x_min_px: first.x, y_min_px: first.y, x_max_px: first.x, y_max_px: first.y };
        for p in points {
            b.x_min_px = b.x_min_px.min(p.x);
            b.y_min_px = b.y_min_px.min(p.y);
            b.x_max_px = b.x_max_px.max(p.x);
            b.y_max_px = b.y_max_px.max(p.y);
        }
        Some(b)
    }
}

/// The leftmost and rightmost pixel of an instance in one row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RowSpan {
    pub row: u32,
    pub col_min: u32,
    pub col_max: u32,
}

/// Where one instance's pixels are.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Footprint {
    /// Number of pixels with this id.
    pub visible_pixels: u32,
    /// Extremes per row, rows ascending (gaps inside a row do not matter to
    /// a convex outline).
    pub rows: Vec<RowSpan>,
}

impl Footprint {
    /// The pixel box of the pixels; None without pixels.
    pub fn pixel_box(&self) -> Option<AxisBox> {
        let first = self.rows.first()?;
        let last = self.rows.last()?;
        let col_min = self.rows.iter().map(|r| r.col_min).min()?;
        let col_max = self.rows.iter().map(|r| r.col_max).max()?;
        Some(AxisBox {
            x_min_px: col_min as f64,
            y_min_px: first.row as f64,
            x_max_px: col_max as f64 + 1.0,
            y_max_px: last.row as f64 + 1.0,
        })
    }

    /// Hull of the pixel centres (clockwise on screen; 1 or 2 points for one
    /// pixel or a line of pixels); empty without pixels.
    pub fn centre_hull(&self) -> Vec<PixelPoint> {
        let mut centres: Vec<PixelPoint> = Vec::with_capacity(2 * self.rows.len());
        for span in &self.rows {
            let y = span.row as f64 + 0.5;
            centres.push(PixelPoint::new(span.col_min as f64 + 0.5, y));
            if span.col_max != span.col_min {
                centres.push(PixelPoint::new(span.col_max as f64 + 0.5, y));
            }
        }
        convex_hull(&centres)
    }

    /// The outline polygon (see the module header); empty without pixels.
    pub fn outline(&self) -> Vec<PixelPoint> {
        let hull = self.centre_hull();
        offset_convex(&hull, outline_margin_px(&hull, self.visible_pixels))
    }

    /// The oriented box of the outline; None without pixels.
    pub fn obb(&self) -> Option<OrientedRect> {
        min_area_rect(&self.outline())
    }
}

/// Steiner margin: (pixels - hull area) / hull perimeter, in [0, 0.5] px;
/// 0.5 for a single pixel.
pub fn outline_margin_px(hull: &[PixelPoint], visible_pixels: u32) -> f64 {
    let n = hull.len();
    let perimeter_px: f64 = if n >= 2 { (0..n).map(|i| (hull[(i + 1) % n] - hull[i]).norm()).sum() } else { 0.0 };
    let hull_area_px2 = if n >= 3 { signed_area_px2(hull) } else { 0.0 };
    if perimeter_px > 1e-9 {
        ((visible_pixels as f64 - hull_area_px2) / perimeter_px).clamp(0.0, 0.5)
    } else {
        0.5
    }
}

/// A convex polygon (clockwise on screen, or 1-2 points) offset outward by
/// `margin_px`, each corner rounded by three points (the two edge normals and
/// their bisector); a point becomes a square of side 2 margin, a segment a
/// rectangle around it. Returns the hull of those points.
pub fn offset_convex(hull: &[PixelPoint], margin_px: f64) -> Vec<PixelPoint> {
    let n = hull.len();
    if n == 0 {
        return Vec::new();
    }
    if margin_px <= 0.0 {
        return hull.to_vec();
    }
    let g = margin_px;
    let mut points: Vec<PixelPoint> = Vec::with_capacity(3 * n.max(2));
    if n == 1 {
        for (dx, dy) in [(-g, -g), (g, -g), (g, g), (-g, g)] {
            points.push(hull[0] + Vector2::new(dx, dy));
        }
    } else if n == 2 {
        let u = (hull[1] - hull[0]).normalize() * g;
        let v = Vector2::new(-u.y, u.x);
        points.extend([hull[0] - u - v, hull[1] + u - v, hull[1] + u + v, hull[0] - u + v]);
    } else {
        // outward normal of edge i -> i+1: interior lies on (-u.y, u.x)
        let outward = |i: usize| {
            let u = (hull[(i + 1) % n] - hull[i]).normalize();
            Vector2::new(u.y, -u.x)
        };
        for (i, &corner) in hull.iter().enumerate() {
            let (before, after) = (outward((i + n - 1) % n), outward(i));
            let bisector = before + after;
            points.push(corner + before * g);
            if bisector.norm() > 1e-12 {
                points.push(corner + bisector.normalize() * g);
            }
            points.push(corner + after * g);
        }
    }
    convex_hull(&points)
}

/// Footprints of every non-zero id in a row-major id mask `width_px` wide.
pub fn footprints(seg_ids: &[u32], width_px: u32) -> BTreeMap<u32, Footprint> {
    let mut out: BTreeMap<u32, Footprint> = BTreeMap::new();
    if width_px == 0 {
        return out;
    }
    for (row, line) in seg_ids.chunks(width_px as usize).enumerate() {
        let row = row as u32;
        let mut col = 0usize;
        while col < line.len() {
            let id = line[col];
            let run_start = col;
            while col < line.len() && line[col] == id {
                col += 1;
            }
            if id == 0 {
                continue;
            }
            let fp = out.entry(id).or_default();
            fp.visible_pixels += (col - run_start) as u32;
            match fp.rows.last_mut() {
                Some(span) if span.row == row => span.col_max = (col - 1) as u32,
                _ => fp.rows.push(RowSpan { row, col_min: run_start as u32, col_max: (col - 1) as u32 }),
            }
        }
    }
    out
}

/// A labelled instance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InstanceLabel {
    pub instance_id: u32,
    pub kind: ObjectKind,
    /// YOLO class index into `scene::DETECTOR_LABELS`.
    pub class_index: usize,
    pub visible_pixels: u32,
    /// Visible over unoccluded pixels, 0-1, where the renderer gave the total.
    pub visibility_fraction: Option<f64>,
    /// The oriented box.
    #[serde(skip)]
    pub obb: OrientedRect,
    /// The axis-aligned box (bounds of the outline).
    pub aabb: AxisBox,
    /// The outline polygon, image frame (what augmentation maps).
    #[serde(skip)]
    pub outline_px: Vec<PixelPoint>,
}

/// Why an instance got no label.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum DropReason {
    /// Listed but no pixel of it is in the image.
    NotVisible,
    /// Fewer visible pixels than `labels.min_visible_pixels`.
    TooFewPixels { visible_pixels: u32, min_visible_pixels: u32 },
    /// Augmented copy: less than `augment.min_kept_fraction_at_border` of
    /// its pixels stayed inside the image.
    CutByBorder { kept_fraction: f64, min_kept_fraction: f64 },
    /// Visibility below `labels.min_visibility_fraction`.
    TooOccluded { visibility_fraction: f64, min_visibility_fraction: f64 },
}

impl DropReason {
    /// Short name for counts and tables.
    pub fn name(&self) -> &'static str {
        match self {
            DropReason::NotVisible => "not_visible",
            DropReason::TooFewPixels { .. } => "too_few_pixels",
            DropReason::CutByBorder { .. } => "cut_by_border",
            DropReason::TooOccluded { .. } => "too_occluded",
        }
    }
}

/// An instance without a label, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DroppedInstance {
    pub instance_id: u32,
    pub kind: ObjectKind,
    pub visible_pixels: u32,
    #[serde(flatten)]
    pub reason: DropReason,
}

/// The labels of one image.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImageLabels {
    pub width_px: u32,
    pub height_px: u32,
    pub kept: Vec<InstanceLabel>,
    pub dropped: Vec<DroppedInstance>,
}

fn too_few_or_occluded(visible_pixels: u32, visibility_fraction: Option<f64>, cfg: &LabelConfig) -> Option<DropReason> {
    if visible_pixels < cfg.min_visible_pixels {
        return Some(DropReason::TooFewPixels { visible_pixels, min_visible_pixels: cfg.min_visible_pixels });
    }
    None.or(visibility_fraction
        .filter(|v| *v < cfg.min_visibility_fraction)
        .map(|visibility_fraction| DropReason::TooOccluded { visibility_fraction, min_visibility_fraction: cfg.min_visibility_fraction }))
}

fn label_from_outline(
    id: u32,
    kind: ObjectKind,
    visible_pixels: u32,
    visibility_fraction: Option<f64>,
    outline_px: Vec<PixelPoint>,
) -> Option<InstanceLabel> {
    let obb = min_area_rect(&outline_px)?;
    let aabb = AxisBox::bounding(&outline_px)?;
    Some(InstanceLabel {
        instance_id: id,
        kind,
        class_index: detector_class(kind),
        visible_pixels,
        visibility_fraction,
        obb,
        aabb,
        outline_px,
    })
}

/// Labels every listed instance of a source's row-major id mask, or says why
/// not. Rules in order: not visible, too few pixels, too occluded. Ids in the
/// mask that are not listed are ignored (`SourceImage::validate` rejects them).
pub fn label_image(seg_ids: &[u32], width_px: u32, height_px: u32, instances: &[Instance], cfg: &LabelConfig) -> ImageLabels {
    let prints = footprints(seg_ids, width_px);
    let mut labels = ImageLabels { width_px, height_px, kept: Vec::new(), dropped: Vec::new() };
    for instance in instances {
        let footprint = prints.get(&instance.id);
        let visible_pixels = footprint.map_or(0, |f| f.visible_pixels);
        let visibility_fraction = instance.total_pixels_unoccluded.filter(|&t| t > 0).map(|t| (visible_pixels as f64 / t as f64).min(1.0));
        let outcome = match footprint {
            None => Err(DropReason::NotVisible),
            Some(fp) => match too_few_or_occluded(visible_pixels, visibility_fraction, cfg) {
                Some(reason) => Err(reason),
                None => label_from_outline(instance.id, instance.kind, visible_pixels, visibility_fraction, fp.outline())
                    .ok_or(DropReason::NotVisible),
            },
        };
        match outcome {
            Ok(label) => labels.kept.push(label),
            Err(reason) => labels.dropped.push(DroppedInstance { instance_id: instance.id, kind: instance.kind, visible_pixels, reason }),
        }
    }
    labels
}

/// Labels an augmented copy: each instance kept in the source has its outline
/// carried through `output_from_source` and clipped to the copy's
/// width_px x height_px (see the module header), and its visible pixels
/// counted in the copy's warped id mask. Rules in order: not visible, too few
/// pixels, cut by the border (fewer than `min_kept_fraction` of the pixels it
/// would have: source pixels times the map's area scale), too occluded.
/// Instances dropped in the source stay dropped, for the same reason.
pub fn label_augmented(
    warped_ids: &[u32],
    width_px: u32,
    height_px: u32,
    source_labels: &ImageLabels,
    output_from_source: &PixelAffine,
    cfg: &LabelConfig,
    min_kept_fraction: f64,
) -> ImageLabels {
    let prints = footprints(warped_ids, width_px);
    let area_scale = output_from_source.area_scale();
    let mut labels = ImageLabels { width_px, height_px, kept: Vec::new(), dropped: Vec::new() };
    for source in &source_labels.kept {
        let visible_pixels = prints.get(&source.instance_id).map_or(0, |f| f.visible_pixels);
        let expected_px = source.visible_pixels as f64 * area_scale;
        let kept_fraction = if expected_px > 0.0 { (visible_pixels as f64 / expected_px).min(1.0) } else { 0.0 };
        let visibility_fraction = source.visibility_fraction.map(|v| (v * kept_fraction).min(1.0));
        let mapped: Vec<PixelPoint> = source.outline_px.iter().map(|p| output_from_source.apply(p)).collect();
        let outline = clip_to_box(&convex_hull(&mapped), 0.0, 0.0, width_px as f64, height_px as f64);
        let outcome = if visible_pixels == 0 || outline.len() < 3 {
            Err(DropReason::NotVisible)
        } else if visible_pixels >= cfg.min_visible_pixels && kept_fraction < min_kept_fraction {
            Err(DropReason::CutByBorder { kept_fraction, min_kept_fraction })
        } else if let Some(reason) = too_few_or_occluded(visible_pixels, visibility_fraction, cfg) {
            Err(reason)
        } else {
            label_from_outline(source.instance_id, source.kind, visible_pixels, visibility_fraction, outline).ok_or(DropReason::NotVisible)
        };
        match outcome {
            Ok(label) => labels.kept.push(label),
            Err(reason) => {
                labels.dropped.push(DroppedInstance { instance_id: source.instance_id, kind: source.kind, visible_pixels, reason })
            }
        }
    }
    labels.dropped.extend(source_labels.dropped.iter().cloned());
    labels
}

fn normalised(value_px: f64, size_px: u32) -> f64 {
    (value_px / size_px as f64).clamp(0.0, 1.0)
}

/// An Ultralytics OBB line `class x1 y1 x2 y2 x3 y3 x4 y4`: the corners
/// clockwise on screen from the top-most one (`OrientedRect::corners_px`),
/// normalised by the image size and clamped to [0, 1] (the minimum-area
/// rectangle of an outline clipped at the border can reach past it by a
/// fraction of a pixel at its corners).
pub fn obb_line(class_index: usize, rect: &OrientedRect, width_px: u32, height_px: u32, decimals: usize) -> String {
    let mut line = class_index.to_string();
    for corner in rect.corners_px() {
        line.push_str(&format!(" {:.*} {:.*}", decimals, normalised(corner.x, width_px), decimals, normalised(corner.y, height_px)));
    }
    line
}

/// An Ultralytics detect line `class xc yc w h`, normalised.
pub fn detect_line(class_index: usize, aabb: &AxisBox, width_px: u32, height_px: u32, decimals: usize) -> String {
    let (x0, x1) = (normalised(aabb.x_min_px, width_px), normalised(aabb.x_max_px, width_px));
    let (y0, y1) = (normalised(aabb.y_min_px, height_px), normalised(aabb.y_max_px, height_px));
    format!(
        "{class_index} {:.*} {:.*} {:.*} {:.*}",
        decimals,
        0.5 * (x0 + x1),
        decimals,
        0.5 * (y0 + y1),
        decimals,
        x1 - x0,
        decimals,
        y1 - y0
    )
}

/// The OBB label file of an image: one line per kept instance, each ending in
/// a newline (empty for an image with no label: a background image).
pub fn obb_label_text(labels: &ImageLabels, decimals: usize) -> String {
    labels.kept.iter().map(|l| obb_line(l.class_index, &l.obb, labels.width_px, labels.height_px, decimals) + "\n").collect()
}

/// The detect label file of an image.
pub fn detect_label_text(labels: &ImageLabels, decimals: usize) -> String {
    labels.kept.iter().map(|l| detect_line(l.class_index, &l.aabb, labels.width_px, labels.height_px, decimals) + "\n").collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mask `w` x `h` with `id` on every pixel whose centre `inside` accepts.
    fn raster(w: u32, h: u32, id: u32, inside: impl Fn(f64, f64) -> bool) -> Vec<u32> {
        (0..h).flat_map(|r| (0..w).map(move |c| (c, r))).map(|(c, r)| if inside(c as f64 + 0.5, r as f64 + 0.5) { id } else { 0 }).collect()
    }

    fn inst(id: u32, kind: ObjectKind, total: Option<u32>) -> Instance {
        Instance { id, kind, total_pixels_unoccluded: total }
    }

    #[test]
    fn axis_aligned_block_gets_its_exact_outline() {
        let seg = raster(40, 30, 5, |x, y| (10.0..22.0).contains(&x) && (4.0..9.0).contains(&y));
        let fp = &footprints(&seg, 40)[&5];
        assert_eq!(fp.visible_pixels, 60);
        assert_eq!(fp.pixel_box().unwrap(), AxisBox { x_min_px: 10.0, y_min_px: 4.0, x_max_px: 22.0, y_max_px: 9.0 });
        let obb = fp.obb().unwrap();
        assert!((obb.center_px - PixelPoint::new(16.0, 6.5)).norm() < 1e-9);
        assert!((obb.width_px - 12.0).abs() < 1e-9 && (obb.height_px - 5.0).abs() < 1e-9 && obb.angle_rad == 0.0);
    }

    /// The acceptance test of the issue on synthetic geometry: a rectangle
    /// rasterised at an angle gets a box within 1 px (centre, sides) and 1 deg.
    #[test]
    fn rotated_rectangle_box_within_1px_and_1deg() {
        let (cx, cy, w, h) = (80.3, 61.7, 70.0, 30.0);
        for deg in [0.0f64, 5.0, 12.5, 30.0, 45.0, 63.0, 80.0] {
            let a = deg.to_radians();
            let seg = raster(160, 120, 1, |x, y| {
                let (dx, dy) = (x - cx, y - cy);
                (dx * a.cos() + dy * a.sin()).abs() <= w / 2.0 && (-dx * a.sin() + dy * a.cos()).abs() <= h / 2.0
            });
            let obb = footprints(&seg, 160)[&1].obb().unwrap();
            assert!((obb.center_px - PixelPoint::new(cx, cy)).norm() < 1.0, "{deg}: centre {:?}", obb.center_px);
            assert!((obb.width_px - w).abs() < 1.0 && (obb.height_px - h).abs() < 1.0, "{deg}: {} x {}", obb.width_px, obb.height_px);
            assert!((obb.angle_rad.to_degrees() - deg).abs() < 1.0, "{deg}: angle {}", obb.angle_rad.to_degrees());
        }
    }

    #[test]
    fn single_pixel_and_single_row_are_boxes_not_failures() {
        let mut seg = vec![0u32; 100];
        seg[55] = 3;
        let obb = footprints(&seg, 10)[&3].obb().unwrap();
        assert!((obb.width_px - 1.0).abs() < 1e-12 && (obb.height_px - 1.0).abs() < 1e-12);
        assert!((obb.center_px - PixelPoint::new(5.5, 5.5)).norm() < 1e-12);
        let seg = raster(10, 10, 4, |x, y| y < 1.0 && (2.0..7.0).contains(&x));
        let obb = footprints(&seg, 10)[&4].obb().unwrap();
        assert!((obb.width_px - 5.0).abs() < 1e-12 && (obb.height_px - 1.0).abs() < 1e-12);
        assert!(offset_convex(&[], 0.5).is_empty());
    }

    #[test]
    fn steiner_margin_is_half_a_pixel_for_blocks_and_small_for_tilted_edges() {
        let block = footprints(&raster(40, 40, 1, |x, y| (5.0..25.0).contains(&x) && (5.0..15.0).contains(&y)), 40);
        assert_eq!(outline_margin_px(&block[&1].centre_hull(), block[&1].visible_pixels), 0.5);
        let a = 0.3f64;
        let tilted = footprints(
            &raster(200, 200, 1, |x, y| {
                let (dx, dy) = (x - 100.0, y - 100.0);
                (dx * a.cos() + dy * a.sin()).abs() <= 60.0 && (-dx * a.sin() + dy * a.cos()).abs() <= 30.0
            }),
            200,
        );
        let g = outline_margin_px(&tilted[&1].centre_hull(), tilted[&1].visible_pixels);
        assert!(g < 0.2, "margin {g}");
    }

    #[test]
    fn rules_drop_with_reasons_and_keep_the_rest() {
        let mut seg = raster(50, 50, 1, |x, y| x < 20.0 && y < 20.0); // 400 px
        seg[49 * 50 + 49] = 2; // one pixel
        for px in seg.iter_mut().skip(30 * 50).take(100) {
            *px = 3; // two full rows: 100 px
        }
        let instances = [
            inst(1, ObjectKind::Carton, Some(400)),
            inst(2, ObjectKind::Apple, None),
            inst(3, ObjectKind::Can, Some(1000)),
            inst(4, ObjectKind::Prism, None),
        ];
        let cfg = LabelConfig { min_visible_pixels: 64, min_visibility_fraction: 0.25 };
        let labels = label_image(&seg, 50, 50, &instances, &cfg);
        assert_eq!(labels.kept.len(), 1);
        assert_eq!((labels.kept[0].instance_id, labels.kept[0].class_index, labels.kept[0].visibility_fraction), (1, 1, Some(1.0)));
        let reasons: Vec<(u32, &str)> = labels.dropped.iter().map(|d| (d.instance_id, d.reason.name())).collect();
        assert_eq!(reasons, vec![(2, "too_few_pixels"), (3, "too_occluded"), (4, "not_visible")]);
    }

    #[test]
    fn augmented_labels_follow_the_map_and_the_border_rule() {
        // a 30 x 20 block at (10, 10); the map moves it 25 px right in a 50 x 50 image
        let seg = raster(50, 50, 1, |x, y| (10.0..40.0).contains(&x) && (10.0..30.0).contains(&y));
        let source =
            label_image(&seg, 50, 50, &[inst(1, ObjectKind::Carton, Some(600)), inst(2, ObjectKind::Can, None)], &LabelConfig::default());
        assert_eq!((source.kept.len(), source.dropped.len()), (1, 1));
        let shift = PixelAffine::translation(25.0, 0.0);
        let warped = raster(50, 50, 1, |x, y| (35.0..65.0).contains(&x) && (10.0..30.0).contains(&y)); // 15 of 30 columns left
        let cut = label_augmented(&warped, 50, 50, &source, &shift, &LabelConfig::default(), 0.6);
        assert!(matches!(cut.dropped[0].reason, DropReason::CutByBorder { kept_fraction, .. } if (kept_fraction - 0.5).abs() < 1e-12));
        assert_eq!(cut.dropped[1].reason, DropReason::NotVisible, "dropped in the source, dropped in the copy");
        let kept = label_augmented(&warped, 50, 50, &source, &shift, &LabelConfig::default(), 0.4);
        let label = &kept.kept[0];
        // the box is clipped at x = 50: 15 x 20 centred at (42.5, 20)
        assert!((label.obb.center_px - PixelPoint::new(42.5, 20.0)).norm() < 1e-9, "{:?}", label.obb);
        assert!((label.obb.width_px - 15.0).abs() < 1e-9 && (label.obb.height_px - 20.0).abs() < 1e-9, "{:?}", label.obb);
        assert_eq!(label.visibility_fraction, Some(0.5));
        assert_eq!(label.aabb, AxisBox { x_min_px: 35.0, y_min_px: 10.0, x_max_px: 50.0, y_max_px: 30.0 });
    }

    #[test]
    fn ultralytics_lines_are_normalised_clockwise_from_top_left() {
        let rect = OrientedRect::new(PixelPoint::new(50.0, 25.0), 20.0, 10.0, 0.0);
        assert_eq!(obb_line(3, &rect, 100, 50, 4), "3 0.4000 0.4000 0.6000 0.4000 0.6000 0.6000 0.4000 0.6000");
        let aabb = AxisBox { x_min_px: 40.0, y_min_px: 20.0, x_max_px: 60.0, y_max_px: 30.0 };
        assert_eq!(detect_line(1, &aabb, 100, 50, 3), "1 0.500 0.500 0.200 0.200");
        // a box reaching past the border is clamped into [0, 1]
        let edge = OrientedRect::new(PixelPoint::new(1.0, 1.0), 4.0, 4.0, 0.3);
        let line = obb_line(0, &edge, 10, 10, 6);
        for v in line.split(' ').skip(1) {
            let v: f64 = v.parse().unwrap();
            assert!((0.0..=1.0).contains(&v));
        }
    }
}
