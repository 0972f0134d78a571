//! `gentrack bridge`: carries cameras' track lists and stats from iceoryx2 shared memory to
//! Zenoh, for consumers on other hosts. Its own process, not a part of the daemon: a network
//! stack with TLS stays out of the tracker's address space, and a stalled network or a
//! crashed bridge can slow or stop nothing but the bridge. On the iceoryx2 side it is one
//! more subscriber (safe overflow: the daemon never waits for it); on the Zenoh side every
//! put may by default be dropped under congestion rather than block, so its memory stays
//! bounded (`--congestion block` for a remote archive that must have every list).

use anyhow::Result;
use gentrack_wire as wire;
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};
use wire::remote::{self, BridgeCounts};
use wire::zenoh_link::{self, Endpoints};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait as _;

/// Where a Zenoh session listens and connects (shared by the bridge and remote consumers).
#[derive(clap::Args, Clone, Default)]
pub struct ZenohArgs {
    /// Zenoh endpoint to listen on, such as tcp/127.0.0.1:7447 (repeatable).
    #[arg(long = "zenoh-listen")]
    pub listen: Vec<String>,
    /// Zenoh endpoint to connect to: a bridge, or a router (repeatable).
    #[arg(long = "zenoh-connect")]
    pub connect: Vec<String>,
    /// Zenoh configuration file (JSON5): TLS, user and password, routers. The endpoint flags
    /// are added to it; without it multicast scouting is off.
    #[arg(long = "zenoh-config")]
    pub config: Option<std::path::PathBuf>,
    /// Site name in the keys gentrack/<site>/<camera>/... (default: this host's name).
    #[arg(long)]
    pub site: Option<String>,
}

impl ZenohArgs {
    /// Whether any Zenoh source or sink was asked for.
    pub fn any(&self) -> bool {
        !self.listen.is_empty() || !self.connect.is_empty() || self.config.is_some()
    }

    pub fn endpoints(&self) -> Endpoints {
        Endpoints { listen: self.listen.clone(), connect: self.connect.clone(), config: self.config.clone() }
    }

    /// Opens the session; the site it speaks for.
    pub fn open(&self) -> Result<(zenoh::Session, String)> {
        let site = zenoh_link::site_from(self.site.as_deref())?;
        Ok((zenoh_link::open_session(&self.endpoints())?, site))
    }
}

#[derive(clap::Args)]
pub struct BridgeArgs {
    /// Cameras to carry (repeatable).
    #[arg(long = "camera", required = true)]
    cameras: Vec<String>,
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Stop after this many seconds (default: until SIGINT or SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
    /// iceoryx2 global prefix (default: $GENTRACK_IOX_PREFIX or gentrack_).
    #[arg(long)]
    iox_prefix: Option<String>,
    /// What a put does when the network cannot take it: `drop` the list (live consumers: a
    /// late list is of no use and the bridge's memory stays bounded), or `block` until it can
    /// (a remote archive that must have every list; the daemon still never waits, since the
    /// bridge's subscriber overflows safely and counts what it missed).
    #[arg(long, value_enum, default_value_t = Congestion::Drop)]
    congestion: Congestion,
}

/// The bridge's Zenoh congestion control (`--congestion`).
#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq, Debug)]
enum Congestion {
    Drop,
    Block,
}

/// One camera's way out.
struct Lane<'a> {
    feed: wire::peer::TrackFeed<'a>,
    tracks: zenoh::pubsub::Publisher<'static>,
    stats: zenoh::pubsub::Publisher<'static>,
    counts: BridgeCounts,
    seq: [u64; 2],
    last_stats: u64,
    heard: Option<bool>,
}

pub fn bridge(a: BridgeArgs) -> Result<()> {
    if !a.zenoh.any() {
        anyhow::bail!("give --zenoh-listen EP or --zenoh-connect EP (or --zenoh-config FILE)");
    }
    // The bridge yields to the tracker and local consumers on a shared box: it and every
    // thread made from here on (Zenoh's runtime) run at a lower priority (nice 10).
    if let Err(e) = rustix::process::nice(10) {
        tracing::warn!(error = %e, "cannot lower the bridge's priority");
    }
    let prefix = wire::prefix_from(a.iox_prefix.as_deref());
    let node = wire::create_node::<ipc::Service>(&prefix)?;
    let svcs = a.cameras.iter().map(|c| Ok(wire::Services::open(&node, c)?)).collect::<Result<Vec<_>>>()?;
    let (session, site) = a.zenoh.open()?;
    let epoch = wire::realtime_ns();
    let congestion = match a.congestion {
        Congestion::Drop => CongestionControl::Drop,
        Congestion::Block => CongestionControl::Block,
    };
    let publisher = |camera: &str, topic: &str| -> Result<zenoh::pubsub::Publisher<'static>> {
        let k = zenoh_link::key(&site, camera, topic);
        session
            .declare_publisher(k.clone())
            // By default a slow or absent network drops lists instead of holding them: a
            // late track list is of no use, and the bridge's memory must not grow with the
            // backlog.
            .congestion_control(congestion)
            .priority(Priority::InteractiveHigh)
            .express(true)
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring {k}: {e}"))
    };
    let mut lanes = Vec::new();
    let mut listeners = Vec::new();
    for svc in &svcs {
        lanes.push(Lane {
            feed: wire::peer::TrackFeed::new(svc)?,
            tracks: publisher(&svc.camera, "tracks")?,
            stats: publisher(&svc.camera, "stats")?,
            counts: BridgeCounts::default(),
            seq: [0, 0],
            last_stats: 0,
            heard: None,
        });
        listeners.push(wire::peer::listeners(svc)?);
    }
    let waitset = WaitSetBuilder::new().create::<ipc::Service>()?;
    let guards = listeners
        .iter()
        .map(|(l, s)| Ok((waitset.attach_notification(l)?, waitset.attach_notification(s)?)))
        .collect::<Result<Vec<_>>>()?;
    let attached: Vec<_> = listeners.iter().zip(&guards).flat_map(|((l, s), (gl, gs))| [(l, gl), (s, gs)]).collect();
    let mut ends: Vec<String> = a
        .zenoh
        .listen
        .iter()
        .map(|e| format!("listening on {e}"))
        .chain(a.zenoh.connect.iter().map(|e| format!("connecting to {e}")))
        .collect();
    if let Some(f) = &a.zenoh.config {
        ends.push(format!("endpoints of {}", f.display()));
    }
    eprintln!(
        "gentrack bridge: {} to zenoh keys gentrack/{site}/<camera>/{{tracks,stats}} ({})",
        a.cameras.join(", "),
        ends.join(", ")
    );
    let start = Instant::now();
    let mut last_look = Instant::now() - Duration::from_secs(1);
    loop {
        let stop = wire::wait_and_drain(&waitset, &attached, Duration::from_millis(100))?;
        for (lane, svc) in lanes.iter_mut().zip(&svcs) {
            let Lane { feed, tracks, counts, seq, .. } = lane;
            feed.receive(&mut |l| {
                let b = remote::encode_list(&svc.camera, epoch, seq[0], l, remote::realtime_of(l.header.capture_ns));
                seq[0] += 1;
                match tracks.put(b).wait() {
                    Ok(()) => counts.forwarded += 1,
                    Err(_) => counts.send_failed += 1,
                }
            })?;
            let c = lane.feed.counts();
            lane.counts.missed = c.missed;
            lane.counts.refused = c.foreign + c.bad_length + c.unjudged;
            if let Some(s) = lane.feed.latest_stats().copied() {
                if s.taken_ns != lane.last_stats {
                    lane.last_stats = s.taken_ns;
                    let b = remote::encode_stats(&svc.camera, epoch, lane.seq[1], &s, &lane.counts);
                    lane.seq[1] += 1;
                    lane.stats.put(b).wait().ok();
                }
            }
        }
        if last_look.elapsed() >= Duration::from_secs(1) {
            last_look = Instant::now();
            for (lane, svc) in lanes.iter_mut().zip(&svcs) {
                let heard = lane.tracks.matching_status().wait().map(|m| m.matching()).unwrap_or(false);
                if lane.heard != Some(heard) {
                    lane.heard = Some(heard);
                    let what = if heard { "a remote subscriber is listening" } else { "no remote subscriber" };
                    eprintln!("gentrack bridge: camera {}: {what}", svc.camera);
                }
            }
        }
        if stop || a.duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d) {
            break;
        }
    }
    for (lane, svc) in lanes.iter().zip(&svcs) {
        let c = lane.counts;
        eprintln!(
            "gentrack bridge: camera {}: {} lists forwarded, {} missed by the bridge's subscriber, {} refused, {} not sent",
            svc.camera, c.forwarded, c.missed, c.refused, c.send_failed
        );
    }
    drop(lanes);
    session.close().wait().map_err(|e| anyhow::anyhow!("closing the Zenoh session: {e}"))?;
    Ok(())
}
