//! Synthetic scenes with ground truth and a weak, noisy detector, and optional rendered frames
//! in which every target carries its own texture so HoG has something to see.
//!
//! - `crowd`: pedestrians enter and leave through the borders of a 1920x1080 view, walk with
//!   slowly turning headings, and occlude each other by depth (lower on screen is nearer).
//! - `barn`: cows in a 1280x720 pen walk erratically, stand, and lie down; class 1 is
//!   standing or walking, class 2 lying.
//!
//! The detector misses in bursts (a per-target bad state), misses occluded targets more often,
//! jitters boxes in proportion to their size, adds false positives, and reports confidences.
//! Its boxes end at the image border, as a real detector's do (it sees only what is in view),
//! while the ground truth of a target partly out of view goes on past it, as MOT17's does.
//!
//! The camera may move ([`CameraPath`]): the scene plays out in world coordinates, and each
//! frame's view maps them into the image by a similarity about the image centre. Ground truth,
//! detections and rendered frames (background included) are all in the moved image, so a
//! tracker sees what a panning, zooming or hand-held camera would show.

use crate::geometry::Bbox;
use crate::rng::Stream;
use crate::tracker::Detection;

/// Which synthetic scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scene {
    /// Pedestrians crossing a street view.
    Crowd,
    /// Cows in a pen.
    Barn,
}

impl std::str::FromStr for Scene {
    type Err = crate::choice::UnknownChoice;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "crowd" => Ok(Scene::Crowd),
            "barn" => Ok(Scene::Barn),
            o => Err(crate::choice::UnknownChoice::new("scene", o, "crowd or barn")),
        }
    }
}

/// How the simulated camera moves, with the same forms as the moving-camera runs of
/// `bench/scripts/runs.py` (`camera_path`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CameraPath {
    /// A camera on a post.
    #[default]
    Static,
    /// A slow sweep of a tenth of the width and back every 150 frames (and a fiftieth of the
    /// height every 90).
    Pan,
    /// In and out by 15 % every 200 frames.
    Zoom,
    /// Hand-held: a random walk of the velocity (0.4 % of the size a frame) pulled back to rest.
    Shake,
}

impl std::str::FromStr for CameraPath {
    type Err = crate::choice::UnknownChoice;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "static" => Ok(CameraPath::Static),
            "pan" => Ok(CameraPath::Pan),
            "zoom" => Ok(CameraPath::Zoom),
            "shake" => Ok(CameraPath::Shake),
            o => Err(crate::choice::UnknownChoice::new("camera", o, "static, pan, zoom or shake")),
        }
    }
}

/// The camera at one frame: a world point `(x, y)` is seen at
/// `(s (x - cx) + cx + du, s (y - cy) + cy + dv)`, with `(cx, cy)` the image centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Scale about the image centre.
    pub s: f64,
    /// Shift after scaling, pixels.
    pub du: f64,
    /// Shift after scaling, pixels.
    pub dv: f64,
}

impl View {
    /// The still camera.
    pub const STILL: View = View { s: 1.0, du: 0.0, dv: 0.0 };

    /// A world box as this view shows it in a `width` x `height` image.
    pub fn bbox(&self, b: &Bbox, width: f64, height: f64) -> Bbox {
        if *self == View::STILL {
            return *b;
        }
        let (cx, cy) = (width / 2.0, height / 2.0);
        Bbox {
            u: self.s * (b.u - cx) + cx + self.du,
            v: self.s * (b.v - cy) + cy + self.dv,
            w: self.s * b.w,
            h: self.s * b.h,
        }
    }

    /// The world point seen at image pixel `(x, y)`.
    fn world(&self, x: f64, y: f64, cx: f64, cy: f64) -> (f64, f64) {
        ((x - cx - self.du) / self.s + cx, (y - cy - self.dv) / self.s + cy)
    }
}

/// What makes a rendered scene hard for appearance. All off (the default) is the scene as it
/// was before these existed, to the bit.
///
/// The renderer's assumptions: a target is a box of its own texture, drawn over the
/// background and over targets farther away (the lower edge is the depth); posts stand in
/// front of everything; light is one gain for the frame and a shadow band; blur smears a
/// target's texture along its motion within its box (its outline stays sharp), the shutter
/// open for the whole frame. The detector does not see pixels: it misses a target more often
/// the less of it is visible (other targets and posts), as on the plain scenes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Conditions {
    /// Targets that look alike: a herd of Holsteins (white with black patches, only where the
    /// patches lie differs) or a crowd in the same dark clothes (stripes of one direction and
    /// width, colours a few levels apart).
    pub alike: bool,
    /// The light changes: the whole frame brightens and darkens by a quarter over 8 s, and a
    /// shadow band a quarter of the width (a cloud, a door's shade) crosses the frame every 6 s.
    pub lighting: bool,
    /// Motion blur: each target's texture averaged along its image motion over the frame.
    pub blur: bool,
    /// Posts: four upright posts in front of the scene (a barn's stall posts, a street's
    /// lamp posts), fixed in the world, that hide whatever walks behind them.
    pub posts: bool,
    /// Targets move in groups: people walk in twos to fours side by side, cows follow one
    /// another in file. A group's members take its first member's steps (and a cow its
    /// walking, standing and lying), held near their places beside it by a spring, so that
    /// a hidden member's neighbours tell where it went. Not part of [`Conditions::HARD`].
    pub groups: bool,
}

impl Conditions {
    /// Every condition on.
    pub const HARD: Conditions = Conditions { alike: true, lighting: true, blur: true, posts: true, groups: false };
}

/// One view per frame (index 0 is frame 1) for `path`, seeded apart from the scene so that a
/// still camera gives the same scene as before cameras existed.
pub fn camera_views(path: CameraPath, frames: usize, width: usize, height: usize, seed: u64) -> Vec<View> {
    use std::f64::consts::TAU;
    let (w, h) = (width as f64, height as f64);
    let mut rng = Stream::keyed(seed, 0, 0, 0xca3e);
    let phase = rng.uniform() * TAU;
    let (mut u, mut v, mut vu, mut vv) = (0.0, 0.0, 0.0, 0.0);
    (1..=frames)
        .map(|f| {
            let t = f as f64;
            match path {
                CameraPath::Static => View::STILL,
                CameraPath::Pan => View {
                    s: 1.0,
                    du: 0.1 * w * (TAU * t / 150.0 + phase).sin(),
                    dv: 0.02 * h * (TAU * t / 90.0 + phase).sin(),
                },
                CameraPath::Zoom => View { s: 1.0 + 0.15 * (TAU * t / 200.0 + phase).sin(), du: 0.0, dv: 0.0 },
                CameraPath::Shake => {
                    vu = 0.7 * vu - 0.05 * u + rng.normal() * 0.004 * w;
                    vv = 0.7 * vv - 0.05 * v + rng.normal() * 0.004 * h;
                    u += vu;
                    v += vv;
                    View { s: 1.0, du: u, dv: v }
                }
            }
        })
        .collect()
}

/// One ground-truth object in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtObject {
    /// Identity, from 1.
    pub id: u64,
    /// Box.
    pub bbox: Bbox,
    /// Class id (crowd: 1; barn: 1 standing or walking, 2 lying).
    pub class_id: i32,
    /// Visible fraction in [0, 1].
    pub visibility: f64,
    /// Texture key used when rendering.
    pub texture: u64,
}

/// One generated frame.
#[derive(Debug, Clone, Default)]
pub struct SimFrame {
    /// Ground truth.
    pub gt: Vec<GtObject>,
    /// Detector output.
    pub detections: Vec<Detection>,
}

/// A generated sequence.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// What the sequence shows.
    pub scene: Scene,
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Frames per second.
    pub fps: u32,
    /// Frames, index 0 is frame 1.
    pub frames: Vec<SimFrame>,
    /// The camera of each frame.
    pub views: Vec<View>,
    /// Seed of the scene (also keys the rendered background).
    pub seed: u64,
    /// What makes the rendered frames hard (see [`Conditions`]).
    pub conditions: Conditions,
    /// The posts in front of the scene (with `conditions.posts`): world boxes.
    pub posts: Vec<Bbox>,
}

#[derive(Debug, Clone)]
struct Agent {
    id: u64,
    u: f64,
    v: f64,
    heading: f64,
    speed: f64,
    base_w: f64,
    base_h: f64,
    mode: u8, // barn: 0 walk, 1 stand, 2 lie
    bad: bool,
    texture: u64,
    /// With [`Conditions::groups`]: the group's first member and this one's place from it.
    leader: Option<(u64, f64, f64)>,
}

fn clamp01(x: f64) -> f64 {
    x.clamp(0.0, 1.0)
}

impl Agent {
    fn bbox(&self, scene: Scene, height: f64) -> Bbox {
        match scene {
            Scene::Crowd => {
                let s = 0.45 + 0.75 * (self.v / height);
                Bbox { u: self.u, v: self.v, w: self.base_w * s, h: self.base_h * s }
            }
            Scene::Barn => {
                if self.mode == 2 {
                    Bbox { u: self.u, v: self.v, w: self.base_w * 0.95, h: self.base_h * 0.7 }
                } else {
                    Bbox { u: self.u, v: self.v, w: self.base_w, h: self.base_h }
                }
            }
        }
    }
}

/// Generates `frames` frames of `scene` from `seed`, seen by a still camera.
pub fn generate(scene: Scene, frames: usize, seed: u64) -> Sequence {
    generate_with(scene, frames, seed, CameraPath::Static)
}

/// Generates `frames` frames of `scene` from `seed`, seen by a camera moving along `camera`.
pub fn generate_with(scene: Scene, frames: usize, seed: u64, camera: CameraPath) -> Sequence {
    generate_in(scene, frames, seed, camera, Conditions::default())
}

/// [`generate_with`] under `conditions` (see [`Conditions`]).
pub fn generate_in(scene: Scene, frames: usize, seed: u64, camera: CameraPath, conditions: Conditions) -> Sequence {
    let (width, height, fps) = match scene {
        Scene::Crowd => (1920usize, 1080usize, 30u32),
        Scene::Barn => (1280, 720, 15),
    };
    let views = camera_views(camera, frames, width, height, seed);
    let (wf, hf) = (width as f64, height as f64);
    let posts = if conditions.posts { place_posts(wf, hf, seed) } else { Vec::new() };
    let mut post_rng = Stream::keyed(seed, 0, 0, 0x9058);
    let mut rng = Stream::keyed(seed, 0, 0, 0x5eed);
    let mut agents: Vec<Agent> = Vec::new();
    let mut next_id = 1u64;
    let target = match scene {
        Scene::Crowd => 22,
        Scene::Barn => 12,
    };
    let spawn = |rng: &mut Stream, initial: bool, next_id: &mut u64| -> Agent {
        let id = *next_id;
        *next_id += 1;
        let texture = rng.next_u64();
        match scene {
            Scene::Crowd => {
                let (u, v, heading) = if initial {
                    (rng.uniform() * wf, 200.0 + rng.uniform() * (hf - 250.0), rng.uniform() * std::f64::consts::TAU)
                } else if rng.uniform() < 0.5 {
                    let left = rng.uniform() < 0.5;
                    let h = if left { 0.0 } else { std::f64::consts::PI } + rng.symmetric() * 0.5;
                    (if left { -20.0 } else { wf + 20.0 }, 250.0 + rng.uniform() * (hf - 300.0), h)
                } else {
                    let top = rng.uniform() < 0.5;
                    let h = if top { std::f64::consts::FRAC_PI_2 } else { -std::f64::consts::FRAC_PI_2 }
                        + rng.symmetric() * 0.6;
                    (100.0 + rng.uniform() * (wf - 200.0), if top { 150.0 } else { hf + 30.0 }, h)
                };
                Agent {
                    id,
                    u,
                    v,
                    heading,
                    speed: 1.0 + rng.uniform() * 3.0,
                    base_w: 70.0 + rng.uniform() * 20.0,
                    base_h: 180.0 + rng.uniform() * 40.0,
                    mode: 0,
                    bad: false,
                    texture,
                    leader: None,
                }
            }
            Scene::Barn => Agent {
                id,
                u: 120.0 + rng.uniform() * (wf - 240.0),
                v: 100.0 + rng.uniform() * (hf - 200.0),
                heading: rng.uniform() * std::f64::consts::TAU,
                speed: 0.5 + rng.uniform() * 1.5,
                base_w: 150.0 + rng.uniform() * 40.0,
                base_h: 90.0 + rng.uniform() * 20.0,
                mode: (rng.below(3)) as u8,
                bad: false,
                texture,
                leader: None,
            },
        }
    };
    // Group draws come from a stream of their own, so the scene's own draws stay as they are.
    let mut group_rng = Stream::keyed(seed, 0, 0, 0x6709);
    let spawn_group = |rng: &mut Stream, group_rng: &mut Stream, initial: bool, next_id: &mut u64| -> Vec<Agent> {
        let first = spawn(rng, initial, next_id);
        if !conditions.groups {
            return vec![first];
        }
        let r = group_rng.uniform();
        let size = match scene {
            Scene::Crowd => 1 + (r > 0.25) as usize + (r > 0.6) as usize + (r > 0.85) as usize,
            Scene::Barn => 1 + (r > 0.3) as usize + (r > 0.7) as usize,
        };
        let (hc, hs) = (first.heading.cos(), first.heading.sin());
        let mut out = vec![first];
        for k in 1..size {
            let mut m = spawn(rng, initial, next_id);
            let lead = &out[0];
            // People side by side (across the heading), cows in file (along it).
            let (du, dv) = match scene {
                Scene::Crowd => {
                    let side = if k % 2 == 1 { 1.0 } else { -1.0 } * k.div_ceil(2) as f64;
                    let gap = side * (60.0 + group_rng.uniform() * 30.0);
                    (-hs * gap, hc * gap)
                }
                Scene::Barn => {
                    let back = -(k as f64) * (lead.base_w + 20.0 + group_rng.uniform() * 40.0);
                    let across = group_rng.symmetric() * 40.0;
                    (hc * back - hs * across, hs * back + hc * across)
                }
            };
            (m.u, m.v, m.heading, m.speed, m.mode) = (lead.u + du, lead.v + dv, lead.heading, lead.speed, lead.mode);
            m.leader = Some((lead.id, du, dv));
            out.push(m);
        }
        out
    };
    while agents.len() < target {
        let group = spawn_group(&mut rng, &mut group_rng, true, &mut next_id);
        agents.extend(group);
    }
    let mut out = Vec::with_capacity(frames);
    for view in &views {
        // Motion: first whoever leads (or walks alone), then the groups' other members.
        for a in agents.iter_mut().filter(|a| a.leader.is_none()) {
            match scene {
                Scene::Crowd => {
                    a.heading += rng.normal() * 0.03;
                    a.speed = (a.speed + rng.normal() * 0.05).clamp(0.5, 4.5);
                }
                Scene::Barn => {
                    let r = rng.uniform();
                    a.mode = match a.mode {
                        0 if r < 0.01 => 1,
                        1 if r < 0.006 => 0,
                        1 if r < 0.010 => 2,
                        2 if r < 0.004 => 1,
                        m => m,
                    };
                    if a.mode == 0 {
                        a.heading += rng.normal() * 0.25;
                        a.speed = (a.speed + rng.normal() * 0.2).clamp(0.2, 3.0);
                    }
                }
            }
            if scene == Scene::Crowd || a.mode == 0 {
                a.u += a.speed * a.heading.cos();
                a.v += a.speed * a.heading.sin();
            }
            if scene == Scene::Barn {
                // Pen walls turn cows around.
                if a.u < 90.0 || a.u > wf - 90.0 {
                    a.heading = std::f64::consts::PI - a.heading;
                    a.u = a.u.clamp(90.0, wf - 90.0);
                }
                if a.v < 60.0 || a.v > hf - 60.0 {
                    a.heading = -a.heading;
                    a.v = a.v.clamp(60.0, hf - 60.0);
                }
            }
        }
        if conditions.groups {
            follow_leaders(&mut agents, &mut group_rng, scene, wf, hf);
        }
        if scene == Scene::Crowd {
            agents.retain(|a| a.u > -60.0 && a.u < wf + 60.0 && a.v > 120.0 && a.v < hf + 60.0);
            while agents.len() < target && rng.uniform() < 0.3 {
                let group = spawn_group(&mut rng, &mut group_rng, false, &mut next_id);
                agents.extend(group);
            }
        }
        // Ground truth with visibility from depth order.
        let boxes: Vec<Bbox> = agents.iter().map(|a| view.bbox(&a.bbox(scene, hf), wf, hf)).collect();
        let mut frame = SimFrame::default();
        // Each annotated target's visibility without the posts, in the order of `frame.gt`.
        let mut plain_vis: Vec<f64> = Vec::new();
        for (i, a) in agents.iter().enumerate() {
            let b = boxes[i];
            let [x0, y0, w, h] = b.to_tlwh();
            let cx0 = x0.max(0.0);
            let cy0 = y0.max(0.0);
            let cx1 = (x0 + w).min(wf);
            let cy1 = (y0 + h).min(hf);
            if cx1 - cx0 < w * 0.3 || cy1 - cy0 < h * 0.3 {
                continue; // mostly outside the view: not annotated
            }
            let mut covered = 0.0;
            for (j, o) in boxes.iter().enumerate() {
                if j != i && o.v + o.h / 2.0 > b.v + b.h / 2.0 {
                    covered += b.intersection(o) / (b.w * b.h);
                }
            }
            let inside = (cx1 - cx0) * (cy1 - cy0) / (w * h);
            // What the posts hide, kept apart so that the scene's own draws stay as without
            // posts (the same walks, the same detector noise).
            let behind: f64 = posts.iter().map(|p| b.intersection(&view.bbox(p, wf, hf)) / (b.w * b.h)).sum();
            plain_vis.push(clamp01(inside - covered));
            let visibility = clamp01(inside - covered - behind);
            let class_id = if scene == Scene::Barn && a.mode == 2 { 2 } else { 1 };
            frame.gt.push(GtObject { id: a.id, bbox: b, class_id, visibility, texture: a.texture });
        }
        // Detector.
        for a in agents.iter_mut() {
            let p_switch = if a.bad { 0.2 } else { 0.03 };
            if rng.uniform() < p_switch {
                a.bad = !a.bad;
            }
        }
        for (g, &plain) in frame.gt.iter().zip(&plain_vis) {
            let a = agents.iter().find(|a| a.id == g.id).expect("agent of gt");
            let vis = g.visibility;
            let miss_at = |vis: f64| if a.bad { 0.9 } else { 0.08 + 0.85 * (1.0 - vis).powi(2) };
            if rng.uniform() < miss_at(plain) {
                continue;
            }
            // Behind a post: missed as often as the visibility says, from a draw of its own.
            let hidden = vis < plain && post_rng.uniform() >= (1.0 - miss_at(vis)) / (1.0 - miss_at(plain));
            let b = g.bbox;
            let jb = Bbox {
                u: b.u + rng.normal() * 0.04 * b.w,
                v: b.v + rng.normal() * 0.03 * b.h,
                w: (b.w * (1.0 + rng.normal() * 0.05)).max(4.0),
                h: (b.h * (1.0 + rng.normal() * 0.05)).max(4.0),
            };
            let score = clamp01(0.35 + 0.5 * vis + rng.normal() * 0.08).max(0.05);
            // A detector sees only what is in the image: its box ends at the border (MOT17's
            // public detections lie within [1, W + 2]), while the ground truth goes on past it.
            let jb = clip_to(&jb, wf, hf);
            if !hidden {
                frame.detections.push(Detection { bbox: jb, score, class_id: g.class_id });
            }
        }
        let n_fp = if rng.uniform() < 0.4 { 1 } else { 0 } + if rng.uniform() < 0.1 { 1 } else { 0 };
        for _ in 0..n_fp {
            let (w, h) = match scene {
                Scene::Crowd => (40.0 + rng.uniform() * 50.0, 100.0 + rng.uniform() * 120.0),
                Scene::Barn => (120.0 + rng.uniform() * 60.0, 70.0 + rng.uniform() * 40.0),
            };
            let b = Bbox { u: w / 2.0 + rng.uniform() * (wf - w), v: h / 2.0 + rng.uniform() * (hf - h), w, h };
            frame.detections.push(Detection { bbox: b, score: 0.3 + rng.uniform() * 0.35, class_id: 1 });
        }
        out.push(frame);
    }
    Sequence { scene, width, height, fps, frames: out, views, seed, conditions, posts }
}

/// The part of `b` inside a `w` x `h` image (at least 4 pixels a side).
fn clip_to(b: &Bbox, w: f64, h: f64) -> Bbox {
    let (x0, y0) = ((b.u - b.w / 2.0).max(0.0), (b.v - b.h / 2.0).max(0.0));
    let (x1, y1) = ((b.u + b.w / 2.0).min(w), (b.v + b.h / 2.0).min(h));
    let (cw, ch) = ((x1 - x0).max(4.0), (y1 - y0).max(4.0));
    Bbox { u: x0 + cw / 2.0, v: y0 + ch / 2.0, w: cw, h: ch }
}

/// Moves each group member by its leader's step, pulled a tenth of the way to its place
/// beside the leader, with a little jitter of its own; one whose leader has left walks on alone.
fn follow_leaders(agents: &mut [Agent], rng: &mut Stream, scene: Scene, wf: f64, hf: f64) {
    let leaders: Vec<(u64, f64, f64, f64, f64, u8)> =
        agents.iter().filter(|a| a.leader.is_none()).map(|a| (a.id, a.u, a.v, a.heading, a.speed, a.mode)).collect();
    for a in agents.iter_mut() {
        let Some((lid, du, dv)) = a.leader else { continue };
        let Some(&(_, lu, lv, heading, speed, mode)) = leaders.iter().find(|l| l.0 == lid) else {
            a.leader = None;
            continue;
        };
        a.heading = heading;
        a.speed = speed;
        a.mode = mode;
        let moving = scene == Scene::Crowd || mode == 0;
        let (su, sv) = if moving { (speed * heading.cos(), speed * heading.sin()) } else { (0.0, 0.0) };
        let jitter = if moving { 0.3 } else { 0.05 };
        a.u += su + 0.1 * (lu + du - su - a.u) + rng.normal() * jitter;
        a.v += sv + 0.1 * (lv + dv - sv - a.v) + rng.normal() * jitter;
        if scene == Scene::Barn {
            a.u = a.u.clamp(90.0, wf - 90.0);
            a.v = a.v.clamp(60.0, hf - 60.0);
        }
    }
}

/// Four upright posts spread over the width, each 2-4 % of it wide, reaching above and below
/// the frame (so a moving camera does not show their ends).
fn place_posts(wf: f64, hf: f64, seed: u64) -> Vec<Bbox> {
    let mut rng = Stream::keyed(seed, 0, 0, 0x9057);
    (0..4)
        .map(|k| Bbox {
            u: wf * (0.125 + 0.25 * k as f64 + 0.08 * rng.symmetric()),
            v: hf / 2.0,
            w: wf * (0.02 + 0.02 * rng.uniform()),
            h: hf * 2.0,
        })
        .collect()
}

impl Sequence {
    /// The ground truth as MOT rows (consider flag 1, class and visibility from the scene).
    pub fn gt_rows(&self) -> Vec<crate::mot::Row> {
        let mut rows = Vec::new();
        for (k, f) in self.frames.iter().enumerate() {
            rows.extend(f.gt.iter().map(|g| crate::mot::Row {
                frame: k as u64 + 1,
                id: g.id as i64,
                tlwh: g.bbox.to_tlwh(),
                conf: 1.0,
                class: g.class_id,
                visibility: g.visibility,
            }));
        }
        rows
    }
}

fn hash2(seed: u64, x: u64, y: u64) -> u64 {
    let mut s = Stream::keyed(seed, x, y, 0xb6);
    s.next_u64()
}

/// Renders the first `n` frames (at most all of them), one buffer each as [`render`] fills it.
pub fn render_frames(seq: &Sequence, n: usize) -> Vec<Vec<u8>> {
    (0..n.min(seq.frames.len()))
        .map(|k| {
            let mut b = Vec::new();
            render(seq, k, &mut b);
            b
        })
        .collect()
}

/// Renders frame `index` (0-based) as 8-bit RGB into `buf` (`width * height * 3` bytes, rows
/// tightly packed). Nearer targets are drawn over farther ones.
pub fn render(seq: &Sequence, index: usize, buf: &mut Vec<u8>) {
    let (w, h) = (seq.width, seq.height);
    let view = seq.views.get(index).copied().unwrap_or(View::STILL);
    let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
    buf.clear();
    buf.resize(w * h * 3, 0);
    // Background: a soft gradient with fixed speckle in 8-pixel cells of the world, so it
    // moves with the camera.
    for y in 0..h {
        for x in 0..w {
            let (cell_x, cell_y, row) = if view == View::STILL {
                ((x / 8) as u64, (y / 8) as u64, y)
            } else {
                let (wx, wy) = view.world(x as f64, y as f64, cx, cy);
                let row = wy.clamp(0.0, (h - 1) as f64) as usize;
                ((wx / 8.0).floor() as i64 as u64, (wy / 8.0).floor() as i64 as u64, row)
            };
            let n = (hash2(seq.seed, cell_x, cell_y) & 31) as u8;
            let g = (90 + (row * 60 / h) as u8).saturating_add(n);
            let i = (y * w + x) * 3;
            buf[i] = g;
            buf[i + 1] = g.saturating_add(10);
            buf[i + 2] = g.saturating_sub(10);
        }
    }
    let mut objs: Vec<&GtObject> = seq.frames[index].gt.iter().collect();
    objs.sort_by(|a, b| (a.bbox.v + a.bbox.h / 2.0).total_cmp(&(b.bbox.v + b.bbox.h / 2.0)));
    let c = seq.conditions;
    let before = index.checked_sub(1).map(|k| &seq.frames[k].gt);
    for o in objs {
        let look = Look::new(o.texture, c.alike.then_some(seq.scene));
        let [x0, y0, bw, bh] = o.bbox.to_tlwh();
        // Texture coordinates are in the world, so a zoom scales the texture too.
        let (tw, th) = (bw / view.s, bh / view.s);
        // Blur: the texture's image motion since the last frame, in texture pixels.
        let motion = before
            .filter(|_| c.blur)
            .and_then(|gt| gt.iter().find(|g| g.id == o.id))
            .map(|g| ((o.bbox.u - g.bbox.u) / view.s, (o.bbox.v - g.bbox.v) / view.s))
            .unwrap_or((0.0, 0.0));
        let taps = (motion.0.hypot(motion.1).ceil() as usize).clamp(1, 16);
        let xs = x0.max(0.0) as usize;
        let ys = y0.max(0.0) as usize;
        let xe = ((x0 + bw).min(w as f64)).max(0.0) as usize;
        let ye = ((y0 + bh).min(h as f64)).max(0.0) as usize;
        for y in ys..ye {
            for x in xs..xe {
                let (lx, ly) = ((x as f64 - x0) / view.s, (y as f64 - y0) / view.s);
                let i = (y * w + x) * 3;
                if taps == 1 {
                    buf[i..i + 3].copy_from_slice(&look.at(lx, ly, tw, th));
                    continue;
                }
                let mut sum = [0u32; 3];
                for k in 0..taps {
                    let f = k as f64 / taps as f64;
                    let px = look.at(lx - f * motion.0, ly - f * motion.1, tw, th);
                    (0..3).for_each(|ch| sum[ch] += px[ch] as u32);
                }
                (0..3).for_each(|ch| buf[i + ch] = (sum[ch] / taps as u32) as u8);
            }
        }
    }
    for post in &seq.posts {
        let [x0, _, pw, _] = view.bbox(post, w as f64, h as f64).to_tlwh();
        let xs = x0.max(0.0) as usize;
        let xe = ((x0 + pw).min(w as f64)).max(0.0) as usize;
        for y in 0..h {
            for x in xs..xe {
                // A round post: lit on its left side.
                let shade = 1.0 - 0.5 * (x as f64 - x0) / pw;
                let i = (y * w + x) * 3;
                buf[i..i + 3].copy_from_slice(&[(120.0 * shade) as u8, (95.0 * shade) as u8, (70.0 * shade) as u8]);
            }
        }
    }
    if c.lighting {
        light(seq, index, buf);
    }
}

/// The light of frame `index`: a gain over the frame times a shadow band crossing it.
fn light(seq: &Sequence, index: usize, buf: &mut [u8]) {
    use std::f64::consts::TAU;
    let (w, fps) = (seq.width as f64, seq.fps as f64);
    let t = (index + 1) as f64;
    let phase = (seq.seed % 628) as f64 / 100.0;
    let gain = 1.0 + 0.25 * (TAU * t / (8.0 * fps) + phase).sin();
    let centre = (t / (6.0 * fps) + phase / TAU).fract() * 1.5 * w - 0.25 * w;
    let (half, ramp) = (w / 8.0, 20.0);
    let row: Vec<f64> = (0..seq.width)
        .map(|x| {
            let inside = ((half + ramp - (x as f64 - centre).abs()) / ramp).clamp(0.0, 1.0);
            gain * (1.0 - 0.45 * inside)
        })
        .collect();
    for (k, px) in buf.chunks_exact_mut(3).enumerate() {
        let g = row[k % seq.width];
        px.iter_mut().for_each(|v| *v = (*v as f64 * g).min(255.0) as u8);
    }
}

/// How one target looks: its texture as a function of where in its box a pixel lies.
enum Look {
    /// Stripes of the target's own colours, direction and width (the plain scenes).
    Stripes { c1: [u8; 3], c2: [u8; 3], ca: f64, sa: f64, period: f64 },
    /// A Holstein: white with black patches (ellipses: centre and radii as shares of the box).
    Patches([(f64, f64, f64, f64); 5]),
}

impl Look {
    /// The look keyed by texture `t`; with `alike`, the one the scene's targets share.
    fn new(t: u64, alike: Option<Scene>) -> Self {
        let bits = |shift: u32, n: u64| ((t >> shift) & (n - 1)) as f64 / (n - 1) as f64;
        match alike {
            None => {
                let c1 = [(t & 0xff) as u8, ((t >> 8) & 0xff) as u8, ((t >> 16) & 0xff) as u8];
                let c2 = [255 - c1[0], 255 - c1[1] / 2, 255 - c1[2]];
                let angle = ((t >> 24) & 0xff) as f64 / 255.0 * std::f64::consts::PI;
                let period = 6.0 + ((t >> 32) & 0xf) as f64;
                Look::Stripes { c1, c2, ca: angle.cos(), sa: angle.sin(), period }
            }
            Some(Scene::Crowd) => {
                let c1 = [40 + (t & 7) as u8, 48 + ((t >> 3) & 7) as u8, 80 + ((t >> 6) & 7) as u8];
                let c2 = c1.map(|v| v + 35);
                let angle = std::f64::consts::FRAC_PI_2 + 0.2 * (bits(24, 256) - 0.5);
                Look::Stripes { c1, c2, ca: angle.cos(), sa: angle.sin(), period: 9.0 + bits(32, 2) }
            }
            Some(Scene::Barn) => Look::Patches(std::array::from_fn(|k| {
                let b = 12 + 10 * k as u32;
                (bits(b, 8), bits(b + 3, 8), 0.1 + 0.12 * bits(b + 6, 4), 0.12 + 0.15 * bits(b + 8, 4))
            })),
        }
    }

    /// The colour at `(lx, ly)` of a `tw` x `th` box (texture pixels from its top left).
    fn at(&self, lx: f64, ly: f64, tw: f64, th: f64) -> [u8; 3] {
        match self {
            Look::Stripes { c1, c2, ca, sa, period } => {
                let s = ((lx * ca + ly * sa) / period).floor() as i64;
                if s.rem_euclid(2) == 0 {
                    *c1
                } else {
                    *c2
                }
            }
            Look::Patches(patches) => {
                let (fx, fy) = (lx / tw.max(1.0), ly / th.max(1.0));
                let black =
                    patches.iter().any(|&(cx, cy, rx, ry)| ((fx - cx) / rx).powi(2) + ((fy - cy) / ry).powi(2) < 1.0);
                if black {
                    [28, 26, 26]
                } else {
                    [232, 230, 222]
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_plausible() {
        let a = generate(Scene::Crowd, 50, 3);
        let b = generate(Scene::Crowd, 50, 3);
        assert_eq!(a.frames.len(), 50);
        assert_eq!(a.frames[49].gt, b.frames[49].gt);
        let gt: usize = a.frames.iter().map(|f| f.gt.len()).sum();
        let det: usize = a.frames.iter().map(|f| f.detections.len()).sum();
        assert!(gt > 500 && det > gt / 3 && det < gt, "gt {gt} det {det}");
        let barn = generate(Scene::Barn, 300, 1);
        assert!(barn.frames.iter().flat_map(|f| &f.gt).any(|g| g.class_id == 2));
    }

    #[test]
    fn hard_conditions_keep_the_scene_and_change_the_pictures() {
        let plain = generate(Scene::Barn, 30, 2);
        let hard = generate_in(Scene::Barn, 30, 2, CameraPath::Static, Conditions::HARD);
        for (a, b) in plain.frames.iter().zip(&hard.frames) {
            let ids = |f: &SimFrame| f.gt.iter().map(|g| (g.id, g.bbox.to_tlwh())).collect::<Vec<_>>();
            assert_eq!(ids(a), ids(b), "the same targets in the same places");
            for (ga, gb) in a.gt.iter().zip(&b.gt) {
                assert!(gb.visibility <= ga.visibility, "posts only hide");
            }
        }
        let hidden = |s: &Sequence| s.frames.iter().flat_map(|f| &f.gt).filter(|g| g.visibility < 0.7).count();
        assert!(hidden(&hard) > hidden(&plain), "posts hide targets behind them");
        let (mut p, mut h, mut h2) = (Vec::new(), Vec::new(), Vec::new());
        render(&plain, 29, &mut p);
        render(&hard, 29, &mut h);
        render(&hard, 29, &mut h2);
        assert_ne!(p, h);
        assert_eq!(h, h2, "deterministic");
        // Look-alike cows are white with black patches: every pixel of a cow in view is one.
        let alike =
            generate_in(Scene::Barn, 30, 2, CameraPath::Static, Conditions { alike: true, ..Default::default() });
        render(&alike, 29, &mut h);
        let g = alike.frames[29].gt.iter().find(|g| g.visibility > 0.99).expect("a cow in full view");
        let [x0, y0, w, _] = g.bbox.to_tlwh();
        for x in (x0.ceil() as usize)..((x0 + w) as usize) {
            let i = ((y0.ceil() as usize + 3) * 1280 + x) * 3;
            assert!([[232, 230, 222], [28, 26, 26]].contains(&[h[i], h[i + 1], h[i + 2]]), "{:?}", &h[i..i + 3]);
        }
    }

    #[test]
    fn groups_move_together() {
        // Pairs of targets within two box widths that made the same step (within 3 px) over
        // ten frames while walking, summed over the scene: a few by chance, many in groups.
        let together = |s: &Sequence| {
            let mut n = 0;
            for w in s.frames.windows(11).step_by(10) {
                let (a, b) = (&w[0].gt, &w[10].gt);
                let step =
                    |g: &GtObject| b.iter().find(|o| o.id == g.id).map(|o| (o.bbox.u - g.bbox.u, o.bbox.v - g.bbox.v));
                for (i, g) in a.iter().enumerate() {
                    for o in &a[i + 1..] {
                        let near = (g.bbox.u - o.bbox.u).hypot(g.bbox.v - o.bbox.v) < 2.0 * g.bbox.w.max(g.bbox.h);
                        if let (true, Some(d1), Some(d2)) = (near, step(g), step(o)) {
                            n += usize::from(d1.0.hypot(d1.1) > 5.0 && (d1.0 - d2.0).hypot(d1.1 - d2.1) < 3.0);
                        }
                    }
                }
            }
            n
        };
        for scene in [Scene::Crowd, Scene::Barn] {
            let plain = generate(scene, 300, 4);
            let groups =
                generate_in(scene, 300, 4, CameraPath::Static, Conditions { groups: true, ..Default::default() });
            let (g, p) = (together(&groups), together(&plain));
            assert!(g >= 20 && g > 4 * p, "{scene:?}: {g} pairs in groups, {p} without");
        }
    }

    #[test]
    fn renders_textured_frames() {
        let s = generate(Scene::Barn, 2, 1);
        let mut buf = Vec::new();
        render(&s, 1, &mut buf);
        assert_eq!(buf.len(), 1280 * 720 * 3);
        let g = s.frames[1].gt[0].bbox;
        let i = ((g.v as usize) * 1280 + g.u as usize) * 3;
        assert!(buf[i..i + 3] != [0, 0, 0]);
    }
}
