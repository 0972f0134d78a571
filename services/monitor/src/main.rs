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
use std::sync::atomic::Ordering;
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
    /// Take the lists from a bridge over Zenoh: an endpoint to connect to, such as
    /// tcp/10.0.0.5:7447 (repeatable).
    #[arg(long)]
    zenoh_connect: Vec<String>,
    /// Zenoh endpoint to listen on for bridges that connect here (repeatable).
    #[arg(long)]
    zenoh_listen: Vec<String>,
    /// Zenoh configuration file (JSON5: TLS, user and password, routers).
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Site of the camera in the Zenoh keys gentrack/<site>/<camera>/... (default: this host's name).
    #[arg(long)]
    site: Option<String>,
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
    let monitor = Monitor::new(settings).map_err(|e| anyhow!("{path}: {e}"))?;
    if a.check_config {
        let s = monitor.settings();
        let zones: Vec<&str> = s.zones.iter().map(|z| z.name.as_str()).collect();
        println!("{path}: valid; {} zones ({}), lying class {}", zones.len(), zones.join(", "), s.lying_class);
        return Ok(());
    }
    let out: Box<dyn Write> = match &a.out {
        Some(p) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("{}: cannot write", p.display()))?,
        )),
        None => Box::new(std::io::stdout()),
    };
    let mut f =
        Follow { monitor, out, every: a.summary_every, next_summary: None, t_last: 0.0, failed: None, epoch: 0 };
    let dropped = if remote(&a) { follow_remote(&a, &mut f)? } else { follow_local(&a, &mut f)? };
    if let Some(e) = f.failed.take() {
        return Err(e);
    }
    if dropped > 0 {
        eprintln!("gentrack-monitor: {dropped} track lists not from gentrackd were dropped");
    }
    let mut v = serde_json::to_value(f.monitor.summary(f.t_last))?;
    v["event"] = "herd_summary".into();
    writeln!(f.out, "{v}")?;
    f.out.flush()?;
    Ok(())
}

fn remote(a: &Args) -> bool {
    !a.zenoh_connect.is_empty() || !a.zenoh_listen.is_empty() || a.zenoh_config.is_some()
}

/// The monitor and where its events go, fed one list at a time from either side.
struct Follow {
    monitor: Monitor,
    out: Box<dyn Write>,
    every: f64,
    next_summary: Option<f64>,
    t_last: f64,
    failed: Option<anyhow::Error>,
    /// The stream the ids belong to (`stream_epoch`).
    epoch: u64,
}

impl Follow {
    /// One list; `time` is its capture as wall-clock time.
    fn list(&mut self, l: &wire::peer::TrackList, time: String) {
        if self.failed.is_some() {
            return;
        }
        let t = l.header.capture_ns as f64 / 1e9;
        self.t_last = t;
        let seen: Vec<Sighting> = l.tracks.iter().map(Sighting::from).collect();
        let prev = std::mem::replace(&mut self.epoch, l.header.stream_epoch);
        let restart = prev != 0 && prev != l.header.stream_epoch;
        let write = || -> Result<()> {
            // A restarted detector or daemon: its ids name other animals, so the old records close.
            let closed = if restart { self.monitor.new_stream(t) } else { Vec::new() };
            for e in closed.into_iter().chain(self.monitor.update(t, &seen)) {
                let mut v = serde_json::to_value(&e)?;
                v["time"] = time.clone().into();
                writeln!(self.out, "{v}")?;
            }
            let due = *self.next_summary.get_or_insert(t + self.every);
            if t >= due {
                let mut v = serde_json::to_value(self.monitor.summary(t))?;
                v["event"] = "herd_summary".into();
                v["time"] = time.into();
                writeln!(self.out, "{v}")?;
                self.out.flush()?;
                self.next_summary = Some(due + self.every);
            }
            Ok(())
        };
        if let Err(e) = write() {
            self.failed = Some(e);
        }
    }
}

/// Stop conditions shared by both sides.
struct Until {
    count: u64,
    last: Instant,
}

impl Until {
    fn done(&self, a: &Args, f: &Follow) -> bool {
        f.failed.is_some()
            || a.count.is_some_and(|c| self.count >= c)
            || a.idle_exit.is_some_and(|i| self.count > 0 && self.last.elapsed().as_secs_f64() > i)
    }
}

/// Lists from this host's shared memory; returns the lists dropped as not gentrackd's.
fn follow_local(a: &Args, f: &mut Follow) -> Result<u64> {
    let prefix = wire::prefix_from(a.iox_prefix.as_deref());
    let node = wire::create_node::<ipc::Service>(&prefix)?;
    let svc = wire::Services::open(&node, &a.camera)?;
    let mut u = Until { count: 0, last: Instant::now() };
    // Track lists of gentrackd's own publisher only (a forger's are dropped and counted).
    let c = wire::peer::follow(&svc, Duration::from_millis(100), &mut |seen| match seen {
        wire::peer::Seen::List(l) => {
            if !u.done(a, f) {
                f.list(l, wall_clock(l.header.capture_ns));
                u.count += 1;
                u.last = Instant::now();
            }
            true
        }
        wire::peer::Seen::Woke(_) => !u.done(a, f),
    })?;
    Ok(c.foreign + c.unjudged + c.bad_length)
}

/// Lists from a bridge over Zenoh; returns the messages refused.
fn follow_remote(a: &Args, f: &mut Follow) -> Result<u64> {
    let site = wire::zenoh_link::site_from(a.site.as_deref())?;
    let e = wire::zenoh_link::Endpoints {
        listen: a.zenoh_listen.clone(),
        connect: a.zenoh_connect.clone(),
        config: a.zenoh_config.clone(),
    };
    let session = wire::zenoh_link::open_session(&e)?;
    let cameras = std::slice::from_ref(&a.camera);
    let mut feed =
        wire::zenoh_link::RemoteFeed::new(session, &site, cameras, wire::zenoh_link::Topics::TracksAndStats)?;
    let stop = wire::peer::stop_flag()?;
    let mut u = Until { count: 0, last: Instant::now() };
    let mut said = false;
    while !stop.load(Ordering::Relaxed) && !u.done(a, f) {
        if !said && feed.connected() {
            said = true;
            eprintln!("gentrack-monitor: connected over zenoh");
        }
        feed.receive(Duration::from_millis(100), &mut |r| {
            if !u.done(a, f) {
                let at = std::time::UNIX_EPOCH + Duration::from_nanos(r.capture_realtime_ns);
                f.list(&r.list, humantime::format_rfc3339_millis(at).to_string());
                u.count += 1;
                u.last = Instant::now();
            }
        });
    }
    Ok(feed.counts().refused)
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
