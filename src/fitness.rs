//! PSO fitness (eqs. 15, 16, 28, 29). Every term lies in [0, 1]; higher is better.

use crate::geometry::{Bbox, State};

/// Motion fitness f_m = 1 - min(|a - b|, d_o) / d_o, with d_o the sum of both diagonals.
pub fn motion(a: &Bbox, b: &Bbox) -> f64 {
    motion_from(a.state_distance(b), a.max_distance(b))
}

/// [`motion`] from the state distance and d_o, for callers that already hold the diagonals.
pub fn motion_from(distance: f64, d_o: f64) -> f64 {
    let d_o = d_o.max(1e-9);
    1.0 - distance.min(d_o) / d_o
}

/// eq. 28: f = lambda_s f_s + (1 - lambda_s) f_m.
pub fn combined(lambda_s: f64, f_s: f64, f_m: f64) -> f64 {
    lambda_s * f_s + (1.0 - lambda_s) * f_m
}

/// A neighbour of a target as seen by the social term: its state and velocity.
#[derive(Debug, Clone, Copy)]
pub struct Neighbour {
    /// Neighbour state.
    pub x: State,
    /// Neighbour velocity.
    pub v: State,
}

/// Social fitness of eq. 29: high when a particle keeps away from its target's neighbours in
/// position (within twice the adaptive range `eps_nei`) and in velocity (within `vs_max`).
/// With no neighbours it is 1.
pub fn social(x: &State, v: &State, neighbours: &[Neighbour], eps_nei: f64, vs_max: f64, xi_p: f64) -> f64 {
    if neighbours.is_empty() {
        return 1.0;
    }
    let n = neighbours.len() as f64;
    let r = (2.0 * eps_nei).max(1e-9);
    let vm = vs_max.max(1e-9);
    // Distances capped at r and summed, then one division for the mean (a division a
    // neighbour cost Super's step about 5 %, bench/README.md); two neighbours at a time, so
    // that their square roots share one vector instruction.
    let term = |nb: &Neighbour| (x - nb.x).norm_squared();
    let mut sum = [0.0f64; 2];
    let pairs = neighbours.chunks_exact(2);
    let last = pairs.remainder();
    for two in pairs {
        let d = [term(&two[0]).sqrt(), term(&two[1]).sqrt()];
        sum[0] += d[0].min(r);
        sum[1] += d[1].min(r);
    }
    for nb in last {
        sum[0] += term(nb).sqrt().min(r);
    }
    let fp = (sum[0] + sum[1]) / (r * n);
    if xi_p >= 1.0 {
        // The velocity share is off (the default): skip its sums.
        return fp;
    }
    let mut fv = 0.0;
    for nb in neighbours {
        fv += (v - nb.v).norm().min(vm) / vm;
    }
    xi_p * fp + (1.0 - xi_p) * fv / n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motion_in_unit_range() {
        let a = Bbox::from_tlwh(0.0, 0.0, 10.0, 20.0);
        assert!((motion(&a, &a) - 1.0).abs() < 1e-12);
        let far = Bbox::from_tlwh(1000.0, 0.0, 10.0, 20.0);
        assert_eq!(motion(&a, &far), 0.0);
    }

    #[test]
    fn social_without_velocity_share_ignores_velocity() {
        let nb = [Neighbour { x: State::new(0.0, 0.0, 10.0, 20.0), v: State::new(2.0, 0.0, 0.0, 0.0) }];
        let x = State::new(5.0, 0.0, 10.0, 20.0);
        let same = social(&x, &State::new(2.0, 0.0, 0.0, 0.0), &nb, 22.0, 5.0, 1.0);
        let other = social(&x, &State::new(-3.0, 1.0, 0.0, 0.0), &nb, 22.0, 5.0, 1.0);
        assert_eq!(same, other);
        assert!((same - 5.0 / 44.0).abs() < 1e-12, "{same}");
        assert!(social(&x, &State::new(-3.0, 1.0, 0.0, 0.0), &nb, 22.0, 5.0, 0.5) > same);
    }

    #[test]
    fn social_prefers_distance() {
        let nb = [Neighbour { x: State::new(0.0, 0.0, 10.0, 20.0), v: State::zeros() }];
        let near = social(&State::new(1.0, 0.0, 10.0, 20.0), &State::zeros(), &nb, 22.0, 5.0, 0.5);
        let far = social(&State::new(30.0, 0.0, 10.0, 20.0), &State::zeros(), &nb, 22.0, 5.0, 0.5);
        assert!(far > near);
        assert_eq!(social(&State::zeros(), &State::zeros(), &[], 1.0, 1.0, 0.5), 1.0);
        assert!((0.0..=1.0).contains(&near));
    }
}
