//! Preview pictures: an image with its oriented boxes drawn on it (one colour
//! per class, a dot on the first corner of the label line), for a person to
//! look at. Drawing only; never reads or writes label files.
use image::{Rgb, RgbImage};

use super::geometry::PixelPoint;
use super::labels::ImageLabels;

/// Box colour of each YOLO class (apple, cuboid, cylinder, soda_can_top, triangular_prism).
pub const CLASS_COLORS: [Rgb<u8>; 5] =
    [Rgb([255, 40, 40]), Rgb([40, 220, 40]), Rgb([40, 120, 255]), Rgb([255, 220, 0]), Rgb([230, 40, 230])];

fn stamp(image: &mut RgbImage, center: PixelPoint, radius_px: f64, color: Rgb<u8>) {
    let r = radius_px.ceil() as i64;
    let (cx, cy) = (center.x.floor() as i64, center.y.floor() as i64);
    for dy in -r..=r {
        for dx in -r..=r {
            let (x, y) = (cx + dx, cy + dy);
            let inside = ((dx * dx + dy * dy) as f64) <= radius_px * radius_px + 0.25;
            if inside && x >= 0 && y >= 0 && x < image.width() as i64 && y < image.height() as i64 {
                image.put_pixel(x as u32, y as u32, color);
            }
        }
    }
}

/// Draws a segment `thickness_px` wide (pixels outside the image are skipped).
pub fn draw_segment(image: &mut RgbImage, from: PixelPoint, to: PixelPoint, thickness_px: f64, color: Rgb<u8>) {
    let steps = ((to - from).norm() * 2.0).ceil().max(1.0) as usize;
    for i in 0..=steps {
        let t = i as f64 / steps as f64;
        stamp(image, from + (to - from) * t, 0.5 * thickness_px, color);
    }
}

/// Draws a closed polygon's outline.
pub fn draw_polygon(image: &mut RgbImage, corners: &[PixelPoint], thickness_px: f64, color: Rgb<u8>) {
    for i in 0..corners.len() {
        draw_segment(image, corners[i], corners[(i + 1) % corners.len()], thickness_px, color);
    }
}

/// A copy of `rgb` with every kept instance's oriented box drawn on it.
pub fn draw_labels(rgb: &RgbImage, labels: &ImageLabels) -> RgbImage {
    let mut out = rgb.clone();
    let thickness = (rgb.width().max(rgb.height()) as f64 / 400.0).clamp(1.0, 4.0);
    for label in &labels.kept {
        let color = CLASS_COLORS[label.class_index % CLASS_COLORS.len()];
        let corners = label.obb.corners_px();
        draw_polygon(&mut out, &corners, thickness, color);
        stamp(&mut out, corners[0], 1.5 * thickness + 1.0, color);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_and_polygon_touch_their_pixels_only() {
        let mut img = RgbImage::new(20, 20);
        draw_segment(&mut img, PixelPoint::new(2.5, 5.5), PixelPoint::new(17.5, 5.5), 1.0, Rgb([255, 0, 0]));
        assert_eq!(*img.get_pixel(10, 5), Rgb([255, 0, 0]));
        assert_eq!(*img.get_pixel(10, 8), Rgb([0, 0, 0]));
        // off-image corners are clipped, not a panic
        draw_polygon(
            &mut img,
            &[PixelPoint::new(-5.0, -5.0), PixelPoint::new(30.0, 2.0), PixelPoint::new(10.0, 30.0)],
            3.0,
            Rgb([0, 255, 0]),
        );
    }
}
