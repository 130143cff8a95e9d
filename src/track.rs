//! A track of the object on the belt over camera frames. The belt carries
//! the object at a constant speed along +y (`scene::belt_to_world`) and is
//! level, so its grasp point is x and z constant and y = y0 + v t. The track
//! fits that model robustly over a sliding window of the latest
//! measurements: x and z as medians, v by Theil-Sen (the median of the
//! pairwise slopes), y0 as the median of y - v t. Up to half of the window
//! can be wrong (the closing hand hiding the object's top, an occluder, a
//! misdetection) without moving the estimate, and the estimate at a later
//! time is a prediction: through missed frames, a fully hidden object and
//! the pipeline's latency alike.
//!
//! Why not the alpha-beta filter this replaces: its gate refused the biased
//! points of a half-hidden object, restarted after six refusals with zero
//! velocity, and so lagged the belt by centimetres for the rest of the
//! approach (models/stage1-camera at 50 % occlusion: 0.63 success without
//! it, 0.00 with it).
use std::collections::VecDeque;

use nalgebra::Point3;

use crate::util::median;

/// Settings of the track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackParams {
    /// Measurements the fit runs over (the latest; 20 = 1 s at 20 Hz).
    pub window: usize,
    /// Pairs of measurements closer in time than this give no slope.
    pub min_pair_s: f64,
    /// A measurement farther than this from the fit's prediction is refused
    /// (counted; the median ignores it anyway).
    pub gate_m: f64,
    /// Refused measurements in a row after which the track keeps only them:
    /// the object really moved (pushed, or a new one).
    pub reacquire_after: usize,
}

impl Default for TrackParams {
    fn default() -> Self {
        TrackParams { window: 20, min_pair_s: 0.1, gate_m: 0.01, reacquire_after: 6 }
    }
}

/// The track's measurements and counters.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    params: TrackParams,
    /// (time, point), oldest first, at most `window`.
    points: VecDeque<(f64, Point3<f64>)>,
    /// The line through `points` (refitted when they change).
    fitted: Option<Fit>,
    refused_in_a_row: usize,
    /// Measurements refused by the gate so far.
    pub refused_total: usize,
}

/// The line a track fits: x, z and y at t = 0, and the speed along y.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Fit {
    x: f64,
    z: f64,
    y0: f64,
    v: f64,
}

impl Fit {
    fn at(&self, t: f64) -> Point3<f64> {
        Point3::new(self.x, self.y0 + self.v * t, self.z)
    }
}

impl Track {
    pub fn new(params: TrackParams) -> Track {
        Track { params, points: VecDeque::with_capacity(params.window + 1), fitted: None, refused_in_a_row: 0, refused_total: 0 }
    }

    /// Forgets the object (a new episode).
    pub fn reset(&mut self) {
        self.points.clear();
        self.fitted = None;
        self.refused_in_a_row = 0;
    }

    /// Measurements in the window.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn fit(&self) -> Option<Fit> {
        let (mut xs, mut zs): (Vec<f64>, Vec<f64>) = self.points.iter().map(|(_, p)| (p.x, p.z)).unzip();
        if xs.is_empty() {
            return None;
        }
        let mut slopes = Vec::with_capacity(self.points.len() * self.points.len() / 2);
        for (i, (ti, pi)) in self.points.iter().enumerate() {
            for (tj, pj) in self.points.iter().skip(i + 1) {
                if tj - ti >= self.params.min_pair_s {
                    slopes.push((pj.y - pi.y) / (tj - ti));
                }
            }
        }
        let v = if slopes.is_empty() { 0.0 } else { median(&mut slopes) };
        let mut y0: Vec<f64> = self.points.iter().map(|(t, p)| p.y - v * t).collect();
        Some(Fit { x: median(&mut xs), z: median(&mut zs), y0: median(&mut y0), v })
    }

    /// Takes the measurement `z` made at time `t` (s, not before the last
    /// one). Returns whether the gate let it in.
    pub fn add(&mut self, t: f64, z: Point3<f64>) -> bool {
        let taken = match self.fitted {
            Some(f) if self.points.len() >= 3 => (z - f.at(t)).norm() <= self.params.gate_m,
            _ => true,
        };
        if taken {
            self.refused_in_a_row = 0;
        } else {
            self.refused_in_a_row += 1;
            self.refused_total += 1;
        }
        self.points.push_back((t, z));
        if self.refused_in_a_row >= self.params.reacquire_after {
            // The object is elsewhere for good: restart from the refused ones.
            let keep = self.refused_in_a_row;
            self.points.drain(..self.points.len() - keep);
            self.refused_in_a_row = 0;
        }
        while self.points.len() > self.params.window {
            self.points.pop_front();
        }
        self.fitted = self.fit();
        taken
    }

    /// The object's grasp point at time `t`: the fit's value, a prediction
    /// when `t` is past the last measurement. None before the first one.
    pub fn estimate(&self, t: f64) -> Option<Point3<f64>> {
        self.fitted.map(|f| f.at(t))
    }

    /// The fitted speed along the belt (m/s; 0 before two measurements far enough apart).
    pub fn speed_mps(&self) -> Option<f64> {
        self.fitted.map(|f| f.v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn belt(speed: f64) -> impl Fn(f64) -> Point3<f64> {
        move |t| Point3::new(0.5, -0.3 + speed * t, 0.15)
    }

    #[test]
    fn it_follows_a_belt_and_learns_its_speed() {
        for speed in [0.03, 0.1, 0.22] {
            let at = belt(speed);
            let mut track = Track::new(TrackParams::default());
            for k in 0..40 {
                let t = k as f64 * 0.05;
                // +-1 mm of alternating noise across the belt and along it.
                let s = if k % 2 == 0 { 0.001 } else { -0.001 };
                assert!(track.add(t, at(t) + Vector3::new(s, s, 0.0)));
            }
            let e = track.estimate(1.95).unwrap();
            assert!((e - at(1.95)).norm() < 0.001, "{speed} m/s: {:?}", e - at(1.95));
            assert!((track.speed_mps().unwrap() - speed).abs() < 0.005, "{speed} m/s: {:?}", track.speed_mps());
            assert_eq!(track.refused_total, 0, "{speed} m/s");
        }
    }

    #[test]
    fn a_fully_hidden_object_is_predicted_along_the_belt() {
        let at = belt(0.2);
        let mut track = Track::new(TrackParams::default());
        for k in 0..20 {
            let t = k as f64 * 0.05;
            track.add(t, at(t) + Vector3::new(0.0, if k % 3 == 0 { 0.002 } else { -0.001 }, 0.0));
        }
        // Nothing seen for a second: 0.2 m of travel, predicted within 3 mm.
        let e = track.estimate(1.95).unwrap();
        assert!((e - at(1.95)).norm() < 0.003, "{:?}", e - at(1.95));
    }

    #[test]
    fn the_last_frames_of_an_occluded_approach_do_not_pull_the_estimate() {
        let at = belt(0.1);
        let p = TrackParams::default();
        let mut track = Track::new(p);
        for k in 0..10 {
            let t = k as f64 * 0.05;
            track.add(t, at(t));
        }
        // The hand closes over the object: 2, 8, 12, 17 mm too low, then a
        // 3 cm misdetection.
        for (k, dz) in [0.002, 0.008, 0.012, 0.017, 0.03].iter().enumerate() {
            let t = 0.5 + k as f64 * 0.05;
            track.add(t, at(t) - Vector3::new(0.0, 0.0, *dz));
            let e = track.estimate(t).unwrap();
            assert!((e - at(t)).norm() < 0.0015, "frame {k}: {:?}", e - at(t));
        }
        assert_eq!(track.refused_total, 3, "the 12, 17 and 30 mm ones");
    }

    #[test]
    fn a_real_move_is_taken_after_a_few_refused_frames() {
        let at = belt(0.1);
        let p = TrackParams::default();
        let mut track = Track::new(p);
        for k in 0..20 {
            let t = k as f64 * 0.05;
            track.add(t, at(t));
        }
        // Pushed 3 cm across the belt for good.
        let moved = |t: f64| at(t) + Vector3::new(0.03, 0.0, 0.0);
        let mut frames = 0;
        let mut t = 1.0;
        loop {
            track.add(t, moved(t));
            frames += 1;
            if (track.estimate(t).unwrap() - moved(t)).norm() < 1e-6 {
                break;
            }
            assert!(frames < p.reacquire_after + 2, "not taken after {frames} frames");
            t += 0.05;
        }
        assert_eq!(frames, p.reacquire_after);
        assert!((track.speed_mps().unwrap() - 0.1).abs() < 1e-9, "the speed relearned from the new points");
    }
}
