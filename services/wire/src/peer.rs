//! The consumer's side of a camera's track lists: authentic lists only, in order, with what
//! this subscriber missed. Any process of the same user may publish on
//! `gentrack/<camera>/tracks`; the daemon announces its own track-list publisher in every stats
//! snapshot (a service only the daemon may publish on, see [`crate::Services`]), and
//! [`TrackFeed`] passes on lists from that publisher alone, counting and logging the others.

use crate::checked::Bounds;
use crate::{Services, StatsSnapshot, TrackListHeader, WireError, WireTrack, TRACK_BUFFER};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Listeners that wake a consumer on a new track list and on a new stats snapshot, to attach
/// to its WaitSet beside a [`TrackFeed`].
pub fn listeners<S: Service>(svc: &Services<S>) -> Result<(Listener<S>, Listener<S>), WireError> {
    let port = |what, e: String| WireError::Port { what, service: svc.camera_service("tracks"), detail: e, hint: "" };
    Ok((
        svc.tracks_event.listener_builder().create().map_err(|e| port("listener", e.to_string()))?,
        svc.stats_event.listener_builder().create().map_err(|e| port("stats listener", e.to_string()))?,
    ))
}

/// A track list as a consumer gets it.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackList {
    pub header: TrackListHeader,
    pub tracks: Vec<WireTrack>,
}

/// Counters of a [`TrackFeed`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FeedCounts {
    /// Lists passed on.
    pub lists: u64,
    /// Lists the daemon published that this subscriber lost (its queue overflowed), from the
    /// daemon's sequence numbers.
    pub missed: u64,
    /// Lists from a publisher other than the daemon's, dropped.
    pub foreign: u64,
    /// Lists whose element count was more than their publisher could loan, dropped.
    pub bad_length: u64,
    /// Lists held before any announcement that were dropped to keep the hold bounded.
    pub unjudged: u64,
}

/// Authentic track lists of one camera, and its latest stats snapshot.
pub struct TrackFeed<'a, S: Service = ipc::Service> {
    svc: &'a Services<S>,
    tracks: Subscriber<S, [WireTrack], TrackListHeader>,
    stats: Subscriber<S, StatsSnapshot, ()>,
    bounds: Bounds,
    daemon: Option<u128>,
    /// Lists that came before the first announcement, judged once it is here.
    held: VecDeque<(u128, TrackList)>,
    last_seq: Option<u64>,
    latest: Option<StatsSnapshot>,
    counts: FeedCounts,
    last_warning: Option<Instant>,
}

impl<'a, S: Service> TrackFeed<'a, S> {
    /// Subscribes to the camera's track lists and stats.
    pub fn new(svc: &'a Services<S>) -> Result<Self, WireError> {
        let port =
            |what, detail: String| WireError::Port { what, service: svc.camera_service("tracks"), detail, hint: "" };
        Ok(TrackFeed {
            svc,
            tracks: svc.tracks.subscriber_builder().create().map_err(|e| port("subscriber", e.to_string()))?,
            stats: svc.stats.subscriber_builder().create().map_err(|e| port("stats subscriber", e.to_string()))?,
            bounds: Bounds::default(),
            daemon: None,
            held: VecDeque::new(),
            last_seq: None,
            latest: None,
            counts: FeedCounts::default(),
            last_warning: None,
        })
    }

    /// The counters so far.
    pub fn counts(&self) -> FeedCounts {
        self.counts
    }

    /// The latest stats snapshot of the daemon, if one came.
    pub fn latest_stats(&self) -> Option<&StatsSnapshot> {
        self.latest.as_ref()
    }

    fn receive_stats(&mut self) -> Result<(), WireError> {
        let err = |e: iceoryx2::port::ReceiveError| WireError::Receive {
            service: self.svc.camera_service("stats"),
            detail: e.to_string(),
        };
        while let Some(s) = self.stats.receive().map_err(err)? {
            let snap = *s.payload();
            let id = snap.tracks_publisher_id();
            if id != 0 && self.daemon != Some(id) {
                // A new daemon: its sequence numbers start again.
                self.daemon = Some(id);
                self.last_seq = None;
            }
            self.latest = Some(snap);
        }
        Ok(())
    }

    fn warn(&mut self, what: &str) {
        let now = Instant::now();
        if self.last_warning.is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1)) {
            self.last_warning = Some(now);
            tracing::warn!(
                service = %self.svc.camera_service("tracks"),
                foreign = self.counts.foreign,
                bad_length = self.counts.bad_length,
                "{what}"
            );
        }
    }

    /// Receives what waits and hands each authentic list to `f`, in order. Returns how many
    /// were handed on.
    pub fn receive(&mut self, f: &mut dyn FnMut(&TrackList)) -> Result<usize, WireError> {
        self.receive_stats()?;
        let mut n = self.release_held(f);
        loop {
            let s = match self.tracks.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(e) => {
                    return Err(WireError::Receive {
                        service: self.svc.camera_service("tracks"),
                        detail: e.to_string(),
                    })
                }
            };
            if self.bounds.check(&self.svc.tracks, &s).is_err() {
                self.counts.bad_length += 1;
                self.warn("track list with a forged length dropped");
                continue;
            }
            let origin = s.origin().value();
            let list = TrackList { header: *s.user_header(), tracks: s.payload().to_vec() };
            drop(s);
            if self.daemon.is_none() {
                if self.held.len() >= TRACK_BUFFER {
                    self.held.pop_front();
                    self.counts.unjudged += 1;
                }
                self.held.push_back((origin, list));
                continue;
            }
            if self.daemon != Some(origin) {
                // A restarted daemon's announcement may have come after this list was looked
                // for: look once more before calling the list foreign.
                self.receive_stats()?;
            }
            n += self.release_held(f);
            n += self.judge(origin, list, f);
        }
        Ok(n + self.release_held(f))
    }

    /// Judges the lists held for want of an announcement, once it is here, oldest first and
    /// before any list that came after them.
    fn release_held(&mut self, f: &mut dyn FnMut(&TrackList)) -> usize {
        let mut n = 0;
        if self.daemon.is_some() {
            while let Some((origin, list)) = self.held.pop_front() {
                n += self.judge(origin, list, f);
            }
        }
        n
    }

    fn judge(&mut self, origin: u128, list: TrackList, f: &mut dyn FnMut(&TrackList)) -> usize {
        if self.daemon != Some(origin) {
            self.counts.foreign += 1;
            self.warn("track list from a publisher other than gentrackd's dropped");
            return 0;
        }
        let seq = list.header.sequence;
        if let Some(prev) = self.last_seq {
            if seq > prev {
                self.counts.missed = self.counts.missed.saturating_add(seq - prev - 1);
            }
        }
        self.last_seq = Some(seq);
        self.counts.lists += 1;
        f(&list);
        1
    }
}

/// What [`follow`] hands its consumer.
pub enum Seen<'l> {
    /// The next authentic list, in order.
    List(&'l TrackList),
    /// A wake-up is over (lists, a stats snapshot, or the tick passed): return false to stop.
    Woke(&'l FeedCounts),
}

/// A consumer's whole loop on this host: subscribes to `svc`'s track lists and stats, sleeps
/// on a WaitSet (at most `tick`), and hands every authentic list to `f`, then one
/// [`Seen::Woke`]; it ends when `f` returns false there, or on SIGINT or SIGTERM. Returns
/// the feed's counters. The place a new consumer starts from.
pub fn follow(
    svc: &Services<ipc::Service>,
    tick: Duration,
    f: &mut dyn FnMut(Seen<'_>) -> bool,
) -> Result<FeedCounts, WireError> {
    let mut feed = TrackFeed::new(svc)?;
    let (listener, stats_listener) = listeners(svc)?;
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().map_err(|e| WireError::WaitSet(e.to_string()))?;
    let ws = |e: iceoryx2::waitset::WaitSetAttachmentError| WireError::WaitSet(e.to_string());
    let guard = waitset.attach_notification(&listener).map_err(ws)?;
    let stats_guard = waitset.attach_notification(&stats_listener).map_err(ws)?;
    loop {
        let signal = crate::wait_and_drain(&waitset, &[(&listener, &guard), (&stats_listener, &stats_guard)], tick)?;
        feed.receive(&mut |l| {
            f(Seen::List(l));
        })?;
        if !f(Seen::Woke(&feed.counts())) || signal {
            return Ok(feed.counts());
        }
    }
}

/// A flag set once SIGINT or SIGTERM arrives, for consumer loops that do not sleep on an
/// iceoryx2 WaitSet (which reports the signals itself): the remote consumers over Zenoh.
pub fn stop_flag() -> std::io::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for s in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(s, flag.clone())?;
    }
    Ok(flag)
}
