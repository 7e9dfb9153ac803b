//! The ground truth of a flat render: a light tracer.
//!
//! A flat render shows, at the first surface an eye ray meets, that surface's emission and
//! its diffuse reflection of all the light arriving there (caustics included), and nothing
//! of its specular lobes. This module computes exactly that image without discretisation:
//! photons leave the lights, scatter by the full BSDF, and at every hit on a surface with a
//! diffuse lobe are connected to the eye (a shadow ray) and splatted into the pixel they
//! project to; directly seen emission comes from stratified eye rays. Caustics from small
//! lights, which a path tracer finds only by chance, converge like any other light here.
//!
//! Pixel value of a splat, for a pinhole camera whose image plane at distance 1 has pixels
//! of area `a_p`: `phi (rho / pi) |cos_x| / (d^2 a_p cos^3 theta)`, with `d` the distance to
//! the eye and `theta` the angle off the view axis (the pixel's solid angle is
//! `a_p cos^3 theta`). Photon batches have their own random streams and images, summed in
//! order, so the image does not depend on the thread count.

use super::{CameraRig, Renderer};
use crate::accel::Accel;
use crate::geometry::{offset_origin, Ray};
use crate::imaging::Image;
use crate::lights::Lights;
use crate::material::TransportMode;
use crate::sampling::{cosine_hemisphere, frame, Rng};
use crate::scene::Scene;
use crate::Rgb;
use glam::Vec3;
use rayon::prelude::*;
use serde::Serialize;
use std::f32::consts::PI;

/// Settings of a light-traced flat reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightTraceParams {
    /// Photons emitted in all.
    pub photons: u64,
    /// Eye rays per pixel along each axis for directly seen emission.
    pub strata: u32,
    /// Seed of all random choices.
    pub seed: u64,
    /// Hard cap on bounces.
    pub max_depth: u32,
    /// Bounces before Russian roulette.
    pub rr_depth: u32,
}

impl Default for LightTraceParams {
    fn default() -> Self {
        LightTraceParams {
            photons: 10_000_000,
            strata: 4,
            seed: 0,
            max_depth: 1000,
            rr_depth: 4,
        }
    }
}

/// Counters of a light-traced render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LightTraceStats {
    /// Photons emitted.
    pub photons: u64,
    /// Closest-hit rays (photon bounces and eye rays).
    pub rays: u64,
    /// Shadow rays towards the eye.
    pub shadow_rays: u64,
    /// Splats that landed in the image.
    pub splats: u64,
    /// Splats dropped because they were not finite (should stay 0).
    pub dropped: u64,
}

impl LightTraceStats {
    fn add(self, o: Self) -> Self {
        LightTraceStats {
            photons: self.photons + o.photons,
            rays: self.rays + o.rays,
            shadow_rays: self.shadow_rays + o.shadow_rays,
            splats: self.splats + o.splats,
            dropped: self.dropped + o.dropped,
        }
    }
}

/// Photons per batch (one random stream and one image each).
const BATCH: u64 = 1 << 16;

/// The light tracer is a renderer of its own: the flat ground truth of `scene` seen by `rig`.
impl Renderer for LightTraceParams {
    type Stats = LightTraceStats;

    fn render(&self, scene: &Scene, accel: &Accel, rig: &CameraRig) -> (Image, LightTraceStats) {
        let params = *self;
        let (w, h) = (rig.width as usize, rig.height as usize);
        let lights = Lights::new(scene);
        let batches = params.photons.div_ceil(BATCH);
        let aspect = rig.width as f32 / rig.height as f32;
        let a_p =
            4.0 * rig.tan_half * rig.tan_half * aspect / (rig.width as f32 * rig.height as f32);
        let inv_n = 1.0 / params.photons.max(1) as f32;
        let tracer = PhotonTracer {
            scene,
            accel,
            rig,
            lights: &lights,
            params,
            a_p,
            inv_n,
        };
        let parts: Vec<(Vec<Rgb>, LightTraceStats)> = (0..batches)
            .into_par_iter()
            .map(|b| {
                let mut img = vec![Rgb::ZERO; w * h];
                let mut st = LightTraceStats::default();
                if !lights.is_empty() {
                    let n = BATCH.min(params.photons - b * BATCH);
                    let mut rng = Rng::new(params.seed, b);
                    for _ in 0..n {
                        tracer.photon(&mut rng, &mut img, &mut st);
                    }
                }
                (img, st)
            })
            .collect();
        let mut img = vec![Rgb::ZERO; w * h];
        let mut stats = LightTraceStats::default();
        for (part, st) in parts {
            for (a, b) in img.iter_mut().zip(&part) {
                *a += *b;
            }
            stats = stats.add(st);
        }
        // Directly seen emission.
        let rows: Vec<(Vec<Rgb>, u64)> = (0..rig.height)
            .into_par_iter()
            .map(|y| {
                let mut rays = 0u64;
                let k = params.strata.max(1);
                let row = (0..rig.width)
                    .map(|x| {
                        let mut sum = Rgb::ZERO;
                        for j in 0..k {
                            for i in 0..k {
                                let p = super::stratum(x, y, i, j, k);
                                let ray = rig.ray(p);
                                rays += 1;
                                if let Some(hit) = accel.intersect(&ray, f32::INFINITY) {
                                    let m = scene.material_of(hit.object);
                                    sum += m.emitted(hit.hit.normal, -ray.dir);
                                }
                            }
                        }
                        sum / (k * k) as f32
                    })
                    .collect();
                (row, rays)
            })
            .collect();
        for (y, (row, rays)) in rows.into_iter().enumerate() {
            stats.rays += rays;
            for (x, c) in row.into_iter().enumerate() {
                img[y * w + x] += c;
            }
        }
        let mut image = Image::new(rig.width, rig.height);
        for y in 0..rig.height {
            for x in 0..rig.width {
                image.set(x, y, img[y as usize * w + x as usize]);
            }
        }
        (image, stats)
    }
}

struct PhotonTracer<'a> {
    scene: &'a Scene,
    accel: &'a Accel,
    rig: &'a CameraRig,
    lights: &'a Lights,
    params: LightTraceParams,
    a_p: f32,
    inv_n: f32,
}

impl PhotonTracer<'_> {
    /// Emits one photon and follows it, splatting at every diffuse hit.
    fn photon(&self, rng: &mut Rng, img: &mut [Rgb], st: &mut LightTraceStats) {
        st.photons += 1;
        let ls = self
            .lights
            .sample(self.scene, rng.next_f32(), rng.next_vec2());
        let m = self.scene.material_of(ls.object);
        let sp = ls.point;
        // The emitting side: the front, or either with probability 1/2 when two-sided.
        let (side_n, side_w) = if m.two_sided_emission && rng.next_f32() < 0.5 {
            (-sp.normal, 2.0)
        } else if m.two_sided_emission {
            (sp.normal, 2.0)
        } else {
            (sp.normal, 1.0)
        };
        let l = cosine_hemisphere(rng.next_vec2());
        let (t, b) = frame(side_n);
        let dir = t * l.x + b * l.y + side_n * l.z;
        // Le cos / (pdf_area * cos / pi) per photon.
        let mut power = m.emitted(side_n, dir) * (PI * side_w / ls.pdf_area) * self.inv_n;
        if !power.is_finite() || power.max_element() <= 0.0 {
            return;
        }
        let start = power.max_element();
        let mut ray = Ray::new(offset_origin(sp.point, sp.error, sp.normal, dir), dir);
        for depth in 0..self.params.max_depth {
            st.rays += 1;
            let Some(hit) = self.accel.intersect(&ray, f32::INFINITY) else {
                return;
            };
            let h = hit.hit;
            let mat = self.scene.material_of(hit.object);
            let wo = -ray.dir;
            if mat.diffuse.max_element() > 0.0 {
                self.splat(h.point, h.error, h.normal, wo, power * mat.diffuse, img, st);
            }
            let Some(s) = mat.sample(
                h.normal,
                wo,
                rng.next_f32(),
                rng.next_vec2(),
                TransportMode::Importance,
            ) else {
                return;
            };
            power *= s.weight;
            if depth + 1 >= self.params.rr_depth {
                let q = (power.max_element() / start).min(0.95);
                if q.is_nan() || q <= 0.0 || rng.next_f32() >= q {
                    return;
                }
                power /= q;
            }
            ray = Ray::new(offset_origin(h.point, h.error, h.normal, s.wi), s.wi);
        }
    }

    /// Adds the diffuse reflection (`rho * power`, reflected with `1/pi`) at `x`, reached
    /// travelling against `wo`, to the pixel the eye sees `x` in.
    #[allow(clippy::too_many_arguments)]
    fn splat(
        &self,
        x: Vec3,
        err: f32,
        n: Vec3,
        wo: Vec3,
        reflected: Rgb,
        img: &mut [Rgb],
        st: &mut LightTraceStats,
    ) {
        let Some((p, z)) = self.rig.project(x) else {
            return;
        };
        if p.x < 0.0 || p.y < 0.0 || p.x >= self.rig.width as f32 || p.y >= self.rig.height as f32 {
            return;
        }
        let to_eye = self.rig.eye - x;
        let d2 = to_eye.length_squared();
        let d = d2.sqrt();
        let we = to_eye / d;
        // Diffuse reflection stays on the side the photon arrived at.
        let (cos_x, cos_in) = (n.dot(we), n.dot(wo));
        if cos_x * cos_in <= 0.0 {
            return;
        }
        st.shadow_rays += 1;
        let origin = offset_origin(x, err, n, we);
        let dist = (self.rig.eye - origin).length();
        if self.accel.occluded_ray(&Ray::new(origin, we), dist) {
            return;
        }
        let cos_c = z / d;
        let v = reflected * (cos_x.abs() / (PI * d2 * self.a_p * cos_c * cos_c * cos_c));
        if !v.is_finite() {
            st.dropped += 1;
            return;
        }
        let (px, py) = (p.x as usize, p.y as usize);
        img[py * self.rig.width as usize + px] += v;
        st.splats += 1;
    }
}
