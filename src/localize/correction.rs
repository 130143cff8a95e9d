//! Bias compensation (PAPER.md Eq. 3): per axis, a linear regression of the
//! true coordinate on the raw estimate, P_k = a0 + a1 X + a2 Y + a3 Z,
//! fitted by least squares on grasp instances. Also the error statistics
//! (bias = prediction - truth, per axis) that Table 1 reports and the
//! training noise model is fitted from.
use nalgebra::{DMatrix, DVector, Point3};
use serde::{Deserialize, Serialize};

/// The fitted regression: `coefficients[k] = [a0, a1, a2, a3]` for axis k.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BiasCorrection {
    pub coefficients: [[f64; 4]; 3],
}

impl Default for BiasCorrection {
    /// The identity: no correction.
    fn default() -> Self {
        BiasCorrection { coefficients: [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]] }
    }
}

impl BiasCorrection {
    /// Least-squares fit on pairs (raw estimate, truth); None with fewer
    /// than 4 pairs or a degenerate design.
    pub fn fit(raw: &[Point3<f64>], truth: &[Point3<f64>]) -> Option<BiasCorrection> {
        let n = raw.len();
        if n < 4 || truth.len() != n {
            return None;
        }
        let a = DMatrix::from_fn(n, 4, |i, j| if j == 0 { 1.0 } else { raw[i][j - 1] });
        let svd = a.svd(true, true);
        let s = &svd.singular_values;
        if s.min() <= 1e-12 * s.max() {
            return None;
        }
        let mut coefficients = [[0.0; 4]; 3];
        for (k, row) in coefficients.iter_mut().enumerate() {
            let b = DVector::from_fn(n, |i, _| truth[i][k]);
            let x = svd.solve(&b, 1e-15).ok()?;
            row.copy_from_slice(x.as_slice());
        }
        Some(BiasCorrection { coefficients })
    }

    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        let c = &self.coefficients;
        let f = |k: usize| c[k][0] + c[k][1] * p.x + c[k][2] * p.y + c[k][3] * p.z;
        Point3::new(f(0), f(1), f(2))
    }
}

/// Mean and standard deviation of one axis's error (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxisStats {
    pub mean_m: f64,
    pub std_m: f64,
    pub mae_m: f64,
}

/// Per-axis error statistics of `pred - truth` (std with n - 1).
pub fn axis_stats(pred: &[Point3<f64>], truth: &[Point3<f64>]) -> [AxisStats; 3] {
    let n = pred.len().max(1) as f64;
    std::array::from_fn(|k| {
        let e: Vec<f64> = pred.iter().zip(truth).map(|(p, t)| p[k] - t[k]).collect();
        let mean = e.iter().sum::<f64>() / n;
        let var = e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
        AxisStats { mean_m: mean, std_m: var.sqrt(), mae_m: e.iter().map(|x| x.abs()).sum::<f64>() / n }
    })
}

/// Euclidean RMSE (m).
pub fn rmse(pred: &[Point3<f64>], truth: &[Point3<f64>]) -> f64 {
    let n = pred.len().max(1) as f64;
    (pred.iter().zip(truth).map(|(p, t)| (p - t).norm_squared()).sum::<f64>() / n).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_linear_distortion_is_undone() {
        let truth: Vec<Point3<f64>> = (0..50)
            .map(|k| Point3::new(0.3 + 0.008 * k as f64, -0.5 + 0.02 * ((k * 7) % 50) as f64, 0.12 + 0.001 * ((k * 3) % 40) as f64))
            .collect();
        let raw: Vec<Point3<f64>> =
            truth.iter().map(|t| Point3::new(0.01 + 1.05 * t.x + 0.02 * t.z, t.y - 0.007, 0.9 * t.z + 0.01 * t.x)).collect();
        let c = BiasCorrection::fit(&raw, &truth).expect("fit");
        let fixed: Vec<Point3<f64>> = raw.iter().map(|p| c.apply(p)).collect();
        assert!(rmse(&raw, &truth) > 0.005);
        assert!(rmse(&fixed, &truth) < 1e-10, "{}", rmse(&fixed, &truth));
        let s = axis_stats(&raw, &truth);
        assert!((s[1].mean_m + 0.007).abs() < 1e-12 && s[1].std_m < 1e-12);
    }

    #[test]
    fn too_few_or_degenerate_pairs_are_refused() {
        let p = vec![Point3::new(0.5, 0.0, 0.1); 10];
        assert!(BiasCorrection::fit(&p, &p).is_none());
        assert!(BiasCorrection::fit(&p[..3], &p[..3]).is_none());
    }
}
