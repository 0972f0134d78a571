//! The companion commands of the daemon: `replay` publishes detections (and frames), `tap`
//! records track lists, `stats` prints live statistics. All speak the wire crate's contract.

use crate::files;
use anyhow::{anyhow, bail, Context, Result};
use gentrack::sim::{generate, render, Scene};
use gentrack::Detection;
use gentrack_wire as wire;
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn node(prefix: Option<&str>) -> Result<(Node<ipc::Service>, String)> {
    let prefix = wire::prefix_from(prefix);
    let node = wire::create_node::<ipc::Service>(&prefix)?;
    Ok((node, prefix))
}

/// Lists a replay may have in flight with `--max` before it waits for their track lists:
/// half the daemon's queue, so a burst never overflows it.
const REPLAY_WINDOW: u64 = (wire::DETECTION_BUFFER / 2) as u64;

/// What a replay knows of its lists: which of its frame ids came back as track lists.
struct Delivery {
    tracked: Vec<bool>,
    count: u64,
    highest: u64,
}

impl Delivery {
    fn new(n: usize) -> Self {
        Delivery { tracked: vec![false; n + 1], count: 0, highest: 0 }
    }

    fn take(&mut self, feed: &mut wire::peer::TrackFeed<'_>) -> Result<()> {
        feed.receive(&mut |l| {
            let id = l.header.frame_id as usize;
            if id < self.tracked.len() && !self.tracked[id] {
                self.tracked[id] = true;
                self.count += 1;
                self.highest = self.highest.max(id as u64);
            }
        })?;
        Ok(())
    }
}

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// Detections file (MOT det.txt or Frame,X_UL,... CSV). Not needed with --sim.
    #[arg(long)]
    det: Option<PathBuf>,
    /// Folder of frames to publish with the detections (NNNNNN.jpg/png/ppm/pgm or img1/).
    #[arg(long, conflicts_with = "sim")]
    frames: Option<PathBuf>,
    /// Publish a synthetic scene (crowd or barn): its detections and rendered frames.
    #[arg(long)]
    sim: Option<Scene>,
    /// Frames of the synthetic scene.
    #[arg(long, default_value_t = 300)]
    sim_frames: usize,
    /// Seed of the synthetic scene.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Camera name.
    #[arg(long)]
    camera: String,
    /// Frames per second.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// As fast as possible (overrides --fps).
    #[arg(long)]
    max: bool,
    /// Before publishing, wait until the daemon subscribes and at least this many track-list
    /// subscribers are connected.
    #[arg(long, default_value_t = 0)]
    wait_taps: usize,
    /// Give up waiting for subscribers (or, with --max, for the daemon to take more) after
    /// this many seconds.
    #[arg(long, default_value_t = 30.0)]
    wait_secs: f64,
    /// After the last list, wait at most this long for the daemon to track every list sent.
    #[arg(long, default_value_t = 5.0)]
    settle_secs: f64,
    /// iceoryx2 global prefix (default: $GENTRACK_IOX_PREFIX or gentrack_).
    #[arg(long)]
    iox_prefix: Option<String>,
}

/// Detection lists, the image size, and the synthetic scene they came from (if any).
type Source = (Vec<Vec<Detection>>, Option<(u32, u32)>, Option<gentrack::sim::Sequence>);

pub fn replay(a: ReplayArgs) -> Result<()> {
    let (dets, size, sim): Source = match (&a.det, a.sim) {
        (_, Some(scene)) => {
            let seq = generate(scene, a.sim_frames.max(1), a.seed);
            let d = seq.frames.iter().map(|f| f.detections.clone()).collect();
            let size = Some((seq.width as u32, seq.height as u32));
            (d, size, Some(seq))
        }
        (Some(path), None) => {
            let d = files::read_detections(path)?;
            let info = files::seqinfo_near(path)?;
            let mut d = d;
            if let Some(n) = info.length {
                if d.len() < n as usize {
                    d.resize(n as usize, Vec::new());
                }
            }
            let size = match (info.width, info.height) {
                (Some(w), Some(h)) => Some((w as u32, h as u32)),
                _ => None,
            };
            (d, size, None)
        }
        (None, None) => bail!("give --det FILE or --sim SCENE"),
    };
    let (node, prefix) = node(a.iox_prefix.as_deref())?;
    let svc = wire::Services::open(&node, &a.camera)?;
    if dets.is_empty() {
        eprintln!("gentrack replay: warning: no detection lists to publish");
    }
    let det_pub = svc.detections.publisher_builder().initial_max_slice_len(wire::MAX_DETECTIONS).create()?;
    let det_note = svc.detections_event.notifier_builder().create()?;
    let with_frames = a.frames.is_some() || sim.is_some();
    let frame_bytes = sim.as_ref().map(|s| s.width * s.height * 3).unwrap_or(1920 * 1080 * 3);
    // Frames must fit the slice length declared at creation: the daemon reads no sample that
    // claims more than its publisher declared it could loan.
    let frame_pub = svc.frames.publisher_builder().initial_max_slice_len(frame_bytes).max_loaned_samples(2).create()?;
    let frame_note = svc.frames_event.notifier_builder().create()?;
    // The daemon's track lists say which lists arrived.
    let mut feed = wire::peer::TrackFeed::new(&svc)?;
    let mut delivery = Delivery::new(dets.len());
    // Wait for the daemon (and taps) so nothing is published into the void.
    let t0 = Instant::now();
    while svc.detections.dynamic_config().number_of_subscribers() == 0
        || svc.tracks.dynamic_config().number_of_subscribers() < a.wait_taps + 1
    {
        if t0.elapsed().as_secs_f64() > a.wait_secs {
            bail!(
                "no gentrackd subscribed to {} (prefix {prefix}) within {} s",
                wire::service_name(&a.camera, "detections"),
                a.wait_secs
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // With --max, as fast as the daemon takes the lists; frames are fewer in its queue.
    let window = if with_frames { (wire::FRAME_BUFFER / 2) as u64 } else { REPLAY_WINDOW };
    let period = if a.max { Duration::ZERO } else { Duration::from_secs_f64(1.0 / a.fps.max(0.001)) };
    let start = Instant::now();
    let mut buf = Vec::new();
    let (mut frames_sent, mut unheard) = (0u64, 0u64);
    for (k, frame_dets) in dets.iter().enumerate() {
        let frame_id = k as u64 + 1;
        let due = start + period * k as u32;
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        delivery.take(&mut feed)?;
        if a.max {
            let stalled = Instant::now();
            while frame_id > delivery.highest + window {
                if stalled.elapsed().as_secs_f64() > a.wait_secs {
                    bail!(
                        "gentrackd tracked nothing for {} s; {} of {} lists sent",
                        a.wait_secs,
                        frame_id - 1,
                        dets.len()
                    );
                }
                std::thread::sleep(Duration::from_micros(200));
                delivery.take(&mut feed)?;
            }
        }
        if svc.detections.dynamic_config().number_of_subscribers() == 0 {
            // Nobody would get it: counted, and said at the end.
            unheard += 1;
        }
        // The capture stamp is taken once the frame is in shared memory, as a camera writing
        // into a loaned sample would have it; without frames, once the list is written into
        // its loaned sample, just before it is sent.
        let mut capture_ns = 0;
        let mut have_frame = false;
        if with_frames {
            let img: Option<(Vec<u8>, u32, u32, u32, wire::WirePixelFormat)> = if let Some(seq) = &sim {
                render(seq, k, &mut buf);
                Some((
                    std::mem::take(&mut buf),
                    seq.width as u32,
                    seq.height as u32,
                    seq.width as u32 * 3,
                    wire::WirePixelFormat::Rgb8,
                ))
            } else if let Some(dir) = &a.frames {
                crate::track::load_frame(dir, frame_id)?.map(|f| {
                    let (fmt, bpp) = match f.format {
                        gentrack::PixelFormat::Gray8 => (wire::WirePixelFormat::Gray8, 1),
                        gentrack::PixelFormat::Rgb8 => (wire::WirePixelFormat::Rgb8, 3),
                        gentrack::PixelFormat::Bgr8 => (wire::WirePixelFormat::Bgr8, 3),
                    };
                    let (w, h) = (f.width as u32, f.height as u32);
                    (f.data, w, h, w * bpp, fmt)
                })
            } else {
                None
            };
            if let Some((data, w, h, stride, fmt)) = img {
                if data.len() > frame_bytes {
                    bail!("frame {frame_id}: {} bytes, more than the {frame_bytes} a frame may have", data.len());
                }
                let s = frame_pub.loan_slice_uninit(data.len())?;
                let mut s = s.write_from_slice(&data);
                capture_ns = wire::monotonic_ns();
                *s.user_header_mut() =
                    wire::FrameHeader { frame_id, capture_ns, width: w, height: h, stride, pixel_format: fmt as u32 };
                s.send()?;
                frame_note.notify()?;
                have_frame = true;
                frames_sent += 1;
                buf = data;
            }
        }
        let n = frame_dets.len().min(wire::MAX_DETECTIONS);
        let s = det_pub.loan_slice_uninit(n)?;
        let mut s = s.write_from_fn(|i| wire::WireDetection::from_core(&frame_dets[i]));
        if !have_frame {
            capture_ns = wire::monotonic_ns();
        }
        let (w, h) = size.unwrap_or((0, 0));
        *s.user_header_mut() = wire::DetectionListHeader { frame_id, capture_ns, image_width: w, image_height: h };
        s.send()?;
        det_note.notify()?;
    }
    let sent = dets.len() as u64;
    let elapsed = start.elapsed().as_secs_f64();
    // Stay until the daemon has tracked the last list (a publisher's unread samples go with
    // it), or until it has said for a while that it has nothing more of ours.
    let settle = Instant::now();
    while delivery.count < sent && settle.elapsed() < Duration::from_secs_f64(a.settle_secs) {
        std::thread::sleep(Duration::from_millis(2));
        delivery.take(&mut feed)?;
        if delivery.highest == sent && settle.elapsed() > Duration::from_millis(200) {
            break;
        }
    }
    let lost = sent - delivery.count;
    let mut line = format!(
        "gentrack replay: {sent} lists ({frames_sent} frames) to camera {} in {elapsed:.2} s ({:.0} lists/s); gentrackd tracked {}",
        a.camera,
        sent as f64 / elapsed.max(1e-9),
        delivery.count
    );
    if let Some(st) = feed.latest_stats() {
        let r = &st.rejections;
        line += &format!(
            " (its counts: {} lost on the way, {} dropped from its full queue, {} from another detector, {} forged)",
            r.frame_gap, r.queue_overflow, r.foreign_detector, r.bad_length
        );
    }
    if unheard > 0 {
        line += &format!("; {unheard} sent while no gentrackd was subscribed");
    }
    eprintln!("{line}");
    if lost > 0 {
        bail!("{lost} of {sent} lists were not tracked by gentrackd");
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct TapArgs {
    /// Camera name.
    #[arg(long)]
    camera: String,
    /// Write MOTChallenge result rows here (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Stop after this many track lists.
    #[arg(long)]
    count: Option<u64>,
    /// Stop after this many seconds without a track list (once one has arrived).
    #[arg(long)]
    idle_exit: Option<f64>,
    /// With --idle-exit: how long to wait for the first list (the daemon may still be starting).
    #[arg(long, default_value_t = 30.0)]
    wait_secs: f64,
    /// Write {"count", "missed", "e2e_us": {"p50","p99","p999","max"}} here (latency from the
    /// capture stamp to receipt; missed = lists the daemon published that this tap lost).
    /// Remotely the latency is on CLOCK_REALTIME, so it needs synchronised clocks.
    #[arg(long)]
    latency: Option<PathBuf>,
    /// Take the lists from a bridge over Zenoh instead of from this host's shared memory.
    #[command(flatten)]
    zenoh: crate::bridge::ZenohArgs,
    /// iceoryx2 global prefix (default: $GENTRACK_IOX_PREFIX or gentrack_).
    #[arg(long)]
    iox_prefix: Option<String>,
}

/// What a tap does with each list, from whichever side it comes.
struct Rows {
    sink: Box<dyn Write>,
    h: Histogram<u64>,
    row: String,
    count: u64,
    limit: Option<u64>,
    last: Instant,
    io_err: Option<std::io::Error>,
}

impl Rows {
    fn done(&self) -> bool {
        self.limit.is_some_and(|c| self.count >= c)
    }

    /// Writes one list; `latency_ns` from its capture to now.
    fn take(&mut self, l: &wire::peer::TrackList, latency_ns: u64) {
        if self.done() {
            return;
        }
        self.h.record(latency_ns.max(1)).ok();
        self.row.clear();
        for t in &l.tracks {
            gentrack::mot::format_row(l.header.frame_id, t.id, [t.x, t.y, t.w, t.h], t.score, &mut self.row);
        }
        if let Err(e) = self.sink.write_all(self.row.as_bytes()).and_then(|_| self.sink.flush()) {
            self.io_err.get_or_insert(e);
        }
        self.count += 1;
        self.last = Instant::now();
    }

    /// Whether to stop: the count reached, or idle too long.
    fn stop(&mut self, a: &TapArgs) -> Result<bool> {
        if let Some(e) = self.io_err.take() {
            return Err(anyhow!(e).context("writing track rows"));
        }
        let idle = self.last.elapsed().as_secs_f64();
        Ok(self.done() || a.idle_exit.is_some_and(|i| if self.count > 0 { idle > i } else { idle > a.wait_secs }))
    }
}

pub fn tap(a: TapArgs) -> Result<()> {
    // Rows go out as they come: to the file, or to stdout without --out.
    let sink: Box<dyn Write> = match &a.out {
        Some(p) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("{}: cannot write", p.display()))?,
        )),
        None => Box::new(std::io::BufWriter::new(std::io::stdout().lock())),
    };
    let mut rows = Rows {
        sink,
        h: Histogram::<u64>::new_with_bounds(1, 600_000_000_000, 3).expect("histogram bounds"),
        row: String::new(),
        count: 0,
        limit: a.count,
        last: Instant::now(),
        io_err: None,
    };
    let (missed, dropped, source) = if a.zenoh.any() { tap_remote(&a, &mut rows)? } else { tap_local(&a, &mut rows)? };
    rows.sink.flush().context("writing track rows")?;
    if missed > 0 {
        eprintln!("gentrack tap: {missed} track lists missed (published by gentrackd, never received here)");
    }
    if dropped > 0 {
        eprintln!(
            "gentrack tap: {dropped} track lists dropped (not from gentrackd's publisher, forged, or another encoding)"
        );
    }
    if let Some(p) = &a.latency {
        let (h, us) = (&rows.h, |v: u64| v as f64 / 1000.0);
        let j = serde_json::json!({"count": rows.count, "missed": missed, "foreign": dropped, "e2e_us": {"p50": us(h.value_at_quantile(0.5)), "p99": us(h.value_at_quantile(0.99)), "p999": us(h.value_at_quantile(0.999)), "max": us(h.max())}});
        let mut f = std::fs::File::create(p).with_context(|| format!("{}: cannot write", p.display()))?;
        writeln!(f, "{j}")?;
    }
    if rows.count == 0 {
        bail!("no track list received from gentrackd on camera {} ({source})", a.camera);
    }
    Ok(())
}

/// Lists from this host's shared memory: (missed, dropped, where from).
fn tap_local(a: &TapArgs, rows: &mut Rows) -> Result<(u64, u64, String)> {
    let (node, prefix) = node(a.iox_prefix.as_deref())?;
    let svc = wire::Services::open(&node, &a.camera)?;
    let mut failed = None;
    let c = wire::peer::follow(&svc, Duration::from_millis(50), &mut |seen| match seen {
        wire::peer::Seen::List(l) => {
            rows.take(l, wire::monotonic_ns().saturating_sub(l.header.capture_ns));
            true
        }
        wire::peer::Seen::Woke(_) => match rows.stop(a) {
            Ok(stop) => !stop,
            Err(e) => {
                failed = Some(e);
                false
            }
        },
    })?;
    if let Some(e) = failed {
        return Err(e);
    }
    Ok((c.missed, c.foreign + c.unjudged + c.bad_length, format!("prefix {prefix}")))
}

/// Lists from a bridge over Zenoh: (missed, dropped, where from).
fn tap_remote(a: &TapArgs, rows: &mut Rows) -> Result<(u64, u64, String)> {
    let (session, site) = a.zenoh.open()?;
    let mut feed = wire::zenoh_link::RemoteFeed::new(
        session,
        &site,
        std::slice::from_ref(&a.camera),
        wire::zenoh_link::Topics::TracksAndStats,
    )?;
    let stop = wire::peer::stop_flag()?;
    let (mut connected, mut looked) = (false, Instant::now() - Duration::from_secs(1));
    loop {
        if looked.elapsed() >= Duration::from_millis(250) {
            looked = Instant::now();
            if feed.connected() != connected {
                connected = !connected;
                let what = if connected { "connected over zenoh" } else { "zenoh connection lost, retrying" };
                eprintln!("gentrack tap: {what}");
            }
        }
        feed.receive(Duration::from_millis(50), &mut |r| {
            rows.take(&r.list, wire::realtime_ns().saturating_sub(r.capture_realtime_ns))
        });
        if rows.stop(a)? || stop.load(std::sync::atomic::Ordering::Relaxed) {
            break;
        }
    }
    let c = feed.counts();
    let from = format!("zenoh key {}", wire::zenoh_link::key(&site, &a.camera, "tracks"));
    if c.refused > 0 && rows.count == 0 {
        bail!("{} messages on {from} refused (see the warnings above)", c.refused);
    }
    Ok((c.missed, c.refused, from))
}

#[derive(clap::Args)]
pub struct StatsArgs {
    /// Camera name.
    #[arg(long)]
    camera: String,
    /// Stop after this many snapshots.
    #[arg(long)]
    count: Option<u64>,
    /// Give up (exit status 1) when no snapshot came for this many seconds.
    #[arg(long)]
    timeout: Option<f64>,
    /// iceoryx2 global prefix (default: $GENTRACK_IOX_PREFIX or gentrack_).
    #[arg(long)]
    iox_prefix: Option<String>,
}

pub fn stats(a: StatsArgs) -> Result<()> {
    let (node, prefix) = node(a.iox_prefix.as_deref())?;
    let svc = wire::Services::open(&node, &a.camera)?;
    let sub = svc.stats.subscriber_builder().create()?;
    let listener = svc.stats_event.listener_builder().create()?;
    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let guard = waitset.attach_notification(&listener)?;
    let mut n = 0u64;
    let (mut last, mut said) = (Instant::now(), false);
    loop {
        let stop_signal = wire::wait_and_drain(&waitset, &[(&listener, &guard)], Duration::from_millis(500))?;
        if last.elapsed() > Duration::from_secs(1) && !said {
            eprintln!("gentrack stats: waiting for gentrackd on camera {} (prefix {prefix})", a.camera);
            said = true;
        }
        if a.timeout.is_some_and(|t| last.elapsed().as_secs_f64() > t) {
            bail!(
                "no stats from gentrackd on camera {} (prefix {prefix}) within {} s",
                a.camera,
                a.timeout.unwrap_or(0.0)
            );
        }
        while let Some(s) = sub.receive()? {
            last = Instant::now();
            said = false;
            let x = s.payload();
            println!(
                "{} frames {} fps {:.1} e2e p50 {:.0} us p99 {:.0} us p99.9 {:.0} us max {:.0} us | ingest p50 {:.0} us p99 {:.0} us | step p50 {:.0} us p99 {:.0} us | rejected {} missing-frames {}",
                a.camera, x.frames, x.fps, x.end_to_end.p50_us, x.end_to_end.p99_us, x.end_to_end.p999_us, x.end_to_end.max_us, x.ingest.p50_us, x.ingest.p99_us, x.step.p50_us, x.step.p99_us, x.rejected_detections, x.frames_missing
            );
            n += 1;
            if a.count.is_some_and(|c| n >= c) {
                return Ok(());
            }
        }
        if stop_signal {
            return Ok(());
        }
    }
}
