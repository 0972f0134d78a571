//! `gentrack track`: detections in, MOTChallenge results out, with per-frame step statistics.

use crate::files;
use anyhow::{anyhow, bail, Context, Result};
use gentrack::{FrameInput, ImageView, Params, PixelFormat, Pool, Tracker, Variant};
use hdrhistogram::Histogram;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Detections: MOT det.txt or CSV with header Frame,X_UL,Y_UL,W,H,PDET.
    #[arg(long)]
    det: PathBuf,
    /// Results file to write.
    #[arg(long)]
    out: PathBuf,
    /// simple, strengthen or super.
    #[arg(long, default_value = "super")]
    variant: Variant,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads for particle sampling and PSO (results do not depend on it).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Folder of frames named by frame number (000001.jpg, .png, .ppm or .pgm; or img1/ inside).
    #[arg(long)]
    frames: Option<PathBuf>,
    /// Write step-time statistics as JSON here.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Write the tracker's trace here: one JSON line per track and frame (state, prediction,
    /// the swarm's best with its fitness terms, match and cost, penalty, age, recovery). The
    /// tracks are the same with or without it. `bench/scripts/trace-story.py` reads it.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Start from these parameters: `default`, or `paper` (Params::paper: the paper's terms as
    /// written, none of the project's additions); --set applies on top.
    #[arg(long, default_value = "default", value_parser = ["default", "paper"])]
    preset: String,
    /// Override a parameter, NAME=VALUE (repeatable), e.g. --set weak.max_age=40 (`gentrack params` lists them).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
}

#[derive(clap::Args)]
pub struct ParamsArgs {
    /// The variant whose defaults are printed.
    #[arg(long, default_value = "super")]
    variant: Variant,
    /// `default`, or `paper` (Params::paper).
    #[arg(long, default_value = "default", value_parser = ["default", "paper"])]
    preset: String,
    /// Override a parameter first, NAME=VALUE (repeatable), to check a setting.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
}

/// Prints every parameter as `group.name = value`, grouped as `src/params.rs` has them.
pub fn params(a: ParamsArgs) -> Result<()> {
    let mut p = if a.preset == "paper" { Params::paper(a.variant) } else { Params::for_variant(a.variant) };
    apply_overrides(&mut p, &a.set)?;
    p.validate().map_err(|e| anyhow!("{e}"))?;
    let tree = serde_json::to_value(&p)?;
    println!("# gentrack {} parameters, variant {}", a.preset, a.variant.name());
    for name in Params::names() {
        let (g, f) = name.split_once('.').expect("names are group.field");
        println!("{name} = {}", tree[g][f]);
    }
    Ok(())
}

/// Applies `NAME=VALUE` overrides (see `Params::set`).
pub fn apply_overrides(p: &mut Params, sets: &[String]) -> Result<()> {
    for s in sets {
        let (k, v) = s.split_once('=').ok_or_else(|| anyhow!("--set {s}: expected NAME=VALUE"))?;
        p.set(k.trim(), v.trim()).map_err(|e| anyhow!("--set {s}: {e}"))?;
    }
    Ok(())
}

pub struct Frame {
    pub data: Vec<u8>,
    pub width: usize,
    pub height: usize,
    pub format: PixelFormat,
}

pub fn load_frame(dir: &Path, frame: u64) -> Result<Option<Frame>> {
    for sub in ["", "img1"] {
        for ext in ["jpg", "png", "ppm", "pgm"] {
            let p = dir.join(sub).join(format!("{frame:06}.{ext}"));
            if p.is_file() {
                let img = image::open(&p).with_context(|| format!("{}: cannot decode image", p.display()))?;
                let (w, h) = (img.width() as usize, img.height() as usize);
                return Ok(Some(match img {
                    image::DynamicImage::ImageLuma8(g) => {
                        Frame { data: g.into_raw(), width: w, height: h, format: PixelFormat::Gray8 }
                    }
                    other => {
                        Frame { data: other.into_rgb8().into_raw(), width: w, height: h, format: PixelFormat::Rgb8 }
                    }
                }));
            }
        }
    }
    Ok(None)
}

pub fn run(a: Args) -> Result<()> {
    let dets = files::read_detections(&a.det)?;
    if dets.iter().all(|f| f.is_empty()) {
        eprintln!("gentrack track: warning: {} holds no detections; the result will be empty", a.det.display());
    }
    let info = files::seqinfo_near(&a.det)?;
    let mut params = if a.preset == "paper" { Params::paper(a.variant) } else { Params::for_variant(a.variant) };
    apply_overrides(&mut params, &a.set)?;
    let mut tracker = Tracker::new(params, a.seed).map_err(|e| anyhow!("{e}"))?;
    if let Some(d) = &a.frames {
        if !d.is_dir() {
            bail!("{}: not a folder of frames", d.display());
        }
    }
    let n = (dets.len() as u64).max(info.length.unwrap_or(0));
    let size = match (info.width, info.height) {
        (Some(w), Some(h)) => Some((w, h)),
        _ => None,
    };
    let fan = Pool::new(a.threads.max(1)).context("starting the worker threads")?;
    let mut hist = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).expect("histogram bounds");
    let mut out = String::new();
    let tty = std::io::stderr().is_terminal();
    let mut rejected = 0usize;
    let empty = Vec::new();
    let mut trace = match &a.trace {
        Some(p) => Some(TraceFile::create(p)?),
        None => None,
    };
    for f in 1..=n {
        let frame = match &a.frames {
            Some(d) => load_frame(d, f)?,
            None => None,
        };
        let image = match &frame {
            Some(fr) => Some(
                ImageView::new(&fr.data, fr.width, fr.height, fr.width * fr.format.bytes_per_pixel(), fr.format)
                    .map_err(|e| anyhow!("frame {f}: {e}"))?,
            ),
            None => None,
        };
        let d = dets.get((f - 1) as usize).unwrap_or(&empty);
        let t0 = Instant::now();
        let input = FrameInput { frame: f, detections: d, image, image_size: size };
        let r = match trace.as_mut() {
            Some(t) => tracker.step_traced(&input, None, &fan, Some(t as &mut dyn gentrack::Trace)),
            None => tracker.step_with(&input, &fan),
        };
        let dt = t0.elapsed().as_nanos() as u64;
        hist.record(dt.max(1)).ok();
        rejected += r.rejected;
        gentrack::mot::format_results(f, &r.tracks, &mut out);
        if tty && (f % 25 == 0 || f == n) {
            let w = 40usize;
            let k = (f as usize * w) / n as usize;
            eprint!("\r[{}{}] {f}/{n} frames", "#".repeat(k), ".".repeat(w - k));
            if f == n {
                eprintln!();
            }
        }
    }
    if let Some(t) = trace {
        t.finish()?;
    }
    if rejected > 0 {
        eprintln!("gentrack: {}: {rejected} invalid detections rejected (non-finite, non-positive size or score outside [0, 1])", a.det.display());
    }
    std::fs::write(&a.out, out).with_context(|| format!("{}: cannot write", a.out.display()))?;
    if let Some(s) = &a.stats {
        let us = |q: f64| hist.value_at_quantile(q) as f64 / 1000.0;
        let j = serde_json::json!({
            "frames": n,
            "step_us": { "mean": hist.mean() / 1000.0, "p50": us(0.5), "p90": us(0.9), "p99": us(0.99), "max": hist.max() as f64 / 1000.0 }
        });
        let mut f = std::fs::File::create(s).with_context(|| format!("{}: cannot write", s.display()))?;
        writeln!(f, "{}", serde_json::to_string_pretty(&j)?)?;
    }
    Ok(())
}

/// The trace as JSON lines; the first write error is kept and reported at the end.
struct TraceFile {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    failed: Option<std::io::Error>,
}

impl TraceFile {
    fn create(path: &std::path::Path) -> Result<Self> {
        let f = std::fs::File::create(path).with_context(|| format!("{}: cannot write", path.display()))?;
        Ok(TraceFile { path: path.to_path_buf(), out: std::io::BufWriter::new(f), failed: None })
    }

    fn finish(mut self) -> Result<()> {
        if let Some(e) = self.failed.take() {
            return Err(e).with_context(|| format!("{}: cannot write", self.path.display()));
        }
        self.out.flush().with_context(|| format!("{}: cannot write", self.path.display()))
    }
}

impl gentrack::Trace for TraceFile {
    fn track(&mut self, t: &gentrack::TrackTrace) {
        if self.failed.is_some() {
            return;
        }
        let tlwh = |b: &gentrack::Bbox| b.to_tlwh();
        let v = serde_json::json!({
            "frame": t.frame,
            "uid": t.uid,
            "id": t.id,
            "state": format!("{:?}", t.state).to_lowercase(),
            "reported": t.reported,
            "box": tlwh(&t.bbox),
            "predicted": t.predicted.as_ref().map(tlwh),
            "best": t.best.as_ref().map(|b| serde_json::json!({
                "box": tlwh(&b.bbox),
                "best_history": b.history,
                "fitness": b.terms.total,
                "history": b.terms.history,
                "exploration": b.terms.exploration,
                "social": b.terms.social,
                "appearance": b.terms.appearance,
            })),
            "matched": t.matched.map(|(d, cost, motion)| serde_json::json!({"det": d, "cost": cost, "motion": motion})),
            "penalty": t.penalty,
            "age": t.age,
            "hits": t.hits,
            "misses": t.misses,
            "recovered": t.recovered,
            "expired": t.expired,
        });
        if let Err(e) = writeln!(self.out, "{v}") {
            self.failed = Some(e);
        }
    }
}
