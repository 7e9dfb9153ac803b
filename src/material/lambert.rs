//! The Lambertian lobe in a local frame whose +z is the normal on the side of `wo`.
use crate::sampling::cosine_hemisphere;
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

/// `(f / rho, pdf)`: the unit-albedo Lambertian value and the cosine-sampling pdf. Zero when
/// `wi` is not on the side of `wo` (+z).
#[inline]
pub(super) fn eval_pdf(wi: Vec3) -> (f32, f32) {
    if wi.z <= 0.0 {
        (0.0, 0.0)
    } else {
        (FRAC_1_PI, wi.z * FRAC_1_PI)
    }
}

/// Cosine-weighted `wi` around +z.
#[inline]
pub(super) fn sample(u: Vec2) -> Vec3 {
    cosine_hemisphere(u)
}
