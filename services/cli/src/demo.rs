//! `gentrack demo`: the whole service on an embedded default, no downloads. It starts
//! gentrackd and the livestock monitor as their own processes, plays a synthetic barn (cows
//! walking, standing and lying, rendered frames) into them as the detector would, and shows a
//! live dashboard: latency and frame rate from the daemon's stats, HOTA and IDF1 of the tracks
//! received so far against the scene's ground truth, and the monitor's herd summary. It stops
//! after `--duration`, at the end of the scene, or on Ctrl-C, and stops its children cleanly.

use anyhow::{anyhow, bail, Context, Result};
use gentrack::eval::{evaluate_sequence, Benchmark};
use gentrack::mot::{parse_rows, Row};
use gentrack::sim::{generate, render, Scene};
use gentrack_wire as wire;
use iceoryx2::prelude::*;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct Args {
    /// Stop after this many seconds (default: when the scene ends).
    #[arg(long)]
    duration: Option<f64>,
    /// Frames of the synthetic barn (15 fps).
    #[arg(long, default_value_t = 900)]
    frames: usize,
    /// Frames per second to play at.
    #[arg(long, default_value_t = 15.0)]
    fps: f64,
    /// Scene seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Keep the outputs (tracks, monitor JSON lines, latency log) here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Where the live web view listens (loopback by default).
    #[arg(long, default_value = "127.0.0.1:8080")]
    listen: String,
    /// Do not start the web view.
    #[arg(long)]
    no_web: bool,
}

fn sibling(name: &str) -> Result<PathBuf> {
    let me = std::env::current_exe().context("locating gentrack")?;
    let p = me.with_file_name(name);
    if !p.is_file() {
        bail!("{} not found beside {} (build it with `cargo build --release`)", p.display(), me.display());
    }
    Ok(p)
}

struct Kid(Child, &'static str);

impl Kid {
    fn stop(mut self) -> Result<()> {
        if let Some(pid) = rustix::process::Pid::from_raw(self.0.id() as i32) {
            let _ = rustix::process::kill_process(pid, rustix::process::Signal::TERM);
        }
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(10) {
            if let Some(s) = self.0.try_wait()? {
                if !s.success() {
                    bail!("{} exited with {s}", self.1);
                }
                return Ok(());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        bail!("{} did not stop on SIGTERM", self.1)
    }
}

/// The monitor's last herd summary and its alerts so far, in a farmer's words.
fn monitor_lines(path: &Path) -> (Option<serde_json::Value>, Vec<String>) {
    let Ok(f) = std::fs::File::open(path) else { return (None, Vec::new()) };
    let (mut herd, mut alerts) = (None, Vec::new());
    for l in std::io::BufReader::new(f).lines().map_while(Result::ok) {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&l) else { continue };
        if v["event"] == "herd_summary" {
            herd = Some(v);
        } else if let Some(t) = crate::web::alert_text(&v) {
            alerts.push(t);
        }
    }
    (herd, alerts)
}

pub fn run(a: Args) -> Result<()> {
    let dir = match &a.out {
        Some(d) => d.clone(),
        None => std::env::temp_dir().join(format!("gentrack-demo-{}", std::process::id())),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let prefix = format!("gtdemo{}_", std::process::id());
    let camera = "barn";
    let seq = Arc::new(generate(Scene::Barn, a.frames.max(1), a.seed));
    let gt: Vec<Row> = seq.gt_rows();

    let daemon = Kid(
        Command::new(sibling("gentrackd")?)
            .args(["--camera", camera, "--iox-prefix", &prefix, "--frame-wait-ms", "200", "--histogram-log"])
            .arg(dir.join("e2e.hlog"))
            .stderr(std::fs::File::create(dir.join("gentrackd.log"))?)
            .spawn()
            .context("starting gentrackd")?,
        "gentrackd",
    );
    let monitor_cfg = dir.join("monitor.toml");
    std::fs::write(
        &monitor_cfg,
        "max_lying_minutes = 0.5\nmax_hours_without_feeding = 0.02\n\n[[zones]]\nname = \"feeding-alley\"\nkind = \"feeding\"\npolygon = [[0, 0], [1280, 0], [1280, 200], [0, 200]]\n\n[[zones]]\nname = \"cubicles\"\nkind = \"cubicle\"\npolygon = [[0, 500], [1280, 500], [1280, 720], [0, 720]]\n",
    )?;
    let monitor = Kid(
        Command::new(sibling("gentrack-monitor")?)
            .args(["--camera", camera, "--iox-prefix", &prefix, "--summary-every", "5", "--config"])
            .arg(&monitor_cfg)
            .arg("--out")
            .arg(dir.join("monitor.jsonl"))
            .stderr(Stdio::inherit())
            .spawn()
            .context("starting gentrack-monitor")?,
        "gentrack-monitor",
    );

    // The web view, fed by the same track lists and frames; it prints its address first.
    let web = if a.no_web {
        None
    } else {
        let mut c = Command::new(std::env::current_exe().context("locating gentrack")?)
            .args(["web", "--camera", camera, "--iox-prefix", &prefix, "--monitor", "live", "--listen", &a.listen])
            .arg("--zones")
            .arg(&monitor_cfg)
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(dir.join("web.log"))?)
            .spawn()
            .context("starting gentrack web")?;
        let mut line = String::new();
        let out = c.stdout.take().expect("piped");
        std::io::BufReader::new(out).read_line(&mut line)?;
        match line.split_whitespace().find(|w| w.starts_with("http://")) {
            Some(url) => Some((Kid(c, "gentrack web"), url.to_string())),
            None => {
                let _ = c.wait();
                eprintln!(
                    "gentrack demo: the web view did not start (see {}); --listen another address or --no-web",
                    dir.join("web.log").display()
                );
                None
            }
        }
    };

    let node = wire::create_node::<ipc::Service>(&prefix)?;
    let svc = wire::Services::open(&node, camera)?;
    // Track lists of gentrackd's own publisher only, and its stats.
    let mut feed = wire::peer::TrackFeed::new(&svc)?;
    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let tick = waitset.attach_interval(Duration::from_millis(500))?;
    let t0 = Instant::now();
    while svc.detections.dynamic_config().number_of_subscribers() == 0
        || svc.tracks.dynamic_config().number_of_subscribers() < 2 + web.is_some() as usize
    {
        if t0.elapsed() > Duration::from_secs(20) {
            bail!("gentrackd or the monitor did not come up (see {})", dir.join("gentrackd.log").display());
        }
        std::thread::sleep(Duration::from_millis(20));
    }

    // The detector: detections and rendered frames at the scene's pace.
    let stop = Arc::new(AtomicBool::new(false));
    let detector = {
        let (seq, stop, prefix, fps) = (seq.clone(), stop.clone(), prefix.clone(), a.fps);
        std::thread::spawn(move || -> Result<()> {
            let node = wire::create_node::<ipc::Service>(&prefix)?;
            let svc = wire::Services::open(&node, "barn")?;
            let dp = svc.detections.publisher_builder().initial_max_slice_len(wire::MAX_DETECTIONS).create()?;
            let dn = svc.detections_event.notifier_builder().create()?;
            let fp = svc
                .frames
                .publisher_builder()
                .initial_max_slice_len(seq.width * seq.height * 3)
                .max_loaned_samples(2)
                .create()?;
            let fnote = svc.frames_event.notifier_builder().create()?;
            let period = Duration::from_secs_f64(1.0 / fps.max(0.1));
            let start = Instant::now();
            let mut buf = Vec::new();
            for (k, f) in seq.frames.iter().enumerate() {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                if let Some(w) = (start + period * k as u32).checked_duration_since(Instant::now()) {
                    std::thread::sleep(w);
                }
                let frame_id = k as u64 + 1;
                render(&seq, k, &mut buf);
                let s = fp.loan_slice_uninit(buf.len())?;
                let mut s = s.write_from_slice(&buf);
                let capture_ns = wire::monotonic_ns();
                *s.user_header_mut() = wire::FrameHeader {
                    frame_id,
                    capture_ns,
                    width: seq.width as u32,
                    height: seq.height as u32,
                    stride: seq.width as u32 * 3,
                    pixel_format: wire::WirePixelFormat::Rgb8 as u32,
                };
                s.send()?;
                fnote.notify()?;
                let mut s = dp.loan_slice_uninit(f.detections.len())?;
                *s.user_header_mut() = wire::DetectionListHeader {
                    frame_id,
                    capture_ns,
                    image_width: seq.width as u32,
                    image_height: seq.height as u32,
                };
                s.write_from_fn(|i| wire::WireDetection::from_core(&f.detections[i])).send()?;
                dn.notify()?;
            }
            Ok(())
        })
    };

    let mut res = String::new();
    let mut last_frame = 0u64;
    // A track list received: its rows kept in MOT format for the score and tracks.txt.
    let keep = |l: &wire::peer::TrackList, res: &mut String, last: &mut u64| {
        let id = l.header.frame_id;
        for t in &l.tracks {
            gentrack::mot::format_row(id, t.id, [t.x, t.y, t.w, t.h], t.score, res);
        }
        *last = (*last).max(id);
    };
    let mut snap = wire::StatsSnapshot::default();
    let start = Instant::now();
    let tty = std::io::IsTerminal::is_terminal(&std::io::stdout());
    let mut interrupted = false;
    let score = |res: &str, upto: u64| -> Option<(f64, f64)> {
        let rows = parse_rows(res, 6).ok()?;
        let g: Vec<Row> = gt.iter().filter(|r| r.frame <= upto).copied().collect();
        let m = evaluate_sequence(&g, &rows, upto, Benchmark::Mot15).ok()?.metrics();
        Some((m.hota, m.idf1))
    };
    loop {
        let r =
            waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, Duration::from_secs(1))?;
        let _ = &tick;
        feed.receive(&mut |l| keep(l, &mut res, &mut last_frame))?;
        if let Some(st) = feed.latest_stats() {
            snap = *st;
        }
        let (hota, idf1) = score(&res, last_frame).unwrap_or((0.0, 0.0));
        let (herd, alerts) = monitor_lines(&dir.join("monitor.jsonl"));
        let herd_line = herd
            .map(|h| {
                format!(
                    "cows present now {} | lying now {} | in feeding alley {}",
                    h["animals"], h["lying_now"], h["zone_occupancy"]["feeding-alley"]
                )
            })
            .unwrap_or_else(|| "waiting for the first herd summary".into());
        let alert_line = match alerts.as_slice() {
            [] => "none".to_string(),
            a => format!("{} ({} in all)", a[a.len() - 1], a.len()),
        };
        let web_line = web.as_ref().map(|(_, u)| format!("  web view: {u}\n")).unwrap_or_default();
        let text = format!(
            "gentrack demo  t={:>5.1}s  frame {last_frame}/{}\n  daemon: {:.1} fps | e2e p50 {:.0} us p99 {:.0} us | step p50 {:.0} us | no-frame {} | rejected {}\n  accuracy so far: HOTA {hota:.2}  IDF1 {idf1:.2}\n  monitor: {herd_line}\n  alerts: {alert_line}\n{web_line}",
            start.elapsed().as_secs_f64(),
            seq.frames.len(),
            snap.fps,
            snap.end_to_end.p50_us,
            snap.end_to_end.p99_us,
            snap.step.p50_us,
            snap.frames_missing,
            snap.rejected_detections
        );
        if tty {
            print!("\x1b[2J\x1b[H{text}");
        } else {
            print!("{text}");
        }
        std::io::stdout().flush()?;
        if matches!(
            r,
            iceoryx2::waitset::WaitSetRunResult::TerminationRequest | iceoryx2::waitset::WaitSetRunResult::Interrupt
        ) {
            interrupted = true;
            break;
        }
        if a.duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d) || last_frame >= seq.frames.len() as u64 {
            break;
        }
        if detector.is_finished() && start.elapsed() > Duration::from_secs(3) && last_frame == 0 {
            break;
        }
    }
    stop.store(true, Ordering::Relaxed);
    detector.join().map_err(|_| anyhow!("detector thread panicked"))??;
    std::thread::sleep(Duration::from_millis(300));
    feed.receive(&mut |l| keep(l, &mut res, &mut last_frame))?;
    monitor.stop()?;
    if let Some((w, _)) = web {
        w.stop()?;
    }
    daemon.stop()?;
    std::fs::write(dir.join("tracks.txt"), &res)?;
    let (hota, idf1) = score(&res, last_frame).unwrap_or((0.0, 0.0));
    println!(
        "\nfinal over {last_frame} frames: HOTA {hota:.2}  IDF1 {idf1:.2}{}",
        if interrupted { " (interrupted)" } else { "" }
    );
    println!("outputs in {}: tracks.txt, monitor.jsonl, e2e.hlog (plot: gentrack plot --hlog {} --out e2e.svg), gentrackd.log", dir.display(), dir.join("e2e.hlog").display());
    for f in wire::shm_files(&prefix) {
        let _ = std::fs::remove_file(f);
    }
    Ok(())
}
