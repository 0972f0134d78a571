//! End-to-end latency of the streaming path: detector (replay) -> gentrackd -> subscriber, all
//! over real iceoryx2 services, daemons booted in-process through `gentrackd::run_all`, each
//! peer on its own thread with its own node.
//!
//! usage: e2e [--cameras N] [--frames] [--inference-us US] [--fps F] [--lists K] [--variant V] [--spin-us US]
//!            [--threads N] [--pipeline] [--floor] [--soak-every SECS]   (`e2e --help`)
//!
//! With --inference-us each detection list follows its frame after that long, as a detector's
//! inference would (the list carries the frame's capture stamp, so e2e includes that wait).
//!
//! With --soak-every, a line with the process's resident memory and the number of iceoryx2
//! files under /dev/shm is printed every SECS seconds while the run lasts (the soak test).
//!
//! With --pipeline each camera's stages run on their own threads (`DaemonConfig::pipeline`).
//!
//! With --floor no daemon runs: per camera a bare relay thread, with its own node, takes each
//! detection list off the same service with the same WaitSet wake-up and republishes its
//! header as an empty track list on the same tracks service, so the subscriber's e2e is the
//! floor of this machine's IPC under the same layout, QoS and pacing (`bench/scripts/floor.sh`
//! alternates it with the daemon).
//!
//! The detections are the synthetic crowd scene (22 walking people). With --frames every list
//! is preceded by a 1920x1080 RGB frame: 30 rendered frames are reused in turn, written into
//! the loaned shared-memory sample before the capture stamp is taken, as a camera that writes
//! into shared memory would. The e2e figure is capture stamp -> receipt by the subscriber; the
//! step figure is the same tracker run offline on one thread on the same input.

use gentrack::sim::{generate, render_frames, Scene};
use gentrack::{FrameInput, ImageView, Params, PixelFormat, Tracker, Variant};
use gentrack_wire as wire;
use gentrackd::{run_all, DaemonConfig};
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use gentrack_bench::{H, W};

fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 600_000_000_000, 3).unwrap()
}

fn us(h: &Histogram<u64>, q: f64) -> f64 {
    h.value_at_quantile(q) as f64 / 1000.0
}

#[derive(clap::Parser)]
#[command(about = "End-to-end latency: replay -> gentrackd -> subscriber over iceoryx2 (or the bare relay's floor)")]
struct Args {
    /// Cameras, each with its own detector, daemon camera and subscriber.
    #[arg(long, default_value_t = 1)]
    cameras: usize,
    /// Precede every list by a 1920x1080 RGB frame.
    #[arg(long)]
    frames: bool,
    /// Lists per second of each detector.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Lists per camera.
    #[arg(long, default_value_t = 600)]
    lists: usize,
    /// The daemon's spin before it sleeps, microseconds (default: gentrackd's).
    #[arg(long)]
    spin_us: Option<u64>,
    /// Each camera's stages on their own threads.
    #[arg(long)]
    pipeline: bool,
    /// A bare relay in the daemon's place: the floor.
    #[arg(long)]
    floor: bool,
    /// Workers for sampling and PSO.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Wait between a frame and its detections, microseconds (a detector's inference).
    #[arg(long, default_value_t = 0)]
    inference_us: u64,
    /// simple, strengthen or super.
    #[arg(long, default_value = "super")]
    variant: Variant,
    /// Print resident memory and shared-memory files every this many seconds.
    #[arg(long)]
    soak_every: Option<u64>,
}

fn main() {
    let a = <Args as clap::Parser>::parse();
    let (cameras, with_frames, fps, lists, pipeline, floor, threads, variant) =
        (a.cameras, a.frames, a.fps, a.lists, a.pipeline, a.floor, a.threads, a.variant);
    let spin_us = a.spin_us.unwrap_or(gentrackd::DEFAULT_SPIN.as_micros() as u64);
    let inference = Duration::from_micros(a.inference_us);
    let prefix = format!("gte2e{}_", std::process::id());

    let seq = Arc::new(generate(Scene::Crowd, lists, 1));
    let frames: Arc<Vec<Vec<u8>>> = Arc::new(if with_frames { render_frames(&seq, 30) } else { Vec::new() });

    // The tracker's own step time on the same input, one thread.
    let mut step = hist();
    let mut t = Tracker::new(Params::for_variant(variant), 0).unwrap();
    for (k, f) in seq.frames.iter().enumerate() {
        let image =
            with_frames.then(|| ImageView::new(&frames[k % frames.len()], W, H, W * 3, PixelFormat::Rgb8).unwrap());
        let t0 = Instant::now();
        t.step(&FrameInput {
            frame: k as u64 + 1,
            detections: &f.detections,
            image,
            image_size: Some((W as f64, H as f64)),
        });
        step.record(t0.elapsed().as_nanos() as u64).unwrap();
    }

    let cfgs: Vec<DaemonConfig> = (0..cameras)
        .map(|c| {
            let mut d = DaemonConfig::new(&format!("cam{c}"));
            d.iox_prefix = prefix.clone();
            d.variant = variant;
            d.params = Params::for_variant(variant);
            d.frame_wait = if with_frames { Duration::from_millis(50) } else { Duration::ZERO };
            d.spin = Duration::from_micros(spin_us);
            d.threads = threads;
            d.pipeline = pipeline;
            d
        })
        .collect();
    let stop = Arc::new(AtomicBool::new(false));
    let daemon = {
        let (cfgs, stop, prefix) = (cfgs.clone(), stop.clone(), prefix.clone());
        std::thread::spawn(move || {
            if !floor {
                return run_all(&cfgs, &stop).unwrap();
            }
            let relays: Vec<_> = (0..cameras)
                .map(|c| {
                    let (prefix, stop) = (prefix.clone(), stop.clone());
                    std::thread::spawn(move || relay(&prefix, &format!("cam{c}"), &stop))
                })
                .collect();
            relays.into_iter().for_each(|r| r.join().unwrap());
            Vec::new()
        })
    };
    let taps: Vec<_> = (0..cameras)
        .map(|c| {
            let prefix = prefix.clone();
            std::thread::spawn(move || tap(&prefix, &format!("cam{c}"), lists))
        })
        .collect();
    let soak_every = a.soak_every;
    let shm_before = shm_files(&prefix);
    let soak_done = Arc::new(AtomicBool::new(false));
    let soak = soak_every.map(|secs| {
        let (done, prefix) = (soak_done.clone(), prefix.clone());
        std::thread::spawn(move || {
            let t0 = Instant::now();
            let mut next = secs;
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(200));
                if t0.elapsed().as_secs() >= next {
                    println!(
                        "soak t={:>5}s rss={:>7} KiB shm_files={}",
                        t0.elapsed().as_secs(),
                        rss_kib(),
                        shm_files(&prefix)
                    );
                    next += secs;
                }
            }
        })
    });
    let replays: Vec<_> = (0..cameras)
        .map(|c| {
            let (prefix, seq, frames) = (prefix.clone(), seq.clone(), frames.clone());
            std::thread::spawn(move || {
                gentrack_bench::paced_detector(&prefix, &format!("cam{c}"), &seq, &frames, fps, inference)
            })
        })
        .collect();
    for r in replays {
        r.join().unwrap();
    }
    let mut e2e = hist();
    let mut received = 0;
    let mut gaps = 0;
    for t in taps {
        let (h, n, g) = t.join().unwrap();
        e2e.add(&h).unwrap();
        received += n;
        gaps += g;
    }
    stop.store(true, Ordering::Relaxed);
    let sums = daemon.join().unwrap();
    soak_done.store(true, Ordering::Relaxed);
    if let Some(s) = soak {
        s.join().unwrap();
        println!("soak end: rss={} KiB; iceoryx2 files under /dev/shm with this run's prefix: before {shm_before}, after all ports closed {}", rss_kib(), shm_files(&prefix));
    }
    wire::remove_prefix_files(&prefix);
    let tracked: u64 = sums.iter().map(|s| s.frames).sum();
    let missing: u64 = sums.iter().map(|s| s.frames_missing).sum();
    let worst = |f: &dyn Fn(&gentrackd::RunSummary) -> f64| sums.iter().map(f).fold(0.0, f64::max);
    let (d50, d99) = (worst(&|s| s.end_to_end.p50_us), worst(&|s| s.end_to_end.p99_us));
    let (i50, i99) = (worst(&|s| s.ingest.p50_us), worst(&|s| s.ingest.p99_us));
    let (s50, s99) = (worst(&|s| s.step.p50_us), worst(&|s| s.step.p99_us));
    let p50 = worst(&|s| s.prepare.p50_us);
    let (f50, f99) = (worst(&|s| s.full_step.p50_us), worst(&|s| s.full_step.p99_us));
    let (q50, q99) = (worst(&|s| s.queue.p50_us), worst(&|s| s.queue.p99_us));
    let (u50, u99) = (worst(&|s| s.publish.p50_us), worst(&|s| s.publish.p99_us));
    println!("| stages | cameras | frames | fps | sent | received | tracked | gaps | no-frame | daemon e2e p50 | p99 | ingest p50 | p99 | daemon step p50 | p99 | ahead p50 | whole step at fps p50 | p99 | subscriber p50 | p99 | p99.9 | max | offline step p50 | p99 | queue p50 | p99 | publish p50 | p99 |");
    println!(
        "| {} | {cameras} | {} | {fps} | {} | {received} | {tracked} | {gaps} | {missing} | {d50:.0} | {d99:.0} | {i50:.0} | {i99:.0} | {s50:.0} | {s99:.0} | {p50:.0} | {f50:.0} | {f99:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {q50:.0} | {q99:.0} | {u50:.0} | {u99:.0} |",
        if floor {
            "floor (bare relay)"
        } else if pipeline {
            "pipelined"
        } else {
            "inline"
        },
        if with_frames { "1920x1080 RGB" } else { "none" },
        lists * cameras,
        us(&e2e, 0.5),
        us(&e2e, 0.99),
        us(&e2e, 0.999),
        e2e.max() as f64 / 1000.0,
        us(&step, 0.5),
        us(&step, 0.99),
    );
}

fn node(prefix: &str) -> Node<ipc::Service> {
    wire::create_node::<ipc::Service>(prefix).unwrap()
}

/// The floor's relay: every detection list of `camera` republished at once as an empty track
/// list with its capture stamp, woken by the same WaitSet as the daemon, until `stop`.
fn relay(prefix: &str, camera: &str, stop: &AtomicBool) {
    let node = node(prefix);
    let svc = wire::Services::open(&node, camera).unwrap();
    let sub = svc.detections.subscriber_builder().create().unwrap();
    let listener = svc.detections_event.listener_builder().create().unwrap();
    let publisher = svc.tracks.publisher_builder().initial_max_slice_len(wire::MAX_DETECTIONS).create().unwrap();
    let notifier = svc.tracks_event.notifier_builder().create().unwrap();
    let ws = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
    let g = ws.attach_notification(&listener).unwrap();
    let mut sequence = 0;
    while !stop.load(Ordering::Relaxed) {
        wire::wait_and_drain(&ws, &[(&listener, &g)], Duration::from_millis(100)).unwrap();
        while let Some(d) = sub.receive().unwrap() {
            let h = *d.user_header();
            sequence += 1;
            let mut s = publisher.loan_slice_uninit(0).unwrap().write_from_fn(|_| wire::WireTrack::default());
            *s.user_header_mut() = wire::TrackListHeader {
                frame_id: h.frame_id,
                capture_ns: h.capture_ns,
                publish_ns: wire::monotonic_ns(),
                sequence,
                stream_epoch: 1,
            };
            s.send().unwrap();
            notifier.notify().unwrap();
        }
    }
}

fn tap(prefix: &str, camera: &str, lists: usize) -> (Histogram<u64>, usize, u64) {
    let node = node(prefix);
    let svc = wire::Services::open(&node, camera).unwrap();
    let sub = svc.tracks.subscriber_builder().create().unwrap();
    let listener = svc.tracks_event.listener_builder().create().unwrap();
    let ws = WaitSetBuilder::new().create::<ipc::Service>().unwrap();
    let g = ws.attach_notification(&listener).unwrap();
    let mut h = hist();
    let (mut n, mut gaps, mut last_seq) = (0usize, 0u64, None::<u64>);
    let mut idle = Instant::now();
    while n < lists && idle.elapsed() < Duration::from_secs(10) {
        ws.wait_and_process_once_with_timeout(
            |id| {
                if id.has_event_from(&g) {
                    let _ = listener.try_wait(|_| {});
                }
                CallbackProgression::Continue
            },
            Duration::from_millis(100),
        )
        .unwrap();
        while let Some(s) = sub.receive().unwrap() {
            let now = wire::monotonic_ns();
            let hd = *s.user_header();
            h.record(now.saturating_sub(hd.capture_ns).max(1)).unwrap();
            if let Some(l) = last_seq {
                gaps += hd.sequence - l - 1;
            }
            last_seq = Some(hd.sequence);
            n += 1;
            idle = Instant::now();
        }
    }
    (h, n, gaps)
}

/// Resident memory of this process in KiB: (total, anonymous, shared memory). Shared memory
/// grows while the publishers' pools are first touched, then stays; anonymous memory is the
/// heap, where a leak would show.
fn rss_kib() -> String {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let get = |k: &str| {
        s.lines().find(|l| l.starts_with(k)).and_then(|l| l.split_whitespace().nth(1)).unwrap_or("0").to_string()
    };
    format!("{} anon={} shmem={}", get("VmRSS:"), get("RssAnon:"), get("RssShmem:"))
}

/// Files under /dev/shm whose name starts with `prefix`.
fn shm_files(prefix: &str) -> usize {
    wire::shm_files(prefix).len()
}
