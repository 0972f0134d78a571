//! Hostile and overloaded peers, one regression test per case an adversarial probe found: a
//! forged element count, an emptied management file, a flood, silent loss, counters that wrap,
//! forged track lists, and configuration that passed its check but could not run. Each peer
//! here is a real process or a real iceoryx2 port writing the bytes a hostile peer would.

mod common;
use common::*;

use gentrack_wire as wire;
use gentrackd::{run, DaemonConfig};
use iceoryx2::prelude::*;
use std::io::Read;
use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn until(what: &str, limit: Duration, mut f: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !f() {
        assert!(t0.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn det(x: f64, y: f64) -> wire::WireDetection {
    wire::WireDetection { x, y, w: 40.0, h: 80.0, score: 0.9, class_id: 1, _pad: 0 }
}

/// A gentrackd process on its own prefix, its stderr collected.
struct DaemonProcess {
    child: Child,
}

impl DaemonProcess {
    fn start(p: &str, camera: &str, extra: &[&str]) -> Self {
        let child = daemon_bin()
            .args(["--camera", camera, "--iox-prefix", p])
            .args(extra)
            .env("RUST_LOG", "info")
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        DaemonProcess { child }
    }

    fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    fn alive(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }

    fn rss_kib(&self) -> u64 {
        let s = std::fs::read_to_string(format!("/proc/{}/status", self.pid())).unwrap_or_default();
        s.lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
            .unwrap_or(0)
    }

    /// SIGTERM, then the exit status (the watchdog fails the test if it hangs) and the log.
    fn terminate(mut self, limit: Duration) -> (std::process::ExitStatus, Duration, String) {
        let t0 = Instant::now();
        rustix::process::kill_process(
            rustix::process::Pid::from_raw(self.pid()).unwrap(),
            rustix::process::Signal::TERM,
        )
        .unwrap();
        let mut err = self.child.stderr.take().unwrap();
        let status = wait(self.child, limit);
        let took = t0.elapsed();
        let mut log = String::new();
        err.read_to_string(&mut log).unwrap();
        (status, took, log)
    }
}

/// The peer side: a node of its own on the test's prefix.
struct Peer {
    node: Node<ipc::Service>,
}

impl Peer {
    fn new(p: &str) -> Self {
        Peer { node: wire::create_node::<ipc::Service>(p).unwrap() }
    }

    fn services(&self, camera: &str) -> wire::Services {
        wire::Services::open(&self.node, camera).unwrap()
    }
}

/// The latest stats snapshot of `camera`, waiting for one that satisfies `ok`.
fn stats_until(
    svc: &wire::Services,
    limit: Duration,
    ok: impl Fn(&wire::StatsSnapshot) -> bool,
) -> wire::StatsSnapshot {
    let sub = svc.stats.subscriber_builder().create().unwrap();
    let t0 = Instant::now();
    let mut last = None;
    loop {
        while let Some(s) = sub.receive().unwrap() {
            last = Some(*s.payload());
        }
        if let Some(s) = last.filter(|s| ok(s)) {
            return s;
        }
        assert!(t0.elapsed() < limit, "no stats snapshot as wanted within {limit:?}; last {last:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn send_list(
    dp: &iceoryx2::port::publisher::Publisher<ipc::Service, [wire::WireDetection], wire::DetectionListHeader>,
    id: u64,
    items: &[wire::WireDetection],
    forged: Option<u64>,
) {
    let mut s = dp.loan_slice_uninit(items.len()).unwrap().write_from_slice(items);
    *s.user_header_mut() =
        wire::DetectionListHeader { frame_id: id, capture_ns: wire::monotonic_ns(), image_width: 64, image_height: 64 };
    if let Some(c) = forged {
        wire::checked::forge_element_count(&mut s, c);
    }
    s.send().unwrap();
}

/// Case 1, a crash: a frame sample whose element count is forged to u64::MAX after loaning 64
/// bytes, its header claiming 4294967295 x 4294967295 Gray8, then a list for it (and the same
/// at 65535 x 65535, and a list with a forged count) once killed the daemon with SIGSEGV when
/// a track was born on it. Now each is dropped unread and counted.
#[test]
fn forged_element_count_does_not_crash_the_daemon() {
    forged_element_count(&[]);
}

#[test]
fn forged_element_count_does_not_crash_pipelined_stages() {
    forged_element_count(&["--pipeline"]);
}

fn forged_element_count(mode: &[&str]) {
    let p = prefix(if mode.is_empty() { "forge" } else { "forgep" });
    let mut args = vec!["--frame-wait-ms", "200"];
    args.extend_from_slice(mode);
    let mut d = DaemonProcess::start(&p, "f", &args);
    let peer = Peer::new(&p);
    let svc = peer.services("f");
    let fp = svc.frames.publisher_builder().initial_max_slice_len(64).create().unwrap();
    let fnote = svc.frames_event.notifier_builder().create().unwrap();
    let dp = svc.detections.publisher_builder().initial_max_slice_len(8).create().unwrap();
    let dn = svc.detections_event.notifier_builder().create().unwrap();
    until("daemon", Duration::from_secs(20), || svc.frames.dynamic_config().number_of_subscribers() > 0);
    let forged_frame = |id: u64, side: u32| {
        let mut s = fp.loan_slice_uninit(64).unwrap().write_from_fn(|i| i as u8);
        *s.user_header_mut() = wire::FrameHeader {
            frame_id: id,
            capture_ns: wire::monotonic_ns(),
            width: side,
            height: side,
            stride: side,
            pixel_format: wire::WirePixelFormat::Gray8 as u32,
        };
        wire::checked::forge_element_count(&mut s, u64::MAX);
        s.send().unwrap();
        fnote.notify().unwrap();
    };
    // Twice each, so a list meets its frame and a track is born and sees it again.
    for (id, side) in [(1, u32::MAX), (2, u32::MAX), (3, 65535), (4, 65535)] {
        forged_frame(id, side);
        send_list(&dp, id, &[det(10.0, 10.0)], None);
        dn.notify().unwrap();
        std::thread::sleep(Duration::from_millis(30));
    }
    send_list(&dp, 5, &[det(10.0, 10.0)], Some(u64::MAX));
    send_list(&dp, 6, &[det(10.0, 10.0)], Some(5000));
    send_list(&dp, 7, &[det(10.0, 10.0)], None);
    dn.notify().unwrap();
    let st = stats_until(&svc, Duration::from_secs(20), |s| s.frames >= 5);
    assert!(d.alive(), "the daemon died");
    assert_eq!(st.rejections.bad_length, 6, "4 frames and 2 lists forged: {:?}", st.rejections);
    assert_eq!(st.frames, 5, "lists 1-4 and 7 tracked (without their frames)");
    let (status, _, log) = d.terminate(Duration::from_secs(20));
    assert!(status.success(), "{status:?}\n{log}");
    assert!(log.contains("more elements than its publisher could loan"), "{log}");
}

fn management_file(p: &str) -> std::path::PathBuf {
    let files = wire::node::management_files(p);
    assert_eq!(files.len(), 1, "{files:?}");
    files[0].clone()
}

/// Case 2, a hang: iceoryx2 makes the prefix's management file world-writable, and another
/// user emptying it left every new node on the prefix blocked for ever. The file is now owner
/// only, so the other user cannot; and when it is emptied anyway (by its owner), a new node
/// fails at once with a message that says what to do instead of hanging.
#[test]
fn emptied_management_file_neither_hangs_nor_can_be_emptied_by_another_user() {
    let p = prefix("mgmt");
    let d = DaemonProcess::start(&p, "m", &[]);
    let peer = Peer::new(&p);
    let svc = peer.services("m");
    until("daemon", Duration::from_secs(20), || svc.detections.dynamic_config().number_of_subscribers() > 0);
    let file = management_file(&p);
    let root = rustix::process::geteuid().is_root();
    let setpriv = std::path::Path::new("/usr/bin/setpriv").exists();
    if root && setpriv {
        let o = std::process::Command::new("setpriv")
            .args(["--reuid=65534", "--regid=65534", "--clear-groups", "truncate", "-s", "0"])
            .arg(&file)
            .output()
            .unwrap();
        assert!(!o.status.success(), "another user emptied {}", file.display());
        assert!(std::fs::metadata(&file).unwrap().len() > 0);
    } else {
        eprintln!("skipping the other-user half: needs root and /usr/bin/setpriv");
    }
    // Emptied by its owner: a new node refuses at once, naming the file.
    std::fs::File::create(&file).unwrap();
    let o = bin().args(["stats", "--camera", "m", "--iox-prefix", &p, "--count", "1"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("management file") && err.contains(&*file.to_string_lossy()), "{err}");
    // The running daemon goes on, and stops cleanly.
    let (status, _, log) = d.terminate(Duration::from_secs(20));
    assert!(status.success(), "{log}");
}

/// Case 3, an unbounded queue: three publishers flooding lists as fast as they can once grew
/// the daemon's heap by half a gigabyte a second, starved its stats and made SIGTERM take 24 s.
/// Now the pending queue is bounded, stats keep coming, and SIGTERM ends the flood at once
/// (the 1 s figure is bench/README's; here a hang fails).
///
/// The publishers flood in bursts of 40 ms with 10 ms pauses: iceoryx2 0.10's subscriber takes
/// each sample from the first of its connections that holds one, so while the stream's owner
/// floods without a pause the other two wait in their own (overflowing) buffers and are never
/// read, let alone counted as foreign; with unbroken floods the count depended on which
/// publisher connected first.
#[test]
fn a_flood_is_bounded_keeps_stats_and_stops_on_sigterm() {
    flood(&[]);
}

#[test]
fn a_flood_is_bounded_keeps_stats_and_stops_pipelined_stages() {
    flood(&["--pipeline"]);
}

fn flood(mode: &[&str]) {
    let p = prefix(if mode.is_empty() { "flood" } else { "floodp" });
    let d = DaemonProcess::start(&p, "fl", mode);
    let peer = Peer::new(&p);
    let svc = peer.services("fl");
    until("daemon", Duration::from_secs(20), || svc.detections.dynamic_config().number_of_subscribers() > 0);
    let rss_before = d.rss_kib();
    let stop = Arc::new(AtomicBool::new(false));
    let floods: Vec<_> = (0..3)
        .map(|k| {
            let (stop, p) = (stop.clone(), p.to_string());
            std::thread::spawn(move || {
                let peer = Peer::new(&p);
                let svc = peer.services("fl");
                let dp = svc.detections.publisher_builder().initial_max_slice_len(4).create().unwrap();
                let dn = svc.detections_event.notifier_builder().create().unwrap();
                let items: Vec<_> = (0..4).map(|i| det(10.0 + 50.0 * i as f64, 10.0 + k as f64)).collect();
                let mut id = 1;
                let mut burst = Instant::now();
                while !stop.load(Ordering::Relaxed) {
                    send_list(&dp, id, &items, None);
                    let _ = dn.notify();
                    id += 1;
                    if burst.elapsed() > Duration::from_millis(40) {
                        std::thread::sleep(Duration::from_millis(10));
                        burst = Instant::now();
                    }
                }
                id
            })
        })
        .collect();
    // Stats keep coming during the flood.
    let sub = svc.stats.subscriber_builder().create().unwrap();
    let t0 = Instant::now();
    let mut snaps = Vec::new();
    while t0.elapsed() < Duration::from_secs(4) {
        while let Some(s) = sub.receive().unwrap() {
            snaps.push(*s.payload());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let rss_flood = d.rss_kib();
    let (status, _, log) = d.terminate(Duration::from_secs(5));
    stop.store(true, Ordering::Relaxed);
    let sent: u64 = floods.into_iter().map(|f| f.join().unwrap()).sum();
    assert!(status.success(), "{status:?}\n{log}");
    assert!(snaps.len() >= 3, "{} stats snapshots in 4 s of flood", snaps.len());
    let last = snaps.last().unwrap();
    assert!(last.received > 1000 && sent > last.received, "{} received of {sent}", last.received);
    assert!(last.rejections.foreign_detector > 0, "two of the three publishers are not the stream's owner");
    assert!(rss_flood < rss_before + 64 * 1024, "RSS {rss_before} -> {rss_flood} KiB under the flood");
}

/// Case 4, silent loss: `replay --max` into a fresh daemon once tracked 0 of 300 lists (they
/// went with the replay's publisher when it exited) and said nothing. Now replay keeps pace
/// with the daemon, waits for the track lists of what it sent and reports them; and a list's
/// stream epoch tells a restarted daemon's track 3 from the old one's.
#[test]
fn replay_max_into_a_fresh_daemon_is_tracked_whole_and_says_so() {
    let p = prefix("loss");
    let dir = tmpdir("loss");
    sim_crowd(&dir, 300, 3);
    let d = DaemonProcess::start(&p, "l", &[]);
    let o = bin()
        .args(["replay", "--camera", "l", "--iox-prefix", &p, "--max", "--det"])
        .arg(dir.join("det.txt"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("300 lists") && err.contains("gentrackd tracked 300"), "{err}");
    let peer = Peer::new(&p);
    let svc = peer.services("l");
    let st = stats_until(&svc, Duration::from_secs(10), |s| s.frames == 300);
    assert_eq!((st.received, st.dropped), (300, 0));
    let epoch1 = st.stream_epoch;
    let (status, _, _) = d.terminate(Duration::from_secs(20));
    assert!(status.success());
    // A restarted daemon: a new epoch, so ids of the two runs cannot be confused.
    let d = DaemonProcess::start(&p, "l", &[]);
    let st = stats_until(&svc, Duration::from_secs(20), |s| s.stream_epoch != epoch1);
    assert!(st.stream_epoch > epoch1);
    let _ = d.terminate(Duration::from_secs(20));
}

/// Without a daemon, replay says so and fails instead of publishing into the void.
#[test]
fn replay_without_a_daemon_fails_with_a_reason() {
    let p = prefix("nod");
    let o = bin()
        .args([
            "replay",
            "--sim",
            "crowd",
            "--sim-frames",
            "5",
            "--camera",
            "x",
            "--iox-prefix",
            &p,
            "--wait-secs",
            "0.3",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no gentrackd subscribed"));
}

fn in_process(
    p: &str,
    camera: &str,
) -> (Arc<AtomicBool>, std::thread::JoinHandle<anyhow::Result<gentrackd::RunSummary>>) {
    let mut cfg = DaemonConfig::new(camera);
    cfg.iox_prefix = p.to_string();
    cfg.stats_interval = Duration::from_millis(100);
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    (stop, std::thread::spawn(move || run(&cfg, &s)))
}

/// Case 5, counters that wrap: a frame-id jump to 2^40 once made `dropped` 9223372036854775690
/// for good. A jump that large is a new stream now, and the counters saturate.
#[test]
fn counters_that_wrap_on_a_frame_id_jump() {
    let p = prefix("wrap");
    let (stop, daemon) = in_process(&p, "w");
    let peer = Peer::new(&p);
    let svc = peer.services("w");
    let dp = svc.detections.publisher_builder().initial_max_slice_len(4).create().unwrap();
    until("daemon", Duration::from_secs(20), || svc.detections.dynamic_config().number_of_subscribers() > 0);
    for id in [5, 1 << 40, (1 << 40) + 1, u64::MAX, 3] {
        send_list(&dp, id, &[det(10.0, 10.0)], None);
        std::thread::sleep(Duration::from_millis(20));
    }
    let st = stats_until(&svc, Duration::from_secs(10), |s| s.frames == 5);
    stop.store(true, Ordering::Relaxed);
    let sum = daemon.join().unwrap().unwrap();
    assert_eq!(sum.rejections.frame_gap, 0, "{:?}", sum.rejections);
    assert_eq!(sum.rejections.stream_restart, 3, "2^40 and u64::MAX jump too far, 3 goes back");
    assert_eq!(st.dropped, 0);
}

/// Case 6, forged track lists: any same-user process may publish on the tracks service, and
/// `tap` once wrote a forger's rows as the daemon's. Now consumers take lists only from the
/// publisher the daemon announces in its stats, and count the others.
#[test]
fn forged_track_lists_are_dropped_and_counted_by_consumers() {
    let p = prefix("forget");
    let (stop, daemon) = in_process(&p, "t");
    let peer = Peer::new(&p);
    let svc = peer.services("t");
    until("daemon", Duration::from_secs(20), || svc.detections.dynamic_config().number_of_subscribers() > 0);
    let dir = tmpdir("forget");
    let tap = bin()
        .args(["tap", "--camera", "t", "--iox-prefix", &p, "--count", "10", "--idle-exit", "20", "--out"])
        .arg(dir.join("rows.txt"))
        .arg("--latency")
        .arg(dir.join("lat.json"))
        .spawn()
        .unwrap();
    until("tap", Duration::from_secs(20), || svc.tracks.dynamic_config().number_of_subscribers() >= 1);
    let forger = svc.tracks.publisher_builder().initial_max_slice_len(4).create().unwrap();
    let dp = svc.detections.publisher_builder().initial_max_slice_len(4).create().unwrap();
    for id in 1..=10u64 {
        let mut s = forger.loan_slice_uninit(1).unwrap().write_from_fn(|_| wire::WireTrack {
            id: 999,
            x: 1.0,
            y: 1.0,
            w: 1.0,
            h: 1.0,
            ..Default::default()
        });
        *s.user_header_mut() = wire::TrackListHeader { frame_id: 5000 + id, sequence: id, ..Default::default() };
        s.send().unwrap();
        send_list(&dp, id, &[det(10.0, 10.0)], None);
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(wait(tap, Duration::from_secs(60)).success());
    stop.store(true, Ordering::Relaxed);
    daemon.join().unwrap().unwrap();
    let rows = std::fs::read_to_string(dir.join("rows.txt")).unwrap();
    assert!(!rows.lines().any(|l| l.starts_with("50")), "a forged row was written:\n{rows}");
    let lat: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("lat.json")).unwrap()).unwrap();
    assert_eq!(lat["count"], 10);
    assert_eq!(lat["foreign"], 10, "{lat}");
}

/// Case 7a: two detectors on one camera once interleaved their ids and reset the tracker at
/// nearly every list without a word. The first owns the stream; the second is rejected and
/// counted while the first is connected, and takes over once it is gone.
#[test]
fn two_detectors_on_one_camera_do_not_reset_the_tracker() {
    let p = prefix("two");
    let (stop, daemon) = in_process(&p, "two");
    let (a, b) = (Peer::new(&p), Peer::new(&p));
    let (sa, sb) = (a.services("two"), b.services("two"));
    let da = sa.detections.publisher_builder().initial_max_slice_len(4).create().unwrap();
    let db = sb.detections.publisher_builder().initial_max_slice_len(4).create().unwrap();
    until("daemon", Duration::from_secs(20), || sa.detections.dynamic_config().number_of_subscribers() > 0);
    for id in 1..=20u64 {
        send_list(&da, 100 + id, &[det(10.0, 10.0)], None);
        send_list(&db, id, &[det(200.0, 10.0)], None);
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(100));
    drop(da);
    std::thread::sleep(Duration::from_millis(50));
    send_list(&db, 21, &[det(200.0, 10.0)], None);
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Relaxed);
    let sum = daemon.join().unwrap().unwrap();
    assert_eq!(sum.rejections.foreign_detector, 20, "{:?}", sum.rejections);
    assert_eq!(sum.rejections.stream_restart, 1, "only the hand-over to the second detector");
    assert_eq!(sum.frames, 21);
}

/// Case 7b: `--check-config` passed prefixes and names that then failed at run time and were
/// retried every second for ever, and the flags skipped the file's bounds. One check now
/// refuses them all, from every source.
#[test]
fn configuration_from_every_source_is_checked_before_it_runs() {
    let dir = tmpdir("cfgcheck");
    let long = "c".repeat(300);
    let files = [
        ("iox_prefix = \"a/b\"\n[[camera]]\nname = \"a\"\n", "iceoryx2 prefix"),
        ("iox_prefix = \"\"\n[[camera]]\nname = \"a\"\n", "is empty"),
        (&*format!("[[camera]]\nname = \"{long}\"\n"), "longer than 64"),
        ("[[camera]]\nname = \"Barn\"\n[[camera]]\nname = \"barn\"\n", "differ only by case"),
    ];
    for (k, (text, want)) in files.iter().enumerate() {
        let f = dir.join(format!("{k}.toml"));
        std::fs::write(&f, text).unwrap();
        let o = daemon_bin()
            .arg("--config")
            .arg(&f)
            .arg("--check-config")
            .env_remove("GENTRACK_IOX_PREFIX")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{text:?}: {err}");
    }
    let flags: [&[&str]; 4] =
        [&["--threads", "100000"], &["--frame-wait-ms", "99999999999"], &["--camera", ""], &["--iox-prefix", "a/b"]];
    for f in flags {
        let o = daemon_bin().args(f).arg("--check-config").output().unwrap();
        assert!(!o.status.success(), "{f:?} passed the check");
        assert!(!String::from_utf8_lossy(&o.stderr).is_empty());
    }
    let o = daemon_bin().arg("--check-config").env("GENTRACK_IOX_PREFIX", "a b").output().unwrap();
    assert!(!o.status.success(), "a bad prefix from the environment passed the check");
}

/// Case 7c: a squatter holding the camera's stats service made the daemon retry every second
/// with the same line for ever. It is reported once with what to do, then retried with
/// backoff; SIGTERM still stops it.
#[test]
fn a_squatter_is_reported_once_and_retried_with_backoff() {
    let p = prefix("squat");
    let peer = Peer::new(&p);
    let svc = peer.services("sq");
    let _squatter = svc.stats.publisher_builder().create().unwrap();
    let d = DaemonProcess::start(&p, "sq", &[]);
    std::thread::sleep(Duration::from_millis(3500));
    let (status, _, log) = d.terminate(Duration::from_secs(10));
    assert!(status.success(), "{log}");
    let reports = log.lines().filter(|l| l.contains("cannot serve")).count();
    assert_eq!(reports, 1, "{log}");
    assert!(log.contains("stop it"), "the report says what to do: {log}");
}
