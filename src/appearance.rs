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
                write!(
                    f,
                    "stride {stride} is smaller than a row of {row_bytes} bytes"
                )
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
        let row_bytes = width * format.bytes_per_pixel();
        if stride < row_bytes {
            return Err(ImageError::StrideTooSmall { stride, row_bytes });
        }
        let needed = stride * (height - 1) + row_bytes;
        if data.len() < needed {
            return Err(ImageError::TooShort {
                needed,
                got: data.len(),
            });
        }
        Ok(ImageView {
            data,
            width,
            height,
            stride,
            format,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Luma at a pixel, coordinates clamped to the image.
    #[inline]
    fn luma(&self, x: isize, y: isize) -> f32 {
        let x = x.clamp(0, self.width as isize - 1) as usize;
        let y = y.clamp(0, self.height as isize - 1) as usize;
        let i = y * self.stride + x * self.format.bytes_per_pixel();
        match self.format {
            PixelFormat::Gray8 => self.data[i] as f32,
            PixelFormat::Rgb8 => {
                0.299 * self.data[i] as f32
                    + 0.587 * self.data[i + 1] as f32
                    + 0.114 * self.data[i + 2] as f32
            }
            PixelFormat::Bgr8 => {
                0.114 * self.data[i] as f32
                    + 0.587 * self.data[i + 1] as f32
                    + 0.299 * self.data[i + 2] as f32
            }
        }
    }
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
/// the box's scale; gradients are central differences at the grid spacing, binned by unsigned
/// orientation with linear interpolation, and the vector is L2-normalised. All entries are
/// non-negative, so cosine similarity lies in [0, 1].
pub fn hog(img: &ImageView<'_>, b: &Bbox, layout: &HogLayout, out: &mut Vec<f32>) {
    out.clear();
    out.resize(layout.len(), 0.0);
    let gx = layout.cells_x * layout.samples;
    let gy = layout.cells_y * layout.samples;
    let sx = b.w / gx as f64;
    let sy = b.h / gy as f64;
    let dx = ((sx * 0.5).round() as isize).max(1);
    let dy = ((sy * 0.5).round() as isize).max(1);
    let x0 = b.u - b.w / 2.0;
    let y0 = b.v - b.h / 2.0;
    let bins = layout.bins as f32;
    let bin_width = std::f32::consts::PI / bins;
    for j in 0..gy {
        let y = (y0 + (j as f64 + 0.5) * sy).floor() as isize;
        let cy = j / layout.samples;
        for i in 0..gx {
            let x = (x0 + (i as f64 + 0.5) * sx).floor() as isize;
            let cx = i / layout.samples;
            let gxv = img.luma(x + dx, y) - img.luma(x - dx, y);
            let gyv = img.luma(x, y + dy) - img.luma(x, y - dy);
            let mag = (gxv * gxv + gyv * gyv).sqrt();
            if mag <= 0.0 {
                continue;
            }
            let mut ang = gyv.atan2(gxv);
            if ang < 0.0 {
                ang += std::f32::consts::PI;
            }
            let pos = ang / bin_width - 0.5;
            let lo = pos.floor();
            let frac = pos - lo;
            let lo = (lo as isize).rem_euclid(layout.bins as isize) as usize;
            let hi = (lo + 1) % layout.bins;
            let base = (cy * layout.cells_x + cx) * layout.bins;
            out[base + lo] += mag * (1.0 - frac);
            out[base + hi] += mag * frac;
        }
    }
    let norm = out.iter().map(|v| v * v).sum::<f32>().sqrt();
    if norm > 0.0 {
        for v in out.iter_mut() {
            *v /= norm;
        }
    }
}

/// Cosine similarity of two non-negative vectors, in [0, 1]. Two blank regions are alike (1);
/// a blank and a textured one are not (0).
pub fn cosine(a: &[f32], b: &[f32]) -> f64 {
    let (mut dot, mut na, mut nb) = (0.0f64, 0.0f64, 0.0f64);
    for (x, y) in a.iter().zip(b) {
        dot += (*x as f64) * (*y as f64);
        na += (*x as f64) * (*x as f64);
        nb += (*y as f64) * (*y as f64);
    }
    match (na > 0.0, nb > 0.0) {
        (false, false) => 1.0,
        (true, true) => (dot / (na.sqrt() * nb.sqrt())).clamp(0.0, 1.0),
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout() -> HogLayout {
        HogLayout {
            cells_x: 4,
            cells_y: 8,
            bins: 9,
            samples: 3,
        }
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
    fn view_checks_buffer() {
        let d = vec![0u8; 10];
        assert_eq!(
            ImageView::new(&d, 4, 3, 4, PixelFormat::Gray8).unwrap_err(),
            ImageError::TooShort {
                needed: 12,
                got: 10
            }
        );
        assert!(matches!(
            ImageView::new(&d, 4, 2, 3, PixelFormat::Gray8),
            Err(ImageError::StrideTooSmall { .. })
        ));
        assert!(ImageView::new(&d, 4, 2, 4, PixelFormat::Gray8).is_ok());
        assert_eq!(
            ImageView::new(&d, 0, 2, 4, PixelFormat::Gray8).unwrap_err(),
            ImageError::Empty
        );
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
