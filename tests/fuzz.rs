//! Property-based fuzzing of everything that takes outside input: the file parsers, the
//! evaluator, the tracker step on arbitrary detection lists and images. None may panic; parse
//! errors must name a line inside the input; tracker output must stay finite.
//!
//! Cases per property: `PROPTEST_CASES` (default 256 in the normal run; the long runs recorded
//! in bench/README.md used 20000). Failures are kept by proptest under `proptest-regressions/`
//! and replayed first on every run.

use gentrack::eval::{evaluate_sequence, Benchmark};
use gentrack::mot::{parse_detections, parse_rows};
use gentrack::{Bbox, Detection, FrameInput, ImageView, Params, PixelFormat, Tracker, Variant};
use proptest::prelude::*;

fn float() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -2000.0f64..4000.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => Just(1e300),
        1 => Just(-1e-300),
    ]
}

fn detection() -> impl Strategy<Value = Detection> {
    (float(), float(), float(), float(), prop_oneof![4 => 0.0f64..1.0, 1 => float()], -3i32..5)
        .prop_map(|(x, y, w, h, score, class_id)| Detection { bbox: Bbox::from_tlwh(x, y, w, h), score, class_id })
}

fn line_fragment() -> impl Strategy<Value = String> {
    prop_oneof![
        "[0-9]{1,4}".prop_map(|s| s),
        "-?[0-9]{1,4}\\.[0-9]{0,3}".prop_map(|s| s),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("".to_string()),
        "[a-zA-Z_ ]{0,6}".prop_map(|s| s),
    ]
}

fn text() -> impl Strategy<Value = String> {
    let row = prop::collection::vec(line_fragment(), 0..11).prop_map(|v| v.join(","));
    prop::collection::vec(row, 0..12).prop_map(|rows| rows.join("\n"))
}

/// Well-formed MOT rows with hostile values: repeated ids, zero or negative sizes, classes
/// outside the known ones, frames beyond the sequence.
fn rows_text(gt: bool) -> impl Strategy<Value = String> {
    let row = (1u64..22, -1i64..6, -50.0f64..300.0, -50.0f64..300.0, -5.0f64..120.0, -5.0f64..120.0, 0u8..3, -1i32..14)
        .prop_map(move |(f, id, x, y, w, h, conf, class)| {
            if gt {
                format!("{f},{id},{x:.1},{y:.1},{w:.1},{h:.1},{conf},{class},1")
            } else {
                format!("{f},{id},{x:.1},{y:.1},{w:.1},{h:.1},0.9,-1,-1,-1")
            }
        });
    prop::collection::vec(row, 0..40).prop_map(|v| v.join("\n"))
}

proptest! {
    #[test]
    fn parsers_never_panic_and_name_a_real_line(t in text(), header in any::<bool>()) {
        let t = if header { format!("Frame,X_UL,Y_UL,W,H,PDET\n{t}") } else { t };
        let lines = t.lines().count().max(1);
        if let Err(e) = parse_detections(&t) {
            prop_assert!(e.line >= 1 && e.line <= lines, "line {} of {}", e.line, lines);
        }
        for cols in [6, 7] {
            if let Err(e) = parse_rows(&t, cols) {
                prop_assert!(e.line >= 1 && e.line <= lines);
            }
        }
    }

    #[test]
    fn evaluator_never_panics(gt in rows_text(true), res in rows_text(false), len in 0u64..20) {
        if let (Ok(g), Ok(r)) = (parse_rows(&gt, 7), parse_rows(&res, 6)) {
            for b in [Benchmark::Mot17, Benchmark::Mot15] {
                if let Ok(s) = evaluate_sequence(&g, &r, len, b) {
                    let m = s.metrics();
                    prop_assert!(m.hota.is_finite() && (0.0..=100.0).contains(&m.hota));
                }
            }
        }
    }

    #[test]
    fn tracker_step_survives_arbitrary_detections(
        frames in prop::collection::vec(prop::collection::vec(detection(), 0..12), 1..12),
        variant in prop_oneof![Just(Variant::Simple), Just(Variant::Strengthen), Just(Variant::Super)],
        seed in any::<u64>(),
    ) {
        let mut t = Tracker::new(Params::for_variant(variant), seed).unwrap();
        for (k, dets) in frames.iter().enumerate() {
            let out = t.step(&FrameInput { frame: k as u64 + 1, detections: dets, image: None, image_size: Some((1920.0, 1080.0)) });
            for tr in &out.tracks {
                prop_assert!(tr.bbox.is_valid(), "{:?}", tr.bbox);
                prop_assert!((0.0..=1.0).contains(&tr.penalty));
            }
        }
    }

    #[test]
    fn appearance_path_survives_arbitrary_boxes_and_images(
        frames in prop::collection::vec(prop::collection::vec(detection(), 0..6), 1..6),
        w in 1usize..64, h in 1usize..64, pad in 0usize..5, fmt in 0u8..3, seed in any::<u64>(),
    ) {
        let format = [PixelFormat::Gray8, PixelFormat::Rgb8, PixelFormat::Bgr8][fmt as usize];
        let stride = w * format.bytes_per_pixel() + pad;
        let data: Vec<u8> = (0..stride * h).map(|i| (i as u64).wrapping_mul(seed | 1) as u8).collect();
        let img = ImageView::new(&data, w, h, stride, format).unwrap();
        let mut t = Tracker::new(Params::default(), seed).unwrap();
        for (k, dets) in frames.iter().enumerate() {
            let out = t.step(&FrameInput { frame: k as u64 + 1, detections: dets, image: Some(img), image_size: None });
            for tr in &out.tracks {
                prop_assert!(tr.bbox.is_valid());
            }
        }
    }
}
