//! A detection and the decoding of the detector's raw head output into
//! detections: confidence filter, best class per anchor, rotated Fast-NMS on
//! ProbIoU with class offsets, as Ultralytics' `non_max_suppression(rotated=True)`.
//! Pure arithmetic on plain slices (no torch).

/// Ultralytics' predict defaults.
pub const DEFAULT_CONF: f32 = 0.25;
pub const DEFAULT_IOU: f32 = 0.7;
const MAX_DET: usize = 300;
const MAX_NMS: usize = 30_000;
const MAX_WH: f32 = 7680.0;

/// One detection in frame pixels: an oriented box (centre, sides, angle as
/// the model gives it, in [-pi/4, 3pi/4)), its class and confidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    pub class: usize,
    pub confidence: f32,
    pub cx: f32,
    pub cy: f32,
    pub w: f32,
    pub h: f32,
    pub angle_rad: f32,
}

impl Detection {
    /// The four corners (Ultralytics' `xywhr2xyxyxyxy` order).
    pub fn corners(&self) -> [[f32; 2]; 4] {
        let (c, s) = (self.angle_rad.cos(), self.angle_rad.sin());
        let v1 = [self.w / 2.0 * c, self.w / 2.0 * s];
        let v2 = [-self.h / 2.0 * s, self.h / 2.0 * c];
        let p = |a: f32, b: f32| [self.cx + a * v1[0] + b * v2[0], self.cy + a * v1[1] + b * v2[1]];
        [p(1.0, 1.0), p(1.0, -1.0), p(-1.0, -1.0), p(-1.0, 1.0)]
    }
}

/// Ultralytics' `_get_covariance_matrix`: (a, b, c) of a box's Gaussian.
fn covariance(w: f32, h: f32, r: f32) -> (f32, f32, f32) {
    let (a, b) = (w * w / 12.0, h * h / 12.0);
    let (c, s) = (r.cos(), r.sin());
    let (c2, s2) = (c * c, s * s);
    (a * c2 + b * s2, a * s2 + b * c2, (a - b) * c * s)
}

/// Ultralytics' `batch_probiou` for one pair (x, y, w, h, r), in f32.
pub fn probiou(p: &[f32; 5], q: &[f32; 5]) -> f32 {
    const EPS: f32 = 1e-7;
    let (a1, b1, c1) = covariance(p[2], p[3], p[4]);
    let (a2, b2, c2) = covariance(q[2], q[3], q[4]);
    let (x1, y1, x2, y2) = (p[0], p[1], q[0], q[1]);
    let den = (a1 + a2) * (b1 + b2) - (c1 + c2).powi(2) + EPS;
    let t1 = (((a1 + a2) * (y1 - y2).powi(2) + (b1 + b2) * (x1 - x2).powi(2)) / den) * 0.25;
    let t2 = (((c1 + c2) * (x2 - x1) * (y1 - y2)) / den) * 0.5;
    let num = (a1 + a2) * (b1 + b2) - (c1 + c2).powi(2);
    let t3 = (num / (4.0 * ((a1 * b1 - c1 * c1).max(0.0) * (a2 * b2 - c2 * c2).max(0.0)).sqrt() + EPS) + EPS).ln() * 0.5;
    let bd = (t1 + t2 + t3).clamp(EPS, 100.0);
    let hd = (1.0 - (-bd).exp() + EPS).sqrt();
    1.0 - hd
}

/// Confidence filter, best class per anchor and Fast-NMS, on the raw output
/// `raw[row * n + anchor]`; boxes stay in input pixels.
pub fn decode(raw: &[f32], n: usize, nc: usize, conf: f32, iou: f32) -> Vec<Detection> {
    let at = |row: usize, k: usize| raw[row * n + k];
    let mut cand: Vec<Detection> = Vec::new();
    for k in 0..n {
        let (mut best, mut cls) = (f32::NEG_INFINITY, 0);
        for c in 0..nc {
            let s = at(4 + c, k);
            if s > best {
                best = s;
                cls = c;
            }
        }
        if best > conf {
            cand.push(Detection {
                class: cls,
                confidence: best,
                cx: at(0, k),
                cy: at(1, k),
                w: at(2, k),
                h: at(3, k),
                angle_rad: at(4 + nc, k),
            });
        }
    }
    // Highest score first (torch.argsort(descending=True); ties keep anchor order).
    cand.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
    cand.truncate(MAX_NMS);
    let boxes: Vec<[f32; 5]> = cand
        .iter()
        .map(|d| {
            let off = d.class as f32 * MAX_WH;
            [d.cx + off, d.cy + off, d.w, d.h, d.angle_rad]
        })
        .collect();
    // Fast-NMS: a box goes if any higher-scored box (kept or not) overlaps it by more than `iou`.
    let keep = (0..cand.len()).filter(|&j| (0..j).all(|i| probiou(&boxes[i], &boxes[j]) <= iou));
    keep.take(MAX_DET).map(|j| cand[j]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probiou_is_one_for_identical_boxes_and_falls_with_distance() {
        let a = [100.0, 100.0, 20.0, 40.0, 0.3];
        assert!((probiou(&a, &a) - 1.0).abs() < 1e-3);
        let b = [110.0, 100.0, 20.0, 40.0, 0.3];
        let c = [160.0, 100.0, 20.0, 40.0, 0.3];
        assert!(probiou(&a, &b) < probiou(&a, &a) && probiou(&a, &c) < 0.01);
    }

    #[test]
    fn fast_nms_keeps_the_best_of_overlapping_boxes_per_class() {
        // Rows: cx, cy, w, h, 2 class scores, angle; 4 anchors.
        let n = 4;
        let rows: [[f32; 4]; 7] = [
            [50.0, 51.0, 50.0, 200.0],
            [50.0, 50.0, 50.0, 50.0],
            [20.0, 20.0, 20.0, 20.0],
            [40.0, 40.0, 40.0, 40.0],
            [0.9, 0.8, 0.1, 0.1],
            [0.0, 0.0, 0.7, 0.2],
            [0.1, 0.1, 0.1, 0.1],
        ];
        let raw: Vec<f32> = rows.iter().flatten().copied().collect();
        let d = decode(&raw, n, 2, 0.25, 0.7);
        // Anchor 1 overlaps anchor 0 (same class); anchor 2 is class 1, alone; anchor 3 is below conf.
        assert_eq!(d.len(), 2);
        assert_eq!((d[0].class, d[0].confidence), (0, 0.9));
        assert_eq!((d[1].class, d[1].cx), (1, 50.0));
    }
}
