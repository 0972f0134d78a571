//! The last stage: writes each tracked list into a loaned shared-memory sample, sends it and
//! wakes the subscribers.

use crate::books::Books;
use crate::stage::Tracked;
use crate::Svc;
use gentrack_wire as wire;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use std::sync::Mutex;

pub(crate) struct Publish {
    pub track_pub: Publisher<Svc, [wire::WireTrack], wire::TrackListHeader>,
    pub notifier: Notifier<Svc>,
    sequence: u64,
}

impl Publish {
    pub fn new(track_pub: Publisher<Svc, [wire::WireTrack], wire::TrackListHeader>, notifier: Notifier<Svc>) -> Self {
        Publish { track_pub, notifier, sequence: 0 }
    }

    /// Sends `t`; a list that cannot be loaned or sent is logged and left out of the counts.
    /// The sequence counts lists sent, so a gap a subscriber sees is its own loss.
    pub fn send(&mut self, t: Tracked, books: &Mutex<Books>) {
        let id = t.header.frame_id;
        let mut s = match self.track_pub.loan_slice_uninit(t.tracks.len()) {
            Ok(s) => s,
            Err(e) => return tracing::warn!("track list {id} not loaned: {e:?}"),
        };
        let now = wire::monotonic_ns();
        *s.user_header_mut() = wire::TrackListHeader {
            frame_id: id,
            capture_ns: t.header.capture_ns,
            publish_ns: now,
            sequence: self.sequence,
            stream_epoch: t.epoch,
        };
        let s = s.write_from_fn(|i| wire::WireTrack::from_core(&t.tracks[i]));
        match s.send() {
            Ok(_) => {
                self.sequence += 1;
                let _ = self.notifier.notify();
                let publish_ns = t.stepped.elapsed().as_nanos() as u64;
                books.lock().expect("books").published(publish_ns, now.saturating_sub(t.header.capture_ns));
            }
            Err(e) => tracing::warn!("track list {id} not sent: {e:?}"),
        }
    }
}
