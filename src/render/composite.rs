//! The composite reference of scenes with caustics: the path tracer everywhere, the light
//! tracer where the eye first meets a purely diffuse surface.
//!
//! A path tracer finds caustics on diffuse surfaces (L S+ D E paths) only by chance, and the
//! light tracer sees nothing through a specular surface; each is converged where the other is
//! not, so the composite takes each where it converges. Which pixels are diffuse is decided by
//! the centre ray of the pixel ([`diffuse_pixels`]); error metrics restricted to those pixels
//! use the same mask.

use super::lighttrace::{LightTraceParams, LightTraceStats};
use super::reference::{ReferenceParams, ReferenceStats};
use super::{CameraRig, Renderer};
use crate::accel::Accel;
use crate::imaging::Image;
use crate::scene::Scene;
use serde::Serialize;

/// The composite reference's settings: the path tracer's and the light tracer's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Composite {
    /// The path tracer, for the pixels that see a non-diffuse surface first (or nothing).
    pub path: ReferenceParams,
    /// The light tracer, for the pixels that see a purely diffuse surface first.
    pub light: LightTraceParams,
}

/// What the two renderers of a composite counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct CompositeStats {
    /// The path tracer's counts (over every pixel: it renders the whole image).
    pub path: ReferenceStats,
    /// The light tracer's counts.
    pub light: LightTraceStats,
}

impl Renderer for Composite {
    type Stats = CompositeStats;

    fn render(&self, scene: &Scene, accel: &Accel, rig: &CameraRig) -> (Image, CompositeStats) {
        let (mut img, path) = self.path.render(scene, accel, rig);
        let (flat, light) = self.light.render(scene, accel, rig);
        let diffuse = diffuse_pixels(scene, accel, rig);
        for (i, px) in img.pixels.iter_mut().enumerate() {
            if diffuse[i] {
                *px = flat.pixels[i];
            }
        }
        (img, CompositeStats { path, light })
    }
}

/// Per pixel (row-major): the centre ray's first hit is a purely diffuse surface.
pub fn diffuse_pixels(scene: &Scene, accel: &Accel, rig: &CameraRig) -> Vec<bool> {
    (0..rig.height)
        .flat_map(|y| (0..rig.width).map(move |x| (x, y)))
        .map(|(x, y)| {
            let ray = rig.ray(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            accel
                .intersect(&ray, f32::INFINITY)
                .is_some_and(|h| !scene.material_of(h.object).is_non_diffuse())
        })
        .collect()
}
