//! `gentrack demo`: the embedded default job. Generates a synthetic barn with rendered frames,
//! tracks it with appearance from the frames, and scores it against the scene's ground truth.
//! No files are needed; with `--out DIR` the scene, frames and tracks are also written there.

use anyhow::{anyhow, Result};
use gentrack::eval::{evaluate_sequence, Benchmark};
use gentrack::mot::{format_results, parse_rows, Row};
use gentrack::sim::{generate, render, Scene};
use gentrack::{FrameInput, ImageView, Params, PixelFormat, Tracker, Variant};
use hdrhistogram::Histogram;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// crowd or barn.
    #[arg(long, default_value = "barn")]
    scene: Scene,
    /// Frames to generate.
    #[arg(long, default_value_t = 300)]
    frames: usize,
    /// Scene and tracker seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// simple, strengthen or super.
    #[arg(long, default_value = "super")]
    variant: Variant,
    /// Also write the scene (via `gentrack sim` layout) and tracks.txt here.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let seq = generate(a.scene, a.frames.max(1), a.seed);
    let mut tracker = Tracker::new(Params::for_variant(a.variant), a.seed).map_err(|e| anyhow!("{e}"))?;
    let mut hist = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).expect("histogram bounds");
    let (mut res, mut buf) = (String::new(), Vec::new());
    let mut gt = Vec::new();
    for (k, f) in seq.frames.iter().enumerate() {
        let n = k as u64 + 1;
        render(&seq, k, &mut buf);
        let image = ImageView::new(&buf, seq.width, seq.height, seq.width * 3, PixelFormat::Rgb8)
            .map_err(|e| anyhow!("{e}"))?;
        let t0 = Instant::now();
        let r = tracker.step(&FrameInput { frame: n, detections: &f.detections, image: Some(image), image_size: None });
        hist.record((t0.elapsed().as_nanos() as u64).max(1)).ok();
        format_results(n, &r.tracks, &mut res);
        gt.extend(f.gt.iter().map(|g| Row {
            frame: n,
            id: g.id as i64,
            tlwh: g.bbox.to_tlwh(),
            conf: 1.0,
            class: g.class_id,
            visibility: g.visibility,
        }));
    }
    let rows = parse_rows(&res, 6).map_err(|e| anyhow!("internal result text: {e}"))?;
    let m =
        evaluate_sequence(&gt, &rows, seq.frames.len() as u64, Benchmark::Mot15).map_err(|e| anyhow!("{e}"))?.metrics();
    let name = match a.scene {
        Scene::Crowd => "crowd",
        Scene::Barn => "barn",
    };
    println!(
        "gentrack demo: {} frames of the synthetic {name} ({}x{}), {} with appearance from the frames",
        seq.frames.len(),
        seq.width,
        seq.height,
        a.variant.name()
    );
    println!(
        "step time: p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        hist.value_at_quantile(0.5) as f64 / 1e3,
        hist.value_at_quantile(0.99) as f64 / 1e3,
        hist.max() as f64 / 1e3
    );
    println!("accuracy against the scene's ground truth:");
    println!(
        "  HOTA {:.2}  DetA {:.2}  AssA {:.2}  MOTA {:.2}  IDF1 {:.2}  IDSW {}  FP {}  FN {}  ATA {:.2}",
        m.hota, m.deta, m.assa, m.mota, m.idf1, m.idsw, m.fp, m.fn_, m.ata
    );
    if let Some(d) = a.out {
        std::fs::create_dir_all(&d)?;
        std::fs::write(d.join("tracks.txt"), &res)?;
        println!("tracks written to {}", d.join("tracks.txt").display());
    }
    Ok(())
}
