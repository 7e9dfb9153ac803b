//! The reference path tracer: unbiased ground truth for every whole-image comparison.
//!
//! Unidirectional path tracing with next-event estimation over the area lights and
//! multiple-importance sampling (power heuristic) between light sampling and BSDF sampling,
//! Russian roulette after a few bounces, and every material lobe. Caustics seen through a
//! diffuse surface (L S+ D E paths) are found only by BSDF sampling and converge slowly; that
//! is expected and is the reason the radiosity-plus-particles method exists.
//!
//! Determinism: pixel `i` draws all its samples from stream `i` of the seed, so an image
//! depends on the seed and the sample count only, never on the thread count or schedule.

use crate::accel::Accel;
use crate::geometry::{offset_origin, Ray};
use crate::imaging::Image;
use crate::lights::Lights;
use crate::material::TransportMode;
use crate::render::{CameraRig, Renderer};
use crate::sampling::{power_heuristic, Rng};
use crate::scene::Scene;
use crate::Rgb;
use glam::Vec2;
use serde::Serialize;

/// Settings of a reference render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceParams {
    /// Samples (paths) per pixel, >= 1.
    pub spp: u32,
    /// Seed of all random choices.
    pub seed: u64,
    /// Hard cap on path length (bounces). Russian roulette ends paths long before it in
    /// ordinary scenes; the cap only guards lossless closed scenes.
    pub max_depth: u32,
    /// Bounces before Russian roulette starts.
    pub rr_depth: u32,
}

impl Default for ReferenceParams {
    fn default() -> Self {
        ReferenceParams {
            spp: 64,
            seed: 0,
            max_depth: 1000,
            rr_depth: 4,
        }
    }
}

/// Counters of a reference render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ReferenceStats {
    /// Paths traced (pixels x spp).
    pub paths: u64,
    /// Closest-hit rays cast (camera and bounce rays).
    pub rays: u64,
    /// Shadow (occlusion) rays cast.
    pub shadow_rays: u64,
    /// Path samples dropped because they were not finite (should stay 0).
    pub dropped_samples: u64,
}

impl ReferenceStats {
    fn add(self, o: Self) -> Self {
        ReferenceStats {
            paths: self.paths + o.paths,
            rays: self.rays + o.rays,
            shadow_rays: self.shadow_rays + o.shadow_rays,
            dropped_samples: self.dropped_samples + o.dropped_samples,
        }
    }
}

/// Everything a path needs, shared read-only by all threads.
pub struct Tracer<'a> {
    scene: &'a Scene,
    accel: &'a Accel,
    lights: Lights,
    params: ReferenceParams,
}

impl<'a> Tracer<'a> {
    /// A tracer over a scene and its accelerator.
    pub fn new(scene: &'a Scene, accel: &'a Accel, params: ReferenceParams) -> Self {
        Tracer {
            scene,
            accel,
            lights: Lights::new(scene),
            params,
        }
    }

    /// Radiance arriving at the ray's origin along `-ray.dir`. Counts rays into `stats`.
    pub fn radiance(&self, mut ray: Ray, rng: &mut Rng, stats: &mut ReferenceStats) -> Rgb {
        let mut l = Rgb::ZERO;
        let mut beta = Rgb::ONE;
        // Whether the previous bounce was a delta lobe (or the camera), and its pdf, so
        // that emission found by BSDF sampling is weighted against light sampling.
        let mut prev_delta = true;
        let mut prev_pdf = 0.0f32;
        for depth in 0..self.params.max_depth {
            stats.rays += 1;
            let Some(sh) = self.accel.intersect(&ray, f32::INFINITY) else {
                break;
            };
            let hit = sh.hit;
            let mat = self.scene.material_of(sh.object);
            let wo = -ray.dir;
            let n = hit.normal;

            let le = mat.emitted(n, wo);
            if le != Rgb::ZERO {
                let w = if prev_delta {
                    1.0
                } else {
                    // The solid-angle density light sampling would have had for this point.
                    let cos_l = n.dot(wo).abs();
                    let light_pdf =
                        self.lights.pdf_area(self.scene, sh.object) * hit.t * hit.t / cos_l;
                    power_heuristic(prev_pdf, light_pdf)
                };
                l += beta * le * w;
            }

            let scatters = mat.diffuse.max_element() > 0.0
                || mat.specular.max_element() > 0.0
                || mat.transmission.max_element() > 0.0;
            if !scatters {
                break;
            }

            // Next-event estimation, for materials with any non-delta lobe.
            if !self.lights.is_empty() && !mat.is_delta_only() {
                let ls = self
                    .lights
                    .sample(self.scene, rng.next_f32(), rng.next_vec2());
                let y = ls.point;
                let d = y.point - hit.point;
                let dist2 = d.length_squared();
                if dist2 > 0.0 {
                    let wi = d / dist2.sqrt();
                    let le = self.scene.material_of(ls.object).emitted(y.normal, -wi);
                    let cos_l = y.normal.dot(wi).abs();
                    if le != Rgb::ZERO && cos_l > 0.0 {
                        let (f, bsdf_pdf) = mat.eval_and_pdf(n, wo, wi, TransportMode::Radiance);
                        if f != Rgb::ZERO {
                            stats.shadow_rays += 1;
                            let blocked = self
                                .accel
                                .occluded(hit.point, hit.error, n, y.point, y.error, y.normal);
                            if !blocked {
                                let light_pdf = ls.pdf_area * dist2 / cos_l;
                                let w = power_heuristic(light_pdf, bsdf_pdf);
                                l += beta * f * le * (n.dot(wi).abs() * w / light_pdf);
                            }
                        }
                    }
                }
            }

            let Some(s) = mat.sample(
                n,
                wo,
                rng.next_f32(),
                rng.next_vec2(),
                TransportMode::Radiance,
            ) else {
                break;
            };
            beta *= s.weight;
            prev_delta = s.delta;
            prev_pdf = s.pdf;
            if depth + 1 >= self.params.rr_depth {
                let q = beta.max_element().min(0.95);
                if q <= 0.0 || rng.next_f32() >= q {
                    break;
                }
                beta /= q;
            }
            ray = Ray::new(offset_origin(hit.point, hit.error, n, s.wi), s.wi);
        }
        l
    }

    /// Renders one pixel with all its samples.
    pub fn pixel(&self, rig: &CameraRig, x: u32, y: u32, stats: &mut ReferenceStats) -> Rgb {
        let index = y as u64 * rig.width as u64 + x as u64;
        let mut rng = Rng::new(self.params.seed, index);
        let mut sum = Rgb::ZERO;
        for _ in 0..self.params.spp {
            let p = Vec2::new(x as f32, y as f32) + rng.next_vec2();
            let c = self.radiance(rig.ray(p), &mut rng, stats);
            stats.paths += 1;
            if c.is_finite() {
                sum += c;
            } else {
                stats.dropped_samples += 1;
            }
        }
        sum / self.params.spp as f32
    }

    /// Renders the whole image in parallel (rows on the current rayon pool).
    pub fn render(&self, rig: &CameraRig) -> (Image, ReferenceStats) {
        super::par_rows(
            rig,
            |x, y, st| self.pixel(rig, x, y, st),
            ReferenceStats::add,
        )
    }
}

/// The reference path tracer as a renderer: `scene` seen through `rig`.
impl Renderer for ReferenceParams {
    type Stats = ReferenceStats;

    fn render(&self, scene: &Scene, accel: &Accel, rig: &CameraRig) -> (Image, ReferenceStats) {
        Tracer::new(scene, accel, *self).render(rig)
    }
}
