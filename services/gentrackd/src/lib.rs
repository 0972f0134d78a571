//! gentrackd: tracks one camera's detection lists (and frames, when they come) arriving over
//! iceoryx2 and publishes track lists and periodic latency statistics.
//!
//! [`run`] is the whole daemon; `main` only parses flags and installs logging, so tests boot the
//! same `run` in-process beside real peer processes.

pub mod config;
pub mod validate;

use anyhow::{anyhow, Context, Result};
use gentrack::{Detection, FrameInput, ImageView, Params, Threads, Tracker, Variant};
use gentrack_wire as wire;
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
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
    /// Where to write the HdrHistogram interval log of end-to-end latency at shutdown.
    pub histogram_log: Option<std::path::PathBuf>,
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
            max_detections: wire::MAX_DETECTIONS,
            spin: DEFAULT_SPIN,
        }
    }
}

/// Totals at exit.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunSummary {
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
    /// The tracker's step inside the daemon over the whole run, from the detections to the
    /// tracks (the stage prepared ahead excluded): at the camera's frame rate rather than back
    /// to back, so with the caches as a real stream leaves them.
    pub step: LatencyTotals,
    /// The stage run ahead of each list (particle sampling and PSO, see
    /// `gentrack::Tracker::prepare`), off the latency path.
    pub prepare: LatencyTotals,
    /// The whole tracker step per list inside the daemon: the stage run ahead plus the rest.
    pub full_step: LatencyTotals,
}

/// Whole-run latency percentiles in microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LatencyTotals {
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

struct Pending {
    header: wire::DetectionListHeader,
    detections: Vec<Detection>,
    received: Instant,
    /// The frame id went back: reset the tracker before this list.
    restart: bool,
}

type FrameSample = iceoryx2::sample::Sample<ipc::Service, [u8], wire::FrameHeader>;

/// The tracker's view of a received frame (validated on receipt, so only a bad pixel format or
/// size could still refuse it).
fn frame_view(f: &FrameSample) -> Option<ImageView<'_>> {
    let h = f.user_header();
    let fmt = wire::WirePixelFormat::from_u32(h.pixel_format)?;
    ImageView::new(f.payload(), h.width as usize, h.height as usize, h.stride as usize, fmt.to_core()).ok()
}

/// The resolution of the WaitSet's timeout (epoll's, in milliseconds, rounded up).
const EPOLL_GRAIN: Duration = Duration::from_millis(1);

fn totals(h: &Histogram<u64>) -> LatencyTotals {
    let q = |x: f64| h.value_at_quantile(x) as f64 / 1000.0;
    LatencyTotals { p50_us: q(0.5), p99_us: q(0.99), p999_us: q(0.999), max_us: h.max() as f64 / 1000.0 }
}

fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 600_000_000_000, 3).expect("histogram bounds")
}

fn summary(h: &Histogram<u64>) -> wire::LatencySummary {
    let us = |v: u64| v as f32 / 1000.0;
    wire::LatencySummary {
        p50_us: us(h.value_at_quantile(0.5)),
        p99_us: us(h.value_at_quantile(0.99)),
        p999_us: us(h.value_at_quantile(0.999)),
        max_us: us(h.max()),
    }
}

/// Per-interval stage histograms, the whole-run end-to-end histogram, and the interval clock.
struct Latency {
    ingest: Histogram<u64>,
    step: Histogram<u64>,
    e2e: Histogram<u64>,
    e2e_all: Histogram<u64>,
    ingest_all: Histogram<u64>,
    step_all: Histogram<u64>,
    prepare_all: Histogram<u64>,
    full_all: Histogram<u64>,
    since: Instant,
    frames_at: u64,
}

/// Runs the daemon until `shutdown` is set or SIGINT / SIGTERM arrives; finishes the list in
/// flight, publishes final stats and returns the totals.
pub fn run(cfg: &DaemonConfig, shutdown: &AtomicBool) -> Result<RunSummary> {
    let config = wire::config(&cfg.iox_prefix).map_err(|e| anyhow!(e))?;
    let node = NodeBuilder::new().config(&config).create::<ipc::Service>().context("creating the iceoryx2 node")?;
    // A daemon or peer killed before us leaves stale resources: clean them before serving.
    let cleaned = node.try_cleanup_dead_nodes();
    if cleaned.cleanups > 0 {
        tracing::warn!(camera = %cfg.camera, cleaned = cleaned.cleanups, "removed resources of dead iceoryx2 nodes");
    }
    let svc = wire::Services::open(&node, &cfg.camera).map_err(|e| anyhow!(e))?;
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
        .context("tracks publisher")?;
    let track_notifier = svc.tracks_event.notifier_builder().create().context("tracks notifier")?;
    let stats_pub = svc.stats.publisher_builder().create().context("stats publisher")?;
    let stats_notifier = svc.stats_event.notifier_builder().create().context("stats notifier")?;

    let waitset = WaitSetBuilder::new().create::<ipc::Service>().context("waitset")?;
    let det_guard = waitset.attach_notification(&det_listener).context("attach detections")?;
    let frame_guard = waitset.attach_notification(&frame_listener).context("attach frames")?;
    let tick_guard = waitset.attach_interval(cfg.stats_interval).context("attach stats interval")?;

    let mut tracker = Tracker::new(cfg.params.clone(), cfg.seed).map_err(|e| anyhow!("{e}"))?;
    let fan = Threads(cfg.threads.max(1));
    let mut pending: VecDeque<Pending> = VecDeque::new();
    let mut frames: VecDeque<FrameSample> = VecDeque::new();
    let mut lat = Latency {
        ingest: hist(),
        step: hist(),
        e2e: hist(),
        e2e_all: hist(),
        ingest_all: hist(),
        step_all: hist(),
        prepare_all: hist(),
        full_all: hist(),
        since: Instant::now(),
        frames_at: 0,
    };
    let mut sum = RunSummary { dead_nodes_cleaned: cleaned.cleanups, ..Default::default() };
    let mut rej = validate::Rejections::default();
    let mut limit = validate::RateLimit::new(Duration::from_secs(1));
    let mut last_frame_id: Option<u64> = None;
    let mut detector_seen = false;
    let (mut last_arrival, mut period): (Option<Instant>, Option<Duration>) = (None, None);
    let mut sequence = 0u64;
    // Particle sampling and PSO for the next list, run ahead of its detections: right after a
    // publish when no frames are expected, else as soon as the next frame is here.
    let mut ahead: Option<gentrack::Prepared> = None;
    let mut ahead_for: Option<(u64, bool)> = None;
    let mut last_tracked: Option<u64> = None;
    let mut ahead_ns = 0u64;
    let mut tick_due = false;
    tracing::info!(camera = %cfg.camera, prefix = %cfg.iox_prefix, variant = cfg.variant.name(), "gentrackd serving");

    let publish_stats = |sum: &RunSummary, rej: &validate::Rejections, lat: &mut Latency| {
        let dt = lat.since.elapsed().as_secs_f64().max(1e-9);
        let fps = (sum.frames - lat.frames_at) as f64 / dt;
        let snap = wire::StatsSnapshot {
            taken_ns: wire::monotonic_ns(),
            frames: sum.frames,
            fps: fps as f32,
            frames_missing: sum.frames_missing.min(u32::MAX as u64) as u32,
            dropped: rej.frame_gap,
            rejected_detections: rej.detections(),
            ingest: summary(&lat.ingest),
            step: summary(&lat.step),
            end_to_end: summary(&lat.e2e),
            rejections: *rej,
            dead_nodes_cleaned: sum.dead_nodes_cleaned,
        };
        if let Err(e) = stats_pub.send_copy(snap) {
            tracing::warn!("stats publish failed: {e:?}");
        } else {
            let _ = stats_notifier.notify();
        }
        tracing::info!(
            camera = %cfg.camera,
            fps = format!("{fps:.1}"),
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
        lat.ingest.reset();
        lat.step.reset();
        lat.e2e.reset();
        lat.since = Instant::now();
        lat.frames_at = sum.frames;
    };

    loop {
        let stop = shutdown.load(Ordering::Relaxed);
        // Track every list whose frame is here, or whose wait is over.
        while let Some(p) = pending.front() {
            let want = p.header.frame_id;
            let frame = frames.iter().find(|f| f.user_header().frame_id == want);
            if frame.is_none() && p.received.elapsed() < cfg.frame_wait && !stop {
                break;
            }
            let p = pending.pop_front().expect("front exists");
            if p.restart {
                tracker.reset();
                tracing::warn!(camera = %cfg.camera, frame_id = want, "frame id went back: a new stream starts (tracker reset)");
            }
            let image = frame.and_then(frame_view);
            if image.is_none() && !cfg.frame_wait.is_zero() {
                sum.frames_missing += 1;
            }
            let size = (p.header.image_width > 0 && p.header.image_height > 0)
                .then_some((p.header.image_width as f64, p.header.image_height as f64));
            let t0 = Instant::now();
            let input = FrameInput { frame: p.header.frame_id, detections: &p.detections, image, image_size: size };
            let used = ahead.as_ref().is_some_and(|a| tracker.fits(a, &input));
            let out = tracker.step_prepared(&input, ahead.take(), &fan);
            ahead_for = None;
            last_tracked = Some(want);
            let step_ns = (t0.elapsed().as_nanos() as u64).max(1);
            lat.step.record(step_ns).ok();
            lat.step_all.record(step_ns).ok();
            lat.full_all.record(step_ns + if used { ahead_ns } else { 0 }).ok();
            sum.frames += 1;
            sum.rejected += out.rejected as u64;
            // Frames at or before this list are of no further use.
            while frames.front().is_some_and(|f| f.user_header().frame_id <= want) {
                frames.pop_front();
            }
            match track_pub.loan_slice_uninit(out.tracks.len()) {
                Ok(mut s) => {
                    let now = wire::monotonic_ns();
                    *s.user_header_mut() = wire::TrackListHeader {
                        frame_id: p.header.frame_id,
                        capture_ns: p.header.capture_ns,
                        publish_ns: now,
                        sequence,
                    };
                    let s = s.write_from_fn(|i| wire::WireTrack::from_core(&out.tracks[i]));
                    match s.send() {
                        Ok(_) => {
                            sequence += 1;
                            sum.published += 1;
                            let _ = track_notifier.notify();
                            let e2e = now.saturating_sub(p.header.capture_ns).max(1);
                            lat.e2e.record(e2e).ok();
                            lat.e2e_all.record(e2e).ok();
                        }
                        Err(e) => tracing::warn!("track list {} not sent: {e:?}", p.header.frame_id),
                    }
                }
                Err(e) => tracing::warn!("track list {} not loaned: {e:?}", p.header.frame_id),
            }
        }
        // Housekeeping once a second, after the lists at hand are out: it must not delay them.
        if tick_due {
            tick_due = false;
            let c = node.try_cleanup_dead_nodes();
            if c.cleanups > 0 {
                sum.dead_nodes_cleaned += c.cleanups;
                tracing::warn!(camera = %cfg.camera, cleaned = c.cleanups, "a peer died: removed its iceoryx2 resources");
            }
            if detector_seen && svc.detections.dynamic_config().number_of_publishers() == 0 {
                detector_seen = false;
                tracing::warn!(camera = %cfg.camera, "the detector disconnected; waiting for it to come back");
            }
            publish_stats(&sum, &rej, &mut lat);
        }
        if stop {
            break;
        }
        // The next list's first stage, while its detections are still being made.
        if let (Some(last), true) = (last_tracked, pending.is_empty()) {
            let next = last + 1;
            let frame = frames.iter().find(|f| f.user_header().frame_id == next);
            let want_image = frame.is_some();
            if ahead_for.is_none_or(|(id, with_image)| id != next || (want_image && !with_image))
                && (want_image || cfg.frame_wait.is_zero())
            {
                let image = frame.and_then(frame_view);
                let t0 = Instant::now();
                ahead = Some(tracker.prepare(next, image, &fan));
                ahead_ns = (t0.elapsed().as_nanos() as u64).max(1);
                lat.prepare_all.record(ahead_ns).ok();
                ahead_for = Some((next, want_image));
            }
        }
        // While lists flow at a steady rate, sleep until shortly before the next one is due and
        // poll for it from there: waking a sleeping thread costs this machine about 100 us,
        // more than the tracker's step. Idle (nothing for a second) the daemon only sleeps.
        let now = Instant::now();
        let spin_from = match (last_arrival, period) {
            (Some(last), Some(per))
                if !cfg.spin.is_zero() && pending.is_empty() && now.duration_since(last) < Duration::from_secs(1) =>
            {
                Some(last + per.saturating_sub(cfg.spin))
            }
            _ => None,
        };
        let mut timeout = pending
            .front()
            .map(|p| cfg.frame_wait.saturating_sub(p.received.elapsed()))
            .unwrap_or(Duration::from_millis(200))
            .max(Duration::from_micros(100));
        // epoll, under the WaitSet, rounds a timeout up to whole milliseconds: wait one grain
        // less than the time to the polling start, and poll from whenever the wait ends.
        if let Some(at) = spin_from {
            let until = at.saturating_duration_since(now);
            timeout = if until > EPOLL_GRAIN { timeout.min(until - EPOLL_GRAIN) } else { Duration::ZERO };
        }
        let r = waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if id.has_event_from(&det_guard) {
                        let _ = det_listener.try_wait(|_| {});
                    } else if id.has_event_from(&frame_guard) {
                        let _ = frame_listener.try_wait(|_| {});
                    } else if id.has_event_from(&tick_guard) {
                        tick_due = true;
                    }
                    CallbackProgression::Continue
                },
                timeout,
            )
            .context("waitset")?;
        if let Some(at) = spin_from {
            if Instant::now() + EPOLL_GRAIN >= at {
                let give_up = at + 2 * cfg.spin;
                while !det_sub.has_samples().unwrap_or(true)
                    && !frame_sub.has_samples().unwrap_or(true)
                    && Instant::now() < give_up
                    && !shutdown.load(Ordering::Relaxed)
                {
                    std::hint::spin_loop();
                }
                let _ = det_listener.try_wait(|_| {});
                let _ = frame_listener.try_wait(|_| {});
            }
        }
        // Drain the small topic before the big one.
        loop {
            let s = match det_sub.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(e) => {
                    if let Some(n) = limit.hit("receive_detections", Instant::now()) {
                        tracing::warn!(camera = %cfg.camera, error = ?e, events = n, "receiving detections failed");
                    }
                    break;
                }
            };
            let header = *s.user_header();
            let now = Instant::now();
            let ingest_ns = wire::monotonic_ns().saturating_sub(header.capture_ns).max(1);
            lat.ingest.record(ingest_ns).ok();
            lat.ingest_all.record(ingest_ns).ok();
            detector_seen = true;
            if let Some(last) = last_arrival {
                let gap = now.duration_since(last);
                if gap < Duration::from_millis(500) {
                    period = Some(period.map_or(gap, |p| (p * 7 + gap) / 8));
                }
            }
            last_arrival = Some(now);
            let restart = match validate::frame_order(last_frame_id, header.frame_id) {
                validate::FrameOrder::Next => false,
                validate::FrameOrder::Jump { missing } => {
                    rej.frame_gap += missing;
                    if let Some(n) = limit.hit("frame_gap", now) {
                        tracing::warn!(camera = %cfg.camera, frame_id = header.frame_id, missing, events = n, "frame ids skipped");
                    }
                    false
                }
                validate::FrameOrder::Duplicate => {
                    rej.duplicate_frame += 1;
                    if let Some(n) = limit.hit("duplicate_frame", now) {
                        tracing::warn!(camera = %cfg.camera, frame_id = header.frame_id, events = n, "repeated frame id: list rejected");
                    }
                    continue;
                }
                validate::FrameOrder::Restart => {
                    rej.stream_restart += 1;
                    frames.retain(|f| {
                        f.user_header().frame_id >= header.frame_id
                            && f.user_header().frame_id < header.frame_id + wire::FRAME_BUFFER as u64
                    });
                    true
                }
            };
            last_frame_id = Some(header.frame_id);
            let before = rej.detections();
            let detections = validate::detections(s.payload(), &header, cfg.max_detections, &mut rej);
            if rej.detections() > before {
                if let Some(n) = limit.hit("detections", now) {
                    tracing::warn!(camera = %cfg.camera, frame_id = header.frame_id, events = n, counts = ?rej, "invalid detections rejected");
                }
            }
            pending.push_back(Pending { header, detections, received: now, restart });
        }
        loop {
            // Hold fewer frames than the subscriber may borrow, so receiving never fails for it.
            while frames.len() >= wire::FRAME_BORROWS - 1 {
                frames.pop_front();
                sum.frames_evicted += 1;
            }
            let f = match frame_sub.receive() {
                Ok(Some(f)) => f,
                Ok(None) => break,
                Err(e) => {
                    if let Some(n) = limit.hit("receive_frames", Instant::now()) {
                        tracing::warn!(camera = %cfg.camera, error = ?e, events = n, "receiving frames failed");
                    }
                    break;
                }
            };
            match validate::frame(f.user_header(), f.payload().len()) {
                Ok(_) => {
                    frames.push_back(f);
                    if frames.len() > wire::FRAME_BUFFER {
                        frames.pop_front();
                        sum.frames_evicted += 1;
                    }
                }
                Err(problem) => {
                    match problem {
                        validate::FrameProblem::UnknownPixelFormat => rej.unknown_pixel_format += 1,
                        validate::FrameProblem::BadSize => rej.bad_frame += 1,
                    }
                    if let Some(n) = limit.hit("frame", Instant::now()) {
                        tracing::warn!(camera = %cfg.camera, frame_id = f.user_header().frame_id, ?problem, events = n, "frame rejected");
                    }
                }
            }
        }
        if matches!(r, WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt) {
            tracing::info!("termination requested");
            shutdown.store(true, Ordering::Relaxed);
        }
    }
    publish_stats(&sum, &rej, &mut lat);
    sum.end_to_end = totals(&lat.e2e_all);
    sum.ingest = totals(&lat.ingest_all);
    sum.step = totals(&lat.step_all);
    sum.prepare = totals(&lat.prepare_all);
    sum.full_step = totals(&lat.full_all);
    sum.rejections = rej;
    sum.rejected += rej.detections();
    if let Some(path) = &cfg.histogram_log {
        write_histogram_log(path, &lat.e2e_all)
            .with_context(|| format!("{}: cannot write histogram log", path.display()))?;
    }
    tracing::info!(frames = sum.frames, published = sum.published, "gentrackd stopped");
    Ok(sum)
}

/// Serves every camera on its own thread until `shutdown` is set or a termination signal
/// arrives. A camera whose service fails (its iceoryx2 resources vanished, say) is logged and
/// started again after a second; the other cameras go on. Returns each camera's totals of its
/// last run.
pub fn run_all(cfgs: &[DaemonConfig], shutdown: &AtomicBool) -> Result<Vec<RunSummary>> {
    // Polling cameras need a core each besides the detector's: four polling cameras on two
    // cores raised p99 from 447 to 1845 us (bench/README.md), so then nobody polls.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cfgs = without_excess_polling(cfgs, cores);
    std::thread::scope(|s| {
        let handles: Vec<_> = cfgs
            .iter()
            .map(|c| {
                s.spawn(move || loop {
                    match run(c, shutdown) {
                        Ok(sum) => return Ok(sum),
                        Err(e) if !shutdown.load(Ordering::Relaxed) => {
                            tracing::error!(camera = %c.camera, "camera failed, restarting in 1 s: {e:#}");
                            std::thread::sleep(Duration::from_secs(1));
                        }
                        Err(e) => return Err(e.context(format!("camera {}", c.camera))),
                    }
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().map_err(|_| anyhow!("camera thread panicked"))?).collect()
    })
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

fn write_histogram_log(path: &std::path::Path, h: &Histogram<u64>) -> Result<()> {
    use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
    use hdrhistogram::serialization::V2DeflateSerializer;
    let mut f = std::fs::File::create(path)?;
    let mut ser = V2DeflateSerializer::new();
    let mut w = IntervalLogWriterBuilder::new()
        .add_comment("gentrackd end-to-end latency (capture -> publish), nanoseconds")
        .with_max_value_divisor(1e3)
        .begin_log_with(&mut f, &mut ser)
        .map_err(|e| anyhow!("{e:?}"))?;
    w.write_histogram(h, Duration::ZERO, Duration::from_secs(1), Tag::new("e2e")).map_err(|e| anyhow!("{e:?}"))?;
    Ok(())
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
