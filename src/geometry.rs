//! Boxes in the paper's state form X = (u, v, w, h): centre, width, height, in pixels.

use nalgebra::Vector4;

/// A state or velocity vector (u, v, w, h) or (du, dv, dw, dh).
pub type State = Vector4<f64>;

/// The median of `xs` (the upper one of an even count), reordering it; `xs` must not be
/// empty. The value a sort would put in the middle, found without sorting the rest.
pub fn median(xs: &mut [f64]) -> f64 {
    let mid = xs.len() / 2;
    *xs.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// The indices of `keys` in ascending order of key, equal keys by index: the order a stable
/// sort of the indices by key gives. Sorting (key, index) pairs in place is quicker than a
/// stable sort through the indices. Keys are compared as integers in `f64::total_cmp`'s order.
pub fn order_by(keys: impl Iterator<Item = f64>) -> Vec<usize> {
    let mut pairs: Vec<(i64, usize)> = keys.map(total_order_key).zip(0..).collect();
    pairs.sort_unstable();
    pairs.into_iter().map(|(_, i)| i).collect()
}

/// An integer that orders as `f64::total_cmp` orders `x` (the transform that method applies).
fn total_order_key(x: f64) -> i64 {
    let bits = x.to_bits() as i64;
    bits ^ (((bits >> 63) as u64) >> 1) as i64
}

/// An axis-aligned box stored by centre and size, the paper's object state (Section II.C.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bbox {
    /// Centre x.
    pub u: f64,
    /// Centre y.
    pub v: f64,
    /// Width.
    pub w: f64,
    /// Height.
    pub h: f64,
}

impl Bbox {
    /// From the MOTChallenge top-left form (x, y, w, h).
    pub fn from_tlwh(x: f64, y: f64, w: f64, h: f64) -> Self {
        Bbox { u: x + w / 2.0, v: y + h / 2.0, w, h }
    }

    /// To the MOTChallenge top-left form (x, y, w, h).
    pub fn to_tlwh(&self) -> [f64; 4] {
        [self.u - self.w / 2.0, self.v - self.h / 2.0, self.w, self.h]
    }

    /// The state vector.
    pub fn state(&self) -> State {
        State::new(self.u, self.v, self.w, self.h)
    }

    /// From a state vector.
    pub fn from_state(s: &State) -> Self {
        Bbox { u: s[0], v: s[1], w: s[2], h: s[3] }
    }

    /// Diagonal length; the adaptive neighbour range of eq. 29 and the unit of distance bounds.
    pub fn diagonal(&self) -> f64 {
        (self.w * self.w + self.h * self.h).sqrt()
    }

    /// True when every field is finite and the size is positive.
    pub fn is_valid(&self) -> bool {
        self.u.is_finite()
            && self.v.is_finite()
            && self.w.is_finite()
            && self.h.is_finite()
            && self.w > 0.0
            && self.h > 0.0
    }

    /// Area of the overlap of the two boxes; 0 when they do not overlap.
    pub fn intersection(&self, o: &Bbox) -> f64 {
        let ix = (self.u + self.w / 2.0).min(o.u + o.w / 2.0) - (self.u - self.w / 2.0).max(o.u - o.w / 2.0);
        let iy = (self.v + self.h / 2.0).min(o.v + o.h / 2.0) - (self.v - self.h / 2.0).max(o.v - o.h / 2.0);
        if ix <= 0.0 || iy <= 0.0 {
            0.0
        } else {
            ix * iy
        }
    }

    /// Intersection over union in [0, 1]; 0 for degenerate boxes.
    pub fn iou(&self, o: &Bbox) -> f64 {
        let inter = self.intersection(o);
        if inter <= 0.0 {
            return 0.0;
        }
        let union = self.w * self.h + o.w * o.h - inter;
        if union <= 0.0 {
            0.0
        } else {
            (inter / union).clamp(0.0, 1.0)
        }
    }

    /// Euclidean distance between the two state vectors (centre and size together), as |X_i - X_j|
    /// in eqs. 28 to 30.
    pub fn state_distance(&self, o: &Bbox) -> f64 {
        let (du, dv, dw, dh) = (self.u - o.u, self.v - o.v, self.w - o.w, self.h - o.h);
        (du * du + dv * dv + dw * dw + dh * dh).sqrt()
    }

    /// The paper's maximum allowed distance d_o between two boxes: the sum of their diagonals
    /// (Section IV: "inter-state motion is bounded by the sum of the diagonals").
    pub fn max_distance(&self, o: &Bbox) -> f64 {
        self.diagonal() + o.diagonal()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_by_is_a_stable_sort_in_total_order() {
        let keys = [3.5, -0.0, 0.0, -2.0, f64::NAN, 3.5, f64::NEG_INFINITY, -f64::NAN, 1e-310, -2.0, f64::INFINITY];
        let mut want: Vec<usize> = (0..keys.len()).collect();
        want.sort_by(|&a, &b| keys[a].total_cmp(&keys[b]));
        assert_eq!(order_by(keys.iter().copied()), want);
    }

    #[test]
    fn iou_identity_and_disjoint() {
        let a = Bbox::from_tlwh(0.0, 0.0, 10.0, 20.0);
        assert!((a.iou(&a) - 1.0).abs() < 1e-12);
        let b = Bbox::from_tlwh(10.0, 0.0, 10.0, 20.0);
        assert_eq!(a.iou(&b), 0.0);
        let c = Bbox::from_tlwh(5.0, 0.0, 10.0, 20.0);
        assert!((a.iou(&c) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!((a.intersection(&c), a.intersection(&b)), (100.0, 0.0));
    }

    #[test]
    fn tlwh_round_trip() {
        let a = Bbox::from_tlwh(3.0, 4.0, 5.0, 6.0);
        assert_eq!(a.to_tlwh(), [3.0, 4.0, 5.0, 6.0]);
        assert!(a.is_valid());
        assert!(!Bbox::from_tlwh(0.0, 0.0, 0.0, 1.0).is_valid());
    }
}
