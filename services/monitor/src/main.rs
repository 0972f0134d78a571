//! `gentrack-monitor`: follows a camera's track lists and writes livestock events and periodic
//! herd summaries as JSON lines.

use anyhow::{anyhow, Context, Result};
use clap::Parser;
use gentrack_monitor::{Monitor, Settings, Sighting};
use gentrack_wire as wire;
use iceoryx2::prelude::*;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(name = "gentrack-monitor", version, about = "Livestock monitor over gentrack track lists")]
struct Args {
    /// Camera name.
    #[arg(long, default_value = "barn")]
    camera: String,
    /// TOML settings: lying_class, max_lying_minutes, max_hours_without_feeding, gone_after_s
    /// and [[zones]] (name, kind = feeding|cubicle|water|other, polygon = [[x, y], ...]).
    #[arg(long)]
    config: Option<PathBuf>,
    /// JSON lines output (standard output if absent).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seconds of stream time between herd summaries.
    #[arg(long, default_value_t = 60.0)]
    summary_every: f64,
    /// Stop after this many track lists.
    #[arg(long)]
    count: Option<u64>,
    /// Stop after this many seconds without a track list (once one has arrived).
    #[arg(long)]
    idle_exit: Option<f64>,
    /// iceoryx2 global prefix (default: $GENTRACK_IOX_PREFIX or gentrack_).
    #[arg(long)]
    iox_prefix: Option<String>,
    /// Check the --config file (zones, limits) and exit: 0 when it is valid.
    #[arg(long, requires = "config")]
    check_config: bool,
}

fn settings(path: &Option<PathBuf>) -> Result<Settings> {
    let Some(p) = path else { return Ok(Settings::default()) };
    let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
    toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", p.display()))
}

fn run(a: Args) -> Result<()> {
    let settings = settings(&a.config)?;
    let path = a.config.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
    let mut monitor = Monitor::new(settings).map_err(|e| anyhow!("{path}: {e}"))?;
    if a.check_config {
        let s = monitor.settings();
        let zones: Vec<&str> = s.zones.iter().map(|z| z.name.as_str()).collect();
        println!("{path}: valid; {} zones ({}), lying class {}", zones.len(), zones.join(", "), s.lying_class);
        return Ok(());
    }
    let prefix = wire::prefix_from(a.iox_prefix.as_deref());
    let node = wire::create_node::<ipc::Service>(&prefix)?;
    let svc = wire::Services::open(&node, &a.camera)?;
    // Track lists of gentrackd's own publisher only (a forger's are dropped and counted).
    let mut feed = wire::peer::TrackFeed::new(&svc)?;
    let (listener, stats_listener) = wire::peer::listeners(&svc)?;
    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let guard = waitset.attach_notification(&listener)?;
    let stats_guard = waitset.attach_notification(&stats_listener)?;
    let mut out: Box<dyn Write> = match &a.out {
        Some(p) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("{}: cannot write", p.display()))?,
        )),
        None => Box::new(std::io::stdout()),
    };
    let (mut count, mut last, mut seen_any) = (0u64, Instant::now(), false);
    let mut next_summary: Option<f64> = None;
    let mut t_last = 0.0;
    let mut failed: Option<anyhow::Error> = None;
    'outer: loop {
        let stop_signal = wire::wait_and_drain(
            &waitset,
            &[(&listener, &guard), (&stats_listener, &stats_guard)],
            Duration::from_millis(100),
        )?;
        let mut done = false;
        feed.receive(&mut |l| {
            if done || failed.is_some() {
                return;
            }
            let t = l.header.capture_ns as f64 / 1e9;
            t_last = t;
            let seen: Vec<Sighting> = l.tracks.iter().map(Sighting::from).collect();
            let mut write = || -> Result<()> {
                let time = wall_clock(l.header.capture_ns);
                for e in monitor.update(t, &seen) {
                    let mut v = serde_json::to_value(&e)?;
                    v["time"] = time.clone().into();
                    writeln!(out, "{v}")?;
                }
                let due = *next_summary.get_or_insert(t + a.summary_every);
                if t >= due {
                    let mut v = serde_json::to_value(monitor.summary(t))?;
                    v["event"] = "herd_summary".into();
                    v["time"] = time.into();
                    writeln!(out, "{v}")?;
                    out.flush()?;
                    next_summary = Some(due + a.summary_every);
                }
                Ok(())
            };
            if let Err(e) = write() {
                failed = Some(e);
            }
            count += 1;
            seen_any = true;
            last = Instant::now();
            done = a.count.is_some_and(|c| count >= c);
        })?;
        if let Some(e) = failed.take() {
            return Err(e);
        }
        if done || stop_signal {
            break 'outer;
        }
        if let Some(idle) = a.idle_exit {
            if seen_any && last.elapsed().as_secs_f64() > idle {
                break;
            }
        }
    }
    let c = feed.counts();
    if c.foreign + c.unjudged + c.bad_length > 0 {
        eprintln!(
            "gentrack-monitor: {} track lists not from gentrackd were dropped",
            c.foreign + c.unjudged + c.bad_length
        );
    }
    let mut v = serde_json::to_value(monitor.summary(t_last))?;
    v["event"] = "herd_summary".into();
    writeln!(out, "{v}")?;
    out.flush()?;
    Ok(())
}

/// A monotonic capture stamp as wall-clock time (RFC 3339, UTC), so a farmer's log reads in
/// dates; `t_s` beside it stays on the monotonic clock, which never jumps.
fn wall_clock(capture_ns: u64) -> String {
    let age = wire::monotonic_ns().saturating_sub(capture_ns);
    let at = std::time::SystemTime::now() - Duration::from_nanos(age);
    humantime::format_rfc3339_millis(at).to_string()
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gentrack-monitor: {e:#}");
            ExitCode::FAILURE
        }
    }
}
