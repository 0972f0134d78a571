//! Faults: bad input on the wire, a detector killed mid-stream and restarted, a stuck
//! subscriber, and a daemon killed and started again. Each test has its own iceoryx2 prefix.

mod common;
use common::*;

use gentrack_wire as wire;
use gentrackd::{run, DaemonConfig};
use iceoryx2::prelude::*;
use std::process::Stdio;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn start(cfg: DaemonConfig) -> (Arc<AtomicBool>, std::thread::JoinHandle<gentrackd::RunSummary>) {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    (stop, std::thread::spawn(move || run(&cfg, &s).expect("daemon run")))
}

fn until(what: &str, limit: Duration, mut f: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !f() {
        assert!(t0.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn det(x: f64, y: f64, w: f64, h: f64, score: f64) -> wire::WireDetection {
    wire::WireDetection { x, y, w, h, score, class_id: 1, _pad: 0 }
}

#[test]
fn bad_input_on_the_wire_is_rejected_and_counted() {
    bad_input_is_rejected_and_counted(false);
}

#[test]
fn bad_input_is_rejected_and_counted_by_pipelined_stages() {
    bad_input_is_rejected_and_counted(true);
}

fn bad_input_is_rejected_and_counted(pipeline: bool) {
    let p = prefix(if pipeline { "badp" } else { "bad" });
    let mut cfg = DaemonConfig::new("bad");
    cfg.iox_prefix = p.clone();
    cfg.pipeline = pipeline;
    cfg.max_detections = 5;
    cfg.frame_wait = Duration::from_millis(20);
    let (stop, daemon) = start(cfg);
    let node = wire::create_node::<ipc::Service>(&p).unwrap();
    let svc = wire::Services::open(&node, "bad").unwrap();
    let dp = svc.detections.publisher_builder().initial_max_slice_len(64).create().unwrap();
    let dn = svc.detections_event.notifier_builder().create().unwrap();
    let fp = svc.frames.publisher_builder().initial_max_slice_len(1024).create().unwrap();
    let fnote = svc.frames_event.notifier_builder().create().unwrap();
    let tracks = svc.tracks.subscriber_builder().create().unwrap();
    until("daemon", Duration::from_secs(20), || svc.detections.dynamic_config().number_of_subscribers() > 0);
    let send = |id: u64, items: &[wire::WireDetection]| {
        let mut s = dp.loan_slice_uninit(items.len()).unwrap();
        *s.user_header_mut() = wire::DetectionListHeader {
            frame_id: id,
            capture_ns: wire::monotonic_ns(),
            image_width: 640,
            image_height: 480,
        };
        s.write_from_slice(items).send().unwrap();
        dn.notify().unwrap();
        std::thread::sleep(Duration::from_millis(30));
    };
    let send_frame = |id: u64, w: u32, h: u32, stride: u32, fmt: u32, len: usize| {
        let mut s = fp.loan_slice_uninit(len).unwrap();
        *s.user_header_mut() = wire::FrameHeader {
            frame_id: id,
            capture_ns: wire::monotonic_ns(),
            width: w,
            height: h,
            stride,
            pixel_format: fmt,
        };
        s.write_from_fn(|i| (i % 251) as u8).send().unwrap();
        fnote.notify().unwrap();
    };
    let good = det(100.0, 100.0, 40.0, 80.0, 0.9);
    send(1, &[good]);
    send_frame(2, 16, 16, 48, 2, 100); // shorter than 16 rows of 48 bytes
    send_frame(2, 16, 16, 16, 77, 256); // unknown pixel format
    send(
        2,
        &[
            det(f64::NAN, 1.0, 1.0, 1.0, 0.9),
            det(1.0, 1.0, 1.0, f64::INFINITY, 0.9),
            det(1.0, 1.0, -4.0, 1.0, 0.9),
            det(1.0, 1.0, 10.0, 10.0, 3.0),
            det(90000.0, 1.0, 10.0, 10.0, 0.5),
            good,
            good,
            good,
        ],
    );
    send(2, &[good]); // repeated id
    send(5, &[good]); // jump: 3 and 4 missing
    send(1, &[good]); // went back: a restarted detector
    std::thread::sleep(Duration::from_millis(100));
    // Read before the daemon leaves: unread samples go with their publisher.
    let mut lists = Vec::new();
    while let Some(s) = tracks.receive().unwrap() {
        lists.push(s.user_header().frame_id);
    }
    stop.store(true, Ordering::Relaxed);
    let sum = daemon.join().unwrap();
    let r = sum.rejections;
    assert_eq!((r.non_finite, r.bad_size, r.bad_score, r.out_of_image), (2, 1, 1, 1), "{r:?}");
    assert_eq!(r.too_many, 3, "{r:?}");
    assert_eq!((r.duplicate_frame, r.frame_gap, r.stream_restart), (1, 2, 1), "{r:?}");
    assert_eq!((r.bad_frame, r.unknown_pixel_format), (1, 1), "{r:?}");
    assert_eq!(sum.frames, 4, "lists 1, 2, 5 and the restarted 1 are tracked");
    assert_eq!(sum.frames_missing, 4, "no list had a usable frame");
    assert_eq!(lists, [1, 2, 5, 1]);
}

/// One line of the daemon's statistics for `camera`, from `gentrack stats`.
fn stats_once(camera: &str, prefix: &str) -> String {
    let o = bin().args(["stats", "--camera", camera, "--iox-prefix", prefix, "--count", "1"]).output().unwrap();
    assert!(o.status.success());
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// The frames the daemon for `camera` has tracked so far, from its statistics.
fn frames_tracked(camera: &str, prefix: &str) -> u64 {
    let line = stats_once(camera, prefix);
    let after = line.split("frames ").nth(1).unwrap_or_else(|| panic!("no frame count in {line:?}"));
    after.split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap()
}

#[test]
fn killed_detector_is_noticed_and_a_restarted_one_is_served() {
    let p = prefix("kill");
    let mut cfg = DaemonConfig::new("k");
    cfg.iox_prefix = p.clone();
    cfg.stats_interval = Duration::from_millis(100);
    let (stop, daemon) = start(cfg);
    let first = bin()
        .args(["replay", "--sim", "crowd", "--sim-frames", "3000", "--camera", "k", "--iox-prefix", &p, "--fps", "200"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Killed once the daemon has tracked some of its lists (making 3000 sim frames first can
    // take longer than any fixed wait on a loaded machine).
    let start_wait = std::time::Instant::now();
    while frames_tracked("k", &p) == 0 {
        assert!(start_wait.elapsed() < Duration::from_secs(60), "the first detector was never tracked");
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_millis(300));
    signal(&first, rustix::process::Signal::KILL);
    assert!(!wait(first, Duration::from_secs(10)).success());
    std::thread::sleep(Duration::from_millis(500));
    // The restarted detector starts again from frame 1: a new stream.
    let second = bin()
        .args(["replay", "--sim", "barn", "--sim-frames", "40", "--camera", "k", "--iox-prefix", &p, "--fps", "200"])
        .spawn()
        .unwrap();
    assert!(wait(second, Duration::from_secs(60)).success());
    std::thread::sleep(Duration::from_millis(300));
    stop.store(true, Ordering::Relaxed);
    let sum = daemon.join().unwrap();
    assert!(sum.dead_nodes_cleaned >= 1, "the killed detector's node was not cleaned: {sum:?}");
    assert_eq!(sum.rejections.stream_restart, 1, "{sum:?}");
    assert!(sum.frames >= 41, "{sum:?}");
    assert_eq!(sum.frames, sum.published);
}

#[test]
fn a_stuck_subscriber_delays_nobody_and_its_losses_are_counted() {
    let p = prefix("slow");
    let mut cfg = DaemonConfig::new("s");
    cfg.iox_prefix = p.clone();
    let (stop, daemon) = start(cfg);
    let node = wire::create_node::<ipc::Service>(&p).unwrap();
    let svc = wire::Services::open(&node, "s").unwrap();
    let stuck = svc.tracks.subscriber_builder().create().unwrap(); // never reads until the end
    let d = std::env::temp_dir().join(format!("gentrack-slow-{}", std::process::id()));
    let n = wire::TRACK_BUFFER + 200;
    let tap = bin()
        .args(["tap", "--camera", "s", "--iox-prefix", &p, "--count", &n.to_string(), "--idle-exit", "20", "--latency"])
        .arg(&d)
        .spawn()
        .unwrap();
    let replay = bin()
        .args([
            "replay",
            "--sim",
            "crowd",
            "--sim-frames",
            &n.to_string(),
            "--camera",
            "s",
            "--iox-prefix",
            &p,
            "--max",
            "--wait-taps",
            "2",
        ])
        .spawn()
        .unwrap();
    assert!(wait(replay, Duration::from_secs(60)).success());
    assert!(wait(tap, Duration::from_secs(60)).success());
    let lat: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&d).unwrap()).unwrap();
    assert_eq!(lat["count"], n, "the live subscriber got every list");
    assert_eq!(lat["missed"], 0);
    // The stuck subscriber kept only its newest lists; the sequence numbers show what it lost.
    let mut seqs = Vec::new();
    while let Some(s) = stuck.receive().unwrap() {
        seqs.push(s.user_header().sequence);
    }
    stop.store(true, Ordering::Relaxed);
    let sum = daemon.join().unwrap();
    assert_eq!(sum.published, n as u64, "the daemon was not held up");
    assert_eq!(seqs.len(), wire::TRACK_BUFFER);
    assert_eq!(seqs[0], (n - wire::TRACK_BUFFER) as u64, "oldest kept list");
}

#[test]
fn a_killed_daemon_restarts_and_peers_reconnect() {
    let p = prefix("dk");
    let d1 = daemon_bin().args(["--camera", "dk", "--iox-prefix", &p]).stderr(Stdio::null()).spawn().unwrap();
    assert!(stats_once("dk", &p).contains("frames 0"));
    signal(&d1, rustix::process::Signal::KILL);
    let _ = wait(d1, Duration::from_secs(10));
    let d2 = daemon_bin().args(["--camera", "dk", "--iox-prefix", &p]).stderr(Stdio::null()).spawn().unwrap();
    let dir = std::env::temp_dir().join(format!("gentrack-dk-{}", std::process::id()));
    let tap = bin()
        .args(["tap", "--camera", "dk", "--iox-prefix", &p, "--count", "30", "--idle-exit", "20", "--out"])
        .arg(&dir)
        .spawn()
        .unwrap();
    let replay = bin()
        .args([
            "replay",
            "--sim",
            "crowd",
            "--sim-frames",
            "30",
            "--camera",
            "dk",
            "--iox-prefix",
            &p,
            "--fps",
            "100",
            "--wait-taps",
            "1",
        ])
        .spawn()
        .unwrap();
    assert!(wait(replay, Duration::from_secs(60)).success());
    assert!(wait(tap, Duration::from_secs(60)).success());
    let rows = std::fs::read_to_string(&dir).unwrap();
    assert!(rows.lines().any(|l| l.starts_with("30,")), "the restarted daemon served the last frame");
    signal(&d2, rustix::process::Signal::TERM);
    assert!(wait(d2, Duration::from_secs(20)).success());
}

/// Regression (found by the soak run): frames that arrive well ahead of their detection lists
/// used to exhaust the subscriber's borrowed samples, and the receive error stopped the daemon.
#[test]
fn frames_far_ahead_of_their_lists_do_not_stop_the_daemon() {
    frames_far_ahead_do_not_stop_the_daemon(false);
}

/// The same with the stages on their own threads, where frames wait in a channel besides the
/// tracking stage and the ingest thread must still stay within the borrow limit.
#[test]
fn frames_far_ahead_do_not_stop_pipelined_stages() {
    frames_far_ahead_do_not_stop_the_daemon(true);
}

fn frames_far_ahead_do_not_stop_the_daemon(pipeline: bool) {
    let p = prefix(if pipeline { "borrowp" } else { "borrow" });
    let mut cfg = DaemonConfig::new("b");
    cfg.iox_prefix = p.clone();
    cfg.pipeline = pipeline;
    cfg.frame_wait = Duration::from_millis(50);
    let (stop, daemon) = start(cfg);
    let node = wire::create_node::<ipc::Service>(&p).unwrap();
    let svc = wire::Services::open(&node, "b").unwrap();
    let fp = svc.frames.publisher_builder().initial_max_slice_len(64 * 64).max_loaned_samples(4).create().unwrap();
    let fnote = svc.frames_event.notifier_builder().create().unwrap();
    let dp = svc.detections.publisher_builder().initial_max_slice_len(4).create().unwrap();
    let dn = svc.detections_event.notifier_builder().create().unwrap();
    until("daemon", Duration::from_secs(20), || svc.frames.dynamic_config().number_of_subscribers() > 0);
    for id in 1..=40u64 {
        let mut s = fp.loan_slice_uninit(64 * 64).unwrap();
        *s.user_header_mut() = wire::FrameHeader {
            frame_id: id,
            capture_ns: wire::monotonic_ns(),
            width: 64,
            height: 64,
            stride: 64,
            pixel_format: 1,
        };
        s.write_from_fn(|i| (i % 200) as u8).send().unwrap();
        fnote.notify().unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    for id in 1..=40u64 {
        let mut s = dp.loan_slice_uninit(1).unwrap();
        *s.user_header_mut() = wire::DetectionListHeader {
            frame_id: id,
            capture_ns: wire::monotonic_ns(),
            image_width: 64,
            image_height: 64,
        };
        s.write_from_slice(&[det(10.0, 10.0, 8.0, 16.0, 0.9)]).send().unwrap();
        dn.notify().unwrap();
    }
    std::thread::sleep(Duration::from_millis(600));
    stop.store(true, Ordering::Relaxed);
    let sum = daemon.join().unwrap();
    assert_eq!(sum.frames, 40, "{sum:?}");
    assert!(sum.frames_evicted > 0, "{sum:?}");
}
