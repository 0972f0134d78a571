//! The first stage: receives detection lists and frames, checks them (see [`crate::validate`])
//! and hands each on, in arrival order, as an [`Input`].
//!
//! Every byte a peer wrote is suspect: a sample's element count is checked against what its
//! publisher could loan before its payload is touched (`gentrack_wire::checked`), and only one
//! detector feeds a camera at a time: the first to publish owns the stream until it
//! disconnects; lists and frames of another detector meanwhile are rejected and counted
//! (`foreign_detector`), since two interleaved streams would reset the tracker at every list.

use crate::books::Books;
use crate::validate::bump;
use crate::{validate, FrameSample, Svc};
use gentrack::Detection;
use gentrack_wire as wire;
use gentrack_wire::checked::{self, Bounds};
use iceoryx2::port::subscriber::Subscriber;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// A checked detection list.
pub(crate) struct Pending {
    pub header: wire::DetectionListHeader,
    pub detections: Vec<Detection>,
    /// When the daemon held it.
    pub received: Instant,
    /// The frame id went back: reset the tracker before this list.
    pub restart: bool,
}

/// A received frame, counted in the camera's borrowed frames until dropped: the subscriber may
/// borrow only [`wire::FRAME_BORROWS`] samples at once, wherever they are held.
pub(crate) struct Held<'a> {
    pub sample: FrameSample,
    count: &'a AtomicUsize,
}

impl<'a> Held<'a> {
    /// Counts `sample` in the camera's borrowed frames.
    pub fn new(sample: FrameSample, count: &'a AtomicUsize) -> Self {
        count.fetch_add(1, Ordering::Relaxed);
        Held { sample, count }
    }
}

impl Drop for Held<'_> {
    fn drop(&mut self) {
        self.count.fetch_sub(1, Ordering::Relaxed);
    }
}

/// What the ingest stage hands on.
pub(crate) enum Input<'a> {
    List(Pending),
    Frame(Held<'a>),
}

/// The subscribers of a camera and what checking its stream needs to remember.
pub(crate) struct Ingest<'a> {
    camera: &'a str,
    svc: &'a wire::Services<Svc>,
    max_detections: usize,
    det_bounds: Bounds,
    frame_bounds: Bounds,
    /// The detector that owns the stream: its detections publisher and its node.
    owner: Option<(u128, u128)>,
    pub det_sub: Subscriber<Svc, [wire::WireDetection], wire::DetectionListHeader>,
    pub frame_sub: Subscriber<Svc, [u8], wire::FrameHeader>,
    borrowed: &'a AtomicUsize,
    limit: validate::RateLimit,
    last_frame_id: Option<u64>,
    /// A detector has published since the daemon started or since it last disconnected.
    pub detector_seen: bool,
    last_arrival: Option<Instant>,
    period: Option<Duration>,
}

impl<'a> Ingest<'a> {
    pub fn new(
        svc: &'a wire::Services<Svc>,
        max_detections: usize,
        det_sub: Subscriber<Svc, [wire::WireDetection], wire::DetectionListHeader>,
        frame_sub: Subscriber<Svc, [u8], wire::FrameHeader>,
        borrowed: &'a AtomicUsize,
    ) -> Self {
        Ingest {
            camera: &svc.camera,
            svc,
            max_detections,
            det_bounds: Bounds::default(),
            frame_bounds: Bounds::default(),
            owner: None,
            det_sub,
            frame_sub,
            borrowed,
            limit: validate::RateLimit::new(Duration::from_secs(1)),
            last_frame_id: None,
            detector_seen: false,
            last_arrival: None,
            period: None,
        }
    }

    /// While lists arrive at a steady rate (the last within a second), when polling for the
    /// next one should start: `spin` before it is due. None when not polling.
    pub fn poll_from(&self, spin: Duration, now: Instant) -> Option<Instant> {
        match (self.last_arrival, self.period) {
            (Some(last), Some(per)) if !spin.is_zero() && now.duration_since(last) < Duration::from_secs(1) => {
                Some(last + per.saturating_sub(spin))
            }
            _ => None,
        }
    }

    /// True while no list and no frame waits in the subscribers.
    pub fn nothing_waiting(&self) -> bool {
        !self.det_sub.has_samples().unwrap_or(true) && !self.frame_sub.has_samples().unwrap_or(true)
    }

    /// Whether a list or frame from node `node` (publisher `publisher` for a list) may feed the
    /// stream: it belongs to the owning detector, or there is none (or the owner's publisher
    /// has left), and then a list makes its detector the owner.
    fn owns(&mut self, publisher: Option<u128>, node: u128) -> bool {
        if let Some((p, n)) = self.owner {
            if node == n {
                return true;
            }
            if checked::publisher_alive(&self.svc.detections, p) {
                return false;
            }
            // The owner left (or died): the next detector takes the stream over with its
            // first list.
            self.owner = None;
        }
        if let Some(p) = publisher {
            self.owner = Some((p, node));
        }
        true
    }

    fn foreign(&mut self, books: &Mutex<Books>, what: &'static str) {
        bump(&mut books.lock().expect("books").rej.foreign_detector, 1);
        if let Some(n) = self.limit.hit("foreign_detector", Instant::now()) {
            tracing::warn!(camera = %self.camera, events = n, "a second detector publishes {what} on this camera while the first is connected: rejected (one detector per camera)");
        }
    }

    fn bad_length(&mut self, books: &Mutex<Books>, topic: &'static str, p: checked::LengthProblem) {
        bump(&mut books.lock().expect("books").rej.bad_length, 1);
        if let Some(n) = self.limit.hit(topic, Instant::now()) {
            tracing::warn!(camera = %self.camera, topic, problem = ?p, events = n, "sample with more elements than its publisher could loan: dropped unread");
        }
    }

    /// Receives at most `budget` waiting detection lists, then the waiting frames the borrow
    /// limit allows (the small topic before the big one), and hands each on to `sink`.
    /// Returns true when lists may be left waiting (the budget ran out).
    pub fn receive(&mut self, books: &Mutex<Books>, budget: usize, sink: &mut dyn FnMut(Input<'a>)) -> bool {
        let mut taken = 0;
        let mut more = false;
        loop {
            if taken >= budget {
                more = true;
                break;
            }
            let s = match self.det_sub.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(e) => {
                    if let Some(n) = self.limit.hit("receive_detections", Instant::now()) {
                        tracing::warn!(camera = %self.camera, error = ?e, events = n, "receiving detections failed");
                    }
                    break;
                }
            };
            taken += 1;
            bump(&mut books.lock().expect("books").received, 1);
            let checked = match self.det_bounds.check(&self.svc.detections, &s) {
                Ok(c) => c,
                Err(p) => {
                    self.bad_length(books, "detections", p);
                    continue;
                }
            };
            if !self.owns(Some(s.origin().value()), checked.node) {
                self.foreign(books, "detection lists");
                continue;
            }
            let header = *s.user_header();
            let now = Instant::now();
            let ingest_ns = wire::monotonic_ns().saturating_sub(header.capture_ns);
            let mut b = books.lock().expect("books");
            b.ingest(ingest_ns);
            self.detector_seen = true;
            if let Some(last) = self.last_arrival {
                let gap = now.duration_since(last);
                if gap < Duration::from_millis(500) {
                    self.period = Some(self.period.map_or(gap, |p| (p * 7 + gap) / 8));
                }
            }
            self.last_arrival = Some(now);
            let restart = match validate::frame_order(self.last_frame_id, header.frame_id) {
                validate::FrameOrder::Next => false,
                validate::FrameOrder::Jump { missing } => {
                    bump(&mut b.rej.frame_gap, missing);
                    if let Some(n) = self.limit.hit("frame_gap", now) {
                        tracing::warn!(camera = %self.camera, frame_id = header.frame_id, missing, events = n, "frame ids skipped");
                    }
                    false
                }
                validate::FrameOrder::Duplicate => {
                    bump(&mut b.rej.duplicate_frame, 1);
                    if let Some(n) = self.limit.hit("duplicate_frame", now) {
                        tracing::warn!(camera = %self.camera, frame_id = header.frame_id, events = n, "repeated frame id: list rejected");
                    }
                    continue;
                }
                validate::FrameOrder::Restart => {
                    bump(&mut b.rej.stream_restart, 1);
                    true
                }
            };
            self.last_frame_id = Some(header.frame_id);
            let before = b.rej.detections();
            debug_assert_eq!(s.payload().len(), checked.len);
            let detections = validate::detections(s.payload(), &header, self.max_detections, &mut b.rej);
            if b.rej.detections() > before {
                if let Some(n) = self.limit.hit("detections", now) {
                    tracing::warn!(camera = %self.camera, frame_id = header.frame_id, events = n, counts = ?b.rej, "invalid detections rejected");
                }
            }
            drop(b);
            sink(Input::List(Pending { header, detections, received: now, restart }));
        }
        // Borrow one frame fewer than the subscriber may, so receiving never fails for it; the
        // rest wait in the subscriber's buffer until the tracking stage lets frames go.
        while self.borrowed.load(Ordering::Relaxed) < wire::FRAME_BORROWS - 1 {
            let f = match self.frame_sub.receive() {
                Ok(Some(f)) => f,
                Ok(None) => break,
                Err(e) => {
                    if let Some(n) = self.limit.hit("receive_frames", Instant::now()) {
                        tracing::warn!(camera = %self.camera, error = ?e, events = n, "receiving frames failed");
                    }
                    break;
                }
            };
            let checked = match self.frame_bounds.check(&self.svc.frames, &f) {
                Ok(c) => c,
                Err(p) => {
                    self.bad_length(books, "frames", p);
                    continue;
                }
            };
            if !self.owns(None, checked.node) {
                self.foreign(books, "frames");
                continue;
            }
            match validate::frame(f.user_header(), checked.len) {
                Ok(_) => {
                    sink(Input::Frame(Held::new(f, self.borrowed)));
                }
                Err(problem) => {
                    let mut b = books.lock().expect("books");
                    match problem {
                        validate::FrameProblem::UnknownPixelFormat => bump(&mut b.rej.unknown_pixel_format, 1),
                        validate::FrameProblem::BadSize => bump(&mut b.rej.bad_frame, 1),
                    }
                    if let Some(n) = self.limit.hit("frame", Instant::now()) {
                        tracing::warn!(camera = %self.camera, frame_id = f.user_header().frame_id, ?problem, events = n, "frame rejected");
                    }
                }
            }
        }
        more
    }
}

#[cfg(test)]
mod fuzz {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, TestRunner};

    /// Forged headers and element counts on real iceoryx2 samples: whatever a peer writes,
    /// ingest neither panics nor reads past a sample, every list is either handed on or
    /// counted, and a frame handed on can be read to its last pixel.
    #[test]
    fn forged_samples_on_real_services_never_crash_ingest() {
        let prefix = format!("gtu{}fz_", std::process::id());
        let node = wire::create_node::<Svc>(&prefix).unwrap();
        let svc = wire::Services::<Svc>::open(&node, "fz").unwrap();
        let dp = svc.detections.publisher_builder().initial_max_slice_len(16).create().unwrap();
        let fp = svc.frames.publisher_builder().initial_max_slice_len(4096).create().unwrap();
        let det_sub = svc.detections.subscriber_builder().create().unwrap();
        let frame_sub = svc.frames.subscriber_builder().create().unwrap();
        let borrowed = AtomicUsize::new(0);
        let ingest = std::cell::RefCell::new(Ingest::new(&svc, 8, det_sub, frame_sub, &borrowed));
        let books = Mutex::new(Books::new(0, 0));
        let mut runner = TestRunner::new(Config { cases: 256, ..Config::default() });
        let counts = prop_oneof![Just(None), (0u64..40).prop_map(Some), any::<u64>().prop_map(Some)];
        let sides = prop_oneof![0u32..80, Just(u32::MAX), Just(65535), any::<u32>()];
        let strategy = (
            counts.clone(),
            0usize..=4096,
            sides.clone(),
            sides.clone(),
            sides,
            0u32..5,
            counts,
            0usize..=16,
            any::<u64>(),
        );
        let result = runner.run(&strategy, |(fcount, flen, w, h, stride, fmt, dcount, dlen, id)| {
            let s = fp.loan_slice_uninit(flen).unwrap();
            let mut s = s.write_from_fn(|i| i as u8);
            *s.user_header_mut() =
                wire::FrameHeader { frame_id: id, capture_ns: 0, width: w, height: h, stride, pixel_format: fmt };
            if let Some(c) = fcount {
                checked::forge_element_count(&mut s, c);
            }
            s.send().unwrap();
            let s = dp.loan_slice_uninit(dlen).unwrap();
            let mut s = s.write_from_fn(|i| wire::WireDetection {
                x: i as f64,
                y: 1.0,
                w: 5.0,
                h: 5.0,
                score: 0.5,
                class_id: 0,
                _pad: 0,
            });
            *s.user_header_mut() =
                wire::DetectionListHeader { frame_id: id, capture_ns: 0, image_width: w, image_height: h };
            if let Some(c) = dcount {
                checked::forge_element_count(&mut s, c);
            }
            s.send().unwrap();
            let before = {
                let b = books.lock().unwrap();
                (b.received, b.rej)
            };
            let mut lists = 0u64;
            ingest.borrow_mut().receive(&books, 64, &mut |i| match i {
                Input::List(p) => {
                    assert!(p.detections.len() <= 8);
                    lists += 1;
                }
                Input::Frame(f) => {
                    assert!(f.sample.payload().len() <= 4096);
                    if let Some(v) = crate::frame_view(&f.sample) {
                        // A track born over the whole frame reads every corner of it.
                        let whole = gentrack::Bbox::from_tlwh(0.0, 0.0, v.width() as f64, v.height() as f64);
                        let mut out = Vec::new();
                        gentrack::appearance::hog(
                            &v,
                            &whole,
                            &gentrack::appearance::HogLayout { cells_x: 4, cells_y: 4, bins: 8, samples: 4 },
                            &mut out,
                        );
                    }
                }
            });
            let b = books.lock().unwrap();
            prop_assert_eq!(b.received, before.0 + 1);
            let forged_list = dcount.is_some_and(|c| c > 16) as u64;
            let forged_frame = fcount.is_some_and(|c| c > 4096) as u64;
            prop_assert_eq!(b.rej.bad_length - before.1.bad_length, forged_list + forged_frame);
            let duplicate = b.rej.duplicate_frame - before.1.duplicate_frame;
            prop_assert_eq!(lists + duplicate + forged_list, 1, "the list is handed on or counted");
            Ok(())
        });
        wire::remove_prefix_files(&prefix);
        result.unwrap();
    }
}
