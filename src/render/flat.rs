//! The flat render: eye rays look the radiance up in a radiosity snapshot.
//!
//! The first image of the solver, for checking it by eye and by number: every pixel shows
//! the constant radiance of the leaf element its eye rays meet, on the side they meet. Purely
//! non-diffuse surfaces have no radiosity of their own and come out black (only emission);
//! the final render (specular paths) is a separate renderer.

use super::{CameraRig, Renderer};
use crate::accel::Accel;
use crate::imaging::Image;
use crate::radiosity::Snapshot;
use crate::scene::Scene;
use crate::Rgb;
use glam::Vec2;
use rayon::prelude::*;

/// The flat render of `snapshot`, with `strata x strata` stratified eye rays per pixel (box
/// filter), in parallel over rows. Deterministic: the strata are cell centres.
#[derive(Clone, Copy, Debug)]
pub struct Flat<'a> {
    /// The solution shown.
    pub snapshot: &'a Snapshot,
    /// Eye rays per pixel on a side (at least 1).
    pub strata: u32,
}

impl Renderer for Flat<'_> {
    /// The flat render counts nothing.
    type Stats = ();

    fn render(&self, _scene: &Scene, accel: &Accel, rig: &CameraRig) -> (Image, ()) {
        let (snapshot, strata) = (self.snapshot, self.strata);
        let k = strata.max(1);
        let rows: Vec<Vec<Rgb>> = (0..rig.height)
            .into_par_iter()
            .map(|y| {
                (0..rig.width)
                    .map(|x| {
                        let mut sum = Rgb::ZERO;
                        for j in 0..k {
                            for i in 0..k {
                                let off = Vec2::new(
                                    (i as f32 + 0.5) / k as f32,
                                    (j as f32 + 0.5) / k as f32,
                                );
                                sum += radiance_along(
                                    accel,
                                    snapshot,
                                    rig,
                                    Vec2::new(x as f32, y as f32) + off,
                                );
                            }
                        }
                        sum / (k * k) as f32
                    })
                    .collect()
            })
            .collect();
        (Image::from_rows(rig.width, rows), ())
    }
}

/// The snapshot's radiance seen along the eye ray through image point `p`; black when the
/// ray leaves the scene. Never NaN: a non-finite lookup counts as black.
pub fn radiance_along(accel: &Accel, snapshot: &Snapshot, rig: &CameraRig, p: Vec2) -> Rgb {
    let ray = rig.ray(p);
    let Some(h) = accel.intersect(&ray, f32::INFINITY) else {
        return Rgb::ZERO;
    };
    let side = if h.hit.normal.dot(ray.dir) < 0.0 {
        0
    } else {
        1
    };
    let l = snapshot.radiance(h.object, side, h.hit.uv);
    if l.is_finite() {
        l
    } else {
        Rgb::ZERO
    }
}
