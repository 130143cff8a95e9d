//! An optional D435i-like depth noise model, applied to a metric depth
//! image: Gaussian noise whose standard deviation grows with the square of
//! the distance (Intel's stereo RMS formula: sigma = subpixel z^2 / (focal
//! baseline)), holes (depth 0) where the surface is seen at a grazing angle,
//! and nothing outside the sensor's range. Randomness comes only from the
//! `ChaCha8Rng` the caller passes in. Pure: no GL, no world.
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::camera::Intrinsics;

/// The noise model's parameters (defaults: D435i datasheet values).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthNoise {
    /// Apply the model (default false: exact depth).
    pub enabled: bool,
    /// Stereo baseline, m (default 0.050, D435i).
    pub baseline_m: f64,
    /// Focal length of the depth imagers, px (default 674.5: 1280 x 720 at
    /// the 87 deg horizontal depth FOV).
    pub depth_focal_px: f64,
    /// Subpixel disparity error, px RMS (default 0.08, Intel's typical figure).
    pub subpixel_px: f64,
    /// Incidence angle (between surface normal and viewing ray) where holes
    /// start, deg (default 70).
    pub grazing_start_deg: f64,
    /// Incidence angle from which every pixel is a hole, deg (default 85).
    pub grazing_full_deg: f64,
    /// Nearest depth the sensor returns, m (default 0.28 at 1280 x 720).
    pub min_range_m: f64,
    /// Farthest depth the sensor returns, m (default 10).
    pub max_range_m: f64,
}

impl Default for DepthNoise {
    fn default() -> Self {
        DepthNoise {
            enabled: false,
            baseline_m: 0.050,
            depth_focal_px: 674.5,
            subpixel_px: 0.08,
            grazing_start_deg: 70.0,
            grazing_full_deg: 85.0,
            min_range_m: 0.28,
            max_range_m: 10.0,
        }
    }
}

impl DepthNoise {
    /// Checks the values; the error says which.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.baseline_m > 0.0 && self.depth_focal_px > 0.0 && self.subpixel_px >= 0.0) {
            return Err("baseline_m and depth_focal_px must be > 0, subpixel_px >= 0".into());
        }
        let full_ok = self.grazing_full_deg > self.grazing_start_deg && self.grazing_full_deg <= 90.0;
        if !(0.0..=90.0).contains(&self.grazing_start_deg) || !full_ok {
            return Err("need 0 <= grazing_start_deg < grazing_full_deg <= 90".into());
        }
        if !(self.min_range_m >= 0.0 && self.max_range_m > self.min_range_m) {
            return Err("need 0 <= min_range_m < max_range_m".into());
        }
        Ok(())
    }

    /// Standard deviation of the depth noise at depth `z_m` (m).
    pub fn sigma_m(&self, z_m: f64) -> f64 {
        self.subpixel_px * z_m * z_m / (self.depth_focal_px * self.baseline_m)
    }

    /// Probability that a pixel seen at incidence `angle_deg` is a hole.
    pub fn hole_probability(&self, angle_deg: f64) -> f64 {
        ((angle_deg - self.grazing_start_deg) / (self.grazing_full_deg - self.grazing_start_deg)).clamp(0.0, 1.0)
    }
}

/// Incidence angle (deg) at pixel (x, y) from the forward differences of
/// the depth image, or None where a neighbour is missing.
fn incidence_deg(depth: &[f32], width: usize, height: usize, k: &Intrinsics, x: usize, y: usize) -> Option<f64> {
    let (xr, yd) = (if x + 1 < width { x + 1 } else { x.checked_sub(1)? }, if y + 1 < height { y + 1 } else { y.checked_sub(1)? });
    let z = depth[y * width + x] as f64;
    let (zr, zd) = (depth[y * width + xr] as f64, depth[yd * width + x] as f64);
    if zr <= 0.0 || zd <= 0.0 {
        return None;
    }
    let p = k.deproject(x as f64, y as f64, z);
    let pr = k.deproject(xr as f64, y as f64, zr);
    let pd = k.deproject(x as f64, yd as f64, zd);
    let n = (pr - p).cross(&(pd - p));
    let (nn, pn) = (n.norm(), p.coords.norm());
    if nn <= 0.0 || pn <= 0.0 {
        return None;
    }
    Some((n.dot(&p.coords).abs() / (nn * pn)).clamp(0.0, 1.0).acos().to_degrees())
}

/// Applies the model in place to a row-major metric depth image (0 = no
/// data). Pixels are visited in row-major order and each reads only its
/// right and lower neighbours, which are still clean, so no copy is needed.
pub fn apply_depth_noise(depth: &mut [f32], width: usize, height: usize, k: &Intrinsics, model: &DepthNoise, rng: &mut ChaCha8Rng) {
    apply_depth_noise_in(depth, width, height, PixelRect { x0: 0, y0: 0, x1: width, y1: height }, k, model, rng);
}

/// Pixels `x0..x1` x `y0..y1` of an image (rows top-down).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRect {
    pub x0: usize,
    pub y0: usize,
    pub x1: usize,
    pub y1: usize,
}

/// `apply_depth_noise` inside `rect` only (clipped to the image): the
/// pixels a reader looks at, when it looks at no others (the noise of each
/// pixel is independent of the others').
pub fn apply_depth_noise_in(
    depth: &mut [f32],
    width: usize,
    height: usize,
    rect: PixelRect,
    k: &Intrinsics,
    model: &DepthNoise,
    rng: &mut ChaCha8Rng,
) {
    if !model.enabled || depth.len() != width * height {
        return;
    }
    for y in rect.y0.min(height)..rect.y1.min(height) {
        for x in rect.x0.min(width)..rect.x1.min(width) {
            let i = y * width + x;
            let z = depth[i] as f64;
            if z <= 0.0 {
                continue;
            }
            if z < model.min_range_m || z > model.max_range_m {
                depth[i] = 0.0;
                continue;
            }
            let p_hole = incidence_deg(depth, width, height, k, x, y).map(|a| model.hole_probability(a)).unwrap_or(1.0);
            // Draw both numbers for every valid pixel so the stream does not
            // depend on which branch a pixel takes.
            let (u_hole, g) = (rng.random::<f64>(), gaussian(rng));
            depth[i] = if u_hole < p_hole { 0.0 } else { (z + model.sigma_m(z) * g).max(0.0) as f32 };
        }
    }
}

/// A standard normal sample (Box-Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A narrow camera, so a tilted plane is seen at nearly one incidence angle.
    fn k() -> Intrinsics {
        Intrinsics::from_vertical_fov(160, 120, 10.0).unwrap()
    }

    /// Depth image of the plane through (0, 0, z0) tilted by `tilt_deg` about
    /// the camera's x axis.
    fn tilted_plane(z0: f64, tilt_deg: f64) -> Vec<f32> {
        let k = k();
        let n = nalgebra::Vector3::new(0.0, tilt_deg.to_radians().sin(), -tilt_deg.to_radians().cos());
        let mut d = Vec::new();
        for v in 0..k.height_px {
            for u in 0..k.width_px {
                let ray = k.deproject(u as f64, v as f64, 1.0).coords;
                let t = (n.z * z0) / n.dot(&ray);
                d.push(if t > 0.0 { (ray * t).z as f32 } else { 0.0 });
            }
        }
        d
    }

    fn noisy() -> DepthNoise {
        DepthNoise { enabled: true, ..Default::default() }
    }

    #[test]
    fn noise_std_grows_with_distance_squared() {
        for z in [1.0, 2.0] {
            let mut d = tilted_plane(z, 0.0);
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            apply_depth_noise(&mut d, 160, 120, &k(), &noisy(), &mut rng);
            let valid: Vec<f64> = d.iter().filter(|v| **v > 0.0).map(|v| *v as f64 - z).collect();
            assert!(valid.len() > 160 * 120 * 99 / 100, "face-on: almost no holes");
            let n = valid.len() as f64;
            let mean = valid.iter().sum::<f64>() / n;
            let std = (valid.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n).sqrt();
            let expected = noisy().sigma_m(z);
            assert!((std - expected).abs() < 0.03 * expected, "z {z}: std {std} vs {expected}");
            assert!(mean.abs() < 4.0 * expected / n.sqrt());
        }
        // 2.4 mm at 1 m with the datasheet values.
        assert!((noisy().sigma_m(1.0) - 0.00237).abs() < 1e-5);
    }

    #[test]
    fn grazing_surfaces_lose_their_depth() {
        let holes = |tilt: f64| {
            let mut d = tilted_plane(1.0, tilt);
            let before = d.iter().filter(|v| **v > 0.0).count();
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            apply_depth_noise(&mut d, 160, 120, &k(), &noisy(), &mut rng);
            1.0 - d.iter().filter(|v| **v > 0.0).count() as f64 / before as f64
        };
        assert!(holes(30.0) < 0.02);
        let mid = holes(77.5);
        assert!(mid > 0.35 && mid < 0.65, "{mid}");
        assert!(holes(88.0) > 0.9, "{}", holes(88.0));
    }

    #[test]
    fn same_seed_same_noise_and_off_means_exact() {
        let run = |seed| {
            let mut d = tilted_plane(1.5, 40.0);
            apply_depth_noise(&mut d, 160, 120, &k(), &noisy(), &mut ChaCha8Rng::seed_from_u64(seed));
            d
        };
        assert_eq!(run(9), run(9));
        assert_ne!(run(9), run(10));
        let mut d = tilted_plane(1.5, 40.0);
        let clean = d.clone();
        apply_depth_noise(&mut d, 160, 120, &k(), &DepthNoise::default(), &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(d, clean);
    }
}
