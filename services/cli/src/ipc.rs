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
    let config = wire::config(&prefix).map_err(|e| anyhow!(e))?;
    let node = NodeBuilder::new().config(&config).create::<ipc::Service>().context("creating the iceoryx2 node")?;
    Ok((node, prefix))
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
    /// Give up waiting for subscribers after this many seconds.
    #[arg(long, default_value_t = 30.0)]
    wait_secs: f64,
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
    let (node, _) = node(a.iox_prefix.as_deref())?;
    let svc = wire::Services::open(&node, &a.camera).map_err(|e| anyhow!(e))?;
    let det_pub = svc
        .detections
        .publisher_builder()
        .initial_max_slice_len(wire::MAX_DETECTIONS)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()?;
    let det_note = svc.detections_event.notifier_builder().create()?;
    let with_frames = a.frames.is_some() || sim.is_some();
    let frame_bytes = sim.as_ref().map(|s| s.width * s.height * 3).unwrap_or(1920 * 1080 * 3);
    let frame_pub = svc
        .frames
        .publisher_builder()
        .initial_max_slice_len(frame_bytes)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .max_loaned_samples(2)
        .create()?;
    let frame_note = svc.frames_event.notifier_builder().create()?;
    // Wait for the daemon (and taps) so nothing is published into the void.
    let t0 = Instant::now();
    while svc.detections.dynamic_config().number_of_subscribers() == 0
        || svc.tracks.dynamic_config().number_of_subscribers() < a.wait_taps
    {
        if t0.elapsed().as_secs_f64() > a.wait_secs {
            bail!("no daemon subscribed to {} within {} s", wire::service_name(&a.camera, "detections"), a.wait_secs);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let period = if a.max { Duration::ZERO } else { Duration::from_secs_f64(1.0 / a.fps.max(0.001)) };
    let start = Instant::now();
    let mut buf = Vec::new();
    for (k, frame_dets) in dets.iter().enumerate() {
        let frame_id = k as u64 + 1;
        let due = start + period * k as u32;
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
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
                let s = frame_pub.loan_slice_uninit(data.len())?;
                let mut s = s.write_from_slice(&data);
                capture_ns = wire::monotonic_ns();
                *s.user_header_mut() =
                    wire::FrameHeader { frame_id, capture_ns, width: w, height: h, stride, pixel_format: fmt as u32 };
                s.send()?;
                frame_note.notify()?;
                have_frame = true;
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
    Ok(())
}

#[derive(clap::Args)]
pub struct TapArgs {
    /// Camera name.
    #[arg(long)]
    camera: String,
    /// Write MOTChallenge result rows here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Stop after this many track lists.
    #[arg(long)]
    count: Option<u64>,
    /// Stop after this many seconds without a track list (once one has arrived).
    #[arg(long)]
    idle_exit: Option<f64>,
    /// Write {"count", "missed", "e2e_us": {"p50","p99","p999","max"}} here (latency from the
    /// capture stamp to receipt; missed = lists lost to this subscriber's queue overflowing).
    #[arg(long)]
    latency: Option<PathBuf>,
    /// iceoryx2 global prefix (default: $GENTRACK_IOX_PREFIX or gentrack_).
    #[arg(long)]
    iox_prefix: Option<String>,
}

pub fn tap(a: TapArgs) -> Result<()> {
    let (node, _) = node(a.iox_prefix.as_deref())?;
    let svc = wire::Services::open(&node, &a.camera).map_err(|e| anyhow!(e))?;
    let sub = svc.tracks.subscriber_builder().create()?;
    let listener = svc.tracks_event.listener_builder().create()?;
    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let guard = waitset.attach_notification(&listener)?;
    let mut h = Histogram::<u64>::new_with_bounds(1, 600_000_000_000, 3).expect("histogram bounds");
    let mut out = String::new();
    let mut count = 0u64;
    let mut last = Instant::now();
    let mut seen_any = false;
    let (mut missed, mut last_seq) = (0u64, None::<u64>);
    'outer: loop {
        let stop_signal = wire::wait_and_drain(&waitset, &[(&listener, &guard)], Duration::from_millis(50))
            .map_err(|e| anyhow!(e))?;
        while let Some(s) = sub.receive()? {
            let now = wire::monotonic_ns();
            let hd = *s.user_header();
            h.record(now.saturating_sub(hd.capture_ns).max(1)).ok();
            // The daemon numbers its lists; a gap is what this subscriber missed (its queue
            // overflowed) and a step back is a restarted daemon.
            if let Some(prev) = last_seq {
                if hd.sequence > prev {
                    missed += hd.sequence - prev - 1;
                }
            }
            last_seq = Some(hd.sequence);
            for t in s.payload() {
                gentrack::mot::format_row(hd.frame_id, t.id, [t.x, t.y, t.w, t.h], t.score, &mut out);
            }
            count += 1;
            seen_any = true;
            last = Instant::now();
            if a.count.is_some_and(|c| count >= c) {
                break 'outer;
            }
        }
        if stop_signal {
            break;
        }
        if let Some(idle) = a.idle_exit {
            if seen_any && last.elapsed().as_secs_f64() > idle
                || !seen_any && last.elapsed().as_secs_f64() > idle.max(30.0)
            {
                break;
            }
        }
    }
    if missed > 0 {
        eprintln!("gentrack tap: {missed} track lists missed (this subscriber fell behind)");
    }
    if let Some(p) = &a.out {
        std::fs::write(p, &out).with_context(|| format!("{}: cannot write", p.display()))?;
    }
    if let Some(p) = &a.latency {
        let us = |v: u64| v as f64 / 1000.0;
        let j = serde_json::json!({"count": count, "missed": missed, "e2e_us": {"p50": us(h.value_at_quantile(0.5)), "p99": us(h.value_at_quantile(0.99)), "p999": us(h.value_at_quantile(0.999)), "max": us(h.max())}});
        let mut f = std::fs::File::create(p).with_context(|| format!("{}: cannot write", p.display()))?;
        writeln!(f, "{j}")?;
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct StatsArgs {
    /// Camera name.
    #[arg(long)]
    camera: String,
    /// Stop after this many snapshots.
    #[arg(long)]
    count: Option<u64>,
    /// iceoryx2 global prefix (default: $GENTRACK_IOX_PREFIX or gentrack_).
    #[arg(long)]
    iox_prefix: Option<String>,
}

pub fn stats(a: StatsArgs) -> Result<()> {
    let (node, _) = node(a.iox_prefix.as_deref())?;
    let svc = wire::Services::open(&node, &a.camera).map_err(|e| anyhow!(e))?;
    let sub = svc.stats.subscriber_builder().create()?;
    let listener = svc.stats_event.listener_builder().create()?;
    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let guard = waitset.attach_notification(&listener)?;
    let mut n = 0u64;
    loop {
        let stop_signal = wire::wait_and_drain(&waitset, &[(&listener, &guard)], Duration::from_millis(500))
            .map_err(|e| anyhow!(e))?;
        while let Some(s) = sub.receive()? {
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
