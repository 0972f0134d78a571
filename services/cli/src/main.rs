//! `gentrack`: run the tracker on MOTChallenge files, score results, make synthetic scenes.

mod bridge;
mod dash;
mod demo;
mod eval;
mod files;
mod ipc;
mod metrics;
mod sim;
mod track;
mod web;

use clap::{CommandFactory, Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "gentrack", version, about = "GenTrack multi-object tracker")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run the whole service on an embedded default: daemon, barn detector, monitor, dashboard.
    Demo(demo::Args),
    /// Track a detection file and write MOTChallenge results.
    Track(track::Args),
    /// Print every tracker parameter with its value, one `group.name = value` line each (what
    /// `track --set` and a daemon's `[camera.params]` take).
    Params(track::ParamsArgs),
    /// Score a result file against ground truth (TrackEval semantics).
    Eval(eval::Args),
    /// Publish detections (and frames) to a camera's services, one list per frame.
    Replay(ipc::ReplayArgs),
    /// Subscribe to a camera's track lists and write them as MOTChallenge rows.
    Tap(ipc::TapArgs),
    /// Carry cameras' track lists and stats to other hosts over Zenoh.
    Bridge(bridge::BridgeArgs),
    /// Print a camera's live statistics.
    Stats(ipc::StatsArgs),
    /// Live latency view of cameras (and a Prometheus endpoint on loopback).
    Dashboard(dash::DashArgs),
    /// Plot the daemon's HdrHistogram log as a latency distribution (SVG or PNG).
    Plot(dash::PlotArgs),
    /// Serve a live page per camera: the frame with every track's box, id and trail, the herd,
    /// alerts, latency and frame rate.
    Web(web::WebArgs),
    /// Generate a synthetic sequence with ground truth and noisy detections.
    Sim(sim::Args),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell) on stdout.
    Completions { shell: clap_complete::Shell },
    /// Write man pages (gentrack.1 and one per subcommand) into a folder.
    Man {
        #[arg(long)]
        out: std::path::PathBuf,
    },
}

/// gentrack.1 and gentrack-SUBCOMMAND.1 in `out`.
fn man(out: &std::path::Path) -> anyhow::Result<()> {
    use anyhow::Context as _;
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    clap_mangen::generate_to(Cli::command(), out)
        .with_context(|| format!("{}: cannot write man pages", out.display()))?;
    Ok(())
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        // Colour only on a terminal: a journal or a log file gets plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Demo(a) => demo::run(a),
        Cmd::Track(a) => track::run(a),
        Cmd::Params(a) => track::params(a),
        Cmd::Eval(a) => eval::run(a),
        Cmd::Sim(a) => sim::run(a),
        Cmd::Replay(a) => ipc::replay(a),
        Cmd::Tap(a) => ipc::tap(a),
        Cmd::Stats(a) => ipc::stats(a),
        Cmd::Bridge(a) => bridge::bridge(a),
        Cmd::Dashboard(a) => dash::dashboard(a),
        Cmd::Plot(a) => dash::plot(a),
        Cmd::Web(a) => web::web(a),
        Cmd::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "gentrack", &mut std::io::stdout());
            Ok(())
        }
        Cmd::Man { out } => man(&out),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gentrack: {e:#}");
            ExitCode::FAILURE
        }
    }
}
