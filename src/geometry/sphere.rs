//! Sphere with outward normal and Archimedes' equal-area parameterisation.
use super::*;

/// A sphere, front normal outward.
///
/// Parameters (equal-area, Archimedes): `u = phi / 2 pi` with `phi` the azimuth around the
/// world +z axis through the centre, measured from world +x towards +y; `v = (1 - cos theta) / 2`
/// with `theta` the polar angle from world +z, so `v = 0` is the top (+z) pole and `v = 1` the
/// bottom. `area_of_uv_rect = area * du * dv`, and uniform `(u, v)` is uniform by area.
#[derive(Clone, Debug, PartialEq)]
pub struct Sphere {
    center: Vec3,
    radius: f32,
    c64: DVec3,
    r64: f64,
    scale: f64,
}

impl Sphere {
    /// The sphere of `radius > 0` around `center`.
    ///
    /// Rejects non-finite input, radii `<= 0`, radii below the f32 resolution at the
    /// centre's position (a few ulps of its largest coordinate, and at least `1e-30`), and
    /// spheres whose area or bounds are not finite f32 numbers or whose area is below
    /// `f32::MIN_POSITIVE`.
    pub fn new(center: Vec3, radius: f32) -> Result<Self, GeometryError> {
        check_finite(&center.to_array(), "sphere center")?;
        check_finite(&[radius], "sphere radius")?;
        if radius <= 0.0 {
            return Err(GeometryError::NotPositive {
                what: "sphere radius",
                value: radius,
            });
        }
        let c64 = center.as_dvec3();
        let pos = c64.abs().max_element();
        if (radius as f64) <= min_length_at(pos) {
            return Err(GeometryError::Degenerate(
                "sphere (radius below f32 resolution)",
            ));
        }
        let s = Sphere {
            center,
            radius,
            c64,
            r64: radius as f64,
            scale: pos + radius as f64,
        };
        check_extent(
            s.area(),
            s.bounds(),
            "sphere area or bounds",
            "sphere (area below the f32 range)",
        )?;
        Ok(s)
    }

    /// The centre.
    pub fn center(&self) -> Vec3 {
        self.center
    }

    /// The radius.
    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// The surface point, error and normal in direction `n` (unit, relative to the centre).
    #[inline]
    fn surface(&self, n: DVec3, uv: Vec2) -> SurfacePoint {
        SurfacePoint::rounded(self.c64 + n * self.r64, self.scale, n.as_vec3(), uv)
    }

    /// `(u, v)` of the unit direction `n`.
    #[inline]
    fn uv_of_dir(n: DVec3) -> Vec2 {
        let rho2 = n.x * n.x + n.y * n.y;
        // 1 - z cancels near the top pole; (x^2 + y^2) / (1 + z) is the same number there.
        let v = if n.z > 0.0 {
            0.5 * rho2 / (1.0 + n.z)
        } else {
            0.5 * (1.0 - n.z)
        };
        Vec2::new(angle_fraction(n.y, n.x), (v as f32).clamp(0.0, 1.0))
    }

    /// The hit with `t` in `(tmin, tmax)` after every accept/reject test: its ray parameter and
    /// the (unprojected) point of the ray relative to the centre; the part
    /// [`Sphere::intersect`] and [`Sphere::intersect_t`] share.
    #[inline(always)]
    fn hit_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, DVec3)> {
        let o = ray.origin.as_dvec3() - self.c64;
        let d = ray.dir.as_dvec3();
        let a = d.length_squared();
        let b = o.dot(d);
        // b^2 - a c computed as a (r^2 - |l|^2) with l the closest approach of the line to the
        // centre: no cancellation for distant origins (pbrt-v4's form).
        let l = o - d * (b / a);
        let disc = a * (self.r64 - l.length()) * (self.r64 + l.length());
        // c = |o|^2 - r^2 as a product, accurate when the origin is near the surface: that is
        // what keeps the near root's sign right for spawned rays.
        let lo = o.length();
        let c = (lo - self.r64) * (lo + self.r64);
        let (t0, t1) = quadratic_roots(a, b, c, disc)?;
        let t = [t0, t1]
            .into_iter()
            .find_map(|t| accept_t(t, tmin, tmax).map(|t32| (t, t32)));
        let (t, t32) = t?;
        Some((t32, o + d * t))
    }

    /// Closest intersection with `t` in the open interval `(tmin, tmax)`; from inside, the far
    /// root.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let (t32, p) = self.hit_t(ray, tmin, tmax)?;
        // Project the hit onto the sphere: c + r normalize(p - c).
        let n = p.normalize();
        Some(self.surface(n, Self::uv_of_dir(n)).into_hit(t32))
    }

    /// The `t` of [`Sphere::intersect`]'s hit (bit for bit), without building the hit.
    #[inline]
    pub fn intersect_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<f32> {
        self.hit_t(ray, tmin, tmax).map(|h| h.0)
    }

    /// Axis-aligned bounds `center +- radius` (padded by the rounding error).
    pub fn bounds(&self) -> Aabb {
        let r = DVec3::splat(self.r64);
        padded_bounds(self.c64 - r, self.c64 + r, self.scale)
    }

    /// Surface area `4 pi r^2`.
    pub fn area(&self) -> f32 {
        (2.0 * TAU * self.r64 * self.r64) as f32
    }

    /// The surface point at `uv` (clamped to `[0,1]^2`).
    pub fn at_uv(&self, uv: Vec2) -> SurfacePoint {
        let uv = uv.clamp(Vec2::ZERO, Vec2::ONE);
        let (u, v) = (uv.x as f64, uv.y as f64);
        let (sp, cp) = (TAU * u).sin_cos();
        let (cos_t, sin_t) = Self::polar(v);
        self.surface(DVec3::new(sin_t * cp, sin_t * sp, cos_t), uv)
    }

    /// Parameters of the direction from the centre to `p` (the centre itself maps to
    /// `(0, 0.5)`).
    pub fn uv_of(&self, p: Vec3) -> Vec2 {
        let q = p.as_dvec3() - self.c64;
        let len = q.length();
        if len == 0.0 || len.is_nan() {
            return Vec2::new(0.0, 0.5);
        }
        Self::uv_of_dir(q / len)
    }

    /// Exact area of the `[u0,u1] x [v0,v1]` part: `area * du * dv` (equal-area map).
    pub fn area_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> f32 {
        (2.0 * TAU * self.r64 * self.r64 * clipped_len(u0, u1) * clipped_len(v0, v1)) as f32
    }

    /// Uniform point by area; the map is equal-area, so this is `at_uv(u)`.
    pub fn sample_uniform(&self, u: Vec2) -> SurfacePoint {
        self.at_uv(u)
    }

    /// `(cos theta, sin theta)` of the polar angle at `v`, as [`Sphere::at_uv`] computes them.
    #[inline]
    fn polar(v: f64) -> (f64, f64) {
        // sin(theta) from v directly: sqrt(1 - cos^2) would cancel near both poles.
        (1.0 - 2.0 * v, 2.0 * (v * (1.0 - v)).max(0.0).sqrt())
    }

    /// Bounds of the `[u0,u1] x [v0,v1]` part: the point is `c + r (sin theta cos phi,
    /// sin theta sin phi, cos theta)` with `phi` and `theta` ranging independently, so `z`
    /// spans the `cos theta` of the two `v` ends, and `x` (`y`) is the product of `sin theta`
    /// (at the `v` ends, or 1 if the equator is inside) with `cos phi` (`sin phi`) over the
    /// angle range (`cos_sin_range`): the extremes are among the products of the ends of both
    /// ranges. Exact, padded by the rounding error.
    pub fn bounds_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> Aabb {
        let r = uv_rect(u0, u1, v0, v1);
        if is_whole(r) {
            return self.bounds();
        }
        let [u0, u1, v0, v1] = r.map(f64::from);
        let ((c0, s0), (c1, s1)) = (Self::polar(v0), Self::polar(v1));
        let smin = s0.min(s1);
        let smax = if v0 <= 0.5 && 0.5 <= v1 {
            1.0
        } else {
            s0.max(s1)
        };
        let phi = (TAU * u0, TAU * u1);
        let range = |(gmin, gmax): (f64, f64)| {
            let p = [smin * gmin, smin * gmax, smax * gmin, smax * gmax];
            let lo = p.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (lo, hi)
        };
        let (x0, x1) = range(cos_sin_range(1.0, 0.0, phi.0, phi.1));
        let (y0, y1) = range(cos_sin_range(0.0, 1.0, phi.0, phi.1));
        // cos theta decreases with v.
        let lo = self.c64 + DVec3::new(x0, y0, c1) * self.r64;
        let hi = self.c64 + DVec3::new(x1, y1, c0) * self.r64;
        padded_bounds(lo, hi, self.scale)
    }

    /// The cone of the outward normals (the directions from the centre) of the `[u0,u1] x
    /// [v0,v1]` part: the best of three axes, each with the exact minimum of `axis . n` over
    /// the patch.
    ///
    /// - The middle direction `m` (polar angle and azimuth halfway along both ranges): along a
    ///   parallel `m . n` decreases away from `m`'s azimuth, so the minimum lies on the two
    ///   meridian edges (equal by symmetry), where `m . n = cos theta cos theta_m + sin theta
    ///   sin theta_m cos w` (`w` half the azimuth range) is a sinusoid in `theta`
    ///   (`cos_sin_range`).
    /// - `+z` and `-z`: `cos theta` is monotone in `v`, minimal at the ends; these win for
    ///   bands that go most of the way round.
    pub fn normal_cone_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> (Vec3, f32) {
        let [u0, u1, v0, v1] = uv_rect(u0, u1, v0, v1).map(f64::from);
        let ((c0, s0), (c1, s1)) = (Self::polar(v0), Self::polar(v1));
        let (th0, th1) = (s0.atan2(c0), s1.atan2(c1));
        let thm = 0.5 * (th0 + th1);
        let (phm, w) = (TAU * 0.5 * (u0 + u1), TAU * 0.5 * (u1 - u0));
        let (sm, cm) = thm.sin_cos();
        let (sp, cp) = phm.sin_cos();
        let m = DVec3::new(sm * cp, sm * sp, cm);
        let m_cos = cos_sin_range(cm, sm * w.cos(), th0, th1).0;
        // +z: min cos theta = cos theta at v1; -z: min -cos theta = -cos theta at v0.
        let best = [(m, m_cos), (DVec3::Z, c1), (-DVec3::Z, -c0)]
            .into_iter()
            .fold((m, f64::NEG_INFINITY), |b, c| if c.1 > b.1 { c } else { b });
        widened_cone(best.0, best.1)
    }

    /// Uniform point by area in the `[u0,u1] x [v0,v1]` part: the map is equal-area, so this
    /// is `at_uv` of the point of the rectangle at fractions `u`.
    pub fn sample_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32, u: Vec2) -> SurfacePoint {
        self.at_uv(lerp_rect(uv_rect(u0, u1, v0, v1), u))
    }
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use super::*;

    fn sphere_dist(s: &Sphere) -> impl Fn(Vec3) -> f64 + '_ {
        move |p| ((p.as_dvec3() - s.center().as_dvec3()).length() - s.radius() as f64).abs()
    }

    /// The far side of the sphere for a ray spawned at `o` in direction `w`.
    fn chord(s: &Sphere, o: Vec3, n: Vec3, w: Vec3) -> Expect {
        let q = o.as_dvec3() - s.center().as_dvec3();
        let wd = w.as_dvec3();
        let r = s.radius() as f64;
        let rts = roots(
            wd.length_squared(),
            2.0 * q.dot(wd),
            q.length_squared() - r * r,
        );
        expect_from_roots(n, w, q.length() - r, rts, &|_| Some(true))
    }

    #[test]
    fn known_hits() {
        let s = Sphere::new(Vec3::new(1.0, 2.0, 3.0), 2.0).unwrap();
        // From outside along -x towards the centre: hits the +x side at t = 10 - 2.
        let r = Ray::new(Vec3::new(11.0, 2.0, 3.0), -Vec3::X);
        let h = s.intersect(&r, 0.0, f32::INFINITY).unwrap();
        assert!((h.t - 8.0).abs() < 1e-6);
        assert!(h.point.abs_diff_eq(Vec3::new(3.0, 2.0, 3.0), 1e-6));
        assert!(h.normal.abs_diff_eq(Vec3::X, 1e-7));
        assert!(h.uv.abs_diff_eq(Vec2::new(0.0, 0.5), 1e-6) || (h.uv.x - 1.0).abs() < 1e-6);
        assert!(h.error > 0.0 && h.error < 1e-5);
        // The top pole from above: v = 0; the bottom from below: v = 1.
        let h = s
            .intersect(&Ray::new(Vec3::new(1.0, 2.0, 10.0), -Vec3::Z), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 5.0).abs() < 1e-6 && h.uv.y.abs() < 1e-7 && h.normal.z > 0.999_999);
        let h = s
            .intersect(&Ray::new(Vec3::new(1.0, 2.0, -10.0), Vec3::Z), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 11.0).abs() < 1e-5 && (h.uv.y - 1.0).abs() < 1e-7);
        // +y side: azimuth pi/2.
        let h = s
            .intersect(&Ray::new(Vec3::new(1.0, 9.0, 3.0), -Vec3::Y), 0.0, 100.0)
            .unwrap();
        assert!(h.uv.abs_diff_eq(Vec2::new(0.25, 0.5), 1e-6), "{}", h.uv);
        // From the centre (inside): the far root, normal still outward.
        let h = s
            .intersect(&Ray::new(s.center(), Vec3::Y), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 2.0).abs() < 1e-6 && h.normal.abs_diff_eq(Vec3::Y, 1e-6));
        // From an off-centre inside point.
        let o = Vec3::new(1.0, 2.0, 4.0);
        let h = s.intersect(&Ray::new(o, Vec3::X), 0.0, 100.0).unwrap();
        assert!((h.t - 3f32.sqrt()).abs() < 1e-6);
        assert!((h.point - s.center()).length() - 2.0 < 1e-6);
        assert!((s.area() - 16.0 * std::f32::consts::PI).abs() < 1e-4);
    }

    #[test]
    fn misses_grazing_and_interval() {
        let s = Sphere::new(Vec3::ZERO, 1.0).unwrap();
        // Passing beside, pointing away.
        assert!(s
            .intersect(&Ray::new(Vec3::new(-5.0, 1.001, 0.0), Vec3::X), 0.0, 100.0)
            .is_none());
        assert!(s
            .intersect(&Ray::new(Vec3::new(5.0, 0.0, 0.0), Vec3::X), 0.0, 100.0)
            .is_none());
        // Grazing just inside the silhouette: two close roots near x = 0.
        let h = s
            .intersect(&Ray::new(Vec3::new(-5.0, 0.9999, 0.0), Vec3::X), 0.0, 100.0)
            .unwrap();
        let half = (1.0f64 - 0.9999f32 as f64 * 0.9999f32 as f64).sqrt() as f32;
        assert!(
            (h.t - (5.0 - half)).abs() < 1e-5,
            "{} vs {}",
            h.t,
            5.0 - half
        );
        assert!((h.point.length() - 1.0).abs() < 1e-6);
        // Exactly tangent: a double root at x = 0 (or a miss); never a hit elsewhere.
        if let Some(h) = s.intersect(&Ray::new(Vec3::new(-5.0, 1.0, 0.0), Vec3::X), 0.0, 100.0) {
            assert!((h.t - 5.0).abs() < 1e-3);
        }
        // The open interval picks the far root when the near one is excluded.
        let r = Ray::new(Vec3::new(-5.0, 0.0, 0.0), Vec3::X);
        let h = s.intersect(&r, 0.0, 100.0).unwrap();
        assert!((h.t - 4.0).abs() < 1e-6);
        let h = s.intersect(&r, 4.0, 100.0).unwrap();
        assert!((h.t - 6.0).abs() < 1e-6 && h.normal.x > 0.999);
        assert!(s.intersect(&r, 0.0, 4.0).is_none());
        assert!(s.intersect(&r, 6.0, 100.0).is_none());
        assert!(s.intersect(&r, 4.5, 6.0).is_none());
        // Distant tiny sphere: precise hit from far away.
        let tiny = Sphere::new(Vec3::new(0.0, 0.0, 1e4), 0.05).unwrap();
        let h = tiny
            .intersect(&Ray::new(Vec3::ZERO, Vec3::Z), 0.0, f32::INFINITY)
            .unwrap();
        assert!((h.t - (1e4 - 0.05)).abs() < 1e-3);
        let d = Vec3::new(0.0, 0.049, 1e4).normalize();
        assert!(tiny
            .intersect(&Ray::new(Vec3::ZERO, d), 0.0, f32::INFINITY)
            .is_some());
        let d = Vec3::new(0.0, 0.051, 1e4).normalize();
        assert!(tiny
            .intersect(&Ray::new(Vec3::ZERO, d), 0.0, f32::INFINITY)
            .is_none());
    }

    #[test]
    fn rejects_bad_input() {
        let nan = Vec3::new(0.0, f32::NAN, 0.0);
        assert_eq!(
            Sphere::new(nan, 1.0),
            Err(GeometryError::NotFinite("sphere center"))
        );
        assert_eq!(
            Sphere::new(Vec3::ZERO, f32::INFINITY),
            Err(GeometryError::NotFinite("sphere radius"))
        );
        assert_eq!(
            Sphere::new(Vec3::ZERO, f32::NAN),
            Err(GeometryError::NotFinite("sphere radius"))
        );
        for r in [0.0, -1.0, -0.0] {
            assert!(matches!(
                Sphere::new(Vec3::ZERO, r),
                Err(GeometryError::NotPositive { .. })
            ));
        }
        assert!(matches!(
            Sphere::new(Vec3::splat(1e4), 1e-5),
            Err(GeometryError::Degenerate(_))
        ));
        assert!(Sphere::new(Vec3::ZERO, 1e-6).is_ok());
    }

    #[test]
    fn common_properties() {
        let s = Sphere::new(Vec3::new(0.3, -0.2, 0.1), 0.8).unwrap();
        check_common(&Shape::Sphere(s.clone()), 1, &sphere_dist(&s));
        for (i, &(size, offset)) in COMMON_SCALES.iter().enumerate() {
            let c = offset + Vec3::new(0.3, -0.2, 0.1) * size;
            let s = Sphere::new(c, 0.8 * size).unwrap();
            check_common(&Shape::Sphere(s.clone()), 2 + i as u64, &sphere_dist(&s));
        }
    }

    #[test]
    fn hit_error_bounds_the_distance_to_the_surface() {
        let mut rng = Rng::new(5, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let s = Sphere::new(offset + rand_dir(&mut rng) * size, size).unwrap();
            check_hit_error(
                &Shape::Sphere(s.clone()),
                6 + i as u64,
                size,
                &sphere_dist(&s),
            );
        }
    }

    #[test]
    fn no_self_intersection_at_any_scale() {
        let mut rng = Rng::new(7, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let s = Sphere::new(offset + rand_dir(&mut rng) * size * 0.3, size).unwrap();
            check_self_intersection(
                &Shape::Sphere(s.clone()),
                20 + i as u64,
                2.0 * size,
                &|o, n, w| chord(&s, o, n, w),
            );
        }
    }

    #[test]
    fn enum_dispatch_matches() {
        let s = Sphere::new(Vec3::new(1.0, 0.0, -1.0), 0.7).unwrap();
        check_dispatch(&Shape::Sphere(s.clone()), 9, &|r, a, b| {
            s.intersect(r, a, b)
        });
    }

    #[test]
    fn uv_rect_queries() {
        for (i, &(size, offset)) in RECT_SCALES.iter().enumerate() {
            let c = offset + Vec3::new(0.3, -0.2, 0.1) * size;
            let s = Sphere::new(c, 0.8 * size).unwrap();
            check_uv_rects(&Shape::Sphere(s), 100 + i as u64);
        }
        // The octant x, y, z >= 0 is u in [0, 1/4], v in [0, 1/2]: its box is [c, c + r].
        let s = Sphere::new(Vec3::new(1.0, 2.0, 3.0), 2.0).unwrap();
        let b = s.bounds_of_uv_rect(0.0, 0.25, 0.0, 0.5);
        assert!(b.min.abs_diff_eq(s.center(), 1e-5) && b.max.abs_diff_eq(s.center() + 2.0, 1e-5));
        // A band around the equator, all the way round: the normals are within 90 degrees of
        // +-z at best; the cone of the band v in [0.5, 0.75] (from the equator to 60 degrees
        // south) about -z has cosine 0.
        let (axis, cos) = s.normal_cone_of_uv_rect(0.0, 1.0, 0.5, 0.75);
        assert!(
            axis.abs_diff_eq(-Vec3::Z, 1e-6) && cos.abs() < 2e-6,
            "{axis} {cos}"
        );
        // The top cap v < 1/4 (60 degrees from the pole): the cone about +z of 60 degrees.
        let (axis, cos) = s.normal_cone_of_uv_rect(0.0, 1.0, 0.0, 0.25);
        assert!(
            axis.abs_diff_eq(Vec3::Z, 1e-6) && (cos - 0.5).abs() < 2e-6,
            "{axis} {cos}"
        );
        // A small patch on the equator facing +y: about +y, half-angle ~ half its diagonal.
        let (axis, cos) = s.normal_cone_of_uv_rect(0.24, 0.26, 0.49, 0.51);
        let half = (0.02 * std::f32::consts::PI).hypot(0.02);
        assert!(axis.abs_diff_eq(Vec3::Y, 1e-6), "{axis}");
        assert!((cos.acos() - half).abs() < 1e-3, "{cos} vs {}", half.cos());
        // The whole sphere: every direction.
        assert!(s.normal_cone_of_uv_rect(0.0, 1.0, 0.0, 1.0).1 <= -0.999);
    }

    #[test]
    fn intersect_t_matches_intersect() {
        let mut rng = Rng::new(106, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let s = Sphere::new(offset + rand_dir(&mut rng) * size * 0.3, size).unwrap();
            check_intersect_t(&Shape::Sphere(s), 107 + i as u64);
        }
    }
}
