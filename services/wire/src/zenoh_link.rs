//! Track lists and stats between hosts over Zenoh: the key names, the session every gentrack
//! process opens the same way, and [`RemoteFeed`], the consumer's side. The encoding is in
//! [`crate::remote`]; shared memory stays inside a host, Zenoh carries the small topics out.

use crate::remote::{self, DecodeError, RemoteList, RemoteStats};
use crate::WireError;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::Wait as _;

/// Messages a consumer holds between two reads; past it new ones are dropped and counted, so
/// a stalled consumer's memory stays bounded.
pub const REMOTE_BUFFER: usize = 1024;

/// Where a Zenoh session listens and connects, and an optional Zenoh configuration file (TLS,
/// user and password, a router) that the flags add to.
#[derive(Debug, Clone, Default)]
pub struct Endpoints {
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    pub config: Option<PathBuf>,
}

fn zerr(what: impl Into<String>) -> impl FnOnce(zenoh::Error) -> WireError {
    let what = what.into();
    move |e| WireError::Zenoh { what, detail: e.to_string() }
}

/// Checks a site name (a key segment): 1 to 64 letters, digits, '_', '-' or '.'.
pub fn check_site(site: &str) -> Result<(), WireError> {
    let bad =
        site.is_empty() || site.len() > 64 || !site.bytes().all(|b| b.is_ascii_alphanumeric() || b"_-.".contains(&b));
    if bad {
        return Err(WireError::BadSite { site: site.to_string() });
    }
    Ok(())
}

/// The site from `--site`, else this host's name.
pub fn site_from(arg: Option<&str>) -> Result<String, WireError> {
    let site = match arg {
        Some(s) => s.to_string(),
        None => rustix::system::uname()
            .nodename()
            .to_string_lossy()
            .replace(|c: char| !c.is_ascii_alphanumeric() && c != '-', "-"),
    };
    check_site(&site)?;
    Ok(site)
}

/// The Zenoh key of a camera's topic (`tracks` or `stats`) at a site.
pub fn key(site: &str, camera: &str, topic: &str) -> String {
    format!("gentrack/{site}/{camera}/{topic}")
}

/// A JSON5 list of strings.
fn json_list(v: &[String]) -> String {
    let q: Vec<String> = v.iter().map(|s| format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))).collect();
    format!("[{}]", q.join(","))
}

/// Opens a peer session: the configuration file if given, then the endpoints of the flags.
/// Without a file multicast scouting is off and nothing listens but `listen`, so a session
/// meets only the endpoints it is told of. Connecting never blocks: an absent endpoint is retried in the background (from
/// 250 ms up to every 2 s), so either side may start first and a restarted one is found again.
pub fn open_session(e: &Endpoints) -> Result<zenoh::Session, WireError> {
    let mut c = match &e.config {
        Some(p) => zenoh::Config::from_file(p).map_err(zerr(format!("Zenoh configuration {}", p.display())))?,
        None => {
            let mut c = zenoh::Config::default();
            c.insert_json5("scouting/multicast/enabled", "false").map_err(zerr("configuration"))?;
            c
        }
    };
    let set = |c: &mut zenoh::Config, k: &str, v: String| c.insert_json5(k, &v).map_err(zerr(format!("{k} = {v}")));
    // Zenoh's own default for a peer is to listen on every interface: without a file, a
    // session listens only where it is told to.
    if !e.listen.is_empty() || e.config.is_none() {
        set(&mut c, "listen/endpoints", json_list(&e.listen))?;
    }
    if !e.connect.is_empty() {
        set(&mut c, "connect/endpoints", json_list(&e.connect))?;
    }
    set(&mut c, "connect/timeout_ms", "0".into())?;
    set(&mut c, "connect/exit_on_failure", "false".into())?;
    set(&mut c, "connect/retry", r#"{ period_init_ms: 250, period_max_ms: 2000, period_increase_factor: 2 }"#.into())?;
    zenoh::open(c).wait().map_err(zerr("opening the Zenoh session"))
}

/// Counters of a [`RemoteFeed`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RemoteCounts {
    /// Lists handed on.
    pub lists: u64,
    /// Lists the daemon published that did not reach this consumer (gaps in its `sequence`),
    /// wherever they were lost.
    pub missed: u64,
    /// Of those, messages lost between the bridge and here (gaps in the bridge's sequence).
    pub lost_on_zenoh: u64,
    /// Messages dropped because this consumer did not read them in time.
    pub overflow: u64,
    /// Messages refused: not gentrack's encoding, or another version.
    pub refused: u64,
    /// Times a bridge started again (a new bridge epoch).
    pub bridge_restarts: u64,
}

enum Msg {
    List(RemoteList),
    Stats(Box<RemoteStats>),
    Refused(String, DecodeError),
}

/// Where a consumer stands in one sender's sequence.
#[derive(Default)]
struct Seq {
    epoch: Option<u64>,
    last: Option<u64>,
}

impl Seq {
    /// Gaps before `seq`, and whether a new epoch began.
    fn next(&mut self, epoch: u64, seq: u64) -> (u64, bool) {
        let restarted = self.epoch.is_some_and(|e| e != epoch);
        if self.epoch != Some(epoch) || self.last.is_some_and(|l| seq <= l) {
            self.epoch = Some(epoch);
            self.last = Some(seq);
            return (0, restarted);
        }
        let gap = self.last.map_or(0, |l| seq - l - 1);
        self.last = Some(seq);
        (gap, false)
    }
}

/// The track lists (and stats) of cameras at a site, from any bridge that publishes them.
pub struct RemoteFeed {
    // Subscribers go before the session that carries them.
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _session: zenoh::Session,
    rx: mpsc::Receiver<Msg>,
    overflow: std::sync::Arc<std::sync::atomic::AtomicU64>,
    bridge: HashMap<(String, u16), Seq>,
    daemon: HashMap<String, Seq>,
    latest: HashMap<String, RemoteStats>,
    counts: RemoteCounts,
    last_warning: Option<Instant>,
}

/// Which topics a [`RemoteFeed`] subscribes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topics {
    TracksAndStats,
    StatsOnly,
}

impl RemoteFeed {
    /// Subscribes to `cameras` at `site`.
    pub fn new(session: zenoh::Session, site: &str, cameras: &[String], topics: Topics) -> Result<Self, WireError> {
        check_site(site)?;
        let (tx, rx) = mpsc::sync_channel(REMOTE_BUFFER);
        let overflow = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let mut subscribers = Vec::new();
        for camera in cameras {
            crate::check_camera(camera)?;
            let mut wanted = vec!["stats"];
            if topics == Topics::TracksAndStats {
                wanted.push("tracks");
            }
            for topic in wanted {
                let k = key(site, camera, topic);
                let (tx, overflow) = (tx.clone(), overflow.clone());
                let tracks = topic == "tracks";
                let sub = session
                    .declare_subscriber(k.clone())
                    .callback(move |s: zenoh::sample::Sample| {
                        let b = s.payload().to_bytes();
                        let m = if tracks {
                            remote::decode_list(&b).map(Msg::List)
                        } else {
                            remote::decode_stats(&b).map(|s| Msg::Stats(Box::new(s)))
                        };
                        let m = m.unwrap_or_else(|e| Msg::Refused(s.key_expr().to_string(), e));
                        if tx.try_send(m).is_err() {
                            overflow.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        }
                    })
                    .wait()
                    .map_err(zerr(format!("subscribing to {k}")))?;
                subscribers.push(sub);
            }
        }
        Ok(RemoteFeed {
            _subscribers: subscribers,
            _session: session,
            rx,
            overflow,
            bridge: HashMap::new(),
            daemon: HashMap::new(),
            latest: HashMap::new(),
            counts: RemoteCounts::default(),
            last_warning: None,
        })
    }

    /// Whether the session is connected to any peer or router (a bridge, or a router that
    /// leads to one).
    pub fn connected(&self) -> bool {
        let info = self._session.info();
        info.peers_zid().wait().next().is_some() || info.routers_zid().wait().next().is_some()
    }

    /// The counters so far.
    pub fn counts(&self) -> RemoteCounts {
        let mut c = self.counts;
        c.overflow = self.overflow.load(std::sync::atomic::Ordering::Relaxed);
        c
    }

    /// The latest stats snapshot of `camera`, if one came.
    pub fn latest_stats(&self, camera: &str) -> Option<&RemoteStats> {
        self.latest.get(camera)
    }

    /// Waits at most `timeout` for messages, then hands every list that came to `f`, in
    /// order. Returns how many were handed on.
    pub fn receive(&mut self, timeout: Duration, f: &mut dyn FnMut(&RemoteList)) -> usize {
        let mut n = 0;
        let mut next = self.rx.recv_timeout(timeout).ok();
        while let Some(m) = next {
            match m {
                Msg::List(l) => {
                    self.sequence(&l.envelope);
                    let d = self.daemon.entry(l.envelope.camera.clone()).or_default();
                    let (gap, _) = d.next(l.list.header.stream_epoch, l.list.header.sequence);
                    self.counts.missed += gap;
                    self.counts.lists += 1;
                    n += 1;
                    f(&l);
                }
                Msg::Stats(s) => {
                    self.sequence(&s.envelope);
                    self.latest.insert(s.envelope.camera.clone(), *s);
                }
                Msg::Refused(key, e) => {
                    self.counts.refused += 1;
                    let now = Instant::now();
                    if self.last_warning.is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1)) {
                        self.last_warning = Some(now);
                        tracing::warn!(key, refused = self.counts.refused, "message refused: {e}");
                    }
                }
            }
            next = self.rx.try_recv().ok();
        }
        n
    }

    fn sequence(&mut self, e: &remote::Envelope) {
        let s = self.bridge.entry((e.camera.clone(), e.kind)).or_default();
        let (gap, restarted) = s.next(e.bridge_epoch, e.bridge_seq);
        if e.kind == remote::KIND_TRACKS {
            self.counts.lost_on_zenoh += gap;
            self.counts.bridge_restarts += restarted as u64;
        }
    }
}
