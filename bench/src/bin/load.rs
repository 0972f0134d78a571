//! Soak and flood against a real gentrackd process: paced live cameras (optionally with
//! 1920x1080 RGB frames) and, on a camera of their own, flood publishers sending lists as fast
//! as they can. Samples the daemon's resident memory, counts every live list through the
//! daemon's track lists, then sends SIGTERM and times the exit.
//!
//! usage: load --daemon PATH [--cameras N] [--frames [--frame-height 1080|720]] [--fps F]
//!             [--secs S] [--flood K] [--rss-every SECS]
//!
//! Ends with the daemon's CPU time while the cameras ran (per camera, in cores) and its memory.

use clap::Parser;
use gentrack::sim::{generate, render_frames, Scene};
use gentrack_wire as wire;
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Parser)]
struct Args {
    /// The gentrackd binary.
    #[arg(long)]
    daemon: std::path::PathBuf,
    /// Paced live cameras.
    #[arg(long, default_value_t = 1)]
    cameras: usize,
    /// Publish an RGB frame before every live list.
    #[arg(long)]
    frames: bool,
    /// Rows of those frames: 1080 (1920x1080) or 720 (1280x720, boxes scaled with them).
    #[arg(long, default_value_t = 1080, value_parser = frame_height)]
    frame_height: usize,
    /// Frames per second of each live camera.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// How long the live cameras run.
    #[arg(long, default_value_t = 60)]
    secs: u64,
    /// Flood publishers on the camera `flood`, each from its own node.
    #[arg(long, default_value_t = 0)]
    flood: usize,
    /// Print the daemon's memory every this many seconds.
    #[arg(long, default_value_t = 30)]
    rss_every: u64,
    /// Also run `gentrack web` (this binary) for every live camera, with headless Chromium
    /// (`--browser`) watching the first one's page for the whole run.
    #[arg(long)]
    web: Option<std::path::PathBuf>,
    /// The browser for --web, or `remote`: this process asks for what a browser elsewhere
    /// would (the page's view and a new picture five times a second), so only serving costs
    /// the box, not drawing.
    #[arg(long, default_value = "chromium")]
    browser: std::path::PathBuf,
}

/// A browser on another machine, as far as the box can tell: the view and the picture of
/// `page` five times a second, until `stop`.
fn remote_viewer(base: String, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let mut bytes = 0u64;
        while !stop.load(Ordering::Relaxed) {
            for path in ["/camera/live0/state", "/camera/live0/frame.jpg"] {
                if let Ok(r) = ureq::get(&format!("{base}{path}")).call() {
                    let mut body = Vec::new();
                    let _ = std::io::Read::read_to_end(&mut r.into_reader(), &mut body);
                    bytes += body.len() as u64;
                }
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        bytes
    })
}

/// A child killed when dropped.
struct Killed(std::process::Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `gentrack web` on every live camera and a headless browser on the first page.
/// Who watches the page.
enum Watcher {
    /// Killed when dropped.
    Browser(#[allow(dead_code)] Killed),
    Remote(Arc<AtomicBool>, Option<std::thread::JoinHandle<u64>>),
}

impl Drop for Watcher {
    fn drop(&mut self) {
        if let Watcher::Remote(stop, t) = self {
            stop.store(true, Ordering::Relaxed);
            if let Some(t) = t.take() {
                let bytes = t.join().unwrap_or(0);
                println!("load: the remote viewer took {} KiB", bytes / 1024);
            }
        }
    }
}

fn viewer(gentrack: &std::path::Path, browser: &std::path::Path, prefix: &str, cameras: usize) -> (Killed, Watcher) {
    use std::io::BufRead;
    let mut cmd = std::process::Command::new(gentrack);
    cmd.args(["web", "--iox-prefix", prefix, "--listen", "127.0.0.1:0"]);
    for c in 0..cameras {
        cmd.arg("--camera").arg(format!("live{c}"));
    }
    let mut web = cmd.stdout(std::process::Stdio::piped()).spawn().expect("starting gentrack web");
    let mut line = String::new();
    std::io::BufReader::new(web.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let base = line.split_whitespace().find(|w| w.starts_with("http://")).expect("web's address").trim_end_matches('/');
    let page = if browser == std::path::Path::new("remote") {
        let stop = Arc::new(AtomicBool::new(false));
        Watcher::Remote(stop.clone(), Some(remote_viewer(base.to_string(), stop)))
    } else {
        Watcher::Browser(Killed(
            std::process::Command::new(browser)
                .args([
                    "--headless",
                    "--no-sandbox",
                    "--disable-gpu",
                    "--remote-debugging-port=0",
                    "--window-size=1300,760",
                ])
                .arg(format!("{base}/camera/live0"))
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .expect("starting the browser"),
        ))
    };
    println!("load: gentrack web at {base}, {} watching live0", browser.display());
    (Killed(web), page)
}

/// VmRSS and RssAnon of a process, KiB.
fn rss(pid: u32) -> (u64, u64) {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let get = |k: &str| {
        s.lines().find_map(|l| l.strip_prefix(k)).and_then(|v| v.split_whitespace().next()?.parse().ok()).unwrap_or(0)
    };
    (get("VmRSS:"), get("RssAnon:"))
}

fn frame_height(s: &str) -> Result<usize, String> {
    match s {
        "1080" | "720" => Ok(s.parse().expect("digits")),
        _ => Err("1080 or 720".into()),
    }
}

/// The CPU time a process has used (user and system), seconds.
fn cpu_s(pid: u32) -> f64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // The fields after the command (in parentheses, which may hold spaces), from the state:
    // utime and stime are the 12th and 13th, in clock ticks.
    let rest = s.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |k: usize| f.get(k).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    (tick(11) + tick(12)) as f64 / rustix::param::clock_ticks_per_second() as f64
}

fn main() {
    let a = Args::parse();
    let prefix = format!("gtload{}_", std::process::id());
    let dir = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&dir).unwrap();
    let mut cfg = String::from("stats_interval_ms = 1000\n");
    for c in 0..a.cameras {
        cfg += &format!("[[camera]]\nname = \"live{c}\"\n");
        if a.frames {
            cfg += "frames = true\nframe_wait_ms = 50\n";
        }
    }
    if a.flood > 0 {
        cfg += "[[camera]]\nname = \"flood\"\n";
    }
    let cfg_path = dir.join("gentrackd.toml");
    std::fs::write(&cfg_path, cfg).unwrap();
    let mut daemon = std::process::Command::new(&a.daemon)
        .arg("--config")
        .arg(&cfg_path)
        .arg("--iox-prefix")
        .arg(&prefix)
        .env("RUST_LOG", "warn")
        .spawn()
        .expect("starting gentrackd");
    let pid = daemon.id();
    let lists = (a.secs as f64 * a.fps) as usize;
    let seq = generate(Scene::Crowd, lists, 1);
    let frames = if a.frames { render_frames(&seq, 30) } else { Vec::new() };
    let (seq, frames) = if a.frames && a.frame_height != seq.height {
        gentrack_bench::rescaled(&seq, &frames, a.frame_height)
    } else {
        (seq, frames)
    };
    let (seq, frames) = (Arc::new(seq), Arc::new(frames));
    let live_done = Arc::new(AtomicBool::new(false));
    let flood_stop = Arc::new(AtomicBool::new(false));
    let flood_sent = Arc::new(AtomicU64::new(0));
    std::thread::sleep(Duration::from_millis(500));
    let rss_start = rss(pid);
    println!("load: gentrackd pid {pid}, {} live camera(s) at {} fps{} for {} s, {} flood publisher(s); RSS at start {} KiB (anon {})", a.cameras, a.fps, if a.frames { format!(" with {}x{} frames", seq.width, seq.height) } else { String::new() }, a.secs, a.flood, rss_start.0, rss_start.1);

    let floods: Vec<_> = (0..a.flood)
        .map(|k| {
            let (p, stop, sent) = (prefix.clone(), flood_stop.clone(), flood_sent.clone());
            std::thread::spawn(move || {
                let node = wire::create_node::<ipc::Service>(&p).unwrap();
                let svc = wire::Services::open(&node, "flood").unwrap();
                let dp = svc.detections.publisher_builder().initial_max_slice_len(64).create().unwrap();
                let dn = svc.detections_event.notifier_builder().create().unwrap();
                let items: Vec<wire::WireDetection> = (0..16)
                    .map(|i| wire::WireDetection {
                        x: 20.0 + 60.0 * i as f64,
                        y: 100.0 + k as f64,
                        w: 40.0,
                        h: 90.0,
                        score: 0.9,
                        class_id: 1,
                        _pad: 0,
                    })
                    .collect();
                let mut id = 1u64;
                while !stop.load(Ordering::Relaxed) {
                    let mut s = dp.loan_slice_uninit(items.len()).unwrap().write_from_slice(&items);
                    *s.user_header_mut() = wire::DetectionListHeader {
                        frame_id: id,
                        capture_ns: wire::monotonic_ns(),
                        image_width: 1920,
                        image_height: 1080,
                    };
                    if s.send().is_ok() {
                        let _ = dn.notify();
                        sent.fetch_add(1, Ordering::Relaxed);
                    }
                    id += 1;
                }
            })
        })
        .collect();

    // A consumer per live camera: which of its lists came back, and their latency.
    let taps: Vec<_> = (0..a.cameras)
        .map(|c| {
            let (p, done) = (prefix.clone(), live_done.clone());
            std::thread::spawn(move || {
                let node = wire::create_node::<ipc::Service>(&p).unwrap();
                let svc = wire::Services::open(&node, &format!("live{c}")).unwrap();
                let mut feed = wire::peer::TrackFeed::new(&svc).unwrap();
                let mut seen = vec![false; lists + 1];
                let mut h = Histogram::<u64>::new_with_bounds(1, 600_000_000_000, 3).unwrap();
                let mut idle = Instant::now();
                loop {
                    let n = feed
                        .receive(&mut |l| {
                            let id = l.header.frame_id as usize;
                            if id < seen.len() {
                                seen[id] = true;
                            }
                            h.record(wire::monotonic_ns().saturating_sub(l.header.capture_ns).max(1)).ok();
                        })
                        .unwrap();
                    if n > 0 {
                        idle = Instant::now();
                    }
                    if done.load(Ordering::Relaxed) && idle.elapsed() > Duration::from_secs(2) {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(2));
                }
                (seen.iter().filter(|s| **s).count(), h, feed.latest_stats().copied())
            })
        })
        .collect();

    let _viewer = a.web.as_ref().map(|g| viewer(g, &a.browser, &prefix, a.cameras));
    // The cameras start once everything is up, with or without a viewer: start-up (a browser's
    // above all) is not what serving costs.
    std::thread::sleep(Duration::from_secs(3));
    let lives: Vec<_> = (0..a.cameras)
        .map(|c| {
            let (p, seq, frames, fps) = (prefix.clone(), seq.clone(), frames.clone(), a.fps);
            std::thread::spawn(move || {
                gentrack_bench::paced_detector(&p, &format!("live{c}"), &seq, &frames, fps, Duration::ZERO);
                // Stay until the daemon has read the last lists (they go with the publisher).
                std::thread::sleep(Duration::from_secs(1));
            })
        })
        .collect();

    let t0 = Instant::now();
    let cpu0 = cpu_s(pid);
    let (mut rss_max, mut next) = (rss_start, Duration::from_secs(a.rss_every));
    while lives.iter().any(|l| !l.is_finished()) {
        std::thread::sleep(Duration::from_millis(200));
        let r = rss(pid);
        rss_max = (rss_max.0.max(r.0), rss_max.1.max(r.1));
        if t0.elapsed() >= next {
            println!(
                "load: t={:>5} s gentrackd RSS {} KiB (anon {}), flood lists sent {}",
                t0.elapsed().as_secs(),
                r.0,
                r.1,
                flood_sent.load(Ordering::Relaxed)
            );
            next += Duration::from_secs(a.rss_every);
        }
    }
    for l in lives {
        l.join().unwrap();
    }
    let (cpu, live_s) = (cpu_s(pid) - cpu0, t0.elapsed().as_secs_f64());
    live_done.store(true, Ordering::Relaxed);
    let results: Vec<_> = taps.into_iter().map(|t| t.join().unwrap()).collect();
    // The flood camera's own books, from its latest stats snapshot.
    let flood_stats = (a.flood > 0).then(|| {
        let node = wire::create_node::<ipc::Service>(&prefix).unwrap();
        let svc = wire::Services::open(&node, "flood").unwrap();
        let sub = svc.stats.subscriber_builder().create().unwrap();
        std::thread::sleep(Duration::from_millis(1100));
        let mut last = None;
        while let Some(s) = sub.receive().unwrap() {
            last = Some(*s.payload());
        }
        last
    });
    let rss_end = rss(pid);
    // SIGTERM while the flood still runs.
    let sig = Instant::now();
    rustix::process::kill_process(rustix::process::Pid::from_raw(pid as i32).unwrap(), rustix::process::Signal::TERM)
        .unwrap();
    let status = loop {
        if let Some(s) = daemon.try_wait().unwrap() {
            break s;
        }
        if sig.elapsed() > Duration::from_secs(30) {
            let _ = daemon.kill();
            break daemon.wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let exit_ms = sig.elapsed().as_secs_f64() * 1000.0;
    flood_stop.store(true, Ordering::Relaxed);
    for f in floods {
        f.join().unwrap();
    }
    println!("| camera | lists sent | tracked (seen by a consumer) | daemon received | daemon lost (counted) | e2e p50 us | p99 us | p99.9 us |");
    println!("|---|---|---|---|---|---|---|---|");
    for (c, (seen, h, st)) in results.iter().enumerate() {
        let q = |x: f64| h.value_at_quantile(x) as f64 / 1000.0;
        let (rec, lost) = st.map_or((0, 0), |s| (s.received, s.dropped));
        println!("| live{c} | {lists} | {seen} | {rec} | {lost} | {:.0} | {:.0} | {:.0} |", q(0.5), q(0.99), q(0.999));
    }
    if a.flood > 0 {
        println!("flood: {} lists sent by {} publishers", flood_sent.load(Ordering::Relaxed), a.flood);
        if let Some(Some(st)) = flood_stats {
            let r = &st.rejections;
            println!(
                "flood camera (its daemon's books): received {}, tracked {}, lost on the way {} (frame ids skipped), dropped from the full queue {}, from the other detectors {}",
                st.received, st.frames, r.frame_gap, r.queue_overflow, r.foreign_detector
            );
        }
    }
    println!(
        "gentrackd CPU while the cameras ran: {:.3} cores ({:.3} per camera) over {live_s:.1} s",
        cpu / live_s,
        cpu / live_s / a.cameras.max(1) as f64
    );
    println!(
        "gentrackd RSS KiB: start {} (anon {}), max {} (anon {}), end {} (anon {}); SIGTERM -> exit {:.0} ms, {status}",
        rss_start.0, rss_start.1, rss_max.0, rss_max.1, rss_end.0, rss_end.1, exit_ms
    );
    wire::remove_prefix_files(&prefix);
    let _ = std::fs::remove_dir_all(&dir);
}
