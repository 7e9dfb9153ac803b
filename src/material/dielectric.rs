//! The dielectric lobe: Fresnel reflection plus refraction, smooth or rough.
//!
//! Local frame: +z is the *front* normal; the +z side is outside (ior 1), the -z side inside
//! (`eta` = the material's ior). The rough version is Walter et al. 2007 ("Microfacet models
//! for refraction through rough surfaces") with the GGX distribution, the generalized half
//! vector, and the height-correlated Smith term `1 / (1 + Λ(wo) + Λ(wi))` for both reflection
//! and refraction (as pbrt-v4 does; for refraction this is a close approximation of the exact
//! height-correlated form, and it keeps the BSDF symmetric in its two directions).
use super::ggx::Ggx;
use super::{fresnel_dielectric, reflect, refract, TransportMode};
use glam::{Vec2, Vec3};

/// A rough dielectric interface.
#[derive(Clone, Copy, Debug)]
pub(super) struct RoughDielectric {
    pub ggx: Ggx,
    pub eta: f32,
}

/// `eta_wi_side / eta_wo_side` for a refraction pair (`wo.z` gives the side of `wo`).
#[inline]
fn relative_eta(eta: f32, wo_z: f32) -> f32 {
    if wo_z > 0.0 {
        eta
    } else {
        1.0 / eta
    }
}

impl RoughDielectric {
    /// `(f, pdf)` of the lobe (no weight, no cosine): reflection when `wo`, `wi` are on the
    /// same side, refraction otherwise. The pdf is that of [`RoughDielectric::sample`].
    pub fn eval_pdf(&self, wo: Vec3, wi: Vec3, mode: TransportMode) -> (f32, f32) {
        let (cos_o, cos_i) = (wo.z, wi.z);
        let is_reflection = cos_o * cos_i > 0.0;
        let etap = if is_reflection {
            1.0
        } else {
            relative_eta(self.eta, cos_o)
        };
        // Generalized half vector (Walter eq. 16), oriented to the front side.
        let m = wi * etap + wo;
        let len2 = m.length_squared();
        // Also rejects NaN.
        if len2.is_nan() || len2 <= 1e-12 {
            return (0.0, 0.0);
        }
        let mut m = m / len2.sqrt();
        if m.z < 0.0 {
            m = -m;
        }
        let (dot_om, dot_im) = (wo.dot(m), wi.dot(m));
        // Each direction must see the microfacet from its own side; otherwise the pair cannot
        // be connected through this facet (backfacing microfacet).
        if dot_om * cos_o <= 0.0 || dot_im * cos_i <= 0.0 {
            return (0.0, 0.0);
        }
        let fr = fresnel_dielectric(dot_om, self.eta);
        let d = self.ggx.d(m);
        let g = self.ggx.g2(wo, wi);
        let vis = self.ggx.visible_pdf(wo, m);
        if is_reflection {
            let f = fr * d * g / (4.0 * (cos_o * cos_i).abs());
            let pdf = fr * vis / (4.0 * dot_om.abs());
            (f, pdf)
        } else {
            let denom = dot_im + dot_om / etap;
            let denom2 = denom * denom;
            if denom2.is_nan() || denom2 <= 0.0 {
                return (0.0, 0.0);
            }
            let t = 1.0 - fr;
            let mut f = t * d * g * (dot_im * dot_om).abs() / ((cos_o * cos_i).abs() * denom2);
            if mode == TransportMode::Radiance {
                // Radiance is compressed into the smaller solid angle of the denser medium.
                f /= etap * etap;
            }
            // Jacobian of the half-vector map for refraction: |wi·m| / (wi·m + wo·m/etap)².
            let pdf = t * vis * dot_im.abs() / denom2;
            (f, pdf)
        }
    }

    /// Samples `wi`: a visible normal for `wo`, then reflection with probability `F(wo·m)`
    /// (chosen with `uc`) or refraction. `None` when the result ends on the wrong side.
    pub fn sample(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<Vec3> {
        let m = self.ggx.sample_visible(wo, u);
        let fr = fresnel_dielectric(wo.dot(m), self.eta);
        if uc < fr {
            let wi = reflect(wo, m);
            (wi.z * wo.z > 0.0).then_some(wi)
        } else {
            let wi = refract(wo, m, self.eta)?;
            (wi.z * wo.z < 0.0).then_some(wi)
        }
    }
}

/// A smooth-interface sample: `wi`, the discrete probability of the choice and the lobe's
/// contribution `f |cos| / delta` (so the weight of the choice is contribution / probability).
pub(super) struct SmoothSample {
    pub wi: Vec3,
    pub prob: f32,
    pub contribution: f32,
}

/// Samples the smooth dielectric: reflect with probability `F`, refract with `1 - F` (exact
/// Fresnel; total internal reflection gives `F = 1`). `eta` = 1 is a pure pass-through.
pub(super) fn sample_smooth(wo: Vec3, eta: f32, uc: f32, mode: TransportMode) -> SmoothSample {
    let fr = fresnel_dielectric(wo.z, eta);
    if uc < fr {
        return SmoothSample {
            wi: Vec3::new(-wo.x, -wo.y, wo.z),
            prob: fr,
            contribution: fr,
        };
    }
    match refract(wo, Vec3::Z, eta) {
        Some(wi) => {
            let etap = relative_eta(eta, wo.z);
            let scale = match mode {
                TransportMode::Radiance => 1.0 / (etap * etap),
                TransportMode::Importance => 1.0,
            };
            SmoothSample {
                wi,
                prob: 1.0 - fr,
                contribution: (1.0 - fr) * scale,
            }
        }
        // Only reachable through rounding at the critical angle, where F is 1 up to an ulp:
        // reflect instead.
        None => SmoothSample {
            wi: Vec3::new(-wo.x, -wo.y, wo.z),
            prob: 1.0,
            contribution: 1.0,
        },
    }
}
