//! A track of the object's position over camera frames: an alpha-beta
//! filter (constant velocity, what a belt gives; level, so no vertical
//! velocity) with an innovation gate.
//!
//! Why: with D435i-like depth noise, the gripper closing in over the object
//! hides its top from the camera, and the localized point drifts (measured:
//! 2, 8, 12, 17 mm too low over the last four frames of an approach) just
//! when the policy needs it most. A measurement farther than `gate_m` from
//! the prediction is not taken; after `reacquire_after` refused frames in a
//! row the track starts again from the measurement (the object really moved:
//! pushed, or a new one).
use nalgebra::{Point3, Vector3};

/// Settings of the track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackParams {
    /// Share of the innovation taken into the position, and (per second) into the velocity.
    pub alpha: f64,
    pub beta: f64,
    /// Largest innovation (m) a measurement may have to be taken.
    pub gate_m: f64,
    /// Refused frames in a row after which the track restarts.
    pub reacquire_after: u32,
    /// Measurements taken without the gate after a (re)start, while the
    /// velocity settles.
    pub warmup: u32,
}

impl Default for TrackParams {
    fn default() -> Self {
        TrackParams { alpha: 0.6, beta: 0.2, gate_m: 0.006, reacquire_after: 6, warmup: 8 }
    }
}

/// The filter's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    params: TrackParams,
    /// Time, position and velocity of the last estimate.
    state: Option<(f64, Point3<f64>, Vector3<f64>)>,
    /// Measurements taken since the (re)start, and refused in a row.
    taken: u32,
    refused: u32,
    /// Measurements refused by the gate so far.
    pub refused_total: usize,
}

impl Track {
    pub fn new(params: TrackParams) -> Track {
        Track { params, state: None, taken: 0, refused: 0, refused_total: 0 }
    }

    /// Forgets the object (a new episode).
    pub fn reset(&mut self) {
        self.state = None;
        self.taken = 0;
        self.refused = 0;
    }

    /// Takes the measurement `z` made at time `t` (s) and returns the
    /// estimate at `t`.
    pub fn update(&mut self, t: f64, z: Point3<f64>) -> Point3<f64> {
        let TrackParams { alpha, beta, gate_m, reacquire_after, warmup } = self.params;
        let Some((t0, p0, v0)) = self.state else {
            self.state = Some((t, z, Vector3::zeros()));
            self.taken = 1;
            return z;
        };
        let dt = (t - t0).max(0.0);
        let predicted = p0 + v0 * dt;
        let innovation = z - predicted;
        if self.taken >= warmup && innovation.norm() > gate_m {
            if self.refused < reacquire_after {
                self.refused += 1;
                self.refused_total += 1;
                self.state = Some((t, predicted, v0));
                return predicted;
            }
            // Refused long enough: the object really is elsewhere. Start again.
            self.reset();
            return self.update(t, z);
        }
        self.refused = 0;
        self.taken += 1;
        let p = predicted + innovation * alpha;
        let mut v = if dt > 0.0 { v0 + innovation * (beta / dt) } else { v0 };
        // The belt is level: an object riding it keeps its height.
        v.z = 0.0;
        self.state = Some((t, p, v));
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_follows_a_belt_and_learns_its_speed() {
        for speed in [0.03, 0.1, 0.22] {
            let mut track = Track::new(TrackParams::default());
            let at = |t: f64| Point3::new(0.5, -0.3 + speed * t, 0.15);
            let mut e = Point3::origin();
            for k in 0..40 {
                let t = k as f64 * 0.05;
                // +-1 mm of alternating noise across the belt.
                e = track.update(t, at(t) + Vector3::new(if k % 2 == 0 { 0.001 } else { -0.001 }, 0.0, 0.0));
            }
            assert!((e - at(1.95)).norm() < 0.001, "{speed} m/s: {:?}", e - at(1.95));
            assert_eq!(track.refused_total, 0, "{speed} m/s");
        }
    }

    #[test]
    fn a_drift_beyond_the_gate_is_refused_and_a_real_move_is_taken_after_a_while() {
        let p = TrackParams::default();
        let mut track = Track::new(p);
        let still = Point3::new(0.5, 0.0, 0.15);
        for k in 0..10 {
            track.update(k as f64 * 0.05, still);
        }
        // The last frames of an occluded approach: 2, 8, 12, 17 mm too low.
        let mut out = Vec::new();
        for (k, dz) in [0.002, 0.008, 0.012, 0.017].iter().enumerate() {
            out.push(track.update(0.5 + k as f64 * 0.05, still - Vector3::new(0.0, 0.0, *dz)));
        }
        assert!(out.iter().all(|e| (e.z - still.z).abs() < 0.0015), "{out:?}");
        assert_eq!(track.refused_total, 3);
        // Moved for good by 3 cm: taken once `reacquire_after` frames were refused.
        let moved = still + Vector3::new(0.03, 0.0, 0.0);
        let mut t = 0.7;
        let mut e = track.update(t, moved);
        let mut frames = 1;
        while (e - moved).norm() > 1e-9 {
            t += 0.05;
            e = track.update(t, moved);
            frames += 1;
            assert!(frames <= 10);
        }
        assert_eq!(frames, p.reacquire_after as usize + 1 - 3);
    }
}
