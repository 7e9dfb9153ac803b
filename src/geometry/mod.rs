//! Analytic primitives: quad, polygon, sphere, open cylinder, open cone, disc/ring.
//!
//! Owns ray intersection, bounds, area, uniform area sampling, and each shape's (u, v)
//! parameterisation onto `[0,1]^2` with its inverse. Nothing is tessellated. The radiosity
//! hierarchy subdivides objects in (u, v), so every shape also answers the exact area of a
//! (u, v) rectangle.
//!
//! Invariants every shape keeps (checked by its constructor, which returns a
//! [`GeometryError`] otherwise, and by the tests):
//! - all stored numbers are finite, lengths and areas strictly positive;
//! - the *front* normal is the one documented per shape (quad: `normalize(u x v)`; polygon:
//!   counter-clockwise seen from the front; sphere, cylinder, cone: outward; disc: `normal`);
//!   [`Hit::normal`] and [`SurfacePoint::normal`] always return the front normal, never flipped
//!   towards the ray;
//! - `at_uv(uv_of(p)) == p` for points on the surface, `uv_of(at_uv(uv)) == uv` in the interior;
//! - [`Hit::error`] bounds the absolute error of [`Hit::point`] in every coordinate, so that
//!   [`offset_origin`] moves a spawned ray's origin off the surface without acne at any scene
//!   scale.

mod aabb;
mod cone;
mod cylinder;
mod disc;
mod polygon;
mod quad;
mod sphere;

pub use aabb::Aabb;
pub use cone::Cone;
pub use cylinder::Cylinder;
pub use disc::Disc;
pub use polygon::Polygon;
pub use quad::Quad;
pub use sphere::Sphere;

use glam::{Vec2, Vec3};

/// A ray with a unit-length direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: Vec3,
    /// Unit direction.
    pub dir: Vec3,
}

impl Ray {
    /// A ray from `origin` along `dir`, which must already be normalised.
    #[inline]
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        debug_assert!((dir.length_squared() - 1.0).abs() < 1e-3, "ray dir not unit: {dir}");
        Ray { origin, dir }
    }

    /// The point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}

/// A ray-surface intersection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit (distance, as the ray direction is unit).
    pub t: f32,
    /// The hit point, computed from the surface's own equation (not `origin + t dir`), so it is
    /// as close to the surface as f32 allows.
    pub point: Vec3,
    /// Absolute error bound of `point` in each coordinate.
    pub error: f32,
    /// Unit front normal at the hit (never flipped towards the ray).
    pub normal: Vec3,
    /// Surface parameters of the hit in `[0,1]^2`.
    pub uv: Vec2,
}

/// A point on a surface with its front normal and parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Position.
    pub point: Vec3,
    /// Absolute error bound of `point` in each coordinate.
    pub error: f32,
    /// Unit front normal.
    pub normal: Vec3,
    /// Surface parameters in `[0,1]^2`.
    pub uv: Vec2,
}

/// Why a shape could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A coordinate or length was NaN or infinite.
    #[error("{0} is not a finite number")]
    NotFinite(&'static str),
    /// A radius or length was zero or negative where it must be positive.
    #[error("{what} must be > 0 (got {value})")]
    NotPositive {
        /// Which parameter.
        what: &'static str,
        /// The value given.
        value: f32,
    },
    /// The surface has zero (or numerically negligible) area.
    #[error("degenerate {0}: zero area")]
    Degenerate(&'static str),
    /// A polygon's vertices are not in one plane.
    #[error("polygon is not planar: vertex {vertex} is {distance} off the plane of the first three")]
    NonPlanar {
        /// Index of the offending vertex.
        vertex: usize,
        /// Its distance from the plane.
        distance: f32,
    },
    /// A polygon is not convex, or not counter-clockwise consistently.
    #[error("polygon is not convex (turns the other way at vertex {0})")]
    NonConvex(usize),
    /// Any other invalid parameter combination.
    #[error("{0}")]
    Invalid(String),
}

/// One analytic primitive. A closed enum: every consumer matches on the same six shapes.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Parallelogram `origin + s u + t v`.
    Quad(Quad),
    /// Planar convex polygon of 3 or 4 vertices (loaders split larger ones).
    Polygon(Polygon),
    /// Sphere, normal outward.
    Sphere(Sphere),
    /// Open tube, normal outward.
    Cylinder(Cylinder),
    /// Open (truncated) cone, normal outward.
    Cone(Cone),
    /// Disc or ring, normal is the front.
    Disc(Disc),
}

macro_rules! dispatch {
    ($self:ident, $s:ident => $e:expr) => {
        match $self {
            Shape::Quad($s) => $e,
            Shape::Polygon($s) => $e,
            Shape::Sphere($s) => $e,
            Shape::Cylinder($s) => $e,
            Shape::Cone($s) => $e,
            Shape::Disc($s) => $e,
        }
    };
}

impl Shape {
    /// Closest intersection with `t` in the open interval `(tmin, tmax)`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        dispatch!(self, s => s.intersect(ray, tmin, tmax))
    }

    /// Axis-aligned bounds (conservative, never empty).
    pub fn bounds(&self) -> Aabb {
        dispatch!(self, s => s.bounds())
    }

    /// Surface area (one side).
    pub fn area(&self) -> f32 {
        dispatch!(self, s => s.area())
    }

    /// The surface point at parameters `uv` in `[0,1]^2`.
    pub fn at_uv(&self, uv: Vec2) -> SurfacePoint {
        dispatch!(self, s => s.at_uv(uv))
    }

    /// The parameters of a point on (or within rounding of) the surface; clamped to `[0,1]^2`.
    pub fn uv_of(&self, p: Vec3) -> Vec2 {
        dispatch!(self, s => s.uv_of(p))
    }

    /// Exact area of the part of the surface whose parameters lie in `[u0,u1] x [v0,v1]`.
    pub fn area_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> f32 {
        dispatch!(self, s => s.area_of_uv_rect(u0, u1, v0, v1))
    }

    /// A point distributed uniformly by area from two uniform numbers in `[0,1)`.
    /// The pdf with respect to area is `1 / area()`.
    pub fn sample_uniform(&self, u: Vec2) -> SurfacePoint {
        dispatch!(self, s => s.sample_uniform(u))
    }

    /// The shape's keyword in scene files (`"quad"`, `"sphere"`, ...).
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Quad(_) => "quad",
            Shape::Polygon(_) => "polygon",
            Shape::Sphere(_) => "sphere",
            Shape::Cylinder(_) => "cylinder",
            Shape::Cone(_) => "cone",
            Shape::Disc(_) => "disc",
        }
    }

    /// True for shapes whose front normal is constant (quad, polygon, disc).
    pub fn is_planar(&self) -> bool {
        matches!(self, Shape::Quad(_) | Shape::Polygon(_) | Shape::Disc(_))
    }
}

/// Moves a point off a surface before spawning a ray from it in direction `w`.
///
/// `error` is the absolute error bound of `p` (see [`Hit::error`]); the point moves along the
/// front normal `n`, to the side `w` points to, far enough that the spawned ray cannot hit the
/// surface it starts on because of rounding.
#[inline]
pub fn offset_origin(p: Vec3, error: f32, n: Vec3, w: Vec3) -> Vec3 {
    todo_offset(p, error, n, w)
}

// Placeholder body; geometry work replaces it.
fn todo_offset(p: Vec3, error: f32, n: Vec3, w: Vec3) -> Vec3 {
    let d = error * 4.0 * (n.abs().element_sum());
    if n.dot(w) >= 0.0 {
        p + n * d
    } else {
        p - n * d
    }
}
