//! gentrackd: tracks one camera's detection lists (and frames, when they come) arriving over
//! iceoryx2 and publishes track lists and periodic latency statistics.
//!
//! [`run`] is the whole daemon; `main` only parses flags and installs logging, so tests boot the
//! same `run` in-process beside real peer processes.

mod books;
pub mod config;
mod hlog;
mod ingest;
mod publish;
mod stage;
pub mod validate;

use anyhow::{anyhow, Context, Result};
use books::Books;
use gentrack::{ImageView, Params, Variant};
use gentrack_wire as wire;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::PortFactory as _;
use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSetGuard, WaitSetRunResult};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The default of [`DaemonConfig::spin`]: off. On this project's 2-core VM polling lowered the
/// median capture-to-publish latency (155 -> 90 us) but made p99 worse and unstable (369-478 us
/// without, 440-1674 us with 1000 us of polling), as the hypervisor takes a polling vCPU away
/// (bench/README.md). On a machine with a core to spare it may be worth turning on.
pub const DEFAULT_SPIN: Duration = Duration::ZERO;

/// What one daemon serves.
#[derive(Debug, Clone)]
pub struct DaemonConfig {
    /// Camera name: the `<camera>` of every service name.
    pub camera: String,
    /// iceoryx2 global prefix.
    pub iox_prefix: String,
    /// Tracker variant.
    pub variant: Variant,
    /// Tracker seed.
    pub seed: u64,
    /// Tracker parameters (defaults of `variant` unless configured).
    pub params: Params,
    /// Worker threads for per-target particle sampling and PSO.
    pub threads: usize,
    /// Wait for a frame with the same id as a detection list, at most this long; zero tracks
    /// on detections alone without waiting.
    pub frame_wait: Duration,
    /// How often a stats snapshot is published and logged.
    pub stats_interval: Duration,
    /// Most detections a list may carry; the rest are rejected and counted.
    pub max_detections: usize,
    /// While lists arrive at a steady rate, poll for the next one from this long before it is
    /// due (and at most this long after) instead of sleeping: waking a sleeping thread costs
    /// this machine 80-100 us at the median and far more at p99. Costs a core for about
    /// 2 x spin + 1 ms per list while a stream flows (epoll's millisecond grain), nothing when
    /// idle. [`run_all`] turns it off when more cameras poll than half the cores.
    pub spin: Duration,
    /// Where to write the HdrHistogram interval log of every stage's latency: one interval
    /// per [`histogram_interval`](Self::histogram_interval) as the daemon runs and the rest at
    /// shutdown. Each start moves earlier logs aside (`<file>.1` ... `<file>.9`).
    pub histogram_log: Option<std::path::PathBuf>,
    /// How long one interval of the histogram log covers. A minute keeps a month's log of a
    /// camera to about a hundred megabytes and loses at most a minute if the daemon is killed
    /// outright.
    pub histogram_interval: Duration,
    /// Run the camera's stages on their own threads joined by crossbeam channels (ingest ->
    /// tracking -> publish) instead of one after the other on the camera's thread. Off by
    /// default: on this project's 2-core VM each hand-over adds a thread wake-up to the
    /// latency path and nothing overlaps that was not already overlapped (bench/README.md).
    pub pipeline: bool,
    /// Most detection lists held waiting to be tracked; past it the oldest is dropped and
    /// counted (`queue_overflow`). 64 is two seconds at 30 fps: far more than a list waits for
    /// its frame, few enough that a flood costs a bounded few megabytes and each turn of the
    /// serving loop (stats, cleanup, the shutdown flag) stays well under a second.
    pub max_pending: usize,
}

/// Why a configuration is refused, whichever source it came from (flags, environment, TOML).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A name that cannot become iceoryx2 files or services.
    #[error(transparent)]
    Name(#[from] wire::WireError),
    /// A value outside its documented bounds.
    #[error("camera {camera:?}: {key} = {value} is not in {bounds}")]
    OutOfBounds { camera: String, key: &'static str, value: String, bounds: &'static str },
    /// Settings that cannot go together.
    #[error("camera {camera:?}: {message}")]
    Conflict { camera: String, message: &'static str },
    /// Two cameras whose names differ only by case would share files on case-insensitive
    /// tools and confuse every reader; refused.
    #[error("cameras {a:?} and {b:?} differ only by case")]
    SameName { a: String, b: String },
    /// The file could not be read or parsed.
    #[error("{path}: {message}")]
    File { path: String, message: String },
    /// A key of the file is wrong.
    #[error("{0}")]
    Invalid(String),
}

impl DaemonConfig {
    /// Embedded defaults for `camera`.
    pub fn new(camera: &str) -> Self {
        DaemonConfig {
            camera: camera.to_string(),
            iox_prefix: wire::prefix_from(None),
            variant: Variant::Super,
            seed: 0,
            params: Params::for_variant(Variant::Super),
            threads: 1,
            frame_wait: Duration::ZERO,
            stats_interval: Duration::from_secs(1),
            histogram_log: None,
            histogram_interval: Duration::from_secs(60),
            max_detections: wire::MAX_DETECTIONS,
            spin: DEFAULT_SPIN,
            pipeline: false,
            max_pending: 64,
        }
    }

    /// Checks every value against its bounds: the one check of flags, environment and TOML.
    pub fn validate(&self) -> Result<(), ConfigError> {
        wire::check_camera(&self.camera)?;
        wire::check_prefix(&self.iox_prefix)?;
        let out = |key, value: String, bounds| {
            Err(ConfigError::OutOfBounds { camera: self.camera.clone(), key, value, bounds })
        };
        if !(1..=64).contains(&self.threads) {
            return out("threads", self.threads.to_string(), "1..=64");
        }
        if self.frame_wait > Duration::from_secs(10) {
            return out("frame_wait_ms", self.frame_wait.as_millis().to_string(), "0..=10000");
        }
        if self.spin > Duration::from_millis(20) {
            return out("spin_us", self.spin.as_micros().to_string(), "0..=20000");
        }
        if !(1..=wire::MAX_DETECTIONS).contains(&self.max_detections) {
            return out("max_detections", self.max_detections.to_string(), "1..=1024");
        }
        if !(1..=4096).contains(&self.max_pending) {
            return out("max_pending", self.max_pending.to_string(), "1..=4096");
        }
        if self.stats_interval < Duration::from_millis(10) || self.stats_interval > Duration::from_secs(60) {
            return out("stats_interval_ms", self.stats_interval.as_millis().to_string(), "10..=60000");
        }
        if self.histogram_interval < Duration::from_secs(1) || self.histogram_interval > Duration::from_secs(86_400) {
            return out("histogram_interval_s", self.histogram_interval.as_secs_f64().to_string(), "1..=86400");
        }
        if self.pipeline && !self.spin.is_zero() {
            return Err(ConfigError::Conflict {
                camera: self.camera.clone(),
                message: "spin_us polls on the camera's one thread: it cannot be set with pipeline = true",
            });
        }
        self.params.validate().map_err(|e| ConfigError::Invalid(format!("camera {:?}: params: {e}", self.camera)))
    }
}

/// Checks a set of cameras: each valid, and no two names the same but for case.
pub fn validate_all(cfgs: &[DaemonConfig]) -> Result<(), ConfigError> {
    for (k, c) in cfgs.iter().enumerate() {
        c.validate()?;
        if let Some(o) = cfgs[..k].iter().find(|o| o.camera.eq_ignore_ascii_case(&c.camera)) {
            return Err(ConfigError::SameName { a: o.camera.clone(), b: c.camera.clone() });
        }
    }
    Ok(())
}

/// Totals at exit.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunSummary {
    /// Detection lists taken off the wire.
    pub received: u64,
    /// Detection lists tracked.
    pub frames: u64,
    /// Track lists published.
    pub published: u64,
    /// Detections rejected as invalid.
    pub rejected: u64,
    /// Lists tracked without their frame.
    pub frames_missing: u64,
    /// Rejections by kind.
    pub rejections: validate::Rejections,
    /// Dead peer nodes whose resources were cleaned up.
    pub dead_nodes_cleaned: u64,
    /// Frames set aside unused because newer ones arrived before their detection lists.
    pub frames_evicted: u64,
    /// Capture-to-publish latency over the whole run.
    pub end_to_end: LatencyTotals,
    /// Capture to the daemon holding the list (the ingest stage) over the whole run.
    pub ingest: LatencyTotals,
    /// The daemon holding the list to its step starting: the wait for its frame, and with
    /// [`DaemonConfig::pipeline`] the hand-over to the tracking thread.
    pub queue: LatencyTotals,
    /// The tracker's step inside the daemon over the whole run, from the detections to the
    /// tracks (the stage prepared ahead excluded): at the camera's frame rate rather than back
    /// to back, so with the caches as a real stream leaves them.
    pub step: LatencyTotals,
    /// The stage run ahead of each list (particle sampling and PSO, see
    /// `gentrack::Tracker::prepare`), off the latency path.
    pub prepare: LatencyTotals,
    /// The whole tracker step per list inside the daemon: the stage run ahead plus the rest.
    pub full_step: LatencyTotals,
    /// The step's end to the track list sent (with [`DaemonConfig::pipeline`], the hand-over
    /// to the publish thread included).
    pub publish: LatencyTotals,
}

/// Whole-run latency percentiles in microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LatencyTotals {
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

/// The daemon's iceoryx2 service kind: ports and samples that may be handed between the stage
/// threads of [`DaemonConfig::pipeline`]. Peers use plain `ipc::Service`; both share the same
/// shared memory.
pub(crate) type Svc = ipc_threadsafe::Service;

type FrameSample = iceoryx2::sample::Sample<Svc, [u8], wire::FrameHeader>;

/// The tracker's view of a received frame (validated on receipt, so only a bad pixel format or
/// size could still refuse it).
fn frame_view(f: &FrameSample) -> Option<ImageView<'_>> {
    let h = f.user_header();
    let fmt = wire::WirePixelFormat::from_u32(h.pixel_format)?;
    ImageView::new(f.payload(), h.width as usize, h.height as usize, h.stride as usize, fmt.to_core()).ok()
}

/// The resolution of the WaitSet's timeout (epoll's, in milliseconds, rounded up).
const EPOLL_GRAIN: Duration = Duration::from_millis(1);

/// The camera's WaitSet and the two input listeners attached to it. Housekeeping goes by the
/// clock (the serving loops bound their waits by when it is due), not by a timer on the WaitSet.
struct Wake<'w, 'a> {
    waitset: &'w WaitSet<Svc>,
    det: (&'a Listener<Svc>, WaitSetGuard<'w, 'a, Svc>),
    frame: (&'a Listener<Svc>, WaitSetGuard<'w, 'a, Svc>),
}

impl Wake<'_, '_> {
    /// Sleeps until an input arrives, or `timeout`; drains the input events. On SIGINT /
    /// SIGTERM sets `shutdown`.
    fn wait(&self, timeout: Duration, shutdown: &AtomicBool) -> Result<()> {
        let r = self
            .waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&self.det.1) {
                        let _ = self.det.0.try_wait(|_| {});
                    } else if id.has_event_from(&self.frame.1) {
                        let _ = self.frame.0.try_wait(|_| {});
                    }
                    CallbackProgression::Continue
                },
                timeout,
            )
            .context("waitset")?;
        if matches!(r, WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt) {
            tracing::info!("termination requested");
            shutdown.store(true, Ordering::Relaxed);
        }
        Ok(())
    }

    /// Drains input events that came while polling instead of sleeping.
    fn drain(&self) {
        let _ = self.det.0.try_wait(|_| {});
        let _ = self.frame.0.try_wait(|_| {});
    }
}

/// What runs once a second on the ingest thread: dead-peer cleanup, detector presence, and the
/// stats snapshot (published and logged).
struct Housekeeping<'a> {
    cfg: &'a DaemonConfig,
    node: &'a Node<Svc>,
    detections: &'a iceoryx2::service::port_factory::publish_subscribe::PortFactory<
        Svc,
        [wire::WireDetection],
        wire::DetectionListHeader,
    >,
    stats: &'a iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, wire::StatsSnapshot, ()>,
    stats_pub: Publisher<Svc, wire::StatsSnapshot, ()>,
    stats_notifier: Notifier<Svc>,
    /// Stats subscribers when last looked at.
    stats_subscribers: std::cell::Cell<usize>,
    /// The histogram log and when its next interval is due.
    hlog: std::cell::RefCell<Option<(hlog::HistogramLog, Instant)>>,
}

impl Housekeeping<'_> {
    /// Runs the housekeeping once `due` has come (by the clock, so a flood that keeps the
    /// WaitSet busy cannot starve it) and sets the next time.
    fn run_if_due(&self, due: &mut Instant, ingest: &mut ingest::Ingest<'_>, books: &Mutex<Books>) {
        let now = Instant::now();
        if now >= *due {
            self.run(ingest, books);
            *due = now + self.cfg.stats_interval;
        }
    }

    /// Hands the latest snapshot (the announcement of the track-list publisher) to a consumer
    /// that just subscribed, now rather than at the next interval: iceoryx2 delivers history
    /// when the publisher next looks at its connections, and until then the consumer holds
    /// the track lists it cannot yet judge (up to a second late). One atomic read when no one
    /// came.
    fn greet(&self) {
        let n = self.stats.dynamic_config().number_of_subscribers();
        if n > self.stats_subscribers.get() {
            use iceoryx2::port::update_connections::UpdateConnections as _;
            let _ = self.stats_pub.update_connections();
        }
        self.stats_subscribers.set(n);
    }

    fn run(&self, ingest: &mut ingest::Ingest<'_>, books: &Mutex<Books>) {
        let c = self.node.try_cleanup_dead_nodes();
        if c.cleanups > 0 {
            books.lock().expect("books").sum.dead_nodes_cleaned += c.cleanups;
            tracing::warn!(camera = %self.cfg.camera, cleaned = c.cleanups, "a peer died: removed its iceoryx2 resources");
        }
        if ingest.detector_seen && self.detections.dynamic_config().number_of_publishers() == 0 {
            ingest.detector_seen = false;
            tracing::warn!(camera = %self.cfg.camera, "the detector disconnected; waiting for it to come back");
        }
        self.publish_stats(books);
        self.log_if_due(books);
    }

    /// Writes the histogram log's interval once it is due. The histograms are taken under the
    /// lock and written outside it, so the stages do not wait on the disk. A failed write is
    /// logged, not fatal: latency records are not worth a camera.
    fn log_if_due(&self, books: &Mutex<Books>) {
        let mut hlog = self.hlog.borrow_mut();
        let Some((log, due)) = hlog.as_mut() else { return };
        let now = Instant::now();
        if now < *due {
            return;
        }
        *due = now + self.cfg.histogram_interval;
        let window = books.lock().expect("books").take_window();
        if let Err(e) = log.write(&window) {
            tracing::warn!(camera = %self.cfg.camera, "{e:#}");
        }
    }

    fn publish_stats(&self, books: &Mutex<Books>) {
        let snap = books.lock().expect("books").snapshot();
        if let Err(e) = self.stats_pub.send_copy(snap) {
            tracing::warn!("stats publish failed: {e:?}");
        } else {
            let _ = self.stats_notifier.notify();
        }
        // An idle camera logs its stats at debug level: a line a second of zeros says nothing.
        macro_rules! stats_line {
            ($level:ident) => {
                tracing::$level!(
                    camera = %self.cfg.camera,
                    fps = format!("{:.1}", snap.fps),
                    e2e_p50_us = snap.end_to_end.p50_us,
                    e2e_p99_us = snap.end_to_end.p99_us,
                    e2e_p999_us = snap.end_to_end.p999_us,
                    e2e_max_us = snap.end_to_end.max_us,
                    ingest_p50_us = snap.ingest.p50_us,
                    ingest_p99_us = snap.ingest.p99_us,
                    step_p50_us = snap.step.p50_us,
                    step_p99_us = snap.step.p99_us,
                    rejected = snap.rejected_detections,
                    "stats"
                );
            };
        }
        if snap.fps > 0.0 {
            stats_line!(info);
        } else {
            stats_line!(debug);
        }
    }
}

/// Runs the daemon until `shutdown` is set or SIGINT / SIGTERM arrives; finishes the lists in
/// flight, publishes final stats and returns the totals.
pub fn run(cfg: &DaemonConfig, shutdown: &AtomicBool) -> Result<RunSummary> {
    cfg.validate()?;
    let node = wire::create_node::<Svc>(&cfg.iox_prefix)?;
    // A daemon or peer killed before us leaves stale resources: clean them before serving.
    let cleaned = node.try_cleanup_dead_nodes();
    if cleaned.cleanups > 0 {
        tracing::warn!(camera = %cfg.camera, cleaned = cleaned.cleanups, "removed resources of dead iceoryx2 nodes");
    }
    let svc = wire::Services::<Svc>::open(&node, &cfg.camera)?;
    let det_sub = svc.detections.subscriber_builder().create().context("detections subscriber")?;
    let det_listener = svc.detections_event.listener_builder().create().context("detections listener")?;
    let frame_sub = svc.frames.subscriber_builder().create().context("frames subscriber")?;
    let frame_listener = svc.frames_event.listener_builder().create().context("frames listener")?;
    let track_pub = svc
        .tracks
        .publisher_builder()
        .initial_max_slice_len(wire::MAX_TRACKS)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .map_err(|e| squatted(&svc, "tracks", "publisher", e))?;
    let tracks_publisher = track_pub.id().value();
    let track_notifier = svc.tracks_event.notifier_builder().create().context("tracks notifier")?;
    let house = Housekeeping {
        cfg,
        node: &node,
        detections: &svc.detections,
        stats: &svc.stats,
        stats_subscribers: std::cell::Cell::new(0),
        stats_pub: svc.stats.publisher_builder().create().map_err(|e| squatted(&svc, "stats", "publisher", e))?,
        stats_notifier: svc.stats_event.notifier_builder().create().context("stats notifier")?,
        hlog: std::cell::RefCell::new(match &cfg.histogram_log {
            Some(path) => {
                Some((hlog::HistogramLog::create(path, &cfg.camera)?, Instant::now() + cfg.histogram_interval))
            }
            None => None,
        }),
    };

    let waitset = WaitSetBuilder::new().create::<Svc>().context("waitset")?;
    let wake = Wake {
        waitset: &waitset,
        det: (&det_listener, waitset.attach_notification(&det_listener).context("attach detections")?),
        frame: (&frame_listener, waitset.attach_notification(&frame_listener).context("attach frames")?),
    };

    let borrowed = AtomicUsize::new(0);
    let stages = Stages {
        ingest: ingest::Ingest::new(&svc, cfg.max_detections, det_sub, frame_sub, &borrowed),
        track: stage::TrackStage::new(cfg)?,
        publish: publish::Publish::new(track_pub, track_notifier),
    };
    let books = Mutex::new(Books::new(cleaned.cleanups, tracks_publisher));
    // The first snapshot announces the track-list publisher before any list goes out.
    house.publish_stats(&books);
    tracing::info!(camera = %cfg.camera, prefix = %cfg.iox_prefix, variant = cfg.variant.name(), pipeline = cfg.pipeline, "gentrackd serving");

    if cfg.pipeline {
        serve_pipelined(cfg, shutdown, &wake, &house, stages, &books)?;
    } else {
        serve_inline(cfg, shutdown, &wake, &house, stages, &books)?;
    }
    house.publish_stats(&books);
    let (sum, last) = books.into_inner().expect("books").finish();
    if let Some((mut log, _)) = house.hlog.take() {
        log.write(&last)?;
    }
    tracing::info!(frames = sum.frames, published = sum.published, "gentrackd stopped");
    Ok(sum)
}

/// A port of a camera's service that could not be made: most likely a squatter holds its
/// slots. The error says what to do.
fn squatted(svc: &wire::Services<Svc>, topic: &str, what: &'static str, e: impl std::fmt::Display) -> anyhow::Error {
    let hint = ": another process holds its publisher slots (a second gentrackd for this camera, or a squatter); \
                stop it, or give this camera another name";
    wire::WireError::Port { what, service: svc.camera_service(topic), detail: e.to_string(), hint }.into()
}

/// A camera's three stages.
struct Stages<'a> {
    ingest: ingest::Ingest<'a>,
    track: stage::TrackStage<'a>,
    publish: publish::Publish,
}

/// Every stage on the calling thread, one after the other. Each turn of the loop takes at most
/// `max_pending` lists, so stats, cleanup and the shutdown flag are looked at every turn
/// whatever the load.
fn serve_inline(
    cfg: &DaemonConfig,
    shutdown: &AtomicBool,
    wake: &Wake<'_, '_>,
    house: &Housekeeping<'_>,
    stages: Stages<'_>,
    books: &Mutex<Books>,
) -> Result<()> {
    let Stages { mut ingest, track: mut stage, mut publish } = stages;
    let mut house_due = Instant::now() + cfg.stats_interval;
    let mut more = false;
    loop {
        let stop = shutdown.load(Ordering::Relaxed);
        house.greet();
        // Track every list whose frame is here, or whose wait is over.
        while let Some(t) = stage.next_ready(stop, books) {
            publish.send(t, books);
        }
        // Housekeeping once an interval, after the lists at hand are out: it must not delay
        // them.
        house.run_if_due(&mut house_due, &mut ingest, books);
        if stop {
            return Ok(());
        }
        stage.run_ahead(books);
        // While lists flow at a steady rate, sleep until shortly before the next one is due and
        // poll for it from there: waking a sleeping thread costs this machine about 100 us,
        // more than the tracker's step. Idle (nothing for a second) the daemon only sleeps.
        let now = Instant::now();
        let spin_from = if stage.idle() && !more { ingest.poll_from(cfg.spin, now) } else { None };
        let mut timeout = stage.wait_left().unwrap_or(Duration::from_millis(200)).max(Duration::from_micros(100));
        timeout = timeout.min(house_due.saturating_duration_since(now));
        if more {
            timeout = Duration::ZERO;
        }
        // epoll, under the WaitSet, rounds a timeout up to whole milliseconds: wait one grain
        // less than the time to the polling start, and poll from whenever the wait ends.
        if let Some(at) = spin_from {
            let until = at.saturating_duration_since(now);
            timeout = if until > EPOLL_GRAIN { timeout.min(until - EPOLL_GRAIN) } else { Duration::ZERO };
        }
        wake.wait(timeout, shutdown)?;
        if let Some(at) = spin_from {
            if Instant::now() + EPOLL_GRAIN >= at {
                let give_up = at + 2 * cfg.spin;
                while ingest.nothing_waiting() && Instant::now() < give_up && !shutdown.load(Ordering::Relaxed) {
                    std::hint::spin_loop();
                }
                wake.drain();
            }
        }
        more = ingest.receive(books, cfg.max_pending, &mut |i| stage.accept(i, books));
    }
}

/// Each stage on its own thread, joined by crossbeam channels: ingest (the calling thread) ->
/// tracking (pairing, the stage run ahead, the step, PSO fanned out over `threads`) ->
/// publish. Lists of one camera stay in order; the tracks are the same as inline.
fn serve_pipelined<'a>(
    cfg: &DaemonConfig,
    shutdown: &AtomicBool,
    wake: &Wake<'_, '_>,
    house: &Housekeeping<'_>,
    stages: Stages<'a>,
    books: &Mutex<Books>,
) -> Result<()> {
    use crossbeam::channel::{bounded, RecvTimeoutError};
    let Stages { mut ingest, track: mut stage, mut publish } = stages;
    // Bounded: the ingest takes only as many lists as the channel has room for, so a tracking
    // stage that falls behind leaves lists waiting (or overflowing, counted as frame gaps) in
    // iceoryx2 instead of piling up in memory here, and the ingest thread never blocks.
    let depth = cfg.max_pending.max(1);
    let (to_track, inputs) = bounded::<ingest::Input<'a>>(depth + wire::FRAME_BORROWS);
    let (to_publish, tracked) = bounded::<stage::Tracked>(wire::DETECTION_BUFFER);
    std::thread::scope(|s| {
        std::thread::Builder::new()
            .name(format!("{}-track", cfg.camera))
            .spawn_scoped(s, move || {
                let mut open = true;
                loop {
                    while let Some(t) = stage.next_ready(!open, books) {
                        let _ = to_publish.send(t);
                    }
                    if !open {
                        return;
                    }
                    // Run ahead only when nothing is queued: a list may be waiting.
                    if inputs.is_empty() {
                        stage.run_ahead(books);
                    }
                    let r = match stage.wait_left() {
                        Some(left) => inputs.recv_timeout(left),
                        None => inputs.recv().map_err(|_| RecvTimeoutError::Disconnected),
                    };
                    match r {
                        Ok(i) => stage.accept(i, books),
                        Err(RecvTimeoutError::Timeout) => {}
                        Err(RecvTimeoutError::Disconnected) => open = false,
                    }
                }
            })
            .context("starting the tracking thread")?;
        std::thread::Builder::new()
            .name(format!("{}-publish", cfg.camera))
            .spawn_scoped(s, move || {
                for t in tracked {
                    publish.send(t, books);
                }
            })
            .context("starting the publish thread")?;
        let mut house_due = Instant::now() + cfg.stats_interval;
        let mut more = false;
        let r = loop {
            house.run_if_due(&mut house_due, &mut ingest, books);
            house.greet();
            let now = Instant::now();
            if shutdown.load(Ordering::Relaxed) {
                break Ok(());
            }
            let wait = if more {
                // The channel was full: look again soon, without spinning on it.
                Duration::from_millis(1)
            } else {
                house_due.saturating_duration_since(now).min(Duration::from_millis(200))
            };
            if let Err(e) = wake.wait(wait, shutdown) {
                break Err(e);
            }
            let room = depth.saturating_sub(to_track.len());
            more = ingest.receive(books, room, &mut |i| {
                // The channel has room for every list taken and every frame that may be held;
                // should it still be full, a list dropped here is counted like any overflow.
                if let Err(e) = to_track.try_send(i) {
                    if matches!(e.into_inner(), ingest::Input::List(_)) {
                        validate::bump(&mut books.lock().expect("books").rej.queue_overflow, 1);
                    }
                }
            });
        };
        // Closing the channel lets the tracking thread finish the lists in flight, then the
        // publish thread; the scope joins both.
        drop(to_track);
        r
    })
}

/// Longest wait between two attempts to start a camera that keeps failing.
const MAX_BACKOFF: Duration = Duration::from_secs(60);

/// Serves every camera on its own thread until `shutdown` is set or a termination signal
/// arrives. A camera whose service fails (its iceoryx2 resources vanished, or a squatter holds
/// them) is reported once with the error, which says what to do, and started again with a
/// backoff from 1 s doubling to a minute; the same error again is logged at debug level only.
/// The other cameras go on. Returns each camera's totals of its last run.
pub fn run_all(cfgs: &[DaemonConfig], shutdown: &AtomicBool) -> Result<Vec<RunSummary>> {
    validate_all(cfgs)?;
    // Polling cameras need a core each besides the detector's: four polling cameras on two
    // cores raised p99 from 447 to 1845 us (bench/README.md), so then nobody polls.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cfgs = without_excess_polling(cfgs, cores);
    std::thread::scope(|s| {
        let handles: Vec<_> = cfgs.iter().map(|c| s.spawn(move || serve_with_backoff(c, shutdown))).collect();
        handles.into_iter().map(|h| h.join().map_err(|_| anyhow!("camera thread panicked"))?).collect()
    })
}

fn serve_with_backoff(c: &DaemonConfig, shutdown: &AtomicBool) -> Result<RunSummary> {
    let mut backoff = Duration::from_secs(1);
    let mut reported: Option<String> = None;
    loop {
        let started = Instant::now();
        match run(c, shutdown) {
            Ok(sum) => return Ok(sum),
            Err(e) if !shutdown.load(Ordering::Relaxed) => {
                // A camera that served a while before failing starts again from a short wait.
                if started.elapsed() > MAX_BACKOFF {
                    backoff = Duration::from_secs(1);
                    reported = None;
                }
                let msg = format!("{e:#}");
                if reported.as_deref() != Some(msg.as_str()) {
                    tracing::error!(camera = %c.camera, "camera cannot serve: {msg}; retrying with backoff up to {} s", MAX_BACKOFF.as_secs());
                    reported = Some(msg);
                } else {
                    tracing::debug!(camera = %c.camera, backoff_s = backoff.as_secs(), "camera still cannot serve: {msg}");
                }
                pause(backoff, shutdown);
                if shutdown.load(Ordering::Relaxed) {
                    // Stopped while waiting to try again: a clean exit, nothing was served.
                    return Ok(RunSummary::default());
                }
                backoff = (backoff * 2).min(MAX_BACKOFF);
            }
            Err(e) => return Err(e.context(format!("camera {}", c.camera))),
        }
    }
}

/// Waits `d`, or until SIGINT / SIGTERM (which sets `shutdown`).
fn pause(d: Duration, shutdown: &AtomicBool) {
    let waited = WaitSetBuilder::new().create::<Svc>().ok().and_then(|ws| {
        let _guard = ws.attach_interval(d).ok()?;
        ws.wait_and_process_once_with_timeout(|_| CallbackProgression::Stop, d).ok()
    });
    match waited {
        Some(WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt) => {
            shutdown.store(true, Ordering::Relaxed)
        }
        Some(_) => {}
        None => std::thread::sleep(d),
    }
}

/// The configurations to serve on `cores` cores: as given, or with polling off for every camera
/// when more would poll than half the cores (at least one may).
fn without_excess_polling(cfgs: &[DaemonConfig], cores: usize) -> Vec<DaemonConfig> {
    let polling = cfgs.iter().filter(|c| !c.spin.is_zero()).count();
    if polling > (cores / 2).max(1) {
        tracing::warn!(polling, cores, "more cameras would poll than half the cores: polling (spin_us) is off");
        cfgs.iter().cloned().map(|c| DaemonConfig { spin: Duration::ZERO, ..c }).collect()
    } else {
        cfgs.to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polling_is_off_when_cameras_outnumber_half_the_cores() {
        let cam =
            |name: &str, spin_us: u64| DaemonConfig { spin: Duration::from_micros(spin_us), ..DaemonConfig::new(name) };
        let one = [cam("a", 1000), cam("b", 0)];
        assert_eq!(without_excess_polling(&one, 2)[0].spin, Duration::from_micros(1000));
        let four: Vec<_> = (0..4).map(|k| cam(&format!("c{k}"), 1000)).collect();
        assert!(without_excess_polling(&four, 2).iter().all(|c| c.spin.is_zero()));
        assert!(without_excess_polling(&four, 8).iter().all(|c| !c.spin.is_zero()));
    }
}
