//! Replays of detection sequences through the tracker and through the fastest native peer,
//! trackforge's ByteTrack, shared by the criterion benchmarks (`benches/step.rs`) and the
//! `side-by-side` binary.

use gentrack::sim::{generate, render_frames, Scene, Sequence};
use gentrack::{Bbox, Detection, Fanout, FrameInput, ImageView, Params, PixelFormat, Tracker, Variant};

/// The tracker over `frames` on one thread; the number of tracks reported in all.
pub fn replay(frames: &[Vec<Detection>], variant: Variant, size: Option<(f64, f64)>) -> usize {
    replay_with(frames, variant, size, &gentrack::Sequential)
}

/// [`replay`] with the per-target sampling and PSO fanned out through `fan`.
pub fn replay_with<E: Fanout>(frames: &[Vec<Detection>], variant: Variant, size: Option<(f64, f64)>, fan: &E) -> usize {
    let mut t = Tracker::new(Params::for_variant(variant), 0).unwrap();
    let mut n = 0;
    for (k, d) in frames.iter().enumerate() {
        let input = FrameInput { frame: k as u64 + 1, detections: d, image: None, image_size: size };
        n += t.step_with(&input, fan).tracks.len();
    }
    n
}

/// The detections as trackforge takes them: tlwh, score, class.
pub type PeerFrame = Vec<([f32; 4], f32, i64)>;

pub fn peer_frames(frames: &[Vec<Detection>]) -> Vec<PeerFrame> {
    let tlwh = |b: &Bbox| b.to_tlwh().map(|x| x as f32);
    frames.iter().map(|d| d.iter().map(|d| (tlwh(&d.bbox), d.score as f32, 0)).collect()).collect()
}

/// trackforge's ByteTrack over the sequence (track_thresh 0.6, buffer 30, match 0.8, det 0.6).
/// The per-frame copy its `update` takes by value is part of its time, as in its own API.
pub fn replay_peer(frames: &[PeerFrame]) -> usize {
    let mut t = trackforge::trackers::byte_track::ByteTrack::new(0.6, 30, 0.8, 0.6);
    frames.iter().map(|d| t.update(d.clone()).len()).sum()
}

/// n targets on a grid, walking right, every one detected every frame.
pub fn grid(n: usize, frames: usize) -> Vec<Vec<Detection>> {
    let cols = (n as f64).sqrt().ceil() as usize;
    (0..frames)
        .map(|f| {
            (0..n)
                .map(|i| {
                    let (cx, cy) = ((i % cols) as f64, (i / cols) as f64);
                    Detection {
                        bbox: Bbox::from_tlwh(20.0 + cx * 60.0 + f as f64, 20.0 + cy * 110.0, 30.0, 80.0),
                        score: 0.9,
                        class_id: 1,
                    }
                })
                .collect()
        })
        .collect()
}

/// The 1080p workload: the sim crowd, 30 frames, and its rendered RGB frames.
pub fn crowd_1080p() -> (Sequence, Vec<Vec<u8>>) {
    let seq = generate(Scene::Crowd, 30, 2);
    let imgs = render_frames(&seq, seq.frames.len());
    (seq, imgs)
}

/// A rendered frame of `seq` as the tracker reads it.
pub fn rgb<'a>(seq: &Sequence, img: &'a [u8]) -> ImageView<'a> {
    ImageView::new(img, seq.width, seq.height, seq.width * 3, PixelFormat::Rgb8)
        .expect("a frame of the sequence's size")
}
