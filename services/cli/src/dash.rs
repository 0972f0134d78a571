//! Latency dashboards: a live terminal view of every camera's stats, a Prometheus text
//! endpoint on loopback, and an SVG latency-distribution plot of the daemon's HdrHistogram log.

use crate::metrics;
use anyhow::{anyhow, bail, Context, Result};
use base64::Engine as _;
use gentrack_wire as wire;
use iceoryx2::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct DashArgs {
    /// Cameras to show (repeatable).
    #[arg(long = "camera", required = true)]
    cameras: Vec<String>,
    /// Also serve Prometheus metrics at http://ADDR/metrics, a loopback address such as
    /// 127.0.0.1:9187 or localhost:9187.
    #[arg(long)]
    prometheus: Option<String>,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// Print plain lines instead of redrawing the screen.
    #[arg(long)]
    plain: bool,
    /// Take the stats from a bridge over Zenoh instead of from this host's shared memory.
    #[command(flatten)]
    zenoh: crate::bridge::ZenohArgs,
    /// iceoryx2 global prefix (default: $GENTRACK_IOX_PREFIX or gentrack_).
    #[arg(long)]
    iox_prefix: Option<String>,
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
    let latest: metrics::Latest = Arc::default();
    if let Some(addr) = &a.prometheus {
        let bound = metrics::serve(metrics::loopback(addr)?, latest.clone(), a.cameras.clone())?;
        eprintln!("gentrack dashboard: metrics at http://{bound}/metrics");
    }
    if a.zenoh.any() {
        return dashboard_remote(&a, &latest);
    }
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
    let attached: Vec<_> = ports.iter().zip(&guards).map(|(p, g)| (&p.3, g)).collect();
    let start = Instant::now();
    loop {
        let stop = wire::wait_and_drain(&waitset, &attached, Duration::from_millis(500))?;
        let mut changed = false;
        for (c, _, sub, _) in &ports {
            while let Some(s) = sub.receive()? {
                latest.lock().expect("stats lock").insert(c.clone(), (*s.payload(), Instant::now()));
                changed = true;
            }
        }
        if changed {
            redraw(&latest, a.plain)?;
        }
        if stop || a.duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d) {
            return Ok(());
        }
    }
}

fn redraw(latest: &metrics::Latest, plain: bool) -> Result<()> {
    let now: BTreeMap<String, wire::StatsSnapshot> =
        latest.lock().expect("stats lock").iter().map(|(c, (s, _))| (c.clone(), *s)).collect();
    print!("{}", screen(&now, plain));
    std::io::stdout().flush()?;
    Ok(())
}

/// The same view of cameras on another host, from a bridge's stats over Zenoh.
fn dashboard_remote(a: &DashArgs, latest: &metrics::Latest) -> Result<()> {
    let (session, site) = a.zenoh.open()?;
    let mut feed = wire::zenoh_link::RemoteFeed::new(session, &site, &a.cameras, wire::zenoh_link::Topics::StatsOnly)?;
    let stop = wire::peer::stop_flag()?;
    let start = Instant::now();
    let mut taken: BTreeMap<String, u64> = BTreeMap::new();
    while !stop.load(std::sync::atomic::Ordering::Relaxed)
        && !a.duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d)
    {
        feed.receive(Duration::from_millis(500), &mut |_| {});
        let mut changed = false;
        for c in &a.cameras {
            if let Some(s) = feed.latest_stats(c) {
                if taken.get(c) != Some(&s.snapshot.taken_ns) {
                    taken.insert(c.clone(), s.snapshot.taken_ns);
                    latest.lock().expect("stats lock").insert(c.clone(), (s.snapshot, Instant::now()));
                    changed = true;
                }
            }
        }
        if changed {
            redraw(latest, a.plain)?;
        }
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct PlotArgs {
    /// HdrHistogram interval log written by gentrackd --histogram-log.
    #[arg(long)]
    hlog: PathBuf,
    /// File to write: SVG, or PNG when its name ends in .png (the same picture, rasterised).
    #[arg(long)]
    out: PathBuf,
}

/// Every stage's histogram of an interval log (values in nanoseconds), intervals of one tag
/// merged. An untagged interval (logs before stages were tagged) is end-to-end.
pub fn read_hlog(path: &std::path::Path) -> Result<BTreeMap<String, hdrhistogram::Histogram<u64>>> {
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    use hdrhistogram::serialization::Deserializer;
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut stages: BTreeMap<String, hdrhistogram::Histogram<u64>> = BTreeMap::new();
    let mut de = Deserializer::new();
    for e in IntervalLogIterator::new(&bytes) {
        match e {
            Ok(LogEntry::Interval(h)) => {
                let raw = base64::engine::general_purpose::STANDARD
                    .decode(h.encoded_histogram().trim())
                    .map_err(|e| anyhow!("{}: an interval's histogram is not base64: {e}", path.display()))?;
                let hist: hdrhistogram::Histogram<u64> = de
                    .deserialize(&mut raw.as_slice())
                    .map_err(|e| anyhow!("{}: an interval's histogram cannot be read: {e}", path.display()))?;
                let tag = h.tag().map_or("e2e".to_string(), |t| t.as_str().to_string());
                let total = stages.entry(tag).or_insert_with(|| {
                    hdrhistogram::Histogram::<u64>::new_with_bounds(1, 600_000_000_000, 3).expect("bounds")
                });
                total.add(&hist).map_err(|e| anyhow!("{}: {e}", path.display()))?;
            }
            Ok(_) => {}
            Err(e) => bail!("{}: not an HdrHistogram interval log ({e:?})", path.display()),
        }
    }
    stages.retain(|_, h| !h.is_empty());
    if stages.is_empty() {
        bail!("{}: no latency samples in the log (did the daemon track anything?)", path.display());
    }
    Ok(stages)
}

/// Latency by percentile, one line per stage (plotters, SVG): x is the number of nines of the
/// percentile (90 % is 1, 99 % is 2), so the tail has room; each line stops at the highest
/// percentile its sample count resolves (n samples: 1 - 1/n). Microseconds or milliseconds,
/// chosen by the range.
pub fn plot_svg(stages: &BTreeMap<String, hdrhistogram::Histogram<u64>>, title: &str) -> Result<String> {
    use plotters::prelude::*;
    let nines = |h: &hdrhistogram::Histogram<u64>| (h.len() as f64).log10().max(0.3);
    let x_max = stages.values().map(nines).fold(0.3, f64::max);
    let top_ns = stages.values().map(|h| h.max()).max().unwrap_or(1).max(1) as f64;
    let (unit, div) = if top_ns >= 2e6 { ("ms", 1e6) } else { ("us", 1e3) };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("plot: {e}"))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..x_max, 0.0..top_ns / div * 1.05)
            .map_err(|e| anyhow!("plot: {e}"))?;
        chart
            .configure_mesh()
            .x_desc("percentile")
            .y_desc(format!("latency ({unit})"))
            .x_label_formatter(&|x| {
                let p = 100.0 * (1.0 - 10f64.powf(-x));
                let digits = (x.ceil() as usize).saturating_sub(2);
                format!("{p:.digits$} %")
            })
            .draw()
            .map_err(|e| anyhow!("plot: {e}"))?;
        for (k, (stage, h)) in stages.iter().enumerate() {
            let top = nines(h);
            let pts: Vec<(f64, f64)> = (0..=200)
                .map(|i| top * i as f64 / 200.0)
                .map(|x| (x, h.value_at_quantile(1.0 - 10f64.powf(-x)) as f64 / div))
                .collect();
            let colour = Palette99::pick(k).to_rgba();
            let label = format!(
                "{stage}: p50 {:.2}, p99 {:.2}, max {:.2} {unit} ({} samples)",
                h.value_at_quantile(0.5) as f64 / div,
                h.value_at_quantile(0.99) as f64 / div,
                h.max() as f64 / div,
                h.len()
            );
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(|e| anyhow!("plot: {e}"))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| anyhow!("plot: {e}"))?;
        root.present().map_err(|e| anyhow!("plot: {e}"))?;
    }
    Ok(svg)
}

pub fn plot(a: PlotArgs) -> Result<()> {
    let stages = read_hlog(&a.hlog)?;
    let title = format!("gentrackd latency by stage: {}", a.hlog.display());
    let svg = plot_svg(&stages, &title)?;
    let png = a.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
    let bytes = if png { svg_to_png(&svg)? } else { svg.into_bytes() };
    std::fs::write(&a.out, bytes).with_context(|| format!("{}: cannot write", a.out.display()))
}

/// Rasterises an SVG with resvg, text in the system's fonts (DejaVu on Debian).
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>> {
    use resvg::{tiny_skia, usvg};
    // fontdb calls sans-serif "Arial"; use whichever sans face the system has (DejaVu Sans
    // on Debian).
    let fonts = usvg::FontdbResolver::new(|| {
        let mut db = usvg::fontdb::Database::new();
        db.load_system_fonts();
        let sans = db
            .faces()
            .flat_map(|f| f.families.iter().map(|(n, _)| n.clone()))
            .find(|n| n.contains("Sans") && !n.contains("Mono") && !n.contains("Serif") && !n.contains("Condensed"));
        if let Some(name) = sans {
            db.set_sans_serif_family(name);
        }
        db
    });
    let resolvers = usvg::Resolvers { font: &fonts, ..Default::default() };
    let tree = usvg::Tree::from_str(svg, &usvg::Options::default(), &resolvers).map_err(|e| anyhow!("plot: {e}"))?;
    let size = tree.size().to_int_size();
    let mut pixmap =
        tiny_skia::Pixmap::new(size.width(), size.height()).ok_or_else(|| anyhow!("plot: empty picture"))?;
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|e| anyhow!("plot: encoding PNG: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log_of(stages: &[(&str, &[u64])]) -> Vec<u8> {
        use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
        use hdrhistogram::serialization::V2DeflateSerializer;
        let (mut out, mut ser) = (Vec::new(), V2DeflateSerializer::new());
        let mut w = IntervalLogWriterBuilder::new().begin_log_with(&mut out, &mut ser).unwrap();
        for (tag, values) in stages {
            let mut h = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 600_000_000_000, 3).unwrap();
            values.iter().for_each(|&v| h.record(v).unwrap());
            w.write_histogram(&h, Duration::ZERO, Duration::from_secs(1), Tag::new(tag)).unwrap();
        }
        drop(w);
        out
    }

    #[test]
    fn plots_every_stage_in_readable_units() {
        let dir = std::env::temp_dir().join(format!("gentrack-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("run.hlog");
        let e2e: Vec<u64> = (1..=1000).map(|k| 1_000_000 + k * 3_000).collect();
        std::fs::write(&p, log_of(&[("step", &[40_000, 50_000, 60_000]), ("e2e", &e2e)])).unwrap();
        let stages = read_hlog(&p).unwrap();
        assert_eq!(stages.keys().collect::<Vec<_>>(), ["e2e", "step"]);
        let svg = plot_svg(&stages, "t").unwrap();
        assert!(
            svg.contains("latency (ms)") && svg.contains("step: p50 0.05") && svg.contains("(1000 samples)"),
            "{svg}"
        );
        // The PNG is the same picture: white, with the stages' coloured lines and dark text.
        let png = image::load_from_memory(&svg_to_png(&svg).unwrap()).unwrap().to_rgb8();
        assert_eq!(png.dimensions(), (900, 480));
        let coloured = png.pixels().filter(|p| p.0.iter().max().unwrap() - p.0.iter().min().unwrap() > 80).count();
        let dark = png.pixels().filter(|p| p.0.iter().all(|&c| c < 80)).count();
        assert!(coloured > 500 && dark > 500, "coloured {coloured}, dark {dark}");
        std::fs::write(&p, log_of(&[("e2e", &[])])).unwrap();
        assert!(read_hlog(&p).unwrap_err().to_string().contains("no latency samples"));
        std::fs::write(&p, "not a log\n").unwrap();
        assert!(read_hlog(&p).is_err());
    }
}
