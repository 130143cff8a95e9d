//! Ultralytics' `LetterBox` for a square network input, bit-exact: the
//! frame is resized with OpenCV's `INTER_LINEAR` on 8-bit images (11-bit
//! fixed-point coefficients, the vectorized vertical pass's rounding) and
//! padded with grey 114 to `size x size`, centred. Checked against
//! `cv2.resize` on rendered frames (tests/it/perception.rs): no pixel differs.
//!
//! Geometry (ultralytics/data/augment.py `LetterBox.get_params` and
//! utils/ops.py `scale_boxes`): gain r = min(S / h, S / w); the resized
//! image is round(w r) x round(h r); the padding is split with
//! round(d / 2 -+ 0.1) on either side; boxes map back with
//! x = (x' - pad_x) / (new_w / w).

/// Grey of the padding (Ultralytics' default).
pub const PAD_VALUE: u8 = 114;

/// Where the frame sits in the letterboxed input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    pub size: u32,
    pub src_w: u32,
    pub src_h: u32,
    pub new_w: u32,
    pub new_h: u32,
    pub left: u32,
    pub top: u32,
}

/// Python's round (half to even) of a non-negative f64, as used by
/// Ultralytics for the letterbox geometry.
fn py_round(x: f64) -> i64 {
    x.round_ties_even() as i64
}

impl Letterbox {
    pub fn new(src_w: u32, src_h: u32, size: u32) -> Letterbox {
        let r = (size as f64 / src_h as f64).min(size as f64 / src_w as f64);
        let new_w = py_round(src_w as f64 * r).max(1) as u32;
        let new_h = py_round(src_h as f64 * r).max(1) as u32;
        let dw = (size - new_w) as f64 / 2.0;
        let dh = (size - new_h) as f64 / 2.0;
        Letterbox { size, src_w, src_h, new_w, new_h, left: py_round(dw - 0.1) as u32, top: py_round(dh - 0.1) as u32 }
    }

    /// Input pixel -> frame pixel (`scale_boxes` with padding).
    pub fn to_frame(&self, x: f32, y: f32) -> (f32, f32) {
        let gx = self.new_w as f32 / self.src_w as f32;
        let gy = self.new_h as f32 / self.src_h as f32;
        ((x - self.left as f32) / gx, (y - self.top as f32) / gy)
    }

    /// Input lengths -> frame lengths.
    pub fn scale_to_frame(&self, w: f32, h: f32) -> (f32, f32) {
        (w / (self.new_w as f32 / self.src_w as f32), h / (self.new_h as f32 / self.src_h as f32))
    }

    /// Resizes and pads the RGB8 frame `rgb` (rows top-down) into `out` as
    /// the network wants it: CHW, RGB, f32 in [0, 1].
    pub fn apply(&self, rgb: &[u8], out: &mut Vec<f32>) {
        let (sw, sh) = (self.src_w as usize, self.src_h as usize);
        assert_eq!(rgb.len(), sw * sh * 3, "frame size");
        let (nw, nh, s) = (self.new_w as usize, self.new_h as usize, self.size as usize);
        let resized = resize_linear_u8c3(rgb, sw, sh, nw, nh);
        out.clear();
        out.resize(3 * s * s, PAD_VALUE as f32 / 255.0);
        let (left, top) = (self.left as usize, self.top as usize);
        for y in 0..nh {
            for x in 0..nw {
                let src = 3 * (y * nw + x);
                let dst = (y + top) * s + x + left;
                for c in 0..3 {
                    out[c * s * s + dst] = resized[src + c] as f32 / 255.0;
                }
            }
        }
    }
}

/// Source index and 11-bit weights of OpenCV's linear resize along one axis.
fn linear_coefficients(dst: usize, src: usize) -> Vec<(usize, i32, i32)> {
    let scale = 1.0 / (dst as f64 / src as f64);
    (0..dst)
        .map(|d| {
            let mut f = ((d as f64 + 0.5) * scale - 0.5) as f32;
            let mut s = f.floor() as i64;
            f -= s as f32;
            if s < 0 {
                f = 0.0;
                s = 0;
            }
            if s >= src as i64 - 1 {
                f = 0.0;
                s = src as i64 - 1;
            }
            // saturate_cast<short>(float) rounds half to even (cvRound).
            let a0 = ((1.0f32 - f) * 2048.0).round_ties_even() as i32;
            let a1 = (f * 2048.0).round_ties_even() as i32;
            (s as usize, a0, a1)
        })
        .collect()
}

/// `cv2.resize(img, (dw, dh), interpolation=cv2.INTER_LINEAR)` on RGB8.
pub fn resize_linear_u8c3(rgb: &[u8], sw: usize, sh: usize, dw: usize, dh: usize) -> Vec<u8> {
    let xs = linear_coefficients(dw, sw);
    let ys = linear_coefficients(dh, sh);
    // Horizontal pass of every source row that is needed, kept in a small cache.
    let hrow = |y: usize, row: &mut Vec<i32>| {
        row.clear();
        let line = &rgb[3 * y * sw..3 * (y + 1) * sw];
        for &(sx, a0, a1) in &xs {
            let sx1 = (sx + 1).min(sw - 1);
            for c in 0..3 {
                row.push(line[3 * sx + c] as i32 * a0 + line[3 * sx1 + c] as i32 * a1);
            }
        }
    };
    let mut out = vec![0u8; dw * dh * 3];
    let (mut r0, mut r1) = (Vec::with_capacity(3 * dw), Vec::with_capacity(3 * dw));
    let mut have = (usize::MAX, usize::MAX);
    for (dy, &(sy, b0, b1)) in ys.iter().enumerate() {
        let sy1 = (sy + 1).min(sh - 1);
        if have != (sy, sy1) {
            if have.1 == sy {
                std::mem::swap(&mut r0, &mut r1);
            } else {
                hrow(sy, &mut r0);
            }
            hrow(sy1, &mut r1);
            have = (sy, sy1);
        }
        let dst = &mut out[3 * dy * dw..3 * (dy + 1) * dw];
        for ((o, &s0), &s1) in dst.iter_mut().zip(&r0).zip(&r1) {
            // VResizeLinearVec_32s8u: (s >> 4) * b >> 16 per row, then (t + 2) >> 2.
            let t = (((s0 >> 4) * b0) >> 16) + (((s1 >> 4) * b1) >> 16);
            *o = ((t + 2) >> 2).clamp(0, 255) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_of_a_1280x960_frame_at_416() {
        let lb = Letterbox::new(1280, 960, 416);
        assert_eq!((lb.new_w, lb.new_h, lb.left, lb.top), (416, 312, 0, 52));
        let (x, y) = lb.to_frame(208.0, 52.0 + 156.0);
        assert!((x - 640.0).abs() < 1e-3 && (y - 480.0).abs() < 1e-3);
    }

    #[test]
    fn a_flat_image_stays_flat_and_padding_is_grey() {
        let rgb = vec![200u8; 64 * 48 * 3];
        let lb = Letterbox::new(64, 48, 32);
        let mut out = Vec::new();
        lb.apply(&rgb, &mut out);
        assert_eq!(out.len(), 3 * 32 * 32);
        assert!((out[0] - 114.0 / 255.0).abs() < 1e-6, "top padding row");
        assert!((out[16 * 32 + 16] - 200.0 / 255.0).abs() < 1e-6, "image centre");
    }
}
