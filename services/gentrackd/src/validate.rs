//! Checks of what arrives on the wire. Nothing from a peer can crash the daemon: bad items are
//! dropped and counted by kind, bad frames are set aside (the list is tracked without them), and
//! frame-id anomalies follow a documented policy.
//!
//! Frame-id policy, per camera:
//! - the next id (last + 1): normal;
//! - a jump (> last + 1): accepted; the missing ids are counted as `frame_gap` (lists lost
//!   between detector and daemon, or skipped by the detector);
//! - a repeat (== last): the list is rejected (`duplicate_frame`);
//! - going back (< last): a restarted detector. The tracker is reset and a new stream starts
//!   (`stream_restart`), so ids and ages from the old stream do not leak into the new one;
//! - a jump of more than [`MAX_FRAME_JUMP`] ids: no detector loses that many lists and goes
//!   on, so it is taken for a new stream too (a restarted detector counting from elsewhere, or
//!   a forged id), not for billions of lost lists.
//!
//! Every counter here adds saturating: a peer's numbers must not wrap the books.

use gentrack::{Bbox, Detection};
use gentrack_wire as wire;

/// Rejection counters by kind, all since the daemon started: the wire type itself, so the
/// stats carry them as they are.
pub type Rejections = wire::RejectionCounts;

/// The largest jump in frame ids still counted as lost lists: about 9 hours at 30 fps.
pub const MAX_FRAME_JUMP: u64 = 1 << 20;

/// Adds `n` to a counter without wrapping.
pub fn bump(counter: &mut u64, n: u64) {
    *counter = counter.saturating_add(n);
}

/// Converts and checks one list's detections; rejected ones are counted in `r`.
pub fn detections(
    items: &[wire::WireDetection],
    header: &wire::DetectionListHeader,
    max: usize,
    r: &mut Rejections,
) -> Vec<Detection> {
    let mut out = Vec::with_capacity(items.len().min(max));
    let (iw, ih) = (header.image_width as f64, header.image_height as f64);
    for (k, d) in items.iter().enumerate() {
        if k >= max {
            bump(&mut r.too_many, (items.len() - max) as u64);
            break;
        }
        if ![d.x, d.y, d.w, d.h, d.score].iter().all(|v| v.is_finite()) {
            bump(&mut r.non_finite, 1);
        } else if d.w <= 0.0 || d.h <= 0.0 {
            bump(&mut r.bad_size, 1);
        } else if !(0.0..=1.0).contains(&d.score) {
            bump(&mut r.bad_score, 1);
        } else if iw > 0.0
            && ih > 0.0
            && (d.x + 2.0 * d.w < 0.0 || d.y + 2.0 * d.h < 0.0 || d.x - d.w > iw || d.y - d.h > ih)
        {
            bump(&mut r.out_of_image, 1);
        } else {
            out.push(Detection { bbox: Bbox::from_tlwh(d.x, d.y, d.w, d.h), score: d.score, class_id: d.class_id });
        }
    }
    out
}

/// What to do with a list, by its frame id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameOrder {
    /// Track it.
    Next,
    /// Track it; `missing` ids were skipped.
    Jump { missing: u64 },
    /// Reject it: same id as the previous list.
    Duplicate,
    /// Reset the tracker, then track it: the id went back.
    Restart,
}

/// Classifies `id` against the last accepted id (None before the first list).
pub fn frame_order(last: Option<u64>, id: u64) -> FrameOrder {
    match last {
        None => FrameOrder::Next,
        Some(l) if id == l => FrameOrder::Duplicate,
        Some(l) if id < l => FrameOrder::Restart,
        Some(l) => match id - l - 1 {
            0 => FrameOrder::Next,
            missing if missing <= MAX_FRAME_JUMP => FrameOrder::Jump { missing },
            _ => FrameOrder::Restart,
        },
    }
}

pub use wire::checked::{frame, FrameProblem, MAX_STRIDE_PAD};

/// At most one log line per kind per interval, with the count since the last line.
#[derive(Debug)]
pub struct RateLimit {
    interval: std::time::Duration,
    last: std::collections::HashMap<&'static str, (std::time::Instant, u64)>,
}

impl RateLimit {
    /// Limits to one line per `interval` per kind.
    pub fn new(interval: std::time::Duration) -> Self {
        RateLimit { interval, last: Default::default() }
    }

    /// Counts one event of `kind`; returns how many to report if a line is due now.
    pub fn hit(&mut self, kind: &'static str, now: std::time::Instant) -> Option<u64> {
        let e = self.last.entry(kind).or_insert((now - self.interval * 2, 0));
        e.1 += 1;
        if now.duration_since(e.0) >= self.interval {
            let n = e.1;
            *e = (now, 0);
            Some(n)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn d(x: f64, y: f64, w: f64, h: f64, s: f64) -> wire::WireDetection {
        wire::WireDetection { x, y, w, h, score: s, class_id: 1, _pad: 0 }
    }

    #[test]
    fn bad_detections_are_counted_by_kind() {
        let hd = wire::DetectionListHeader { frame_id: 1, capture_ns: 0, image_width: 100, image_height: 100 };
        let items = [
            d(f64::NAN, 0.0, 1.0, 1.0, 0.5),
            d(0.0, 0.0, 1.0, f64::INFINITY, 0.5),
            d(0.0, 0.0, 0.0, 1.0, 0.5),
            d(0.0, 0.0, 1.0, -2.0, 0.5),
            d(0.0, 0.0, 1.0, 1.0, 1.5),
            d(0.0, 0.0, 1.0, 1.0, -0.1),
            d(5000.0, 0.0, 10.0, 10.0, 0.5),
            d(10.0, 10.0, 10.0, 10.0, 0.5),
            d(95.0, 95.0, 10.0, 10.0, 0.5),
        ];
        let mut r = Rejections::default();
        let ok = detections(&items, &hd, 100, &mut r);
        assert_eq!(ok.len(), 2);
        assert_eq!((r.non_finite, r.bad_size, r.bad_score, r.out_of_image), (2, 2, 2, 1));
        let mut r = Rejections::default();
        assert_eq!(detections(&items[7..], &hd, 1, &mut r).len(), 1);
        assert_eq!(r.too_many, 1);
    }

    #[test]
    fn frame_order_policy() {
        assert_eq!(frame_order(None, 7), FrameOrder::Next);
        assert_eq!(frame_order(Some(7), 8), FrameOrder::Next);
        assert_eq!(frame_order(Some(7), 10), FrameOrder::Jump { missing: 2 });
        assert_eq!(frame_order(Some(7), 7), FrameOrder::Duplicate);
        assert_eq!(frame_order(Some(7), 1), FrameOrder::Restart);
        assert_eq!(frame_order(Some(u64::MAX), u64::MAX), FrameOrder::Duplicate);
        assert_eq!(frame_order(Some(7), 8 + MAX_FRAME_JUMP), FrameOrder::Jump { missing: MAX_FRAME_JUMP });
    }

    /// A frame-id jump to 2^40 once made `dropped` 9223372036854775690 for good: the jump is a
    /// new stream now, and no id can wrap a counter.
    #[test]
    fn counters_that_wrap() {
        assert_eq!(frame_order(Some(5), 1 << 40), FrameOrder::Restart);
        assert_eq!(frame_order(Some(0), u64::MAX), FrameOrder::Restart);
        let mut c = u64::MAX - 1;
        bump(&mut c, 5);
        assert_eq!(c, u64::MAX);
    }

    #[test]
    fn frames_are_checked_against_their_header() {
        let h = wire::FrameHeader { frame_id: 1, capture_ns: 0, width: 4, height: 2, stride: 12, pixel_format: 2 };
        assert_eq!(frame(&h, 24), Ok(wire::WirePixelFormat::Rgb8));
        assert_eq!(frame(&h, 23), Err(FrameProblem::BadSize));
        assert_eq!(frame(&wire::FrameHeader { stride: 11, ..h }, 100), Err(FrameProblem::BadSize));
        assert_eq!(frame(&wire::FrameHeader { width: 0, ..h }, 100), Err(FrameProblem::BadSize));
        assert_eq!(frame(&wire::FrameHeader { pixel_format: 9, ..h }, 100), Err(FrameProblem::UnknownPixelFormat));
        // Huge dimensions do not overflow, whatever length is claimed.
        for len in [100, usize::MAX] {
            assert_eq!(
                frame(&wire::FrameHeader { width: u32::MAX, height: u32::MAX, stride: u32::MAX, ..h }, len),
                Err(FrameProblem::BadSize)
            );
            assert_eq!(
                frame(&wire::FrameHeader { width: 65535, height: 65535, stride: 65535, pixel_format: 1, ..h }, len),
                Err(FrameProblem::BadSize)
            );
        }
        assert_eq!(frame(&wire::FrameHeader { stride: 12 + 4097, ..h }, usize::MAX), Err(FrameProblem::BadSize));
    }

    #[test]
    fn rate_limit_reports_counts() {
        let mut rl = RateLimit::new(std::time::Duration::from_secs(1));
        let t = std::time::Instant::now();
        assert_eq!(rl.hit("a", t), Some(1));
        assert_eq!(rl.hit("a", t), None);
        assert_eq!(rl.hit("a", t), None);
        assert_eq!(rl.hit("a", t + std::time::Duration::from_secs(2)), Some(3));
        assert_eq!(rl.hit("b", t), Some(1));
    }
}

#[cfg(test)]
mod fuzz {
    use super::*;
    use proptest::prelude::*;

    fn float() -> impl Strategy<Value = f64> {
        prop_oneof![6 => -1e4f64..1e4, 1 => Just(f64::NAN), 1 => Just(f64::INFINITY), 1 => Just(f64::NEG_INFINITY), 1 => Just(1e308)]
    }

    proptest! {
        /// Whatever a peer sends, validation neither panics nor lets a bad item through, and
        /// every item is either accepted or counted.
        #[test]
        fn wire_validation_accounts_for_every_item(
            items in prop::collection::vec((float(), float(), float(), float(), float(), any::<i32>()), 0..40),
            max in 1usize..50, iw in 0u32..4000, ih in 0u32..4000,
            fw in any::<u32>(), fh in any::<u32>(), stride in any::<u32>(), fmt in any::<u32>(), len in 0usize..100_000,
            last in proptest::option::of(any::<u64>()), id in any::<u64>(),
        ) {
            let items: Vec<wire::WireDetection> = items.into_iter().map(|(x, y, w, h, score, class_id)| wire::WireDetection { x, y, w, h, score, class_id, _pad: 0 }).collect();
            let hd = wire::DetectionListHeader { frame_id: 1, capture_ns: 0, image_width: iw, image_height: ih };
            let mut r = Rejections::default();
            let ok = detections(&items, &hd, max, &mut r);
            prop_assert_eq!(ok.len() as u64 + r.detections(), items.len() as u64);
            for d in &ok {
                prop_assert!(d.bbox.is_valid() && (0.0..=1.0).contains(&d.score));
            }
            let _ = frame(&wire::FrameHeader { frame_id: 0, capture_ns: 0, width: fw, height: fh, stride, pixel_format: fmt }, len);
            let _ = frame_order(last, id);
        }

        /// Arbitrary configuration text is refused or accepted, never a panic.
        #[test]
        fn config_parser_never_panics(t in "[\\[\\]a-z_=\"0-9. \n{},]{0,200}") {
            let _ = crate::config::parse(&t, None);
        }
    }
}
