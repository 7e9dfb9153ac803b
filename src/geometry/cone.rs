//! Placeholder: the geometry work replaces this file.
use super::*;

/// Placeholder.
#[derive(Clone, Debug, PartialEq)]
pub struct Cone {}

#[allow(missing_docs, unused_variables)]
impl Cone {
    pub fn new(base: Vec3, base_radius: f32, top: Vec3, top_radius: f32) -> Result<Self, GeometryError> { todo!() }
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> { todo!() }
    pub fn bounds(&self) -> Aabb { todo!() }
    pub fn area(&self) -> f32 { todo!() }
    pub fn at_uv(&self, uv: Vec2) -> SurfacePoint { todo!() }
    pub fn uv_of(&self, p: Vec3) -> Vec2 { todo!() }
    pub fn area_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> f32 { todo!() }
    pub fn sample_uniform(&self, u: Vec2) -> SurfacePoint { todo!() }
}
