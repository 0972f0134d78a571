//! The Prometheus endpoint of `gentrack dashboard`: every camera's latest stats snapshot as
//! OpenMetrics text (prometheus-client), served by axum on loopback.
//!
//! The daemon sends percentiles of each stage over its last stats interval, not bucket counts,
//! so latency is a gauge per percentile (`gentrack_stage_latency_seconds{percentile="99"}`), in
//! seconds; a histogram would need the buckets on the wire. A camera whose daemon has gone
//! quiet keeps its counters but drops its gauges, and `gentrack_up` says so.

use anyhow::{bail, Context, Result};
use gentrack_wire as wire;
use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, EncodeMetric};
use prometheus_client::metrics::counter::ConstCounter;
use prometheus_client::metrics::gauge::ConstGauge;
use prometheus_client::registry::{Registry, Unit};
use std::collections::BTreeMap;
use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A camera is up while its last snapshot is younger than this (the daemon sends one a second).
pub const STALE: Duration = Duration::from_secs(5);

/// The latest snapshot of each camera and when it came.
pub type Latest = Arc<Mutex<BTreeMap<String, (wire::StatsSnapshot, Instant)>>>;

#[derive(Debug)]
struct Cameras {
    latest: Latest,
    cameras: Vec<String>,
}

fn gauge<N: prometheus_client::encoding::EncodeGaugeValue + Copy>(
    e: &mut DescriptorEncoder<'_>,
    name: &str,
    help: &str,
    unit: Option<&Unit>,
    rows: &[(Vec<(&str, String)>, N)],
) -> std::fmt::Result {
    if rows.is_empty() {
        return Ok(());
    }
    let mut m = e.encode_descriptor(name, help, unit, prometheus_client::metrics::MetricType::Gauge)?;
    for (labels, v) in rows {
        ConstGauge::new(*v).encode(m.encode_family(labels)?)?;
    }
    Ok(())
}

fn counter(
    e: &mut DescriptorEncoder<'_>,
    name: &str,
    help: &str,
    rows: &[(Vec<(&str, String)>, u64)],
) -> std::fmt::Result {
    if rows.is_empty() {
        return Ok(());
    }
    let mut m = e.encode_descriptor(name, help, None, prometheus_client::metrics::MetricType::Counter)?;
    for (labels, v) in rows {
        ConstCounter::new(*v).encode(m.encode_family(labels)?)?;
    }
    Ok(())
}

impl Collector for Cameras {
    fn encode(&self, mut e: DescriptorEncoder<'_>) -> std::fmt::Result {
        let latest = self.latest.lock().expect("stats");
        let cam = |c: &str| vec![("camera", c.to_string())];
        let up: Vec<_> = self
            .cameras
            .iter()
            .map(|c| (cam(c), latest.get(c).is_some_and(|(_, at)| at.elapsed() < STALE) as i64))
            .collect();
        gauge(&mut e, "gentrack_up", "1 while the camera's daemon sends stats, else 0.", None, &up)?;
        let age: Vec<_> = latest.iter().map(|(c, (_, at))| (cam(c), at.elapsed().as_secs_f64())).collect();
        gauge(
            &mut e,
            "gentrack_stats_age",
            "Time since the camera's last stats snapshot.",
            Some(&Unit::Seconds),
            &age,
        )?;
        let all: Vec<(&String, &wire::StatsSnapshot)> = latest.iter().map(|(c, (s, _))| (c, s)).collect();
        let live: Vec<(&String, &wire::StatsSnapshot)> =
            latest.iter().filter(|(_, (_, at))| at.elapsed() < STALE).map(|(c, (s, _))| (c, s)).collect();
        let rows =
            |f: &dyn Fn(&wire::StatsSnapshot) -> u64| -> Vec<_> { all.iter().map(|(c, s)| (cam(c), f(s))).collect() };
        counter(&mut e, "gentrack_frames", "Detection lists tracked.", &rows(&|s| s.frames))?;
        counter(&mut e, "gentrack_received", "Detection lists taken off the wire.", &rows(&|s| s.received))?;
        counter(&mut e, "gentrack_dropped_lists", "Detection lists lost before tracking.", &rows(&|s| s.dropped))?;
        counter(
            &mut e,
            "gentrack_frames_missing",
            "Lists tracked without their frame.",
            &rows(&|s| s.frames_missing as u64),
        )?;
        counter(
            &mut e,
            "gentrack_dead_nodes_cleaned",
            "Dead peer nodes cleaned up.",
            &rows(&|s| s.dead_nodes_cleaned),
        )?;
        let mut rej = Vec::new();
        for (c, s) in &all {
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
                ("bad_length", r.bad_length),
                ("foreign_detector", r.foreign_detector),
                ("queue_overflow", r.queue_overflow),
                ("unfinished", r.unfinished),
            ] {
                rej.push((vec![("camera", c.to_string()), ("kind", k.to_string())], v));
            }
        }
        counter(&mut e, "gentrack_rejections", "Rejected input by kind.", &rej)?;
        let fps: Vec<_> = live.iter().map(|(c, s)| (cam(c), s.fps as f64)).collect();
        gauge(&mut e, "gentrack_fps", "Track lists per second over the last stats interval.", None, &fps)?;
        let mut lat = Vec::new();
        for (c, s) in &live {
            for (stage, l) in [("ingest", s.ingest), ("step", s.step), ("end_to_end", s.end_to_end)] {
                for (pct, us) in [("50", l.p50_us), ("99", l.p99_us), ("99.9", l.p999_us), ("100", l.max_us)] {
                    let labels =
                        vec![("camera", c.to_string()), ("stage", stage.to_string()), ("percentile", pct.to_string())];
                    lat.push((labels, us as f64 / 1e6));
                }
            }
        }
        gauge(
            &mut e,
            "gentrack_stage_latency",
            "Latency percentile of a stage over the last stats interval (ingest: capture to receipt; step: tracking; end_to_end: capture to publish).",
            Some(&Unit::Seconds),
            &lat,
        )?;
        Ok(())
    }
}

/// The OpenMetrics text of `cameras` now.
pub fn text(latest: &Latest, cameras: &[String]) -> String {
    let mut r = Registry::default();
    r.register_collector(Box::new(Cameras { latest: latest.clone(), cameras: cameras.to_vec() }));
    let mut out = String::new();
    prometheus_client::encoding::text::encode(&mut out, &r).expect("writing to a String");
    out
}

/// The same metrics in Prometheus's text format 0.0.4, for scrapers and linters that do not
/// ask for OpenMetrics (promtool among them): a counter's family takes its samples' `_total`
/// name, and the OpenMetrics-only `# UNIT` and `# EOF` lines go.
pub fn prometheus_text(openmetrics: &str) -> String {
    let counters: std::collections::HashSet<&str> =
        openmetrics.lines().filter_map(|l| l.strip_prefix("# TYPE ")?.strip_suffix(" counter")).collect();
    let mut out = String::with_capacity(openmetrics.len());
    for l in openmetrics.lines() {
        if l.starts_with("# UNIT ") || l == "# EOF" {
            continue;
        }
        let meta = ["# HELP ", "# TYPE "].into_iter().find_map(|p| Some((p, l.strip_prefix(p)?)));
        match meta {
            Some((p, rest)) => {
                let (name, tail) = rest.split_once(' ').unwrap_or((rest, ""));
                let suffix = if counters.contains(name) { "_total" } else { "" };
                out.push_str(&format!("{p}{name}{suffix} {tail}\n"));
            }
            None => {
                out.push_str(l);
                out.push('\n');
            }
        }
    }
    out
}

/// Resolves `addr` (`127.0.0.1:9187`, `localhost:9187`, `[::1]:9187`) to loopback addresses only.
pub fn loopback(addr: &str) -> Result<SocketAddr> {
    let all: Vec<SocketAddr> =
        addr.to_socket_addrs().with_context(|| format!("--prometheus {addr}: not an address"))?.collect();
    match all.iter().find(|a| a.ip().is_loopback()) {
        Some(a) if all.iter().all(|a| a.ip().is_loopback()) => Ok(*a),
        _ => bail!("--prometheus {addr}: only loopback addresses are served (127.0.0.1, ::1, localhost)"),
    }
}

/// Serves `/metrics` on `addr` from a thread of its own.
pub fn serve(addr: SocketAddr, latest: Latest, cameras: Vec<String>) -> Result<SocketAddr> {
    let rt =
        tokio::runtime::Builder::new_current_thread().enable_all().build().context("starting the metrics runtime")?;
    let listener = rt.block_on(tokio::net::TcpListener::bind(addr)).with_context(|| format!("binding {addr}"))?;
    let bound = listener.local_addr()?;
    // OpenMetrics for a scraper that asks for it, Prometheus text otherwise.
    let app = axum::Router::new().route(
        "/metrics",
        axum::routing::get(move |headers: axum::http::HeaderMap| {
            let body = text(&latest, &cameras);
            let open = headers
                .get(axum::http::header::ACCEPT)
                .and_then(|a| a.to_str().ok())
                .is_some_and(|a| a.contains("application/openmetrics-text"));
            async move {
                let (kind, body) = if open {
                    ("application/openmetrics-text; version=1.0.0; charset=utf-8", body)
                } else {
                    ("text/plain; version=0.0.4; charset=utf-8", prometheus_text(&body))
                };
                ([(axum::http::header::CONTENT_TYPE, kind)], body)
            }
        }),
    );
    std::thread::spawn(move || rt.block_on(async move { axum::serve(listener, app).await }));
    Ok(bound)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_family_in_seconds_and_a_quiet_daemon_is_down() {
        let latest: Latest = Arc::default();
        let cams = vec!["cam0".to_string(), "cam1".to_string()];
        let snap = wire::StatsSnapshot {
            frames: 7,
            fps: 30.0,
            end_to_end: wire::LatencySummary { p50_us: 1500.0, p99_us: 2500.0, p999_us: 3000.0, max_us: 4000.0 },
            ..Default::default()
        };
        latest.lock().unwrap().insert("cam0".into(), (snap, Instant::now()));
        let t = text(&latest, &cams);
        for k in [
            "gentrack_up{camera=\"cam0\"} 1",
            "gentrack_up{camera=\"cam1\"} 0",
            "gentrack_frames_total{camera=\"cam0\"} 7",
            "# UNIT gentrack_stage_latency_seconds seconds",
            "gentrack_stage_latency_seconds{camera=\"cam0\",stage=\"end_to_end\",percentile=\"99\"} 0.0025",
            "kind=\"queue_overflow\"",
            "# EOF",
        ] {
            assert!(t.contains(k), "{k} missing from\n{t}");
        }
        assert!(!t.contains("quantile"), "{t}");
        let p = prometheus_text(&t);
        assert!(p.contains("# HELP gentrack_frames_total Detection lists tracked."), "{p}");
        assert!(p.contains("# TYPE gentrack_frames_total counter") && p.contains("# TYPE gentrack_up gauge"));
        assert!(!p.contains("# EOF") && !p.contains("# UNIT"), "{p}");
        // Gone quiet: still counted, no longer up, no gauges of its last interval.
        latest.lock().unwrap().insert("cam0".into(), (snap, Instant::now() - STALE * 2));
        let t = text(&latest, &cams);
        assert!(t.contains("gentrack_up{camera=\"cam0\"} 0") && t.contains("gentrack_frames_total{camera=\"cam0\"} 7"));
        assert!(!t.contains("gentrack_fps{"), "{t}");
    }

    /// The shipped Grafana dashboard loads as JSON and every query names a metric served here.
    #[test]
    fn the_grafana_dashboard_queries_served_metrics() {
        let d: serde_json::Value = serde_json::from_str(include_str!("../../../deploy/grafana/gentrack.json")).unwrap();
        let latest: Latest = Arc::default();
        latest.lock().unwrap().insert("c".into(), (wire::StatsSnapshot::default(), Instant::now()));
        let served = prometheus_text(&text(&latest, &["c".to_string()]));
        let panels = d["panels"].as_array().unwrap();
        assert!(panels.len() >= 6);
        for t in panels.iter().flat_map(|p| p["targets"].as_array().unwrap()) {
            let expr = t["expr"].as_str().unwrap();
            let start = expr.find("gentrack_").unwrap();
            let name: String = expr[start..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            assert!(served.contains(&format!("# TYPE {name} ")), "{name} (in {expr}) is not served");
        }
    }

    #[test]
    fn only_loopback_is_served() {
        assert!(loopback("localhost:9187").is_ok());
        assert!(loopback("127.0.0.1:9187").is_ok());
        assert!(loopback("0.0.0.0:9187").unwrap_err().to_string().contains("only loopback"));
    }
}
