//! Parallelogram `origin + s u + t v`, `(s, t)` in `[0,1]^2`.
use super::*;

/// A parallelogram `origin + s u + t v` with `(s, t)` in `[0,1]^2`.
///
/// Front normal `normalize(u x v)`; parameters `uv = (s, t)`, an affine and therefore
/// equal-area map.
#[derive(Clone, Debug, PartialEq)]
pub struct Quad {
    origin: Vec3,
    u: Vec3,
    v: Vec3,
    normal: Vec3,
    area: f32,
    // f64 copies for the intersector and the parametric evaluation.
    o64: DVec3,
    u64: DVec3,
    v64: DVec3,
    n64: DVec3,
    /// Dual vectors: `s = du . (p - origin)`, `t = dv . (p - origin)` for in-plane `p`.
    du: DVec3,
    dv: DVec3,
    /// Magnitude of the numbers involved, for error bounds.
    scale: f64,
}

impl Quad {
    /// The parallelogram spanned by `u` and `v` at `origin`.
    ///
    /// Rejects non-finite input and zero-area parallelograms (a zero edge, or edges parallel to
    /// within `1e-6` rad, or edges too short to be resolved in f32 at the quad's position, and
    /// never shorter than `1e-30`), and quads whose area or bounds are not finite f32 numbers or
    /// whose area is below `f32::MIN_POSITIVE`.
    pub fn new(origin: Vec3, u: Vec3, v: Vec3) -> Result<Self, GeometryError> {
        check_finite(&origin.to_array(), "quad origin")?;
        check_finite(&u.to_array(), "quad u")?;
        check_finite(&v.to_array(), "quad v")?;
        let (o64, u64, v64) = (origin.as_dvec3(), u.as_dvec3(), v.as_dvec3());
        let c = u64.cross(v64);
        let (lu, lv, lc) = (u64.length(), v64.length(), c.length());
        let pos = o64.abs().max_element();
        // Relative tests: the sine of the angle between the edges, and the edge lengths against
        // the f32 resolution at the quad's position. Both are scale-invariant.
        if lc <= 1e-6 * lu * lv || lu <= min_length_at(pos) || lv <= min_length_at(pos) {
            return Err(GeometryError::Degenerate("quad (zero area)"));
        }
        let n64 = c / lc;
        let inv = 1.0 / (lc * lc);
        let q = Quad {
            origin,
            u,
            v,
            normal: n64.as_vec3(),
            area: lc as f32,
            o64,
            u64,
            v64,
            n64,
            du: v64.cross(c) * inv,
            dv: c.cross(u64) * inv,
            scale: pos + lu + lv,
        };
        check_extent(
            q.area(),
            q.bounds(),
            "quad area or bounds",
            "quad (area below the f32 range)",
        )?;
        Ok(q)
    }

    /// The corner at `(s, t) = (0, 0)`.
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// The edge vector along `s`.
    pub fn u(&self) -> Vec3 {
        self.u
    }

    /// The edge vector along `t`.
    pub fn v(&self) -> Vec3 {
        self.v
    }

    /// The unit front normal `normalize(u x v)`.
    pub fn normal(&self) -> Vec3 {
        self.normal
    }

    /// The four corners in order `(0,0), (1,0), (1,1), (0,1)`.
    pub fn corners(&self) -> [Vec3; 4] {
        [
            self.point64(0.0, 0.0).as_vec3(),
            self.point64(1.0, 0.0).as_vec3(),
            self.point64(1.0, 1.0).as_vec3(),
            self.point64(0.0, 1.0).as_vec3(),
        ]
    }

    #[inline]
    fn point64(&self, s: f64, t: f64) -> DVec3 {
        self.o64 + self.u64 * s + self.v64 * t
    }

    /// The surface point at `(s, t)` in `[0,1]^2`, reporting parameters `uv`.
    #[inline]
    fn surface(&self, s: f64, t: f64, uv: Vec2) -> SurfacePoint {
        SurfacePoint::rounded(self.point64(s, t), self.scale, self.normal, uv)
    }

    /// The ray parameter and plane coordinates `(s, t)` of the hit with `t` in `(tmin, tmax)`,
    /// after every accept/reject test: the part [`Quad::intersect`] and [`Quad::intersect_t`]
    /// share.
    #[inline(always)]
    fn hit_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, f64, f64)> {
        let (t32, rel) = plane_hit(ray, self.o64, self.n64, tmin, tmax)?;
        let s = self.du.dot(rel);
        let r = self.dv.dot(rel);
        let lo = -EDGE_EPS;
        let hi = 1.0 + EDGE_EPS;
        if !(s >= lo && s <= hi && r >= lo && r <= hi) {
            return None;
        }
        Some((t32, s, r))
    }

    /// Closest intersection with `t` in the open interval `(tmin, tmax)`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let (t32, s, r) = self.hit_t(ray, tmin, tmax)?;
        let (s, r) = (s.clamp(0.0, 1.0), r.clamp(0.0, 1.0));
        // The point from the parametric form: on the plane to f64 precision.
        Some(
            self.surface(s, r, Vec2::new(s as f32, r as f32))
                .into_hit(t32),
        )
    }

    /// The `t` of [`Quad::intersect`]'s hit (bit for bit), without building the hit.
    #[inline]
    pub fn intersect_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<f32> {
        self.hit_t(ray, tmin, tmax).map(|h| h.0)
    }

    /// Axis-aligned bounds of the four corners (padded by the rounding error).
    pub fn bounds(&self) -> Aabb {
        let c = [
            self.point64(0.0, 0.0),
            self.point64(1.0, 0.0),
            self.point64(1.0, 1.0),
            self.point64(0.0, 1.0),
        ];
        let (lo, hi) = c[1..]
            .iter()
            .fold((c[0], c[0]), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        padded_bounds(lo, hi, self.scale)
    }

    /// Surface area `|u x v|`.
    pub fn area(&self) -> f32 {
        self.area
    }

    /// The point `origin + s u + t v` at `uv = (s, t)` (clamped to `[0,1]^2`).
    pub fn at_uv(&self, uv: Vec2) -> SurfacePoint {
        let uv = uv.clamp(Vec2::ZERO, Vec2::ONE);
        self.surface(uv.x as f64, uv.y as f64, uv)
    }

    /// `(s, t)` of the projection of `p` onto the plane, clamped to `[0,1]^2`.
    pub fn uv_of(&self, p: Vec3) -> Vec2 {
        let rel = p.as_dvec3() - self.o64;
        Vec2::new(
            (self.du.dot(rel) as f32).clamp(0.0, 1.0),
            (self.dv.dot(rel) as f32).clamp(0.0, 1.0),
        )
    }

    /// Exact area of the `[u0,u1] x [v0,v1]` part (the map is affine).
    pub fn area_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> f32 {
        (self.area as f64 * clipped_len(u0, u1) * clipped_len(v0, v1)) as f32
    }

    /// Uniform point by area: the map is affine, so uniform `(s, t)` is uniform by area.
    pub fn sample_uniform(&self, u: Vec2) -> SurfacePoint {
        self.at_uv(u)
    }

    /// Bounds of the `[u0,u1] x [v0,v1]` part: a parallelogram, so those of its four corners
    /// (exact, padded by the rounding error).
    pub fn bounds_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> Aabb {
        let r = uv_rect(u0, u1, v0, v1);
        if is_whole(r) {
            return self.bounds();
        }
        let [u0, u1, v0, v1] = r.map(f64::from);
        let c = [
            self.point64(u0, v0),
            self.point64(u1, v0),
            self.point64(u1, v1),
            self.point64(u0, v1),
        ];
        let (lo, hi) = c[1..]
            .iter()
            .fold((c[0], c[0]), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        padded_bounds(lo, hi, self.scale)
    }

    /// `(normal, 1.0)`: the front normal is constant.
    pub fn normal_cone_of_uv_rect(&self, _u0: f32, _u1: f32, _v0: f32, _v1: f32) -> (Vec3, f32) {
        (self.normal, 1.0)
    }

    /// Uniform point by area in the `[u0,u1] x [v0,v1]` part: the map is affine, so this is
    /// `at_uv` of the point of the rectangle at fractions `u`.
    pub fn sample_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32, u: Vec2) -> SurfacePoint {
        self.at_uv(lerp_rect(uv_rect(u0, u1, v0, v1), u))
    }
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use super::*;

    fn unit() -> Quad {
        // The unit square in z = 1, front +z.
        Quad::new(Vec3::new(0.0, 0.0, 1.0), Vec3::X, Vec3::Y).unwrap()
    }

    #[test]
    fn known_hit() {
        let q = Quad::new(
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 4.0),
        )
        .unwrap();
        // u x v = (2,0,0) x (0,0,4) = (0,-8,0): front is -y.
        assert!(q.normal().abs_diff_eq(-Vec3::Y, 1e-7));
        let r = Ray::new(Vec3::new(1.5, 10.0, 4.0), -Vec3::Y);
        let h = q.intersect(&r, 0.0, f32::INFINITY).unwrap();
        assert!((h.t - 8.0).abs() < 1e-6);
        assert!(h.point.abs_diff_eq(Vec3::new(1.5, 2.0, 4.0), 1e-6));
        assert!(h.uv.abs_diff_eq(Vec2::new(0.25, 0.25), 1e-7));
        assert_eq!(h.normal, q.normal());
        assert!(h.error > 0.0 && h.error < 1e-5);
        // From behind: same normal, never flipped.
        let r = Ray::new(Vec3::new(1.5, -10.0, 4.0), Vec3::Y);
        let h = q.intersect(&r, 0.0, f32::INFINITY).unwrap();
        assert!((h.t - 12.0).abs() < 1e-5);
        assert_eq!(h.normal, q.normal());
        assert!((q.area() - 8.0).abs() < 1e-6);
    }

    #[test]
    fn misses_parallel_grazing_and_interval() {
        let q = unit();
        let down = -Vec3::Z;
        // Outside the parallelogram.
        assert!(q
            .intersect(&Ray::new(Vec3::new(1.01, 0.5, 2.0), down), 0.0, 10.0)
            .is_none());
        assert!(q
            .intersect(&Ray::new(Vec3::new(0.5, -0.01, 2.0), down), 0.0, 10.0)
            .is_none());
        // Pointing away.
        assert!(q
            .intersect(&Ray::new(Vec3::new(0.5, 0.5, 2.0), Vec3::Z), 0.0, 10.0)
            .is_none());
        // Parallel, in the plane and above it.
        assert!(q
            .intersect(&Ray::new(Vec3::new(-1.0, 0.5, 1.0), Vec3::X), 0.0, 10.0)
            .is_none());
        assert!(q
            .intersect(&Ray::new(Vec3::new(-1.0, 0.5, 1.1), Vec3::X), 0.0, 10.0)
            .is_none());
        // Grazing: nearly parallel, still a hit with the right t.
        let d = Vec3::new(1.0, 0.0, -1e-4).normalize();
        let o = Vec3::new(0.5, 0.5, 1.0) - d * 100.0;
        let h = q.intersect(&Ray::new(o, d), 0.0, f32::INFINITY).unwrap();
        // The exact answer for the rounded ray: a z error of an ulp moves the hit by 1e4 ulps.
        let (o64, d64) = (o.as_dvec3(), d.as_dvec3());
        let t = (1.0 - o64.z) / d64.z;
        let p = o64 + d64 * t;
        assert!((h.t as f64 - t).abs() < 1e-5 * t, "{} vs {t}", h.t);
        assert!(h
            .point
            .as_dvec3()
            .abs_diff_eq(DVec3::new(p.x, p.y, 1.0), 1e-6));
        assert_eq!(h.point.z, 1.0);
        // Open interval (tmin, tmax).
        let r = Ray::new(Vec3::new(0.5, 0.5, 2.0), down);
        assert!(q.intersect(&r, 0.0, 1.0).is_none());
        assert!(q.intersect(&r, 1.0, 2.0).is_none());
        assert!(q.intersect(&r, 0.5, 1.5).is_some());
        // Edges are inclusive.
        assert!(q
            .intersect(&Ray::new(Vec3::new(1.0, 1.0, 2.0), down), 0.0, 10.0)
            .is_some());
    }

    #[test]
    fn rejects_bad_input() {
        let nan = Vec3::new(f32::NAN, 0.0, 0.0);
        let inf = Vec3::new(0.0, f32::INFINITY, 0.0);
        assert!(matches!(
            Quad::new(nan, Vec3::X, Vec3::Y),
            Err(GeometryError::NotFinite(_))
        ));
        assert!(matches!(
            Quad::new(Vec3::ZERO, inf, Vec3::Y),
            Err(GeometryError::NotFinite(_))
        ));
        assert!(matches!(
            Quad::new(Vec3::ZERO, Vec3::X, nan),
            Err(GeometryError::NotFinite(_))
        ));
        let deg = Err(GeometryError::Degenerate("quad (zero area)"));
        assert_eq!(Quad::new(Vec3::ZERO, Vec3::ZERO, Vec3::Y), deg);
        assert_eq!(Quad::new(Vec3::ZERO, Vec3::X, Vec3::ZERO), deg);
        assert_eq!(Quad::new(Vec3::ZERO, Vec3::X, Vec3::X * -3.0), deg);
        assert_eq!(
            Quad::new(Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1e-8, 0.0)),
            deg
        );
        // Scale-invariant: tiny but well-shaped quads are fine, as are huge ones.
        assert!(Quad::new(Vec3::ZERO, Vec3::X * 1e-4, Vec3::Y * 1e-4).is_ok());
        assert!(Quad::new(Vec3::splat(1e4), Vec3::X * 1e4, Vec3::Y * 1e4).is_ok());
        // An edge below the f32 resolution at its position.
        assert_eq!(Quad::new(Vec3::splat(1e4), Vec3::X * 1e-6, Vec3::Y), deg);
    }

    fn random_quad(rng: &mut Rng, size: f32, offset: Vec3) -> Quad {
        loop {
            let u = rand_dir(rng) * size * (0.3 + rng.next_f32());
            let v = rand_dir(rng) * size * (0.3 + rng.next_f32());
            if u.cross(v).length() > 0.2 * u.length() * v.length() {
                return Quad::new(offset + rand_dir(rng) * size * 0.5, u, v).unwrap();
            }
        }
    }

    #[test]
    fn common_properties() {
        let mut rng = Rng::new(11, 0);
        for i in 0..3 {
            let q = random_quad(&mut rng, 1.0, Vec3::ZERO);
            check_common(&Shape::Quad(q.clone()), 100 + i, &|p| {
                plane_distance(p, q.origin(), q.normal())
            });
        }
        for (i, &(size, offset)) in COMMON_SCALES.iter().enumerate() {
            let q = random_quad(&mut rng, size, offset);
            check_common(&Shape::Quad(q.clone()), 110 + i as u64, &|p| {
                plane_distance(p, q.origin(), q.normal())
            });
        }
    }

    #[test]
    fn hit_error_bounds_the_distance_to_the_surface() {
        let mut rng = Rng::new(14, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let q = random_quad(&mut rng, size, offset);
            // The exact plane of the f32 inputs, in f64.
            let n = q.u().as_dvec3().cross(q.v().as_dvec3()).normalize();
            let o = q.origin().as_dvec3();
            let dist = move |p: Vec3| (p.as_dvec3() - o).dot(n).abs();
            check_hit_error(&Shape::Quad(q), 15 + i as u64, size, &dist);
        }
    }

    #[test]
    fn no_self_intersection_at_any_scale() {
        let mut rng = Rng::new(12, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let q = random_quad(&mut rng, size, offset);
            check_self_intersection(&Shape::Quad(q), 200 + i as u64, size, &|_, _, _| {
                Expect::None
            });
        }
    }

    #[test]
    fn enum_dispatch_matches() {
        let mut rng = Rng::new(13, 0);
        let q = random_quad(&mut rng, 1.0, Vec3::ZERO);
        check_dispatch(&Shape::Quad(q.clone()), 300, &|r, a, b| {
            q.intersect(r, a, b)
        });
    }

    #[test]
    fn uv_rect_queries() {
        let mut rng = Rng::new(90, 0);
        for (i, &(size, offset)) in RECT_SCALES.iter().enumerate() {
            let q = random_quad(&mut rng, size, offset);
            check_uv_rects(&Shape::Quad(q), 91 + i as u64);
        }
        let q = Quad::new(Vec3::ZERO, Vec3::X * 2.0, Vec3::Y).unwrap();
        let b = q.bounds_of_uv_rect(0.25, 0.5, 0.5, 1.0);
        assert!(b.min.abs_diff_eq(Vec3::new(0.5, 0.5, 0.0), 1e-6), "{b:?}");
        assert!(b.max.abs_diff_eq(Vec3::new(1.0, 1.0, 0.0), 1e-6), "{b:?}");
        assert_eq!(q.normal_cone_of_uv_rect(0.0, 0.5, 0.0, 0.5), (Vec3::Z, 1.0));
        let sp = q.sample_uv_rect(0.5, 1.0, 0.0, 0.5, Vec2::new(0.5, 0.5));
        assert!(sp.point.abs_diff_eq(Vec3::new(1.5, 0.25, 0.0), 1e-6));
    }

    #[test]
    fn intersect_t_matches_intersect() {
        let mut rng = Rng::new(92, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let q = random_quad(&mut rng, size, offset);
            check_intersect_t(&Shape::Quad(q), 93 + i as u64);
        }
    }
}
