//! Benchmarks for gentrack live in `benches/`; see README.md. The binaries share the paced
//! detector below.

use gentrack_wire as wire;
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

/// Width of the benchmarks' rendered frames.
pub const W: usize = 1920;
/// Height of the benchmarks' rendered frames.
pub const H: usize = 1080;

/// A detector on its own node: once the daemon and a track subscriber are there, publishes
/// `seq`'s detection lists at `fps`, each after its 1920x1080 RGB frame when `frames` is not
/// empty (reused in turn; `inference` between the frame and its list, as a detector's
/// inference would take), stamped as a camera writing into shared memory would stamp them.
pub fn paced_detector(
    prefix: &str,
    camera: &str,
    seq: &gentrack::sim::Sequence,
    frames: &[Vec<u8>],
    fps: f64,
    inference: Duration,
) {
    let node = wire::create_node::<ipc::Service>(prefix).expect("a node");
    let svc = wire::Services::open(&node, camera).unwrap();
    let dp = svc.detections.publisher_builder().initial_max_slice_len(wire::MAX_DETECTIONS).create().unwrap();
    let dn = svc.detections_event.notifier_builder().create().unwrap();
    let fp = svc.frames.publisher_builder().initial_max_slice_len(W * H * 3).max_loaned_samples(2).create().unwrap();
    let fnote = svc.frames_event.notifier_builder().create().unwrap();
    let t0 = Instant::now();
    while svc.detections.dynamic_config().number_of_subscribers() == 0
        || svc.tracks.dynamic_config().number_of_subscribers() == 0
    {
        assert!(t0.elapsed() < Duration::from_secs(30), "no daemon or tap");
        std::thread::sleep(Duration::from_millis(10));
    }
    let period = Duration::from_secs_f64(1.0 / fps);
    let start = Instant::now();
    for (k, f) in seq.frames.iter().enumerate() {
        if let Some(w) = (start + period * k as u32).checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        let frame_id = k as u64 + 1;
        let mut capture_ns = wire::monotonic_ns();
        if !frames.is_empty() {
            let s = fp.loan_slice_uninit(W * H * 3).unwrap();
            let mut s = s.write_from_slice(&frames[k % frames.len()]);
            capture_ns = wire::monotonic_ns();
            *s.user_header_mut() = wire::FrameHeader {
                frame_id,
                capture_ns,
                width: W as u32,
                height: H as u32,
                stride: (W * 3) as u32,
                pixel_format: wire::WirePixelFormat::Rgb8 as u32,
            };
            s.send().unwrap();
            fnote.notify().unwrap();
            // A detector's inference between the frame and its detections.
            if !inference.is_zero() {
                std::thread::sleep(inference);
            }
        }
        // The list is written into its loaned sample, then stamped (without a frame) and sent.
        let s = dp.loan_slice_uninit(f.detections.len()).unwrap();
        let mut s = s.write_from_fn(|i| wire::WireDetection::from_core(&f.detections[i]));
        if frames.is_empty() {
            capture_ns = wire::monotonic_ns();
        }
        *s.user_header_mut() =
            wire::DetectionListHeader { frame_id, capture_ns, image_width: W as u32, image_height: H as u32 };
        s.send().unwrap();
        dn.notify().unwrap();
    }
}
