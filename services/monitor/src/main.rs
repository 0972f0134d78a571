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
}

fn settings(path: &Option<PathBuf>) -> Result<Settings> {
    let Some(p) = path else { return Ok(Settings::default()) };
    let text = std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?;
    toml::from_str(&text).map_err(|e| anyhow!("{}: {e}", p.display()))
}

fn run(a: Args) -> Result<()> {
    let mut monitor = Monitor::new(settings(&a.config)?).map_err(|e| anyhow!("settings: {e}"))?;
    let prefix = wire::prefix_from(a.iox_prefix.as_deref());
    let config = wire::config(&prefix).map_err(|e| anyhow!(e))?;
    let node = NodeBuilder::new().config(&config).create::<ipc::Service>()?;
    let svc = wire::Services::open(&node, &a.camera).map_err(|e| anyhow!(e))?;
    let sub = svc.tracks.subscriber_builder().create()?;
    let listener = svc.tracks_event.listener_builder().create()?;
    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let guard = waitset.attach_notification(&listener)?;
    let mut out: Box<dyn Write> = match &a.out {
        Some(p) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("{}: cannot write", p.display()))?,
        )),
        None => Box::new(std::io::stdout()),
    };
    let (mut count, mut last, mut seen_any) = (0u64, Instant::now(), false);
    let mut next_summary: Option<f64> = None;
    let mut t_last = 0.0;
    'outer: loop {
        let stop_signal = wire::wait_and_drain(&waitset, &[(&listener, &guard)], Duration::from_millis(100))
            .map_err(|e| anyhow!(e))?;
        while let Some(s) = sub.receive()? {
            let t = s.user_header().capture_ns as f64 / 1e9;
            t_last = t;
            let seen: Vec<Sighting> = s
                .payload()
                .iter()
                .map(|k| Sighting { id: k.id, x: k.x + k.w / 2.0, y: k.y + k.h / 2.0, class_id: k.class_id })
                .collect();
            for e in monitor.update(t, &seen) {
                writeln!(out, "{}", serde_json::to_string(&e)?)?;
            }
            let due = *next_summary.get_or_insert(t + a.summary_every);
            if t >= due {
                let mut v = serde_json::to_value(monitor.summary(t))?;
                v["event"] = "herd_summary".into();
                writeln!(out, "{v}")?;
                out.flush()?;
                next_summary = Some(due + a.summary_every);
            }
            count += 1;
            seen_any = true;
            last = Instant::now();
            if a.count.is_some_and(|c| count >= c) {
                break 'outer;
            }
        }
        if stop_signal {
            break;
        }
        if let Some(idle) = a.idle_exit {
            if seen_any && last.elapsed().as_secs_f64() > idle {
                break;
            }
        }
    }
    let mut v = serde_json::to_value(monitor.summary(t_last))?;
    v["event"] = "herd_summary".into();
    writeln!(out, "{v}")?;
    out.flush()?;
    Ok(())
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
