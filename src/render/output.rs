//! Writing a rendered frame to disk: rgb.png (8-bit RGB), depth.png (16-bit
//! millimetres, 0 = no data), seg.png (colour-coded ids), seg.json (the
//! legend), camera.json (intrinsics, pose, size, planes). Files are written
//! into a temporary folder beside the destination and renamed into place,
//! so a reader never sees half a frame.
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::camera::Camera;
use super::renderer::Frame;
use super::segmentation::{colorize, SegEntry};
use super::RenderError;
use crate::util::{Commit, StagedDir};

/// Metres per depth.png unit: a value v means v mm.
pub const DEPTH_PNG_M_PER_UNIT: f64 = 0.001;

/// Depth (m) to depth.png values: round to mm, 0 for no data, clamped to
/// 65535 (65.5 m).
pub fn depth_to_mm(depth_m: &[f32], out: &mut Vec<u16>) {
    out.clear();
    out.extend(depth_m.iter().map(|&d| {
        if d > 0.0 && d.is_finite() {
            ((d as f64 / DEPTH_PNG_M_PER_UNIT).round()).clamp(1.0, 65535.0) as u16
        } else {
            0
        }
    }));
}

/// A pose as JSON: translation, quaternion (x, y, z, w) and the 4 x 4
/// matrix in row-major order.
#[derive(Debug, Clone, Serialize)]
pub struct PoseJson {
    pub translation_m: [f64; 3],
    pub quaternion_xyzw: [f64; 4],
    pub matrix_row_major: [[f64; 4]; 4],
}

impl PoseJson {
    pub fn from_isometry(p: &nalgebra::Isometry3<f64>) -> PoseJson {
        let t = p.translation.vector;
        let q = p.rotation.quaternion();
        let m = p.to_homogeneous();
        let mut rows = [[0.0; 4]; 4];
        for (r, row) in rows.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = m[(r, c)];
            }
        }
        PoseJson { translation_m: [t.x, t.y, t.z], quaternion_xyzw: [q.i, q.j, q.k, q.w], matrix_row_major: rows }
    }
}

/// camera.json.
#[derive(Debug, Clone, Serialize)]
pub struct CameraJson {
    pub model: &'static str,
    pub width_px: u32,
    pub height_px: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub horizontal_fov_deg: f64,
    pub vertical_fov_deg: f64,
    pub near_m: f64,
    pub far_m: f64,
    pub frame_rate_hz: f64,
    /// Pose of the optical frame in the world (= robot base) frame.
    pub world_from_camera: PoseJson,
    pub conventions: Conventions,
}

/// What the numbers mean.
#[derive(Debug, Clone, Serialize)]
pub struct Conventions {
    pub optical_frame: &'static str,
    pub pixels: &'static str,
    pub depth: &'static str,
    pub depth_png_m_per_unit: f64,
    pub projection: &'static str,
}

impl CameraJson {
    pub fn new(camera: &Camera, frame_rate_hz: f64) -> CameraJson {
        let k = &camera.intrinsics;
        CameraJson {
            model: "Intel RealSense D435i colour camera (simulated, pinhole, no distortion)",
            width_px: k.width_px,
            height_px: k.height_px,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            horizontal_fov_deg: k.horizontal_fov_deg(),
            vertical_fov_deg: k.vertical_fov_deg(),
            near_m: camera.near_m,
            far_m: camera.far_m,
            frame_rate_hz,
            world_from_camera: PoseJson::from_isometry(&camera.world_from_camera),
            conventions: Conventions {
                optical_frame: "x right, y down, z forward along the optical axis",
                pixels: "pixel (u, v) = (column, row), centre at integers, row 0 at the top",
                depth: "z in the optical frame (not the range along the ray); 0 = no data",
                depth_png_m_per_unit: DEPTH_PNG_M_PER_UNIT,
                projection: "u = fx x / z + cx, v = fy y / z + cy",
            },
        }
    }
}

fn write_err(path: &Path, e: impl std::fmt::Display) -> RenderError {
    RenderError::Write { path: path.to_path_buf(), reason: e.to_string() }
}

/// The files of one frame, written into `dir` (created or reused) through a
/// temporary sibling folder. `extra` are more (name, bytes) files (the
/// resolved config, the episode).
pub fn write_frame_dir(
    dir: &Path,
    frame: &Frame,
    camera: &Camera,
    frame_rate_hz: f64,
    legend: &[SegEntry],
    extra: &[(&str, Vec<u8>)],
) -> Result<Vec<PathBuf>, RenderError> {
    let (w, h) = (frame.width, frame.height);
    let n = w as usize * h as usize;
    if frame.rgb.len() != 3 * n || frame.depth_m.len() != n || frame.seg.len() != n {
        return Err(RenderError::invalid("frame", "buffers do not match its size"));
    }
    // Dropped on an error, the staged folder is removed.
    let staged = StagedDir::new(dir)?;
    let tmp = staged.path();
    let result = (|| -> Result<Vec<String>, RenderError> {
        let mut names = Vec::new();
        let p = tmp.join("rgb.png");
        image::save_buffer(&p, &frame.rgb, w, h, image::ExtendedColorType::Rgb8).map_err(|e| write_err(&p, e))?;
        names.push("rgb.png".to_string());
        let mut mm = Vec::new();
        depth_to_mm(&frame.depth_m, &mut mm);
        let p = tmp.join("depth.png");
        let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(w, h, mm).ok_or_else(|| write_err(&p, "size mismatch"))?;
        img.save_with_format(&p, image::ImageFormat::Png).map_err(|e| write_err(&p, e))?;
        names.push("depth.png".to_string());
        let mut seg_rgb = Vec::new();
        colorize(&frame.seg, legend, &mut seg_rgb);
        let p = tmp.join("seg.png");
        image::save_buffer(&p, &seg_rgb, w, h, image::ExtendedColorType::Rgb8).map_err(|e| write_err(&p, e))?;
        names.push("seg.png".to_string());
        let seg_json = serde_json::json!({
            "background": {"id": 0, "rgb": [0, 0, 0]},
            "encoding": "bits 31-30 kind (1 rigid body, 2 multibody link); body: bits 29-0 index; link: bits 29-12 multibody index, bits 11-0 link index + 1 (0 = base)",
            "legend": legend,
        });
        let mut files: Vec<(String, Vec<u8>)> = vec![
            ("seg.json".into(), serde_json::to_vec_pretty(&seg_json).expect("json")),
            ("camera.json".into(), serde_json::to_vec_pretty(&CameraJson::new(camera, frame_rate_hz)).expect("json")),
        ];
        files.extend(extra.iter().map(|(n, b)| (n.to_string(), b.clone())));
        for (file, bytes) in files {
            let p = tmp.join(&file);
            std::fs::write(&p, bytes).map_err(|e| write_err(&p, e))?;
            names.push(file);
        }
        Ok(names)
    })();
    let names = result?;
    staged.commit(Commit::Merge)?;
    Ok(names.iter().map(|f| dir.join(f)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_png_holds_millimetres_and_zero_for_no_data() {
        let mut out = Vec::new();
        depth_to_mm(&[0.0, 1.2344, 1.2346, 0.0004, 70.0, f32::NAN, -1.0], &mut out);
        assert_eq!(out, vec![0, 1234, 1235, 1, 65535, 0, 0]);
    }
}
