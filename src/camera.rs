//! Camera motion: the global image motion from one frame to the next (a pan, a shake, a zoom),
//! estimated from the tracks' predictions and this frame's detections before association, and
//! applied to every track. A moving camera shifts every target at once; without this each
//! track's gate meets that shift alone, and a hidden target's track stays where the camera
//! left it.
//!
//! The model is a similarity without rotation: `u' = s u + du`, `v' = s v + dv`, sizes times
//! `s`. Estimation is a consensus, then a least-squares fit:
//! 1. every confident track (confirmed, matched last frame) pairs with the detections of a
//!    similar size near its prediction, and each pair votes for its displacement in a grid of
//!    cells of `TOLERANCE` median box widths; the cell (with its eight neighbours) voted for by
//!    the most tracks wins, so the targets' own motions, false detections and wrong pairs do
//!    not move the estimate;
//! 2. each track whose pair lies within `TOLERANCE` of its own box width of the winning
//!    displacement is an inlier; with at least `min_inliers` of them, the similarity is fitted
//!    to the inliers by least squares, twice, the second time without pairs more than
//!    `TOLERANCE` off the first fit.
//!
//! When at least half of the confident tracks have a detection within `DEADBAND` of their
//! prediction the camera is taken to be still and nothing more is done (the usual case, and
//! cheap); otherwise a fit that moves the inliers by less than `DEADBAND` is not applied
//! either. A smooth pan is mostly carried by the tracks' velocities already;
//! what this adds is a camera that jumps (a hand-held or vehicle camera, a bump): on MOT17
//! runs shaken that way HOTA 31.4 -> 46.3, with the real runs level (bench/README.md).
//!
//! With a frame, the tracker first moves everything by the shift read from the pixels
//! (`frame_shift`), and this estimate then fits what that leaves (a zoom, or no frame at all).
//! What both leave, a pan speeding up or slowing down by less than the deadband a frame,
//! [`Drift`] finds after association from how the tracks' predictions keep missing.

use crate::geometry::{median, Bbox, State};

/// A detection may vote for a track if its centre is within this many of the track's box
/// heights of the prediction: a camera moving that far in one frame blurs the image anyway.
pub const SEARCH: f64 = 1.5;
/// Agreement of a pair with the consensus, in box widths: pedestrians' own prediction errors
/// are a few tenths of a width, a wrong pair usually more.
pub const TOLERANCE: f64 = 0.25;
/// Sizes of a pair may differ by at most this ratio (a zoom changes them by a few per cent a
/// frame; another target nearby is often of another size).
pub const SIZE_RATIO: f64 = 1.5;
/// The scale a fit may report per frame; beyond it the fit is taken for noise.
pub const MAX_SCALE_STEP: f64 = 0.1;
/// A fit that moves the inliers by less than this many of their box widths (mean) is taken
/// for a still camera and not applied: on still cameras the targets' own prediction errors
/// agree this much now and then (a group walking together), and moving every track by them,
/// hidden ones included, cost MOT17-02 and TUD-Campus 1-3.5 HOTA; 0.05 still cost 0.4, 0.1
/// nothing measurable (bench/README.md). A shaking camera moves far more, but not always
/// a tenth of a width: the rendered barn's cows are twice as wide as tall (170 px), so its
/// shake (6-12 px a frame, median and 90th percentile) mostly stays within the band and,
/// without frames, shaken barns score 58 HOTA (scene seeds 520-523, Super, tracker seeds
/// 0-1; still barns 530-533: 82.7). A narrower band finds the shake (0.05 / 0.03: 74 / 79)
/// but moves still scenes by their targets' own errors (530-533, crowd and barn, without
/// and with frames: to -1.8 / -2.5); the shorter side as the unit (pedestrians unchanged)
/// gains shaken barns 12 but costs still ones 0.8, and a band of 0.03 where the mean
/// displacement also stands four standard errors out of the pairs' spread gains 2.6 and
/// costs still barns 0.14. With frames the shift is read from the pixels instead.
pub const DEADBAND: f64 = 0.1;

/// A similarity without rotation, from the previous frame's image to this one's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Warp {
    /// Scale about the image origin.
    pub s: f64,
    /// Translation after scaling, pixels.
    pub du: f64,
    /// Translation after scaling, pixels.
    pub dv: f64,
}

impl Warp {
    /// No motion.
    pub const IDENTITY: Warp = Warp { s: 1.0, du: 0.0, dv: 0.0 };

    /// A state (centre and size) moved into this frame's image.
    pub fn state(&self, x: &State) -> State {
        State::new(self.s * x[0] + self.du, self.s * x[1] + self.dv, self.s * x[2], self.s * x[3])
    }

    /// A velocity (per frame, of centre and size) in this frame's image: scaled.
    pub fn velocity(&self, v: &State) -> State {
        v * self.s
    }
}

/// Estimates the camera's motion from the predicted boxes of confident tracks to this frame's
/// detections; `None` when fewer than `min_inliers` tracks agree (too few targets to tell the
/// camera's motion from theirs).
pub fn estimate(predicted: &[Bbox], dets: &[Bbox], min_inliers: usize) -> Option<Warp> {
    estimate_ordered(predicted, dets, &crate::geometry::order_by(dets.iter().map(|d| d.u)), min_inliers)
}

/// [`estimate`] with the detections' indices in order of their centre u given (`by_u`, as
/// `geometry::order_by` makes it), for a caller that sorts them once for other work too.
pub fn estimate_ordered(predicted: &[Bbox], dets: &[Bbox], by_u: &[usize], min_inliers: usize) -> Option<Warp> {
    if min_inliers == 0 || predicted.len() < min_inliers || dets.len() < min_inliers {
        return None;
    }
    // The detections by x, so each track looks only at those within its reach (a slightly
    // wider window, then the exact test).
    let us: Vec<f64> = by_u.iter().map(|&k| dets[k].u).collect();
    let window = |p: &Bbox, reach: f64| {
        let slack = reach.abs() * 1e-6 + 1e-9;
        let lo = us.partition_point(|&u| u < p.u - reach - slack);
        let hi = us.partition_point(|&u| u <= p.u + reach + slack).max(lo);
        &by_u[lo..hi]
    };
    let similar = |a: f64, b: f64| a <= b * SIZE_RATIO && b <= a * SIZE_RATIO;
    let votes_for = |p: &Bbox, d: &Bbox| {
        let reach = SEARCH * p.h;
        (d.u - p.u).abs() < reach && (d.v - p.v).abs() < reach && similar(d.w, p.w) && similar(d.h, p.h)
    };
    let within_deadband = |p: &Bbox, d: &Bbox| {
        let (du, dv) = (d.u - p.u, d.v - p.v);
        du * du + dv * dv < (DEADBAND * p.w).powi(2)
    };
    // Most targets where they were predicted (a detection that may vote within the dead band
    // of the prediction): the camera has not moved. The usual case, told from the narrow
    // window of the dead band alone; the vote below would only confirm it at many times the
    // cost. Counted only until half are found still: that decides it.
    let still = predicted
        .iter()
        .filter(|p| window(p, DEADBAND * p.w).iter().any(|&k| votes_for(p, &dets[k]) && within_deadband(p, &dets[k])))
        .take(predicted.len().div_ceil(2))
        .count();
    if 2 * still >= predicted.len() {
        return None;
    }
    // 1. Candidate pairs (track, displacement), each track's in the detections' own order, so
    // they are the same, in the same order, as from a scan of every detection.
    let mut cands: Vec<(usize, f64, f64)> = Vec::with_capacity(4 * predicted.len());
    let mut hits: Vec<usize> = Vec::new();
    for (i, p) in predicted.iter().enumerate() {
        hits.clear();
        hits.extend(window(p, SEARCH * p.h).iter().copied().filter(|&k| votes_for(p, &dets[k])));
        hits.sort_unstable();
        cands.extend(hits.iter().map(|&k| (i, dets[k].u - p.u, dets[k].v - p.v)));
    }
    if cands.is_empty() {
        return None;
    }
    let mut widths: Vec<f64> = predicted.iter().map(|b| b.w).collect();
    let cell = (TOLERANCE * median(&mut widths)).max(1e-6);
    // Votes: one per track and cell, counted in sorted order (deterministic ties).
    let key = |du: f64, dv: f64| ((du / cell).floor() as i64, (dv / cell).floor() as i64);
    let mut votes: Vec<((i64, i64), usize)> = cands.iter().map(|&(i, du, dv)| (key(du, dv), i)).collect();
    votes.sort_unstable();
    votes.dedup();
    let mut cells: Vec<((i64, i64), usize)> = Vec::new();
    for (k, _) in &votes {
        match cells.last_mut() {
            Some((last, n)) if last == k => *n += 1,
            _ => cells.push((*k, 1)),
        }
    }
    let count = |k: (i64, i64)| cells.binary_search_by(|c| c.0.cmp(&k)).map_or(0, |at| cells[at].1);
    let support = |k: (i64, i64)| {
        (-1..=1).flat_map(|a| (-1..=1).map(move |b| (a, b))).map(|(a, b)| count((k.0 + a, k.1 + b))).sum::<usize>()
    };
    let (best, _) = cells.iter().map(|c| (c.0, support(c.0))).max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))?;
    // The consensus displacement: the mean of the pairs in the winning 3 x 3 cells.
    let near = |du: f64, dv: f64| {
        let k = key(du, dv);
        (k.0 - best.0).abs() <= 1 && (k.1 - best.1).abs() <= 1
    };
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
    for &(_, du, dv) in cands.iter().filter(|c| near(c.1, c.2)) {
        su += du;
        sv += dv;
        n += 1.0;
    }
    let (hu, hv) = (su / n, sv / n);
    // 2. Inliers: per track, its pair closest to the consensus, if within tolerance.
    let mut inliers: Vec<(Bbox, Bbox)> = Vec::new();
    let mut k = 0;
    while k < cands.len() {
        let i = cands[k].0;
        let mut best_pair: Option<(f64, f64, f64)> = None;
        while k < cands.len() && cands[k].0 == i {
            let (_, du, dv) = cands[k];
            let e = ((du - hu).powi(2) + (dv - hv).powi(2)).sqrt();
            if best_pair.map_or(true, |b| e < b.0) {
                best_pair = Some((e, du, dv));
            }
            k += 1;
        }
        let p = predicted[i];
        if let Some((_, du, dv)) = best_pair.filter(|b| b.0 <= TOLERANCE * p.w) {
            inliers.push((p, Bbox { u: p.u + du, v: p.v + dv, ..p }));
        }
    }
    if inliers.len() < min_inliers {
        return None;
    }
    let w = fit(&inliers);
    // Refit without the pairs the first fit leaves far off.
    let kept: Vec<(Bbox, Bbox)> = inliers
        .iter()
        .copied()
        .filter(|(p, d)| {
            let q = w.state(&p.state());
            ((q[0] - d.u).powi(2) + (q[1] - d.v).powi(2)).sqrt() <= TOLERANCE * p.w
        })
        .collect();
    if kept.len() < min_inliers {
        return None;
    }
    let w = fit(&kept);
    // A still camera: the fit moves the targets less than their own prediction errors do.
    let moved = kept
        .iter()
        .map(|(p, _)| {
            let q = w.state(&p.state());
            ((q[0] - p.u).powi(2) + (q[1] - p.v).powi(2)).sqrt() / p.w
        })
        .sum::<f64>()
        / kept.len() as f64;
    (moved >= DEADBAND).then_some(w)
}

/// Least-squares similarity from the pairs' centres: the scale from their spread about the
/// mean (1 when they are too close together to tell, and within `MAX_SCALE_STEP`), then the
/// translation that maps the mean onto the mean.
fn fit(pairs: &[(Bbox, Bbox)]) -> Warp {
    let n = pairs.len() as f64;
    let (pu, pv) = (pairs.iter().map(|p| p.0.u).sum::<f64>() / n, pairs.iter().map(|p| p.0.v).sum::<f64>() / n);
    let (du, dv) = (pairs.iter().map(|p| p.1.u).sum::<f64>() / n, pairs.iter().map(|p| p.1.v).sum::<f64>() / n);
    let (mut cross, mut spread, mut size) = (0.0, 0.0, 0.0);
    for (p, d) in pairs {
        let (au, av) = (p.u - pu, p.v - pv);
        cross += au * (d.u - du) + av * (d.v - dv);
        spread += au * au + av * av;
        size += p.w * p.w;
    }
    // Targets spread over less than a few box widths say nothing reliable about scale.
    let s = if spread > 4.0 * size { (cross / spread).clamp(1.0 - MAX_SCALE_STEP, 1.0 + MAX_SCALE_STEP) } else { 1.0 };
    Warp { s, du: du - s * pu, dv: dv - s * pv }
}

/// What the confident tracks' predictions keep missing in one direction, in one axis at a
/// time. A track's velocity is measured over `velocity.window` frames, so while a camera's pan
/// speeds up or slows down every prediction lags behind it alike, by a pixel or two a frame,
/// too little for [`estimate`]'s deadband; a hidden target's track then falls behind by that
/// much every frame (MOT17-02 panned a tenth of the width each way: weak boxes off by half a
/// width after ten frames hidden, a tenth with the pan undone; bench/README.md). Targets speed
/// up and slow down on their own, but rarely all one way for long: on every still-camera run
/// of the suite the median miss never stayed beyond [`DRIFT_SHARE`] for [`DRIFT_FRAMES`]
/// frames in a row (the smallest such pair: 0.01 for 5 frames did on six of the 14), on the
/// panned runs it did for most frames.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Drift {
    /// Per axis (u, v): the sign of the last frames' miss and for how many frames in a row.
    runs: [(i8, u32); 2],
}

/// A miss counts when the median is beyond this share of the median box width (u) or height (v).
pub const DRIFT_SHARE: f64 = 0.01;
/// Frames in a row the median miss must keep its direction before weak tracks follow it.
pub const DRIFT_FRAMES: u32 = 8;
/// A miss that counts is followed at once, persistent or not, when it stands this many
/// standard errors out of the confident tracks' own misses (see [`Miss::error`]): a camera
/// that jumps by less than [`DEADBAND`] moves every target alike, where the targets' own
/// errors scatter. `loso.py camera.miss_k 0 8 --moving --sims --rates` (a temporary value),
/// seeds 0-3: mean HOTA 53.64 -> 53.75, every held-out sequence level or better (MOT17-09
/// +0.22); over the same seeds shaken MOT17 runs +0.26, turned +0.39, zoomed +0.18, panned
/// +0.05, still runs within 0.02; rendered sims without frames pan / zoom / shake +0.12 /
/// +0.23 / +0.33 (scene seeds 530-533, tracker seeds 0-1), with frames level (a track the
/// frame places is not moved). 4 and 6 gain more at seed 0 (shaken +0.57 / +0.39) but each
/// lowered one still run below the seed-0 ratchet by 0.01-0.02.
pub const MISS_SE: f64 = 8.0;

/// One frame's miss of the confident tracks, per axis (u, v).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Miss {
    /// The median of detection minus prediction, pixels.
    pub median: [f64; 2],
    /// The median box width and height (where the miss counts; see `DRIFT_SHARE`).
    pub size: [f64; 2],
    /// The median's standard error: 1.4826 median absolute deviations over the square root
    /// of the number of tracks.
    pub error: [f64; 2],
}

impl Miss {
    /// The miss of `n` tracks from one buffer of their misses in u, in v, then their widths
    /// and heights (`4 n` values, reordered), with `least` the smallest width and height.
    pub fn of(buf: &mut [f64], least: [f64; 2]) -> Miss {
        let n = buf.len() / 4;
        let (misses, sizes) = buf.split_at_mut(2 * n);
        let (mu, mv) = misses.split_at_mut(n);
        let mid = [median(mu), median(mv)];
        // The median size only where it decides: a miss within the share of the smallest box
        // is within the share of the median one.
        let mut size = least;
        for (k, part) in sizes.chunks_exact_mut(n).enumerate() {
            if mid[k].abs() > DRIFT_SHARE * least[k] {
                size[k] = median(part);
            }
        }
        // The standard errors, from the misses' absolute deviations (in place: the misses are
        // not needed after).
        let mut error = [0.0; 2];
        for (k, part) in [mu, mv].into_iter().enumerate() {
            part.iter_mut().for_each(|x| *x = (*x - mid[k]).abs());
            error[k] = 1.4826 * median(part) / (n as f64).sqrt();
        }
        Miss { median: mid, size, error }
    }
}

impl Drift {
    /// Takes this frame's miss of the confident tracks, `None` with too few; returns the
    /// shift, per axis, that weak tracks follow: the miss where it has persisted or stands
    /// out of the tracks' own errors, else 0.
    pub fn observe(&mut self, miss: Option<Miss>) -> [f64; 2] {
        let mut out = [0.0; 2];
        for (k, run) in self.runs.iter_mut().enumerate() {
            let s: i8 = match miss {
                Some(m) if m.median[k] > DRIFT_SHARE * m.size[k] => 1,
                Some(m) if m.median[k] < -DRIFT_SHARE * m.size[k] => -1,
                _ => 0,
            };
            run.1 = if s != 0 && s == run.0 { run.1 + 1 } else { u32::from(s != 0) };
            run.0 = s;
            if let Some(m) =
                miss.filter(|m| run.1 >= DRIFT_FRAMES || (s != 0 && m.median[k].abs() > MISS_SE * m.error[k]))
            {
                out[k] = m.median[k];
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Vec<Bbox> {
        (0..12)
            .map(|k| Bbox { u: 100.0 + 150.0 * (k % 4) as f64, v: 200.0 + 200.0 * (k / 4) as f64, w: 40.0, h: 100.0 })
            .collect()
    }

    #[test]
    fn a_pan_is_found_despite_wrong_and_missing_detections() {
        let pred = grid();
        let mut dets: Vec<Bbox> = pred.iter().map(|b| Bbox { u: b.u + 23.0, v: b.v - 7.0, ..*b }).collect();
        dets.truncate(9); // three targets undetected
        dets.push(Bbox { u: 130.0, v: 190.0, w: 40.0, h: 100.0 }); // a false detection near one
        let w = estimate(&pred, &dets, 3).unwrap();
        assert!((w.s - 1.0).abs() < 1e-9 && (w.du - 23.0).abs() < 1e-9 && (w.dv + 7.0).abs() < 1e-9, "{w:?}");
    }

    #[test]
    fn a_miss_is_followed_where_it_persists_or_every_track_shares_it() {
        let size = [40.0, 100.0];
        // Targets' own turns: beyond the share, but changing direction every few frames.
        let miss = |u: f64, v: f64, error: f64| Some(Miss { median: [u, v], size, error: [error; 2] });
        let mut d = Drift::default();
        for k in 0..50 {
            let m = if (k / 5) % 2 == 0 { 0.6 } else { -0.6 };
            assert_eq!(d.observe(miss(m, 0.1, 0.2)), [0.0, 0.0]);
        }
        // A pan speeding up: the same miss frame after frame, followed from the run's length on.
        let mut d = Drift::default();
        for k in 1..=DRIFT_FRAMES + 2 {
            let want = if k >= DRIFT_FRAMES { 1.5 } else { 0.0 };
            assert_eq!(d.observe(miss(1.5, 0.05, 0.3)), [want, 0.0], "frame {k}");
        }
        // Too few confident tracks: the run starts again.
        assert_eq!(d.observe(None), [0.0, 0.0]);
        assert_eq!(d.observe(miss(1.5, 0.05, 0.3)), [0.0, 0.0]);
        // A jump every target shares: followed in the frame it happens, where it counts.
        let mut d = Drift::default();
        assert_eq!(d.observe(miss(-3.0, 0.05, 0.1)), [-3.0, 0.0]);
        assert_eq!(d.observe(miss(2.0, -1.2, 0.1)), [2.0, -1.2]);
    }

    #[test]
    fn a_zoom_is_found() {
        let pred = grid();
        let truth = Warp { s: 1.04, du: -12.0, dv: -9.0 };
        let dets: Vec<Bbox> = pred.iter().map(|b| Bbox::from_state(&truth.state(&b.state()))).collect();
        let w = estimate(&pred, &dets, 3).unwrap();
        assert!((w.s - truth.s).abs() < 1e-9 && (w.du - truth.du).abs() < 1e-6, "{w:?}");
    }

    #[test]
    fn too_few_tracks_or_no_agreement_give_nothing() {
        let pred = grid();
        assert_eq!(estimate(&pred[..2], &pred, 3), None);
        assert_eq!(estimate(&pred, &pred, 0), None);
        // Every detection far from every prediction.
        let far: Vec<Bbox> = pred.iter().map(|b| Bbox { u: b.u + 1000.0, ..*b }).collect();
        assert_eq!(estimate(&pred, &far, 3), None);
    }

    #[test]
    fn a_still_camera_or_a_small_shift_gives_nothing() {
        let pred = grid();
        assert_eq!(estimate(&pred, &pred, 3), None);
        let nudged: Vec<Bbox> = pred.iter().map(|b| Bbox { u: b.u + 0.05 * b.w, ..*b }).collect();
        assert_eq!(estimate(&pred, &nudged, 3), None, "within the dead band");
    }
}
