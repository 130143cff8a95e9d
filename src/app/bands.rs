//! The learning experiments' statistics, pure: curves of several seeds on a
//! common grid (`band`: their mean and 95 % bootstrap interval at each
//! point), the piecewise-linear value of a curve, and the percentile
//! bootstrap of a mean. learning.rs and tradeoff.rs report with them.
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// A curve's mean over seeds and its 95 % bootstrap interval at each grid point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Band {
    pub x: Vec<f64>,
    pub mean: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

/// The piecewise-linear value of `points` (sorted by x) at `x`; None
/// outside their range.
pub fn interpolate(points: &[(f64, f64)], x: f64) -> Option<f64> {
    let k = points.iter().position(|p| p.0 >= x)?;
    if points[k].0 == x {
        return Some(points[k].1);
    }
    let (a, b) = (points.get(k.checked_sub(1)?)?, points[k]);
    Some(a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0))
}

/// The 95 % percentile bootstrap interval of the mean of `v` (`resamples`
/// draws with replacement, seeded); (v, v) for one value, NaN for none.
pub fn bootstrap_ci(v: &[f64], resamples: usize, seed: u64) -> (f64, f64) {
    match v.len() {
        0 => (f64::NAN, f64::NAN),
        1 => (v[0], v[0]),
        n => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut means: Vec<f64> = (0..resamples).map(|_| (0..n).map(|_| v[rng.random_range(0..n)]).sum::<f64>() / n as f64).collect();
            means.sort_by(f64::total_cmp);
            let at = |q: f64| means[((q * (resamples - 1) as f64).round() as usize).min(resamples - 1)];
            (at(0.025), at(0.975))
        }
    }
}

/// The mean of `v` (NaN for none).
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// How a band's grid is spaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spacing {
    Linear,
    /// Evenly in log10(x), from 1 at the least (the wall-clock panel's axis).
    Log,
}

/// Where a band ends among curves that end at different x.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BandEnd {
    /// At the shortest curve's end.
    Shortest,
    /// At the longest curve's end, each shorter curve holding its last value
    /// past its own (wall-clock: a run that finished sooner keeps its last
    /// policy).
    LongestHeld,
}

/// Curves of several seeds on a common grid of `points` x values from the
/// latest start to the end `ends` says: their mean and bootstrap interval
/// at each.
pub fn band(curves: &[Vec<(f64, f64)>], points: usize, spacing: Spacing, ends: BandEnd, seed: u64) -> Band {
    let last_x = curves.iter().map(|c| c.last().map_or(0.0, |p| p.0));
    let end = match ends {
        BandEnd::Shortest => last_x.fold(f64::INFINITY, f64::min),
        BandEnd::LongestHeld => last_x.fold(f64::NEG_INFINITY, f64::max),
    };
    let start = curves.iter().map(|c| c.first().map_or(0.0, |p| p.0)).fold(0.0, f64::max);
    let start = if spacing == Spacing::Log { start.max(1.0) } else { start };
    let mut b = Band { x: Vec::new(), mean: Vec::new(), lo: Vec::new(), hi: Vec::new() };
    if !(end.is_finite() && end > start) || points < 2 {
        return b;
    }
    for k in 0..points {
        // The last point is the end itself, not what rounding makes of it.
        let t = k as f64 / (points - 1) as f64;
        let x = match spacing {
            _ if k + 1 == points => end,
            Spacing::Linear => start + (end - start) * t,
            Spacing::Log => start * (end / start).powf(t),
        };
        let held = |c: &Vec<(f64, f64)>| match c.last() {
            Some(&(at, v)) if ends == BandEnd::LongestHeld && x > at => Some(v),
            _ => interpolate(c, x),
        };
        let v: Vec<f64> = curves.iter().filter_map(held).collect();
        if v.len() < curves.len() {
            continue;
        }
        let (lo, hi) = bootstrap_ci(&v, 2_000, seed ^ k as u64);
        b.x.push(x);
        b.mean.push(mean(&v));
        b.lo.push(lo);
        b.hi.push(hi);
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_is_linear_inside_and_none_outside() {
        let p = [(0.0, 0.0), (10.0, 1.0), (20.0, 0.5)];
        assert_eq!(interpolate(&p, 5.0), Some(0.5));
        assert_eq!(interpolate(&p, 10.0), Some(1.0));
        assert_eq!(interpolate(&p, 15.0), Some(0.75));
        assert_eq!(interpolate(&p, 0.0), Some(0.0));
        assert_eq!(interpolate(&p, 25.0), None);
        assert_eq!(interpolate(&p[1..], 5.0), None);
    }

    #[test]
    fn the_bootstrap_interval_brackets_the_mean_and_shrinks_to_a_point_for_equal_values() {
        let v = [0.2, 0.4, 0.9];
        let (lo, hi) = bootstrap_ci(&v, 2_000, 1);
        let m = mean(&v);
        assert!(lo < m && m < hi && lo >= 0.2 && hi <= 0.9, "{lo} {m} {hi}");
        assert_eq!(bootstrap_ci(&v, 2_000, 1), (lo, hi), "seeded");
        assert_eq!(bootstrap_ci(&[0.5, 0.5, 0.5], 100, 2), (0.5, 0.5));
        assert_eq!(bootstrap_ci(&[0.7], 100, 2), (0.7, 0.7));
        assert!(bootstrap_ci(&[], 100, 2).0.is_nan());
    }

    #[test]
    fn a_band_runs_over_the_shortest_curve_or_holds_the_shorter_ones_to_the_longest() {
        let a = vec![(0.0, 0.0), (100.0, 1.0)];
        let b = vec![(0.0, 0.0), (50.0, 0.0), (80.0, 0.6)];
        let band = band(&[a.clone(), b.clone()], 5, Spacing::Linear, BandEnd::Shortest, 3);
        assert_eq!(band.x, vec![0.0, 20.0, 40.0, 60.0, 80.0]);
        // Held: on to the longest end, the shorter curve at its last value past its own.
        let held = super::band(&[a, b], 6, Spacing::Linear, BandEnd::LongestHeld, 3);
        assert_eq!(held.x, vec![0.0, 20.0, 40.0, 60.0, 80.0, 100.0]);
        // At 100: (1.0 + 0.6) / 2; at 80, where both curves have points, as unheld.
        assert!((held.mean[5] - 0.8).abs() < 1e-12 && (held.mean[4] - 0.7).abs() < 1e-12, "{:?}", held.mean);
        // An end that the grid's arithmetic would overshoot is still the last point.
        let c = vec![(0.1, 0.0), (0.7, 1.0)];
        assert_eq!(super::band(&[c], 7, Spacing::Linear, BandEnd::Shortest, 1).x.last(), Some(&0.7));
        // Log spacing: from 1 (or the latest start) to the end, evenly in log10.
        let log = super::band(&[vec![(0.0, 0.0), (1000.0, 1.0)]], 4, Spacing::Log, BandEnd::Shortest, 1);
        assert!(log.x.iter().zip([1.0, 10.0, 100.0, 1000.0]).all(|(x, e)| (x - e).abs() < 1e-9), "{:?}", log.x);
        // At 80: (0.8 + 0.6) / 2; at 60: (0.6 + 0.2) / 2.
        assert!((band.mean[4] - 0.7).abs() < 1e-12 && (band.mean[3] - 0.4).abs() < 1e-12, "{:?}", band.mean);
        assert!(band.lo.iter().zip(&band.mean).zip(&band.hi).all(|((l, m), h)| l <= m && m <= h));
    }
}
