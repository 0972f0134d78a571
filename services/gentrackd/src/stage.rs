//! The tracking stage: pairs each detection list with its frame, runs particle sampling and
//! PSO for the next list ahead of its detections, and steps the tracker.

use crate::books::Books;
use crate::ingest::{Held, Input, Pending};
use crate::validate::{bump, RateLimit};
use crate::{frame_view, DaemonConfig};
use anyhow::{anyhow, Result};
use gentrack::{FrameInput, Pool, Prepared, TrackOutput, Tracker};
use gentrack_wire as wire;
use std::collections::VecDeque;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// A tracked list, ready to publish.
pub(crate) struct Tracked {
    pub header: wire::DetectionListHeader,
    pub tracks: Vec<TrackOutput>,
    /// When its step ended.
    pub stepped: Instant,
    /// The stream its track ids belong to.
    pub epoch: u64,
}

/// How long shutdown goes on tracking the lists already received; the rest are counted as
/// `unfinished`. Well inside the 10 s a supervisor grants before it kills.
pub(crate) const SHUTDOWN_BUDGET: Duration = Duration::from_millis(500);

pub(crate) struct TrackStage<'a> {
    cfg: &'a DaemonConfig,
    tracker: Tracker,
    /// Workers for particle sampling and PSO, made once for the camera.
    fan: Pool,
    pending: VecDeque<Pending>,
    frames: VecDeque<Held<'a>>,
    /// Particle sampling and PSO for the next list, run ahead of its detections: right after a
    /// publish when no frames are expected, else as soon as the next frame is here.
    ahead: Option<Prepared>,
    /// The frame id the stage ahead is for, and whether it had that frame's image.
    ahead_for: Option<(u64, bool)>,
    ahead_ns: u64,
    last_tracked: Option<u64>,
    /// The current stream's epoch (CLOCK_REALTIME ns at its start).
    epoch: u64,
    /// When shutdown began.
    stopping_since: Option<Instant>,
    limit: RateLimit,
}

impl<'a> TrackStage<'a> {
    pub fn new(cfg: &'a DaemonConfig) -> Result<Self> {
        Ok(TrackStage {
            cfg,
            tracker: Tracker::new(cfg.params.clone(), cfg.seed).map_err(|e| anyhow!("{e}"))?,
            fan: Pool::new(cfg.threads.max(1)).map_err(|e| anyhow!("starting the worker threads: {e}"))?,
            pending: VecDeque::new(),
            frames: VecDeque::new(),
            ahead: None,
            ahead_for: None,
            ahead_ns: 0,
            last_tracked: None,
            epoch: wire::realtime_ns(),
            stopping_since: None,
            limit: RateLimit::new(Duration::from_secs(1)),
        })
    }

    /// Takes a list or a frame from the ingest stage.
    pub fn accept(&mut self, input: Input<'a>, books: &Mutex<Books>) {
        match input {
            Input::List(p) => {
                if p.restart {
                    // Frames of the old stream are of no use to the new one.
                    let id = p.header.frame_id;
                    self.frames.retain(|f| {
                        let fid = f.sample.user_header().frame_id;
                        fid >= id && fid < id + wire::FRAME_BUFFER as u64
                    });
                }
                // A full queue drops its oldest list: under a flood the newest lists are the
                // ones still worth tracking, and memory stays bounded.
                if self.pending.len() >= self.cfg.max_pending.max(1) {
                    self.pending.pop_front();
                    bump(&mut books.lock().expect("books").rej.queue_overflow, 1);
                    if let Some(n) = self.limit.hit("queue_overflow", Instant::now()) {
                        tracing::warn!(camera = %self.cfg.camera, events = n, max_pending = self.cfg.max_pending, "pending queue full: oldest list dropped");
                    }
                }
                self.pending.push_back(p);
            }
            Input::Frame(f) => {
                self.frames.push_back(f);
                // Over the buffer, set aside the oldest frame no waiting list wants. Frames
                // that waiting lists want stay (the borrow limit in ingest bounds them): a
                // stalled daemon receives lists and frames in one batch, and evicting the
                // oldest there took a frame from the list about to use it.
                if self.frames.len() > wire::FRAME_BUFFER {
                    let wanted = |f: &Held| {
                        let id = f.sample.user_header().frame_id;
                        self.pending.iter().any(|p| p.header.frame_id == id)
                    };
                    if let Some(k) = self.frames.iter().position(|f| !wanted(f)) {
                        self.frames.remove(k);
                        books.lock().expect("books").sum.frames_evicted += 1;
                    }
                }
            }
        }
    }

    /// No list is waiting.
    pub fn idle(&self) -> bool {
        self.pending.is_empty()
    }

    /// How much longer the oldest list may wait for its frame; None without a list.
    pub fn wait_left(&self) -> Option<Duration> {
        self.pending.front().map(|p| self.cfg.frame_wait.saturating_sub(p.received.elapsed()))
    }

    /// Tracks the oldest list if its frame is here or its wait is over (at `stop`, without
    /// waiting).
    pub fn next_ready(&mut self, stop: bool, books: &Mutex<Books>) -> Option<Tracked> {
        if stop && self.stopping_since.get_or_insert_with(Instant::now).elapsed() > SHUTDOWN_BUDGET {
            let left = std::mem::take(&mut self.pending).len() as u64;
            if left > 0 {
                bump(&mut books.lock().expect("books").rej.unfinished, left);
                tracing::warn!(camera = %self.cfg.camera, lists = left, "shutdown: lists left untracked after {SHUTDOWN_BUDGET:?}");
            }
            return None;
        }
        let p = self.pending.front()?;
        let want = p.header.frame_id;
        // Frames come in order, so once a later frame is here this one will not come.
        let settled = self.frames.iter().any(|f| f.sample.user_header().frame_id >= want);
        if !settled && p.received.elapsed() < self.cfg.frame_wait && !stop {
            return None;
        }
        let p = self.pending.pop_front().expect("front exists");
        if p.restart {
            self.tracker.reset();
            self.epoch = wire::realtime_ns().max(self.epoch + 1);
            tracing::warn!(camera = %self.cfg.camera, frame_id = want, "frame id went back: a new stream starts (tracker reset)");
        }
        let frame = self.frames.iter().find(|f| f.sample.user_header().frame_id == want);
        let image = frame.and_then(|f| frame_view(&f.sample));
        let missing = image.is_none() && !self.cfg.frame_wait.is_zero();
        let size = (p.header.image_width > 0 && p.header.image_height > 0)
            .then_some((p.header.image_width as f64, p.header.image_height as f64));
        let t0 = Instant::now();
        let queue_ns = t0.duration_since(p.received).as_nanos() as u64;
        let input = FrameInput { frame: want, detections: &p.detections, image, image_size: size };
        let used = self.ahead.as_ref().is_some_and(|a| self.tracker.fits(a, &input));
        let out = self.tracker.step_prepared(&input, self.ahead.take(), &self.fan);
        let stepped = Instant::now();
        self.ahead_for = None;
        self.last_tracked = Some(want);
        let step_ns = stepped.duration_since(t0).as_nanos() as u64;
        {
            let mut b = books.lock().expect("books");
            b.tracked(queue_ns, step_ns, step_ns + if used { self.ahead_ns } else { 0 });
            b.last_frame_id = want;
            b.epoch = self.epoch;
            b.sum.rejected += out.rejected as u64;
            b.sum.frames_missing += missing as u64;
        }
        // Frames at or before this list are of no further use.
        while self.frames.front().is_some_and(|f| f.sample.user_header().frame_id <= want) {
            self.frames.pop_front();
        }
        Some(Tracked { header: p.header, tracks: out.tracks, stepped, epoch: self.epoch })
    }

    /// While no list waits, runs the next list's first stage (its detections are still being
    /// made): once per list, and again when its frame arrives after a stage made without it.
    pub fn run_ahead(&mut self, books: &Mutex<Books>) {
        let (Some(last), true) = (self.last_tracked, self.pending.is_empty()) else { return };
        let next = last + 1;
        let frame = self.frames.iter().find(|f| f.sample.user_header().frame_id == next);
        let with_image = frame.is_some();
        let stale = self.ahead_for.is_none_or(|(id, had)| id != next || (with_image && !had));
        if !stale || !(with_image || self.cfg.frame_wait.is_zero()) {
            return;
        }
        let image = frame.and_then(|f| frame_view(&f.sample));
        let t0 = Instant::now();
        self.ahead = Some(self.tracker.prepare(next, image, &self.fan));
        self.ahead_ns = t0.elapsed().as_nanos() as u64;
        books.lock().expect("books").prepared(self.ahead_ns);
        self.ahead_for = Some((next, with_image));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Svc;
    use iceoryx2::prelude::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A camera's frame topic in this process: frames are real iceoryx2 samples.
    struct Topic {
        prefix: String,
        _node: Node<Svc>,
        publisher: iceoryx2::port::publisher::Publisher<Svc, [u8], wire::FrameHeader>,
        subscriber: iceoryx2::port::subscriber::Subscriber<Svc, [u8], wire::FrameHeader>,
    }

    impl Topic {
        fn new(tag: &str) -> Self {
            let prefix = format!("gtu{}{tag}_", std::process::id());
            let node = wire::create_node::<Svc>(&prefix).unwrap();
            let svc = wire::Services::<Svc>::open(&node, "cam").unwrap();
            let publisher = svc.frames.publisher_builder().initial_max_slice_len(16 * 16).create().unwrap();
            let subscriber = svc.frames.subscriber_builder().create().unwrap();
            Topic { prefix, _node: node, publisher, subscriber }
        }

        fn frame<'a>(&self, id: u64, count: &'a AtomicUsize) -> Input<'a> {
            let mut s = self.publisher.loan_slice_uninit(16 * 16).unwrap();
            *s.user_header_mut() = wire::FrameHeader {
                frame_id: id,
                capture_ns: 0,
                width: 16,
                height: 16,
                stride: 16,
                pixel_format: wire::WirePixelFormat::Gray8 as u32,
            };
            s.write_from_fn(|i| (i * 7 % 251) as u8).send().unwrap();
            Input::Frame(Held::new(self.subscriber.receive().unwrap().expect("sent"), count))
        }
    }

    impl Drop for Topic {
        fn drop(&mut self) {
            wire::remove_prefix_files(&self.prefix);
        }
    }

    fn list<'a>(id: u64) -> Input<'a> {
        let header = wire::DetectionListHeader { frame_id: id, capture_ns: 0, image_width: 16, image_height: 16 };
        Input::List(Pending { header, detections: Vec::new(), received: Instant::now(), restart: false })
    }

    /// Lists wait for their frames as long as a test could run.
    fn config() -> DaemonConfig {
        DaemonConfig { frame_wait: Duration::from_secs(600), ..DaemonConfig::new("cam") }
    }

    #[test]
    fn a_batch_of_lists_and_more_frames_than_the_buffer_pairs_up() {
        let topic = Topic::new("batch");
        let cfg = config();
        let (count, books) = (AtomicUsize::new(0), Mutex::new(Books::new(0, 0)));
        let mut stage = TrackStage::new(&cfg).unwrap();
        let n = wire::FRAME_BORROWS as u64 - 1;
        for id in 1..=n {
            stage.accept(list(id), &books);
        }
        for id in 1..=n {
            stage.accept(topic.frame(id, &count), &books);
        }
        for id in 1..=n {
            assert_eq!(stage.next_ready(false, &books).map(|t| t.header.frame_id), Some(id));
        }
        let b = books.lock().unwrap();
        assert_eq!((b.sum.frames_missing, b.sum.frames_evicted), (0, 0));
        assert_eq!(count.load(Ordering::Relaxed), 0, "every frame let go");
    }

    #[test]
    fn a_lost_frame_is_not_waited_for_once_a_later_one_is_here() {
        let topic = Topic::new("lost");
        let cfg = config();
        let (count, books) = (AtomicUsize::new(0), Mutex::new(Books::new(0, 0)));
        let mut stage = TrackStage::new(&cfg).unwrap();
        for id in 1..=3 {
            stage.accept(list(id), &books);
        }
        stage.accept(topic.frame(2, &count), &books);
        assert_eq!(stage.next_ready(false, &books).map(|t| t.header.frame_id), Some(1));
        assert_eq!(books.lock().unwrap().sum.frames_missing, 1);
        assert_eq!(stage.next_ready(false, &books).map(|t| t.header.frame_id), Some(2));
        assert_eq!(books.lock().unwrap().sum.frames_missing, 1);
        // Frame 3 may still come: list 3 waits for it.
        assert!(stage.next_ready(false, &books).is_none());
        stage.accept(topic.frame(3, &count), &books);
        assert_eq!(stage.next_ready(false, &books).map(|t| t.header.frame_id), Some(3));
        assert_eq!(books.lock().unwrap().sum.frames_missing, 1);
    }
}
