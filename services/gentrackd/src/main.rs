//! `gentrackd --camera NAME [--variant V] [--seed N] ...`: thin entry point over [`gentrackd::run`].

use clap::Parser;
use gentrackd::{run_all, DaemonConfig};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

#[derive(Parser)]
#[command(name = "gentrackd", version, about = "GenTrack streaming daemon over iceoryx2")]
struct Args {
    /// Camera name (services are gentrack/<camera>/...).
    #[arg(long, default_value = "cam0")]
    camera: String,
    /// simple, strengthen or super.
    #[arg(long, default_value = "super")]
    variant: gentrack::Variant,
    /// Tracker seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads for particle sampling and PSO.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Milliseconds to wait for the frame of a detection list (0: do not wait).
    #[arg(long, default_value_t = 0)]
    frame_wait_ms: u64,
    /// iceoryx2 global prefix (default: $GENTRACK_IOX_PREFIX or gentrack_).
    #[arg(long)]
    iox_prefix: Option<String>,
    /// Poll for the next list from this many microseconds before it is due (0: always sleep).
    #[arg(long, default_value_t = gentrackd::DEFAULT_SPIN.as_micros() as u64)]
    spin_us: u64,
    /// Run the camera's stages on their own threads (ingest -> tracking -> publish).
    #[arg(long, conflicts_with = "spin_us")]
    pipeline: bool,
    /// Serve the cameras of this TOML file (see deploy/gentrackd.toml); other flags but
    /// --iox-prefix are then ignored.
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Validate the configuration and exit.
    #[arg(long)]
    check_config: bool,
    /// Write an HdrHistogram interval log of every stage's latency here, an interval at a time
    /// (earlier logs are moved aside to FILE.1 ... FILE.9).
    #[arg(long)]
    histogram_log: Option<std::path::PathBuf>,
    /// Seconds one interval of the histogram log covers (1 to 86400).
    #[arg(long, default_value_t = 60)]
    histogram_interval_s: u64,
    /// Most detection lists held waiting to be tracked (the oldest is dropped past it).
    #[arg(long, default_value_t = 64)]
    max_pending: usize,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        // Colour only on a terminal: a journal or a log file gets plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let a = Args::parse();
    let prefix = a.iox_prefix.clone().or_else(|| std::env::var("GENTRACK_IOX_PREFIX").ok());
    let cfgs = match &a.config {
        Some(path) => match gentrackd::config::load(path, prefix) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("gentrackd: {e}");
                return ExitCode::FAILURE;
            }
        },
        None => {
            let mut cfg = DaemonConfig::new(&a.camera);
            cfg.iox_prefix = gentrack_wire::prefix_from(a.iox_prefix.as_deref());
            cfg.variant = a.variant;
            cfg.params = gentrack::Params::for_variant(a.variant);
            cfg.seed = a.seed;
            cfg.threads = a.threads;
            cfg.frame_wait = Duration::from_millis(a.frame_wait_ms);
            cfg.histogram_log = a.histogram_log.clone();
            cfg.histogram_interval = Duration::from_secs(a.histogram_interval_s);
            cfg.spin = Duration::from_micros(a.spin_us);
            cfg.pipeline = a.pipeline;
            cfg.max_pending = a.max_pending;
            vec![cfg]
        }
    };
    // The flags and the environment get the same checks as the file.
    if let Err(e) = gentrackd::validate_all(&cfgs) {
        eprintln!("gentrackd: {e}");
        return ExitCode::FAILURE;
    }
    if a.check_config {
        println!(
            "gentrackd: configuration valid: {} camera(s): {}",
            cfgs.len(),
            cfgs.iter().map(|c| c.camera.as_str()).collect::<Vec<_>>().join(", ")
        );
        return ExitCode::SUCCESS;
    }
    // SIGINT and SIGTERM reach the WaitSets; SIGHUP (a closed terminal, a session ending)
    // would kill the daemon without its final stats, histogram log and clean-up of the frame
    // segments, so it stops the daemon the same way.
    let shutdown = std::sync::Arc::new(AtomicBool::new(false));
    if let Err(e) = signal_hook::flag::register(signal_hook::consts::SIGHUP, shutdown.clone()) {
        eprintln!("gentrackd: cannot handle SIGHUP: {e}");
    }
    match run_all(&cfgs, &shutdown) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gentrackd: {e:#}");
            ExitCode::FAILURE
        }
    }
}
