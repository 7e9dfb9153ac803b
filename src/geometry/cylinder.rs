//! Open tube (no caps) with outward normal.
use super::*;

/// An open cylinder (tube without caps) of `radius` around the segment from `base` to `top`;
/// front normal outward.
///
/// Parameters (equal-area): `u = phi / 2 pi` with `phi` measured in the frame
/// [`crate::sampling::frame`]`(axis) = (x, y)`, `axis = normalize(top - base)`, from `x`
/// (see [`Cylinder::tangent`]) towards `y`, counter-clockwise seen from the top; `v` is the
/// height fraction from `base` (0) to `top` (1).
#[derive(Clone, Debug, PartialEq)]
pub struct Cylinder {
    base: Vec3,
    top: Vec3,
    radius: f32,
    axis: Vec3,
    tangent: Vec3,
    b64: DVec3,
    x64: DVec3,
    y64: DVec3,
    a64: DVec3,
    h64: f64,
    r64: f64,
    scale: f64,
}

impl Cylinder {
    /// The tube of `radius` from `base` to `top`.
    ///
    /// Rejects non-finite input, `radius <= 0`, `base == top` (or an axis shorter than the f32
    /// resolution at its position, or than `1e-30`), radii below that resolution, and tubes
    /// whose area or bounds are not finite f32 numbers or whose area is below
    /// `f32::MIN_POSITIVE`.
    pub fn new(base: Vec3, top: Vec3, radius: f32) -> Result<Self, GeometryError> {
        check_finite(&base.to_array(), "cylinder base")?;
        check_finite(&top.to_array(), "cylinder top")?;
        check_finite(&[radius], "cylinder radius")?;
        if radius <= 0.0 {
            return Err(GeometryError::NotPositive {
                what: "cylinder radius",
                value: radius,
            });
        }
        let (b64, t64) = (base.as_dvec3(), top.as_dvec3());
        let pos = b64.abs().max(t64.abs()).max_element();
        let h = (t64 - b64).length();
        if h <= min_length_at(pos) {
            return Err(GeometryError::Degenerate("cylinder (base == top)"));
        }
        let r = radius as f64;
        if r <= min_length_at(pos) {
            return Err(GeometryError::Degenerate(
                "cylinder (radius below f32 resolution)",
            ));
        }
        let (x64, y64, a64) = frame64(t64 - b64);
        let c = Cylinder {
            base,
            top,
            radius,
            axis: a64.as_vec3(),
            tangent: x64.as_vec3(),
            b64,
            x64,
            y64,
            a64,
            h64: h,
            r64: r,
            scale: pos + r + h,
        };
        check_extent(
            c.area(),
            c.bounds(),
            "cylinder area or bounds",
            "cylinder (area below the f32 range)",
        )?;
        Ok(c)
    }

    /// The centre of the `v = 0` end.
    pub fn base(&self) -> Vec3 {
        self.base
    }

    /// The centre of the `v = 1` end.
    pub fn top(&self) -> Vec3 {
        self.top
    }

    /// The radius.
    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// Unit axis direction from base to top.
    pub fn axis(&self) -> Vec3 {
        self.axis
    }

    /// The unit direction (perpendicular to the axis) of angle 0 (`u = 0`).
    pub fn tangent(&self) -> Vec3 {
        self.tangent
    }

    /// Distance from base to top.
    pub fn height(&self) -> f32 {
        self.h64 as f32
    }

    /// The surface point at angle `(cos, sin)` and height `z` in `[0, h]`.
    #[inline]
    fn surface(&self, c: f64, s: f64, z: f64, uv: Vec2) -> SurfacePoint {
        let radial = self.x64 * c + self.y64 * s;
        SurfacePoint::rounded(
            self.b64 + radial * self.r64 + self.a64 * z,
            self.scale,
            radial.as_vec3(),
            uv,
        )
    }

    /// The hit with `t` in `(tmin, tmax)` after every accept/reject test: its ray parameter and
    /// the point of the ray in the local frame; the part [`Cylinder::intersect`] and
    /// [`Cylinder::intersect_t`] share.
    #[inline(always)]
    fn hit_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, DVec3)> {
        let o = in_frame(
            ray.origin.as_dvec3() - self.b64,
            self.x64,
            self.y64,
            self.a64,
        );
        let d = in_frame(ray.dir.as_dvec3(), self.x64, self.y64, self.a64);
        let (ox, oy, dx, dy) = (o.x, o.y, d.x, d.y);
        // The 2D problem |(ox, oy) + t (dx, dy)| = r.
        let a = dx * dx + dy * dy;
        if a == 0.0 {
            return None;
        }
        let b = ox * dx + oy * dy;
        // Discriminant from the closest approach to the axis (no cancellation far away) and c
        // as a product (accurate near the surface, where spawned rays start).
        let (lx, ly) = (ox - dx * (b / a), oy - dy * (b / a));
        let l = lx.hypot(ly);
        let disc = a * (self.r64 - l) * (self.r64 + l);
        let rho = ox.hypot(oy);
        let c = (rho - self.r64) * (rho + self.r64);
        let roots = quadratic_roots(a, b, c, disc)?;
        first_axial_t(roots, 0.0, o, d, self.h64, tmin, tmax)
    }

    /// Closest intersection with `t` in the open interval `(tmin, tmax)`; from inside, the far
    /// side. Rays parallel to the axis miss.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let (t32, p) = self.hit_t(ray, tmin, tmax)?;
        // Project onto the surface: radially onto the circle at that height.
        let (c, s, z) = axial_projection(p, self.h64);
        let uv = Vec2::new(angle_fraction(s, c), self.v_of_z(z));
        Some(self.surface(c, s, z, uv).into_hit(t32))
    }

    /// The `t` of [`Cylinder::intersect`]'s hit (bit for bit), without building the hit.
    #[inline]
    pub fn intersect_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<f32> {
        self.hit_t(ray, tmin, tmax).map(|h| h.0)
    }

    /// The height fraction `v` of the height `z`.
    #[inline]
    fn v_of_z(&self, z: f64) -> f32 {
        ((z / self.h64) as f32).clamp(0.0, 1.0)
    }

    /// Tight axis-aligned bounds of the two end circles (padded by the rounding error).
    pub fn bounds(&self) -> Aabb {
        let e = circle_extent(self.a64, self.r64);
        let t64 = self.b64 + self.a64 * self.h64;
        let (lo, hi) = (self.b64.min(t64), self.b64.max(t64));
        padded_bounds(lo - e, hi + e, self.scale)
    }

    /// Surface area `2 pi r h`.
    pub fn area(&self) -> f32 {
        (TAU * self.r64 * self.h64) as f32
    }

    /// The surface point at `uv` (clamped to `[0,1]^2`).
    pub fn at_uv(&self, uv: Vec2) -> SurfacePoint {
        let uv = uv.clamp(Vec2::ZERO, Vec2::ONE);
        let (s, c) = (TAU * uv.x as f64).sin_cos();
        self.surface(c, s, uv.y as f64 * self.h64, uv)
    }

    /// Parameters of `p`: its angle around the axis and its clamped height fraction.
    pub fn uv_of(&self, p: Vec3) -> Vec2 {
        let o = in_frame(p.as_dvec3() - self.b64, self.x64, self.y64, self.a64);
        Vec2::new(angle_fraction(o.y, o.x), self.v_of_z(o.z))
    }

    /// Exact area of the `[u0,u1] x [v0,v1]` part: `area * du * dv` (equal-area map).
    pub fn area_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> f32 {
        (TAU * self.r64 * self.h64 * clipped_len(u0, u1) * clipped_len(v0, v1)) as f32
    }

    /// Uniform point by area; the map is equal-area, so this is `at_uv(u)`.
    pub fn sample_uniform(&self, u: Vec2) -> SurfacePoint {
        self.at_uv(u)
    }

    /// Bounds of the `[u0,u1] x [v0,v1]` band: along each world axis the coordinate is
    /// `base_i + r (x_i cos phi + y_i sin phi) + axis_i z`, a sum of a term in the angle
    /// (extremes at the ends of its range or where that axis peaks inside it) and one in the
    /// height (extremes at the ends). Exact, padded by the rounding error.
    pub fn bounds_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> Aabb {
        let r = uv_rect(u0, u1, v0, v1);
        if is_whole(r) {
            return self.bounds();
        }
        let [u0, u1, v0, v1] = r.map(f64::from);
        revolved_bounds(
            self.b64,
            (self.x64, self.y64, self.a64),
            (TAU * u0, TAU * u1),
            (self.r64, v0 * self.h64),
            (self.r64, v1 * self.h64),
            self.scale,
        )
    }

    /// The cone of the outward normals of the `[u0,u1] x [v0,v1]` band (they depend on the
    /// angle only): for less than half a turn, the cone through the normals at both ends of
    /// the angle range, of half-angle half that range; otherwise the cone of 90 degrees about
    /// the axis.
    pub fn normal_cone_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> (Vec3, f32) {
        let [u0, u1, _, _] = uv_rect(u0, u1, v0, v1).map(f64::from);
        revolved_normal_cone(
            (self.x64, self.y64, self.a64),
            1.0,
            0.0,
            (TAU * u0, TAU * u1),
        )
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

    fn cyl_dist(c: &Cylinder) -> impl Fn(Vec3) -> f64 + '_ {
        move |p| {
            let o = p.as_dvec3() - c.base().as_dvec3();
            let a = (c.top().as_dvec3() - c.base().as_dvec3()).normalize();
            ((o - a * a.dot(o)).length() - c.radius() as f64).abs()
        }
    }

    #[test]
    fn known_hits() {
        let c = Cylinder::new(Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.0, 2.0, 7.0), 2.0).unwrap();
        assert!(c.axis().abs_diff_eq(Vec3::Z, 1e-7) && (c.height() - 4.0).abs() < 1e-6);
        // From outside along -x at height 1 above the base: the +x side at t = 8.
        let h = c
            .intersect(&Ray::new(Vec3::new(11.0, 2.0, 4.0), -Vec3::X), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 8.0).abs() < 1e-6);
        assert!(h.point.abs_diff_eq(Vec3::new(3.0, 2.0, 4.0), 1e-6));
        assert!(h.normal.abs_diff_eq(Vec3::X, 1e-6));
        assert!((h.uv.y - 0.25).abs() < 1e-6);
        // The angle of +x in the frame of +z.
        let t = c.tangent();
        let phi = (Vec3::X.dot(Vec3::Z.cross(t))).atan2(Vec3::X.dot(t));
        let u = (phi / std::f32::consts::TAU).rem_euclid(1.0);
        assert!((h.uv.x - u).abs() < 1e-5 || (h.uv.x - u).abs() > 1.0 - 1e-5);
        let sp = c.at_uv(Vec2::new(0.0, 0.0));
        assert!(sp.point.abs_diff_eq(c.base() + t * 2.0, 1e-6) && sp.normal.abs_diff_eq(t, 1e-6));
        // From the axis (inside): the wall at t = r, normal outward.
        let h = c
            .intersect(&Ray::new(Vec3::new(1.0, 2.0, 5.0), Vec3::Y), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 2.0).abs() < 1e-6 && h.normal.abs_diff_eq(Vec3::Y, 1e-6));
        // Oblique from inside, reaching the wall before the top.
        let d = Vec3::new(1.0, 0.0, 1.0).normalize();
        let h = c
            .intersect(&Ray::new(Vec3::new(1.0, 2.0, 3.5), d), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 2.0 * 2f32.sqrt()).abs() < 1e-5 && (h.point.z - 5.5).abs() < 1e-5);
        // Through the open end: from above inside the tube straight down, nothing.
        assert!(c
            .intersect(&Ray::new(Vec3::new(1.5, 2.0, 9.0), -Vec3::Z), 0.0, 100.0)
            .is_none());
        assert!((c.area() - 16.0 * std::f32::consts::PI).abs() < 1e-4);
    }

    #[test]
    fn misses_grazing_and_interval() {
        let c = Cylinder::new(Vec3::ZERO, Vec3::Z * 2.0, 1.0).unwrap();
        // Beside, above, below the ends.
        assert!(c
            .intersect(&Ray::new(Vec3::new(-5.0, 1.01, 1.0), Vec3::X), 0.0, 100.0)
            .is_none());
        assert!(c
            .intersect(&Ray::new(Vec3::new(-5.0, 0.0, 2.01), Vec3::X), 0.0, 100.0)
            .is_none());
        assert!(c
            .intersect(&Ray::new(Vec3::new(-5.0, 0.0, -0.01), Vec3::X), 0.0, 100.0)
            .is_none());
        // Parallel to the axis, on or off the wall.
        assert!(c
            .intersect(&Ray::new(Vec3::new(1.0, 0.0, -1.0), Vec3::Z), 0.0, 100.0)
            .is_none());
        assert!(c
            .intersect(&Ray::new(Vec3::new(0.5, 0.0, -1.0), Vec3::Z), 0.0, 100.0)
            .is_none());
        // Grazing the silhouette just inside.
        let h = c
            .intersect(&Ray::new(Vec3::new(-5.0, 0.9999, 1.0), Vec3::X), 0.0, 100.0)
            .unwrap();
        let half = (1.0f64 - (0.9999f32 as f64).powi(2)).sqrt() as f32;
        assert!((h.t - (5.0 - half)).abs() < 1e-5);
        // Entering through the wall from outside, leaving through the open top: one hit only,
        // then from just past it nothing (the far wall is above the top).
        let d = Vec3::new(1.0, 0.0, 1.0).normalize();
        let r = Ray::new(Vec3::new(-2.0, 0.0, 0.0), d);
        let h = c.intersect(&r, 0.0, 100.0).unwrap();
        assert!((h.t - 2f32.sqrt()).abs() < 1e-5 && h.normal.x < -0.999);
        assert!(c.intersect(&r, h.t, 100.0).is_none());
        // Open interval.
        let r = Ray::new(Vec3::new(-5.0, 0.0, 1.0), Vec3::X);
        assert!((c.intersect(&r, 0.0, 100.0).unwrap().t - 4.0).abs() < 1e-6);
        assert!((c.intersect(&r, 4.0, 100.0).unwrap().t - 6.0).abs() < 1e-6);
        assert!(c.intersect(&r, 0.0, 4.0).is_none());
        assert!(c.intersect(&r, 4.5, 6.0).is_none());
    }

    #[test]
    fn rejects_bad_input() {
        let (b, t) = (Vec3::ZERO, Vec3::Z);
        let nan = Vec3::splat(f32::NAN);
        assert_eq!(
            Cylinder::new(nan, t, 1.0),
            Err(GeometryError::NotFinite("cylinder base"))
        );
        assert_eq!(
            Cylinder::new(b, nan, 1.0),
            Err(GeometryError::NotFinite("cylinder top"))
        );
        assert!(matches!(
            Cylinder::new(b, t, f32::INFINITY),
            Err(GeometryError::NotFinite(_))
        ));
        assert!(matches!(
            Cylinder::new(b, t, 0.0),
            Err(GeometryError::NotPositive { .. })
        ));
        assert!(matches!(
            Cylinder::new(b, t, -2.0),
            Err(GeometryError::NotPositive { .. })
        ));
        assert!(matches!(
            Cylinder::new(t, t, 1.0),
            Err(GeometryError::Degenerate(_))
        ));
        let far = Vec3::splat(1e4);
        assert!(matches!(
            Cylinder::new(far, far + Vec3::Z * 1e-6, 1.0),
            Err(GeometryError::Degenerate(_))
        ));
        assert!(matches!(
            Cylinder::new(far, far + Vec3::Z, 1e-6),
            Err(GeometryError::Degenerate(_))
        ));
        assert!(Cylinder::new(b, t * 1e-3, 1e-3).is_ok());
    }

    #[test]
    fn common_properties() {
        let mut rng = Rng::new(61, 0);
        for i in 0..2 {
            let b = rand_dir(&mut rng) * 0.3;
            let c = Cylinder::new(b, b + rand_dir(&mut rng) * 1.5, 0.6).unwrap();
            check_common(&Shape::Cylinder(c.clone()), 60 + i, &cyl_dist(&c));
        }
        let c = Cylinder::new(Vec3::ZERO, -Vec3::Z, 0.5).unwrap();
        check_common(&Shape::Cylinder(c.clone()), 62, &cyl_dist(&c));
        for (i, &(size, offset)) in COMMON_SCALES.iter().enumerate() {
            let b = offset + rand_dir(&mut rng) * 0.3 * size;
            let c = Cylinder::new(b, b + rand_dir(&mut rng) * 1.5 * size, 0.6 * size).unwrap();
            check_common(&Shape::Cylinder(c.clone()), 70 + i as u64, &cyl_dist(&c));
        }
    }

    #[test]
    fn hit_error_bounds_the_distance_to_the_surface() {
        let mut rng = Rng::new(66, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let b = offset + rand_dir(&mut rng) * size * 0.3;
            let c = Cylinder::new(b, b + rand_dir(&mut rng) * size * 1.5, size * 0.5).unwrap();
            check_hit_error(
                &Shape::Cylinder(c.clone()),
                67 + i as u64,
                size,
                &cyl_dist(&c),
            );
        }
    }

    #[test]
    fn no_self_intersection_at_any_scale() {
        let mut rng = Rng::new(63, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let b = offset + rand_dir(&mut rng) * size * 0.3;
            let t = b + rand_dir(&mut rng) * size * (0.5 + 2.0 * rng.next_f32());
            let r = size * (0.2 + rng.next_f32());
            let c = Cylinder::new(b, t, r).unwrap();
            check_self_intersection(
                &Shape::Cylinder(c),
                64 + i as u64,
                size * 2.0,
                &|o, n, w| expect_quadric(b, t, r, r, o, n, w),
            );
        }
    }

    #[test]
    fn enum_dispatch_matches() {
        let c = Cylinder::new(Vec3::new(0.1, 0.2, 0.3), Vec3::new(1.0, -0.5, 0.8), 0.4).unwrap();
        check_dispatch(&Shape::Cylinder(c.clone()), 65, &|r, a, b| {
            c.intersect(r, a, b)
        });
    }

    #[test]
    fn uv_rect_queries() {
        let mut rng = Rng::new(110, 0);
        for (i, &(size, offset)) in RECT_SCALES.iter().enumerate() {
            let b = offset + rand_dir(&mut rng) * size * 0.3;
            let c = Cylinder::new(b, b + rand_dir(&mut rng) * size, 0.4 * size).unwrap();
            check_uv_rects(&Shape::Cylinder(c), 111 + i as u64);
        }
        let c = Cylinder::new(Vec3::ONE, Vec3::new(1.0, 1.0, 3.0), 1.0).unwrap();
        check_uv_rects(&Shape::Cylinder(c.clone()), 117);
        // A quarter of the tube, from the tangent x towards y = axis x x: the cone through the
        // normals x and y.
        let (x, y) = (c.tangent(), Vec3::Z.cross(c.tangent()));
        let (axis, cos) = c.normal_cone_of_uv_rect(0.0, 0.25, 0.2, 0.3);
        assert!(axis.abs_diff_eq((x + y).normalize(), 1e-6), "{axis}");
        assert!(
            (cos - std::f32::consts::FRAC_1_SQRT_2).abs() < 2e-6,
            "{cos}"
        );
        let b = c.bounds_of_uv_rect(0.0, 0.25, 0.5, 1.0);
        let base = Vec3::new(1.0, 1.0, 2.0);
        let want = Aabb::from_points([base + x, base + y, base + (x + y) * 0.5f32.sqrt()])
            .union(Aabb::from_points([base + x, base + y]).expanded(0.0))
            .with_point(base + x + Vec3::Z)
            .with_point(base + y + Vec3::Z);
        assert!(b.min.abs_diff_eq(want.min, 1e-5) && b.max.abs_diff_eq(want.max, 1e-5));
        // More than half a turn: 90 degrees about the axis.
        let (axis, cos) = c.normal_cone_of_uv_rect(0.1, 0.8, 0.0, 1.0);
        assert!(
            axis.abs_diff_eq(Vec3::Z, 1e-6) && cos.abs() < 2e-6,
            "{axis} {cos}"
        );
    }

    #[test]
    fn intersect_t_matches_intersect() {
        let mut rng = Rng::new(118, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let b = offset + rand_dir(&mut rng) * size * 0.3;
            let c = Cylinder::new(b, b + rand_dir(&mut rng) * size, 0.4 * size).unwrap();
            check_intersect_t(&Shape::Cylinder(c), 119 + i as u64);
        }
    }
}
