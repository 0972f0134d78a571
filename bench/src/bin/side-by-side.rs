//! Step time of the variants and of trackforge's ByteTrack, replayed in turn: every round
//! replays each contender once, and each one's fastest round is reported, per frame.
//!
//! On a VM whose speed moves by a third from one minute to the next, criterion's means taken
//! one benchmark after another can put two contenders in different minutes; taking turns puts
//! every contender in every minute, and the fastest round is each one's time in the quietest.
//!
//! `crowd_1080p` is the sim crowd's first 30 frames rendered at 1920x1080 (the criterion
//! group `frames_1080p`), tracked with its frames (HoG appearance and the camera's shift read
//! from them); the peer uses no frames and is not timed there.
//!
//! usage: side-by-side [--rounds N] [--workload mot17_04|sim_crowd|grid_N|crowd_1080p]...

use clap::Parser;
use gentrack::mot::parse_detections;
use gentrack::sim::{generate, Scene, Sequence};
use gentrack::{Detection, FrameInput, Params, Tracker, Variant};
use gentrack_bench::replay::{crowd_1080p, grid, peer_frames, replay, replay_peer, rgb};
use std::hint::black_box;
use std::time::Instant;

#[derive(Parser)]
#[command(about = "Variants and trackforge's ByteTrack replayed in turn; the fastest round of each")]
struct Args {
    /// Rounds: each contender replays the workload once a round.
    #[arg(long, default_value_t = 20)]
    rounds: usize,
    /// Workloads: mot17_04 (../shared/data, skipped when absent), sim_crowd, grid_N (N targets),
    /// crowd_1080p (with rendered frames).
    #[arg(long, default_values_t = ["mot17_04".to_string(), "sim_crowd".to_string(), "grid_1000".to_string()])]
    workload: Vec<String>,
}

/// A workload: its detections frame by frame and the image size the tracker is told.
type Workload = (Vec<Vec<Detection>>, Option<(f64, f64)>);

/// The workload called `name`, or why there is none.
fn frames_of(name: &str) -> Result<Workload, String> {
    match name {
        "mot17_04" => {
            let p =
                std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/mot17/MOT17-04/det-frcnn.csv");
            let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
            Ok((parse_detections(&text).map_err(|e| e.to_string())?, Some((1920.0, 1080.0))))
        }
        "sim_crowd" => Ok((generate(Scene::Crowd, 300, 1).frames.into_iter().map(|f| f.detections).collect(), None)),
        _ => match name.strip_prefix("grid_").and_then(|n| n.parse::<usize>().ok()) {
            Some(n) if n > 0 => Ok((grid(n, 30), None)),
            _ => Err(format!("unknown workload `{name}`")),
        },
    }
}

/// `variant` over `seq` with its rendered RGB frames, one thread; the tracks reported in all.
fn replay_frames(seq: &Sequence, imgs: &[Vec<u8>], variant: Variant) -> usize {
    let mut t = Tracker::new(Params::for_variant(variant), 0).expect("the defaults are valid");
    let mut n = 0;
    for (k, f) in seq.frames.iter().enumerate() {
        let image = Some(rgb(seq, &imgs[k]));
        let input = FrameInput { frame: k as u64 + 1, detections: &f.detections, image, image_size: None };
        n += t.step(&input).tracks.len();
    }
    n
}

/// Each of `contenders` run once a round, in turn, for `rounds` rounds: its fastest round in
/// seconds.
fn fastest<const N: usize>(rounds: usize, contenders: [&dyn Fn() -> usize; N]) -> [f64; N] {
    let mut best = [f64::INFINITY; N];
    for _ in 0..rounds {
        for (b, run) in best.iter_mut().zip(&contenders) {
            let t = Instant::now();
            run();
            *b = b.min(t.elapsed().as_secs_f64());
        }
    }
    best
}

fn main() {
    let args = Args::parse();
    println!("| workload | Simple | Strengthen | Super | trackforge ByteTrack | Super / peer | Simple / peer |");
    println!("|---|---|---|---|---|---|---|");
    let show = |x: f64| if x >= 1000.0 { format!("{:.2} ms", x / 1000.0) } else { format!("{x:.1} us") };
    let variants = [Variant::Simple, Variant::Strengthen, Variant::Super];
    for name in &args.workload {
        if name == "crowd_1080p" {
            let (seq, imgs) = crowd_1080p();
            let (seq, imgs) = (&seq, &imgs);
            let [a, b, c] = variants.map(|v| move || black_box(replay_frames(seq, imgs, v)));
            let best = fastest(args.rounds, [&a, &b, &c]);
            let us = best.map(|s| s * 1e6 / seq.frames.len() as f64);
            println!("| {name} | {} | {} | {} | - | - | - |", show(us[0]), show(us[1]), show(us[2]));
            continue;
        }
        let (frames, size) = match frames_of(name) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("skipping {name}: {e}");
                continue;
            }
        };
        let peer = peer_frames(&frames);
        let frames = &frames;
        let [a, b, c] = variants.map(|v| move || black_box(replay(frames, v, size)));
        let best = fastest(args.rounds, [&a, &b, &c, &|| black_box(replay_peer(&peer))]);
        let us = best.map(|s| s * 1e6 / frames.len() as f64);
        println!(
            "| {name} | {} | {} | {} | {} | {:.2} | {:.2} |",
            show(us[0]),
            show(us[1]),
            show(us[2]),
            show(us[3]),
            us[2] / us[3],
            us[0] / us[3]
        );
    }
}
