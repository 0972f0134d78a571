//! Which targets are near which: for each track, the others whose predicted centre lies
//! within its range (the social term's neighbours, and where appearance is needed).

use crate::fanout::{per_track_chunks, Fanout};
use crate::geometry::{order_by, Bbox, State};

/// For each track, the other tracks whose predicted centre lies within `scale` times its
/// diagonal (the adaptive range epsilon_nei of eq. 29), in ascending order, all in one list:
/// track `i`'s are `list[starts[i]..starts[i + 1]]`. Each track looks only at the centres
/// within its range in u (sorted once), and among many targets only at those within its range
/// in v too ([`Strips`]). The tracks are shared out through `fan`.
pub(crate) fn neighbour_lists<E: Fanout>(predicted: &[State], scale: f64, fan: &E) -> (Vec<usize>, Vec<usize>) {
    let n = predicted.len();
    let order = order_by(predicted.iter().map(|s| s[0]));
    let ranges: Vec<f64> = predicted.iter().map(|s| Bbox::from_state(s).diagonal() * scale).collect();
    let centres = order.iter().map(|&k| (predicted[k][0], predicted[k][1], k));
    let strips = Strips::new(centres.collect(), ranges.iter().copied().fold(0.0, f64::max));
    let parts = per_track_chunks(fan, n, |tracks| {
        let mut counts = Vec::with_capacity(tracks.len());
        let mut list = Vec::with_capacity(8 * tracks.len());
        for i in tracks {
            let r = ranges[i];
            let (ui, vi) = (predicted[i][0], predicted[i][1]);
            let start = list.len();
            // The distance is at least |du| and at least |dv|, so beyond r in either is out.
            strips.near(ui, vi, r, |&(u, v, j)| {
                let (du, dv) = (u - ui, v - vi);
                if j != i && dv.abs() <= r && (du * du + dv.powi(2)).sqrt() < r {
                    list.push(j);
                }
            });
            list[start..].sort_unstable();
            counts.push(list.len() - start);
        }
        (counts, list)
    });
    let mut starts = Vec::with_capacity(n + 1);
    starts.push(0);
    let mut list = Vec::with_capacity(parts.iter().map(|(_, l)| l.len()).sum());
    for (counts, part) in parts {
        for c in counts {
            starts.push(starts[starts.len() - 1] + c);
        }
        list.extend(part);
    }
    (starts, list)
}

/// Points (u, v, index) for finding those within a distance in u and in v of a place. From
/// [`STRIPS_FROM`] points they are cut into strips in u, each less than `width` wide and
/// sorted by v, so that a band of u meets two or three strips and in each only the points
/// within the range of v are read (a grid of 1000 targets: 8 % fewer instructions a step);
/// below that the points are sorted by u and the band is read whole, which is cheaper
/// (MOT17-04's 40 people in strips cost Super 3 % more).
struct Strips {
    /// The points: by u, or strip by strip, each strip by v.
    points: Vec<(f64, f64, usize)>,
    /// Each strip's points and their least and greatest u; empty when not cut into strips.
    strips: Vec<(std::ops::Range<usize>, f64, f64)>,
}

/// The number of points from which [`Strips`] cuts strips.
const STRIPS_FROM: usize = 200;

impl Strips {
    /// `points` sorted by u.
    fn new(mut points: Vec<(f64, f64, usize)>, width: f64) -> Self {
        let mut strips = Vec::new();
        if points.len() >= STRIPS_FROM {
            let mut b = 0;
            while b < points.len() {
                let limit = points[b].0 + width;
                let e = b + 1 + points[b + 1..].partition_point(|q| q.0 < limit);
                strips.push((b..e, points[b].0, points[e - 1].0));
                b = e;
            }
            for (range, _, _) in &strips {
                points[range.clone()].sort_unstable_by(|a, b| a.1.total_cmp(&b.1).then(a.2.cmp(&b.2)));
            }
        }
        Strips { points, strips }
    }

    /// Calls `f` for every point whose u lies within [ui - r, ui + r], in strips only for those
    /// whose v lies within [vi - r, vi + r] too (`f` checks v itself).
    fn near(&self, ui: f64, vi: f64, r: f64, mut f: impl FnMut(&(f64, f64, usize))) {
        if self.strips.is_empty() {
            let lo = self.points.partition_point(|q| q.0 < ui - r);
            for q in &self.points[lo..] {
                if q.0 - ui > r {
                    break;
                }
                f(q);
            }
            return;
        }
        let first = self.strips.partition_point(|s| s.2 < ui - r);
        for (range, _, _) in self.strips[first..].iter().take_while(|s| s.1 - ui <= r) {
            let strip = &self.points[range.clone()];
            let a = strip.partition_point(|q| q.1 - vi < -r);
            for q in &strip[a..] {
                if q.1 - vi > r {
                    break;
                }
                if q.0 >= ui - r && q.0 - ui <= r {
                    f(q);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fanout::{Sequential, Threads, CHUNK};
    use crate::rng::Stream;

    #[test]
    fn neighbour_lists_match_a_scan_of_every_pair() {
        // Boxes of many sizes, some on the same spot, some far apart in v only; more tracks
        // than one job takes, so the lists are put together from several; fewer and more
        // than `Strips` cuts into strips.
        let mut r = Stream::keyed(5, 0, 0, 0);
        for n in [STRIPS_FROM - 1, STRIPS_FROM + 3 * CHUNK] {
            let predicted: Vec<State> = (0..n)
                .map(|k| {
                    let (u, v) = if k % 7 == 0 { (50.0, 50.0) } else { (r.uniform() * 400.0, r.uniform() * 3000.0) };
                    State::new(u, v, 5.0 + r.uniform() * 60.0, 10.0 + r.uniform() * 120.0)
                })
                .collect();
            let (starts, list) = neighbour_lists(&predicted, 1.0, &Sequential);
            assert_eq!((starts.clone(), list.clone()), neighbour_lists(&predicted, 1.0, &Threads(2)));
            assert_eq!(starts.len(), predicted.len() + 1);
            for (i, a) in predicted.iter().enumerate() {
                let r = Bbox::from_state(a).diagonal();
                let want: Vec<usize> = (0..predicted.len())
                    .filter(|&j| {
                        j != i && ((predicted[j][0] - a[0]).powi(2) + (predicted[j][1] - a[1]).powi(2)).sqrt() < r
                    })
                    .collect();
                assert_eq!(&list[starts[i]..starts[i + 1]], &want[..], "{n} tracks, track {i}");
            }
            assert!(!list.is_empty());
        }
    }
}
