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

/// One particle of eq. 27: V = V' + eps_V U_V, X = X' + lambda_V V + lambda_X eps_X U_X, with U_X,
/// U_V uniform within their bounds and V clamped to V^max about `common`, the velocity a
/// camera's pan gives every target (zero for a still camera), so the clamp bounds the target's
/// own motion (eps_V, eps_X and lambda_X are in the bounds, see `params::Motion`).
pub fn sample(x: &State, v: &State, common: &State, p: &Params, rng: &mut Stream) -> (State, State) {
    let scale = axis_scale(&Bbox::from_state(x));
    let vmax = scale * p.motion.v_max;
    let (mut uv, mut ux) = (State::zeros(), State::zeros());
    for i in 0..4 {
        let (a, b) = rng.symmetric_pair();
        uv[i] = a * scale[i] * p.motion.uv_max;
        ux[i] = b * scale[i] * p.motion.ux_max;
    }
    let nv = common + clamp(&(v + uv - common), &vmax);
    let mut nx = x + nv * p.motion.lambda_v + ux;
    nx[2] = nx[2].max(1.0);
    nx[3] = nx[3].max(1.0);
    (nx, nv)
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
    fn samples_stay_in_bounds() {
        let p = Params::default();
        let x = State::new(100.0, 100.0, 40.0, 80.0);
        let v = State::new(2.0, 0.0, 0.0, 0.0);
        let mut r = Stream::keyed(1, 1, 1, 1);
        for _ in 0..500 {
            let (nx, nv) = sample(&x, &v, &State::zeros(), &p, &mut r);
            assert!((nv[0] - 2.0).abs() <= 40.0 * p.motion.uv_max + 1e-9);
            let pred = x[0] + nv[0];
            assert!((nx[0] - pred).abs() <= 40.0 * p.motion.ux_max + 1e-9);
            assert!(nv[1].abs() <= 80.0 * p.motion.v_max + 1e-9);
        }
    }
}
