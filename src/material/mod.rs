//! Materials: the paper's mixed model, a weighted sum of lobes.
//!
//! ```toml
//! [materials.glossy]
//! diffuse   = [0.4, 0.1, 0.1]   # Lambertian reflectance
//! specular  = [0.3, 0.3, 0.3]   # GGX reflection with F = 1 (roughness 0: perfect mirror)
//! roughness = 0.08              # GGX alpha of the specular and transmission lobes
//! transmission = [0.0, 0.0, 0.0] # dielectric (Fresnel reflection + refraction), scaled
//! ior = 1.5
//! emission = [0.0, 0.0, 0.0]    # emitted radiance, front side only
//! ```
//!
//! The BSDF is `diffuse/pi + specular * f_ggx(F=1, roughness) + transmission *
//! f_dielectric(ior, roughness)`. Opaque lobes (diffuse, specular) are two-sided: they reflect
//! on whichever side the outgoing direction lies. The dielectric's *front* (the side the front
//! normal points to) is outside (ior 1), the back is inside (`ior`).
//!
//! Directions are world-space unit vectors pointing *away* from the surface; `n` is the shape's
//! front normal, never flipped. Invariants (checked by [`Material::new`]): every number finite,
//! reflectances in `[0,1]` with `diffuse + specular + transmission <= 1` per channel, emission
//! `>= 0`, roughness in `[0,1]`, ior `>= 1` (strictly > 1 is not required: ior 1 is a
//! pass-through).
//!
//! Implementation conventions:
//!
//! - Microfacet lobes use isotropic GGX with Smith's *height-correlated* masking-shadowing
//!   `G2 = 1 / (1 + Λ(wo) + Λ(wi))`, for reflection and (as in pbrt-v4) refraction, and sample
//!   visible normals (Heitz 2018). These are single-scattering models: rough lobes lose some
//!   energy (about 5% for the mirror at alpha 0.2, 50% at alpha 1, normal incidence).
//! - The rough dielectric is Walter et al. 2007. Roughness below [`SMOOTH_ALPHA`] is treated
//!   as perfectly smooth, and so is any roughness when the ior is within [`PASS_THROUGH_IOR`]
//!   of 1 (nearly equal media hardly bend or scatter light): the lobe is then the smooth
//!   dielectric, Fresnel reflection plus refraction with the real ior, which for ior 1 is
//!   exactly the pass-through `wi = -wo` and otherwise within about `PASS_THROUGH_IOR` rad
//!   of it, except near grazing angles (where the refracted ray bends, or reflects totally).
//! - Lobe selection: probability proportional to the lobe's weight averaged over the RGB
//!   channels ([`Material::lobe_probabilities`]); the dielectric reflects or refracts with
//!   the Fresnel probability, reusing the rescaled lobe-selection number.
//! - Refraction in [`TransportMode::Radiance`] carries `(eta_wo_side / eta_wi_side)²`; the
//!   [`TransportMode::Importance`] BSDF is the adjoint, `f*(wo, wi) = f(wi, wo)`.

mod dielectric;
mod ggx;
mod lambert;

use crate::sampling::frame;
use crate::Rgb;
use dielectric::RoughDielectric;
use ggx::Ggx;
use glam::{Vec2, Vec3};

/// Which way light flows along a path: needed because refraction scales radiance by
/// `1/eta^2` but does not scale power (importance) carried by particles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportMode {
    /// Camera paths carrying radiance towards the eye.
    Radiance,
    /// Light particles carrying power away from the lights.
    Importance,
}

/// The lobes of the mixed model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Lobe {
    /// Lambertian reflection.
    Diffuse,
    /// GGX (or perfect mirror) reflection with F = 1.
    Specular,
    /// Dielectric reflection or refraction.
    Transmission,
}

/// A sampled scattering direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    /// Incident direction (unit, away from the surface).
    pub wi: Vec3,
    /// `f(wo, wi) * |cos(n, wi)| / pdf`: the path throughput multiplier.
    pub weight: Rgb,
    /// For non-delta samples, the solid-angle pdf of the *whole mixture* at `wi` (what
    /// [`Material::pdf`] returns); for delta samples, the discrete probability of the choice.
    pub pdf: f32,
    /// True when `wi` came from a perfectly smooth lobe (mirror, smooth glass).
    pub delta: bool,
    /// The lobe that was sampled.
    pub lobe: Lobe,
}

/// A surface material. Plain data; construct with [`Material::new`] to validate.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name as written in the scene file.
    pub name: String,
    /// Lambertian reflectance.
    pub diffuse: Rgb,
    /// Specular reflectance (no Fresnel).
    pub specular: Rgb,
    /// Weight of the dielectric lobe.
    pub transmission: Rgb,
    /// GGX alpha of the specular and transmission lobes; 0 = perfectly smooth.
    pub roughness: f32,
    /// Index of refraction of the inside.
    pub ior: f32,
    /// Emitted radiance (front side only unless `two_sided_emission`).
    pub emission: Rgb,
    /// Emit from both sides (e.g. the inside of a furnace sphere). Scene key
    /// `emission_two_sided`, default false.
    pub two_sided_emission: bool,
}

/// Why a material is impossible.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct MaterialError(pub String);

impl Material {
    /// A validated material (see the module invariants).
    pub fn new(
        name: impl Into<String>,
        diffuse: Rgb,
        specular: Rgb,
        transmission: Rgb,
        roughness: f32,
        ior: f32,
        emission: Rgb,
    ) -> Result<Self, MaterialError> {
        let m = Material {
            name: name.into(),
            diffuse,
            specular,
            transmission,
            roughness,
            ior,
            emission,
            two_sided_emission: false,
        };
        m.validate()?;
        Ok(m)
    }

    /// A plain Lambertian material.
    pub fn diffuse(name: impl Into<String>, rho: Rgb) -> Result<Self, MaterialError> {
        Self::new(name, rho, Rgb::ZERO, Rgb::ZERO, 0.0, 1.0, Rgb::ZERO)
    }

    /// A perfect mirror of reflectance `specular` (no Fresnel, no diffuse part).
    pub fn mirror(name: impl Into<String>, specular: Rgb) -> Result<Self, MaterialError> {
        Self::new(name, Rgb::ZERO, specular, Rgb::ZERO, 0.0, 1.0, Rgb::ZERO)
    }

    /// A black (non-reflecting) material emitting radiance `emission` from its front side.
    pub fn emitter(name: impl Into<String>, emission: Rgb) -> Result<Self, MaterialError> {
        Self::new(name, Rgb::ZERO, Rgb::ZERO, Rgb::ZERO, 0.0, 1.0, emission)
    }

    /// Checks the module invariants. The error names the material, the field and the
    /// offending value.
    pub fn validate(&self) -> Result<(), MaterialError> {
        // Upper bounds allow a little slack so that values written as decimals in a scene
        // file (0.3 + 0.7, ...) are not rejected for rounding.
        const SLACK: f32 = 1e-6;
        let err = |msg: String| {
            if self.name.is_empty() {
                MaterialError(msg)
            } else {
                MaterialError(format!("material \"{}\": {msg}", self.name))
            }
        };
        let colors = [
            ("diffuse", self.diffuse),
            ("specular", self.specular),
            ("transmission", self.transmission),
            ("emission", self.emission),
        ];
        for (field, c) in colors {
            for (k, v) in c.to_array().into_iter().enumerate() {
                if !v.is_finite() {
                    return Err(err(format!(
                        "{field} = {v} in the {} channel is not a finite number",
                        CHANNELS[k]
                    )));
                }
            }
        }
        for (field, v) in [("roughness", self.roughness), ("ior", self.ior)] {
            if !v.is_finite() {
                return Err(err(format!("{field} = {v} is not a finite number")));
            }
        }
        for (field, c) in &colors[..3] {
            for (k, v) in c.to_array().into_iter().enumerate() {
                if !(0.0..=1.0 + SLACK).contains(&v) {
                    return Err(err(format!(
                        "{field} = {v} in the {} channel is outside [0, 1]",
                        CHANNELS[k]
                    )));
                }
            }
        }
        let sum = self.diffuse + self.specular + self.transmission;
        for (k, v) in sum.to_array().into_iter().enumerate() {
            if v > 1.0 + SLACK {
                return Err(err(format!(
                    "diffuse + specular + transmission = {v} in the {} channel exceeds 1",
                    CHANNELS[k]
                )));
            }
        }
        for (k, v) in self.emission.to_array().into_iter().enumerate() {
            if v < 0.0 {
                return Err(err(format!(
                    "emission = {v} in the {} channel is negative",
                    CHANNELS[k]
                )));
            }
        }
        if !(0.0..=1.0).contains(&self.roughness) {
            return Err(err(format!(
                "roughness = {} is outside [0, 1]",
                self.roughness
            )));
        }
        if self.ior < 1.0 {
            return Err(err(format!("ior = {} is below 1", self.ior)));
        }
        Ok(())
    }

    /// True when the material has any specular, glossy or transmissive lobe.
    pub fn is_non_diffuse(&self) -> bool {
        self.specular.max_element() > 0.0 || self.transmission.max_element() > 0.0
    }

    /// Radiance emitted from a surface with front normal `n` towards direction `w`.
    #[inline]
    pub fn emitted(&self, n: Vec3, w: Vec3) -> Rgb {
        if self.two_sided_emission || n.dot(w) > 0.0 {
            self.emission
        } else {
            Rgb::ZERO
        }
    }

    /// True when the material emits light.
    pub fn is_emissive(&self) -> bool {
        self.emission.max_element() > 0.0
    }

    /// BSDF value `f(wo, wi)` of the non-delta lobes (no cosine). Delta lobes contribute 0.
    ///
    /// Degenerate input (a direction within [`COS_EPSILON`] of the tangent plane, or not
    /// finite) gives 0. In [`TransportMode::Radiance`] refraction carries the
    /// `(eta_wo_side / eta_wi_side)²` factor; in [`TransportMode::Importance`] it does not.
    pub fn eval(&self, n: Vec3, wo: Vec3, wi: Vec3, mode: TransportMode) -> Rgb {
        self.eval_pdf(n, wo, wi, mode, LobeSet::All).0
    }

    /// [`Material::eval`] and [`Material::pdf`] in one pass (next-event estimation needs
    /// both, and they share the frame, the lobe probabilities and the microfacet terms).
    pub fn eval_and_pdf(&self, n: Vec3, wo: Vec3, wi: Vec3, mode: TransportMode) -> (Rgb, f32) {
        self.eval_pdf(n, wo, wi, mode, LobeSet::All)
    }

    /// Solid-angle pdf of [`Material::sample`] producing `wi` through a non-delta lobe: the sum
    /// over non-delta lobes of selection probability ([`Material::lobe_probabilities`]) times
    /// the lobe's pdf. Delta lobes add nothing, so the integral over the sphere is at most the
    /// total selection probability of the non-delta lobes.
    pub fn pdf(&self, n: Vec3, wo: Vec3, wi: Vec3) -> f32 {
        self.eval_pdf(n, wo, wi, TransportMode::Radiance, LobeSet::All)
            .1
    }

    /// Samples an incident direction: a lobe chosen by weight with `u_lobe`, then the lobe
    /// sampled with `u`. `None` when the material does not scatter (black) or the sample falls
    /// outside the lobe's support.
    ///
    /// Lobe `k` is chosen with probability [`Material::lobe_probabilities`]`[k]` (mean over the
    /// RGB channels of its weight, normalised). For the dielectric lobe the part of `u_lobe`
    /// inside its interval is rescaled to `[0, 1)` and reused to choose reflection or
    /// refraction. Non-delta samples report the whole mixture: `pdf` = [`Material::pdf`] and
    /// `weight` = [`Material::eval`]` · |cos| / pdf`. Delta samples report the discrete
    /// probability of the choice as `pdf` and the lobe's contribution divided by it as
    /// `weight`.
    pub fn sample(
        &self,
        n: Vec3,
        wo: Vec3,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        self.sample_lobes(n, wo, u_lobe, u, mode, LobeSet::All)
    }

    /// Samples only the non-diffuse lobes (specular and transmission): what continues from a
    /// hit when the diffuse part is handled elsewhere (the particle tracer deposits it in the
    /// radiosity mesh).
    ///
    /// The specular and transmission lobes are chosen in proportion to their weights (see
    /// [`Material::non_diffuse_probabilities`]); the weights are *not* renormalised, so the
    /// returned `weight` keeps the absolute scale of the lobes: over `u_lobe`, `u` uniform,
    /// `E[weight]` (counting `None` as 0) equals the non-diffuse directional albedo
    /// `∫ (f_spec + f_trans)(wo, wi) |cos θi| dwi`, delta lobes included. `pdf` is
    /// [`Material::pdf_non_diffuse`] for non-delta samples and `weight` is
    /// [`Material::eval_non_diffuse`]` · |cos| / pdf`. `None` when the material has no
    /// non-diffuse lobe.
    pub fn sample_non_diffuse(
        &self,
        n: Vec3,
        wo: Vec3,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        self.sample_lobes(n, wo, u_lobe, u, mode, LobeSet::NonDiffuse)
    }

    /// `f` of the non-delta specular and transmission lobes only (no diffuse, no cosine).
    pub fn eval_non_diffuse(&self, n: Vec3, wo: Vec3, wi: Vec3, mode: TransportMode) -> Rgb {
        self.eval_pdf(n, wo, wi, mode, LobeSet::NonDiffuse).0
    }

    /// Solid-angle pdf of [`Material::sample_non_diffuse`] for a non-delta sample.
    pub fn pdf_non_diffuse(&self, n: Vec3, wo: Vec3, wi: Vec3) -> f32 {
        self.eval_pdf(n, wo, wi, TransportMode::Radiance, LobeSet::NonDiffuse)
            .1
    }

    /// Selection probabilities `[diffuse, specular, transmission]` used by
    /// [`Material::sample`]: each lobe's weight averaged over the RGB channels, normalised to
    /// sum to 1. All zero for a black material. A lobe with zero weight has probability 0.
    pub fn lobe_probabilities(&self) -> [f32; 3] {
        self.probabilities(LobeSet::All)
    }

    /// Selection probabilities `[0, specular, transmission]` used by
    /// [`Material::sample_non_diffuse`] (normalised over the two non-diffuse lobes).
    pub fn non_diffuse_probabilities(&self) -> [f32; 3] {
        self.probabilities(LobeSet::NonDiffuse)
    }

    /// True when the specular lobe is a perfect mirror (roughness below [`SMOOTH_ALPHA`]).
    pub fn specular_is_delta(&self) -> bool {
        self.roughness < SMOOTH_ALPHA
    }

    /// True when the dielectric lobe is a delta lobe: roughness below [`SMOOTH_ALPHA`], or an
    /// ior within [`PASS_THROUGH_IOR`] of 1 (a rough interface between nearly equal media
    /// hardly bends light, so it is treated as smooth whatever the roughness: sampled with
    /// exact Fresnel and refracted with the real ior, not forced to `wi = -wo`).
    pub fn transmission_is_delta(&self) -> bool {
        self.roughness < SMOOTH_ALPHA || self.ior - 1.0 < PASS_THROUGH_IOR
    }

    /// True when every present lobe is a delta lobe: diffuse 0 and the specular and
    /// transmission lobes (where non-zero) perfectly smooth. [`Material::eval`] and
    /// [`Material::pdf`] are then 0 everywhere. A black material counts as delta-only.
    pub fn is_delta_only(&self) -> bool {
        self.diffuse.max_element() <= 0.0
            && (self.specular.max_element() <= 0.0 || self.specular_is_delta())
            && (self.transmission.max_element() <= 0.0 || self.transmission_is_delta())
    }

    /// The Lambertian reflectance: the part of the material the radiosity solution handles.
    pub fn diffuse_part(&self) -> Rgb {
        self.diffuse
    }

    /// An upper bound on the non-diffuse directional albedo, `specular + transmission`; exact
    /// for smooth lobes (rough lobes lose a little energy to single-scattering masking).
    pub fn non_diffuse_albedo_bound(&self) -> Rgb {
        self.specular + self.transmission
    }

    fn probabilities(&self, set: LobeSet) -> [f32; 3] {
        let mean = |c: Rgb| (c.x + c.y + c.z) / 3.0;
        let wd = match set {
            LobeSet::All => mean(self.diffuse),
            LobeSet::NonDiffuse => 0.0,
        };
        let w = [wd, mean(self.specular), mean(self.transmission)];
        let total = w[0] + w[1] + w[2];
        if total > 0.0 {
            w.map(|x| x / total)
        } else {
            [0.0; 3]
        }
    }

    /// `(f, pdf)` summed over the non-delta lobes of `set`.
    fn eval_pdf(
        &self,
        n: Vec3,
        wo: Vec3,
        wi: Vec3,
        mode: TransportMode,
        set: LobeSet,
    ) -> (Rgb, f32) {
        let zero = (Rgb::ZERO, 0.0);
        let p = self.probabilities(set);
        let frame = Frame::new(n);
        let (lo, li) = (frame.to_local(wo), frame.to_local(wi));
        if !valid_cos(lo.z) || !valid_cos(li.z) || !lo.is_finite() || !li.is_finite() {
            return zero;
        }
        let mut f = Rgb::ZERO;
        let mut pdf = 0.0;
        if lo.z * li.z > 0.0 {
            // Opaque lobes are two-sided: mirror both directions to the side of wo.
            let s = lo.z.signum();
            let (o, i) = (
                Vec3::new(lo.x, lo.y, s * lo.z),
                Vec3::new(li.x, li.y, s * li.z),
            );
            if p[0] > 0.0 {
                let (fd, pd) = lambert::eval_pdf(i);
                f += self.diffuse * fd;
                pdf += p[0] * pd;
            }
            if p[1] > 0.0 && !self.specular_is_delta() {
                let (fs, ps) = self.ggx().reflection(o, i);
                f += self.specular * fs;
                pdf += p[1] * ps;
            }
        }
        if p[2] > 0.0 && !self.transmission_is_delta() {
            let (ft, pt) = self.rough_dielectric().eval_pdf(lo, li, mode);
            f += self.transmission * ft;
            pdf += p[2] * pt;
        }
        if f.is_finite() && pdf.is_finite() && pdf >= 0.0 {
            (f.max(Rgb::ZERO), pdf)
        } else {
            zero
        }
    }

    fn sample_lobes(
        &self,
        n: Vec3,
        wo: Vec3,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
        set: LobeSet,
    ) -> Option<BsdfSample> {
        let p = self.probabilities(set);
        let frame = Frame::new(n);
        let lo = frame.to_local(wo);
        if !valid_cos(lo.z) || !lo.is_finite() || !u.is_finite() || !u_lobe.is_finite() {
            return None;
        }
        // Pick the lobe; fall back to the last lobe with non-zero probability when rounding
        // leaves u_lobe beyond the cumulative sum.
        let last = (0..3).rev().find(|&k| p[k] > 0.0)?;
        let mut k = 0;
        let mut start = 0.0;
        while k < last && (p[k] <= 0.0 || u_lobe >= start + p[k]) {
            start += p[k];
            k += 1;
        }
        // The position inside the chosen interval is a fresh uniform number.
        let u_rest = ((u_lobe - start) / p[k]).clamp(0.0, ONE_MINUS_EPSILON);
        let s = lo.z.signum();
        let flip = |v: Vec3| Vec3::new(v.x, v.y, s * v.z);

        let (lobe, li) = match k {
            0 => (Lobe::Diffuse, flip(lambert::sample(u))),
            1 if self.specular_is_delta() => {
                let wi = frame.to_world(Vec3::new(-lo.x, -lo.y, lo.z));
                return delta_sample(wi, self.specular / p[1], p[1], Lobe::Specular);
            }
            1 => (
                Lobe::Specular,
                flip(self.ggx().sample_reflection(flip(lo), u)?),
            ),
            _ if self.transmission_is_delta() => {
                let eta = self.ior.max(1.0);
                let sm = dielectric::sample_smooth(lo, eta, u_rest, mode);
                let prob = p[2] * sm.prob;
                let weight = self.transmission * (sm.contribution / prob);
                let wi = frame.to_world(sm.wi);
                return delta_sample(wi, weight, prob, Lobe::Transmission);
            }
            _ => (
                Lobe::Transmission,
                self.rough_dielectric().sample(lo, u_rest, u)?,
            ),
        };
        let wi = frame.to_world(li);
        let (f, pdf) = self.eval_pdf(n, wo, wi, mode, set);
        // eval_pdf never returns NaN; a zero pdf means the sample left the support.
        if pdf <= 0.0 {
            return None;
        }
        let weight = f * (frame.to_local(wi).z.abs() / pdf);
        (weight.is_finite() && wi.is_finite()).then_some(BsdfSample {
            wi,
            weight,
            pdf,
            delta: false,
            lobe,
        })
    }

    fn ggx(&self) -> Ggx {
        Ggx {
            alpha: self.roughness,
        }
    }

    fn rough_dielectric(&self) -> RoughDielectric {
        RoughDielectric {
            ggx: self.ggx(),
            eta: self.ior,
        }
    }
}

/// Roughness (GGX alpha) below which the specular and transmission lobes are treated as
/// perfectly smooth (delta) lobes: below it, the f32 half-vector computations cannot resolve
/// the lobe, and the result is indistinguishable from a mirror. Same threshold as pbrt-v4.
pub const SMOOTH_ALPHA: f32 = 1e-3;

/// A dielectric with `ior - 1` below this is treated as smooth (a delta lobe) whatever its
/// roughness. It still reflects and refracts with its real ior: only at ior 1 exactly is it
/// the pure pass-through `wi = -wo`.
pub const PASS_THROUGH_IOR: f32 = 1e-4;

/// Directions whose `|cos|` with the normal is below this are treated as lying in the tangent
/// plane: [`Material::eval`] and [`Material::pdf`] return 0 and sampling returns `None`.
/// Guards the `1 / cos` factors of the microfacet lobes against overflow.
pub const COS_EPSILON: f32 = 1e-6;

const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

const CHANNELS: [&str; 3] = ["red", "green", "blue"];

/// Which lobes a query covers.
#[derive(Clone, Copy, PartialEq, Eq)]
enum LobeSet {
    All,
    NonDiffuse,
}

#[inline]
fn valid_cos(c: f32) -> bool {
    c.abs() >= COS_EPSILON
}

fn delta_sample(wi: Vec3, weight: Rgb, pdf: f32, lobe: Lobe) -> Option<BsdfSample> {
    (pdf > 0.0 && weight.is_finite() && wi.is_finite()).then_some(BsdfSample {
        wi,
        weight,
        pdf,
        delta: true,
        lobe,
    })
}

/// An orthonormal shading frame with +z along the front normal.
struct Frame {
    t: Vec3,
    b: Vec3,
    n: Vec3,
}

impl Frame {
    fn new(n: Vec3) -> Self {
        let (t, b) = frame(n);
        Frame { t, b, n }
    }

    #[inline]
    fn to_local(&self, w: Vec3) -> Vec3 {
        Vec3::new(w.dot(self.t), w.dot(self.b), w.dot(self.n))
    }

    #[inline]
    fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }
}

/// Unpolarised Fresnel reflectance of a dielectric interface.
///
/// `cos_i` is the cosine between the direction and the interface's front normal, `eta` the
/// ior of the back side relative to the front (`eta_back / eta_front`). A negative `cos_i`
/// means the direction is on the back side, and the interface is seen with `1 / eta`.
/// Returns 1 under total internal reflection, and exactly 0 for `eta == 1`.
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    if eta == 1.0 {
        return 0.0;
    }
    let mut cos_i = cos_i.clamp(-1.0, 1.0);
    let mut eta = eta;
    if cos_i < 0.0 {
        eta = 1.0 / eta;
        cos_i = -cos_i;
    }
    let sin2_i = (1.0 - cos_i * cos_i).max(0.0);
    let sin2_t = sin2_i / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    let r_parl = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    (0.5 * (r_parl * r_parl + r_perp * r_perp)).clamp(0.0, 1.0)
}

/// Mirror image of `w` about `n` (both may be on any side; `n` unit): `2 (w·n) n - w`.
#[inline]
pub fn reflect(w: Vec3, n: Vec3) -> Vec3 {
    2.0 * w.dot(n) * n - w
}

/// Refracts `w` (pointing away from the interface) through the interface with unit normal
/// `n`, where `eta` is the ior of the side `n` points away from relative to the side it points
/// to (`eta_back / eta_front`). `w` may be on either side. Returns the transmitted direction
/// (pointing away, on the other side), or `None` under total internal reflection.
pub fn refract(w: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let mut cos_i = w.dot(n);
    let (mut eta, mut n) = (eta, n);
    if cos_i < 0.0 {
        eta = 1.0 / eta;
        cos_i = -cos_i;
        n = -n;
    }
    let sin2_i = (1.0 - cos_i * cos_i).max(0.0);
    let sin2_t = sin2_i / (eta * eta);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some(-w / eta + (cos_i / eta - cos_t) * n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{uniform_sphere, Rng};

    const IMP: TransportMode = TransportMode::Importance;
    const RAD: TransportMode = TransportMode::Radiance;

    fn mat(d: f32, s: f32, t: f32, roughness: f32, ior: f32) -> Material {
        Material::new(
            "m",
            Rgb::splat(d),
            Rgb::splat(s),
            Rgb::splat(t),
            roughness,
            ior,
            Rgb::ZERO,
        )
        .unwrap()
    }

    /// A tilted normal, so that the shading frame is exercised.
    fn normal() -> Vec3 {
        Vec3::new(0.3, -0.5, 0.8).normalize()
    }

    /// A unit direction at polar angle `theta` from `n` (negative cosines: the back side).
    fn dir(n: Vec3, cos_theta: f32, phi: f32) -> Vec3 {
        let (t, b) = frame(n);
        let s = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
        (t * (s * phi.cos()) + b * (s * phi.sin()) + n * cos_theta).normalize()
    }

    /// Mean sample weight (directional albedo estimate) and its standard error.
    fn albedo(m: &Material, n: Vec3, wo: Vec3, count: usize, seed: u64) -> (Rgb, f32) {
        let mut rng = Rng::new(seed, 0);
        let (mut sum, mut sum2) = (Rgb::ZERO, 0.0f64);
        for _ in 0..count {
            if let Some(s) = m.sample(n, wo, rng.next_f32(), rng.next_vec2(), IMP) {
                sum += s.weight;
                sum2 += (s.weight.x as f64).powi(2);
            }
        }
        let mean = sum / count as f32;
        let var = (sum2 / count as f64 - (mean.x as f64).powi(2)).max(0.0);
        (mean, (var / count as f64).sqrt() as f32)
    }

    fn assert_close(a: f32, b: f32, tol: f32, what: &str) {
        assert!(
            (a - b).abs() <= tol * (1.0 + b.abs()),
            "{what}: {a} vs {b} (tol {tol})"
        );
    }

    #[test]
    fn validate_rejects_impossible_materials_naming_the_field() {
        let ok = || mat(0.2, 0.3, 0.4, 0.1, 1.5);
        assert!(ok().validate().is_ok());
        assert!(mat(0.0, 0.0, 1.0, 0.0, 1.0).validate().is_ok());
        assert!(mat(0.3, 0.7, 0.0, 1.0, 1.0).validate().is_ok());
        let cases: Vec<(Material, &str)> = vec![
            (
                Material {
                    diffuse: Rgb::new(0.2, f32::NAN, 0.2),
                    ..ok()
                },
                "diffuse",
            ),
            (
                Material {
                    emission: Rgb::new(f32::INFINITY, 0.0, 0.0),
                    ..ok()
                },
                "emission",
            ),
            (
                Material {
                    roughness: f32::NAN,
                    ..ok()
                },
                "roughness",
            ),
            (
                Material {
                    ior: f32::INFINITY,
                    ..ok()
                },
                "ior",
            ),
            (
                Material {
                    specular: Rgb::new(0.3, -0.1, 0.3),
                    ..ok()
                },
                "specular",
            ),
            (
                Material {
                    transmission: Rgb::new(0.4, 0.4, 1.5),
                    ..ok()
                },
                "transmission",
            ),
            (
                Material {
                    diffuse: Rgb::new(0.5, 0.2, 0.2),
                    ..ok()
                },
                "diffuse + specular + transmission",
            ),
            (
                Material {
                    emission: Rgb::new(1.0, -2.0, 0.0),
                    ..ok()
                },
                "emission",
            ),
            (
                Material {
                    roughness: 1.5,
                    ..ok()
                },
                "roughness",
            ),
            (
                Material {
                    roughness: -0.1,
                    ..ok()
                },
                "roughness",
            ),
            (Material { ior: 0.9, ..ok() }, "ior"),
        ];
        for (m, field) in cases {
            let e = m.validate().expect_err(field).0;
            assert!(e.contains(field), "{e:?} does not name {field}");
        }
        let e = Material {
            diffuse: Rgb::new(0.5, 0.2, 0.2),
            ..ok()
        }
        .validate()
        .unwrap_err();
        assert!(e.0.contains("1.2") && e.0.contains("red"), "{e}");
        assert!(Material::diffuse("d", Rgb::splat(1.0)).is_ok());
    }

    #[test]
    fn fresnel_normal_incidence_tir_and_eta_one() {
        for eta in [1.2f32, 1.5, 2.4] {
            let r0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
            assert_close(fresnel_dielectric(1.0, eta), r0, 1e-6, "F(0) outside");
            assert_close(fresnel_dielectric(-1.0, eta), r0, 1e-6, "F(0) inside");
            // Beyond the critical angle from inside: total internal reflection.
            let cos_crit = (1.0 - 1.0 / (eta * eta)).sqrt();
            assert_eq!(fresnel_dielectric(-(cos_crit - 1e-3), eta), 1.0);
            assert!(fresnel_dielectric(-(cos_crit + 1e-3), eta) < 1.0);
            assert_eq!(fresnel_dielectric(0.0, eta), 1.0);
        }
        for c in [-1.0, -0.3, 0.0, 0.5, 1.0] {
            assert_eq!(fresnel_dielectric(c, 1.0), 0.0);
        }
    }

    #[test]
    fn smooth_dielectric_obeys_snell_and_tir() {
        let n = normal();
        let eta = 1.5;
        let m = mat(0.0, 0.0, 1.0, 0.0, eta);
        assert!(m.is_delta_only());
        for cos_o in [0.95f32, 0.5, 0.1, -0.95, -0.8, -0.5] {
            let wo = dir(n, cos_o, 0.7);
            let sin_o = (1.0 - cos_o * cos_o).sqrt();
            let (eta_o, eta_i) = if cos_o > 0.0 { (1.0, eta) } else { (eta, 1.0) };
            let f = fresnel_dielectric(cos_o, eta);
            // u_lobe near 1 selects refraction whenever F < 1.
            let s = m.sample(n, wo, 0.999_999, Vec2::splat(0.5), RAD).unwrap();
            assert!(s.delta && s.lobe == Lobe::Transmission);
            if eta_o * sin_o >= eta_i {
                assert_eq!(f, 1.0);
                assert!(s.wi.dot(n) * cos_o > 0.0, "TIR must reflect");
                assert_close(s.wi.dot(n), cos_o, 1e-5, "TIR mirror angle");
                assert_close(s.weight.x, 1.0, 1e-6, "TIR weight");
                continue;
            }
            let cos_i = s.wi.dot(n);
            assert!(cos_i * cos_o < 0.0);
            let sin_i = (1.0 - cos_i * cos_i).max(0.0).sqrt();
            assert_close(eta_o * sin_o, eta_i * sin_i, 1e-4, "Snell");
            // Plane of incidence: wo, wi and n coplanar, wi on the far side of n from wo.
            assert!(wo.cross(n).dot(s.wi).abs() < 1e-5);
            assert_close(s.pdf, 1.0 - f, 1e-5, "refraction probability");
            let scale = (eta_o / eta_i).powi(2);
            assert_close(s.weight.x, scale, 1e-5, "radiance scale");
            let si = m.sample(n, wo, 0.999_999, Vec2::splat(0.5), IMP).unwrap();
            assert_close(si.weight.x, 1.0, 1e-6, "importance weight");
            // u_lobe = 0 selects reflection.
            let r = m.sample(n, wo, 0.0, Vec2::splat(0.5), RAD).unwrap();
            assert_close(r.pdf, f, 1e-5, "reflection probability");
            assert_close(r.wi.dot(n), cos_o, 1e-5, "mirror angle");
        }
    }

    #[test]
    fn smooth_lobes_have_exact_albedos() {
        let n = normal();
        let mut rng = Rng::new(5, 1);
        for cos_o in [1.0f32, 0.7, 0.2, 0.01, -0.3, -0.9] {
            let wo = dir(n, cos_o, 1.1);
            // Mirror alone: weight = specular exactly.
            let mirror = mat(0.0, 0.95, 0.0, 0.0, 1.0);
            let s = mirror
                .sample(n, wo, rng.next_f32(), rng.next_vec2(), RAD)
                .unwrap();
            assert!(s.delta && s.pdf == 1.0 && s.lobe == Lobe::Specular);
            assert_close(s.weight.x, 0.95, 1e-6, "mirror weight");
            assert_close(s.wi.dot(n), cos_o, 1e-5, "mirror angle");
            // Smooth glass: R + T = transmission in Importance mode (every weight equal).
            for t in [1.0f32, 0.6] {
                let glass = mat(0.0, 0.0, t, 0.0, 1.5);
                let (a, _) = albedo(&glass, n, wo, 2000, 3);
                assert_close(a.x, t, 1e-5, "smooth glass albedo");
            }
            // ior 1: pure pass-through.
            let thin = mat(0.0, 0.0, 0.8, 0.3, 1.0);
            assert!(thin.is_delta_only());
            let s = thin
                .sample(n, wo, rng.next_f32(), rng.next_vec2(), RAD)
                .unwrap();
            assert!((s.wi + wo).length() < 1e-5 && s.delta);
            assert_close(s.weight.x, 0.8, 1e-6, "pass-through weight");
        }
    }

    #[test]
    fn furnace_rough_lobes() {
        let n = normal();
        for cos_o in [0.9f32, 0.4, -0.6] {
            let wo = dir(n, cos_o, 0.3);
            let (a, se) = albedo(&mat(1.0, 0.0, 0.0, 0.0, 1.0), n, wo, 20_000, 1);
            assert_close(a.x, 1.0, 1e-5, "lambert albedo");
            assert!(se < 1e-5);
            for alpha in [0.01f32, 0.2, 1.0] {
                let (a, se) = albedo(&mat(0.0, 1.0, 0.0, alpha, 1.0), n, wo, 40_000, 2);
                assert!(a.x <= 1.0 + 4.0 * se + 1e-4, "ggx {alpha}: {a}");
                // Single-scattering GGX loses energy to masking: ~5% at alpha 0.2.
                let min = if alpha <= 0.01 { 0.99 } else { 0.85 };
                if alpha <= 0.2 {
                    assert!(a.x > min, "ggx {alpha} cos {cos_o}: {a}");
                }
                let (a, se) = albedo(&mat(0.0, 0.0, 1.0, alpha, 1.5), n, wo, 40_000, 3);
                assert!(a.x <= 1.0 + 4.0 * se + 1e-4, "glass {alpha}: {a}");
                if alpha <= 0.2 {
                    assert!(a.x > min, "glass {alpha} cos {cos_o}: {a}");
                }
            }
            let (a, se) = albedo(&mat(0.5, 0.5, 0.0, 0.3, 1.0), n, wo, 40_000, 4);
            assert!(a.x <= 1.0 + 4.0 * se && a.x > 0.9, "mixed: {a}");
        }
    }

    #[test]
    fn sample_weight_and_pdf_match_eval_and_pdf() {
        let n = normal();
        let mut rng = Rng::new(9, 2);
        let materials = [
            mat(1.0, 0.0, 0.0, 0.0, 1.0),
            mat(0.0, 0.8, 0.0, 0.3, 1.0),
            mat(0.3, 0.5, 0.0, 0.05, 1.0),
            mat(0.0, 0.0, 1.0, 0.2, 1.5),
            mat(0.2, 0.3, 0.5, 0.5, 1.33),
            mat(0.4, 0.6, 0.0, 0.0, 1.0),
            mat(0.2, 0.2, 0.6, 0.0, 1.5),
        ];
        for m in &materials {
            for mode in [RAD, IMP] {
                for _ in 0..4000 {
                    let wo = uniform_sphere(rng.next_vec2());
                    let Some(s) = m.sample(n, wo, rng.next_f32(), rng.next_vec2(), mode) else {
                        continue;
                    };
                    assert!(s.weight.is_finite() && s.pdf.is_finite() && s.pdf > 0.0);
                    assert!((s.wi.length() - 1.0).abs() < 1e-4);
                    if s.delta {
                        if m.is_delta_only() {
                            assert_eq!(m.pdf(n, wo, s.wi), 0.0);
                        }
                        continue;
                    }
                    let pdf = m.pdf(n, wo, s.wi);
                    assert_eq!(s.pdf, pdf);
                    let w = m.eval(n, wo, s.wi, mode) * s.wi.dot(n).abs() / pdf;
                    assert!((w - s.weight).abs().max_element() <= 1e-4 * (1.0 + w.max_element()));
                }
            }
        }
    }

    #[test]
    fn reciprocity() {
        let n = normal();
        let mut rng = Rng::new(11, 3);
        let reflective = [
            mat(0.7, 0.0, 0.0, 0.0, 1.0),
            mat(0.0, 1.0, 0.0, 0.1, 1.0),
            mat(0.0, 1.0, 0.0, 0.7, 1.0),
            mat(0.3, 0.6, 0.0, 0.4, 1.0),
            mat(0.0, 0.0, 1.0, 0.3, 1.5),
        ];
        let glass = mat(0.0, 0.0, 1.0, 0.3, 1.5);
        let mut refractions = 0;
        for _ in 0..20_000 {
            let wo = uniform_sphere(rng.next_vec2());
            let wi = uniform_sphere(rng.next_vec2());
            if wo.dot(n) * wi.dot(n) > 0.0 {
                for m in &reflective {
                    for mode in [RAD, IMP] {
                        let (a, b) = (m.eval(n, wo, wi, mode), m.eval(n, wi, wo, mode));
                        assert!((a - b).abs().max_element() <= 1e-4 * (1.0 + a.max_element()));
                    }
                }
            } else {
                // Generalized reciprocity of refraction: f(wo, wi) eta_wi² = f(wi, wo) eta_wo²
                // in radiance mode, and the importance BSDF is the adjoint f*(wo, wi) =
                // f(wi, wo).
                let (eo, ei) = if wo.dot(n) > 0.0 {
                    (1.0, 1.5)
                } else {
                    (1.5, 1.0)
                };
                let a = glass.eval(n, wo, wi, RAD).x * ei * ei;
                let b = glass.eval(n, wi, wo, RAD).x * eo * eo;
                assert!((a - b).abs() <= 1e-4 * (1.0 + a), "{a} vs {b}");
                let c = glass.eval(n, wo, wi, IMP).x;
                let d = glass.eval(n, wi, wo, RAD).x;
                assert!((c - d).abs() <= 1e-4 * (1.0 + c), "{c} vs {d}");
                refractions += (a > 0.0) as u32;
            }
        }
        assert!(refractions > 1000);
    }

    #[test]
    fn non_diffuse_sampling_carries_the_non_diffuse_albedo() {
        let n = normal();
        let wo = dir(n, 0.6, 0.2);
        // Smooth lobes: exact.
        let m = mat(0.5, 0.3, 0.0, 0.0, 1.0);
        let s = m
            .sample_non_diffuse(n, wo, 0.4, Vec2::splat(0.3), IMP)
            .unwrap();
        assert!(s.delta && s.lobe == Lobe::Specular);
        assert_close(s.weight.x, 0.3, 1e-6, "mirror part");
        assert!(mat(0.5, 0.0, 0.0, 0.0, 1.0)
            .sample_non_diffuse(n, wo, 0.4, Vec2::splat(0.3), IMP)
            .is_none());
        // Rough lobes: E[weight] against an independent estimate through `sample` of the full
        // material, E[f_nd |cos| / pdf_full].
        let m = mat(0.3, 0.4, 0.3, 0.3, 1.5);
        let count = 100_000;
        let mut rng = Rng::new(13, 0);
        let (mut a, mut b) = (0.0f64, 0.0f64);
        for _ in 0..count {
            if let Some(s) = m.sample_non_diffuse(n, wo, rng.next_f32(), rng.next_vec2(), IMP) {
                assert!(s.lobe != Lobe::Diffuse);
                if !s.delta {
                    assert_eq!(s.pdf, m.pdf_non_diffuse(n, wo, s.wi));
                }
                a += s.weight.x as f64;
            }
            if let Some(s) = m.sample(n, wo, rng.next_f32(), rng.next_vec2(), IMP) {
                let f = m.eval_non_diffuse(n, wo, s.wi, IMP).x;
                b += (f * s.wi.dot(n).abs() / s.pdf) as f64;
            }
        }
        let (a, b) = (a / count as f64, b / count as f64);
        assert!((a - b).abs() < 0.01, "{a} vs {b}");
        assert!(a < 0.7 && a > 0.6, "{a}");
    }

    #[test]
    fn no_nan_for_any_direction() {
        let n = normal();
        let (t, _) = frame(n);
        let mut rng = Rng::new(17, 4);
        let materials = [
            mat(1.0, 0.0, 0.0, 0.0, 1.0),
            mat(0.0, 1.0, 0.0, 0.001, 1.0),
            mat(0.0, 1.0, 0.0, 1.0, 1.0),
            mat(0.0, 0.0, 1.0, 0.001, 1.5),
            mat(0.0, 0.0, 1.0, 1.0, 2.5),
            mat(0.0, 0.0, 1.0, 0.3, 1.0001),
            mat(0.0, 0.0, 1.0, 0.0, 1.5),
            mat(0.3, 0.3, 0.3, 0.2, 1.5),
            mat(0.0, 0.0, 0.0, 0.2, 1.5),
        ];
        let mut dirs = vec![t, -t, n, -n, Vec3::NAN, Vec3::ZERO];
        for _ in 0..300 {
            let w = uniform_sphere(rng.next_vec2());
            dirs.push(w);
            // Nearly tangent on both sides.
            let g = (w - n * w.dot(n)).normalize_or_zero();
            dirs.push((g + n * 1e-4).normalize());
            dirs.push((g - n * 3e-7).normalize());
            dirs.push(g);
        }
        for m in &materials {
            for (k, &wo) in dirs.iter().enumerate() {
                for &wi in dirs.iter().skip(k % 7).step_by(7) {
                    for mode in [RAD, IMP] {
                        assert!(m.eval(n, wo, wi, mode).is_finite());
                    }
                    let p = m.pdf(n, wo, wi);
                    assert!(p.is_finite() && p >= 0.0);
                }
                for _ in 0..4 {
                    let ul = [0.0, rng.next_f32(), ONE_MINUS_EPSILON][k % 3];
                    let u = [Vec2::ZERO, rng.next_vec2(), Vec2::splat(ONE_MINUS_EPSILON)][k % 3];
                    if let Some(s) = m.sample(n, wo, ul, u, RAD) {
                        assert!(s.weight.is_finite() && s.pdf.is_finite() && s.wi.is_finite());
                        assert!(s.weight.min_element() >= 0.0);
                    }
                }
            }
        }
        let black = mat(0.0, 0.0, 0.0, 0.2, 1.5);
        assert!(black.sample(n, n, 0.5, Vec2::splat(0.5), RAD).is_none());
    }
}
