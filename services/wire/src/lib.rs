//! The wire contract between gentrack processes: service names, QoS, and the `#[repr(C)]`
//! zero-copy types with explicit, versioned type names. `services/wire/README.md` gives the byte layouts
//! for publishers written in other languages. Every process opens services through
//! [`Services`] so that QoS settings always agree.

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

pub mod checked;
mod error;
mod names;
pub mod node;
pub mod peer;
pub mod remote;
#[cfg(feature = "zenoh")]
pub mod zenoh_link;

pub use error::WireError;
pub use names::{check_camera, check_prefix, MAX_CAMERA_LEN, MAX_PREFIX_LEN};
pub use node::create_node;

/// Version suffix of every type name; bump on any layout change so mismatched peers fail at
/// connect time instead of misreading bytes.
pub const WIRE_VERSION: u32 = 2;

/// Header of a detection list (user header of `gentrack/<camera>/detections`).
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("gentrack.DetectionListHeader.v1")]
#[repr(C)]
pub struct DetectionListHeader {
    /// Frame id from the detector, increasing by one per frame.
    pub frame_id: u64,
    /// Capture time of the frame, CLOCK_MONOTONIC nanoseconds.
    pub capture_ns: u64,
    /// Image width in pixels (0 if unknown).
    pub image_width: u32,
    /// Image height in pixels (0 if unknown).
    pub image_height: u32,
}

/// One detection: top-left box in pixels, confidence, class id. Doubles, so a daemon tracks
/// exactly what `gentrack track` reads from a file.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("gentrack.Detection.v1")]
#[repr(C)]
pub struct WireDetection {
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
    pub score: f64,
    pub class_id: i32,
    pub _pad: u32,
}

/// Pixel formats on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum WirePixelFormat {
    Gray8 = 1,
    Rgb8 = 2,
    Bgr8 = 3,
}

impl WirePixelFormat {
    /// From the header's number; `None` for an unknown format.
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            1 => Some(Self::Gray8),
            2 => Some(Self::Rgb8),
            3 => Some(Self::Bgr8),
            _ => None,
        }
    }

    /// The core's pixel format.
    pub fn to_core(self) -> gentrack::PixelFormat {
        match self {
            Self::Gray8 => gentrack::PixelFormat::Gray8,
            Self::Rgb8 => gentrack::PixelFormat::Rgb8,
            Self::Bgr8 => gentrack::PixelFormat::Bgr8,
        }
    }
}

/// Header of a frame (user header of `gentrack/<camera>/frames`, payload `[u8]`).
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("gentrack.FrameHeader.v1")]
#[repr(C)]
pub struct FrameHeader {
    pub frame_id: u64,
    pub capture_ns: u64,
    pub width: u32,
    pub height: u32,
    /// Bytes per row.
    pub stride: u32,
    /// A [`WirePixelFormat`] number.
    pub pixel_format: u32,
}

/// Header of a track list (user header of `gentrack/<camera>/tracks`).
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("gentrack.TrackListHeader.v2")]
#[repr(C)]
pub struct TrackListHeader {
    pub frame_id: u64,
    /// Capture time of the frame the list belongs to (CLOCK_MONOTONIC ns).
    pub capture_ns: u64,
    /// When the daemon published the list (CLOCK_MONOTONIC ns).
    pub publish_ns: u64,
    /// Lists published on this service since the daemon started, from 0.
    pub sequence: u64,
    /// When the stream the track ids belong to started (CLOCK_REALTIME ns): a daemon start or a
    /// detector restart. Track ids restart at 1 with every stream, so `(stream_epoch, id)` is
    /// what names one target across daemon restarts.
    pub stream_epoch: u64,
}

/// Track states on the wire.
pub const TRACK_STRONG: u32 = 0;
/// A track not matched this frame.
pub const TRACK_WEAK: u32 = 1;
/// A track started this frame.
pub const TRACK_NEW: u32 = 2;

/// One reported track.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("gentrack.Track.v1")]
#[repr(C)]
pub struct WireTrack {
    pub id: u64,
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
    pub score: f64,
    pub penalty: f64,
    pub class_id: i32,
    /// [`TRACK_STRONG`], [`TRACK_WEAK`] or [`TRACK_NEW`].
    pub state: u32,
    pub age: u32,
    pub _pad: u32,
}

/// Latency percentiles of one stage in microseconds.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("gentrack.LatencySummary.v1")]
#[repr(C)]
pub struct LatencySummary {
    pub p50_us: f32,
    pub p99_us: f32,
    pub p999_us: f32,
    pub max_us: f32,
}

/// Rejections by kind since the daemon started (see gentrackd's `validate` module).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("gentrack.RejectionCounts.v2")]
#[repr(C)]
pub struct RejectionCounts {
    pub non_finite: u64,
    pub bad_size: u64,
    pub bad_score: u64,
    pub out_of_image: u64,
    pub too_many: u64,
    pub duplicate_frame: u64,
    pub stream_restart: u64,
    pub frame_gap: u64,
    pub bad_frame: u64,
    pub unknown_pixel_format: u64,
    /// Samples (lists or frames) whose element count is more than their publisher could have
    /// loaned: forged or corrupt, dropped unread.
    pub bad_length: u64,
    /// Lists and frames from a second detector while the camera's first one is connected.
    pub foreign_detector: u64,
    /// Lists dropped, oldest first, because the daemon's pending queue was full.
    pub queue_overflow: u64,
    /// Lists received but left untracked when shutdown's deadline passed.
    pub unfinished: u64,
}

impl RejectionCounts {
    /// All detection-level rejections.
    pub fn detections(&self) -> u64 {
        [self.non_finite, self.bad_size, self.bad_score, self.out_of_image, self.too_many]
            .iter()
            .fold(0u64, |a, v| a.saturating_add(*v))
    }

    /// Lists the daemon knows it lost: ids skipped on the way, dropped from its full queue, or
    /// left at shutdown.
    pub fn lists_lost(&self) -> u64 {
        self.frame_gap.saturating_add(self.queue_overflow).saturating_add(self.unfinished)
    }
}

/// Periodic statistics of one camera (payload of `gentrack/<camera>/stats`).
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("gentrack.StatsSnapshot.v2")]
#[repr(C)]
pub struct StatsSnapshot {
    /// CLOCK_MONOTONIC ns when the snapshot was taken.
    pub taken_ns: u64,
    /// Detection lists tracked since start.
    pub frames: u64,
    /// Frames per second over the last interval.
    pub fps: f32,
    /// Detection lists tracked without their frame because it did not come in time.
    pub frames_missing: u32,
    /// Detection lists lost: frame ids skipped, dropped from the daemon's full queue, or left
    /// at shutdown ([`RejectionCounts::lists_lost`]).
    pub dropped: u64,
    /// Detections rejected as invalid.
    pub rejected_detections: u64,
    /// Stages: capture to receipt by the daemon, the tracker step once the detections are there
    /// (the stage run ahead of them excluded), and capture to publish.
    pub ingest: LatencySummary,
    pub step: LatencySummary,
    pub end_to_end: LatencySummary,
    /// Rejections by kind.
    pub rejections: RejectionCounts,
    /// Dead peer nodes cleaned up (a detector killed mid-stream, say).
    pub dead_nodes_cleaned: u64,
    /// Detection lists taken off the wire since start (before any check).
    pub received: u64,
    /// Frame id of the last list tracked (0 before the first).
    pub last_frame_id: u64,
    /// The current stream's epoch (see [`TrackListHeader::stream_epoch`]).
    pub stream_epoch: u64,
    /// The daemon's track-list publisher ([`iceoryx2`]'s `UniquePublisherId` as a u128, low
    /// half first): consumers accept track lists from this publisher only.
    pub tracks_publisher: [u64; 2],
}

impl StatsSnapshot {
    /// The announced track-list publisher as iceoryx2 numbers it.
    pub fn tracks_publisher_id(&self) -> u128 {
        self.tracks_publisher[0] as u128 | (self.tracks_publisher[1] as u128) << 64
    }

    /// Splits a publisher id for [`StatsSnapshot::tracks_publisher`].
    pub fn split_id(id: u128) -> [u64; 2] {
        [id as u64, (id >> 64) as u64]
    }
}

/// Current CLOCK_MONOTONIC time in nanoseconds, the clock of every timestamp on the wire.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec and CLOCK_MONOTONIC is always available on
    // Linux; clock_gettime writes only into it.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Current CLOCK_REALTIME time in nanoseconds: the stream epochs, which must differ across
/// daemon restarts (the monotonic clock starts again at boot).
pub fn realtime_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// Service name of a camera's topic.
pub fn service_name(camera: &str, topic: &str) -> String {
    format!("gentrack/{camera}/{topic}")
}

/// Most detections a list may carry (and the initial slice length of its publisher).
pub const MAX_DETECTIONS: usize = 1024;
/// Most tracks a list may carry initially; the publisher grows beyond it.
pub const MAX_TRACKS: usize = 1024;
/// Frame payloads start on 64-byte boundaries.
pub const FRAME_ALIGNMENT: usize = 64;
/// Queue depth of the detection subscriber (lists, about 8 s at 30 fps).
pub const DETECTION_BUFFER: usize = 256;
/// Queue depth of the frame subscriber.
pub const FRAME_BUFFER: usize = 8;
/// Frames a subscriber may hold at once: the daemon keeps a few while their detection lists
/// are on the way, so the iceoryx2 default of 2 is too few.
pub const FRAME_BORROWS: usize = FRAME_BUFFER + 2;
/// Queue depth of a track-list subscriber.
pub const TRACK_BUFFER: usize = 256;
/// Widest and tallest frame the daemon accepts, in pixels.
pub const MAX_FRAME_SIDE: u32 = 16384;

/// iceoryx2 configuration with the given global prefix, so parallel runs never cross-talk.
pub fn config(prefix: &str) -> Result<Config, WireError> {
    check_prefix(prefix)?;
    let mut c = Config::default();
    c.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|_| WireError::BadPrefix { prefix: prefix.to_string(), reason: "is not a file name" })?;
    Ok(c)
}

/// Every file iceoryx2 keeps under /dev/shm whose name starts with `prefix` (none for an empty
/// prefix): the one scanner of the shared-memory folder.
pub fn shm_files(prefix: &str) -> Vec<std::path::PathBuf> {
    let Ok(dir) = std::fs::read_dir("/dev/shm") else { return Vec::new() };
    dir.flatten()
        .filter(|e| !prefix.is_empty() && e.file_name().to_string_lossy().starts_with(prefix))
        .map(|e| e.path())
        .collect()
}

/// Removes what iceoryx2 keeps under /dev/shm for `prefix` after every port and node of it is
/// gone: one 16-byte `*.global_mgmt` file per prefix. For short-lived prefixes (tests, the
/// demo, benchmarks); call it only when no process uses the prefix any more. Returns how many
/// files it removed.
pub fn remove_prefix_files(prefix: &str) -> usize {
    shm_files(prefix)
        .into_iter()
        .filter(|p| p.to_string_lossy().ends_with(".global_mgmt"))
        .filter(|p| std::fs::remove_file(p).is_ok())
        .count()
}

/// The prefix from `--iox-prefix`, else `GENTRACK_IOX_PREFIX`, else `gentrack_`.
pub fn prefix_from(arg: Option<&str>) -> String {
    arg.map(str::to_string).or_else(|| std::env::var("GENTRACK_IOX_PREFIX").ok()).unwrap_or_else(|| "gentrack_".into())
}

/// A camera's four topics, each with its event service. `S` is the iceoryx2 service kind:
/// `ipc::Service` for a port kept on one thread, `ipc_threadsafe::Service` for ports and samples
/// handed between threads (the daemon's stage threads); both talk over the same shared memory.
pub struct Services<S: Service = ipc::Service> {
    /// The camera these services belong to.
    pub camera: String,
    pub detections: publish_subscribe::PortFactory<S, [WireDetection], DetectionListHeader>,
    pub detections_event: event::PortFactory<S>,
    pub frames: publish_subscribe::PortFactory<S, [u8], FrameHeader>,
    pub frames_event: event::PortFactory<S>,
    pub tracks: publish_subscribe::PortFactory<S, [WireTrack], TrackListHeader>,
    pub tracks_event: event::PortFactory<S>,
    pub stats: publish_subscribe::PortFactory<S, StatsSnapshot, ()>,
    pub stats_event: event::PortFactory<S>,
}

fn name(camera: &str, topic: &str) -> Result<ServiceName, WireError> {
    check_camera(camera)?;
    let n = service_name(camera, topic);
    n.as_str()
        .try_into()
        .map_err(|_| WireError::BadCamera { name: camera.to_string(), reason: "makes no service name" })
}

impl<S: Service> Services<S> {
    /// The full name of one of this camera's services.
    pub fn camera_service(&self, topic: &str) -> String {
        service_name(&self.camera, topic)
    }

    /// Opens (or creates) every service of `camera` with the contract's QoS. Only one process
    /// may publish stats (the daemon): its announcement of its track-list publisher is what
    /// consumers trust ([`peer::TrackFeed`]).
    pub fn open(node: &Node<S>, camera: &str) -> Result<Self, WireError> {
        fn err<E: core::fmt::Display>(camera: &str, t: &str) -> impl Fn(E) -> WireError {
            let n = service_name(camera, t);
            move |e| WireError::Service { service: n.clone(), detail: e.to_string(), hint: error::SQUATTER_HINT }
        }
        let ev = |t: &str| -> Result<event::PortFactory<S>, WireError> {
            node.service_builder(&name(camera, t)?)
                .event()
                .max_notifiers(8)
                .max_listeners(16)
                .open_or_create()
                .map_err(err(camera, t))
        };
        Ok(Services {
            camera: camera.to_string(),
            detections: node
                .service_builder(&name(camera, "detections")?)
                .publish_subscribe::<[WireDetection]>()
                .user_header::<DetectionListHeader>()
                .enable_safe_overflow(true)
                .subscriber_max_buffer_size(DETECTION_BUFFER)
                .history_size(0)
                .max_publishers(4)
                .max_subscribers(8)
                .open_or_create()
                .map_err(err(camera, "detections"))?,
            detections_event: ev("detections")?,
            frames: node
                .service_builder(&name(camera, "frames")?)
                .publish_subscribe::<[u8]>()
                .user_header::<FrameHeader>()
                .payload_alignment(Alignment::new(FRAME_ALIGNMENT).expect("power of two"))
                .enable_safe_overflow(true)
                .subscriber_max_buffer_size(FRAME_BUFFER)
                .subscriber_max_borrowed_samples(FRAME_BORROWS)
                .history_size(0)
                .max_publishers(4)
                .max_subscribers(8)
                .open_or_create()
                .map_err(err(camera, "frames"))?,
            frames_event: ev("frames")?,
            tracks: node
                .service_builder(&name(camera, "tracks")?)
                .publish_subscribe::<[WireTrack]>()
                .user_header::<TrackListHeader>()
                .enable_safe_overflow(true)
                .subscriber_max_buffer_size(TRACK_BUFFER)
                .history_size(0)
                .max_publishers(2)
                .max_subscribers(16)
                .open_or_create()
                .map_err(err(camera, "tracks"))?,
            tracks_event: ev("tracks")?,
            stats: node
                .service_builder(&name(camera, "stats")?)
                .publish_subscribe::<StatsSnapshot>()
                .enable_safe_overflow(true)
                .subscriber_max_buffer_size(16)
                .history_size(1)
                .max_publishers(1)
                .max_subscribers(16)
                .open_or_create()
                .map_err(err(camera, "stats"))?,
            stats_event: ev("stats")?,
        })
    }
}

/// Sleeps on `waitset` for at most `timeout`, then drains the events of every listener whose
/// guard fired, so the next wait sleeps again. Returns true when SIGINT or SIGTERM arrived.
/// The common wake-up of every subscriber here (tap, stats, dashboard, monitor).
pub fn wait_and_drain<S: Service>(
    waitset: &WaitSet<S>,
    attached: &[(&iceoryx2::port::listener::Listener<S>, &WaitSetGuard<'_, '_, S>)],
    timeout: core::time::Duration,
) -> Result<bool, WireError> {
    let r = waitset
        .wait_and_process_once_with_timeout(
            |id| {
                for (listener, guard) in attached {
                    if id.has_event_from(guard) {
                        let _ = listener.try_wait(|_| {});
                    }
                }
                CallbackProgression::Continue
            },
            timeout,
        )
        .map_err(|e| WireError::WaitSet(e.to_string()))?;
    Ok(matches!(
        r,
        iceoryx2::waitset::WaitSetRunResult::TerminationRequest | iceoryx2::waitset::WaitSetRunResult::Interrupt
    ))
}

impl WireDetection {
    /// To the core's detection.
    pub fn to_core(&self) -> gentrack::Detection {
        gentrack::Detection {
            bbox: gentrack::Bbox::from_tlwh(self.x, self.y, self.w, self.h),
            score: self.score,
            class_id: self.class_id,
        }
    }

    /// From the core's detection.
    pub fn from_core(d: &gentrack::Detection) -> Self {
        let [x, y, w, h] = d.bbox.to_tlwh();
        WireDetection { x, y, w, h, score: d.score, class_id: d.class_id, _pad: 0 }
    }
}

impl WireTrack {
    /// From a reported track.
    pub fn from_core(t: &gentrack::TrackOutput) -> Self {
        let [x, y, w, h] = t.bbox.to_tlwh();
        let state = match t.state {
            gentrack::TrackState::Strong => TRACK_STRONG,
            gentrack::TrackState::Weak => TRACK_WEAK,
            gentrack::TrackState::New => TRACK_NEW,
        };
        WireTrack {
            id: t.id,
            x,
            y,
            w,
            h,
            score: t.score,
            penalty: t.penalty,
            class_id: t.class_id,
            state,
            age: t.age,
            _pad: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::{align_of, size_of};

    /// Pins the byte layout that README.md documents for other languages.
    #[test]
    fn layouts_and_type_names_are_pinned() {
        assert_eq!((size_of::<DetectionListHeader>(), align_of::<DetectionListHeader>()), (24, 8));
        assert_eq!((size_of::<WireDetection>(), align_of::<WireDetection>()), (48, 8));
        assert_eq!((size_of::<FrameHeader>(), align_of::<FrameHeader>()), (32, 8));
        assert_eq!((size_of::<TrackListHeader>(), align_of::<TrackListHeader>()), (40, 8));
        assert_eq!((size_of::<WireTrack>(), align_of::<WireTrack>()), (72, 8));
        assert_eq!((size_of::<LatencySummary>(), align_of::<LatencySummary>()), (16, 4));
        assert_eq!((size_of::<RejectionCounts>(), align_of::<RejectionCounts>()), (112, 8));
        assert_eq!((size_of::<StatsSnapshot>(), align_of::<StatsSnapshot>()), (248, 8));
        // SAFETY: type_name only returns a static string.
        let names = unsafe {
            [
                DetectionListHeader::type_name(),
                WireDetection::type_name(),
                FrameHeader::type_name(),
                TrackListHeader::type_name(),
                WireTrack::type_name(),
                StatsSnapshot::type_name(),
            ]
        };
        assert_eq!(
            names,
            [
                "gentrack.DetectionListHeader.v1",
                "gentrack.Detection.v1",
                "gentrack.FrameHeader.v1",
                "gentrack.TrackListHeader.v2",
                "gentrack.Track.v1",
                "gentrack.StatsSnapshot.v2"
            ]
        );
    }

    #[test]
    fn clock_is_monotonic() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a && a > 0);
    }
}

#[cfg(test)]
mod deploy_config {
    /// deploy/iceoryx2.toml must stay a valid iceoryx2 0.10 configuration with our prefix.
    #[test]
    fn deploy_iceoryx2_toml_is_valid() {
        use iceoryx2::prelude::*;
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../deploy/iceoryx2.toml");
        let c = Config::from_file(&FilePath::new(path.as_bytes()).unwrap()).expect("deploy/iceoryx2.toml parses");
        assert_eq!(c.global.prefix.as_bytes(), b"gentrack_");
    }
}
