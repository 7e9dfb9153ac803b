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

mod dielectric;
mod ggx;
mod lambert;

use crate::Rgb;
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

    /// Checks the module invariants.
    pub fn validate(&self) -> Result<(), MaterialError> {
        todo!()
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
    #[allow(unused_variables)]
    pub fn eval(&self, n: Vec3, wo: Vec3, wi: Vec3, mode: TransportMode) -> Rgb {
        todo!()
    }

    /// Solid-angle pdf of [`Material::sample`] producing `wi` through a non-delta lobe.
    #[allow(unused_variables)]
    pub fn pdf(&self, n: Vec3, wo: Vec3, wi: Vec3) -> f32 {
        todo!()
    }

    /// Samples an incident direction: a lobe chosen by weight with `u_lobe`, then the lobe
    /// sampled with `u`. `None` when the material does not scatter (black) or the sample falls
    /// outside the lobe's support.
    #[allow(unused_variables)]
    pub fn sample(
        &self,
        n: Vec3,
        wo: Vec3,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        todo!()
    }
}
