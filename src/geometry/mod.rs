//! Analytic primitives: quad, polygon, sphere, open cylinder, open cone, disc/ring.
//!
//! Owns ray intersection, bounds, area, uniform area sampling, and each shape's (u, v)
//! parameterisation onto `[0,1]^2` with its inverse. Nothing is tessellated. The radiosity
//! hierarchy subdivides objects in (u, v), so every shape also answers, for a (u, v) rectangle
//! (an *element*): its exact area, a conservative box, a cone holding its normals, and
//! uniform-by-area samples. Rectangles are clamped to `[0,1]^2` and their bounds put in order.
//!
//! Invariants every shape keeps (checked by its constructor, which returns a
//! [`GeometryError`] otherwise, and by the tests):
//! - all stored numbers are finite, lengths and areas strictly positive; `area()` is a finite
//!   f32 above `f32::MIN_POSITIVE`, `bounds()` are finite, and no length is below the f32
//!   resolution at the shape's position (nor below `1e-30`, at the origin);
//! - the *front* normal is the one documented per shape (quad: `normalize(u x v)`; polygon:
//!   counter-clockwise seen from the front; sphere, cylinder, cone: outward; disc: `normal`);
//!   [`Hit::normal`] and [`SurfacePoint::normal`] always return the front normal, never flipped
//!   towards the ray;
//! - `at_uv(uv_of(p)) == p` for points on the surface, `uv_of(at_uv(uv)) == uv` in the interior;
//! - [`Hit::error`] bounds the absolute error of [`Hit::point`] in every coordinate, so that
//!   [`offset_origin`] moves a spawned ray's origin off the surface without acne at any scene
//!   scale.
//! - [`Shape::intersect_t`] is [`Shape::intersect`] without the hit record: the same `t` and the
//!   same accept/reject decision, bit for bit (both run the same code up to the decision);
//! - for every rectangle `r` of `[0,1]^2`, `bounds_of_uv_rect(r)` contains every point `at_uv`
//!   returns in `r` (and equals `bounds()` for the whole domain), `normal_cone_of_uv_rect(r)`
//!   contains every normal there, and `sample_uv_rect(r, _)` stays in `r` with pdf
//!   `1 / area_of_uv_rect(r)` by area.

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
        debug_assert!(
            (dir.length_squared() - 1.0).abs() < 1e-3,
            "ray dir not unit: {dir}"
        );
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

impl SurfacePoint {
    /// The point `p`, evaluated in f64 by a shape of error scale `scale` (see
    /// [`rounding_error`]), rounded to f32 with its error bound.
    #[inline]
    fn rounded(p: DVec3, scale: f64, normal: Vec3, uv: Vec2) -> Self {
        let point = p.as_vec3();
        SurfacePoint {
            point,
            error: rounding_error(point, scale),
            normal,
            uv,
        }
    }

    /// The hit at ray parameter `t` on this point.
    #[inline]
    pub fn into_hit(self, t: f32) -> Hit {
        Hit {
            t,
            point: self.point,
            error: self.error,
            normal: self.normal,
            uv: self.uv,
        }
    }
}

/// Why a shape could not be built.
///
/// The `&'static str` of `NotFinite`, `NotPositive` and `Degenerate` names what is wrong as
/// `"<shape> <parameter>[ <detail>]"`, with the shape's scene keyword and the parameter spelled
/// as its scene-file key (`"cone base_radius"`, `"disc normal length"`): loaders rely on this
/// to point their error at the line of that key, and fall back to the object's line for
/// anything else.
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
    #[error("degenerate {0}")]
    Degenerate(&'static str),
    /// A polygon's vertices are not in one plane.
    #[error(
        "polygon is not planar: vertex {vertex} is {distance} off the plane of the first three"
    )]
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

    /// The `t` of [`Shape::intersect`]'s hit, without building the hit: the same value and the
    /// same hit-or-miss decision, bit for bit, at a fraction of the cost (no parameters, no
    /// normal, no projection onto the surface). For shadow rays.
    #[inline]
    pub fn intersect_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<f32> {
        dispatch!(self, s => s.intersect_t(ray, tmin, tmax))
    }

    /// Axis-aligned bounds (conservative, never empty).
    pub fn bounds(&self) -> Aabb {
        dispatch!(self, s => s.bounds())
    }

    /// Conservative, tight axis-aligned bounds of the part of the surface whose parameters lie
    /// in `[u0,u1] x [v0,v1]` (clamped to `[0,1]^2`, ends in either order): every point
    /// [`Shape::at_uv`] returns there is inside, and the whole domain gives exactly
    /// [`Shape::bounds`]. Each shape finds the extremes analytically (see the shapes' docs), so
    /// the box is exact up to a few ulps of padding.
    pub fn bounds_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> Aabb {
        dispatch!(self, s => s.bounds_of_uv_rect(u0, u1, v0, v1))
    }

    /// A cone `(axis, cos_half_angle)` holding every front normal of the part of the surface
    /// whose parameters lie in `[u0,u1] x [v0,v1]`: `axis` is unit and every normal `n` there
    /// has `axis . n >= cos_half_angle` (the half-angle may exceed 90 degrees, down to -1).
    /// Planar shapes return exactly `(normal, 1.0)`, their normal being the same f32 vector
    /// everywhere; curved ones widen the cone by [`NORMAL_CONE_SLACK`] in the cosine so that
    /// the test holds for the f32 normals they report.
    pub fn normal_cone_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> (Vec3, f32) {
        dispatch!(self, s => s.normal_cone_of_uv_rect(u0, u1, v0, v1))
    }

    /// A point distributed uniformly by area over the part of the surface whose parameters
    /// lie in `[u0,u1] x [v0,v1]`, from two uniform numbers in `[0,1)`; its pdf with respect to
    /// area is `1 / area_of_uv_rect(u0, u1, v0, v1)`, and its `uv` lies in the rectangle.
    pub fn sample_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32, u: Vec2) -> SurfacePoint {
        dispatch!(self, s => s.sample_uv_rect(u0, u1, v0, v1, u))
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
    // `p` lies within `error` of the surface in every coordinate, so its distance from the
    // surface along `n` is at most `error * (|n.x| + |n.y| + |n.z|)`. Moving twice that far
    // leaves a margin of at least that distance, which covers the rounding of `n` itself and
    // the (f64, far smaller) error of the intersection tests that will see the new origin.
    let d = 2.0 * error * n.abs().element_sum();
    let mut offset = n * d;
    if w.dot(n) < 0.0 {
        offset = -offset;
    }
    let po = p + offset;
    // `p + offset` is rounded to nearest, which may land back towards the surface by half an
    // ulp; stepping one ulp away from `p` makes each component at least the exact sum.
    Vec3::new(
        away(po.x, offset.x),
        away(po.y, offset.y),
        away(po.z, offset.z),
    )
}

/// `x` moved one ulp in the direction of `sign` (unchanged when `sign` is zero).
#[inline]
fn away(x: f32, sign: f32) -> f32 {
    if sign > 0.0 {
        x.next_up()
    } else if sign < 0.0 {
        x.next_down()
    } else {
        x
    }
}

// ---------------------------------------------------------------------------------------------
// Private helpers shared by the shapes. Every intersector converts its inputs to f64 (exactly)
// and does all its arithmetic there; only the final point, normal and parameters are rounded to
// f32. The surface a shape represents is therefore its f64 equation over the f32 inputs, and the
// only error of a reported point worth bounding is that final rounding.
// ---------------------------------------------------------------------------------------------

use glam::{DVec2, DVec3};
use std::f64::consts::TAU;

/// Relative tolerance on in-surface parameter tests at boundaries (quad and polygon edges, disc
/// rims, tube ends), so that a ray through the edge shared by two neighbouring pieces hits at
/// least one of them despite their independent f64 round-off. Far below anything visible.
const EDGE_EPS: f64 = 1e-9;

/// Absolute error bound of a point evaluated in f64 and rounded once to f32.
///
/// Rounding to nearest costs at most half an ulp, `2^-24 |x|`; `f32::EPSILON` (`2^-23`) doubles
/// that. The f64 evaluation itself is off by a few `1e-16` of `scale` (the magnitudes involved:
/// the shape's position plus its size); `1e-12 * scale` covers it with a wide margin and keeps
/// the bound strictly positive at the origin.
#[inline]
fn rounding_error(p: Vec3, scale: f64) -> f32 {
    let e = f32::EPSILON * p.abs().max_element() + (1e-12 * scale) as f32;
    e.max(f32::MIN_POSITIVE)
}

/// Ray parameter `t` as f32 if it lies in the open interval `(tmin, tmax)` *after* rounding, so
/// the interval holds for the value the caller sees.
#[inline]
fn accept_t(t: f64, tmin: f32, tmax: f32) -> Option<f32> {
    let t32 = t as f32;
    (t32 > tmin && t32 < tmax).then_some(t32)
}

/// Roots of `a t^2 + 2 b t + c = 0`, given `disc = b^2 - a c` (computed by the caller in the most
/// accurate form it has), in increasing order. Uses `q = -(b + sign(b) sqrt(disc))` so neither
/// root suffers cancellation; for `a == 0` one root is infinite and the other is the linear
/// solution `-c / 2b`. Non-finite roots are returned as such; callers reject them.
#[inline]
fn quadratic_roots(a: f64, b: f64, c: f64, disc: f64) -> Option<(f64, f64)> {
    if disc.is_nan() || disc < 0.0 {
        return None;
    }
    let q = -(b + disc.sqrt().copysign(b));
    if q == 0.0 {
        // b == 0 and disc == 0, hence a c == 0: a double root at 0 (or no equation at all).
        return (a != 0.0).then_some((0.0, 0.0));
    }
    let (t0, t1) = (q / a, c / q);
    Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
}

/// `atan2(y, x) / 2 pi` in `[0, 1]`.
#[inline]
fn angle_fraction(y: f64, x: f64) -> f32 {
    let mut u = y.atan2(x) * (1.0 / TAU);
    if u < 0.0 {
        u += 1.0;
    }
    (u as f32).clamp(0.0, 1.0)
}

/// An f64 orthonormal frame `(x, y, n)` with `x cross y = n`, where `n` is the unit direction
/// of `axis` and `x` is the first tangent of [`crate::sampling::frame`] re-orthogonalised in
/// f64 (so the documented angle origin is that of `frame`, to f32 precision).
fn frame64(axis: DVec3) -> (DVec3, DVec3, DVec3) {
    let n = axis.normalize();
    let (t, _) = crate::sampling::frame(n.as_vec3());
    let t = t.as_dvec3();
    let x = (t - n * n.dot(t)).normalize();
    let y = n.cross(x);
    (x, y, n)
}

/// Length of `[a, b]` clipped to `[0, 1]` (0 when empty).
#[inline]
fn clipped_len(a: f32, b: f32) -> f64 {
    let (a, b) = (a.clamp(0.0, 1.0) as f64, b.clamp(0.0, 1.0) as f64);
    (b - a).max(0.0)
}

/// A box holding every f32 rounding of points in the f64 box `[min, max]`, padded by the
/// rounding error bound so points reported by the shape always fall inside.
fn padded_bounds(min: DVec3, max: DVec3, scale: f64) -> Aabb {
    let (lo, hi) = (min.as_vec3(), max.as_vec3());
    let pad = 2.0 * rounding_error(lo.abs().max(hi.abs()), scale);
    Aabb::new(lo - Vec3::splat(pad), hi + Vec3::splat(pad))
}

/// Checks that every value is finite.
fn check_finite(values: &[f32], what: &'static str) -> Result<(), GeometryError> {
    if values.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(GeometryError::NotFinite(what))
    }
}

/// 2D cross product.
#[inline]
fn cross2(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Smallest length any shape may have, even at the origin: lengths stay normal f32 numbers
/// with eight decades to spare for the error bounds and offsets derived from them.
const MIN_LENGTH: f64 = 1e-30;

/// Smallest length that is meaningful at position magnitude `pos` in f32: a few ulps, and never
/// below [`MIN_LENGTH`]. Shapes smaller than this cannot be represented and are rejected as
/// degenerate.
#[inline]
fn min_length_at(pos: f64) -> f64 {
    (8.0 * f32::EPSILON as f64 * pos).max(MIN_LENGTH)
}

/// The check every constructor ends with, on the finished shape: its area must be a finite
/// f32 above `f32::MIN_POSITIVE` and its bounds finite. `huge` names the shape's area and
/// bounds for the `NotFinite` error, `tiny` the shape for the `Degenerate` one.
fn check_extent(
    area: f32,
    bounds: Aabb,
    huge: &'static str,
    tiny: &'static str,
) -> Result<(), GeometryError> {
    let finite_bounds = bounds.min.is_finite() && bounds.max.is_finite();
    if !area.is_finite() || !finite_bounds {
        return Err(GeometryError::NotFinite(huge));
    }
    if area <= f32::MIN_POSITIVE {
        return Err(GeometryError::Degenerate(tiny));
    }
    Ok(())
}

/// Half-extents along the world axes of a circle of `radius` with unit normal `n`: the circle
/// reaches `radius sqrt(1 - n_i^2)` along axis `i`.
#[inline]
fn circle_extent(n: DVec3, radius: f64) -> DVec3 {
    (DVec3::ONE - n * n).max(DVec3::ZERO).map(f64::sqrt) * radius
}

/// `v` in the orthonormal frame `(x, y, z)`.
#[inline]
fn in_frame(v: DVec3, x: DVec3, y: DVec3, z: DVec3) -> DVec3 {
    DVec3::new(x.dot(v), y.dot(v), z.dot(v))
}

/// Intersection of a ray with the plane through `origin` with unit normal `n`: the ray
/// parameter (accepted as by [`accept_t`]) and the hit point relative to `origin`, in f64.
/// Rays parallel to the plane miss.
#[inline]
fn plane_hit(ray: &Ray, origin: DVec3, n: DVec3, tmin: f32, tmax: f32) -> Option<(f32, DVec3)> {
    let o = ray.origin.as_dvec3();
    let d = ray.dir.as_dvec3();
    let denom = n.dot(d);
    if denom == 0.0 {
        return None;
    }
    // n . (origin - o) rather than a stored plane offset minus n . o: no cancellation between
    // two large numbers when the plane and the ray origin are both far from the world origin.
    let t = n.dot(origin - o) / denom;
    let t32 = accept_t(t, tmin, tmax)?;
    Some((t32, o + d * t - origin))
}

/// The first root, among `t0 <= t1` of a tube or cone about the z axis of a local frame, that
/// lies in `(tmin, tmax)` and between heights 0 and `h` (within [`EDGE_EPS`]): its ray
/// parameter (accepted as by [`accept_t`]) and the point of the ray there, in the frame.
///
/// `o` and `d` are the ray's origin and direction in that frame; the roots are parameters
/// along `o + t d`, and `shift` is added to them to give the parameter along the caller's ray.
/// Every accept/reject decision of the intersector is made here, so that
/// `intersect_t` (which stops here) and `intersect` (which goes on to [`axial_projection`])
/// agree exactly.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn first_axial_t(
    (t0, t1): (f64, f64),
    shift: f64,
    o: DVec3,
    d: DVec3,
    h: f64,
    tmin: f32,
    tmax: f32,
) -> Option<(f32, DVec3)> {
    let (zlo, zhi) = (-EDGE_EPS * h, h * (1.0 + EDGE_EPS));
    for t in [t0, t1] {
        let Some(t32) = accept_t(t + shift, tmin, tmax) else {
            continue;
        };
        let z = o.z + d.z * t;
        if !(z >= zlo && z <= zhi) {
            continue;
        }
        return Some((t32, DVec3::new(o.x + d.x * t, o.y + d.y * t, z)));
    }
    None
}

/// The projection of the local point `p` (from [`first_axial_t`]) onto a surface of revolution
/// about the z axis of height `h`: the angle `(cos, sin)` of `p` around the axis (angle 0 on
/// the axis itself) and its height clamped to `[0, h]`.
#[inline]
fn axial_projection(p: DVec3, h: f64) -> (f64, f64, f64) {
    let pr = p.x.hypot(p.y);
    let (c, s) = if pr > 0.0 {
        (p.x / pr, p.y / pr)
    } else {
        (1.0, 0.0)
    };
    (c, s, p.z.clamp(0.0, h))
}

// ---------------------------------------------------------------------------------------------
// Helpers of the per-element queries (bounds, normal cones and samples of (u, v) rectangles).
// ---------------------------------------------------------------------------------------------

/// How much curved shapes widen their normal cones, in the cosine of the half-angle: it covers
/// the rounding of the f32 normals the shapes report and of the f32 axis (a few `1e-8` each).
pub const NORMAL_CONE_SLACK: f32 = 1e-6;

/// The rectangle `[u0,u1] x [v0,v1]` clamped to `[0,1]^2`, each range in increasing order.
/// NaNs become 0 (rectangles come from the hierarchy's arithmetic, never from the user).
#[inline]
fn uv_rect(u0: f32, u1: f32, v0: f32, v1: f32) -> [f32; 4] {
    let c = |x: f32| if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    let (u0, u1, v0, v1) = (c(u0), c(u1), c(v0), c(v1));
    [u0.min(u1), u0.max(u1), v0.min(v1), v0.max(v1)]
}

/// True when the (clamped) rectangle is the whole domain `[0,1]^2`.
#[inline]
fn is_whole([u0, u1, v0, v1]: [f32; 4]) -> bool {
    u0 == 0.0 && u1 == 1.0 && v0 == 0.0 && v1 == 1.0
}

/// `a + (b - a) t` for `a <= b` and `t` in `[0, 1]`, in f64 (exact difference), kept in
/// `[a, b]` after rounding to f32.
#[inline]
fn lerp_in(a: f32, b: f32, t: f32) -> f32 {
    let x = a as f64 + (b as f64 - a as f64) * t as f64;
    (x as f32).clamp(a, b)
}

/// The point of the rectangle at fractions `u` in `[0,1)^2` of its sides (a uniform point of
/// the rectangle for uniform `u`).
#[inline]
fn lerp_rect([u0, u1, v0, v1]: [f32; 4], u: Vec2) -> Vec2 {
    Vec2::new(lerp_in(u0, u1, u.x), lerp_in(v0, v1, u.y))
}

/// Minimum and maximum of `a cos t + b sin t` over `t` in `[t0, t1]` (`t0 <= t1`): the values
/// at the ends, and `+-hypot(a, b)` where the peak (`t = atan2(b, a)`) or the trough (half a
/// turn on) falls inside, modulo a full turn. Ends are evaluated as `sin_cos` of `t0`, `t1`,
/// exactly as the shapes' `at_uv` evaluates angles.
fn cos_sin_range(a: f64, b: f64, t0: f64, t1: f64) -> (f64, f64) {
    let f = |t: f64| {
        let (s, c) = t.sin_cos();
        a * c + b * s
    };
    let (f0, f1) = (f(t0), f(t1));
    let (mut lo, mut hi) = (f0.min(f1), f0.max(f1));
    let amp = a.hypot(b);
    if amp > 0.0 {
        let peak = b.atan2(a);
        // Whether peak + k 2 pi lies in [t0, t1] for some integer k.
        let hits = |x: f64| x + TAU * ((t0 - x) / TAU).ceil() <= t1;
        if hits(peak) {
            hi = amp;
        }
        if hits(peak + 0.5 * TAU) {
            lo = -amp;
        }
    }
    (lo, hi)
}

/// Bounds of a patch of a surface of revolution: the points `c + rho (x cos phi + y sin phi) +
/// a z` for `phi` in `[phi0, phi1]` and `(rho, z)` on the segment from `g0` to `g1` (a disc
/// sector, a band of a tube or cone), `(x, y, a)` orthonormal.
///
/// Exact: along each world axis `i` the coordinate is `c_i + rho g_i(phi) + a_i z` with
/// `g_i = x_i cos phi + y_i sin phi`. For fixed `(rho, z)` it is affine in `g_i`, which takes
/// every value of `[min g_i, max g_i]` ([`cos_sin_range`]); for fixed `phi` it is affine along
/// the segment. So the extremes are among the four combinations of the ends of both.
#[allow(clippy::too_many_arguments)]
fn revolved_bounds(
    c: DVec3,
    (x, y, a): (DVec3, DVec3, DVec3),
    (phi0, phi1): (f64, f64),
    g0: (f64, f64),
    g1: (f64, f64),
    scale: f64,
) -> Aabb {
    let (mut lo, mut hi) = (DVec3::ZERO, DVec3::ZERO);
    for i in 0..3 {
        let (gmin, gmax) = cos_sin_range(x[i], y[i], phi0, phi1);
        let (mut l, mut h) = (f64::INFINITY, f64::NEG_INFINITY);
        for (rho, z) in [g0, g1] {
            for g in [gmin, gmax] {
                let p = c[i] + rho * g + a[i] * z;
                l = l.min(p);
                h = h.max(p);
            }
        }
        lo[i] = l;
        hi[i] = h;
    }
    padded_bounds(lo, hi, scale)
}

/// The cone of the normals `n_rad (x cos phi + y sin phi) + n_ax a` (unit, `(x, y, a)`
/// orthonormal) for `phi` in `[phi0, phi1]`: an arc of a circle of directions about `a`.
///
/// With `w` half the angular width and `m` the middle direction, for `w < 90` degrees the
/// smallest cone is the one through both ends of the arc: axis `normalize(n_rad cos w m +
/// n_ax a)` (the mean of the two ends) and cosine `hypot(n_rad cos w, n_ax)`; every
/// intermediate normal is closer to that axis than the ends are. Wider arcs take the cone about
/// `+-a` (the side of `n_ax`) of cosine `|n_ax|`, which holds the whole circle and meets the
/// first one at `w = 90` degrees.
fn revolved_normal_cone(
    (x, y, a): (DVec3, DVec3, DVec3),
    n_rad: f64,
    n_ax: f64,
    (phi0, phi1): (f64, f64),
) -> (Vec3, f32) {
    let w = 0.5 * (phi1 - phi0);
    let cw = w.cos();
    let (axis, cos) = if cw > 0.0 {
        let (s, c) = (0.5 * (phi0 + phi1)).sin_cos();
        let v = (x * c + y * s) * (n_rad * cw) + a * n_ax;
        (v.normalize(), (n_rad * cw).hypot(n_ax))
    } else if n_ax >= 0.0 {
        (a, n_ax)
    } else {
        (-a, -n_ax)
    };
    widened_cone(axis, cos)
}

/// The cone `(axis, cos)` in f32, widened by [`NORMAL_CONE_SLACK`].
#[inline]
fn widened_cone(axis: DVec3, cos: f64) -> (Vec3, f32) {
    let cos = (cos.min(1.0) - NORMAL_CONE_SLACK as f64).max(-1.0);
    (axis.normalize().as_vec3(), cos as f32)
}

/// `t` in `[0, 1]` distributed with the density proportional to `(1 - t) d0 + t d1`
/// (`d0, d1 >= 0`) from `xi` in `[0, 1)`: the inverse of the quadratic CDF in the rationalised
/// form `xi (d0 + d1) / (d0 + sqrt((1 - xi) d0^2 + xi d1^2))`, without cancellation and exact
/// for `d0 == d1`. A zero density (`d0 == d1 == 0`) is taken as constant.
#[inline]
fn sample_linear(xi: f64, d0: f64, d1: f64) -> f64 {
    if d0 == d1 {
        return xi;
    }
    let den = d0 + ((1.0 - xi) * d0 * d0 + xi * d1 * d1).sqrt();
    if den > 0.0 {
        (xi * (d0 + d1) / den).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod testutil;

#[cfg(test)]
mod tests {
    use super::*;

    /// Every shape kind (two for polygons and discs) at `size`, centred at the origin.
    fn all_at(size: f32) -> Vec<(&'static str, Result<Vec<Shape>, GeometryError>)> {
        let one = |r: Result<Shape, GeometryError>| r.map(|s| vec![s]);
        let (x, y, z) = (Vec3::X * size, Vec3::Y * size, Vec3::Z * size);
        let hexagon: Vec<Vec3> = (0..6)
            .map(|i| {
                let (s, c) = (i as f32 * std::f32::consts::TAU / 6.0).sin_cos();
                x * c + y * s
            })
            .collect();
        vec![
            (
                "quad",
                one(Quad::new(-(x + y) * 0.5, x, y).map(Shape::Quad)),
            ),
            (
                "polygon",
                one(Polygon::new(&[-x, -y, x, y]).map(Shape::Polygon)),
            ),
            (
                "split polygon",
                Polygon::split_convex(&hexagon)
                    .map(|v| v.into_iter().map(Shape::Polygon).collect()),
            ),
            (
                "sphere",
                one(Sphere::new(Vec3::ZERO, size).map(Shape::Sphere)),
            ),
            (
                "cylinder",
                one(Cylinder::new(-z * 0.5, z * 0.5, size).map(Shape::Cylinder)),
            ),
            (
                "cone",
                one(Cone::new(-z * 0.5, size, z * 0.5, 0.0).map(Shape::Cone)),
            ),
            (
                "disc",
                one(Disc::new(Vec3::ZERO, Vec3::Z, size, 0.0).map(Shape::Disc)),
            ),
            (
                "ring",
                one(Disc::new(Vec3::ZERO, Vec3::ONE, size, 0.5 * size).map(Shape::Disc)),
            ),
        ]
    }

    /// Built shapes keep the documented invariants; rejected ones say why with `Degenerate` or
    /// `NotFinite`. Returns how many kinds were built and how many rejected.
    fn check_at(size: f32) -> (usize, usize) {
        let (mut built, mut rejected) = (0, 0);
        for (kind, r) in all_at(size) {
            match r {
                Ok(shapes) => {
                    assert!(!shapes.is_empty(), "{kind} at size {size}: no pieces");
                    for s in shapes {
                        let a = s.area();
                        assert!(
                            a.is_finite() && a > f32::MIN_POSITIVE,
                            "{kind} at size {size}: area {a}"
                        );
                        let b = s.bounds();
                        assert!(
                            b.is_valid() && b.min.is_finite() && b.max.is_finite(),
                            "{kind} at size {size}: bounds {b:?}"
                        );
                        let sp = s.at_uv(Vec2::splat(0.5));
                        assert!(
                            sp.point.is_finite() && b.contains(sp.point),
                            "{kind} {size}"
                        );
                        assert!(sp.error.is_finite() && sp.error > 0.0, "{kind} {size}");
                        let whole = s.area_of_uv_rect(0.0, 1.0, 0.0, 1.0);
                        assert!(whole.is_finite() && whole > 0.0, "{kind} {size}: {whole}");
                    }
                    built += 1;
                }
                Err(GeometryError::Degenerate(_) | GeometryError::NotFinite(_)) => rejected += 1,
                Err(e) => panic!("{kind} at size {size}: unexpected error {e:?}"),
            }
        }
        (built, rejected)
    }

    #[test]
    fn extreme_sizes_at_the_origin() {
        let kinds = all_at(1.0).len();
        // Representable sizes are all accepted.
        for size in [1e-18, 1e-6, 1.0, 1e6, 1e18] {
            assert_eq!(check_at(size), (kinds, 0), "size {size}");
        }
        // At 1e19 the area of some shapes (4 pi r^2 > f32::MAX) overflows; from 1e20 on, of
        // every shape. Tiny shapes have areas that underflow f32.
        let (built, rejected) = check_at(1e19);
        assert!(built > 0 && rejected > 0, "{built} {rejected}");
        for size in [1e20, 1e25, 1e30, 1e-25, 1e-30, 1e-35, 1e-38] {
            assert_eq!(check_at(size), (0, kinds), "size {size}");
        }
        // The reported errors name the shape.
        assert_eq!(
            Sphere::new(Vec3::ZERO, 1e19),
            Err(GeometryError::NotFinite("sphere area or bounds"))
        );
        assert_eq!(
            Sphere::new(Vec3::ZERO, 1e-25),
            Err(GeometryError::Degenerate(
                "sphere (area below the f32 range)"
            ))
        );
        // Bounds beyond the f32 range (a radius that f32 resolves there is also huge).
        assert_eq!(
            Sphere::new(Vec3::splat(3e38), 1e33),
            Err(GeometryError::NotFinite("sphere area or bounds"))
        );
        // The length floor applies at the origin: a unit-area quad with an edge of 1e-31.
        assert!(matches!(
            Quad::new(Vec3::ZERO, Vec3::X * 1e-31, Vec3::Y * 1e31),
            Err(GeometryError::Degenerate(_))
        ));
        assert!(matches!(
            Cylinder::new(Vec3::ZERO, Vec3::Z * 1e31, 1e-31),
            Err(GeometryError::Degenerate(_))
        ));
    }
}
