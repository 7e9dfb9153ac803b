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
        let pixel = |x, y, _: &mut ()| {
            let mut sum = Rgb::ZERO;
            for j in 0..k {
                for i in 0..k {
                    sum += radiance_along(accel, snapshot, rig, super::stratum(x, y, i, j, k));
                }
            }
            sum / (k * k) as f32
        };
        super::par_rows(rig, pixel, |(), ()| ())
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
