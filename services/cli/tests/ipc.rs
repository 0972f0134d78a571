//! Real processes over real iceoryx2 services: `gentrack replay` -> gentrackd (booted in-process
//! through `gentrackd::run`, or as its own binary) -> `gentrack tap`. Each test has its own
//! iceoryx2 prefix, so tests run in parallel without cross-talk.

mod common;
use common::*;

use gentrackd::{run, DaemonConfig};
use std::path::Path;
use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

struct Daemon {
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<gentrackd::RunSummary>>,
}

impl Daemon {
    fn start(cfg: DaemonConfig) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let handle = std::thread::spawn(move || run(&cfg, &s).expect("daemon run"));
        Daemon { stop, handle: Some(handle) }
    }

    fn stop(mut self) -> gentrackd::RunSummary {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.take().unwrap().join().unwrap()
    }
}

fn spawn_tap(p: &str, camera: &str, out: &Path, count: usize, latency: Option<&Path>) -> Child {
    let mut c = bin();
    c.args(["tap", "--camera", camera, "--iox-prefix", p, "--count", &count.to_string(), "--idle-exit", "20", "--out"])
        .arg(out);
    if let Some(l) = latency {
        c.arg("--latency").arg(l);
    }
    c.stderr(Stdio::inherit()).spawn().unwrap()
}

fn track_file(det: &Path, frames: Option<&Path>, out: &Path) {
    let mut c = bin();
    c.arg("track").arg("--det").arg(det).arg("--out").arg(out);
    if let Some(f) = frames {
        c.arg("--frames").arg(f);
    }
    assert!(c.status().unwrap().success());
}

#[test]
fn replay_daemon_tap_equals_offline_tracking() {
    equals_offline_tracking(false);
}

#[test]
fn pipelined_stages_equal_offline_tracking() {
    equals_offline_tracking(true);
}

/// replay -> daemon (stages inline or each on its own thread) -> tap equals `gentrack track`.
fn equals_offline_tracking(pipeline: bool) {
    let tag = if pipeline { "eqp" } else { "eq" };
    let d = tmpdir(tag);
    let p = prefix(tag);
    let n = 150;
    sim_crowd(&d, n, 3);
    let mut cfg = DaemonConfig::new("cam0");
    cfg.iox_prefix = p.clone();
    cfg.histogram_log = Some(d.join("e2e.hlog"));
    cfg.pipeline = pipeline;
    let daemon = Daemon::start(cfg);
    let tap = spawn_tap(&p, "cam0", &d.join("tap.txt"), n, Some(&d.join("lat.json")));
    let replay = bin()
        .args(["replay", "--camera", "cam0", "--iox-prefix", &p, "--fps", "500", "--wait-taps", "1", "--det"])
        .arg(d.join("det.txt"))
        .spawn()
        .unwrap();
    assert!(wait(replay, Duration::from_secs(60)).success());
    assert!(wait(tap, Duration::from_secs(60)).success());
    let summary = daemon.stop();
    assert_eq!(summary.frames, n as u64);
    assert_eq!(summary.published, n as u64);
    track_file(&d.join("det.txt"), None, &d.join("offline.txt"));
    let online = std::fs::read_to_string(d.join("tap.txt")).unwrap();
    assert!(!online.is_empty());
    assert_eq!(
        online,
        std::fs::read_to_string(d.join("offline.txt")).unwrap(),
        "daemon output differs from gentrack track"
    );
    let lat: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("lat.json")).unwrap()).unwrap();
    assert_eq!(lat["count"], n);
    assert_eq!(lat["missed"], 0);
    assert!(lat["e2e_us"]["p50"].as_f64().unwrap() > 0.0);
    // The daemon's HdrHistogram log turns into a latency plot.
    let svg = d.join("e2e.svg");
    assert!(bin().arg("plot").arg("--hlog").arg(d.join("e2e.hlog")).arg("--out").arg(&svg).status().unwrap().success());
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("<polyline") && text.contains(&format!("{n} samples")), "{text}");
}

/// The histogram log is written an interval at a time while the daemon runs (a daemon killed
/// outright keeps what came before), and a start moves the previous run's log aside.
#[test]
fn histogram_log_grows_while_running_and_each_start_keeps_its_own() {
    let d = tmpdir("hlogrun");
    let p = prefix("hlogrun");
    let n = 60;
    sim_crowd(&d, n, 3);
    let log = d.join("e2e.hlog");
    std::fs::write(&log, "#a previous run's log\n").unwrap();
    let mut cfg = DaemonConfig::new("hcam");
    cfg.iox_prefix = p.clone();
    cfg.histogram_log = Some(log.clone());
    cfg.histogram_interval = Duration::from_secs(1);
    cfg.stats_interval = Duration::from_millis(100);
    let daemon = Daemon::start(cfg);
    let replay = bin()
        .args(["replay", "--camera", "hcam", "--iox-prefix", &p, "--fps", "30", "--det"])
        .arg(d.join("det.txt"))
        .spawn()
        .unwrap();
    assert!(wait(replay, Duration::from_secs(60)).success());
    // Two seconds of lists at 30 fps: at least one interval is on disk before the stop.
    let t0 = Instant::now();
    while !std::fs::read_to_string(&log).unwrap().contains("Tag=e2e") {
        assert!(t0.elapsed() < Duration::from_secs(10), "no interval written while running");
        std::thread::sleep(Duration::from_millis(50));
    }
    let summary = daemon.stop();
    assert_eq!(summary.published, n as u64);
    assert_eq!(std::fs::read_to_string(d.join("e2e.hlog.1")).unwrap(), "#a previous run's log\n");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.matches("Tag=e2e,").count() >= 2, "{text}");
    // The intervals add up to every list published.
    let svg = d.join("e2e.svg");
    assert!(bin().arg("plot").arg("--hlog").arg(&log).arg("--out").arg(&svg).status().unwrap().success());
    let plot = std::fs::read_to_string(&svg).unwrap();
    assert!(plot.contains(&format!("{n} samples")), "{plot}");
}

#[test]
fn dashboard_shows_live_stats() {
    let p = prefix("dash");
    let mut cfg = DaemonConfig::new("dcam");
    cfg.iox_prefix = p.clone();
    cfg.stats_interval = Duration::from_millis(100);
    let daemon = Daemon::start(cfg);
    let mut dash = bin()
        .args(["dashboard", "--camera", "dcam", "--camera", "gone", "--iox-prefix", &p, "--plain", "--duration", "4"])
        .args(["--prometheus", "localhost:0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(dash.stderr.take().unwrap()), &mut line).unwrap();
    let url = line.split_whitespace().find(|w| w.starts_with("http://")).expect("the metrics address").to_string();
    let replay = bin()
        .args(["replay", "--sim", "crowd", "--sim-frames", "60", "--camera", "dcam", "--iox-prefix", &p, "--fps", "60"])
        .spawn()
        .unwrap();
    assert!(wait(replay, Duration::from_secs(60)).success());
    std::thread::sleep(Duration::from_millis(300));
    let metrics = ureq::get(&url).call().unwrap().into_string().unwrap();
    let out = dash.wait_with_output().unwrap();
    daemon.stop();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("e2e p50") && text.lines().any(|l| l.starts_with("dcam") && l.contains(" 60 ")), "{text}");
    // The metrics: in seconds, the live camera up, the one without a daemon down.
    for k in [
        "gentrack_frames_total{camera=\"dcam\"} 60",
        "gentrack_up{camera=\"dcam\"} 1",
        "gentrack_up{camera=\"gone\"} 0",
    ] {
        assert!(metrics.contains(k), "{k} missing from\n{metrics}");
    }
    assert!(metrics.contains("gentrack_stage_latency_seconds{camera=\"dcam\",stage=\"end_to_end\",percentile=\"99\"}"));
    // Prometheus's own linter accepts them, where it is installed (Debian: prometheus).
    match std::process::Command::new("promtool").args(["check", "metrics"]).stdin(Stdio::piped()).output_with(&metrics)
    {
        Some(o) => assert!(
            o.status.success(),
            "promtool: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
        None => eprintln!("skipping promtool check: promtool not found (Debian: apt-get install prometheus)"),
    }
}

/// Runs a command with `input` on its standard input; None when it cannot be started.
trait OutputWith {
    fn output_with(&mut self, input: &str) -> Option<std::process::Output>;
}

impl OutputWith for std::process::Command {
    fn output_with(&mut self, input: &str) -> Option<std::process::Output> {
        let mut c = self.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().ok()?;
        std::io::Write::write_all(&mut c.stdin.take().unwrap(), input.as_bytes()).unwrap();
        Some(c.wait_with_output().unwrap())
    }
}

#[test]
fn frames_over_shared_memory_feed_appearance() {
    frames_feed_appearance(false);
}

#[test]
fn frames_reach_pipelined_stages() {
    frames_feed_appearance(true);
}

/// Frames and lists over shared memory, every list with its frame, tracks equal to `gentrack
/// track --frames`. At 40 fps the frame subscriber's 8-deep queue outlasts a 200 ms stall of
/// the daemon on a loaded machine; a longer one loses frames, as it would from a camera.
fn frames_feed_appearance(pipeline: bool) {
    let d = tmpdir(if pipeline { "framesp" } else { "frames" });
    let p = prefix(if pipeline { "frp" } else { "fr" });
    let n = 25;
    assert!(bin()
        .args(["sim", "--scene", "barn", "--frames", &n.to_string(), "--seed", "5", "--render", "--out"])
        .arg(&d)
        .status()
        .unwrap()
        .success());
    let mut cfg = DaemonConfig::new("barn");
    cfg.iox_prefix = p.clone();
    cfg.frame_wait = Duration::from_secs(2);
    cfg.pipeline = pipeline;
    let daemon = Daemon::start(cfg);
    let tap = spawn_tap(&p, "barn", &d.join("tap.txt"), n, None);
    let replay = bin()
        .args(["replay", "--camera", "barn", "--iox-prefix", &p, "--fps", "40", "--wait-taps", "1", "--det"])
        .arg(d.join("det.txt"))
        .arg("--frames")
        .arg(&d)
        .spawn()
        .unwrap();
    assert!(wait(replay, Duration::from_secs(60)).success());
    assert!(wait(tap, Duration::from_secs(60)).success());
    let summary = daemon.stop();
    assert_eq!(summary.frames, n as u64);
    assert_eq!(summary.frames_missing, 0, "every list should have met its frame");
    track_file(&d.join("det.txt"), Some(&d), &d.join("offline.txt"));
    assert_eq!(
        std::fs::read_to_string(d.join("tap.txt")).unwrap(),
        std::fs::read_to_string(d.join("offline.txt")).unwrap()
    );
}

#[test]
fn daemon_binary_exits_cleanly_on_sigterm() {
    exits_cleanly_on(rustix::process::Signal::TERM, "sig");
}

#[test]
fn daemon_binary_exits_cleanly_on_sighup() {
    exits_cleanly_on(rustix::process::Signal::HUP, "hup");
}

fn exits_cleanly_on(sig: rustix::process::Signal, name: &str) {
    let p = prefix(name);
    let d = tmpdir(name);
    let log = d.join("e2e.hlog");
    let child = daemon_bin()
        .args(["--camera", name, "--iox-prefix", &p, "--histogram-log"])
        .arg(&log)
        .stderr(Stdio::null())
        .spawn();
    let Ok(child) = child else {
        eprintln!("skipping: gentrackd binary not built beside gentrack");
        return;
    };
    // Wait until the daemon's services exist (its detections subscriber is up).
    let t0 = Instant::now();
    let stats = bin()
        .args(["stats", "--camera", name, "--iox-prefix", &p, "--count", "1"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let out = stats.wait_with_output().unwrap();
    assert!(
        String::from_utf8_lossy(&out.stdout).contains(&format!("{name} frames 0")),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(t0.elapsed() < Duration::from_secs(30));
    signal(&child, sig);
    let status = wait(child, Duration::from_secs(20));
    assert!(status.success(), "{status:?}");
    // The log is written, with no intervals: the daemon tracked nothing, and plot says so.
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("latency by stage") && !text.contains("Tag="), "{text}");
    let o = bin().arg("plot").arg("--hlog").arg(&log).arg("--out").arg(d.join("x.svg")).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("no latency samples"), "{o:?}");
}
