//! Integration tests of the core on data the project makes itself: determinism across thread
//! counts and processors, accuracy on synthetic scenes (motion-only and with rendered frames),
//! and the evaluator against TrackEval values on committed fixtures.

use gentrack::eval::{evaluate_sequence, Benchmark, Metrics};
use gentrack::mot::{format_results, parse_rows};
use gentrack::sim::{generate, generate_with, render, CameraPath, Scene, Sequence};
use gentrack::{FrameInput, ImageView, Params, PixelFormat, Threads, TrackOutput, Tracker, Variant};

/// Tracks `seq` and returns the MOT result text; `frames` renders and passes every frame.
fn run(seq: &Sequence, variant: Variant, seed: u64, threads: usize, frames: bool) -> String {
    run_with(seq, Params::for_variant(variant), seed, threads, frames)
}

fn run_with(seq: &Sequence, params: Params, seed: u64, threads: usize, frames: bool) -> String {
    let mut out = String::new();
    replay(seq, params, seed, threads, frames, |frame, tracks| format_results(frame, tracks, &mut out));
    out
}

/// Steps a tracker through `seq` (rendering each frame when `frames`) and hands `each` every
/// frame's reported tracks.
fn replay(
    seq: &Sequence,
    params: Params,
    seed: u64,
    threads: usize,
    frames: bool,
    mut each: impl FnMut(u64, &[TrackOutput]),
) {
    let mut t = Tracker::new(params, seed).unwrap();
    let mut buf = Vec::new();
    for (k, f) in seq.frames.iter().enumerate() {
        let image = if frames {
            render(seq, k, &mut buf);
            Some(ImageView::new(&buf, seq.width, seq.height, seq.width * 3, PixelFormat::Rgb8).unwrap())
        } else {
            None
        };
        let input = FrameInput {
            frame: k as u64 + 1,
            detections: &f.detections,
            image,
            image_size: Some((seq.width as f64, seq.height as f64)),
        };
        each(k as u64 + 1, &t.step_with(&input, &Threads(threads)).tracks);
    }
}

fn score(seq: &Sequence, res: &str) -> Metrics {
    let rows = parse_rows(res, 6).unwrap();
    evaluate_sequence(&seq.gt_rows(), &rows, seq.frames.len() as u64, Benchmark::Mot15).unwrap().metrics()
}

#[test]
fn same_seed_same_tracks_for_any_thread_count() {
    let seq = generate(Scene::Crowd, 120, 5);
    for v in [Variant::Simple, Variant::Strengthen, Variant::Super] {
        let one = run(&seq, v, 9, 1, false);
        assert!(!one.is_empty());
        assert_eq!(one, run(&seq, v, 9, 2, false), "{v:?} 2 threads");
        assert_eq!(one, run(&seq, v, 9, 4, false), "{v:?} 4 threads");
    }
    // The seed must matter. Two seeds can give the same tracks on a short scene where no gate
    // decision depends on the particles, so several are tried.
    let nine = run(&seq, Variant::Super, 9, 1, false);
    assert!((10..16).any(|s| run(&seq, Variant::Super, s, 1, false) != nine), "the seed must matter");
}

#[test]
fn appearance_path_is_deterministic_across_threads() {
    let seq = generate(Scene::Barn, 40, 2);
    let one = run(&seq, Variant::Super, 3, 1, true);
    assert_eq!(one, run(&seq, Variant::Super, 3, 3, true));
}

// Accuracy floors: the values measured when these were written (bench/README.md) minus a
// margin of about three points, so a real regression fails and noise does not.
#[test]
fn accuracy_on_sim_crowd() {
    let seq = generate(Scene::Crowd, 300, 21);
    let m = score(&seq, &run(&seq, Variant::Super, 0, 1, false));
    eprintln!("crowd super: {m:?}");
    assert!(m.hota >= CROWD_HOTA - 3.0, "HOTA {}", m.hota);
    assert!(m.idf1 >= CROWD_IDF1 - 3.0, "IDF1 {}", m.idf1);
}

#[test]
fn accuracy_on_sim_barn_with_frames() {
    let seq = generate(Scene::Barn, 200, 22);
    let m = score(&seq, &run(&seq, Variant::Super, 0, 1, true));
    eprintln!("barn super with frames: {m:?}");
    assert!(m.hota >= BARN_HOTA - 3.0, "HOTA {}", m.hota);
    assert!(m.idf1 >= BARN_IDF1 - 3.0, "IDF1 {}", m.idf1);
}

/// A hand-held camera over the barn: with its twelve cows too few tracks agree on the camera's
/// motion for the estimate from tracks, and every cow jumps at once; the shift read from the
/// frames carries the tracks along (bench/README.md, "Camera motion").
#[test]
fn a_shaking_camera_is_followed_from_the_frames() {
    let seq = generate_with(Scene::Barn, 150, 41, CameraPath::Shake);
    let mut off = Params::default();
    off.camera.from_frames = 0;
    let with = score(&seq, &run_with(&seq, Params::default(), 0, 1, true));
    let without = score(&seq, &run_with(&seq, off, 0, 1, true));
    eprintln!("shaken barn, HOTA from frames {} / without {}", with.hota, without.hota);
    assert!(with.hota > without.hota + 10.0, "{} vs {}", with.hota, without.hota);
    assert!(with.idsw < without.idsw, "{} vs {}", with.idsw, without.idsw);
}

/// The reported boxes of a jittery detector are filtered (`output.min_gain`, `src/jitter.rs`):
/// closer to the truth than the detections, with the same matches.
#[test]
fn jittery_boxes_are_reported_smoothed() {
    let seq = generate(Scene::Crowd, 300, 23);
    let mut raw = Params::default();
    raw.output.min_gain = 1.0;
    let filtered = score(&seq, &run_with(&seq, Params::default(), 0, 1, false));
    let detections = score(&seq, &run_with(&seq, raw, 0, 1, false));
    eprintln!("crowd HOTA filtered {} / as detected {}", filtered.hota, detections.hota);
    assert!(filtered.hota > detections.hota + 1.0, "{} vs {}", filtered.hota, detections.hota);
    assert_eq!(filtered.idsw, detections.idsw, "the filter changes no match");
}

/// A cow that comes out from behind another after its track's prediction has drifted off is
/// re-identified by its look (`appearance.reid_margin`) instead of being born again: over four
/// rendered barns Super with frames gives fewer ids and a higher IDF1 than without it (when
/// this was written 57 ids against 59, IDF1 +0.5; barn 54 alone 93.9 against 91.8), and no
/// barn loses.
#[test]
fn a_cow_that_comes_back_keeps_its_id() {
    let mut off = Params::default();
    off.appearance.reid_margin = 1.0;
    let (mut ids, mut idf1) = ([0usize; 2], [0.0f64; 2]);
    for seed in 51..=54 {
        let seq = generate(Scene::Barn, 300, seed);
        let runs = [run_with(&seq, Params::default(), 0, 1, true), run_with(&seq, off.clone(), 0, 1, true)];
        let m: Vec<Metrics> = runs.iter().map(|r| score(&seq, r)).collect();
        eprintln!("barn {seed}: IDF1 with re-identification {} / without {}", m[0].idf1, m[1].idf1);
        assert!(m[0].idf1 >= m[1].idf1 - 0.01, "barn {seed}: {} vs {}", m[0].idf1, m[1].idf1);
        for k in 0..2 {
            let rows = parse_rows(&runs[k], 6).unwrap();
            ids[k] += rows.iter().map(|r| r.id).collect::<std::collections::BTreeSet<_>>().len();
            idf1[k] += m[k].idf1;
        }
    }
    assert!(ids[0] < ids[1], "ids {ids:?}");
    assert!(idf1[0] > idf1[1] + 1.0, "IDF1 sums {idf1:?}");
}

// Measured with the reported boxes filtered by the measured jitter (`output.min_gain`): the
// sims' jittered boxes gain about 3 HOTA from it. The crowd's since the sim's detector clips
// its boxes at the image border, as a real one does (85.7 / 95.7 before: the ground truth
// of a person half out of view goes on past the border).
const CROWD_HOTA: f64 = 80.9;
const CROWD_IDF1: f64 = 91.9;
const BARN_HOTA: f64 = 87.2;
const BARN_IDF1: f64 = 98.2;

#[test]
fn evaluator_matches_trackeval_on_fixtures() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/eval");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let d = e.unwrap().path();
        let name = d.file_name().unwrap().to_string_lossy().to_string();
        let read = |f: &str| std::fs::read_to_string(d.join(f)).unwrap();
        let bench: Benchmark = read("benchmark").trim().parse().unwrap();
        let gt = parse_rows(&read("gt.txt"), 7).unwrap();
        let res = parse_rows(&read("res.txt"), 6).unwrap();
        let len: u64 =
            read("seqinfo.ini").lines().find_map(|l| l.strip_prefix("seqLength=")).unwrap().trim().parse().unwrap();
        let m = evaluate_sequence(&gt, &res, len, bench).unwrap().metrics();
        let tsv = read("trackeval.tsv");
        let mut lines = tsv.lines();
        let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
        let row: Vec<&str> = lines.find(|l| l.split('\t').nth(1) == Some(name.as_str())).unwrap().split('\t').collect();
        let get = |k: &str| -> f64 { row[header.iter().position(|h| *h == k).unwrap()].parse().unwrap() };
        for (k, v) in
            [("HOTA", m.hota), ("DetA", m.deta), ("AssA", m.assa), ("MOTA", m.mota), ("IDF1", m.idf1), ("ATA", m.ata)]
        {
            assert!((v - 100.0 * get(k)).abs() <= 0.05, "{name} {k}: {v} vs {}", 100.0 * get(k));
        }
        assert_eq!(m.idsw as f64, get("IDSW"), "{name} IDSW");
        assert_eq!(m.fp as f64, get("CLR_FP"), "{name} FP");
        assert_eq!(m.fn_ as f64, get("CLR_FN"), "{name} FN");
        n += 1;
    }
    assert!(n >= 5, "fixtures missing: {n}");
}

/// The trace changes nothing and tells everything: the same tracks with it or without, one
/// record per live track and frame, every reported track among them with its id, births
/// without a prediction, expiries marked, and with frames the swarm's best carries appearance.
#[test]
fn the_trace_changes_no_track_and_covers_every_one() {
    let seq = generate(Scene::Barn, 120, 5);
    let mut plain = Tracker::new(Params::default(), 0).unwrap();
    let mut traced = Tracker::new(Params::default(), 0).unwrap();
    let mut trace: Vec<gentrack::TrackTrace> = Vec::new();
    let mut buf = Vec::new();
    let (mut expired, mut with_appearance) = (0, 0);
    for (k, f) in seq.frames.iter().enumerate() {
        render(&seq, k, &mut buf);
        let img = ImageView::new(&buf, seq.width, seq.height, seq.width * 3, PixelFormat::Rgb8).unwrap();
        let input = FrameInput { frame: k as u64 + 1, detections: &f.detections, image: Some(img), image_size: None };
        let a = plain.step(&input);
        let live_before = traced.tracks().len();
        trace.clear();
        let b = traced.step_traced(&input, None, &gentrack::Sequential, Some(&mut trace));
        assert_eq!(a, b, "frame {}", k + 1);
        let born = trace.iter().filter(|r| r.predicted.is_none()).count();
        assert_eq!(trace.len(), live_before + born, "frame {}", k + 1);
        let reported: Vec<u64> = trace.iter().filter(|r| r.reported).map(|r| r.id.unwrap()).collect();
        let mut ids: Vec<u64> = b.tracks.iter().map(|t| t.id).collect();
        ids.sort_unstable();
        let mut got = reported.clone();
        got.sort_unstable();
        assert_eq!(got, ids, "frame {}", k + 1);
        expired += trace.iter().filter(|r| r.expired).count();
        with_appearance += trace.iter().filter(|r| r.best.is_some_and(|b| b.terms.appearance > 0.0)).count();
        // Recovery is judged by the highest history fitness reached, never below the best's own.
        assert!(trace.iter().filter_map(|r| r.best).all(|b| b.history >= b.terms.history));
        assert_eq!(traced.tracks().len(), trace.len() - trace.iter().filter(|r| r.expired).count());
    }
    assert!(expired > 0 && with_appearance > 0, "expired {expired}, with appearance {with_appearance}");
}

/// FNV-1a over every reported track's id and box, to the bit, frame by frame.
fn digest(seq: &Sequence, variant: Variant, frames: bool) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    replay(seq, Params::for_variant(variant), 1, 1, frames, |_, tracks| {
        for o in tracks {
            for v in [o.id, o.bbox.u.to_bits(), o.bbox.v.to_bits(), o.bbox.w.to_bits(), o.bbox.h.to_bits()] {
                for b in v.to_le_bytes() {
                    h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
                }
            }
        }
    });
    h
}

/// The tracks of two short scenes, digested to the bit. The core is compiled for AVX2 too and
/// picks that path at run time; both paths must give these values, so this fails on a
/// processor where they part. A change meant to move tracks updates the digests and says so.
#[test]
fn the_same_tracks_on_every_processor() {
    let crowd = generate(Scene::Crowd, 60, 5);
    let barn = generate(Scene::Barn, 30, 2);
    let got = [
        digest(&crowd, Variant::Simple, false),
        digest(&crowd, Variant::Super, false),
        digest(&barn, Variant::Strengthen, true),
        digest(&barn, Variant::Super, true),
    ];
    assert_eq!(got, [0xa759ac44f238db07, 0x43aaf723650727c5, 0xc07b8683e15925a0, 0xd738a5e50525e90c], "{got:#x?}");
}
