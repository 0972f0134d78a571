//! Latency dashboards: a live terminal view of every camera's stats, a Prometheus text
//! endpoint on loopback, and an SVG latency-distribution plot of the daemon's HdrHistogram log.

use anyhow::{anyhow, bail, Context, Result};
use gentrack_wire as wire;
use iceoryx2::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct DashArgs {
    /// Cameras to show (repeatable).
    #[arg(long = "camera", required = true)]
    cameras: Vec<String>,
    /// Also serve Prometheus text metrics at this loopback address, e.g. 127.0.0.1:9187.
    #[arg(long)]
    prometheus: Option<std::net::SocketAddr>,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// Print plain lines instead of redrawing the screen.
    #[arg(long)]
    plain: bool,
    /// iceoryx2 global prefix (default: $GENTRACK_IOX_PREFIX or gentrack_).
    #[arg(long)]
    iox_prefix: Option<String>,
}

type Latest = Arc<Mutex<BTreeMap<String, wire::StatsSnapshot>>>;

/// Prometheus text exposition of the latest snapshot of every camera.
pub fn prometheus_text(latest: &BTreeMap<String, wire::StatsSnapshot>) -> String {
    let mut o = String::new();
    let head = |o: &mut String, name: &str, kind: &str, help: &str| {
        let _ = writeln!(o, "# HELP {name} {help}\n# TYPE {name} {kind}");
    };
    head(&mut o, "gentrack_frames_total", "counter", "Detection lists tracked.");
    for (c, s) in latest {
        let _ = writeln!(o, "gentrack_frames_total{{camera=\"{c}\"}} {}", s.frames);
    }
    head(&mut o, "gentrack_fps", "gauge", "Track lists per second over the last interval.");
    for (c, s) in latest {
        let _ = writeln!(o, "gentrack_fps{{camera=\"{c}\"}} {}", s.fps);
    }
    head(&mut o, "gentrack_latency_microseconds", "gauge", "Latency percentiles over the last interval by stage.");
    for (c, s) in latest {
        for (stage, l) in [("ingest", s.ingest), ("step", s.step), ("end_to_end", s.end_to_end)] {
            for (q, v) in [("0.5", l.p50_us), ("0.99", l.p99_us), ("0.999", l.p999_us), ("1", l.max_us)] {
                let _ = writeln!(
                    o,
                    "gentrack_latency_microseconds{{camera=\"{c}\",stage=\"{stage}\",quantile=\"{q}\"}} {v}"
                );
            }
        }
    }
    head(
        &mut o,
        "gentrack_dropped_lists_total",
        "counter",
        "Detection lists lost before the daemon (frame ids skipped).",
    );
    for (c, s) in latest {
        let _ = writeln!(o, "gentrack_dropped_lists_total{{camera=\"{c}\"}} {}", s.dropped);
    }
    head(&mut o, "gentrack_frames_missing_total", "counter", "Lists tracked without their frame.");
    for (c, s) in latest {
        let _ = writeln!(o, "gentrack_frames_missing_total{{camera=\"{c}\"}} {}", s.frames_missing);
    }
    head(&mut o, "gentrack_rejections_total", "counter", "Rejected input by kind.");
    for (c, s) in latest {
        let r = s.rejections;
        for (k, v) in [
            ("non_finite", r.non_finite),
            ("bad_size", r.bad_size),
            ("bad_score", r.bad_score),
            ("out_of_image", r.out_of_image),
            ("too_many", r.too_many),
            ("duplicate_frame", r.duplicate_frame),
            ("stream_restart", r.stream_restart),
            ("bad_frame", r.bad_frame),
            ("unknown_pixel_format", r.unknown_pixel_format),
        ] {
            let _ = writeln!(o, "gentrack_rejections_total{{camera=\"{c}\",kind=\"{k}\"}} {v}");
        }
    }
    o
}

fn serve_prometheus(addr: std::net::SocketAddr, latest: Latest) -> Result<()> {
    if !addr.ip().is_loopback() {
        bail!("--prometheus {addr}: only loopback addresses are served");
    }
    let listener = std::net::TcpListener::bind(addr).with_context(|| format!("binding {addr}"))?;
    std::thread::spawn(move || {
        for conn in listener.incoming().flatten() {
            let latest = latest.clone();
            let _ = conn.set_read_timeout(Some(Duration::from_secs(2)));
            let mut reader = std::io::BufReader::new(&conn);
            let mut line = String::new();
            if reader.read_line(&mut line).is_err() {
                continue;
            }
            let body = prometheus_text(&latest.lock().expect("stats lock"));
            let ok = line.starts_with("GET /metrics") || line.starts_with("GET / ");
            let resp = if ok {
                format!(
                    "HTTP/1.0 200 OK\r\nContent-Type: text/plain; version=0.0.4\r\nContent-Length: {}\r\n\r\n{body}",
                    body.len()
                )
            } else {
                "HTTP/1.0 404 Not Found\r\nContent-Length: 0\r\n\r\n".to_string()
            };
            let _ = (&conn).write_all(resp.as_bytes());
        }
    });
    Ok(())
}

fn screen(latest: &BTreeMap<String, wire::StatsSnapshot>, plain: bool) -> String {
    let mut o = String::new();
    if !plain {
        o.push_str("\x1b[2J\x1b[H gentrack latency dashboard (Ctrl-C to quit)\n\n");
    }
    let _ = writeln!(
        o,
        "{:<12} {:>7} {:>9} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>8} {:>8} {:>8}",
        "camera",
        "fps",
        "frames",
        "e2e p50",
        "e2e p99",
        "ingest50",
        "ingest99",
        "step p50",
        "step p99",
        "dropped",
        "no-frame",
        "rejected"
    );
    for (c, s) in latest {
        let _ = writeln!(
            o,
            "{:<12} {:>7.1} {:>9} {:>8.0}us {:>8.0}us {:>8.0}us {:>8.0}us {:>8.0}us {:>8.0}us {:>8} {:>8} {:>8}",
            c,
            s.fps,
            s.frames,
            s.end_to_end.p50_us,
            s.end_to_end.p99_us,
            s.ingest.p50_us,
            s.ingest.p99_us,
            s.step.p50_us,
            s.step.p99_us,
            s.dropped,
            s.frames_missing,
            s.rejected_detections
        );
    }
    o
}

pub fn dashboard(a: DashArgs) -> Result<()> {
    let prefix = wire::prefix_from(a.iox_prefix.as_deref());
    let node = wire::create_node::<ipc::Service>(&prefix)?;
    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let mut ports = Vec::new();
    for c in &a.cameras {
        let svc = wire::Services::open(&node, c)?;
        let sub = svc.stats.subscriber_builder().create()?;
        let listener = svc.stats_event.listener_builder().create()?;
        ports.push((c.clone(), svc, sub, listener));
    }
    let guards: Vec<_> = ports.iter().map(|p| waitset.attach_notification(&p.3)).collect::<Result<_, _>>()?;
    let latest: Latest = Arc::default();
    if let Some(addr) = a.prometheus {
        serve_prometheus(addr, latest.clone())?;
    }
    let start = Instant::now();
    loop {
        let r = waitset.wait_and_process_once_with_timeout(
            |id| {
                for (k, g) in guards.iter().enumerate() {
                    if id.has_event_from(g) {
                        let _ = ports[k].3.try_wait(|_| {});
                    }
                }
                CallbackProgression::Continue
            },
            Duration::from_millis(500),
        )?;
        let mut changed = false;
        for (c, _, sub, _) in &ports {
            while let Some(s) = sub.receive()? {
                latest.lock().expect("stats lock").insert(c.clone(), *s.payload());
                changed = true;
            }
        }
        if changed {
            print!("{}", screen(&latest.lock().expect("stats lock"), a.plain));
            std::io::stdout().flush()?;
        }
        if matches!(
            r,
            iceoryx2::waitset::WaitSetRunResult::TerminationRequest | iceoryx2::waitset::WaitSetRunResult::Interrupt
        ) {
            return Ok(());
        }
        if a.duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d) {
            return Ok(());
        }
    }
}

#[derive(clap::Args)]
pub struct PlotArgs {
    /// HdrHistogram interval log written by gentrackd --histogram-log.
    #[arg(long)]
    hlog: PathBuf,
    /// SVG file to write.
    #[arg(long)]
    out: PathBuf,
}

/// Merges every histogram of an interval log (values in nanoseconds).
pub fn read_hlog(path: &std::path::Path) -> Result<hdrhistogram::Histogram<u64>> {
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    use hdrhistogram::serialization::Deserializer;
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut total = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 600_000_000_000, 3).expect("bounds");
    let mut de = Deserializer::new();
    let mut n = 0;
    for e in IntervalLogIterator::new(&bytes) {
        match e {
            Ok(LogEntry::Interval(h)) => {
                let enc = h.encoded_histogram();
                let raw = base64_decode(enc).ok_or_else(|| anyhow!("{}: bad base64 in an interval", path.display()))?;
                let hist: hdrhistogram::Histogram<u64> =
                    de.deserialize(&mut raw.as_slice()).map_err(|e| anyhow!("{}: {e:?}", path.display()))?;
                total.add(&hist).map_err(|e| anyhow!("{e:?}"))?;
                n += 1;
            }
            Ok(_) => {}
            Err(e) => bail!("{}: not an interval log: {e:?}", path.display()),
        }
    }
    if n == 0 {
        bail!("{}: no histogram intervals", path.display());
    }
    Ok(total)
}

fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let bytes: Vec<u8> = s.bytes().filter(|c| !c.is_ascii_whitespace()).collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let pad = chunk.iter().filter(|&&c| c == b'=').count();
        let mut v = 0u32;
        for &c in chunk {
            v = v << 6 | if c == b'=' { 0 } else { val(c)? };
        }
        v <<= 6 * (4 - chunk.len()) as u32;
        let b = v.to_be_bytes();
        out.extend_from_slice(&b[1..4 - pad.min(3)]);
    }
    Some(out)
}

/// An SVG of latency by percentile (the usual HdrHistogram view: x is 1 / (1 - percentile) on
/// a log scale, so the tail is visible).
pub fn plot_svg(h: &hdrhistogram::Histogram<u64>, title: &str) -> String {
    let (w, ht, ml, mb) = (800.0, 420.0, 70.0, 50.0);
    let nines = 4.0; // up to 99.99 %
    let max_us = (h.max() as f64 / 1000.0).max(1.0);
    let mut pts = String::new();
    for k in 0..=200 {
        let x = nines * k as f64 / 200.0;
        let q = 1.0 - 10f64.powf(-x);
        let v = h.value_at_quantile(q) as f64 / 1000.0;
        let px = ml + x / nines * (w - ml - 20.0);
        let py = ht - mb - v / max_us * (ht - mb - 40.0);
        let _ = write!(pts, "{px:.1},{py:.1} ");
    }
    let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{ht}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{ml}\" y=\"22\" font-size=\"15\">{title}</text>\n");
    for (i, label) in ["0%", "90%", "99%", "99.9%", "99.99%"].iter().enumerate() {
        let px = ml + i as f64 / nines * (w - ml - 20.0);
        let _ = writeln!(s, "<line x1=\"{px:.1}\" y1=\"40\" x2=\"{px:.1}\" y2=\"{:.1}\" stroke=\"#ddd\"/><text x=\"{px:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{label}</text>", ht - mb, ht - mb + 18.0);
    }
    for k in 0..=4 {
        let v = max_us * k as f64 / 4.0;
        let py = ht - mb - v / max_us * (ht - mb - 40.0);
        let _ = writeln!(s, "<line x1=\"{ml}\" y1=\"{py:.1}\" x2=\"{:.1}\" y2=\"{py:.1}\" stroke=\"#eee\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{v:.0} us</text>", w - 20.0, ml - 6.0, py + 4.0);
    }
    let _ = writeln!(s, "<polyline fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"2\" points=\"{pts}\"/>");
    let _ = writeln!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">percentile ({} samples; p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us)</text>\n</svg>",
        (w + ml) / 2.0,
        ht - 8.0,
        h.len(),
        h.value_at_quantile(0.5) as f64 / 1e3,
        h.value_at_quantile(0.99) as f64 / 1e3,
        h.value_at_quantile(0.999) as f64 / 1e3,
        h.max() as f64 / 1e3
    );
    s
}

pub fn plot(a: PlotArgs) -> Result<()> {
    let h = read_hlog(&a.hlog)?;
    let title = format!("gentrackd end-to-end latency: {}", a.hlog.display());
    std::fs::write(&a.out, plot_svg(&h, &title)).with_context(|| format!("{}: cannot write", a.out.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trip() {
        assert_eq!(base64_decode("aGVsbG8=").unwrap(), b"hello");
        assert_eq!(base64_decode("aGVsbG8hIQ==").unwrap(), b"hello!!");
        assert_eq!(base64_decode("YWJj").unwrap(), b"abc");
        assert!(base64_decode("a*b=").is_none());
    }

    #[test]
    fn prometheus_text_has_every_family() {
        let mut m = BTreeMap::new();
        m.insert("cam0".to_string(), wire::StatsSnapshot { frames: 7, fps: 30.0, ..Default::default() });
        let t = prometheus_text(&m);
        for k in [
            "gentrack_frames_total{camera=\"cam0\"} 7",
            "gentrack_fps",
            "stage=\"end_to_end\",quantile=\"0.99\"",
            "kind=\"non_finite\"",
        ] {
            assert!(t.contains(k), "{k} missing from\n{t}");
        }
    }
}
