//! The camera's motion from one frame to the next, read from the pixels: the estimate "from
//! the frame itself" that complements the one from tracks and detections (`camera`). It needs
//! no targets, so it also follows a pan, a zoom or a shake with few animals in view or all of
//! them hidden.
//!
//! Each frame is reduced to a small grey picture ([`Thumb`], about 160 pixels across, every
//! pixel the mean grey of its block, so fine texture does not alias). The whole-pixel shift
//! that best lays the previous picture over this one is found coarse to fine: every shift
//! within [`REACH`] pixels at a quarter of the picture's size, then one pixel either way at
//! half and at full size. The cost is the mean squared grey difference over the background
//! both pictures share: the boxes of each frame's detections and of the tracks' predictions
//! are left out, since targets move on their own (in a crowd they cover a good part of the
//! picture and pulled the shift 2-3 pixels their way), and differences beyond [`TRUNCATE`]
//! (a target no box covers) are capped. Gauss-Newton steps on the same cost at full size then
//! give the fraction of a pixel and the scale (a zoom), the previous picture sampled bilinearly.

use crate::appearance::ImageView;
use crate::camera::{Warp, MAX_SCALE_STEP};
use crate::geometry::Bbox;

/// Width the picture is reduced to, in pixels (about; a whole number of frame pixels per
/// picture pixel).
pub const THUMB_WIDTH: usize = 160;
/// Largest shift searched at the coarsest level, in its pixels (each is four picture pixels,
/// 48 frame pixels of a 1080p frame: a reach of 190 frame pixels a frame).
pub const REACH: i32 = 4;
/// Grey-level difference beyond which two pixels are simply different (a target moved, not
/// the background): about a tenth of the grey range.
pub const TRUNCATE: f32 = 24.0;
/// A motion that moves no corner of the frame by this many pixels is taken for a still
/// camera: the estimate's own error on a still frame is a few tenths of a pixel.
pub const DEADBAND: f64 = 0.5;
/// Gauss-Newton steps at most for the fraction of a pixel.
const REFINE_STEPS: usize = 4;
/// Background the shifted pictures must share, as a share of the picture.
const MIN_OVERLAP: f64 = 0.25;

/// A frame as a small grey picture, at full, half and quarter size.
#[derive(Debug, Clone, PartialEq)]
pub struct Thumb {
    levels: [Level; 3],
}

/// One size of a [`Thumb`].
#[derive(Debug, Clone, PartialEq)]
struct Level {
    w: usize,
    h: usize,
    /// Frame pixels per picture pixel.
    scale: f64,
    px: Vec<f32>,
    /// False where a target was (a detection's box): the shift is the background's.
    background: Vec<bool>,
    /// The same as 1 and 0, for the cost's sums.
    weight: Vec<f32>,
}

/// A frame's grey picture before any target is left out: the part of a [`Thumb`] that needs
/// only the image, so it can be made before the frame's detections arrive.
#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    w: usize,
    h: usize,
    scale: f64,
    px: Vec<f32>,
}

impl Picture {
    /// The picture of `img`, about [`THUMB_WIDTH`] pixels wide.
    pub fn new(img: &ImageView<'_>) -> Picture {
        picture(img)
    }
}

/// [`Picture::new`], compiled for the widest vectors the processor has (whole-number sums:
/// the same on every path).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn picture<'a>(img: &ImageView<'a>) -> Picture {
    let step = img.width().div_ceil(THUMB_WIDTH).max(1);
    let (w, h) = ((img.width() / step).max(1), (img.height() / step).max(1));
    // Every pixel of a block, summed as bytes (R + G + B): a whole-pixel shift across the
    // frame always changes the picture (with every third row the zoom's scale came out
    // worse: held-out zoomed sims 82.48 -> 81.50; with every other row, half the bytes
    // read, panned sims 810-811 82.11 -> 81.52, `camera-sims.py`). The rows of a block
    // are added up first, one whole row after the other, byte by byte into 16-bit sums
    // (which vectorises and stays in the first-level cache while the frame is read once,
    // in order), then each block's share of that sum. Summing a few dozen bytes of all
    // the block's rows at a time, in registers, took half as long again (`frame_shift`
    // bench group: 0.55 against 0.37 ms a 1080p frame; reading the frame alone, 0.24).
    let bpp = img.format().bytes_per_pixel();
    let span = w * step * bpp;
    // At most 256 rows of bytes to a 16-bit sum (a frame over 40 000 pixels wide skips some).
    let row_step = step.div_ceil(256);
    let rows = step.div_ceil(row_step);
    let mut column = vec![0u16; span];
    let mut px = Vec::with_capacity(w * h);
    let norm = 1.0 / (rows * step * bpp) as f32;
    for j in 0..h {
        column.fill(0);
        for r in (0..step).step_by(row_step) {
            let row = &img.row((j * step + r).min(img.height() - 1))[..span];
            for (c, &b) in column.iter_mut().zip(row) {
                *c += b as u16;
            }
        }
        px.extend(column.chunks_exact(step * bpp).map(|b| b.iter().map(|&c| c as u32).sum::<u32>() as f32 * norm));
    }
    Picture { w, h, scale: step as f64, px }
}

impl Thumb {
    /// The picture of `img`, with the boxes of `targets` (this frame's detections) left out
    /// of the comparison.
    pub fn new(img: &ImageView<'_>, targets: &[Bbox]) -> Thumb {
        Thumb::masked(Picture::new(img), targets)
    }

    /// [`Thumb::new`] from a picture made earlier.
    pub fn masked(picture: Picture, targets: &[Bbox]) -> Thumb {
        let full = Level::masked(picture, targets);
        let half = full.half();
        let quarter = half.half();
        Thumb { levels: [full, half, quarter] }
    }
}

impl Level {
    fn masked(picture: Picture, targets: &[Bbox]) -> Level {
        let Picture { w, h, scale: s, px } = picture;
        let mut background = vec![true; w * h];
        // The picture's pixels a box touches, clamped to the picture (a box may reach out of
        // the frame, or lie wholly outside it).
        let span = |lo: f64, hi: f64, n: usize| {
            let lo = (lo / s).floor().clamp(0.0, n as f64) as usize;
            (lo, ((hi / s).ceil().clamp(0.0, n as f64) as usize).max(lo))
        };
        for b in targets {
            let (x0, x1) = span(b.u - b.w / 2.0, b.u + b.w / 2.0, w);
            let (y0, y1) = span(b.v - b.h / 2.0, b.v + b.h / 2.0, h);
            for y in y0..y1 {
                background[y * w + x0..y * w + x1].fill(false);
            }
        }
        Level::with(w, h, s, px, background)
    }

    fn with(w: usize, h: usize, scale: f64, px: Vec<f32>, background: Vec<bool>) -> Level {
        let weight = background.iter().map(|&b| b as u8 as f32).collect();
        Level { w, h, scale, px, background, weight }
    }

    /// Half the size, each pixel the mean of a 2 x 2 block, background where all four are.
    fn half(&self) -> Level {
        let (w, h) = ((self.w / 2).max(1), (self.h / 2).max(1));
        let (mut px, mut background) = (Vec::with_capacity(w * h), Vec::with_capacity(w * h));
        for j in 0..h {
            // The block's two rows and, below, two columns (the last clamped to the picture).
            let (r0, r1) = (2 * j * self.w, (2 * j + 1).min(self.h - 1) * self.w);
            for i in 0..w {
                let (c0, c1) = (2 * i, (2 * i + 1).min(self.w - 1));
                let k = [r0 + c0, r0 + c1, r1 + c0, r1 + c1];
                px.push((self.px[k[0]] + self.px[k[1]] + self.px[k[2]] + self.px[k[3]]) / 4.0);
                background.push(k.iter().all(|&k| self.background[k]));
            }
        }
        Level::with(w, h, self.scale * 2.0, px, background)
    }

    /// Mean truncated difference between `next` and this picture moved by (dx, dy) pixels,
    /// over the background both share in every `rows`-th row; `None` when too little of it
    /// overlaps.
    fn cost(&self, next: &Level, dx: i32, dy: i32, rows: usize) -> Option<f64> {
        shift_cost(self, next, dx, dy, rows)
    }

    /// The motion from this picture to `next`, from the whole-pixel shift (dx, dy): a point
    /// x of this picture is at c + s (x - c) + (fx, fy) in `next`, c the centre. A few
    /// Gauss-Newton steps, each pixel's gradient taken from `next`; `None` when the scale
    /// comes out beyond [`MAX_SCALE_STEP`] (texture too poor to tell).
    ///
    /// The fit also takes the light's gain from this picture to `next` (a cloud, a lamp
    /// switched on): without it a frame that brightens looks like one that zooms in, since
    /// brighter pixels at the edges of every structure fit a grown picture too.
    ///
    /// Where a pixel of `next` samples this picture depends on its column and its row apart,
    /// so each step works that out once per column and once per row, not per pixel; the
    /// normal equations are symmetric, so only their upper triangle is summed. The values are
    /// the same as sampling pixel by pixel.
    fn refine(&self, next: &Level, dx: f64, dy: f64) -> Option<(f64, f64, f64)> {
        let (cx, cy) = (self.w as f64 / 2.0, self.h as f64 / 2.0);
        let (mut s, mut fx, mut fy, mut gain) = (1.0f64, dx, dy, 1.0f64);
        let mut cut = TRUNCATE as f64;
        let mut residuals = Vec::new();
        // Whether the four pixels a bilinear sample at (x, y) reads are all background (the
        // last column and row read themselves again, as [`tap`] clamps them).
        let (pw, ph, pm) = (self.w, self.h, &self.background);
        let mut quad = Vec::with_capacity(pw * ph);
        for y in 0..ph {
            let (r0, r1) = (y * pw, (y + 1).min(ph - 1) * pw);
            quad.extend((0..pw).map(|x| {
                let x1 = (x + 1).min(pw - 1);
                pm[r0 + x] && pm[r0 + x1] && pm[r1 + x] && pm[r1 + x1]
            }));
        }
        // The pixels of `next` whose gradient can be taken (background, as are their four
        // neighbours), row by row, with that gradient and their value: the same at every step.
        let (w, m, q) = (next.w, &next.background, &next.px);
        let (mut inner, mut lines) = (Vec::new(), Vec::new());
        for y in 1..next.h.saturating_sub(1) {
            let start = inner.len();
            for x in 1..w.saturating_sub(1) {
                let k = y * w + x;
                if m[k] && m[k - 1] && m[k + 1] && m[k - w] && m[k + w] {
                    let gx = 0.5 * (q[k + 1] - q[k - 1]) as f64;
                    let gy = 0.5 * (q[k + w] - q[k - w]) as f64;
                    inner.push((x, q[k] as f64, gx, gy));
                }
            }
            if inner.len() > start {
                lines.push((y, start..inner.len()));
            }
        }
        for round in 0..REFINE_STEPS {
            // Each column's and row's offset from the centre, scaled back to this picture, and
            // where it samples this picture.
            // (`inside` false: outside the picture, with taps that read a pixel of it all the same.)
            let cols: Vec<(f64, Tap, bool)> = (0..w)
                .map(|x| {
                    let rx = (x as f64 - cx - fx) / s;
                    tap(cx + rx, self.w).map_or((rx, (0, 0, 0.0), false), |t| (rx, t, true))
                })
                .collect();
            let sums = Sums { lines: &lines, inner: &inner, cols: &cols, quad: &quad, cy, fy, s, gain, cut };
            let (h, g) = normal_equations(self, &sums, &mut residuals);
            let h = nalgebra::Matrix4::<f64>::from_fn(|a, b| h[a][b]);
            let g = nalgebra::Vector4::<f64>::from(g);
            let step = solve4(&h, &g)?;
            fx += step[0].clamp(-1.0, 1.0);
            fy += step[1].clamp(-1.0, 1.0);
            s *= 1.0 + step[2].clamp(-MAX_SCALE_STEP, MAX_SCALE_STEP);
            gain = (gain + step[3]).clamp(0.5, 2.0);
            let converged =
                step[0].abs() < 0.01 && step[1].abs() < 0.01 && step[2].abs() < 1e-4 && step[3].abs() < 1e-3;
            if converged || round + 1 == REFINE_STEPS {
                break;
            }
            // The next step counts only pixels that fit about as well as most do (within five
            // robust standard deviations, wide enough to keep a zoom's edges before its fit
            // has converged): a shadow's edge crossing the frame moves on its own, and its
            // strong gradient would otherwise pull the fit its way.
            if !residuals.is_empty() {
                let mid = residuals.len() / 2;
                let (_, median, _) = residuals.select_nth_unstable_by(mid, f64::total_cmp);
                cut = (5.0 * 1.4826 * *median).clamp(2.0, TRUNCATE as f64);
            }
        }
        ((s - 1.0).abs() <= MAX_SCALE_STEP).then_some((s, fx, fy))
    }
}

/// What one Gauss-Newton step of [`Level::refine`] sums over: the pixels of `next` whose
/// gradient can be taken (`inner`, in `lines` row by row), each column's offset and tap
/// (`cols`), the previous picture's background quads, and the current fit.
struct Sums<'a> {
    lines: &'a [(usize, std::ops::Range<usize>)],
    inner: &'a [(usize, f64, f64, f64)],
    cols: &'a [(f64, Tap, bool)],
    quad: &'a [bool],
    cy: f64,
    fy: f64,
    s: f64,
    gain: f64,
    cut: f64,
}

/// The normal equations of one step of [`Level::refine`] (the whole matrix, each entry summed
/// pixel by pixel in order, so it equals the upper triangle it mirrors to the bit) and each
/// kept pixel's absolute residual into `residuals`: a pixel off the background, sampling
/// outside the picture or beyond the cut is left out. The matrix and the gradient are four
/// lanes a row, kept in vector registers (as ten entries of an array, the sums went through
/// memory at every pixel); compiled for AVX2 too, chosen at run time (the same sums
/// in the same order on every path: nothing is fused).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn normal_equations<'a>(this: &Level, sums: &Sums<'a>, residuals: &mut Vec<f64>) -> ([[f64; 4]; 4], [f64; 4]) {
    let Sums { lines, inner, cols, quad, cy, fy, s, gain, cut } = *sums;
    let mut h = [[0.0f64; 4]; 4];
    let mut g = [0.0f64; 4];
    residuals.clear();
    let px = &this.px;
    for (y, span) in lines {
        let ry = (*y as f64 - cy - fy) / s;
        let Some((y0, y1, ay)) = tap(cy + ry, this.h) else { continue };
        let (r0, r1) = (y0 * this.w, y1 * this.w);
        for &(x, value, gx, gy) in &inner[span.clone()] {
            let (rx, (x0, x1, ax), inside) = cols[x];
            // The bilinear value at the taps (see [`tap`]), where `quad` says all four pixels
            // it reads are background.
            if !(inside && quad[r0 + x0]) {
                continue;
            }
            let top = px[r0 + x0] * (1.0 - ax) + px[r0 + x1] * ax;
            let bottom = px[r1 + x0] * (1.0 - ax) + px[r1 + x1] * ax;
            let p = top * (1.0 - ay) + bottom * ay;
            let e = gain * p as f64 - value;
            if e.abs() > cut {
                continue;
            }
            residuals.push(e.abs());
            // next(x) = gain prev(c + (x - c - f) / s): a larger f or s moves prev's content
            // outwards, so the residual gain prev(..) - next(x) falls by the gradient times
            // the step (for the scale, times the distance from c); a larger gain raises it by
            // prev's value.
            let j = [gx, gy, gx * rx + gy * ry, -p as f64];
            for a in 0..4 {
                g[a] += j[a] * e;
                for b in 0..4 {
                    h[a][b] += j[a] * j[b];
                }
            }
        }
    }
    (h, g)
}

/// [`Level::cost`], compiled for the widest vectors the processor has (the same sums in
/// the same order on every path: nothing is fused or reordered).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn shift_cost(this: &Level, next: &Level, dx: i32, dy: i32, rows: usize) -> Option<f64> {
    let (w, h) = (this.w as i32, this.h as i32);
    let (x0, x1) = (dx.max(0), (w + dx).min(w));
    let (y0, y1) = (dy.max(0), (h + dy).min(h));
    if x1 <= x0 || y1 <= y0 {
        return None;
    }
    // Eight running sums side by side (and the count the same way), so the loop
    // vectorises; 0/1 weights in place of a branch.
    const LANES: usize = 8;
    let (mut sum, mut count) = ([0.0f32; LANES], [0.0f32; LANES]);
    let mut add = |a: &[f32], am: &[f32], b: &[f32], bm: &[f32]| {
        for k in 0..a.len() {
            let m = am[k] * bm[k];
            let d = a[k] - b[k];
            sum[k % LANES] += m * (d * d).min(TRUNCATE * TRUNCATE);
            count[k % LANES] += m;
        }
    };
    for y in (y0..y1).step_by(rows) {
        let from = ((y - dy) * w + x0 - dx) as usize..((y - dy) * w + x1 - dx) as usize;
        let to = (y * w + x0) as usize..(y * w + x1) as usize;
        let whole = (from.len() / LANES) * LANES;
        let (a, am) = (&this.px[from.clone()], &this.weight[from]);
        let (b, bm) = (&next.px[to.clone()], &next.weight[to]);
        for c in (0..whole).step_by(LANES) {
            add(&a[c..c + LANES], &am[c..c + LANES], &b[c..c + LANES], &bm[c..c + LANES]);
        }
        add(&a[whole..], &am[whole..], &b[whole..], &bm[whole..]);
    }
    let n = count.iter().map(|&c| c as f64).sum::<f64>();
    let sum = sum.iter().map(|&c| c as f64).sum::<f64>();
    (n * rows as f64 >= MIN_OVERLAP * (w * h) as f64).then(|| sum / n)
}

/// The camera's motion from `prev` to `next` in frame pixels: a point at (x, y) of the
/// previous frame is at (s x + du, s y + dv) in this one. `None` when the pictures differ in
/// size, no shift within reach overlaps them enough, or the fit finds no clear answer.
pub fn motion(prev: &Thumb, next: &Thumb) -> Option<Warp> {
    let [pf, ph, pq] = &prev.levels;
    let [nf, nh, nq] = &next.levels;
    if (pf.w, pf.h, pf.scale) != (nf.w, nf.h, nf.scale) {
        return None;
    }
    // Coarsest: every whole shift within reach; ties go to the smaller shift, then row order.
    let mut best: Option<(f64, i32, i32)> = None;
    for dy in -REACH..=REACH {
        for dx in -REACH..=REACH {
            if let Some(c) = pq.cost(nq, dx, dy, 1) {
                let better =
                    best.map_or(true, |(bc, bx, by)| c < bc || (c == bc && dx.abs() + dy.abs() < bx.abs() + by.abs()));
                if better {
                    best = Some((c, dx, dy));
                }
            }
        }
    }
    let (_, mut dx, mut dy) = best?;
    // Finer sizes: double, then the best of the 3 x 3 around it and of the 3 x 3 around no
    // shift. At the coarsest size a background of fine texture is averaged away, and a
    // large soft structure that moves on its own (a shadow band crossing the frame) can win
    // there; the finer sizes, which see the texture again, must be able to undo that.
    // At full size every other row is enough to choose among the shifts.
    for (a, b, rows) in [(ph, nh, 1), (pf, nf, 2)] {
        let mut here: Option<(f64, i32, i32)> = None;
        let around = |(cx, cy): (i32, i32)| (-1..=1).flat_map(move |oy| (-1..=1).map(move |ox| (cx + ox, cy + oy)));
        let still = around((0, 0)).filter(|&(x, y)| (x - 2 * dx).abs() > 1 || (y - 2 * dy).abs() > 1);
        for (x, y) in around((2 * dx, 2 * dy)).chain(still) {
            if let Some(c) = a.cost(b, x, y, rows) {
                if here.map_or(true, |(hc, _, _)| c < hc) {
                    here = Some((c, x, y));
                }
            }
        }
        (_, dx, dy) = here?;
    }
    // Then Gauss-Newton steps on the squared difference at full size for the fraction of a
    // pixel and the scale, the previous picture sampled bilinearly (a fit of the cost curve
    // between whole pixels locks onto them: its shape depends on the texture).
    let (s, fx, fy) = pf.refine(nf, dx as f64, dy as f64)?;
    // From picture to frame pixels: picture pixel i covers frame pixels [i, i + 1) x scale,
    // and the fit is about the picture's centre.
    let (cx, cy) = (pf.w as f64 / 2.0 + 0.5, pf.h as f64 / 2.0 + 0.5);
    Some(Warp { s, du: pf.scale * ((1.0 - s) * cx + fx), dv: pf.scale * ((1.0 - s) * cy + fy) })
}

/// Where a coordinate samples a picture along one axis: the pixel before, the one after and
/// the weight of the one after.
type Tap = (usize, usize, f32);

/// The [`Tap`] of coordinate `t` on an axis `n` pixels long; `None` outside the picture.
fn tap(t: f64, n: usize) -> Option<Tap> {
    if t < 0.0 || t > (n - 1) as f64 {
        return None;
    }
    let t0 = (t as usize).min(n.saturating_sub(2));
    Some((t0, (t0 + 1).min(n - 1), (t - t0 as f64) as f32))
}

/// x with h x = g, for the symmetric 4 x 4 normal equations `h`; `None` when h is near
/// singular (no texture at all gives zeros).
fn solve4(h: &nalgebra::Matrix4<f64>, g: &nalgebra::Vector4<f64>) -> Option<nalgebra::Vector4<f64>> {
    let scale = h.diagonal().product();
    let d = h.determinant();
    if d.is_nan() || scale == 0.0 || d.abs() <= 1e-12 * scale.abs() {
        return None;
    }
    h.lu().solve(g)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::appearance::PixelFormat;
    use crate::sim::{generate_with, render, CameraPath, Scene};

    fn thumb(buf: &[u8], w: usize, h: usize, targets: &[Bbox]) -> Thumb {
        Thumb::new(&ImageView::new(buf, w, h, w * 3, PixelFormat::Rgb8).unwrap(), targets)
    }

    fn boxes(f: &crate::sim::SimFrame) -> Vec<Bbox> {
        f.detections.iter().map(|d| d.bbox).collect()
    }

    /// Where the estimate and the truth move the frame's centre, and the estimated and true
    /// scale, from frame k - 1 to k.
    fn centre_moves(seq: &crate::sim::Sequence, k: usize) -> ((f64, f64), (f64, f64), (f64, f64)) {
        let (w, h) = (seq.width, seq.height);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        render(seq, k - 1, &mut a);
        render(seq, k, &mut b);
        let m = motion(&thumb(&a, w, h, &boxes(&seq.frames[k - 1])), &thumb(&b, w, h, &boxes(&seq.frames[k]))).unwrap();
        let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
        let (v0, v1) = (seq.views[k - 1], seq.views[k]);
        ((m.s * cx + m.du - cx, m.s * cy + m.dv - cy), (v1.du - v0.du, v1.dv - v0.dv), (m.s, v1.s / v0.s))
    }

    #[test]
    fn follows_a_rendered_pan_shake_and_zoom() {
        for camera in [CameraPath::Pan, CameraPath::Shake, CameraPath::Zoom] {
            let seq = generate_with(Scene::Barn, 12, 3, camera);
            for k in 1..seq.frames.len() {
                let ((du, dv), (tu, tv), (s, ts)) = centre_moves(&seq, k);
                // Within a quarter of a picture pixel (8 frame pixels here); the scale within
                // a pixel at the frame's edge.
                assert!((du - tu).abs() < 2.0 && (dv - tv).abs() < 2.0, "{camera:?} frame {k}: {du},{dv} vs {tu},{tv}");
                assert!((s - ts).abs() < 1.0 / 640.0, "{camera:?} frame {k}: scale {s} vs {ts}");
            }
        }
    }

    #[test]
    fn a_still_camera_does_not_move() {
        let seq = generate_with(Scene::Crowd, 3, 4, CameraPath::Static);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        render(&seq, 0, &mut a);
        render(&seq, 2, &mut b);
        let (w, h) = (seq.width, seq.height);
        let m = motion(&thumb(&a, w, h, &boxes(&seq.frames[0])), &thumb(&b, w, h, &boxes(&seq.frames[2]))).unwrap();
        assert!(m.du.abs() < 1.0 && m.dv.abs() < 1.0 && (m.s - 1.0).abs() < 1e-3, "{m:?}");
    }

    #[test]
    fn changing_light_is_not_camera_motion() {
        // A still camera while the frame brightens and darkens and a shadow band crosses it
        // (16 frame pixels a frame on the crowd, 21 on the barn): the shadow's edge once
        // carried the whole estimate with it.
        let light = crate::sim::Conditions { lighting: true, ..Default::default() };
        for scene in [Scene::Crowd, Scene::Barn] {
            let seq = crate::sim::generate_in(scene, 40, 61, CameraPath::Static, light);
            let (w, h) = (seq.width as f64, seq.height as f64);
            for k in (1..seq.frames.len()).step_by(3) {
                let ((du, dv), _, (s, _)) = centre_moves(&seq, k);
                let corner = (du.abs() + (s - 1.0).abs() * w / 2.0).hypot(dv.abs() + (s - 1.0).abs() * h / 2.0);
                assert!(corner < DEADBAND, "{scene:?} frame {k}: a corner moves {corner:.2} px");
            }
        }
    }

    #[test]
    fn boxes_out_of_the_frame_are_fine() {
        let a = vec![100u8; 64 * 48 * 3];
        let far = [Bbox::from_tlwh(500.0, -300.0, 40.0, 40.0), Bbox::from_tlwh(60.0, 40.0, 1e6, 1e6)];
        let t = thumb(&a, 64, 48, &far);
        assert!(t.levels[0].background.iter().any(|&b| !b));
        let nan = [Bbox { u: f64::NAN, v: 1.0, w: 2.0, h: 2.0 }];
        assert_eq!(thumb(&a, 64, 48, &nan).levels[0].background.iter().filter(|&&b| !b).count(), 0);
    }

    #[test]
    fn pictures_of_other_sizes_do_not_compare() {
        let a = vec![100u8; 64 * 48 * 3];
        let b = vec![100u8; 96 * 48 * 3];
        assert_eq!(motion(&thumb(&a, 64, 48, &[]), &thumb(&b, 96, 48, &[])), None);
        // Pictures smaller than the search reach: no overlap at most shifts, never a panic.
        for (w, h) in [(1, 1), (3, 2), (9, 1)] {
            let c = vec![7u8; w * h * 3];
            let _ = motion(&thumb(&c, w, h, &[]), &thumb(&c, w, h, &[]));
        }
    }
}
