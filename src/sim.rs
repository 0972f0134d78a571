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
    let (width, height, fps) = match scene {
        Scene::Crowd => (1920usize, 1080usize, 30u32),
        Scene::Barn => (1280, 720, 15),
    };
    let views = camera_views(camera, frames, width, height, seed);
    let (wf, hf) = (width as f64, height as f64);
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
            },
        }
    };
    for _ in 0..target {
        let a = spawn(&mut rng, true, &mut next_id);
        agents.push(a);
    }
    let mut out = Vec::with_capacity(frames);
    for view in &views {
        // Motion.
        for a in agents.iter_mut() {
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
        if scene == Scene::Crowd {
            agents.retain(|a| a.u > -60.0 && a.u < wf + 60.0 && a.v > 120.0 && a.v < hf + 60.0);
            while agents.len() < target && rng.uniform() < 0.3 {
                let a = spawn(&mut rng, false, &mut next_id);
                agents.push(a);
            }
        }
        // Ground truth with visibility from depth order.
        let boxes: Vec<Bbox> = agents.iter().map(|a| view.bbox(&a.bbox(scene, hf), wf, hf)).collect();
        let mut frame = SimFrame::default();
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
            let visibility = clamp01(inside - covered);
            let class_id = if scene == Scene::Barn && a.mode == 2 { 2 } else { 1 };
            frame.gt.push(GtObject { id: a.id, bbox: b, class_id, visibility, texture: a.texture });
        }
        // Detector.
        let gt_by_id: Vec<(u64, f64)> = frame.gt.iter().map(|g| (g.id, g.visibility)).collect();
        for a in agents.iter_mut() {
            let p_switch = if a.bad { 0.2 } else { 0.03 };
            if rng.uniform() < p_switch {
                a.bad = !a.bad;
            }
        }
        for g in &frame.gt {
            let a = agents.iter().find(|a| a.id == g.id).expect("agent of gt");
            let vis = gt_by_id.iter().find(|x| x.0 == g.id).map(|x| x.1).unwrap_or(0.0);
            let miss = if a.bad { 0.9 } else { 0.08 + 0.85 * (1.0 - vis).powi(2) };
            if rng.uniform() < miss {
                continue;
            }
            let b = g.bbox;
            let jb = Bbox {
                u: b.u + rng.normal() * 0.04 * b.w,
                v: b.v + rng.normal() * 0.03 * b.h,
                w: (b.w * (1.0 + rng.normal() * 0.05)).max(4.0),
                h: (b.h * (1.0 + rng.normal() * 0.05)).max(4.0),
            };
            let score = clamp01(0.35 + 0.5 * vis + rng.normal() * 0.08).max(0.05);
            frame.detections.push(Detection { bbox: jb, score, class_id: g.class_id });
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
    Sequence { width, height, fps, frames: out, views, seed }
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
    for o in objs {
        let t = o.texture;
        let c1 = [(t & 0xff) as u8, ((t >> 8) & 0xff) as u8, ((t >> 16) & 0xff) as u8];
        let c2 = [255 - c1[0], 255 - c1[1] / 2, 255 - c1[2]];
        let angle = ((t >> 24) & 0xff) as f64 / 255.0 * std::f64::consts::PI;
        let period = 6.0 + ((t >> 32) & 0xf) as f64;
        let (ca, sa) = (angle.cos(), angle.sin());
        let [x0, y0, bw, bh] = o.bbox.to_tlwh();
        let xs = x0.max(0.0) as usize;
        let ys = y0.max(0.0) as usize;
        let xe = ((x0 + bw).min(w as f64)).max(0.0) as usize;
        let ye = ((y0 + bh).min(h as f64)).max(0.0) as usize;
        for y in ys..ye {
            for x in xs..xe {
                // Texture coordinates in the world, so a zoom scales the stripes too.
                let (lx, ly) = ((x as f64 - x0) / view.s, (y as f64 - y0) / view.s);
                let s = ((lx * ca + ly * sa) / period).floor() as i64;
                let c = if s.rem_euclid(2) == 0 { c1 } else { c2 };
                let i = (y * w + x) * 3;
                buf[i..i + 3].copy_from_slice(&c);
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
