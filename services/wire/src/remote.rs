//! The encoding of track lists and stats snapshots between hosts (Zenoh keys
//! `gentrack/<site>/<camera>/tracks` and `/stats`). Shared memory carries `#[repr(C)]` values
//! that only a process on the same host can read; a message for another host is a byte string
//! with an explicit layout (little-endian, documented in `services/wire/README.md`), a
//! version, and the camera, frame and capture-stamp fields that make a remote list comparable
//! to a local one. Pure bytes: no transport here.

use crate::peer::TrackList;
use crate::{LatencySummary, RejectionCounts, StatsSnapshot, TrackListHeader, WireTrack};

/// First four bytes of every message.
pub const MAGIC: [u8; 4] = *b"GTRK";
/// The encoding's version; a consumer refuses any other.
pub const VERSION: u16 = 1;
/// Message kind: a track list.
pub const KIND_TRACKS: u16 = 1;
/// Message kind: a stats snapshot with the bridge's counters.
pub const KIND_STATS: u16 = 2;
/// Bytes before the camera name.
pub const ENVELOPE_LEN: usize = 28;
/// Bytes of one track record (the layout of `gentrack.Track.v1`).
pub const TRACK_LEN: usize = 72;
/// Bytes of a track list's header, after the camera name.
pub const LIST_HEADER_LEN: usize = 56;
/// Bytes of a stats body (a `gentrack.StatsSnapshot.v2` layout, then the bridge's counters).
pub const STATS_LEN: usize = 248 + 32;

/// Who sent a message and where it stands in the sender's sequence.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Envelope {
    pub kind: u16,
    /// CLOCK_REALTIME ns when the bridge started: a restarted bridge starts its sequence again.
    pub bridge_epoch: u64,
    /// Messages of this kind and camera the bridge sent since it started, from 0: a gap is a
    /// message lost between the bridge and this consumer.
    pub bridge_seq: u64,
    pub camera: String,
}

/// A track list from another host.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteList {
    pub envelope: Envelope,
    /// The list exactly as the daemon published it.
    pub list: TrackList,
    /// The capture stamp on the daemon host's CLOCK_REALTIME, comparable across hosts whose
    /// clocks are synchronised (`capture_ns` is that host's monotonic clock).
    pub capture_realtime_ns: u64,
}

/// What the bridge counts of one camera.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BridgeCounts {
    /// Lists sent on to Zenoh.
    pub forwarded: u64,
    /// Lists the daemon published that the bridge's own subscriber lost (a gap in `sequence`).
    pub missed: u64,
    /// Lists dropped by the bridge: not from the daemon, or with forged lengths.
    pub refused: u64,
    /// Lists Zenoh refused to send (the bridge's session was closing or failing).
    pub send_failed: u64,
}

/// A stats snapshot from another host.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteStats {
    pub envelope: Envelope,
    pub snapshot: StatsSnapshot,
    pub bridge: BridgeCounts,
}

/// Why a message was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("message of {len} bytes is shorter than its {need}-byte {part}")]
    Short { len: usize, need: usize, part: &'static str },
    #[error("message does not start with \"GTRK\": not a gentrack message")]
    Magic,
    #[error(
        "message encoding version {found}, but this consumer reads version {VERSION} only: run the same gentrack \
         release on both hosts"
    )]
    Version { found: u16 },
    #[error("message kind {found} is not {expected}")]
    Kind { found: u16, expected: u16 },
    #[error("camera name is not UTF-8")]
    Camera,
    #[error("message of {len} bytes, but its {count} tracks need {need}")]
    Tracks { len: usize, count: u32, need: usize },
}

/// Little-endian writer.
struct Out(Vec<u8>);

impl Out {
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn envelope(&mut self, kind: u16, bridge_epoch: u64, bridge_seq: u64, camera: &str) {
        self.0.extend_from_slice(&MAGIC);
        self.u16(VERSION);
        self.u16(kind);
        self.u64(bridge_epoch);
        self.u64(bridge_seq);
        // Camera names are at most 64 bytes (`check_camera`).
        self.u16(camera.len().min(u16::MAX as usize) as u16);
        self.u16(0);
        self.0.extend_from_slice(&camera.as_bytes()[..camera.len().min(u16::MAX as usize)]);
    }
    fn latency(&mut self, l: &LatencySummary) {
        for v in [l.p50_us, l.p99_us, l.p999_us, l.max_us] {
            self.f32(v);
        }
    }
}

/// Little-endian reader over a message whose length has been checked.
struct In<'a>(&'a [u8], usize);

impl In<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let b = self.0[self.1..self.1 + N].try_into().expect("length checked");
        self.1 += N;
        b
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    fn latency(&mut self) -> LatencySummary {
        LatencySummary { p50_us: self.f32(), p99_us: self.f32(), p999_us: self.f32(), max_us: self.f32() }
    }
}

/// Encodes a track list for another host.
pub fn encode_list(
    camera: &str,
    bridge_epoch: u64,
    bridge_seq: u64,
    list: &TrackList,
    capture_realtime_ns: u64,
) -> Vec<u8> {
    let mut o = Out(Vec::with_capacity(ENVELOPE_LEN + camera.len() + LIST_HEADER_LEN + list.tracks.len() * TRACK_LEN));
    o.envelope(KIND_TRACKS, bridge_epoch, bridge_seq, camera);
    let h = &list.header;
    for v in [h.frame_id, h.capture_ns, h.publish_ns, h.sequence, h.stream_epoch, capture_realtime_ns] {
        o.u64(v);
    }
    o.u32(list.tracks.len().min(u32::MAX as usize) as u32);
    o.u32(0);
    for t in &list.tracks {
        o.u64(t.id);
        for v in [t.x, t.y, t.w, t.h, t.score, t.penalty] {
            o.f64(v);
        }
        o.i32(t.class_id);
        o.u32(t.state);
        o.u32(t.age);
        o.u32(0);
    }
    o.0
}

/// Encodes a stats snapshot and the bridge's counters for another host.
pub fn encode_stats(
    camera: &str,
    bridge_epoch: u64,
    bridge_seq: u64,
    s: &StatsSnapshot,
    bridge: &BridgeCounts,
) -> Vec<u8> {
    let mut o = Out(Vec::with_capacity(ENVELOPE_LEN + camera.len() + STATS_LEN));
    o.envelope(KIND_STATS, bridge_epoch, bridge_seq, camera);
    o.u64(s.taken_ns);
    o.u64(s.frames);
    o.f32(s.fps);
    o.u32(s.frames_missing);
    o.u64(s.dropped);
    o.u64(s.rejected_detections);
    o.latency(&s.ingest);
    o.latency(&s.step);
    o.latency(&s.end_to_end);
    for v in rejections(&s.rejections) {
        o.u64(v);
    }
    for v in [s.dead_nodes_cleaned, s.received, s.last_frame_id, s.stream_epoch, s.tracks_publisher[0]] {
        o.u64(v);
    }
    o.u64(s.tracks_publisher[1]);
    for v in [bridge.forwarded, bridge.missed, bridge.refused, bridge.send_failed] {
        o.u64(v);
    }
    o.0
}

fn rejections(r: &RejectionCounts) -> [u64; 14] {
    [
        r.non_finite,
        r.bad_size,
        r.bad_score,
        r.out_of_image,
        r.too_many,
        r.duplicate_frame,
        r.stream_restart,
        r.frame_gap,
        r.bad_frame,
        r.unknown_pixel_format,
        r.bad_length,
        r.foreign_detector,
        r.queue_overflow,
        r.unfinished,
    ]
}

/// The inverse of [`rejections`], in the same order.
fn set_rejections(q: &mut RejectionCounts, v: [u64; 14]) {
    [
        q.non_finite,
        q.bad_size,
        q.bad_score,
        q.out_of_image,
        q.too_many,
        q.duplicate_frame,
        q.stream_restart,
        q.frame_gap,
        q.bad_frame,
        q.unknown_pixel_format,
        q.bad_length,
        q.foreign_detector,
        q.queue_overflow,
        q.unfinished,
    ] = v;
}

/// The envelope of any message, and the reader positioned after it.
fn envelope(b: &[u8]) -> Result<(Envelope, In<'_>), DecodeError> {
    if b.len() >= 4 && b[..4] != MAGIC {
        return Err(DecodeError::Magic);
    }
    if b.len() < ENVELOPE_LEN {
        return Err(DecodeError::Short { len: b.len(), need: ENVELOPE_LEN, part: "envelope" });
    }
    let mut r = In(b, 4);
    let version = r.u16();
    if version != VERSION {
        return Err(DecodeError::Version { found: version });
    }
    let kind = r.u16();
    let (bridge_epoch, bridge_seq) = (r.u64(), r.u64());
    let len = r.u16() as usize;
    let _reserved = r.u16();
    if b.len() < ENVELOPE_LEN + len {
        return Err(DecodeError::Short { len: b.len(), need: ENVELOPE_LEN + len, part: "camera name" });
    }
    let camera = std::str::from_utf8(&b[ENVELOPE_LEN..ENVELOPE_LEN + len]).map_err(|_| DecodeError::Camera)?;
    r.1 += len;
    Ok((Envelope { kind, bridge_epoch, bridge_seq, camera: camera.to_string() }, r))
}

fn expect(e: &Envelope, kind: u16) -> Result<(), DecodeError> {
    if e.kind == kind {
        Ok(())
    } else {
        Err(DecodeError::Kind { found: e.kind, expected: kind })
    }
}

/// Decodes a track list.
pub fn decode_list(b: &[u8]) -> Result<RemoteList, DecodeError> {
    let (envelope, mut r) = envelope(b)?;
    expect(&envelope, KIND_TRACKS)?;
    if b.len() < r.1 + LIST_HEADER_LEN {
        return Err(DecodeError::Short { len: b.len(), need: r.1 + LIST_HEADER_LEN, part: "list header" });
    }
    let header = TrackListHeader {
        frame_id: r.u64(),
        capture_ns: r.u64(),
        publish_ns: r.u64(),
        sequence: r.u64(),
        stream_epoch: r.u64(),
    };
    let capture_realtime_ns = r.u64();
    let count = r.u32();
    let _reserved = r.u32();
    let need = (count as usize).checked_mul(TRACK_LEN).and_then(|n| n.checked_add(r.1)).unwrap_or(usize::MAX);
    if b.len() != need {
        return Err(DecodeError::Tracks { len: b.len(), count, need });
    }
    let tracks = (0..count)
        .map(|_| {
            let t = WireTrack {
                id: r.u64(),
                x: r.f64(),
                y: r.f64(),
                w: r.f64(),
                h: r.f64(),
                score: r.f64(),
                penalty: r.f64(),
                class_id: r.i32(),
                state: r.u32(),
                age: r.u32(),
                _pad: 0,
            };
            let _pad = r.u32();
            t
        })
        .collect();
    Ok(RemoteList { envelope, list: TrackList { header, tracks }, capture_realtime_ns })
}

/// Decodes a stats snapshot.
pub fn decode_stats(b: &[u8]) -> Result<RemoteStats, DecodeError> {
    let (envelope, mut r) = envelope(b)?;
    expect(&envelope, KIND_STATS)?;
    if b.len() < r.1 + STATS_LEN {
        return Err(DecodeError::Short { len: b.len(), need: r.1 + STATS_LEN, part: "stats body" });
    }
    let mut s = StatsSnapshot {
        taken_ns: r.u64(),
        frames: r.u64(),
        fps: r.f32(),
        frames_missing: r.u32(),
        dropped: r.u64(),
        rejected_detections: r.u64(),
        ingest: r.latency(),
        step: r.latency(),
        end_to_end: r.latency(),
        ..Default::default()
    };
    let mut rej = [0u64; 14];
    rej.iter_mut().for_each(|v| *v = r.u64());
    set_rejections(&mut s.rejections, rej);
    s.dead_nodes_cleaned = r.u64();
    s.received = r.u64();
    s.last_frame_id = r.u64();
    s.stream_epoch = r.u64();
    s.tracks_publisher = [r.u64(), r.u64()];
    let bridge = BridgeCounts { forwarded: r.u64(), missed: r.u64(), refused: r.u64(), send_failed: r.u64() };
    Ok(RemoteStats { envelope, snapshot: s, bridge })
}

/// The capture stamp of a monotonic `capture_ns` on this host's CLOCK_REALTIME.
pub fn realtime_of(capture_ns: u64) -> u64 {
    let age = crate::monotonic_ns().saturating_sub(capture_ns);
    crate::realtime_ns().saturating_sub(age)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn list() -> TrackList {
        TrackList {
            header: TrackListHeader { frame_id: 7, capture_ns: 11, publish_ns: 13, sequence: 6, stream_epoch: 99 },
            tracks: vec![
                WireTrack {
                    id: 3,
                    x: 1.5,
                    y: -2.0,
                    w: 30.0,
                    h: 60.0,
                    score: 0.9,
                    penalty: 0.25,
                    class_id: 2,
                    state: 1,
                    age: 4,
                    _pad: 0,
                },
                WireTrack { id: 9, ..Default::default() },
            ],
        }
    }

    #[test]
    fn a_list_and_a_snapshot_come_back_as_they_went() {
        let b = encode_list("barn-1", 5, 42, &list(), 1234);
        assert_eq!(b.len(), ENVELOPE_LEN + 6 + LIST_HEADER_LEN + 2 * TRACK_LEN);
        let r = decode_list(&b).unwrap();
        assert_eq!((r.envelope.camera.as_str(), r.envelope.bridge_epoch, r.envelope.bridge_seq), ("barn-1", 5, 42));
        assert_eq!((r.list, r.capture_realtime_ns), (list(), 1234));
        let mut s = StatsSnapshot {
            taken_ns: 1,
            frames: 2,
            fps: 29.5,
            frames_missing: 3,
            last_frame_id: 8,
            ..Default::default()
        };
        s.end_to_end.p99_us = 812.5;
        s.rejections.unfinished = 77;
        s.rejections.non_finite = 5;
        s.tracks_publisher = [10, 20];
        let c = BridgeCounts { forwarded: 4, missed: 1, refused: 2, send_failed: 3 };
        let b = encode_stats("barn-1", 5, 0, &s, &c);
        assert_eq!(b.len(), ENVELOPE_LEN + 6 + STATS_LEN);
        let r = decode_stats(&b).unwrap();
        assert_eq!((r.snapshot, r.bridge), (s, c));
    }

    #[test]
    fn foreign_short_and_future_messages_are_refused() {
        let b = encode_list("c", 0, 0, &list(), 0);
        assert_eq!(decode_list(b"hello"), Err(DecodeError::Magic));
        assert!(matches!(decode_list(&b[..20]), Err(DecodeError::Short { .. })));
        assert!(matches!(decode_list(&b[..b.len() - 1]), Err(DecodeError::Tracks { count: 2, .. })));
        assert!(matches!(decode_stats(&b), Err(DecodeError::Kind { found: 1, expected: 2 })));
        let mut v2 = b.clone();
        v2[4] = 2;
        let e = decode_list(&v2).unwrap_err();
        assert_eq!(e, DecodeError::Version { found: 2 });
        assert!(e.to_string().contains("reads version 1 only"), "{e}");
        // A forged count cannot make the decoder read or allocate beyond the message.
        let mut forged = b.clone();
        let at = ENVELOPE_LEN + 1 + 48;
        forged[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(decode_list(&forged), Err(DecodeError::Tracks { .. })));
    }
}
