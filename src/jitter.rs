//! How much the detector's boxes jitter, measured from the tracks themselves, and the
//! reported box filtered by it.
//!
//! A matched track's centre and size move by the target's motion plus the detector's noise.
//! For a target whose velocity drifts (a random walk, variance `q` a frame) seen through white
//! noise (variance `r`), the second difference of four consecutive detections,
//! `e_t = d_t - 2 d_{t-1} + d_{t-2}`, has variance `q + 6 r` and lag-one covariance `-4 r`
//! with `e_{t-1}`: the noise shows as a negative correlation that motion does not make. Both
//! are pooled over every track (in units of the box size) per axis, and the steady-state gain
//! of an alpha filter for that ratio (Kalata's tracking index `sqrt(q / r)`) says how much of
//! each detection to take into the reported box. A precise detector gets a gain near 1 (the
//! detection, eq. 22), a jittery one a smoothed box; nothing is assumed about the detector.
//! Where noise dominates, `q` is a small difference of two larger estimates and the gain only
//! roughly right; `output.min_gain` bounds it from below.
use crate::geometry::State;

/// Samples before the estimate is used (fewer give a gain of 1: the detection).
pub const MIN_SAMPLES: f64 = 50.0;
/// The pooled moments are running means over about this many samples, so a long-running
/// stream follows a change of detector or scene.
pub const MEMORY: f64 = 5000.0;

/// Pooled second-difference moments per axis (u, v, w, h).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Jitter {
    n: f64,
    ee: [f64; 4],
    el: [f64; 4],
}

impl Jitter {
    /// Adds one track's four consecutive matched states (oldest first), normalised by the
    /// latest box's size.
    pub fn add(&mut self, d: &[State; 4]) {
        let (w, h) = (d[3][2].max(1.0), d[3][3].max(1.0));
        let scale = [w, h, w, h];
        self.n += 1.0;
        let rate = 1.0 / self.n.min(MEMORY);
        for k in 0..4 {
            let e = (d[3][k] - 2.0 * d[2][k] + d[1][k]) / scale[k];
            let l = (d[2][k] - 2.0 * d[1][k] + d[0][k]) / scale[k];
            self.ee[k] += rate * (e * e - self.ee[k]);
            self.el[k] += rate * (e * l - self.el[k]);
        }
    }

    /// The share of a detection taken into the reported box, per axis, at least `floor`: 1
    /// until enough samples, or where the detections show no noise.
    pub fn gains(&self, floor: f64) -> [f64; 4] {
        let mut g = [1.0; 4];
        if self.n < MIN_SAMPLES {
            return g;
        }
        for k in 0..4 {
            let r = (-self.el[k] / 4.0).max(0.0);
            let q = (self.ee[k] - 6.0 * r).max(0.0);
            if r > 0.0 {
                g[k] = alpha((q / r).sqrt()).max(floor);
            }
        }
        g
    }
}

/// The reported box after a match with detection `z`: the filter's prediction `pred` moved
/// towards `z` by each axis's gain; `z` itself for a track not matched in the last frame.
pub fn filter(pred: Option<State>, z: &State, gains: [f64; 4]) -> State {
    match pred {
        Some(s) => State::from_fn(|k, _| if gains[k] < 1.0 { s[k] + gains[k] * (z[k] - s[k]) } else { z[k] }),
        None => *z,
    }
}

/// The steady-state position gain of an alpha-beta filter for tracking index `l` (Kalata
/// 1984): 0 for a target that never changes speed, towards 1 as it manoeuvres more than the
/// noise.
pub fn alpha(l: f64) -> f64 {
    let s = l * l + 8.0 * l;
    (-(s - (l + 4.0) * s.sqrt()) / 8.0).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Stream;

    fn walk(noise: f64, drift: f64) -> [f64; 4] {
        let mut j = Jitter::default();
        let mut rng = Stream::keyed(7, 0, 0, 0);
        let (mut x, mut v) = (0.0, 1.0);
        let mut seen: Vec<State> = Vec::new();
        for _ in 0..4000 {
            v += drift * (rng.uniform() - 0.5) * 12f64.sqrt();
            x += v;
            let z = x + noise * (rng.uniform() - 0.5) * 12f64.sqrt();
            seen.push(State::new(z, z, 100.0, 100.0));
            if seen.len() >= 4 {
                let n = seen.len();
                j.add(&[seen[n - 4], seen[n - 3], seen[n - 2], seen[n - 1]]);
            }
        }
        j.gains(0.0)
    }

    #[test]
    fn noisy_detections_are_smoothed_and_precise_ones_kept() {
        let noisy = walk(4.0, 0.5);
        let precise = walk(0.2, 2.0);
        assert!(noisy[0] < 0.7, "{noisy:?}");
        assert!(precise[0] > 0.9, "{precise:?}");
        // Sizes that never change are not smoothed (no noise measured).
        assert_eq!(noisy[2], 1.0);
    }

    #[test]
    fn alpha_spans_zero_to_one() {
        assert!(alpha(0.0) < 1e-9);
        assert!(alpha(1.0) > 0.5 && alpha(1.0) < 0.8);
        assert!(alpha(100.0) > 0.99);
    }
}
