//! The YOLOv8n-OBB detector run from Rust: an Ultralytics TorchScript export
//! loaded with `tch::CModule`, the frame letterboxed exactly as Ultralytics
//! does (`letterbox`), the raw head output decoded, rotated NMS as
//! Ultralytics' `non_max_suppression(rotated=True)` (best class per anchor,
//! class offsets of 7680 px, Fast-NMS on ProbIoU), boxes scaled back to the
//! frame. tests/perception.rs holds the result to Ultralytics' own `predict`
//! on the same model and images.
//!
//! The export's layout (SETUP.md): one tensor `[1, 4 + nc + 1, N]`: box
//! centre x, y, width, height in letterboxed input pixels, nc class scores
//! (sigmoid already applied, no objectness), the angle (rad). The model's
//! metadata (task, class names, input size) is read from the archive's
//! `extra/config.txt`, which Ultralytics writes into every export.
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use tch::{CModule, Device, Kind, Tensor};

use super::letterbox::Letterbox;

/// Ultralytics' predict defaults.
pub const DEFAULT_CONF: f32 = 0.25;
pub const DEFAULT_IOU: f32 = 0.7;
const MAX_DET: usize = 300;
const MAX_NMS: usize = 30_000;
const MAX_WH: f32 = 7680.0;

#[derive(Debug, thiserror::Error)]
pub enum DetectorError {
    #[error("{path}: {msg}")]
    Model { path: PathBuf, msg: String },
    #[error("detector input: {0}")]
    Input(String),
    #[error("detector inference: {0}")]
    Torch(#[from] tch::TchError),
}

fn model_err(path: &Path, msg: impl Into<String>) -> DetectorError {
    DetectorError::Model { path: path.to_path_buf(), msg: msg.into() }
}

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

/// Where the last `detect` spent its time (ms).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct DetectTiming {
    pub preprocess_ms: f64,
    pub inference_ms: f64,
    pub postprocess_ms: f64,
}

/// What the export says about itself.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct ModelMeta {
    pub task: String,
    pub imgsz: Vec<u32>,
    pub names: std::collections::BTreeMap<String, String>,
    #[serde(default)]
    pub stride: u32,
}

/// Reads `<archive>/extra/config.txt` from a TorchScript file (a zip).
pub fn read_meta(path: &Path) -> Result<ModelMeta, DetectorError> {
    let file = File::open(path).map_err(|e| model_err(path, format!("cannot open the detector model: {e}")))?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| model_err(path, format!("not a TorchScript archive (a zip holding the model and extra/config.txt): {e}")))?;
    let name = zip.file_names().find(|n| n.ends_with("/extra/config.txt")).map(str::to_owned).ok_or_else(|| {
        model_err(path, "no extra/config.txt: not an Ultralytics TorchScript export (model.export(format='torchscript'))")
    })?;
    let mut text = String::new();
    zip.by_name(&name)
        .map_err(|e| model_err(path, format!("{name}: {e}")))?
        .read_to_string(&mut text)
        .map_err(|e| model_err(path, format!("{name}: {e}")))?;
    serde_json::from_str(&text).map_err(|e| model_err(path, format!("{name}: not the metadata Ultralytics writes: {e}")))
}

/// The detector.
pub struct Detector {
    module: CModule,
    path: PathBuf,
    pub names: Vec<String>,
    pub imgsz: u32,
    pub conf: f32,
    pub iou: f32,
    pub last_timing: DetectTiming,
    input: Vec<f32>,
}

impl Detector {
    /// Loads an Ultralytics OBB TorchScript export whose classes are exactly
    /// `expected_names` (in order), and checks its output layout on a blank
    /// input.
    pub fn load(path: &Path, expected_names: &[&str]) -> Result<Detector, DetectorError> {
        if !path.is_file() {
            return Err(model_err(
                path,
                "no such file (train one with `beltgrasp train-detector`; models/detector/ holds the committed one)",
            ));
        }
        let meta = read_meta(path)?;
        if meta.task != "obb" {
            return Err(model_err(path, format!("task '{}': expected an oriented-box model (task obb, yolov8n-obb.yaml)", meta.task)));
        }
        let names: Vec<String> = (0..meta.names.len())
            .map(|k| meta.names.get(&k.to_string()).cloned().ok_or_else(|| model_err(path, format!("names has no class {k}"))))
            .collect::<Result<_, _>>()?;
        if names.iter().map(String::as_str).ne(expected_names.iter().copied()) {
            return Err(model_err(
                path,
                format!(
                    "classes {names:?}: expected {} classes {expected_names:?} (output [1, 4 + {} + 1, N])",
                    expected_names.len(),
                    expected_names.len()
                ),
            ));
        }
        let imgsz = match meta.imgsz.as_slice() {
            [a, b] if a == b && *a > 0 => *a,
            other => return Err(model_err(path, format!("imgsz {other:?}: expected a square input [S, S]"))),
        };
        let mut module =
            CModule::load_on_device(path, Device::Cpu).map_err(|e| model_err(path, format!("not loadable as TorchScript: {e}")))?;
        module.set_eval();
        let d = Detector {
            module,
            path: path.to_path_buf(),
            names,
            imgsz,
            conf: DEFAULT_CONF,
            iou: DEFAULT_IOU,
            last_timing: DetectTiming::default(),
            input: Vec::new(),
        };
        let blank = vec![0.0f32; (3 * imgsz * imgsz) as usize];
        let out = d.forward(&blank)?;
        let rows = out.size();
        let nc = d.names.len() as i64;
        if rows.len() != 3 || rows[0] != 1 || rows[1] != 4 + nc + 1 {
            return Err(model_err(
                path,
                format!("output shape {rows:?}: expected [1, 4 + {nc} + 1, N] (cx, cy, w, h, {nc} class scores, angle)"),
            ));
        }
        Ok(d)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn forward(&self, input: &[f32]) -> Result<Tensor, DetectorError> {
        let s = self.imgsz as i64;
        let x = Tensor::from_slice(input).reshape([1, 3, s, s]);
        let out = tch::no_grad(|| self.module.forward_ts(&[x]))?;
        Ok(out.to_kind(Kind::Float).contiguous())
    }

    /// The raw head output for an RGB8 frame: `[4 + nc + 1][N]` row-major,
    /// and the letterbox used.
    pub fn raw(&mut self, rgb: &[u8], width: u32, height: u32) -> Result<(Vec<f32>, usize, Letterbox), DetectorError> {
        if width == 0 || height == 0 || rgb.len() != (width * height * 3) as usize {
            return Err(DetectorError::Input(format!("{} bytes for a {width} x {height} RGB8 frame", rgb.len())));
        }
        let t0 = std::time::Instant::now();
        let lb = Letterbox::new(width, height, self.imgsz);
        let mut input = std::mem::take(&mut self.input);
        lb.apply(rgb, &mut input);
        let t1 = std::time::Instant::now();
        let out = self.forward(&input);
        self.input = input;
        let out = out?;
        let n = out.size()[2] as usize;
        let flat = Vec::<f32>::try_from(out.flatten(0, -1))?;
        let t2 = std::time::Instant::now();
        self.last_timing.preprocess_ms = (t1 - t0).as_secs_f64() * 1e3;
        self.last_timing.inference_ms = (t2 - t1).as_secs_f64() * 1e3;
        Ok((flat, n, lb))
    }

    /// Detections in the frame, highest confidence first.
    pub fn detect(&mut self, rgb: &[u8], width: u32, height: u32) -> Result<Vec<Detection>, DetectorError> {
        let (raw, n, lb) = self.raw(rgb, width, height)?;
        let t = std::time::Instant::now();
        let mut dets = decode(&raw, n, self.names.len(), self.conf, self.iou);
        for d in &mut dets {
            let (x, y) = lb.to_frame(d.cx, d.cy);
            let (w, h) = lb.scale_to_frame(d.w, d.h);
            (d.cx, d.cy, d.w, d.h) = (x, y, w, h);
        }
        self.last_timing.postprocess_ms = t.elapsed().as_secs_f64() * 1e3;
        Ok(dets)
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
