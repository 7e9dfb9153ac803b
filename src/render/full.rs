//! The final render (the paper's §4): reconstructed radiosity plus ray-traced specular paths.
//!
//! An eye ray that meets a surface reads the snapshot's smooth (reconstructed) radiance
//! there: emission plus diffuse reflection. Where the surface has specular, glossy or
//! transmissive lobes the ray also follows them, which completes the `(L|D) S+ E` paths the
//! radiosity cannot show: perfect mirrors and smooth glass deterministically (both Fresnel
//! branches) up to [`FullParams::max_depth`] bounces, glossy lobes with a few samples (one
//! after the first bounce), until the path reaches a diffuse surface (reconstructed
//! radiosity) or a light. Only pixels whose rays meet a non-diffuse surface cast more than
//! their eye rays; the statistics count them.
//!
//! Pixel `i` draws its glossy samples from stream `i`: the image does not depend on the
//! thread count.

use super::{CameraRig, Renderer};
use crate::accel::{Accel, SceneHit};
use crate::geometry::{offset_origin, Ray};
use crate::imaging::Image;
use crate::material::{fresnel_dielectric, reflect, refract, Material, TransportMode};
use crate::radiosity::Snapshot;
use crate::sampling::Rng;
use crate::scene::{ObjectId, Scene};
use crate::Rgb;
use glam::{Vec2, Vec3};
use serde::Serialize;

/// Settings of the final render.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FullParams {
    /// Eye rays per pixel along each axis (`k x k`, cell centres).
    pub strata: u32,
    /// Most specular bounces along a path.
    pub max_depth: u32,
    /// Samples of a glossy lobe at the first bounce (one at later bounces).
    pub glossy_samples: u32,
    /// Branches whose throughput falls below this are dropped.
    pub min_throughput: f32,
    /// Seed of the glossy samples.
    pub seed: u64,
}

impl Default for FullParams {
    fn default() -> Self {
        FullParams {
            strata: 4,
            max_depth: 8,
            glossy_samples: 4,
            min_throughput: 1e-3,
            seed: 0,
        }
    }
}

/// Counters of a final render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct FullStats {
    /// Pixels.
    pub pixels: u64,
    /// Pixels that cast rays beyond their eye rays (some eye ray met a non-diffuse surface).
    pub pixels_traced: u64,
    /// Eye rays.
    pub eye_rays: u64,
    /// Rays along specular paths.
    pub secondary_rays: u64,
    /// Non-finite samples dropped (should stay 0).
    pub dropped: u64,
}

impl FullStats {
    fn add(self, o: Self) -> Self {
        FullStats {
            pixels: self.pixels + o.pixels,
            pixels_traced: self.pixels_traced + o.pixels_traced,
            eye_rays: self.eye_rays + o.eye_rays,
            secondary_rays: self.secondary_rays + o.secondary_rays,
            dropped: self.dropped + o.dropped,
        }
    }

    /// The fraction of pixels that needed rays beyond their eye rays.
    pub fn fraction_traced(&self) -> f64 {
        if self.pixels == 0 {
            0.0
        } else {
            self.pixels_traced as f64 / self.pixels as f64
        }
    }
}

/// The final render of a radiosity snapshot: the snapshot's radiosity at diffuse hits, eye
/// paths through the specular ones.
#[derive(Clone, Copy, Debug)]
pub struct Final<'a> {
    /// The solution shown.
    pub snapshot: &'a Snapshot,
    /// The renderer's settings.
    pub params: FullParams,
}

impl Renderer for Final<'_> {
    type Stats = FullStats;

    fn render(&self, scene: &Scene, accel: &Accel, rig: &CameraRig) -> (Image, FullStats) {
        let (snapshot, params) = (self.snapshot, self.params);
        let tracer = PathTracer {
            scene,
            accel,
            snapshot,
            params,
        };
        super::par_rows(rig, |x, y, st| tracer.pixel(rig, x, y, st), FullStats::add)
    }
}

/// The first surface an eye ray met, as the render cache keeps it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FirstHit {
    /// Position.
    pub point: Vec3,
    /// Object.
    pub object: ObjectId,
    /// Surface parameters.
    pub uv: Vec2,
    /// Side seen (0 front, 1 back).
    pub side: u8,
    /// The colour depends on the view (the surface has specular, glossy or transmissive
    /// lobes): a new snapshot or a camera move needs a new ray, not a lookup.
    pub view_dependent: bool,
}

/// Shades single eye rays as the final render does, for callers that keep the result (the
/// render cache).
pub struct Shader<'a> {
    tracer: PathTracer<'a>,
}

impl<'a> Shader<'a> {
    /// A shader of `snapshot` over `scene`.
    pub fn new(
        scene: &'a Scene,
        accel: &'a Accel,
        snapshot: &'a Snapshot,
        params: FullParams,
    ) -> Self {
        Shader {
            tracer: PathTracer {
                scene,
                accel,
                snapshot,
                params,
            },
        }
    }

    /// The radiance along `ray` and the first surface it met (`None`: it left the scene).
    pub fn shade(&self, ray: Ray, rng: &mut Rng, st: &mut FullStats) -> (Rgb, Option<FirstHit>) {
        let t = &self.tracer;
        st.eye_rays += 1;
        let Some(hit) = t.accel.intersect(&ray, f32::INFINITY) else {
            return (Rgb::ZERO, None);
        };
        let c = t.shade_hit(&ray, &hit, 0, Rgb::ONE, rng, st);
        let c = if c.is_finite() {
            c
        } else {
            st.dropped += 1;
            Rgb::ZERO
        };
        let first = FirstHit {
            point: hit.hit.point,
            object: hit.object,
            uv: hit.hit.uv,
            side: (hit.hit.normal.dot(ray.dir) > 0.0) as u8,
            view_dependent: t.scene.material_of(hit.object).is_non_diffuse(),
        };
        (c, Some(first))
    }
}

struct PathTracer<'a> {
    scene: &'a Scene,
    accel: &'a Accel,
    snapshot: &'a Snapshot,
    params: FullParams,
}

impl PathTracer<'_> {
    fn pixel(&self, rig: &CameraRig, x: u32, y: u32, st: &mut FullStats) -> Rgb {
        let k = self.params.strata.max(1);
        let index = y as u64 * rig.width as u64 + x as u64;
        let mut rng = Rng::new(self.params.seed, index);
        let before = st.secondary_rays;
        let mut sum = Rgb::ZERO;
        for j in 0..k {
            for i in 0..k {
                let p = super::stratum(x, y, i, j, k);
                st.eye_rays += 1;
                let c = self.radiance(rig.ray(p), 0, Rgb::ONE, &mut rng, st);
                if c.is_finite() {
                    sum += c;
                } else {
                    st.dropped += 1;
                }
            }
        }
        st.pixels += 1;
        if st.secondary_rays > before {
            st.pixels_traced += 1;
        }
        sum / (k * k) as f32
    }

    /// Radiance arriving along `ray`; `depth` specular bounces so far, `thr` the path's
    /// throughput (to drop faint branches).
    fn radiance(&self, ray: Ray, depth: u32, thr: Rgb, rng: &mut Rng, st: &mut FullStats) -> Rgb {
        match self.accel.intersect(&ray, f32::INFINITY) {
            Some(hit) => self.shade_hit(&ray, &hit, depth, thr, rng, st),
            None => Rgb::ZERO,
        }
    }

    /// Radiance leaving `hit` back along `ray`.
    fn shade_hit(
        &self,
        ray: &Ray,
        hit: &SceneHit,
        depth: u32,
        thr: Rgb,
        rng: &mut Rng,
        st: &mut FullStats,
    ) -> Rgb {
        let h = hit.hit;
        let wo = -ray.dir;
        let side = (h.normal.dot(wo) < 0.0) as usize;
        let mat = self.scene.material_of(hit.object);
        // Emission and diffuse reflection: the radiosity solution's radiance.
        let mut l = self.snapshot.smooth_radiance(hit.object, side, h.uv);
        if !l.is_finite() {
            l = Rgb::ZERO;
        }
        if !mat.is_non_diffuse() || depth >= self.params.max_depth {
            return l;
        }
        let follow = |wi: Vec3, w: Rgb, rng: &mut Rng, st: &mut FullStats| -> Rgb {
            let t = thr * w;
            if t.max_element() < self.params.min_throughput || !w.is_finite() {
                return Rgb::ZERO;
            }
            st.secondary_rays += 1;
            let next = Ray::new(offset_origin(h.point, h.error, h.normal, wi), wi);
            w * self.radiance(next, depth + 1, t, rng, st)
        };
        let (branches, n) = delta_branches(mat, h.normal, wo);
        for &(wi, w) in &branches[..n] {
            l += follow(wi, w, rng, st);
        }
        if !mat.is_delta_only() && has_rough_lobe(mat) {
            let n = if depth == 0 {
                self.params.glossy_samples.max(1)
            } else {
                1
            };
            let mut acc = Rgb::ZERO;
            for _ in 0..n {
                let Some(s) = mat.sample_non_diffuse(
                    h.normal,
                    wo,
                    rng.next_f32(),
                    rng.next_vec2(),
                    TransportMode::Radiance,
                ) else {
                    continue;
                };
                // Delta lobes are enumerated above; their samples count zero here.
                if !s.delta {
                    acc += follow(s.wi, s.weight, rng, st);
                }
            }
            l += acc / n as f32;
        }
        l
    }
}

/// True when the material has a non-diffuse lobe that is not a delta.
fn has_rough_lobe(m: &Material) -> bool {
    (m.specular.max_element() > 0.0 && !m.specular_is_delta())
        || (m.transmission.max_element() > 0.0 && !m.transmission_is_delta())
}

/// The delta branches of a material at a hit seen from `wo`: the perfect mirror, and smooth
/// glass's reflection and refraction, each with its weight (radiance transport: refraction
/// carries `(eta_o / eta_i)^2`). At most three, returned in a fixed array with their count
/// (this runs for every specular hit of every eye path: no allocation).
fn delta_branches(m: &Material, n: Vec3, wo: Vec3) -> ([(Vec3, Rgb); 3], usize) {
    let mut out = [(Vec3::ZERO, Rgb::ZERO); 3];
    let mut k = 0;
    let mut push = |wi: Vec3, w: Rgb| {
        out[k] = (wi, w);
        k += 1;
    };
    if m.specular.max_element() > 0.0 && m.specular_is_delta() {
        push(reflect(wo, n), m.specular);
    }
    if m.transmission.max_element() > 0.0 && m.transmission_is_delta() {
        let cos_o = n.dot(wo);
        let f = fresnel_dielectric(cos_o, m.ior);
        if f > 0.0 {
            push(reflect(wo, n), m.transmission * f);
        }
        if f < 1.0 {
            if let Some(wt) = refract(wo, n, m.ior) {
                // wo outside (cos_o > 0): from ior 1 into ior; inside: the reverse.
                let scale = if cos_o > 0.0 {
                    1.0 / (m.ior * m.ior)
                } else {
                    m.ior * m.ior
                };
                push(wt, m.transmission * ((1.0 - f) * scale));
            }
        }
    }
    (out, k)
}
