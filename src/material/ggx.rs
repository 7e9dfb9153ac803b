//! The GGX (Trowbridge-Reitz) microfacet distribution, isotropic, and the F = 1 reflection
//! lobe built on it.
//!
//! Everything here works in a local shading frame whose +z axis is the (macro) normal.
//! Masking-shadowing is Smith's *height-correlated* form `G2 = 1 / (1 + Λ(wo) + Λ(wi))`
//! (Heitz 2014), which is symmetric in its arguments (so the lobe is reciprocal) and loses
//! less energy than the separable product `G1(wo) G1(wi)`.
//! Sampling draws visible normals (Heitz 2018), so the sampled `wi` is weighted by
//! `G2 / G1(wo)` only: low variance even at grazing incidence.
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// An isotropic GGX distribution with roughness `alpha` (> 0).
#[derive(Clone, Copy, Debug)]
pub(super) struct Ggx {
    pub alpha: f32,
}

impl Ggx {
    /// Normal distribution `D(m)`; zero for normals below the macro surface.
    ///
    /// Written as `α² / (π (1 + cos²θ (α² - 1))²)`, which avoids the `tan θ` of the textbook
    /// form and so stays finite at `θ = 90°` and exact at `α = 1` (constant `1/π`).
    #[inline]
    pub fn d(&self, m: Vec3) -> f32 {
        if m.z <= 0.0 {
            return 0.0;
        }
        let a2 = self.alpha * self.alpha;
        let t = 1.0 + m.z * m.z * (a2 - 1.0);
        a2 / (PI * t * t)
    }

    /// Smith's auxiliary function `Λ(w) = (sqrt(1 + α² tan²θ) - 1) / 2`. Depends on `|cos θ|`
    /// only, so it serves directions on either side of the surface.
    #[inline]
    pub fn lambda(&self, w: Vec3) -> f32 {
        let z2 = w.z * w.z;
        if z2 <= 0.0 {
            return f32::INFINITY;
        }
        let xy2 = (w.x * w.x + w.y * w.y).max(0.0);
        // sqrt(1 + α² tan²θ) = sqrt(cos²θ + α² sin²θ) / |cos θ|, no division inside the root.
        let root = (z2 + self.alpha * self.alpha * xy2).sqrt() / w.z.abs();
        0.5 * (root - 1.0).max(0.0)
    }

    /// Smith masking of one direction.
    #[inline]
    pub fn g1(&self, w: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(w))
    }

    /// Height-correlated masking-shadowing of a direction pair.
    #[inline]
    pub fn g2(&self, wo: Vec3, wi: Vec3) -> f32 {
        1.0 / (1.0 + self.lambda(wo) + self.lambda(wi))
    }

    /// Density of visible normals seen from `wo`, `D_wo(m) = G1(wo) max(0, wo·m) D(m) /
    /// |cos θo|`, with `wo` taken on the side of the surface it lies on (the distribution is
    /// symmetric, so a direction below is treated as its mirror image through the origin).
    #[inline]
    pub fn visible_pdf(&self, wo: Vec3, m: Vec3) -> f32 {
        let wo_up = if wo.z < 0.0 { -wo } else { wo };
        let cos_om = wo_up.dot(m);
        if cos_om <= 0.0 || wo_up.z <= 0.0 {
            return 0.0;
        }
        self.g1(wo_up) * cos_om * self.d(m) / wo_up.z
    }

    /// Samples a visible normal from `D_wo` (Heitz 2018, "Sampling the GGX distribution of
    /// visible normals"). `wo` may lie on either side; the result always has `m.z > 0`.
    pub fn sample_visible(&self, wo: Vec3, u: Vec2) -> Vec3 {
        let wo_up = if wo.z < 0.0 { -wo } else { wo };
        // Stretch to the configuration where the microsurface is the hemisphere of radius 1.
        let vh = Vec3::new(self.alpha * wo_up.x, self.alpha * wo_up.y, wo_up.z).normalize();
        let len2 = vh.x * vh.x + vh.y * vh.y;
        let t1 = if len2 > 0.0 {
            Vec3::new(-vh.y, vh.x, 0.0) / len2.sqrt()
        } else {
            Vec3::X
        };
        let t2 = vh.cross(t1);
        // Uniform point on the disc, then squeeze the half hidden behind the hemisphere.
        let r = u.x.sqrt();
        let phi = 2.0 * PI * u.y;
        let p1 = r * phi.cos();
        let mut p2 = r * phi.sin();
        let s = 0.5 * (1.0 + vh.z);
        p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * p2;
        let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * vh;
        // Unstretch; the clamp keeps the normal strictly above the surface.
        Vec3::new(self.alpha * nh.x, self.alpha * nh.y, nh.z.max(1e-6)).normalize()
    }

    /// The F = 1 reflection lobe: `(f, pdf)` for `wo`, `wi` both in the upper hemisphere
    /// (callers flip to the side of `wo`). `pdf` is that of [`Ggx::sample_reflection`].
    pub fn reflection(&self, wo: Vec3, wi: Vec3) -> (f32, f32) {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return (0.0, 0.0);
        }
        let h = wo + wi;
        let len2 = h.length_squared();
        if len2 <= 0.0 {
            return (0.0, 0.0);
        }
        let h = h / len2.sqrt();
        let d = self.d(h);
        let f = d * self.g2(wo, wi) / (4.0 * wo.z * wi.z);
        // D_wo(h) / (4 wo·h) with D_wo = G1 (wo·h) D / cos θo: the wo·h cancels.
        let pdf = self.g1(wo) * d / (4.0 * wo.z);
        (f, pdf)
    }

    /// Samples `wi` for the reflection lobe by mirroring `wo` about a visible normal. `None`
    /// when the mirrored direction goes below the surface (possible for rough surfaces).
    pub fn sample_reflection(&self, wo: Vec3, u: Vec2) -> Option<Vec3> {
        let m = self.sample_visible(wo, u);
        let wi = super::reflect(wo, m);
        (wi.z > 0.0).then_some(wi)
    }
}
