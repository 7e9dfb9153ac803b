//! Ray queries over a scene: the only user of obvhs.
//!
//! The BVH sees only bounding boxes and a `|ray, index|` callback; the analytic intersectors
//! of [`crate::geometry`] answer the callback. Light transport asks this module two
//! questions, [`Accel::intersect`] (closest hit) and [`Accel::occluded`] (is the segment
//! between two surface points blocked), and this module knows nothing of light.
//!
//! Invariant: `shapes[i]` is the shape of object `i` of the scene it was built from, and the
//! BVH indexes exactly those shapes.
//!
//! Scale: obvhs's CwBvh culls every node whose exit along the ray is closer than an *absolute*
//! 1e-4, which would lose hits near the ray origin (all of them in a scene 1e-3 across, and
//! those on millimetre details of a large scene). Two measures remove that tolerance:
//! the BVH lives in coordinates scaled by a power of two (exact in floating point) so that the
//! scene's largest coordinate is about 1024, and every ray given to obvhs starts
//! [`BVH_RAY_BACKOFF`] behind its real origin, so that no node the real ray can reach exits
//! before obvhs's threshold. The intersectors still test the real ray from `t = 0`.

use crate::geometry::{offset_origin, Aabb, Hit, Ray, Shape};
use crate::scene::{ObjectId, Scene};
use glam::{Vec3, Vec3A};
use obvhs::{
    cwbvh::{builder::build_cwbvh, CwBvh},
    ray::RayHit,
    Boundable, BvhBuildParams,
};
use std::time::Duration;

/// A hit on a scene object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneHit {
    /// The object hit.
    pub object: ObjectId,
    /// Where and how.
    pub hit: Hit,
}

struct Bounded(obvhs::aabb::Aabb);

impl Boundable for Bounded {
    fn aabb(&self) -> obvhs::aabb::Aabb {
        self.0
    }
}

/// How far behind the real origin (in scaled BVH units) rays given to obvhs start: more than
/// obvhs's 1e-4 node-culling threshold.
pub const BVH_RAY_BACKOFF: f32 = 4e-4;

/// The power of two that maps a scene whose largest coordinate is `max_abs` to about 1024.
fn bvh_scale(max_abs: f32) -> f32 {
    if !(max_abs.is_finite() && max_abs > 0.0) {
        return 1.0;
    }
    let k = (1024.0 / max_abs).log2().floor().clamp(-120.0, 120.0) as i32;
    2f32.powi(k)
}

fn to_obvhs(b: Aabb, scale: f32) -> obvhs::aabb::Aabb {
    // Pad degenerate (flat) boxes a little: a quad in the plane y = 0 has a zero-thickness
    // box, which slab tests handle but validation in obvhs treats as suspicious.
    let pad = (b.max_abs() * scale * 1e-6).max(f32::MIN_POSITIVE);
    obvhs::aabb::Aabb::new(
        Vec3A::from(b.min * scale - pad),
        Vec3A::from(b.max * scale + pad),
    )
}

/// A BVH over all objects of a scene.
pub struct Accel {
    bvh: CwBvh,
    shapes: Vec<Shape>,
    bounds: Aabb,
    /// World-to-BVH scale, a power of two (see the module doc).
    scale: f32,
}

impl Accel {
    /// Builds the accelerator over `scene`'s objects.
    pub fn build(scene: &Scene) -> Self {
        Self::from_shapes(scene.objects.iter().map(|o| o.shape.clone()).collect())
    }

    /// Builds the accelerator over bare shapes; object ids are indices into `shapes`.
    pub fn from_shapes(shapes: Vec<Shape>) -> Self {
        let bounds = shapes.iter().fold(Aabb::EMPTY, |b, s| b.union(s.bounds()));
        let scale = bvh_scale(bounds.max_abs());
        let boxes: Vec<Bounded> = shapes
            .iter()
            .map(|s| Bounded(to_obvhs(s.bounds(), scale)))
            .collect();
        let mut build_time = Duration::ZERO;
        let bvh = if boxes.is_empty() {
            CwBvh::default()
        } else {
            build_cwbvh(&boxes, BvhBuildParams::medium_build(), &mut build_time)
        };
        Accel {
            bvh,
            shapes,
            bounds,
            scale,
        }
    }

    /// The shapes, indexed by object id.
    pub fn shapes(&self) -> &[Shape] {
        &self.shapes
    }

    /// Bounds of everything.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// The ray in BVH coordinates, started [`BVH_RAY_BACKOFF`] early: there,
    /// `t_bvh = t * scale + BVH_RAY_BACKOFF`.
    fn obvhs_ray(&self, ray: &Ray, tmax: f32) -> obvhs::ray::Ray {
        obvhs::ray::Ray::new(
            Vec3A::from(ray.origin * self.scale - ray.dir * BVH_RAY_BACKOFF),
            Vec3A::from(ray.dir),
            0.0,
            tmax * self.scale + BVH_RAY_BACKOFF,
        )
    }

    /// BVH `t` of a world `t`.
    #[inline]
    fn bvh_t(&self, t: f32) -> f32 {
        t * self.scale + BVH_RAY_BACKOFF
    }

    /// Closest hit with `t` in `(0, tmax)`.
    pub fn intersect(&self, ray: &Ray, tmax: f32) -> Option<SceneHit> {
        if self.shapes.is_empty() {
            return None;
        }
        let mut best: Option<SceneHit> = None;
        // The bound in world units is tracked here rather than converted back from obvhs's
        // scaled t, so that `tmax` is honoured exactly.
        let mut t_best = tmax;
        let mut rh = RayHit::none();
        self.bvh
            .ray_traverse(self.obvhs_ray(ray, tmax), &mut rh, |_, i| {
                let id = self.bvh.primitive_indices[i];
                match self.shapes[id as usize].intersect(ray, 0.0, t_best) {
                    Some(hit) => {
                        t_best = hit.t;
                        best = Some(SceneHit {
                            object: ObjectId(id),
                            hit,
                        });
                        self.bvh_t(hit.t)
                    }
                    None => f32::INFINITY,
                }
            });
        best
    }

    /// True when anything blocks the ray within `(0, tmax)`.
    pub fn occluded_ray(&self, ray: &Ray, tmax: f32) -> bool {
        if self.shapes.is_empty() {
            return false;
        }
        !self
            .bvh
            .ray_traverse_miss(self.obvhs_ray(ray, tmax), |_, i| {
                let id = self.bvh.primitive_indices[i] as usize;
                // Only t is needed: any hit ends the traversal, so report a t obvhs accepts.
                match self.shapes[id].intersect_t(ray, 0.0, tmax) {
                    Some(_) => 0.0,
                    None => f32::INFINITY,
                }
            })
    }

    /// True when the segment between two surface points is blocked. Each end is given with its
    /// error bound and front normal so that both ends are moved off their surfaces first.
    pub fn occluded(&self, p0: Vec3, err0: f32, n0: Vec3, p1: Vec3, err1: f32, n1: Vec3) -> bool {
        let d = p1 - p0;
        let a = offset_origin(p0, err0, n0, d);
        let b = offset_origin(p1, err1, n1, -d);
        let seg = b - a;
        let len = seg.length();
        if len.is_nan() || len <= 0.0 {
            return false;
        }
        self.occluded_ray(&Ray::new(a, seg / len), len)
    }

    /// Closest hit by testing every shape: the reference the BVH is tested against.
    pub fn intersect_brute(&self, ray: &Ray, tmax: f32) -> Option<SceneHit> {
        let mut best: Option<SceneHit> = None;
        let mut t_best = tmax;
        for (i, s) in self.shapes.iter().enumerate() {
            if let Some(hit) = s.intersect(ray, 0.0, t_best) {
                t_best = hit.t;
                best = Some(SceneHit {
                    object: ObjectId(i as u32),
                    hit,
                });
            }
        }
        best
    }
}
