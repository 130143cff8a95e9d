//! The YOLOv8n-OBB detector run from Rust: an Ultralytics TorchScript export
//! loaded with `tch::CModule`, the frame letterboxed exactly as Ultralytics
//! does (`letterbox`), the raw head output decoded, rotated NMS as
//! Ultralytics' `non_max_suppression(rotated=True)` (best class per anchor,
//! class offsets of 7680 px, Fast-NMS on ProbIoU), boxes scaled back to the
//! frame (the decoding and NMS are torch-free, in `detect::decode`).
//! tests/it/perception.rs holds the result to Ultralytics' own `predict`
//! on the same model and images.
//!
//! The export's layout (Ultralytics 8.4's OBB TorchScript): one tensor `[1, 4 + nc + 1, N]`: box
//! centre x, y, width, height in letterboxed input pixels, nc class scores
//! (sigmoid already applied, no objectness), the angle (rad). The model's
//! metadata (task, class names, input size) is read from the archive's
//! `extra/config.txt`, which Ultralytics writes into every export.
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use tch::{CModule, Device, Kind, Tensor};

use super::decode::{decode, Detection, DEFAULT_CONF, DEFAULT_IOU};
use super::letterbox::Letterbox;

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
        let out = d.forward(&blank).map_err(|e| model_err(path, format!("its forward pass on a blank input failed: {e}")))?;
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
