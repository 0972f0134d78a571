//! Boxes at the image border. A detector sees only what is in view, so its box of a target
//! partly out of the image ends at the border (MOT17's public detections all lie within the
//! image), while the target, and the ground truth, go on past it. Two consequences for what
//! the tracker reports: a box carried more than half out of the image stands for a target
//! that has left ([`in_view`]), and a box cut by the border is shown at the target's size
//! from before the cut ([`complete`]).

use crate::geometry::{Bbox, State};

/// A box edge within this many pixels of the image's edge touches it: MOT coordinates are
/// 1-based and the public detections end at 1 and at the width plus 2.
pub const TOUCH: f64 = 2.0;

/// True when at least half of the box `x` lies inside a `w` x `h` image: only then can its
/// pixels vouch for a target, and only then is a weak track reported.
///
/// For appearance: beyond the border the HoG is taken from the clamped edge columns, which
/// look like the template of a target that left (on fresh sims with frames, tracks of people
/// who had walked out were recovered, eq. 25, there for 40 frames). Half is the natural line;
/// a quarter and three quarters track within 0.04 HOTA of it, the whole box in view costs
/// 0.5-1.5 (barn cows stand at the border).
///
/// For reports: a weak box more than half out was carried there by a velocity measured on
/// shrinking, cut boxes; on MOT17 three in four weak boxes that crossed the border matched no
/// ground truth (half of all weak boxes on MOT17-05, a walking camera).
pub fn in_view(x: &State, (w, h): (f64, f64)) -> bool {
    let b = Bbox::from_state(x);
    b.intersection(&Bbox { u: w / 2.0, v: h / 2.0, w, h }) >= 0.5 * b.w * b.h
}

/// Which borders of a `w` x `h` image the box touches: (left, right, top, bottom).
fn touches(b: &Bbox, (w, h): (f64, f64)) -> [bool; 4] {
    [b.u - b.w / 2.0 <= TOUCH, b.u + b.w / 2.0 >= w - TOUCH, b.v - b.h / 2.0 <= TOUCH, b.v + b.h / 2.0 >= h - TOUCH]
}

/// Keeps in `extent` the width of `det` if it touches neither side border and its height if
/// it touches neither the top nor the bottom: the target's size where the border did not cut
/// it.
pub fn note(extent: &mut [f64; 2], det: &Bbox, size: (f64, f64)) {
    let [l, r, t, b] = touches(det, size);
    if !(l || r) {
        extent[0] = det.w;
    }
    if !(t || b) {
        extent[1] = det.h;
    }
}

/// The box `b` with a side the border cut restored: touching one side border (or the top or
/// the bottom) and narrower (lower) than the target's `extent` from before the cut, it keeps
/// its inner edge and takes the extent's width (height), reaching past the border as the
/// target does. A box touching both sides is left as it is.
pub fn complete(b: &Bbox, extent: [f64; 2], size: (f64, f64)) -> Bbox {
    let [l, r, t, bo] = touches(b, size);
    let (u, w) = restore(b.u, b.w, l, r, extent[0]);
    let (v, h) = restore(b.v, b.h, t, bo, extent[1]);
    Bbox { u, v, w, h }
}

/// One axis of [`complete`]: the centre and length of a box whose low or high end (`low`,
/// `high`) touches the border, grown to `extent` about its inner end.
fn restore(centre: f64, len: f64, low: bool, high: bool, extent: f64) -> (f64, f64) {
    if low == high || extent <= len {
        return (centre, len);
    }
    if low {
        (centre + len / 2.0 - extent / 2.0, extent)
    } else {
        (centre - len / 2.0 + extent / 2.0, extent)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_cut_by_the_border_takes_its_size_from_before_the_cut() {
        let size = (200.0, 100.0);
        let mut extent = [0.0; 2];
        note(&mut extent, &Bbox::from_tlwh(150.0, 20.0, 30.0, 60.0), size);
        assert_eq!(extent, [30.0, 60.0]);
        // Walking out on the right: 18 px of it left in view, the detection cut at the border.
        let cut = Bbox::from_tlwh(182.0, 20.0, 18.0, 60.0);
        note(&mut extent, &cut, size);
        assert_eq!(extent, [30.0, 60.0], "a cut box does not change the width");
        let shown = complete(&cut, extent, size);
        assert_eq!(shown.to_tlwh(), [182.0, 20.0, 30.0, 60.0]);
        // On the left the inner edge is the right one.
        let left = complete(&Bbox::from_tlwh(1.0, 20.0, 10.0, 60.0), extent, size);
        assert_eq!(left.to_tlwh(), [-19.0, 20.0, 30.0, 60.0]);
        // Clear of the border, or wider than the extent, or across the whole image: unchanged.
        for b in [Bbox::from_tlwh(50.0, 20.0, 10.0, 60.0), Bbox::from_tlwh(0.0, 20.0, 40.0, 60.0)] {
            assert_eq!(complete(&b, extent, size), b);
        }
        assert_eq!(complete(&Bbox::from_tlwh(0.0, 20.0, 200.0, 60.0), [300.0, 60.0], size).w, 200.0);
        // Nothing seen uncut: nothing to restore.
        assert_eq!(complete(&cut, [0.0; 2], size), cut);
    }

    #[test]
    fn half_the_box_in_view_is_the_line() {
        let size = (100.0, 100.0);
        assert!(in_view(&State::new(100.0, 50.0, 20.0, 20.0), size));
        assert!(!in_view(&State::new(101.0, 50.0, 20.0, 20.0), size));
        assert!(in_view(&State::new(50.0, 50.0, 20.0, 20.0), size));
    }
}
