//! RGBA8 images for textures: files read with the `image` crate (the Panda's
//! colors.png), and the procedural surfaces of the catalogue (can label,
//! carton print, apple skin). The belt and the table are drawn with vertex
//! colours instead (see `mesh::tiled_floor_mesh`, `mesh::belt_top_mesh`):
//! they cover most of the image, where llvmpipe's texture fetch is what
//! costs most. Procedural
//! textures are pure functions of their colours: the same inputs give the
//! same bytes, with no RNG. Nothing here touches GL.
use std::path::Path;

use super::RenderError;

/// An RGBA8 image, rows top to bottom (texture v = 0 is the first row).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TextureData {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl TextureData {
    /// An image filled by `f(u, v)` -> linear RGB in [0, 1], sampled at
    /// pixel centres (u, v in [0, 1)).
    pub fn from_fn(width: u32, height: u32, f: impl Fn(f32, f32) -> [f32; 3]) -> TextureData {
        let mut rgba = Vec::with_capacity(width as usize * height as usize * 4);
        for y in 0..height {
            for x in 0..width {
                let c = f((x as f32 + 0.5) / width as f32, (y as f32 + 0.5) / height as f32);
                rgba.extend(c.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8));
                rgba.push(255);
            }
        }
        TextureData { width, height, rgba }
    }

    /// The pixel at column `x`, row `y`.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = 4 * (y as usize * self.width as usize + x as usize);
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }
}

/// Reads an image file (PNG, and whatever else the `image` features allow).
pub fn load_texture(path: &Path) -> Result<TextureData, RenderError> {
    let bad = |reason: String| RenderError::Texture { path: path.to_path_buf(), reason };
    let reader = image::ImageReader::open(path).map_err(|e| bad(e.to_string()))?;
    let reader = reader.with_guessed_format().map_err(|e| bad(e.to_string()))?;
    let img = reader.decode().map_err(|e| bad(e.to_string()))?.to_rgba8();
    let (width, height) = img.dimensions();
    if width == 0 || height == 0 {
        return Err(bad("empty image".into()));
    }
    Ok(TextureData { width, height, rgba: img.into_raw() })
}

/// A hash of integer coordinates to [0, 1) (deterministic value noise).
fn hash01(x: i32, y: i32, salt: u32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343) ^ (y as u32).wrapping_mul(0xd816_3841) ^ salt.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

/// Smooth value noise with period `px` cells, wrapping every `wrap` cells in x.
fn value_noise(u: f32, v: f32, cells_x: i32, cells_y: i32, salt: u32) -> f32 {
    let (x, y) = (u * cells_x as f32, v * cells_y as f32);
    let (x0, y0) = (x.floor() as i32, y.floor() as i32);
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let h = |i: i32, j: i32| hash01(i.rem_euclid(cells_x), j.rem_euclid(cells_y), salt);
    let a = h(x0, y0) + (h(x0 + 1, y0) - h(x0, y0)) * s(fx);
    let b = h(x0, y0 + 1) + (h(x0 + 1, y0 + 1) - h(x0, y0 + 1)) * s(fx);
    a + (b - a) * s(fy)
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    let t = t.clamp(0.0, 1.0);
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

fn rgb(c: [f32; 4]) -> [f32; 3] {
    [c[0], c[1], c[2]]
}

fn scale(c: [f32; 3], k: f32) -> [f32; 3] {
    [c[0] * k, c[1] * k, c[2] * k]
}

/// The side of a soda can (u around, v from the top rim to the bottom rim):
/// metallic rims in `lid`, the body in `base`, a wave-shaped band in `band`
/// and a ring of dots; periodic in u.
pub fn can_label(base: [f32; 4], band: [f32; 4], lid: [f32; 4]) -> TextureData {
    let (base, band, lid) = (rgb(base), rgb(band), rgb(lid));
    TextureData::from_fn(512, 256, |u, v| {
        if !(0.05..=0.95).contains(&v) {
            return scale(lid, 0.9 + 0.1 * (v * 60.0).sin().abs());
        }
        let a = u * std::f32::consts::TAU;
        let centre = 0.48 + 0.07 * (2.0 * a).sin();
        let d = (v - centre).abs();
        if d < 0.075 {
            return band;
        }
        if d < 0.09 {
            return scale(base, 0.6);
        }
        // A ring of dots below the band.
        let (cu, cv) = ((u * 12.0).fract() - 0.5, (v - 0.75) * 12.0 * 256.0 / 512.0 * 2.0);
        if cu * cu + cv * cv < 0.09 {
            return band;
        }
        base
    })
}

/// A carton face (each face shows the whole image): a printed panel of
/// `panel` with a margin of `base`, and dark "text" bars.
pub fn carton_print(base: [f32; 4], panel: [f32; 4]) -> TextureData {
    let (base, panel) = (rgb(base), rgb(panel));
    TextureData::from_fn(256, 256, |u, v| {
        let inside = (0.12..0.88).contains(&u) && (0.18..0.62).contains(&v);
        if inside {
            // A light diagonal stripe across the panel.
            let s = ((u + v) * 6.0).fract();
            return if s < 0.18 { mix(panel, [1.0; 3], 0.55) } else { panel };
        }
        let line = ((v - 0.70) / 0.06).floor();
        if (0.70..0.94).contains(&v) && ((v - 0.70) / 0.06).fract() < 0.5 {
            let len = 0.45 + 0.35 * hash01(line as i32, 0, 7);
            if (0.12..0.12 + len).contains(&u) {
                return [0.12, 0.12, 0.14];
            }
        }
        scale(base, 0.96 + 0.04 * hash01((u * 64.0) as i32, (v * 64.0) as i32, 3))
    })
}

/// Apple skin (spherical uv): `base` with darker vertical streaks and small
/// `speckle` dots; periodic in u.
pub fn apple_skin(base: [f32; 4], speckle: [f32; 4]) -> TextureData {
    let (base, speckle) = (rgb(base), rgb(speckle));
    TextureData::from_fn(256, 128, |u, v| {
        let streak = value_noise(u, v * 0.25, 24, 2, 11);
        let mottle = value_noise(u, v, 8, 4, 5);
        let mut c = mix(scale(base, 0.85), mix(base, speckle, 0.2), streak * 0.6 + mottle * 0.4);
        let (cx, cy) = ((u * 48.0).floor() as i32, (v * 24.0).floor() as i32);
        if hash01(cx, cy, 17) < 0.35 {
            let (fx, fy) = ((u * 48.0).fract() - 0.5, (v * 24.0).fract() - 0.5);
            if fx * fx + fy * fy < 0.04 {
                c = mix(c, speckle, 0.7);
            }
        }
        // Darker near the stem and the calyx.
        let pole = (1.0 - (v - 0.5).abs() * 2.0).clamp(0.0, 1.0);
        scale(mix(c, [c[0] * 1.15, c[1], c[2]], 0.5), 0.8 + 0.2 * pole.sqrt())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn procedural_textures_are_deterministic_and_use_their_colours() {
        let red = [0.8, 0.1, 0.1, 1.0];
        let white = [0.95, 0.95, 0.95, 1.0];
        let lid = [0.7, 0.7, 0.72, 1.0];
        let a = can_label(red, white, lid);
        assert_eq!(a, can_label(red, white, lid));
        assert_eq!((a.width, a.height, a.rgba.len()), (512, 256, 512 * 256 * 4));
        // Body colour below the band, the lid's on the rim.
        assert_eq!(a.pixel(100, 230)[..3], [204, 26, 26]);
        let rim = a.pixel(10, 2);
        assert!(rim[0] > 150 && rim[0] < 190 && rim[0].abs_diff(rim[2]) < 10, "{rim:?}");
        let c = carton_print([0.9, 0.9, 0.85, 1.0], [0.1, 0.45, 0.85, 1.0]);
        assert_eq!(c.pixel(128, 100)[2], 217, "panel blue in the middle");
        let apple = apple_skin([0.7, 0.12, 0.08, 1.0], [0.95, 0.8, 0.3, 1.0]);
        assert!(apple.rgba.chunks(4).all(|p| p[0] >= p[2]), "red dominates");
        // Periodic in u: the first and last columns are alike.
        let (l, r) = (apple.pixel(0, 64), apple.pixel(255, 64));
        assert!(l.iter().zip(r).all(|(a, b)| a.abs_diff(b) < 40), "{l:?} {r:?}");
    }

    #[test]
    fn unreadable_texture_is_a_typed_error_naming_the_file() {
        let err = load_texture(Path::new("/nonexistent/colors.png")).unwrap_err();
        assert!(matches!(&err, RenderError::Texture { path, .. } if path.ends_with("colors.png")), "{err}");
        let p = std::env::temp_dir().join(format!("beltgrasp-tex-{}.png", std::process::id()));
        std::fs::write(&p, b"not a png at all").unwrap();
        assert!(matches!(load_texture(&p), Err(RenderError::Texture { .. })));
        std::fs::remove_file(&p).ok();
    }
}
