//! Appearance fitness f_s (eq. 28): cosine similarity of non-negative HoG vectors computed from a
//! borrowed image view, so a caller can pass shared memory without copying it.

use crate::geometry::Bbox;
use std::fmt;

/// Pixel layouts the tracker reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelFormat {
    /// One byte of luma per pixel.
    Gray8,
    /// Three bytes per pixel, R G B.
    Rgb8,
    /// Three bytes per pixel, B G R (OpenCV's order).
    Bgr8,
}

impl PixelFormat {
    /// Bytes per pixel.
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Gray8 => 1,
            PixelFormat::Rgb8 | PixelFormat::Bgr8 => 3,
        }
    }
}

/// Why an image view could not be made.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ImageError {
    /// Width or height is zero.
    Empty,
    /// The stride is smaller than a row of pixels.
    StrideTooSmall { stride: usize, row_bytes: usize },
    /// The buffer is shorter than the header says.
    TooShort { needed: usize, got: usize },
}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ImageError::Empty => write!(f, "image has zero width or height"),
            ImageError::StrideTooSmall { stride, row_bytes } => {
                write!(f, "stride {stride} is smaller than a row of {row_bytes} bytes")
            }
            ImageError::TooShort { needed, got } => {
                write!(f, "image buffer has {got} bytes, needs {needed}")
            }
        }
    }
}

impl std::error::Error for ImageError {}

/// A borrowed 8-bit image with a row stride.
#[derive(Debug, Clone, Copy)]
pub struct ImageView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
    format: PixelFormat,
}

impl<'a> ImageView<'a> {
    /// Wraps `data`; checks that the size, stride and format fit the buffer.
    pub fn new(
        data: &'a [u8],
        width: usize,
        height: usize,
        stride: usize,
        format: PixelFormat,
    ) -> Result<Self, ImageError> {
        if width == 0 || height == 0 {
            return Err(ImageError::Empty);
        }
        // Checked: the sizes may come from another process, and a product that wrapped would
        // let the view claim more bytes than `data` holds.
        let too_big = ImageError::TooShort { needed: usize::MAX, got: data.len() };
        let row_bytes = width.checked_mul(format.bytes_per_pixel()).ok_or(too_big.clone())?;
        if stride < row_bytes {
            return Err(ImageError::StrideTooSmall { stride, row_bytes });
        }
        let needed = stride.checked_mul(height - 1).and_then(|b| b.checked_add(row_bytes)).ok_or(too_big)?;
        if data.len() < needed {
            return Err(ImageError::TooShort { needed, got: data.len() });
        }
        Ok(ImageView { data, width, height, stride, format })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Pixel format.
    pub fn format(&self) -> PixelFormat {
        self.format
    }

    /// The bytes of row `y` (in range), `width` pixels.
    pub(crate) fn row(&self, y: usize) -> &'a [u8] {
        &self.data[y * self.stride..y * self.stride + self.width * self.format.bytes_per_pixel()]
    }

    /// Which view this is: buffer address, length, width, height and stride. Two views with
    /// the same identity read the same pixels.
    pub fn identity(&self) -> [usize; 5] {
        [self.data.as_ptr() as usize, self.data.len(), self.width, self.height, self.stride]
    }

    /// R, G, B at a pixel (grey repeated for `Gray8`), coordinates clamped to the image.
    pub fn rgb(&self, x: usize, y: usize) -> [u8; 3] {
        let i = y.min(self.height - 1) * self.stride + x.min(self.width - 1) * self.format.bytes_per_pixel();
        match self.format {
            PixelFormat::Gray8 => [self.data[i]; 3],
            PixelFormat::Rgb8 => [self.data[i], self.data[i + 1], self.data[i + 2]],
            PixelFormat::Bgr8 => [self.data[i + 2], self.data[i + 1], self.data[i]],
        }
    }
}

/// Rec. 601 luma of an R, G, B triple.
#[inline]
fn luma3(r: u8, g: u8, b: u8) -> f32 {
    0.299 * r as f32 + 0.587 * g as f32 + 0.114 * b as f32
}

/// The same luma from a B, G, R triple (summed in memory order).
#[inline]
fn luma3_bgr(b: u8, g: u8, r: u8) -> f32 {
    0.114 * b as f32 + 0.587 * g as f32 + 0.299 * r as f32
}

/// The HoG layout: cells across and down, orientation bins, gradient samples per cell side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HogLayout {
    /// Cells across the box.
    pub cells_x: usize,
    /// Cells down the box.
    pub cells_y: usize,
    /// Unsigned orientation bins over 180 degrees.
    pub bins: usize,
    /// Gradient samples per cell side.
    pub samples: usize,
}

impl HogLayout {
    /// The tracker's descriptor: 4 x 8 cells (a standing person or a cow seen from the side is
    /// taller than wide in the image), 9 unsigned orientation bins, 2 gradient samples per cell
    /// side (half the cost of 3 and as good on the rendered sims).
    pub const DEFAULT: HogLayout = HogLayout { cells_x: 4, cells_y: 8, bins: 9, samples: 2 };

    /// Length of a feature vector.
    pub fn len(&self) -> usize {
        self.cells_x * self.cells_y * self.bins
    }

    /// Always false: a layout has at least one cell and two bins.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Computes the HoG vector of the image region under `b` into `out` (resized to the layout).
///
/// The box is sampled on a regular grid scaled to its size, so the vector does not depend on
/// the box's scale; gradients are central differences at half the grid spacing, binned by
/// unsigned orientation with linear interpolation, and the vector is L2-normalised. All entries
/// are non-negative, so cosine similarity lies in [0, 1].
pub fn hog(img: &ImageView<'_>, b: &Bbox, layout: &HogLayout, out: &mut Vec<f32>) {
    // The pixel format chosen once a box, not at each of the samples' four reads.
    match img.format {
        PixelFormat::Gray8 => hog_with(img, b, layout, out, |d, i| d[i] as f32),
        PixelFormat::Rgb8 => hog_with(img, b, layout, out, |d, i| luma3(d[i], d[i + 1], d[i + 2])),
        PixelFormat::Bgr8 => hog_with(img, b, layout, out, |d, i| luma3_bgr(d[i], d[i + 1], d[i + 2])),
    }
}

/// [`hog`] with `luma` reading the luma at a byte offset of the image's buffer.
#[inline(always)]
fn hog_with(img: &ImageView<'_>, b: &Bbox, layout: &HogLayout, out: &mut Vec<f32>, luma: impl Fn(&[u8], usize) -> f32) {
    out.clear();
    out.resize(layout.len(), 0.0);
    let g = Grid::new(b, layout);
    let gx = g.gx.min(256);
    // Each column's three taps (left, centre, right) as byte offsets in a row, and each row's
    // three (above, centre, below) as row offsets, clamped to the image: worked out once per
    // box, not at every sample.
    let bpp = img.format.bytes_per_pixel();
    let col = |x: f64| floor_within(x, img.width) * bpp;
    let row = |y: f64| floor_within(y, img.height) * img.stride;
    let cols: Vec<[usize; 3]> = (0..gx).map(|i| g.x(i)).map(|x| [col(x - g.dx), col(x), col(x + g.dx)]).collect();
    let (mut gxs, mut gys, mut tmp, mut at) = ([0f32; 256], [0f32; 256], [[0f32; 256]; 2], [[0u32; 256]; 2]);
    let d = img.data;
    let mut cell = Vec::with_capacity(gx * g.gy);
    cell_offsets(layout, 0..g.gy, gx, &mut cell);
    for (j, cell) in cell.chunks_exact(gx.max(1)).enumerate() {
        let y = g.y(j);
        let r = [row(y - g.dy), row(y), row(y + g.dy)];
        for (i, c) in cols.iter().enumerate() {
            gxs[i] = luma(d, r[1] + c[2]) - luma(d, r[1] + c[0]);
            gys[i] = luma(d, r[2] + c[1]) - luma(d, r[0] + c[1]);
        }
        let [w_lo, w_hi] = &mut tmp;
        let [at_lo, at_hi] = &mut at;
        accumulate(out, layout, cell, &gxs[..gx], &gys[..gx], w_lo, w_hi, at_lo, at_hi);
    }
    normalise(out);
}

/// [`hog`] read from a [`Patch`] instead of the frame, and not normalised: the swarm only
/// takes cosines of it, which do not depend on its length (the normalisation is a sum over
/// the whole vector, each addition waiting on the last: Super 1.20-1.29 -> 1.12-1.14 ms a
/// 1080p frame with the change below to `hog`, the tracks the same on every run at hand).
/// The grid positions are turned into patch rows and columns once per box, so the inner
/// loop is plain indexing. Compiled for AVX2 too, chosen at run time (the same values on
/// either path: see `pso::run`).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub fn hog_patch<'a>(patch: &mut Patch<'a>, b: &Bbox, layout: &HogLayout, out: &mut Vec<f32>) {
    let g = Grid::new(b, layout);
    let (gx, gy) = (g.gx.min(256), g.gy.min(256));
    // The patch's buffers, reused from box to box (zeroing fixed 256-entry arrays on every
    // call cost more than the descriptor's own arithmetic).
    let mut s = std::mem::take(&mut patch.scratch);
    s.cols.clear();
    s.cols.extend((0..gx).map(|i| {
        let x = g.x(i);
        [patch.col(x - g.dx), patch.col(x), patch.col(x + g.dx)]
    }));
    // Columns grow with i, so every row this box reads needs at most [c_lo, c_hi].
    let (c_lo, c_hi) = (s.cols[0][0], s.cols[gx - 1][2]);
    s.rows.clear();
    for j in 0..gy {
        let y = g.y(j);
        let rs = [patch.row(y - g.dy), patch.row(y), patch.row(y + g.dy)];
        for &row in &rs {
            patch.fill(row, c_lo, c_hi + 1);
        }
        s.rows.push(rs.map(|row| row * patch.w));
    }
    out.clear();
    out.resize(layout.len(), 0.0);
    let d = &patch.data;
    let n = gx * gy;
    s.grad.resize(4 * n, 0.0);
    let (gxs, rest) = s.grad.split_at_mut(n);
    let (gys, rest) = rest.split_at_mut(n);
    let (w_lo, w_hi) = rest.split_at_mut(n);
    s.at.resize(2 * n, 0);
    let (at_lo, at_hi) = s.at.split_at_mut(n);
    // The samples' cells depend only on the layout: kept from box to box.
    if s.cells_of != Some((*layout, gx, gy)) {
        cell_offsets(layout, 0..gy, gx, &mut s.cell);
        s.cells_of = Some((*layout, gx, gy));
    }
    for ((gxr, gyr), r) in gxs.chunks_exact_mut(gx).zip(gys.chunks_exact_mut(gx)).zip(&s.rows) {
        for ((x, y), c) in gxr.iter_mut().zip(gyr.iter_mut()).zip(&s.cols) {
            *x = d[r[1] + c[2]] - d[r[1] + c[0]];
            *y = d[r[2] + c[1]] - d[r[0] + c[1]];
        }
    }
    accumulate(out, layout, &s.cell, gxs, gys, w_lo, w_hi, at_lo, at_hi);
    patch.scratch = s;
}

/// floor() without a libm call on targets lacking a rounding instruction.
#[inline]
fn fast_floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// floor(x) clamped to 0..n (n > 0, NaN to 0): the value clamped first, then floored in float
/// steps (adding 2^52 rounds it to a whole number held in the sum's low bits, one too many
/// where it rounded up), which cost a third of the saturating casts of `x as isize`.
#[inline]
fn floor_within(x: f64, n: usize) -> usize {
    const BIG: f64 = 4_503_599_627_370_496.0; // 2^52
    let x = x.max(0.0).min((n - 1) as f64);
    let y = x + BIG;
    let r = (y.to_bits() - BIG.to_bits()) as usize;
    if y - BIG > x {
        r - 1
    } else {
        r
    }
}

/// The histogram offset of every sample of grid rows `rows` (`cols` samples a row): the first
/// bin of its cell.
fn cell_offsets(layout: &HogLayout, rows: std::ops::Range<usize>, cols: usize, out: &mut Vec<u32>) {
    let (bins, per_cell) = (layout.bins, layout.samples.max(1));
    out.clear();
    for r in rows {
        // The cell moves on every `per_cell` samples, counted down.
        let mut base = r / per_cell * layout.cells_x * bins;
        let mut left = per_cell;
        for _ in 0..cols {
            if left == 0 {
                base += bins;
                left = per_cell;
            }
            left -= 1;
            out.push(base as u32);
        }
    }
}

/// Adds gradients (`gx`, `gy`, the sample at `cell` offsets of the histogram) to the
/// histogram, each to its cell's two nearest orientation bins. Both bins and both shares of
/// every sample come first (into `at_lo`, `at_hi`, `w_lo`, `w_hi`), in a loop without
/// branches that the compiler vectorises; the scatter into the bins follows, in the same
/// order. Compiled for AVX2 too, chosen at run time (the same values: see `pso::run`).
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn accumulate(
    out: &mut [f32],
    layout: &HogLayout,
    cell: &[u32],
    gx: &[f32],
    gy: &[f32],
    w_lo: &mut [f32],
    w_hi: &mut [f32],
    at_lo: &mut [u32],
    at_hi: &mut [u32],
) {
    let n = cell.len().min(gx.len()).min(gy.len()).min(w_lo.len()).min(w_hi.len());
    let n = n.min(at_lo.len()).min(at_hi.len());
    let bins = layout.bins as u32;
    let per_bin = layout.bins as f32 / std::f32::consts::PI;
    for k in 0..n {
        let m = (gx[k] * gx[k] + gy[k] * gy[k]).sqrt();
        // Bin centres sit at (b + 0.5) bin widths; shifted by one bin, p lies in
        // [0.5, bins + 0.5), and its floor is the bin above.
        let p = unsigned_angle(gy[k], gx[k]) * per_bin + 0.5;
        let t = floor_small(p).min(bins as i32);
        let frac = p - t as f32;
        // The bin below and, one up (wrapping), the bin above.
        let lo = if t == 0 { bins - 1 } else { t as u32 - 1 };
        let hi = if lo + 1 == bins { 0 } else { lo + 1 };
        at_lo[k] = cell[k] + lo;
        at_hi[k] = cell[k] + hi;
        w_lo[k] = m * (1.0 - frac);
        w_hi[k] = m * frac;
    }
    for k in 0..n {
        out[at_lo[k] as usize] += w_lo[k];
        out[at_hi[k] as usize] += w_hi[k];
    }
}

/// floor(x) for 0 <= x < 2^22, in float and integer steps that vectorise (`x as i32`
/// saturates, which the compiler does one lane at a time): adding 2^23 rounds x to a whole
/// number, held in the low bits of the sum, which is one too many where it rounded up.
#[inline]
fn floor_small(x: f32) -> i32 {
    const BIG: f32 = 8_388_608.0; // 2^23
    let y = x + BIG;
    let r = y.to_bits() as i32 - BIG.to_bits() as i32;
    if y - BIG > x {
        r - 1
    } else {
        r
    }
}

fn normalise(out: &mut [f32]) {
    let norm = out.iter().map(|v| v * v).sum::<f32>().sqrt();
    if norm > 0.0 {
        let inv = 1.0 / norm;
        for v in out.iter_mut() {
            *v *= inv;
        }
    }
}

/// Luma of a region resampled on a grid at half the HoG sample spacing. A target's particles
/// all lie in a small region, so their many HoG vectors read this cache-resident buffer
/// instead of scattered rows of the full frame. Cells are read from the frame when a box
/// first needs them: the region must cover everywhere the swarm could go, but the particles
/// visit only a part of it.
#[derive(Debug, Clone)]
pub struct Patch<'a> {
    img: ImageView<'a>,
    x0: f64,
    y0: f64,
    step: f64,
    w: usize,
    h: usize,
    /// Byte offset in a frame row of each patch column (clamped to the image).
    col_bytes: Vec<usize>,
    /// Frame row of each patch row (clamped).
    row_y: Vec<usize>,
    /// Columns of each row read so far: [lo, hi), empty when lo == hi.
    filled: Vec<(u32, u32)>,
    data: Vec<f32>,
    /// Buffers of [`hog_patch`].
    scratch: HogScratch,
}

/// A box's sample grid in patch columns and rows, and its samples' gradients, cells, bins and
/// shares of them.
#[derive(Debug, Clone, Default)]
struct HogScratch {
    cols: Vec<[usize; 3]>,
    rows: Vec<[usize; 3]>,
    grad: Vec<f32>,
    /// Each sample's two bins in the histogram.
    at: Vec<u32>,
    /// Each sample's cell ([`cell_offsets`]), and the layout and grid they are for.
    cell: Vec<u32>,
    cells_of: Option<(HogLayout, usize, usize)>,
}

/// Largest patch side in grid cells; a larger region is sampled more coarsely.
const PATCH_MAX: usize = 512;

impl<'a> Patch<'a> {
    /// A patch over the part of `img` under `region` (which should cover every box to be
    /// described, plus the gradient reach) at `step` pixels.
    pub fn new(img: &ImageView<'a>, region: &Bbox, step: f64) -> Self {
        let mut step = step.max(1.0);
        let side = region.w.max(region.h);
        if side / step > PATCH_MAX as f64 {
            step = side / PATCH_MAX as f64;
        }
        let x0 = region.u - region.w / 2.0;
        let y0 = region.v - region.h / 2.0;
        let w = ((region.w / step).ceil() as usize).max(1);
        let h = ((region.h / step).ceil() as usize).max(1);
        let bpp = img.format.bytes_per_pixel();
        let col_bytes = (0..w).map(|i| floor_within(x0 + (i as f64 + 0.5) * step, img.width) * bpp).collect();
        let row_y = (0..h).map(|j| floor_within(y0 + (j as f64 + 0.5) * step, img.height)).collect();
        Patch {
            img: *img,
            x0,
            y0,
            step,
            w,
            h,
            col_bytes,
            row_y,
            filled: vec![(0, 0); h],
            data: vec![0.0; w * h],
            scratch: HogScratch::default(),
        }
    }

    /// Makes sure columns [c0, c1) of patch row `r` hold luma.
    #[inline]
    fn fill(&mut self, r: usize, c0: usize, c1: usize) {
        let (lo, hi) = self.filled[r];
        let (c0, c1) = (c0 as u32, (c1.min(self.w)) as u32);
        if lo == hi {
            self.read(r, c0, c1);
            self.filled[r] = (c0, c1);
        } else if c0 < lo || c1 > hi {
            if c0 < lo {
                self.read(r, c0, lo);
            }
            if c1 > hi {
                self.read(r, hi, c1);
            }
            self.filled[r] = (lo.min(c0), hi.max(c1));
        }
    }

    /// Reads columns [c0, c1) of patch row `r` from the frame.
    fn read(&mut self, r: usize, c0: u32, c1: u32) {
        let img = &self.img;
        let src = &img.data[self.row_y[r] * img.stride..];
        let cols = &self.col_bytes[c0 as usize..c1 as usize];
        let dst = &mut self.data[r * self.w + c0 as usize..r * self.w + c1 as usize];
        match img.format {
            PixelFormat::Gray8 => dst.iter_mut().zip(cols).for_each(|(d, &c)| *d = src[c] as f32),
            PixelFormat::Rgb8 => {
                dst.iter_mut().zip(cols).for_each(|(d, &c)| *d = luma3(src[c], src[c + 1], src[c + 2]))
            }
            PixelFormat::Bgr8 => {
                dst.iter_mut().zip(cols).for_each(|(d, &c)| *d = luma3_bgr(src[c], src[c + 1], src[c + 2]))
            }
        }
    }

    /// Patch column of image x: the nearest grid cell, clamped to the patch.
    #[inline]
    fn col(&self, x: f64) -> usize {
        floor_within((x - self.x0) / self.step, self.w)
    }

    /// Patch row of image y, clamped.
    #[inline]
    fn row(&self, y: f64) -> usize {
        floor_within((y - self.y0) / self.step, self.h)
    }
}

/// The grid spacing a patch for boxes like `b` should use: half the HoG sample spacing.
pub fn patch_step(b: &Bbox, layout: &HogLayout) -> f64 {
    let g = Grid::new(b, layout);
    (g.sx.min(g.sy) / 2.0).max(1.0)
}

/// Where a box is sampled, for both HoG paths: a `gx` x `gy` grid of points at spacing
/// (`sx`, `sy`) from the box's top-left corner, with central differences `dx`, `dy` pixels
/// either side of each point.
struct Grid {
    gx: usize,
    gy: usize,
    sx: f64,
    sy: f64,
    dx: f64,
    dy: f64,
    x0: f64,
    y0: f64,
}

impl Grid {
    fn new(b: &Bbox, layout: &HogLayout) -> Self {
        let gx = layout.cells_x * layout.samples;
        let gy = layout.cells_y * layout.samples;
        let (sx, sy) = (b.w / gx as f64, b.h / gy as f64);
        Grid {
            gx,
            gy,
            sx,
            sy,
            dx: (sx * 0.5).round().max(1.0),
            dy: (sy * 0.5).round().max(1.0),
            x0: b.u - b.w / 2.0,
            y0: b.v - b.h / 2.0,
        }
    }

    /// Pixel column of grid column `i`.
    #[inline]
    fn x(&self, i: usize) -> f64 {
        fast_floor(self.x0 + (i as f64 + 0.5) * self.sx)
    }

    /// Pixel row of grid row `j`.
    #[inline]
    fn y(&self, j: usize) -> f64 {
        fast_floor(self.y0 + (j as f64 + 0.5) * self.sy)
    }
}

/// Orientation of (gx, gy) folded to [0, pi), by a rational approximation of atan (error below
/// 0.005 rad, a quarter of a degree: far finer than a 20-degree bin) that is several times
/// cheaper than `atan2`.
#[inline]
fn unsigned_angle(gy: f32, gx: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    // Fold to the upper half plane: orientation is unsigned. Selects, not branches, so that
    // the caller's loop vectorises.
    let gx = if gy < 0.0 { -gx } else { gx };
    let (ax, ay) = (gx.abs(), gy.abs());
    let z = ax.min(ay) / ax.max(ay).max(f32::MIN_POSITIVE);
    let a = z * (FRAC_PI_4 + 0.273 * (1.0 - z));
    let a = if ay > ax { FRAC_PI_2 - a } else { a };
    let a = if gx < 0.0 { PI - a } else { a };
    if a >= PI {
        0.0
    } else {
        a
    }
}

const FRAC_PI_4: f32 = std::f32::consts::FRAC_PI_4;

/// Cosine similarity of two non-negative vectors, in [0, 1]. Two blank regions are alike (1);
/// a blank and a textured one are not (0).
pub fn cosine(a: &[f32], b: &[f32]) -> f64 {
    let (dot, na) = dot_and_norm(a, b);
    cosine_from(dot, na, dot_and_norm(b, b).1)
}

/// The sums of [`cosine`]: a.b and a.a ([`dots_and_norm`] with one other vector).
pub fn dot_and_norm(a: &[f32], b: &[f32]) -> (f64, f64) {
    let (ab, _, aa) = dots_and_norm(a, b, b);
    (ab, aa)
}

/// (a.b, a.c, a.a), each in four partial sums (so the additions do not wait on each other)
/// added up the same way every time: a vector's squared norm comes out the same to the bit
/// whichever vectors it is paired with, so a caller can keep it.
pub fn dots_and_norm(a: &[f32], b: &[f32], c: &[f32]) -> (f64, f64, f64) {
    let (mut db, mut dc, mut na) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
    let n = a.len().min(b.len()).min(c.len());
    let (ca, cb, cc) = (a[..n].chunks_exact(4), b[..n].chunks_exact(4), c[..n].chunks_exact(4));
    let (ra, rb, rc) = (ca.remainder(), cb.remainder(), cc.remainder());
    for ((x, y), z) in ca.zip(cb).zip(cc) {
        for k in 0..4 {
            let (x, y, z) = (x[k] as f64, y[k] as f64, z[k] as f64);
            db[k] += x * y;
            dc[k] += x * z;
            na[k] += x * x;
        }
    }
    for ((x, y), z) in ra.iter().zip(rb).zip(rc) {
        let (x, y, z) = (*x as f64, *y as f64, *z as f64);
        db[0] += x * y;
        dc[0] += x * z;
        na[0] += x * x;
    }
    let sum = |v: [f64; 4]| (v[0] + v[1]) + (v[2] + v[3]);
    (sum(db), sum(dc), sum(na))
}

/// [`cosine`] from a.b and both squared norms ([`dot_and_norm`]).
pub fn cosine_from(dot: f64, na: f64, nb: f64) -> f64 {
    match (na > 0.0, nb > 0.0) {
        (false, false) => 1.0,
        (true, true) => (dot / (na.sqrt() * nb.sqrt())).clamp(0.0, 1.0),
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cosine as it was first written (three sums in four lanes each), for the kept-norm
    /// forms to match to the bit.
    fn reference_cosine(a: &[f32], b: &[f32]) -> f64 {
        let (mut dot, mut na, mut nb) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
        let n = a.len().min(b.len());
        for k in 0..n {
            let lane = if k < n / 4 * 4 { k % 4 } else { 0 };
            let (x, y) = (a[k] as f64, b[k] as f64);
            dot[lane] += x * y;
            na[lane] += x * x;
            nb[lane] += y * y;
        }
        let sum = |v: [f64; 4]| (v[0] + v[1]) + (v[2] + v[3]);
        let (dot, na, nb) = (sum(dot), sum(na), sum(nb));
        match (na > 0.0, nb > 0.0) {
            (false, false) => 1.0,
            (true, true) => (dot / (na.sqrt() * nb.sqrt())).clamp(0.0, 1.0),
            _ => 0.0,
        }
    }

    #[test]
    fn cosine_from_kept_sums_is_the_same_to_the_bit() {
        let mut r = crate::rng::Stream::keyed(9, 0, 0, 0);
        for len in [0usize, 1, 3, 4, 7, 288] {
            let v = |r: &mut crate::rng::Stream| (0..len).map(|_| r.uniform() as f32).collect::<Vec<f32>>();
            let (a, b, c) = (v(&mut r), v(&mut r), v(&mut r));
            let (ab, ac, na) = dots_and_norm(&a, &b, &c);
            let (nb, nc) = (dot_and_norm(&b, &b).1, dot_and_norm(&c, &c).1);
            assert_eq!(cosine(&a, &b).to_bits(), reference_cosine(&a, &b).to_bits(), "{len}");
            assert_eq!(cosine_from(ab, na, nb).to_bits(), reference_cosine(&a, &b).to_bits(), "{len}");
            assert_eq!(cosine_from(ac, na, nc).to_bits(), reference_cosine(&a, &c).to_bits(), "{len}");
        }
    }

    /// Sizes from another process may be anything: a view over a small buffer whose header
    /// claims a huge image is refused, never built on a product that wrapped.
    #[test]
    fn a_view_cannot_claim_more_bytes_than_it_has() {
        let data = [0u8; 64];
        for (w, h, stride) in [(usize::MAX, 3, usize::MAX), (4, usize::MAX, 4), (usize::MAX / 2, 2, usize::MAX)] {
            assert!(ImageView::new(&data, w, h, stride, PixelFormat::Rgb8).is_err(), "{w} x {h} / {stride}");
        }
        assert!(ImageView::new(&data, 8, 8, 8, PixelFormat::Gray8).is_ok());
        assert!(ImageView::new(&data, 8, 9, 8, PixelFormat::Gray8).is_err());
    }

    fn layout() -> HogLayout {
        HogLayout { cells_x: 4, cells_y: 8, bins: 9, samples: 3 }
    }

    fn stripes(w: usize, h: usize, vertical: bool) -> Vec<u8> {
        let mut d = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let k = if vertical { x } else { y };
                d[y * w + x] = if (k / 4) % 2 == 0 { 30 } else { 220 };
            }
        }
        d
    }

    #[test]
    fn patch_hog_agrees_with_direct_hog() {
        let (w, h) = (200, 200);
        let d: Vec<u8> = (0..w * h).map(|i| (((i % w) / 11 + (i / w) / 15) % 2 * 180 + 30) as u8).collect();
        let img = ImageView::new(&d, w, h, w, PixelFormat::Gray8).unwrap();
        let b = Bbox::from_tlwh(50.0, 40.0, 48.0, 96.0);
        let region = Bbox { w: b.w * 2.0, h: b.h * 2.0, ..b };
        let mut patch = Patch::new(&img, &region, patch_step(&b, &layout()));
        let (mut x, mut y) = (Vec::new(), Vec::new());
        hog(&img, &b, &layout(), &mut x);
        hog_patch(&mut patch, &b, &layout(), &mut y);
        // The patch resamples at half the sample spacing, so the two agree closely, not exactly.
        assert!(cosine(&x, &y) > 0.85, "{}", cosine(&x, &y));
    }

    #[test]
    fn fast_angle_is_close_to_atan2() {
        for k in 0..3600 {
            let t = k as f32 * std::f32::consts::TAU / 3600.0;
            let (gx, gy) = (t.cos() * 7.0, t.sin() * 7.0);
            let mut want = gy.atan2(gx);
            if want < 0.0 {
                want += std::f32::consts::PI;
            }
            let got = unsigned_angle(gy, gx);
            let d = (got - want).abs();
            let d = d.min(std::f32::consts::PI - d);
            assert!(d < 0.006, "angle {t}: got {got} want {want}");
        }
    }

    #[test]
    fn small_floor_is_floor() {
        // Whole numbers, halves (where rounding goes to even) and the values either side.
        for i in 0..4000 {
            let x = i as f32 / 8.0;
            for x in [x, f32::from_bits(x.to_bits() + 1), f32::from_bits(x.to_bits().saturating_sub(1))] {
                assert_eq!(floor_small(x), x.floor() as i32, "{x}");
            }
        }
    }

    #[test]
    fn clamped_floor_is_floor() {
        for i in -400..4000 {
            let x = i as f64 / 8.0;
            for x in [x, x + 1e-9, x - 1e-9, f64::NAN, 1e300, -1e300] {
                let want = if x.is_nan() { 0 } else { (x.floor().max(0.0) as usize).min(99) };
                assert_eq!(floor_within(x, 100), want, "{x}");
            }
        }
    }

    #[test]
    fn view_checks_buffer() {
        let d = vec![0u8; 10];
        assert_eq!(
            ImageView::new(&d, 4, 3, 4, PixelFormat::Gray8).unwrap_err(),
            ImageError::TooShort { needed: 12, got: 10 }
        );
        assert!(matches!(ImageView::new(&d, 4, 2, 3, PixelFormat::Gray8), Err(ImageError::StrideTooSmall { .. })));
        assert!(ImageView::new(&d, 4, 2, 4, PixelFormat::Gray8).is_ok());
        assert_eq!(ImageView::new(&d, 0, 2, 4, PixelFormat::Gray8).unwrap_err(), ImageError::Empty);
    }

    #[test]
    fn hog_separates_orientations() {
        let (w, h) = (128, 128);
        let v = stripes(w, h, true);
        let hz = stripes(w, h, false);
        let iv = ImageView::new(&v, w, h, w, PixelFormat::Gray8).unwrap();
        let ih = ImageView::new(&hz, w, h, w, PixelFormat::Gray8).unwrap();
        let b = Bbox::from_tlwh(20.0, 10.0, 40.0, 80.0);
        let b2 = Bbox::from_tlwh(30.0, 20.0, 40.0, 80.0);
        let (mut a, mut c, mut d) = (Vec::new(), Vec::new(), Vec::new());
        hog(&iv, &b, &layout(), &mut a);
        hog(&iv, &b2, &layout(), &mut c);
        hog(&ih, &b, &layout(), &mut d);
        assert!(a.iter().all(|x| *x >= 0.0));
        assert!(cosine(&a, &c) > 0.9, "same texture {}", cosine(&a, &c));
        assert!(cosine(&a, &d) < 0.2, "crossed texture {}", cosine(&a, &d));
    }

    #[test]
    fn rgb_and_bgr_agree_on_grey() {
        let g: Vec<u8> = (0..64 * 64).map(|i| ((i * 7) % 251) as u8).collect();
        let rgb: Vec<u8> = g.iter().flat_map(|v| [*v, *v, *v]).collect();
        let a = ImageView::new(&rgb, 64, 64, 64 * 3, PixelFormat::Rgb8).unwrap();
        let b = ImageView::new(&rgb, 64, 64, 64 * 3, PixelFormat::Bgr8).unwrap();
        let bx = Bbox::from_tlwh(8.0, 8.0, 30.0, 40.0);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        hog(&a, &bx, &layout(), &mut x);
        hog(&b, &bx, &layout(), &mut y);
        assert!(cosine(&x, &y) > 0.999);
    }
}
