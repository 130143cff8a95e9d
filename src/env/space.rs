//! The spaces of the env's observation and action (Gymnasium's `Box`).

/// Action size: one joint-angle increment per arm joint.
pub const ACT_DIM: usize = 7;

/// A box space: per-component bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxSpace {
    pub low: Vec<f32>,
    pub high: Vec<f32>,
}

impl BoxSpace {
    pub fn contains(&self, x: &[f32]) -> bool {
        x.len() == self.low.len()
            && x.iter().zip(self.low.iter().zip(&self.high)).all(|(v, (lo, hi))| v.is_finite() && *v >= *lo && *v <= *hi)
    }
}
