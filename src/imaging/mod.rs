//! Float images, their files, the error metrics every comparison in radcast uses, and
//! log-log plots of them ([`plot`]).
//!
//! Images are linear RGB, row 0 at the top. Files are chosen by extension: `.exr` stores the
//! linear floats as they are; `.png` stores `exposure`-scaled values through the sRGB curve,
//! clamped to 8 bits. Invariant: no NaN or infinity is ever written (writers refuse).

pub mod io;
mod metrics;
pub mod plot;

pub use io::{
    check_output_path, encode_srgb8, read_image, to_rgb8, write_atomic, write_image, write_png8,
    ImageError,
};
pub use metrics::{check_reference, compare, compare_where, Comparison};

use crate::Rgb;

/// A linear RGB float image.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major pixels, row 0 at the top; `width * height` of them.
    pub pixels: Vec<Rgb>,
}

impl Image {
    /// A black image.
    pub fn new(width: u32, height: u32) -> Self {
        Image {
            width,
            height,
            pixels: vec![Rgb::ZERO; width as usize * height as usize],
        }
    }

    /// An image from its rows, top first, each `width` pixels long (renderers produce rows in
    /// parallel).
    pub fn from_rows(width: u32, rows: Vec<Vec<Rgb>>) -> Self {
        debug_assert!(rows.iter().all(|r| r.len() == width as usize));
        Image {
            width,
            height: rows.len() as u32,
            pixels: rows.concat(),
        }
    }

    /// The pixel at column `x`, row `y`.
    #[inline]
    pub fn get(&self, x: u32, y: u32) -> Rgb {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// Sets the pixel at column `x`, row `y`.
    #[inline]
    pub fn set(&mut self, x: u32, y: u32, c: Rgb) {
        self.pixels[y as usize * self.width as usize + x as usize] = c;
    }

    /// True when every channel of every pixel is finite.
    pub fn is_finite(&self) -> bool {
        self.pixels.iter().all(|p| p.is_finite())
    }

    /// Mean of all pixels.
    pub fn mean(&self) -> Rgb {
        let sum = self
            .pixels
            .iter()
            .fold(glam::DVec3::ZERO, |s, p| s + p.as_dvec3());
        (sum / self.pixels.len().max(1) as f64).as_vec3()
    }
}

/// sRGB transfer curve (linear -> encoded), for one channel in `[0, 1]`.
#[inline]
pub fn srgb_encode(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// Inverse sRGB transfer curve (encoded -> linear).
#[inline]
pub fn srgb_decode(x: f32) -> f32 {
    if x <= 0.040_45 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}
