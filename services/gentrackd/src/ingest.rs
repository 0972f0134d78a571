//! The first stage: receives detection lists and frames, checks them (see [`crate::validate`])
//! and hands each on, in arrival order, as an [`Input`].

use crate::books::Books;
use crate::{validate, FrameSample, Svc};
use gentrack::Detection;
use gentrack_wire as wire;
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
    max_detections: usize,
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
        camera: &'a str,
        max_detections: usize,
        det_sub: Subscriber<Svc, [wire::WireDetection], wire::DetectionListHeader>,
        frame_sub: Subscriber<Svc, [u8], wire::FrameHeader>,
        borrowed: &'a AtomicUsize,
    ) -> Self {
        Ingest {
            camera,
            max_detections,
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

    /// Receives every waiting detection list, then every waiting frame (the small topic before
    /// the big one), and hands each on to `sink`.
    pub fn receive(&mut self, books: &Mutex<Books>, sink: &mut dyn FnMut(Input<'a>)) {
        loop {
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
                    b.rej.frame_gap += missing;
                    if let Some(n) = self.limit.hit("frame_gap", now) {
                        tracing::warn!(camera = %self.camera, frame_id = header.frame_id, missing, events = n, "frame ids skipped");
                    }
                    false
                }
                validate::FrameOrder::Duplicate => {
                    b.rej.duplicate_frame += 1;
                    if let Some(n) = self.limit.hit("duplicate_frame", now) {
                        tracing::warn!(camera = %self.camera, frame_id = header.frame_id, events = n, "repeated frame id: list rejected");
                    }
                    continue;
                }
                validate::FrameOrder::Restart => {
                    b.rej.stream_restart += 1;
                    true
                }
            };
            self.last_frame_id = Some(header.frame_id);
            let before = b.rej.detections();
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
            match validate::frame(f.user_header(), f.payload().len()) {
                Ok(_) => {
                    sink(Input::Frame(Held::new(f, self.borrowed)));
                }
                Err(problem) => {
                    let mut b = books.lock().expect("books");
                    match problem {
                        validate::FrameProblem::UnknownPixelFormat => b.rej.unknown_pixel_format += 1,
                        validate::FrameProblem::BadSize => b.rej.bad_frame += 1,
                    }
                    if let Some(n) = self.limit.hit("frame", Instant::now()) {
                        tracing::warn!(camera = %self.camera, frame_id = f.user_header().frame_id, ?problem, events = n, "frame rejected");
                    }
                }
            }
        }
    }
}
