//! Benchmarks for gentrack live in `benches/`; see README.md. The binaries share the paced
//! detector below and the replays of `replay`.

pub mod replay;

use gentrack_wire as wire;
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

/// Width of the benchmarks' rendered frames.
pub const W: usize = 1920;
/// Height of the benchmarks' rendered frames.
pub const H: usize = 1080;

/// `seq` and its rendered RGB `frames` at `height` rows instead (720 for 720p): every frame
/// resampled (nearest pixel) and every box scaled with it, so the boxes stay on the targets.
pub fn rescaled(
    seq: &gentrack::sim::Sequence,
    frames: &[Vec<u8>],
    height: usize,
) -> (gentrack::sim::Sequence, Vec<Vec<u8>>) {
    let f = height as f64 / seq.height as f64;
    let (w, h) = (((seq.width as f64 * f).round() as usize).max(1), height.max(1));
    let mut out = seq.clone();
    out.width = w;
    out.height = h;
    let scale = |b: &mut gentrack::Bbox| {
        b.u *= f;
        b.v *= f;
        b.w *= f;
        b.h *= f;
    };
    for fr in &mut out.frames {
        fr.detections.iter_mut().for_each(|d| scale(&mut d.bbox));
        fr.gt.iter_mut().for_each(|g| scale(&mut g.bbox));
    }
    let pictures = frames
        .iter()
        .map(|src| {
            let mut dst = Vec::with_capacity(w * h * 3);
            for y in 0..h {
                let sy = ((y as f64 / f) as usize).min(seq.height - 1);
                for x in 0..w {
                    let sx = ((x as f64 / f) as usize).min(seq.width - 1);
                    dst.extend_from_slice(&src[(sy * seq.width + sx) * 3..][..3]);
                }
            }
            dst
        })
        .collect();
    (out, pictures)
}

/// A detector on its own node: once the daemon and a track subscriber are there, publishes
/// `seq`'s detection lists at `fps`, each after its RGB frame (`seq`'s size) when `frames` is not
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
    let (w, h) = (seq.width, seq.height);
    let fp = svc.frames.publisher_builder().initial_max_slice_len(w * h * 3).max_loaned_samples(2).create().unwrap();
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
            let s = fp.loan_slice_uninit(w * h * 3).unwrap();
            let mut s = s.write_from_slice(&frames[k % frames.len()]);
            capture_ns = wire::monotonic_ns();
            *s.user_header_mut() = wire::FrameHeader {
                frame_id,
                capture_ns,
                width: w as u32,
                height: h as u32,
                stride: (w * 3) as u32,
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
            wire::DetectionListHeader { frame_id, capture_ns, image_width: w as u32, image_height: h as u32 };
        s.send().unwrap();
        dn.notify().unwrap();
    }
}
