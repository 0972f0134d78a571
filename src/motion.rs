//! The random motion model (eq. 27) with bounds scaled by the box, and the velocity clamp.

use crate::geometry::{Bbox, State};
use crate::params::Params;
use crate::rng::Stream;

/// Per-axis scale of a box: (w, h, w, h). Bounds on (u, v, w, h) are fractions of it, so a
/// small far-away target and a large near one explore the same share of their size.
pub fn axis_scale(b: &Bbox) -> State {
    State::new(b.w, b.h, b.w, b.h)
}

/// Clamps each component of `v` to `[-max, max]`.
pub fn clamp(v: &State, max: &State) -> State {
    State::from_fn(|i, _| v[i].clamp(-max[i], max[i]))
}

/// `n` particles of eq. 27, drawn in antithetic pairs: the second of a pair takes the
/// negatives of the first's noises. Each particle keeps eq. 27's uniform law, but the
/// association's mean cost over the particles (eq. 30) loses the first-order part of its
/// sampling noise, so which pairs pass the gate depends far less on the draw (`loso.py`,
/// seeds 0-3, Super: 52.55 -> 52.65 over the suite, moving-camera runs and sims, no held-out
/// sequence lowered; the 12 MOT17 runs combined +0.18 to +0.25 HOTA for every variant).
pub fn particles(x: &State, v: &State, p: &Params, rng: &mut Stream, n: usize) -> Vec<State> {
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let uv = State::from_fn(|_, _| rng.symmetric());
        let ux = State::from_fn(|_, _| rng.symmetric());
        out.push(sample_from(x, v, p, &uv, &ux));
        if out.len() < n {
            out.push(sample_from(x, v, p, &-uv, &-ux));
        }
    }
    out
}

/// One particle of eq. 27: V = V' + eps_V U_V, X = X' + lambda_V V + lambda_X eps_X U_X, with U_X,
/// U_V uniform within their bounds (given here as unit noises in [-1, 1] per axis) and V
/// clamped to V^max (eps_V, eps_X and lambda_X are in the bounds, see `params::Motion`).
fn sample_from(x: &State, v: &State, p: &Params, uv: &State, ux: &State) -> State {
    let scale = axis_scale(&Bbox::from_state(x));
    let vmax = scale * p.motion.v_max;
    let uv = State::from_fn(|i, _| uv[i] * scale[i] * p.motion.uv_max);
    let ux = State::from_fn(|i, _| ux[i] * scale[i] * p.motion.ux_max);
    let nv = clamp(&(v + uv), &vmax);
    let mut nx = x + nv * p.motion.lambda_v + ux;
    nx[2] = nx[2].max(1.0);
    nx[3] = nx[3].max(1.0);
    nx
}

/// The deterministic part of eq. 27: where the target is expected without noise.
pub fn predict(x: &State, v: &State, p: &Params) -> State {
    let mut nx = x + v * p.motion.lambda_v;
    nx[2] = nx[2].max(1.0);
    nx[3] = nx[3].max(1.0);
    nx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn particles_stay_in_bounds_in_antithetic_pairs() {
        let p = Params::default();
        let x = State::new(100.0, 100.0, 40.0, 80.0);
        let v = State::new(2.0, 0.0, 0.0, 0.0);
        let mut r = Stream::keyed(1, 1, 1, 1);
        let reach = 40.0 * (p.motion.uv_max + p.motion.ux_max) + 1e-9;
        for _ in 0..100 {
            let ps = particles(&x, &v, &p, &mut r, 7);
            assert_eq!(ps.len(), 7);
            assert!(ps.iter().all(|s| (s[0] - 102.0).abs() <= reach));
            // Within the velocity clamp a pair's mean is the motion model's mean.
            let mean = (ps[0] + ps[1]) / 2.0;
            assert!((mean - predict(&x, &v, &p)).norm() < 1e-9);
        }
    }
}
