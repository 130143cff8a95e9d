//! PAPER.md's augmentation of one source image into one augmented copy:
//! drawing the parameters from the caller's RNG, composing the geometric
//! steps into one affine map, warping the image (bilinear) and the instance
//! mask (nearest neighbour) by that same map, the photometric steps, and
//! re-fitting the labels on the warped mask. Owns no files and no state.
//!
//! Per copy, in this order: horizontal flip (p 0.5), vertical flip (p 0.5),
//! one of {none, 90 cw, 90 ccw, 180} (a quarter turn swaps width and
//! height), rotation about the centre (+-15 deg), shear about the centre
//! (+-15 deg horizontal, then +-15 deg vertical), then exposure (x (1 +- 10 %)),
//! Gaussian blur (sigma 0-2 px) and salt-and-pepper on 1.25 % of the pixels.
//! The map goes from the source's image frame to the copy's (see
//! geometry.rs for the frame); the copy keeps the (turned) source size and
//! what the warp brings in from outside the source is `fill_rgb`.
//!
//! Labels of a copy (labels.rs `label_augmented`): each instance's outline
//! polygon (the hull of its visible pixels, not only its box's 4 corners) is
//! mapped, clipped to the copy and re-fitted; so the new box is tight after
//! shear (a sheared disc is an ellipse, whose box is smaller than the box of
//! the sheared square around the disc) and exact under the map, while the
//! warped mask supplies the pixel counts for the border rule: drop when
//! fewer than `min_kept_fraction_at_border` (default 50 %) of the pixels the
//! instance would have remain inside the image.
use image::{Rgb, RgbImage};
use rand::Rng;
use serde::Serialize;

use super::config::{AugmentConfig, LabelConfig};
use super::geometry::{PixelAffine, PixelPoint};
use super::labels::{label_augmented, ImageLabels};
use super::source::SourceImage;

/// The quarter-turn step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum QuarterTurn {
    None,
    /// 90 deg clockwise on screen.
    Cw90,
    /// 90 deg counter-clockwise on screen.
    Ccw90,
    Half,
}

/// The drawn parameters of one augmented copy (recorded in the manifest).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AugmentParams {
    pub hflip: bool,
    pub vflip: bool,
    pub quarter_turn: QuarterTurn,
    /// Rotation about the image centre, degrees, positive clockwise on screen.
    pub rotation_deg: f64,
    /// Horizontal shear angle, degrees: x' = x + tan(angle) (y - cy).
    pub shear_x_deg: f64,
    /// Vertical shear angle, degrees: y' = y + tan(angle) (x - cx).
    pub shear_y_deg: f64,
    /// Factor on every channel.
    pub exposure_gain: f64,
    /// Gaussian blur sigma, pixels (0: none).
    pub blur_sigma_px: f64,
    /// Fraction of pixels set to salt or pepper.
    pub noise_pixel_fraction: f64,
}

fn symmetric(rng: &mut impl Rng, max: f64) -> f64 {
    if max > 0.0 {
        rng.random_range(-max..=max)
    } else {
        0.0
    }
}

impl AugmentParams {
    /// Draws one copy's parameters, always in the order of the fields.
    pub fn sample(cfg: &AugmentConfig, rng: &mut impl Rng) -> AugmentParams {
        let hflip = rng.random_bool(cfg.hflip_probability);
        let vflip = rng.random_bool(cfg.vflip_probability);
        let quarter_turn = if cfg.quarter_turns {
            [QuarterTurn::None, QuarterTurn::Cw90, QuarterTurn::Ccw90, QuarterTurn::Half][rng.random_range(0..4usize)]
        } else {
            QuarterTurn::None
        };
        let rotation_deg = symmetric(rng, cfg.max_rotation_deg);
        let shear_x_deg = symmetric(rng, cfg.max_shear_x_deg);
        let shear_y_deg = symmetric(rng, cfg.max_shear_y_deg);
        let exposure_gain = 1.0 + symmetric(rng, cfg.max_exposure_fraction);
        let blur_sigma_px = if cfg.max_blur_sigma_px > 0.0 { rng.random_range(0.0..=cfg.max_blur_sigma_px) } else { 0.0 };
        AugmentParams {
            hflip,
            vflip,
            quarter_turn,
            rotation_deg,
            shear_x_deg,
            shear_y_deg,
            exposure_gain,
            blur_sigma_px,
            noise_pixel_fraction: cfg.noise_pixel_fraction,
        }
    }

    /// The identity augmentation (no change at all).
    pub fn identity() -> AugmentParams {
        AugmentParams {
            hflip: false,
            vflip: false,
            quarter_turn: QuarterTurn::None,
            rotation_deg: 0.0,
            shear_x_deg: 0.0,
            shear_y_deg: 0.0,
            exposure_gain: 1.0,
            blur_sigma_px: 0.0,
            noise_pixel_fraction: 0.0,
        }
    }
}

/// x' = width - x.
pub fn hflip_map(width_px: u32) -> PixelAffine {
    PixelAffine::from_parts(-1.0, 0.0, 0.0, 1.0, width_px as f64, 0.0)
}

/// y' = height - y.
pub fn vflip_map(height_px: u32) -> PixelAffine {
    PixelAffine::from_parts(1.0, 0.0, 0.0, -1.0, 0.0, height_px as f64)
}

/// The quarter turn of a width x height image and the turned size (exact
/// integer matrices, so pixels map onto pixels).
pub fn quarter_turn_map(turn: QuarterTurn, width_px: u32, height_px: u32) -> (PixelAffine, u32, u32) {
    let (w, h) = (width_px as f64, height_px as f64);
    match turn {
        QuarterTurn::None => (PixelAffine::identity(), width_px, height_px),
        // top-left (0, 0) goes to the top-right (h, 0) of the h-wide result
        QuarterTurn::Cw90 => (PixelAffine::from_parts(0.0, -1.0, 1.0, 0.0, h, 0.0), height_px, width_px),
        // top-left goes to the bottom-left (0, w)
        QuarterTurn::Ccw90 => (PixelAffine::from_parts(0.0, 1.0, -1.0, 0.0, 0.0, w), height_px, width_px),
        QuarterTurn::Half => (PixelAffine::from_parts(-1.0, 0.0, 0.0, -1.0, w, h), width_px, height_px),
    }
}

/// Rotation by `angle_deg` (positive clockwise on screen) about `center_px`.
pub fn rotation_map(center_px: PixelPoint, angle_deg: f64) -> PixelAffine {
    let (s, c) = angle_deg.to_radians().sin_cos();
    PixelAffine::about(center_px, c, -s, s, c)
}

/// Horizontal shear, then vertical shear, about `center_px` (area-preserving).
pub fn shear_map(center_px: PixelPoint, shear_x_deg: f64, shear_y_deg: f64) -> PixelAffine {
    let (kx, ky) = (shear_x_deg.to_radians().tan(), shear_y_deg.to_radians().tan());
    PixelAffine::about(center_px, 1.0, 0.0, ky, 1.0) * PixelAffine::about(center_px, 1.0, kx, 0.0, 1.0)
}

/// The composed geometric step of a copy: the map from the source's frame to
/// the copy's and the copy's size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometricMap {
    pub output_from_source: PixelAffine,
    pub width_px: u32,
    pub height_px: u32,
}

/// Composes flips, quarter turn, rotation and shear for a width x height source.
pub fn geometric_map(params: &AugmentParams, width_px: u32, height_px: u32) -> GeometricMap {
    let mut map = PixelAffine::identity();
    if params.hflip {
        map = hflip_map(width_px) * map;
    }
    if params.vflip {
        map = vflip_map(height_px) * map;
    }
    let (turn, w, h) = quarter_turn_map(params.quarter_turn, width_px, height_px);
    let center = PixelPoint::new(0.5 * w as f64, 0.5 * h as f64);
    map = shear_map(center, params.shear_x_deg, params.shear_y_deg) * rotation_map(center, params.rotation_deg) * turn * map;
    GeometricMap { output_from_source: map, width_px: w, height_px: h }
}

/// Warps an image by `output_from_source` into `width_px` x `height_px`:
/// each output pixel centre is mapped back and sampled bilinearly between
/// source pixel centres; taps outside the source read `fill`. A singular map
/// gives an all-`fill` image.
pub fn warp_rgb_bilinear(source: &RgbImage, output_from_source: &PixelAffine, width_px: u32, height_px: u32, fill: Rgb<u8>) -> RgbImage {
    let mut out = RgbImage::from_pixel(width_px, height_px, fill);
    let Some(source_from_output) = output_from_source.inverse() else {
        return out;
    };
    let (sw, sh) = (source.width() as i64, source.height() as i64);
    let raw = source.as_raw();
    let tap = |x: i64, y: i64| -> [f32; 3] {
        if x < 0 || y < 0 || x >= sw || y >= sh {
            [fill[0] as f32, fill[1] as f32, fill[2] as f32]
        } else {
            let i = 3 * (y * sw + x) as usize; // straight from the rows
            [raw[i] as f32, raw[i + 1] as f32, raw[i + 2] as f32]
        }
    };
    for (col, row, pixel) in out.enumerate_pixels_mut() {
        let p = source_from_output.apply(&PixelPoint::new(col as f64 + 0.5, row as f64 + 0.5));
        let (sx, sy) = (p.x - 0.5, p.y - 0.5); // in pixel-index units
        let (x0, y0) = (floor_f64(sx), floor_f64(sy));
        if x0 < -1.0 || y0 < -1.0 || x0 >= sw as f64 || y0 >= sh as f64 {
            continue; // all four taps outside: fill
        }
        let (fx, fy) = ((sx - x0) as f32, (sy - y0) as f32);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let (a, b, c, d) = (tap(x0, y0), tap(x0 + 1, y0), tap(x0, y0 + 1), tap(x0 + 1, y0 + 1));
        for ch in 0..3 {
            let top = a[ch] * (1.0 - fx) + b[ch] * fx;
            let bottom = c[ch] * (1.0 - fx) + d[ch] * fx;
            pixel[ch] = round_to_u8(top * (1.0 - fy) + bottom * fy);
        }
    }
    out
}

/// Warps a row-major id mask (`source_width_px` wide) by the same map, nearest
/// neighbour: an output pixel takes the id of the source pixel its centre maps
/// into, 0 outside the source.
pub fn warp_ids_nearest(
    seg_ids: &[u32],
    source_width_px: u32,
    source_height_px: u32,
    output_from_source: &PixelAffine,
    width_px: u32,
    height_px: u32,
) -> Vec<u32> {
    let mut out = vec![0u32; width_px as usize * height_px as usize];
    let Some(source_from_output) = output_from_source.inverse() else {
        return out;
    };
    let (sw, sh) = (source_width_px as f64, source_height_px as f64);
    for (index, id) in out.iter_mut().enumerate() {
        let (col, row) = (index % width_px as usize, index / width_px as usize);
        let p = source_from_output.apply(&PixelPoint::new(col as f64 + 0.5, row as f64 + 0.5));
        if p.x >= 0.0 && p.y >= 0.0 && p.x < sw && p.y < sh {
            *id = seg_ids[p.y as usize * source_width_px as usize + p.x as usize];
        }
    }
    out
}

/// Warps a row-major id mask by the same map as the image, by a bilinear
/// vote: an output pixel centre is mapped back, the four source pixel centres
/// around it get their bilinear weights, and the id with the largest total
/// weight wins (0 outside the source). For one instance on background that is
/// the 0.5 level of the bilinearly interpolated mask, which follows a straight
/// edge to about a quarter pixel, where nearest neighbour copies the source's
/// pixel staircase a second time and grows a rotated box by about 1 px per
/// side length. On pixel-exact maps (flips, quarter turns) both are a copy.
pub fn warp_ids_bilinear_vote(
    seg_ids: &[u32],
    source_width_px: u32,
    source_height_px: u32,
    output_from_source: &PixelAffine,
    width_px: u32,
    height_px: u32,
) -> Vec<u32> {
    let mut out = vec![0u32; width_px as usize * height_px as usize];
    let Some(source_from_output) = output_from_source.inverse() else {
        return out;
    };
    let (sw, sh) = (source_width_px as i64, source_height_px as i64);
    let id_at = |x: i64, y: i64| if x < 0 || y < 0 || x >= sw || y >= sh { 0 } else { seg_ids[(y * sw + x) as usize] };
    for (index, id) in out.iter_mut().enumerate() {
        let (col, row) = (index % width_px as usize, index / width_px as usize);
        let p = source_from_output.apply(&PixelPoint::new(col as f64 + 0.5, row as f64 + 0.5));
        let (sx, sy) = (p.x - 0.5, p.y - 0.5);
        let (x0, y0) = (floor_f64(sx), floor_f64(sy));
        if x0 < -1.0 || y0 < -1.0 || x0 >= sw as f64 || y0 >= sh as f64 {
            continue;
        }
        let (fx, fy) = (sx - x0, sy - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let corners = [id_at(x0, y0), id_at(x0 + 1, y0), id_at(x0, y0 + 1), id_at(x0 + 1, y0 + 1)];
        if corners.iter().all(|&c| c == corners[0]) {
            *id = corners[0]; // one id holds all the weight (the vote below gives the same)
            continue;
        }
        let taps =
            [(corners[0], (1.0 - fx) * (1.0 - fy)), (corners[1], fx * (1.0 - fy)), (corners[2], (1.0 - fx) * fy), (corners[3], fx * fy)];
        let mut best = (0u32, -1.0f64);
        for (k, &(candidate, _)) in taps.iter().enumerate() {
            if taps[..k].iter().any(|t| t.0 == candidate) {
                continue; // already totalled
            }
            let weight: f64 = taps[k..].iter().filter(|t| t.0 == candidate).map(|t| t.1).sum();
            if weight > best.1 + 1e-12 {
                best = (candidate, weight);
            }
        }
        *id = best.0;
    }
    out
}

/// Multiplies every channel by `gain`, rounding and clamping to 0-255.
pub fn apply_exposure(image: &mut RgbImage, gain: f64) {
    let gain = gain as f32;
    for value in image.iter_mut() {
        *value = round_to_u8(*value as f32 * gain);
    }
}

/// A normalised 1-D Gaussian kernel of radius ceil(3 sigma) (taps sum to 1).
pub fn gaussian_kernel(sigma_px: f64) -> Vec<f32> {
    let radius = (3.0 * sigma_px).ceil().max(0.0) as i64;
    let taps: Vec<f64> = (-radius..=radius).map(|i| (-(i * i) as f64 / (2.0 * sigma_px * sigma_px)).exp()).collect();
    let sum: f64 = taps.iter().sum();
    taps.iter().map(|t| (t / sum) as f32).collect()
}

/// Separable Gaussian blur, edges clamped; sigma <= 0.001 px returns a copy.
///
/// Each output value is the kernel's taps summed in order from the left (then
/// from the top), exactly as the tap-by-tap loop computes it; the taps are
/// applied a row at a time (the kernel's weight outer, the pixels inner) so
/// that the compiler vectorizes across pixels, and only the `radius` pixels
/// at each border clamp their taps.
pub fn gaussian_blur(image: &RgbImage, sigma_px: f64) -> RgbImage {
    if sigma_px <= 1e-3 || image.width() == 0 || image.height() == 0 {
        return image.clone();
    }
    let kernel = gaussian_kernel(sigma_px);
    let radius = kernel.len() / 2;
    let (w, h) = (image.width() as usize, image.height() as usize);
    let row_len = 3 * w;
    let src: Vec<f32> = image.iter().map(|&v| v as f32).collect();
    let mut horizontal = vec![0f32; src.len()];
    // The pixels whose taps all fall inside the row.
    let inner = radius..w.saturating_sub(radius).max(radius);
    for (src_row, out_row) in src.chunks_exact(row_len).zip(horizontal.chunks_exact_mut(row_len)) {
        let tap = |x: usize, k: usize, ch: usize| src_row[3 * (x + k).saturating_sub(radius).min(w - 1) + ch];
        for x in (0..inner.start.min(w)).chain(inner.end..w) {
            for ch in 0..3 {
                out_row[3 * x + ch] = kernel.iter().enumerate().fold(0f32, |acc, (k, weight)| acc + weight * tap(x, k, ch));
            }
        }
        if inner.is_empty() {
            continue;
        }
        let out = &mut out_row[3 * inner.start..3 * inner.end];
        for (k, &weight) in kernel.iter().enumerate() {
            add_tap(out, &src_row[3 * (inner.start + k - radius)..3 * (inner.end + k - radius)], weight, k == 0);
        }
    }
    let mut out = RgbImage::new(image.width(), image.height());
    let mut acc = vec![0f32; row_len];
    for (y, out_row) in out.chunks_exact_mut(row_len).enumerate() {
        for (k, &weight) in kernel.iter().enumerate() {
            let ys = (y + k).saturating_sub(radius).min(h - 1);
            add_tap(&mut acc, &horizontal[ys * row_len..(ys + 1) * row_len], weight, k == 0);
        }
        for (o, &a) in out_row.iter_mut().zip(&acc) {
            *o = round_to_u8(a);
        }
    }
    out
}

/// One kernel tap over a run of values: `acc += weight * taps`, or `acc =
/// weight * taps` for the first tap (what `0.0 + weight * v` gives, the
/// products being >= +0).
fn add_tap(acc: &mut [f32], taps: &[f32], weight: f32, first: bool) {
    for (a, &v) in acc.iter_mut().zip(taps) {
        *a = if first { weight * v } else { *a + weight * v };
    }
}

/// `x.round().clamp(0.0, 255.0) as u8` (half away from zero), without the
/// call into libm's `roundf` that `f32::round` makes on baseline x86-64.
#[inline]
pub fn round_to_u8(x: f32) -> u8 {
    if !(x > 0.0) {
        return 0; // negative, zero or NaN
    }
    if x >= 255.0 {
        return 255;
    }
    let whole = x as u32; // truncates: x is in (0, 255)
    let fraction = x - whole as f32; // exact: the bits of x below the point
    (whole + u32::from(fraction >= 0.5)) as u8
}

/// `x.floor()` without the call into libm that `f64::floor` makes on
/// baseline x86-64; exact for every finite `x`.
#[inline]
pub fn floor_f64(x: f64) -> f64 {
    if !(x.abs() < 4.5e15) || x == 0.0 {
        return x.floor(); // past 2^52 every value is whole; NaN, infinities and -0 as floor gives them
    }
    let t = x as i64 as f64; // truncated toward zero
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// Number of noise pixels for an image: `fraction` of them, rounded.
pub fn noise_pixel_count(pixels: usize, fraction: f64) -> usize {
    ((pixels as f64 * fraction).round() as usize).min(pixels)
}

/// Sets `count` distinct pixels, drawn from `rng`, to white or black (p 0.5).
pub fn salt_and_pepper(image: &mut RgbImage, count: usize, rng: &mut impl Rng) {
    let (w, n) = (image.width() as usize, image.width() as usize * image.height() as usize);
    for index in rand::seq::index::sample(rng, n, count.min(n)).into_vec() {
        let value = if rng.random_bool(0.5) { 255 } else { 0 };
        image.put_pixel((index % w) as u32, (index / w) as u32, Rgb([value; 3]));
    }
}

/// One augmented copy with its labels.
#[derive(Debug, Clone)]
pub struct AugmentedImage {
    pub rgb: RgbImage,
    /// The warped instance mask, row-major, the copy's size.
    pub seg_ids: Vec<u32>,
    pub params: AugmentParams,
    pub output_from_source: PixelAffine,
    pub labels: ImageLabels,
}

/// Applies `params` to a source (which `source_labels` labelled): warp, photometric
/// steps (noise drawn from `rng`), labels re-fitted on the warped mask.
pub fn apply_augmentation(
    source: &SourceImage,
    source_labels: &ImageLabels,
    params: AugmentParams,
    label_cfg: &LabelConfig,
    augment_cfg: &AugmentConfig,
    rng: &mut impl Rng,
) -> AugmentedImage {
    let (sw, sh) = (source.width_px(), source.height_px());
    let map = geometric_map(&params, sw, sh);
    let mut rgb = warp_rgb_bilinear(&source.rgb, &map.output_from_source, map.width_px, map.height_px, Rgb(augment_cfg.fill_rgb));
    let seg_ids = warp_ids_bilinear_vote(&source.seg_ids, sw, sh, &map.output_from_source, map.width_px, map.height_px);
    apply_exposure(&mut rgb, params.exposure_gain);
    rgb = gaussian_blur(&rgb, params.blur_sigma_px);
    let count = noise_pixel_count(rgb.width() as usize * rgb.height() as usize, params.noise_pixel_fraction);
    salt_and_pepper(&mut rgb, count, rng);
    let labels = label_augmented(
        &seg_ids,
        map.width_px,
        map.height_px,
        source_labels,
        &map.output_from_source,
        label_cfg,
        augment_cfg.min_kept_fraction_at_border,
    );
    AugmentedImage { rgb, seg_ids, params, output_from_source: map.output_from_source, labels }
}

/// Draws a copy's parameters from `rng` and applies them.
pub fn augment(
    source: &SourceImage,
    source_labels: &ImageLabels,
    label_cfg: &LabelConfig,
    augment_cfg: &AugmentConfig,
    rng: &mut impl Rng,
) -> AugmentedImage {
    let params = AugmentParams::sample(augment_cfg, rng);
    apply_augmentation(source, source_labels, params, label_cfg, augment_cfg, rng)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::geometry::min_area_rect;
    use crate::dataset::labels::{footprints, label_image};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn p(x: f64, y: f64) -> PixelPoint {
        PixelPoint::new(x, y)
    }

    fn close(a: PixelPoint, b: PixelPoint) -> bool {
        (a - b).norm() < 1e-9
    }

    /// The blur as first written, tap by tap with every tap clamped: what
    /// `gaussian_blur` must equal bit for bit (datasets stay the same).
    fn gaussian_blur_tap_by_tap(image: &RgbImage, sigma_px: f64) -> RgbImage {
        let kernel = gaussian_kernel(sigma_px);
        let radius = (kernel.len() / 2) as i64;
        let (w, h) = (image.width() as i64, image.height() as i64);
        let src: Vec<f32> = image.iter().map(|&v| v as f32).collect();
        let mut horizontal = vec![0f32; src.len()];
        for y in 0..h {
            for x in 0..w {
                for ch in 0..3 {
                    let mut acc = 0f32;
                    for (k, weight) in kernel.iter().enumerate() {
                        let xs = (x + k as i64 - radius).clamp(0, w - 1);
                        acc += weight * src[((y * w + xs) * 3 + ch) as usize];
                    }
                    horizontal[((y * w + x) * 3 + ch) as usize] = acc;
                }
            }
        }
        let mut out = RgbImage::new(image.width(), image.height());
        for (x, y, pixel) in out.enumerate_pixels_mut() {
            let (x, y) = (x as i64, y as i64);
            for ch in 0..3 {
                let mut acc = 0f32;
                for (k, weight) in kernel.iter().enumerate() {
                    let ys = (y + k as i64 - radius).clamp(0, h - 1);
                    acc += weight * horizontal[((ys * w + x) * 3 + ch) as usize];
                }
                pixel[ch as usize] = acc.round().clamp(0.0, 255.0) as u8;
            }
        }
        out
    }

    #[test]
    fn the_row_wise_blur_equals_the_tap_by_tap_blur_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // Sizes narrower and shorter than the kernel, and ordinary ones.
        for (w, h, sigma) in [
            (0, 0, 1.0),
            (0, 3, 1.0),
            (3, 0, 1.0),
            (1, 1, 1.5),
            (3, 2, 2.0),
            (5, 9, 1.0),
            (12, 4, 2.0),
            (64, 48, 0.4),
            (97, 61, 1.3),
            (40, 40, 2.0),
        ] {
            let image = RgbImage::from_fn(w, h, |_, _| Rgb([rng.random(), rng.random(), rng.random()]));
            assert_eq!(gaussian_blur(&image, sigma), gaussian_blur_tap_by_tap(&image, sigma), "{w}x{h}, sigma {sigma}");
        }
    }

    #[test]
    fn round_to_u8_and_floor_f64_equal_the_std_functions() {
        let mut values: Vec<f32> =
            vec![-1.0, -0.5, -0.0, 0.0, 0.49999997, 0.5, 0.50000006, 254.49998, 254.5, 254.99998, 255.0, 255.5, 1e9, f32::NAN];
        values.extend((0..=512).map(|k| k as f32 * 0.5));
        values.extend((0..=512).flat_map(|k| {
            let v = k as f32 * 0.5;
            [f32::from_bits(v.to_bits().saturating_sub(1)), f32::from_bits(v.to_bits() + 1)]
        }));
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        values.extend((0..100_000).map(|_| rng.random_range(-2.0f32..260.0)));
        for v in values {
            assert_eq!(round_to_u8(v), v.round().clamp(0.0, 255.0) as u8, "{v:e}");
        }
        let mut xs: Vec<f64> =
            vec![-0.0, 0.0, -0.5, 0.5, -1.0, 1.0, -1e-300, 4.4e15 + 0.5, -4.4e15 - 0.5, 1e20, -1e20, f64::INFINITY, f64::NEG_INFINITY];
        xs.extend((0..100_000).map(|_| rng.random_range(-3000.0..3000.0)));
        for x in xs {
            assert_eq!(floor_f64(x).to_bits(), x.floor().to_bits(), "{x:e}");
        }
        assert!(floor_f64(f64::NAN).is_nan());
    }

    fn test_image(w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| Rgb([(x * 7 % 256) as u8, (y * 13 % 256) as u8, ((x + y) % 256) as u8]))
    }

    #[test]
    fn flip_twice_is_identity_on_points_and_pixels() {
        let (w, h) = (37, 23);
        let q = p(3.25, 17.5);
        assert!(close((hflip_map(w) * hflip_map(w)).apply(&q), q));
        assert!(close((vflip_map(h) * vflip_map(h)).apply(&q), q));
        let img = test_image(w, h);
        let once = warp_rgb_bilinear(&img, &hflip_map(w), w, h, Rgb([0, 0, 0]));
        assert_eq!(once.get_pixel(0, 5), img.get_pixel(w - 1, 5), "flip moves column 0 to the last");
        assert_eq!(warp_rgb_bilinear(&once, &hflip_map(w), w, h, Rgb([0, 0, 0])), img);
    }

    #[test]
    fn quarter_turns_map_known_points_and_compose() {
        let (w, h) = (40u32, 30u32);
        let (cw, tw, th) = quarter_turn_map(QuarterTurn::Cw90, w, h);
        assert_eq!((tw, th), (30, 40));
        assert!(close(cw.apply(&p(0.0, 0.0)), p(30.0, 0.0)), "top-left -> top-right");
        assert!(close(cw.apply(&p(40.0, 0.0)), p(30.0, 40.0)), "top-right -> bottom-right");
        assert!(close(cw.apply(&p(10.0, 5.0)), p(25.0, 10.0)));
        let (ccw, _, _) = quarter_turn_map(QuarterTurn::Ccw90, tw, th);
        assert!(close((ccw * cw).apply(&p(10.0, 5.0)), p(10.0, 5.0)), "ccw undoes cw");
        let (half, _, _) = quarter_turn_map(QuarterTurn::Half, w, h);
        let (cw2, _, _) = quarter_turn_map(QuarterTurn::Cw90, tw, th);
        assert!(close(half.apply(&p(10.0, 5.0)), (cw2 * cw).apply(&p(10.0, 5.0))), "two cw = 180");
        // pixels: the top-left pixel of the source lands in the top-right of the result
        let img = test_image(w, h);
        let turned = warp_rgb_bilinear(&img, &cw, tw, th, Rgb([0, 0, 0]));
        assert_eq!(turned.get_pixel(tw - 1, 0), img.get_pixel(0, 0));
        assert_eq!(turned.get_pixel(tw - 1, th - 1), img.get_pixel(w - 1, 0));
    }

    #[test]
    fn rotation_is_clockwise_on_screen_and_shear_preserves_area() {
        let c = p(50.0, 50.0);
        assert!(close(rotation_map(c, 90.0).apply(&p(60.0, 50.0)), p(50.0, 60.0)), "+x turns to +y (down)");
        let s = shear_map(c, 15.0, -10.0);
        assert!((s.area_scale() - 1.0).abs() < 1e-12);
        assert!(close(s.apply(&c), c), "about the centre");
        let kx = 15f64.to_radians().tan();
        assert!(close(shear_map(c, 15.0, 0.0).apply(&p(50.0, 60.0)), p(50.0 + 10.0 * kx, 60.0)));
    }

    #[test]
    fn rotating_a_labelled_rectangle_keeps_its_area_within_1_percent() {
        // polygon path (exact): rotate the corners, re-fit
        let rect = crate::dataset::geometry::OrientedRect::new(p(200.0, 150.0), 180.0, 90.0, 0.2);
        for deg in [3.0, 15.0, -11.0] {
            let map = rotation_map(p(200.0, 150.0), deg);
            let moved: Vec<PixelPoint> = rect.corners_px().iter().map(|q| map.apply(q)).collect();
            let refit = min_area_rect(&moved).unwrap();
            assert!((refit.area_px2() / rect.area_px2() - 1.0).abs() < 1e-9);
        }
        // what the pipeline does: rasterise, label, warp the mask, carry the outline through the map
        let (w, h) = (400u32, 300u32);
        let seg: Vec<u32> = (0..w * h).map(|i| if rect.contains(&p((i % w) as f64 + 0.5, (i / w) as f64 + 0.5)) { 9 } else { 0 }).collect();
        let instances = [crate::dataset::source::Instance { id: 9, kind: crate::scene::ObjectKind::Carton, total_pixels_unoccluded: None }];
        let source = label_image(&seg, w, h, &instances, &LabelConfig::default());
        let before = source.kept[0].obb;
        assert!((before.area_px2() / rect.area_px2() - 1.0).abs() < 0.005, "rasterised box area {}", before.area_px2());
        for deg in [3.0, 15.0, -11.0] {
            let map = rotation_map(p(200.0, 150.0), deg);
            let warped = warp_ids_bilinear_vote(&seg, w, h, &map, w, h);
            let after = label_augmented(&warped, w, h, &source, &map, &LabelConfig::default(), 0.5).kept[0].obb;
            let ratio = after.area_px2() / before.area_px2();
            assert!((ratio - 1.0).abs() < 0.01, "{deg} deg: area ratio {ratio}");
            let angle_moved = (after.angle_rad - before.angle_rad - deg.to_radians()).rem_euclid(std::f64::consts::FRAC_PI_2);
            assert!(angle_moved.min(std::f64::consts::FRAC_PI_2 - angle_moved) < 1e-6, "{deg} deg: box turned by the map");
            // re-fitting on the warped mask instead grows the box (the mask is rasterised twice),
            // with nearest neighbour more than with the vote
            let vote = footprints(&warped, w)[&9].obb().unwrap();
            let nearest = footprints(&warp_ids_nearest(&seg, w, h, &map, w, h), w)[&9].obb().unwrap();
            assert!(
                nearest.area_px2() > vote.area_px2() && vote.area_px2() > after.area_px2(),
                "{deg} deg: nearest {} vote {} mapped {}",
                nearest.area_px2(),
                vote.area_px2(),
                after.area_px2()
            );
        }
    }

    #[test]
    fn id_warps_copy_exactly_on_pixel_exact_maps() {
        let (w, h) = (13u32, 7u32);
        let seg: Vec<u32> = (0..w * h).map(|i| i * 7919 % 5).collect();
        for turn in [QuarterTurn::Cw90, QuarterTurn::Ccw90, QuarterTurn::Half] {
            let (map, tw, th) = quarter_turn_map(turn, w, h);
            let a = warp_ids_nearest(&seg, w, h, &map, tw, th);
            assert_eq!(a, warp_ids_bilinear_vote(&seg, w, h, &map, tw, th), "{turn:?}");
            let (back, _, _) = quarter_turn_map(turn, tw, th);
            let back = if turn == QuarterTurn::Half {
                back
            } else {
                quarter_turn_map(if turn == QuarterTurn::Cw90 { QuarterTurn::Ccw90 } else { QuarterTurn::Cw90 }, tw, th).0
            };
            assert_eq!(warp_ids_nearest(&a, tw, th, &back, w, h), seg, "{turn:?} then back");
        }
        let flipped = warp_ids_bilinear_vote(&seg, w, h, &hflip_map(w), w, h);
        assert_eq!(warp_ids_bilinear_vote(&flipped, w, h, &hflip_map(w), w, h), seg);
    }

    #[test]
    fn mask_and_image_are_warped_by_the_same_map() {
        // a red square on grey, id 1 where red: after any map, red pixels and id-1 pixels coincide
        let (w, h) = (80u32, 60u32);
        let inside = |x: u32, y: u32| (20..44).contains(&x) && (15..35).contains(&y);
        let rgb = RgbImage::from_fn(w, h, |x, y| if inside(x, y) { Rgb([250, 0, 0]) } else { Rgb([100, 100, 100]) });
        let seg: Vec<u32> = (0..w * h).map(|i| inside(i % w, i / w) as u32).collect();
        let source = SourceImage {
            rgb,
            seg_ids: seg,
            instances: vec![crate::dataset::source::Instance {
                id: 1,
                kind: crate::scene::ObjectKind::Carton,
                total_pixels_unoccluded: None,
            }],
        };
        let labels = crate::dataset::labels::label_image(&source.seg_ids, w, h, &source.instances, &LabelConfig::default());
        let mut params = AugmentParams::identity();
        params.hflip = true;
        params.quarter_turn = QuarterTurn::Cw90;
        params.rotation_deg = 10.0;
        params.shear_x_deg = 12.0;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let out = apply_augmentation(&source, &labels, params, &LabelConfig::default(), &AugmentConfig::default(), &mut rng);
        let (ow, oh) = (out.rgb.width(), out.rgb.height());
        assert_eq!((ow, oh), (60, 80));
        let mut agree = 0usize;
        let mut red = 0usize;
        for (x, y, px) in out.rgb.enumerate_pixels() {
            let is_red = px[0] > 175 && px[1] < 60;
            red += is_red as usize;
            agree += (is_red && out.seg_ids[(y * ow + x) as usize] == 1) as usize;
        }
        assert!(red > 400 && agree as f64 > 0.97 * red as f64, "red {red}, of them id 1: {agree}");
        assert_eq!(out.labels.kept.len(), 1);
    }

    #[test]
    fn photometric_steps() {
        let mut img = RgbImage::from_pixel(20, 10, Rgb([100, 200, 250]));
        apply_exposure(&mut img, 1.1);
        assert_eq!(*img.get_pixel(3, 3), Rgb([110, 220, 255]));
        let k = gaussian_kernel(1.5);
        assert_eq!(k.len(), 11);
        assert!((k.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!(k[5] > k[4] && (k[4] - k[6]).abs() < 1e-9);
        // blur keeps a flat image flat and smooths a step
        assert_eq!(gaussian_blur(&img, 2.0), img);
        let step = RgbImage::from_fn(20, 4, |x, _| if x < 10 { Rgb([0; 3]) } else { Rgb([255; 3]) });
        let blurred = gaussian_blur(&step, 1.0);
        assert!(blurred.get_pixel(9, 1)[0] > 0 && blurred.get_pixel(10, 1)[0] < 255);
        assert_eq!(blurred.get_pixel(0, 1)[0], 0);
        // salt and pepper: exactly 1.25 % of the pixels, all black or white
        let mut grey = RgbImage::from_pixel(200, 100, Rgb([128; 3]));
        let count = noise_pixel_count(20_000, 0.0125);
        assert_eq!(count, 250);
        salt_and_pepper(&mut grey, count, &mut ChaCha8Rng::seed_from_u64(3));
        let changed: Vec<_> = grey.pixels().filter(|p| p[0] != 128).collect();
        assert_eq!(changed.len(), 250);
        assert!(changed.iter().all(|p| **p == Rgb([0; 3]) || **p == Rgb([255; 3])));
    }

    #[test]
    fn sampled_parameters_stay_in_the_papers_ranges_and_are_seeded() {
        let cfg = AugmentConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let draws: Vec<AugmentParams> = (0..2000).map(|_| AugmentParams::sample(&cfg, &mut rng)).collect();
        assert!(draws.iter().all(|d| d.rotation_deg.abs() <= 15.0 && d.shear_x_deg.abs() <= 15.0 && d.shear_y_deg.abs() <= 15.0));
        assert!(draws.iter().all(|d| (0.9..=1.1).contains(&d.exposure_gain) && (0.0..=2.0).contains(&d.blur_sigma_px)));
        let flips = draws.iter().filter(|d| d.hflip).count() as f64 / 2000.0;
        assert!((flips - 0.5).abs() < 0.05, "hflip rate {flips}");
        for turn in [QuarterTurn::None, QuarterTurn::Cw90, QuarterTurn::Ccw90, QuarterTurn::Half] {
            let rate = draws.iter().filter(|d| d.quarter_turn == turn).count() as f64 / 2000.0;
            assert!((rate - 0.25).abs() < 0.04, "{turn:?} rate {rate}");
        }
        let again = AugmentParams::sample(&cfg, &mut ChaCha8Rng::seed_from_u64(42));
        assert_eq!(again, draws[0]);
    }
}
