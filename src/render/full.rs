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
use crate::lights::Lights;
use crate::material::{fresnel_dielectric, reflect, refract, Material, TransportMode};
use crate::radiosity::Snapshot;
use crate::sampling::{power_heuristic, Rng};
use crate::scene::{ObjectId, Scene};
use crate::Rgb;
use glam::{Vec2, Vec3};
use serde::Serialize;
use std::borrow::Cow;

/// Settings of the final render.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FullParams {
    /// Eye rays per pixel along each axis (`k x k`, cell centres).
    pub strata: u32,
    /// Most specular bounces along a path.
    pub max_depth: u32,
    /// Samples of a glossy lobe at the first bounce (one at later bounces).
    pub glossy_samples: u32,
    /// Light samples (shadow rays) at each hit on a surface with a non-delta lobe, when the
    /// snapshot leaves the emitters' direct light to the renderer
    /// ([`Snapshot::direct_at_render`]).
    pub light_samples: u32,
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
            light_samples: 1,
            min_throughput: 1e-3,
            seed: 0,
        }
    }
}

/// Light samples per shading point at each rung of the quality ladder
/// ([`crate::radiosity::Quality::ladder`]): more where the solution's own error is small
/// enough for the light samples' noise to show (on the Cornell box at `high`, one sample
/// left the relMSE 15% above the radiosity's own direct light, four matched it).
const LIGHT_SAMPLES: [u32; 7] = [1, 1, 1, 1, 2, 4, 8];

impl FullParams {
    /// The settings that go with rung `rung` of the quality ladder (the presets are rungs
    /// 1, 3 and 5, [`crate::radiosity::Quality::rung`]).
    pub fn for_rung(rung: usize) -> Self {
        FullParams {
            light_samples: LIGHT_SAMPLES[rung.min(LIGHT_SAMPLES.len() - 1)],
            ..Default::default()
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
    /// Shadow rays towards the emitters (when the snapshot leaves the direct light to the
    /// renderer).
    pub shadow_rays: u64,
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
            shadow_rays: self.shadow_rays + o.shadow_rays,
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
        let tracer = PathTracer::new(scene, accel, snapshot, params, None);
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
    /// The part of a diffuse point's colour that no snapshot holds (its emission and the
    /// emitters' direct light, when the snapshot leaves those to the renderer,
    /// [`Snapshot::direct_at_render`]): a new snapshot's colour there is this plus
    /// [`Snapshot::smooth_indirect`]. Zero otherwise.
    pub direct: Rgb,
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
            tracer: PathTracer::new(scene, accel, snapshot, params, None),
        }
    }

    /// [`Shader::new`] with the scene's emitters already gathered (`Lights::new(scene)`),
    /// for callers that make a shader every frame (the display).
    pub fn with_lights(
        scene: &'a Scene,
        accel: &'a Accel,
        snapshot: &'a Snapshot,
        params: FullParams,
        lights: &'a Lights,
    ) -> Self {
        Shader {
            tracer: PathTracer::new(scene, accel, snapshot, params, Some(lights)),
        }
    }

    /// The radiance along `ray` and the first surface it met (`None`: it left the scene).
    pub fn shade(&self, ray: Ray, rng: &mut Rng, st: &mut FullStats) -> (Rgb, Option<FirstHit>) {
        let t = &self.tracer;
        st.eye_rays += 1;
        let Some(hit) = t.accel.intersect(&ray, f32::INFINITY) else {
            return (Rgb::ZERO, None);
        };
        let c = t.shade_hit(&ray, &hit, 0, Rgb::ONE, Arrival::Eye, rng, st);
        let c = if c.is_finite() {
            c
        } else {
            st.dropped += 1;
            Rgb::ZERO
        };
        let side = (hit.hit.normal.dot(ray.dir) > 0.0) as u8;
        let view_dependent = t.scene.material_of(hit.object).is_non_diffuse();
        // The same test as the recolouring's (`Snapshot::direct_at_render`), so that a
        // recoloured point keeps what the snapshot does not hold.
        let direct = if t.snapshot.direct_at_render() && !view_dependent {
            let own = t
                .snapshot
                .smooth_indirect(hit.object, side as usize, hit.hit.uv);
            (c - own).max(Rgb::ZERO)
        } else {
            Rgb::ZERO
        };
        let first = FirstHit {
            point: hit.hit.point,
            object: hit.object,
            uv: hit.hit.uv,
            side,
            view_dependent,
            direct,
        };
        (c, Some(first))
    }
}

struct PathTracer<'a> {
    scene: &'a Scene,
    accel: &'a Accel,
    snapshot: &'a Snapshot,
    params: FullParams,
    /// The emitters, when the snapshot leaves their direct light to the renderer
    /// ([`Snapshot::direct_at_render`]): borrowed from the caller, or gathered here.
    lights: Option<Cow<'a, Lights>>,
}

/// How a ray reached the surface it shades: whether emission found there is also found by
/// sampling the emitters (then the two estimates are weighted against each other).
#[derive(Clone, Copy, Debug)]
enum Arrival {
    /// From the eye or a delta lobe: no light sample could have found this point.
    Eye,
    /// An eye ray of the final render, with the stratum of the unit square its first light
    /// sample takes (the pixel's eye rays cover the light in strata, as they cover the pixel).
    Camera { light_u: Vec2 },
    /// By one of `n` samples of a rough lobe of solid-angle density `pdf`.
    Rough { pdf: f32, n: u32 },
}

impl<'a> PathTracer<'a> {
    fn new(
        scene: &'a Scene,
        accel: &'a Accel,
        snapshot: &'a Snapshot,
        params: FullParams,
        lights: Option<&'a Lights>,
    ) -> Self {
        let lights = snapshot
            .direct_at_render()
            .then(|| lights.map_or_else(|| Cow::Owned(Lights::new(scene)), Cow::Borrowed))
            .filter(|l| !l.is_empty());
        PathTracer {
            scene,
            accel,
            snapshot,
            params,
            lights,
        }
    }

    fn pixel(&self, rig: &CameraRig, x: u32, y: u32, st: &mut FullStats) -> Rgb {
        let k = self.params.strata.max(1);
        let index = y as u64 * rig.width as u64 + x as u64;
        let mut rng = Rng::new(self.params.seed, index);
        let before = st.secondary_rays;
        let mut sum = Rgb::ZERO;
        // The light strata, turned by a random offset per pixel so that the eye ray's place
        // in the pixel and its light sample's place on the light are not tied alike
        // everywhere.
        let n = k * k;
        let turn = if self.lights.is_some() {
            (rng.next_f32() * n as f32) as u32 % n
        } else {
            0
        };
        for j in 0..k {
            for i in 0..k {
                let p = super::stratum(x, y, i, j, k);
                st.eye_rays += 1;
                let arrival = if self.lights.is_some() {
                    let s = (j * k + i + turn) % n;
                    let cell = Vec2::new((s % k) as f32, (s / k) as f32);
                    Arrival::Camera {
                        light_u: (cell + rng.next_vec2()) / k as f32,
                    }
                } else {
                    Arrival::Eye
                };
                let c = self.radiance(rig.ray(p), 0, Rgb::ONE, arrival, &mut rng, st);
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
    fn radiance(
        &self,
        ray: Ray,
        depth: u32,
        thr: Rgb,
        arrival: Arrival,
        rng: &mut Rng,
        st: &mut FullStats,
    ) -> Rgb {
        match self.accel.intersect(&ray, f32::INFINITY) {
            Some(hit) => self.shade_hit(&ray, &hit, depth, thr, arrival, rng, st),
            None => Rgb::ZERO,
        }
    }

    /// Radiance leaving `hit` back along `ray`, which reached it as `arrival` says.
    #[allow(clippy::too_many_arguments)]
    fn shade_hit(
        &self,
        ray: &Ray,
        hit: &SceneHit,
        depth: u32,
        thr: Rgb,
        arrival: Arrival,
        rng: &mut Rng,
        st: &mut FullStats,
    ) -> Rgb {
        let h = hit.hit;
        let wo = -ray.dir;
        let side = (h.normal.dot(wo) < 0.0) as usize;
        let mat = self.scene.material_of(hit.object);
        let rough = !mat.is_delta_only() && has_rough_lobe(mat);
        // Rough-lobe samples taken here (at most one after the first bounce).
        let n_rough = if depth == 0 {
            self.params.glossy_samples.max(1)
        } else {
            1
        };
        let mut l = match &self.lights {
            // Emission and diffuse reflection: the radiosity solution's radiance.
            None => self.snapshot.smooth_radiance(hit.object, side, h.uv),
            // The material's own emission, the snapshot's reflected light without the
            // emitters' direct part, and that part from a light sample.
            Some(lights) => {
                let le = mat.emitted(h.normal, wo);
                let w = match arrival {
                    Arrival::Rough { pdf, n } if le != Rgb::ZERO => {
                        let cos_l = h.normal.dot(wo).abs();
                        let light_pdf = lights.pdf_area(self.scene, hit.object) * h.t * h.t / cos_l;
                        power_heuristic(n as f32 * pdf, self.light_samples() as f32 * light_pdf)
                    }
                    _ => 1.0,
                };
                let mut l = le * w + self.snapshot.smooth_indirect(hit.object, side, h.uv);
                if !mat.is_delta_only() {
                    // The rough lobes' own samples, which the light samples are weighted
                    // against: none at the last bounce, where the light samples count whole.
                    let sampled_rough = (rough && depth < self.params.max_depth).then_some(n_rough);
                    let k = self.light_samples();
                    let first = match arrival {
                        Arrival::Camera { light_u } => Some(light_u),
                        _ => None,
                    };
                    let mut d = Rgb::ZERO;
                    for s in 0..k {
                        let u = first.filter(|_| s == 0);
                        d += self.direct(lights, mat, &h, wo, sampled_rough, u, rng, st);
                    }
                    l += d / k as f32;
                }
                l
            }
        };
        if !l.is_finite() {
            l = Rgb::ZERO;
        }
        if !mat.is_non_diffuse() || depth >= self.params.max_depth {
            return l;
        }
        let follow = |wi: Vec3, w: Rgb, arrival: Arrival, rng: &mut Rng, st: &mut FullStats| {
            let t = thr * w;
            if t.max_element() < self.params.min_throughput || !w.is_finite() {
                return Rgb::ZERO;
            }
            st.secondary_rays += 1;
            let next = Ray::new(offset_origin(h.point, h.error, h.normal, wi), wi);
            w * self.radiance(next, depth + 1, t, arrival, rng, st)
        };
        let (branches, n) = delta_branches(mat, h.normal, wo);
        for &(wi, w) in &branches[..n] {
            l += follow(wi, w, Arrival::Eye, rng, st);
        }
        if rough {
            let n = n_rough;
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
                    let arrival = Arrival::Rough { pdf: s.pdf, n };
                    acc += follow(s.wi, s.weight, arrival, rng, st);
                }
            }
            l += acc / n as f32;
        }
        l
    }
}

impl PathTracer<'_> {
    /// Light samples per shading point (at least one).
    fn light_samples(&self) -> u32 {
        self.params.light_samples.max(1)
    }

    /// The emitters' direct light reflected at `h` towards `wo`, from one of
    /// [`FullParams::light_samples`] light samples: the diffuse lobe's part in full, the
    /// rough lobes' part weighted (power heuristic, counts included) against the `n_rough`
    /// samples those lobes take here, which find the emitters too. The point on the light
    /// is drawn from `u` when given (a stratum's sample), else from `rng`.
    #[allow(clippy::too_many_arguments)]
    fn direct(
        &self,
        lights: &Lights,
        mat: &Material,
        h: &crate::geometry::Hit,
        wo: Vec3,
        n_rough: Option<u32>,
        u: Option<Vec2>,
        rng: &mut Rng,
        st: &mut FullStats,
    ) -> Rgb {
        let pick = rng.next_f32();
        let u = u.unwrap_or_else(|| rng.next_vec2());
        let ls = lights.sample(self.scene, pick, u);
        let y = ls.point;
        let d = y.point - h.point;
        let dist2 = d.length_squared();
        if dist2 <= 0.0 || !dist2.is_finite() {
            return Rgb::ZERO;
        }
        let wi = d / dist2.sqrt();
        let le = self.scene.material_of(ls.object).emitted(y.normal, -wi);
        let cos_l = y.normal.dot(wi).abs();
        if le == Rgb::ZERO || cos_l <= 0.0 {
            return Rgb::ZERO;
        }
        let light_pdf = ls.pdf_area * dist2 / cos_l;
        let f_all = mat.eval(h.normal, wo, wi, TransportMode::Radiance);
        let f = match n_rough {
            None => f_all,
            Some(n) => {
                let (f_rough, pdf) = (
                    mat.eval_non_diffuse(h.normal, wo, wi, TransportMode::Radiance),
                    mat.pdf_non_diffuse(h.normal, wo, wi),
                );
                let k = self.light_samples() as f32;
                (f_all - f_rough) + f_rough * power_heuristic(k * light_pdf, n as f32 * pdf)
            }
        };
        if f.max_element() <= 0.0 {
            return Rgb::ZERO;
        }
        st.shadow_rays += 1;
        if self
            .accel
            .occluded(h.point, h.error, h.normal, y.point, y.error, y.normal)
        {
            return Rgb::ZERO;
        }
        f * le * (h.normal.dot(wi).abs() / light_pdf)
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
