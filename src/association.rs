//! Target-oriented cost matrix (eqs. 21, 30), gating, and Hungarian assignment split into
//! independent groups so that cost grows with group size, not with the whole scene.

use crate::geometry::{Bbox, State};
use pathfinding::kuhn_munkres::kuhn_munkres_min;
use pathfinding::matrix::Matrix;

/// Motion consistency cost of eq. 30 averaged over a target's particles:
/// (1/S) sum_s C_IoU(X^s, det) * C_d(X^s, det).
pub fn motion_cost(particles: &[State], det: &Bbox) -> f64 {
    let diagonals: Vec<f64> = particles.iter().map(|s| Bbox::from_state(s).diagonal()).collect();
    motion_cost_with(particles, &diagonals, det)
}

/// [`motion_cost`] with the particles' box diagonals given, as a track compares the same
/// particles with many detections (same values, fewer square roots).
pub fn motion_cost_with(particles: &[State], diagonals: &[f64], det: &Bbox) -> f64 {
    motion_cost_within(particles, diagonals, det, f64::INFINITY).unwrap_or(1.0)
}

/// [`motion_cost_with`] for a gate: `None` as soon as the mean must come out above `gate`.
/// Every term is at least 0 (up to rounding, hence the 1e-9 margin), so the partial sum only
/// grows; the cost of a pair that passes is computed in full, the same value to the bit.
pub fn motion_cost_within(particles: &[State], diagonals: &[f64], det: &Bbox, gate: f64) -> Option<f64> {
    if particles.is_empty() {
        return (1.0 <= gate).then_some(1.0);
    }
    let n = particles.len() as f64;
    let bound = (gate + 1e-9) * n;
    let det_diag = det.diagonal();
    let mut sum = 0.0;
    for (s, &diag) in particles.iter().zip(diagonals) {
        let b = Bbox::from_state(s);
        let c_iou = 1.0 - b.iou(det);
        let d_o = (diag + det_diag).max(1e-9);
        let c_d = b.state_distance(det).min(d_o) / d_o;
        sum += c_iou * c_d;
        if sum > bound {
            return None;
        }
    }
    let cost = sum / n;
    (cost <= gate).then_some(cost)
}

/// One admissible track-detection pair and its cost C_ij in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair {
    /// Track index.
    pub track: usize,
    /// Detection index.
    pub det: usize,
    /// C_ij of eq. 21.
    pub cost: f64,
    /// The motion part: mean C_m over the track's particles (eq. 30).
    pub motion: f64,
}

const SCALE: f64 = 1e6;
const FORBIDDEN: i64 = 1 << 40;

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Minimum-cost assignment over the admissible `pairs` (pairs not listed cannot match), where
/// leaving track `i` unmatched costs `unmatched[i]` (an unmatched detection costs nothing).
/// So a pair is made only when it is cheaper than leaving its track alone: maximising the
/// number of matches instead would swap identities to squeeze in one more pair.
/// Returns (track, detection) pairs sorted by track. Tracks and detections that share no
/// admissible pair are solved separately, each group by Kuhn-Munkres.
pub fn assign(unmatched: &[f64], n_dets: usize, pairs: &[Pair]) -> Vec<(usize, usize)> {
    let n_tracks = unmatched.len();
    // Union-find over tracks (0..n_tracks) and detections (n_tracks..).
    let mut parent: Vec<usize> = (0..n_tracks + n_dets).collect();
    for p in pairs {
        let a = find(&mut parent, p.track);
        let b = find(&mut parent, n_tracks + p.det);
        if a != b {
            parent[a.max(b)] = a.min(b);
        }
    }
    let mut group_of_pair: Vec<(usize, usize)> =
        pairs.iter().enumerate().map(|(k, p)| (find(&mut parent, p.track), k)).collect();
    group_of_pair.sort_unstable();
    let mut out = Vec::with_capacity(n_tracks.min(n_dets));
    let mut start = 0;
    while start < group_of_pair.len() {
        let root = group_of_pair[start].0;
        let mut end = start;
        while end < group_of_pair.len() && group_of_pair[end].0 == root {
            end += 1;
        }
        solve_group(pairs, &group_of_pair[start..end], unmatched, &mut out);
        start = end;
    }
    out.sort_unstable();
    out
}

/// Solves one group: `members` are (group, index into `pairs`).
fn solve_group(pairs: &[Pair], members: &[(usize, usize)], unmatched: &[f64], out: &mut Vec<(usize, usize)>) {
    if let [(_, k)] = members {
        let p = &pairs[*k];
        if p.cost < unmatched[p.track] {
            out.push((p.track, p.det));
        }
        return;
    }
    let group = || members.iter().map(|&(_, k)| &pairs[k]);
    let mut rows: Vec<usize> = group().map(|p| p.track).collect();
    rows.sort_unstable();
    rows.dedup();
    let mut cols: Vec<usize> = group().map(|p| p.det).collect();
    cols.sort_unstable();
    cols.dedup();
    let (r, c) = (rows.len(), cols.len());
    let mut m = Matrix::new(r, c + r, FORBIDDEN);
    for (i, &t) in rows.iter().enumerate() {
        m[(i, c + i)] = (unmatched[t].clamp(0.0, 1.0) * SCALE).round() as i64;
    }
    for p in group() {
        let i = rows.binary_search(&p.track).expect("row present");
        let j = cols.binary_search(&p.det).expect("col present");
        m[(i, j)] = (p.cost.clamp(0.0, 1.0) * SCALE).round() as i64;
    }
    let (_, assignment) = kuhn_munkres_min(&m);
    for (i, &j) in assignment.iter().enumerate() {
        if j < c && m[(i, j)] < m[(i, c + i)] {
            out.push((rows[i], cols[j]));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn total(pairs: &[Pair], un: &[f64], m: &[(usize, usize)]) -> f64 {
        let mut t: f64 = un.iter().sum();
        for (a, b) in m {
            let p = pairs.iter().find(|p| p.track == *a && p.det == *b).unwrap();
            t += p.cost - un[*a];
        }
        t
    }

    fn brute(un: &[f64], n_dets: usize, pairs: &[Pair]) -> f64 {
        fn rec(i: usize, un: &[f64], used: &mut Vec<bool>, pairs: &[Pair], acc: f64, best: &mut f64) {
            if i == un.len() {
                *best = best.min(acc);
                return;
            }
            rec(i + 1, un, used, pairs, acc + un[i], best);
            for p in pairs.iter().filter(|p| p.track == i) {
                if !used[p.det] {
                    used[p.det] = true;
                    rec(i + 1, un, used, pairs, acc + p.cost, best);
                    used[p.det] = false;
                }
            }
        }
        let mut best = f64::INFINITY;
        rec(0, un, &mut vec![false; n_dets], pairs, 0.0, &mut best);
        best
    }

    proptest! {
        #[test]
        fn matches_brute_force(n_tracks in 1usize..6, n_dets in 0usize..6, seed in any::<u64>()) {
            let mut r = crate::rng::Stream::keyed(seed, 0, 0, 0);
            let mut pairs = Vec::new();
            for t in 0..n_tracks {
                for d in 0..n_dets {
                    if r.uniform() < 0.6 {
                        pairs.push(Pair { track: t, det: d, cost: (r.uniform() * 1000.0).round() / 1000.0, motion: 0.0 });
                    }
                }
            }
            let un: Vec<f64> = (0..n_tracks).map(|_| 0.2 + (r.uniform() * 800.0).round() / 1000.0).collect();
            let m = assign(&un, n_dets, &pairs);
            // one-to-one
            let mut ds: Vec<usize> = m.iter().map(|x| x.1).collect();
            ds.sort_unstable(); ds.dedup();
            prop_assert_eq!(ds.len(), m.len());
            let got = total(&pairs, &un, &m);
            let want = brute(&un, n_dets, &pairs);
            prop_assert!((got - want).abs() < 1e-5, "got {} want {}", got, want);
        }

        #[test]
        fn iou_bounded_and_symmetric(a in (0.0f64..100.0, 0.0f64..100.0, 0.1f64..50.0, 0.1f64..50.0),
                                     b in (0.0f64..100.0, 0.0f64..100.0, 0.1f64..50.0, 0.1f64..50.0)) {
            let x = Bbox::from_tlwh(a.0, a.1, a.2, a.3);
            let y = Bbox::from_tlwh(b.0, b.1, b.2, b.3);
            let i = x.iou(&y);
            prop_assert!((0.0..=1.0).contains(&i));
            prop_assert!((i - y.iou(&x)).abs() < 1e-12);
            let c = motion_cost(&[x.state()], &y);
            prop_assert!((0.0..=1.0).contains(&c));
        }

        #[test]
        fn gated_cost_is_the_full_cost_or_above_the_gate(
            boxes in proptest::collection::vec((0.0f64..100.0, 0.0f64..100.0, 1.0f64..50.0, 1.0f64..50.0), 1..8),
            det in (0.0f64..100.0, 0.0f64..100.0, 1.0f64..50.0, 1.0f64..50.0),
            gate in 0.0f64..1.0,
        ) {
            let particles: Vec<State> = boxes.iter().map(|b| Bbox::from_tlwh(b.0, b.1, b.2, b.3).state()).collect();
            let diagonals: Vec<f64> = particles.iter().map(|s| Bbox::from_state(s).diagonal()).collect();
            let d = Bbox::from_tlwh(det.0, det.1, det.2, det.3);
            let full = motion_cost_with(&particles, &diagonals, &d);
            match motion_cost_within(&particles, &diagonals, &d, gate) {
                Some(c) => prop_assert!(c.to_bits() == full.to_bits() && c <= gate),
                None => prop_assert!(full > gate),
            }
        }
    }

    #[test]
    fn motion_cost_zero_on_identity() {
        let b = Bbox::from_tlwh(0.0, 0.0, 10.0, 10.0);
        assert_eq!(motion_cost(&[b.state()], &b), 0.0);
    }
}
