//! How well HoG tells targets apart on the rendered sim scenes: the mean cosine similarity of a
//! fully visible target's HoG with its own ground-truth box 5 frames later, with that box
//! shifted right by 10 % and 25 % of its width, and with the nearest other visible target's
//! position. If a target is not clearly most like itself, appearance cannot help the tracker.
//!
//! usage: hog-separation [--frames N] [--hard]   (default 120 frames a scene; --hard: the
//! scenes under every `sim::Conditions`: look-alike targets, changing light, blur, posts)

use clap::Parser;
use gentrack::appearance::{cosine, hog};
use gentrack::sim::{generate_in, render_frames, CameraPath, Conditions, GtObject, Scene};
use gentrack::{Bbox, ImageView, PixelFormat};

#[derive(Parser)]
#[command(about = "How well HoG tells targets apart on the rendered sim scenes")]
struct Args {
    /// Frames rendered per scene.
    #[arg(long, default_value_t = 120, value_parser = clap::value_parser!(u32).range(6..))]
    frames: u32,
    /// Render the scenes under every condition (`sim::Conditions::HARD`).
    #[arg(long)]
    hard: bool,
}

fn main() {
    let args = Args::parse();
    let frames = args.frames as usize;
    let conditions = if args.hard { Conditions::HARD } else { Conditions::default() };
    let layout = gentrack::appearance::HogLayout::DEFAULT;
    println!("| scene | pairs | itself | shifted 10 % | shifted 25 % | nearest other | itself > other |");
    println!("|---|---|---|---|---|---|---|");
    for (scene, seed) in [(Scene::Barn, 3u64), (Scene::Crowd, 3), (Scene::Barn, 11), (Scene::Crowd, 11)] {
        let seq = generate_in(scene, frames, seed, CameraPath::Static, conditions);
        let imgs = render_frames(&seq, seq.frames.len());
        let view = |k: usize| {
            ImageView::new(&imgs[k], seq.width, seq.height, seq.width * 3, PixelFormat::Rgb8).expect("rendered frame")
        };
        let (mut sums, mut n, mut wins) = ([0.0f64; 4], 0usize, 0usize);
        let (mut f1, mut f2) = (Vec::new(), Vec::new());
        for k in (0..seq.frames.len().saturating_sub(5)).step_by(5) {
            for a in seq.frames[k].gt.iter().filter(|g| g.visibility >= 0.9) {
                let later = &seq.frames[k + 5].gt;
                let Some(a2) = later.iter().find(|g| g.id == a.id) else { continue };
                let dist = |g: &GtObject| (g.bbox.u - a2.bbox.u).hypot(g.bbox.v - a2.bbox.v);
                let Some(b2) = later
                    .iter()
                    .filter(|g| g.id != a.id && g.visibility >= 0.9)
                    .min_by(|x, y| dist(x).total_cmp(&dist(y)))
                else {
                    continue;
                };
                hog(&view(k), &a.bbox, &layout, &mut f1);
                let mut sim = |b: Bbox| {
                    hog(&view(k + 5), &b, &layout, &mut f2);
                    cosine(&f1, &f2) as f64
                };
                let w = a2.bbox.w;
                let s = [
                    sim(a2.bbox),
                    sim(Bbox { u: a2.bbox.u + 0.1 * w, ..a2.bbox }),
                    sim(Bbox { u: a2.bbox.u + 0.25 * w, ..a2.bbox }),
                    sim(Bbox { u: b2.bbox.u, v: b2.bbox.v, ..a2.bbox }),
                ];
                for (t, v) in sums.iter_mut().zip(s) {
                    *t += v;
                }
                n += 1;
                wins += usize::from(s[0] > s[3]);
            }
        }
        let m = |i: usize| sums[i] / n.max(1) as f64;
        println!(
            "| {scene:?} seed {seed} | {n} | {:.3} | {:.3} | {:.3} | {:.3} | {:.0} % |",
            m(0),
            m(1),
            m(2),
            m(3),
            100.0 * wins as f64 / n.max(1) as f64
        );
    }
}
