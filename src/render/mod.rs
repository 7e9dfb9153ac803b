//! Image synthesis: the camera, the reference path tracer, the light tracer, the composite
//! reference, the flat radiosity render and the final render.
//!
//! The reference path tracer is the project's ground truth for whole images; the light
//! tracer ([`lighttrace`]) is the ground truth of flat renders (diffuse reflection at the
//! first hit, caustics included, which a path tracer finds only by chance).

mod camera;
pub mod composite;
pub mod flat;
pub mod full;
pub mod lighttrace;
pub mod reference;

pub use camera::CameraRig;

use crate::accel::Accel;
use crate::imaging::Image;
use crate::scene::Scene;
use crate::Rgb;
use glam::Vec2;
use rayon::prelude::*;

/// The one signature of every whole-image renderer: a scene, its accelerator and a camera rig
/// in; an image and what the renderer counted out. The implementing value holds the
/// renderer's settings (and, for the renderers of a radiosity solution, the snapshot shown):
/// [`reference::ReferenceParams`], [`lighttrace::LightTraceParams`],
/// [`composite::Composite`], [`flat::Flat`] and [`full::Final`]. Every renderer runs its rows
/// on the current rayon pool and, for fixed settings, gives the same image whatever the
/// pool's size.
pub trait Renderer {
    /// What the renderer counts while it works.
    type Stats;

    /// Renders `scene` (whose accelerator is `accel`) seen through `rig`.
    fn render(&self, scene: &Scene, accel: &Accel, rig: &CameraRig) -> (Image, Self::Stats);
}

/// Renders every pixel of `rig` with `pixel` (given `x`, `y` and the row's counts), in
/// parallel over rows on the current rayon pool; the rows' counts are summed with `add` in
/// row order, so that the result does not depend on the pool.
fn par_rows<S: Default + Send>(
    rig: &CameraRig,
    pixel: impl Fn(u32, u32, &mut S) -> Rgb + Sync,
    add: impl Fn(S, S) -> S,
) -> (Image, S) {
    let rows: Vec<(Vec<Rgb>, S)> = (0..rig.height)
        .into_par_iter()
        .map(|y| {
            let mut st = S::default();
            let row = (0..rig.width).map(|x| pixel(x, y, &mut st)).collect();
            (row, st)
        })
        .collect();
    let mut stats = S::default();
    let mut out = Vec::with_capacity(rows.len());
    for (row, st) in rows {
        out.push(row);
        stats = add(stats, st);
    }
    (Image::from_rows(rig.width, out), stats)
}

/// The centre of stratum `(i, j)` of `k x k` in pixel `(x, y)`, in image coordinates: the
/// deterministic eye-ray positions of the stratified renderers. Called per eye ray from
/// the renderers' own modules: inline, so that it costs what the expression it replaced did.
#[inline]
fn stratum(x: u32, y: u32, i: u32, j: u32, k: u32) -> Vec2 {
    Vec2::new(
        x as f32 + (i as f32 + 0.5) / k as f32,
        y as f32 + (j as f32 + 0.5) / k as f32,
    )
}
