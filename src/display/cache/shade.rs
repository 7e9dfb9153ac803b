//! Shading the frame's samples and recording them in the pixels' history.
//!
//! Owns the per-pixel sample history ([`History`]: samples taken, the frame of the last,
//! the still view's running sums). [`shade`] reads only the samples taken (which stratum
//! is next) and traces; [`History::record`] writes the history and hands the samples that
//! hit a surface on to the insertion as [`Sample`]s.
//!
//! Invariants: pixel k's sample in frame f uses stream k of a seed of f (the same image on
//! any pool); a pixel's samples visit the 4 x 4 strata in the Bayer order; a running sum
//! holds only samples shot from the current camera in the still view it names.

use super::{StillView, NEVER};
use crate::render::full::{FirstHit, FullStats, Shader};
use crate::render::CameraRig;
use crate::sampling::Rng;
use crate::Rgb;
use glam::Vec2;
use rayon::prelude::*;

/// Samples per pixel cycle through this many strata per axis (the final render's default).
const STRATA: u32 = 4;

/// The order a pixel's samples visit the 4 x 4 strata: the Bayer dither order, so that any
/// first k samples spread over the pixel (in row order the first four all sat in the top
/// row, and a light's edge there read as a fully lit pixel).
const BAYER: [u32; 16] = [0, 10, 2, 8, 5, 15, 7, 13, 1, 11, 3, 9, 4, 14, 6, 12];

/// A shaded sample that hit a surface, on its way into the cache.
pub(super) struct Sample {
    pub(super) pix: u32,
    /// Shot from the camera one frame ahead (a predicted hole).
    pub(super) from_next: bool,
    pub(super) color: Rgb,
    pub(super) hit: FirstHit,
}

/// A pixel's running sum of samples since the view last changed.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Accum {
    pub(super) sum: Rgb,
    pub(super) n: u32,
    /// The still view the sum belongs to ([`StillView::stamp`]).
    pub(super) view: u32,
}

/// Per pixel: what its samples so far were.
pub(super) struct History {
    /// Samples taken there so far (picks the next stratum).
    visits: Vec<u32>,
    /// The frame of its last sample, modulo 2^32 ([`NEVER`] if none): 4 bytes, as the
    /// priority and the hole filling read it at every pixel (it counts at the empty ones,
    /// half the image along the Cornell walk; a frame sampled at a tick equal to
    /// [`NEVER`], once in 2^32, reads as never sampled).
    pub(super) sampled_at: Vec<u32>,
    /// The sum and count of the samples shaded there since the view and the snapshot last
    /// changed. A still view shows their mean, which converges to the final render (the
    /// same 4 x 4 strata); any change starts it again (a stale sum is one of another view's
    /// stamp, so a change costs no clearing pass).
    pub(super) accum: Vec<Accum>,
}

impl History {
    /// The history of `n` pixels never sampled.
    pub(super) fn new(n: usize) -> Self {
        History {
            visits: vec![0; n],
            sampled_at: vec![NEVER; n],
            accum: vec![Accum::default(); n],
        }
    }

    /// Samples taken at each pixel so far.
    pub(super) fn visits(&self) -> &[u32] {
        &self.visits
    }

    /// Records the frame's `samples`, one per chosen pixel of `pixels` (with whether it was
    /// shot from the next camera), taken in `frame` in the view `view`; returns those that
    /// hit a surface, in the same order.
    pub(super) fn record(
        &mut self,
        pixels: &[(u32, bool)],
        samples: Vec<(Rgb, Option<FirstHit>)>,
        view: &StillView,
        frame: u64,
    ) -> Vec<Sample> {
        let mut fresh = Vec::with_capacity(samples.len());
        for (&(pix, use_next), (c, hit)) in pixels.iter().zip(samples) {
            self.visits[pix as usize] += 1;
            self.sampled_at[pix as usize] = frame as u32;
            if view.still && !use_next {
                let a = &mut self.accum[pix as usize];
                if a.view != view.stamp {
                    *a = Accum {
                        sum: Rgb::ZERO,
                        n: 0,
                        view: view.stamp,
                    };
                }
                a.sum += c;
                a.n += 1;
            }
            if let Some(hit) = hit {
                fresh.push(Sample {
                    pix,
                    from_next: use_next,
                    color: c,
                    hit,
                });
            }
        }
        fresh
    }
}

/// Shades one sample per chosen pixel of the `width`-wide image, jittered to the pixel's
/// next stratum (from `visits`), on the current pool, from `rig` or, where the pixel says
/// so, `next`; pixel k uses stream k of a seed of `seed` and `frame`.
pub(super) fn shade(
    pixels: &[(u32, bool)],
    visits: &[u32],
    width: u32,
    (seed, frame): (u64, u64),
    (rig, next): (&CameraRig, &CameraRig),
    shader: &Shader,
) -> Vec<(Rgb, Option<FirstHit>)> {
    let w = width;
    pixels
        .par_iter()
        .map(|&(pix, use_next)| {
            let (x, y) = (pix % w, pix / w);
            let mut rng = Rng::new(seed ^ frame.wrapping_mul(0x9e37_79b9_7f4a_7c15), pix as u64);
            let s = BAYER[(visits[pix as usize] % (STRATA * STRATA)) as usize];
            let off = Vec2::new(
                ((s % STRATA) as f32 + 0.5) / STRATA as f32,
                ((s / STRATA) as f32 + 0.5) / STRATA as f32,
            );
            let p = Vec2::new(x as f32, y as f32) + off;
            let cam = if use_next { next } else { rig };
            let mut fs = FullStats::default();
            shader.shade(cam.ray(p), &mut rng, &mut fs)
        })
        .collect()
}
