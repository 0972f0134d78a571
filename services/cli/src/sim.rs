//! `gentrack sim`: synthetic sequences in MOTChallenge layout.

use anyhow::{bail, Context, Result};
use gentrack::sim::{generate_in, render, CameraPath, Conditions, Scene};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// crowd or barn.
    #[arg(long)]
    scene: Scene,
    /// Number of frames.
    #[arg(long)]
    frames: usize,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder: gt.txt, det.txt, seqinfo.ini (and img1/ with --render).
    #[arg(long)]
    out: PathBuf,
    /// Also write rendered frames as img1/NNNNNN.png.
    #[arg(long)]
    render: bool,
    /// How the camera moves: static, pan (a slow sweep), zoom (in and out by 15 %) or shake
    /// (hand-held). Ground truth, detections and frames are all in the moving view.
    #[arg(long, default_value = "static")]
    camera: CameraPath,
    /// Targets that look alike: Holsteins that differ only in where their patches lie, a
    /// crowd in the same dark clothes.
    #[arg(long)]
    alike: bool,
    /// The light changes: the frame brightens and darkens, a shadow band crosses it.
    #[arg(long)]
    lighting: bool,
    /// Motion blur along each target's motion.
    #[arg(long)]
    blur: bool,
    /// Four upright posts in front of the scene that hide whatever passes behind them.
    #[arg(long)]
    posts: bool,
    /// Targets move in groups: people side by side in twos to fours, cows in file.
    #[arg(long)]
    groups: bool,
    /// All four of --alike, --lighting, --blur and --posts (add --groups to move in groups).
    #[arg(long)]
    hard: bool,
}

pub fn run(a: Args) -> Result<()> {
    if a.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let conditions = if a.hard {
        Conditions { groups: a.groups, ..Conditions::HARD }
    } else {
        Conditions { alike: a.alike, lighting: a.lighting, blur: a.blur, posts: a.posts, groups: a.groups }
    };
    let seq = generate_in(a.scene, a.frames, a.seed, a.camera, conditions);
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}: cannot create", a.out.display()))?;
    let (mut gt, mut det) = (String::new(), String::new());
    for (k, f) in seq.frames.iter().enumerate() {
        let n = k + 1;
        for g in &f.gt {
            let [x, y, w, h] = g.bbox.to_tlwh();
            writeln!(gt, "{n},{},{x:.2},{y:.2},{w:.2},{h:.2},1,{},{:.3}", g.id, g.class_id, g.visibility)?;
        }
        for d in &f.detections {
            let [x, y, w, h] = d.bbox.to_tlwh();
            writeln!(det, "{n},-1,{x:.2},{y:.2},{w:.2},{h:.2},{:.4},{},-1,-1", d.score, d.class_id)?;
        }
    }
    let name = match a.scene {
        Scene::Crowd => "crowd",
        Scene::Barn => "barn",
    };
    let camera = match a.camera {
        CameraPath::Static => String::new(),
        c => format!("-{}", format!("{c:?}").to_lowercase()),
    };
    let ini = format!(
        "[Sequence]\nname=sim-{name}-{}{camera}\nimDir=img1\nframeRate={}\nseqLength={}\nimWidth={}\nimHeight={}\nimExt=.png\n",
        a.seed, seq.fps, a.frames, seq.width, seq.height
    );
    let w = |p: &str, s: &str| {
        std::fs::write(a.out.join(p), s).with_context(|| format!("{}: cannot write", a.out.join(p).display()))
    };
    w("gt.txt", &gt)?;
    w("det.txt", &det)?;
    w("seqinfo.ini", &ini)?;
    if a.render {
        let dir = a.out.join("img1");
        std::fs::create_dir_all(&dir)?;
        let mut buf = Vec::new();
        for k in 0..seq.frames.len() {
            render(&seq, k, &mut buf);
            let p = dir.join(format!("{:06}.png", k + 1));
            let img = image::RgbImage::from_raw(seq.width as u32, seq.height as u32, std::mem::take(&mut buf))
                .expect("buffer size");
            img.save(&p).with_context(|| format!("{}: cannot write", p.display()))?;
            buf = img.into_raw();
        }
    }
    Ok(())
}
