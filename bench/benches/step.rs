//! Per-frame step time of the tracker core.
//!
//! - `mot17_04/<variant>`: MOT17-04 public FRCNN detections, one thread, no frames (read from
//!   ../shared/data when present, otherwise the group is skipped with a message).
//! - `sim_crowd/<variant>`: the synthetic crowd scene (always available).
//! - `frames_1080p/super`: the synthetic crowd with rendered 1920x1080 frames and HoG (and
//!   `super_no_frame_shift`, the same without the camera's shift read from the frames).
//! - `frame_shift/{picture,motion}`: the two halves of the camera's shift read from a 1080p
//!   frame: reducing the frame to its small grey picture, and the search and fit between two.
//! - `targets/<n>`: Super on a grid of n walking targets, n = 10, 100, 500, 1000, on one thread
//!   (`super`) and with two workers from a pool made once (`super_pool2`, gentrackd
//!   with `threads = 2`).
//!
//! `mot17_04`, `sim_crowd` and `targets` also time `bytetrack_trackforge`, the Rust ByteTrack of
//! the `trackforge` crate (the fastest native peer) with the thresholds `../shared/tools` scores it
//! with, on the same detections in the same run.
//!
//! Each benchmark replays a whole sequence per iteration batch and reports time per frame
//! (throughput in elements = frames). A correctness check runs before timing.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use gentrack::mot::parse_detections;
use gentrack::sim::{generate, Scene};
use gentrack::{Bbox, Detection, FrameInput, Params, Pool, Threads, Tracker, Variant};
use gentrack_bench::replay::{crowd_1080p, grid, peer_frames, replay, replay_peer, replay_with, rgb};
use std::hint::black_box;
use std::time::Duration;

const VARIANTS: [Variant; 3] = [Variant::Simple, Variant::Strengthen, Variant::Super];

fn mot17(c: &mut Criterion) {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/mot17/MOT17-04/det-frcnn.csv");
    let Ok(text) = std::fs::read_to_string(&p) else {
        eprintln!("skipping mot17_04: {} is absent", p.display());
        return;
    };
    let frames = parse_detections(&text).unwrap();
    let mut g = c.benchmark_group("mot17_04");
    g.throughput(Throughput::Elements(frames.len() as u64));
    g.sample_size(20).measurement_time(Duration::from_secs(8));
    for v in VARIANTS {
        assert!(replay(&frames, v, Some((1920.0, 1080.0))) > 20_000, "tracker lost the sequence");
        g.bench_function(v.name(), |b| b.iter(|| black_box(replay(&frames, v, Some((1920.0, 1080.0))))));
    }
    let peer = peer_frames(&frames);
    assert!(replay_peer(&peer) > 20_000, "the peer lost the sequence");
    g.bench_function("bytetrack_trackforge", |b| b.iter(|| black_box(replay_peer(&peer))));
    g.finish();
}

fn sim(c: &mut Criterion) {
    let seq = generate(Scene::Crowd, 300, 1);
    let frames: Vec<Vec<Detection>> = seq.frames.iter().map(|f| f.detections.clone()).collect();
    let mut g = c.benchmark_group("sim_crowd");
    g.throughput(Throughput::Elements(frames.len() as u64));
    g.sample_size(20);
    for v in VARIANTS {
        assert!(replay(&frames, v, None) > 3000);
        g.bench_function(v.name(), |b| b.iter(|| black_box(replay(&frames, v, None))));
    }
    let peer = peer_frames(&frames);
    assert!(replay_peer(&peer) > 3000);
    g.bench_function("bytetrack_trackforge", |b| b.iter(|| black_box(replay_peer(&peer))));
    g.finish();
}

fn frames_1080p(c: &mut Criterion) {
    let (seq, imgs) = crowd_1080p();
    let run_params = |params: Params, fan: &dyn Fn(&mut Tracker, &FrameInput) -> usize| {
        let mut t = Tracker::new(params, 0).unwrap();
        let mut n = 0;
        for (k, f) in seq.frames.iter().enumerate() {
            let image = Some(rgb(&seq, &imgs[k]));
            let input = FrameInput { frame: k as u64 + 1, detections: &f.detections, image, image_size: None };
            n += fan(&mut t, &input);
        }
        n
    };
    let run_on =
        |fan: &dyn Fn(&mut Tracker, &FrameInput) -> usize| run_params(Params::for_variant(Variant::Super), fan);
    let run = |threads: usize| run_on(&|t, i| t.step_with(i, &Threads(threads)).tracks.len());
    let mut still = Params::for_variant(Variant::Super);
    still.camera.from_frames = 0;
    let run_still = || run_params(still.clone(), &|t, i| t.step(i).tracks.len());
    let pool = Pool::new(2).unwrap();
    let run_pool = || run_on(&|t, i| t.step_with(i, &pool).tracks.len());
    assert!(run(1) > 300);
    assert_eq!(run(2), run_pool());
    let mut g = c.benchmark_group("frames_1080p");
    g.throughput(Throughput::Elements(seq.frames.len() as u64));
    g.sample_size(20);
    g.bench_function("super", |b| b.iter(|| black_box(run(1))));
    // Without the camera's shift read from the frames (`camera.from_frames` 0): its cost.
    g.bench_function("super_no_frame_shift", |b| b.iter(|| black_box(run_still())));
    // Two workers for the per-target sampling and PSO (gentrackd with `threads = 2`).
    g.bench_function("super_threads2", |b| b.iter(|| black_box(run(2))));
    // The same two workers as a pool made once (what gentrackd and `gentrack track` run with
    // `threads = 2`).
    g.bench_function("super_pool2", |b| b.iter(|| black_box(run_pool())));
    // The part of the step on the daemon's latency path: the stage that needs no detections
    // (`Tracker::prepare`: sampling, PSO, the frame's picture) runs untimed before each
    // frame's detections, as the daemon runs it ahead.
    g.bench_function("super_after_prepare", |b| {
        b.iter_custom(|iters| {
            let mut spent = std::time::Duration::ZERO;
            for _ in 0..iters {
                let mut t = Tracker::new(Params::for_variant(Variant::Super), 0).unwrap();
                for (k, f) in seq.frames.iter().enumerate() {
                    let image = Some(rgb(&seq, &imgs[k]));
                    let input = FrameInput { frame: k as u64 + 1, detections: &f.detections, image, image_size: None };
                    let ahead = t.prepare(input.frame, image, &gentrack::Sequential);
                    let t0 = std::time::Instant::now();
                    black_box(t.step_prepared(&input, Some(ahead), &gentrack::Sequential));
                    spent += t0.elapsed();
                }
            }
            spent
        })
    });
    g.finish();
}

fn frame_shift(c: &mut Criterion) {
    use gentrack::frame_shift::{motion, Picture, Thumb};
    let (seq, imgs) = crowd_1080p();
    let view = |k: usize| rgb(&seq, &imgs[k]);
    let boxes = |k: usize| seq.frames[k].detections.iter().map(|d| d.bbox).collect::<Vec<Bbox>>();
    let thumbs: Vec<Thumb> = (0..seq.frames.len()).map(|k| Thumb::new(&view(k), &boxes(k))).collect();
    assert!((1..thumbs.len()).filter(|&k| motion(&thumbs[k - 1], &thumbs[k]).is_some()).count() > 20);
    let mut g = c.benchmark_group("frame_shift");
    g.throughput(Throughput::Elements(seq.frames.len() as u64));
    g.sample_size(20);
    g.bench_function("picture", |b| b.iter(|| (0..imgs.len()).for_each(|k| drop(black_box(Picture::new(&view(k)))))));
    g.bench_function("motion", |b| {
        b.iter(|| (1..thumbs.len()).filter_map(|k| black_box(motion(&thumbs[k - 1], &thumbs[k]))).count())
    });
    g.finish();
}

fn targets(c: &mut Criterion) {
    let mut g = c.benchmark_group("targets");
    g.sample_size(10);
    let pool = Pool::new(2).unwrap();
    for n in [10usize, 100, 500, 1000] {
        let frames = grid(n, 30);
        assert!(replay(&frames[..5], Variant::Super, None) >= n * 3);
        g.throughput(Throughput::Elements(frames.len() as u64));
        g.bench_with_input(BenchmarkId::new("super", n), &frames, |b, fr| {
            b.iter(|| black_box(replay(fr, Variant::Super, None)))
        });
        assert_eq!(replay_with(&frames, Variant::Super, None, &pool), replay(&frames, Variant::Super, None));
        g.bench_with_input(BenchmarkId::new("super_pool2", n), &frames, |b, fr| {
            b.iter(|| black_box(replay_with(fr, Variant::Super, None, &pool)))
        });
        let peer = peer_frames(&frames);
        assert!(replay_peer(&peer) >= n * 20, "the peer lost the grid");
        g.bench_with_input(BenchmarkId::new("bytetrack_trackforge", n), &peer, |b, fr| {
            b.iter(|| black_box(replay_peer(fr)))
        });
    }
    g.finish();
}

criterion_group!(benches, mot17, sim, frames_1080p, frame_shift, targets);
criterion_main!(benches);
