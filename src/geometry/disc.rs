//! Disc or ring (annulus) with an equal-area polar parameterisation.
use super::*;

/// A disc of `radius` around `center` in the plane through it with unit `normal`, optionally
/// with a hole of `inner_radius` (a ring). The front normal is `normal`.
///
/// Parameters (equal-area): `u = phi / 2 pi` with `phi` measured in the frame
/// [`crate::sampling::frame`]`(normal) = (x, y)` from `x` towards `y` (counter-clockwise seen
/// from the front); `v = (r^2 - ri^2) / (R^2 - ri^2)`, 0 on the inner rim (or the centre) and 1
/// on the outer rim.
#[derive(Clone, Debug, PartialEq)]
pub struct Disc {
    center: Vec3,
    normal: Vec3,
    radius: f32,
    inner_radius: f32,
    tangent: Vec3,
    c64: DVec3,
    n64: DVec3,
    x64: DVec3,
    y64: DVec3,
    r2: f64,
    ri2: f64,
    scale: f64,
}

impl Disc {
    /// The disc (or ring when `inner_radius > 0`) around `center` facing `normal`.
    ///
    /// `normal` need not be unit length (it is normalised) but must be non-zero;
    /// `0 <= inner_radius < radius`. Rejects non-finite input, `radius <= 0`, a zero normal,
    /// an inner radius out of range, rings too thin to resolve (`radius - inner_radius <=
    /// 1e-6 radius`), radii below the f32 resolution at the centre's position (and at least
    /// `1e-30`), and discs whose area or bounds are not finite f32 numbers or whose area is
    /// below `f32::MIN_POSITIVE`.
    pub fn new(
        center: Vec3,
        normal: Vec3,
        radius: f32,
        inner_radius: f32,
    ) -> Result<Self, GeometryError> {
        check_finite(&center.to_array(), "disc center")?;
        check_finite(&normal.to_array(), "disc normal")?;
        check_finite(&[radius], "disc radius")?;
        check_finite(&[inner_radius], "disc inner_radius")?;
        if radius <= 0.0 {
            return Err(GeometryError::NotPositive {
                what: "disc radius",
                value: radius,
            });
        }
        let n64 = normal.as_dvec3();
        let len = n64.length();
        if len == 0.0 {
            return Err(GeometryError::NotPositive {
                what: "disc normal length",
                value: 0.0,
            });
        }
        if !(0.0..radius).contains(&inner_radius) {
            return Err(GeometryError::Invalid(format!(
                "disc inner_radius must be in [0, radius = {radius}) (got {inner_radius})"
            )));
        }
        let (r, ri) = (radius as f64, inner_radius as f64);
        if r - ri <= 1e-6 * r {
            return Err(GeometryError::Degenerate("ring (inner radius ~ radius)"));
        }
        let c64 = center.as_dvec3();
        let pos = c64.abs().max_element();
        if r <= min_length_at(pos) {
            return Err(GeometryError::Degenerate(
                "disc (radius below f32 resolution)",
            ));
        }
        let (x64, y64, n64) = frame64(n64 / len);
        let disc = Disc {
            center,
            normal: n64.as_vec3(),
            radius,
            inner_radius,
            tangent: x64.as_vec3(),
            c64,
            n64,
            x64,
            y64,
            r2: r * r,
            ri2: ri * ri,
            scale: pos + r,
        };
        check_extent(
            disc.area(),
            disc.bounds(),
            "disc area or bounds",
            "disc (area below the f32 range)",
        )?;
        Ok(disc)
    }

    /// The centre.
    pub fn center(&self) -> Vec3 {
        self.center
    }

    /// The unit front normal.
    pub fn normal(&self) -> Vec3 {
        self.normal
    }

    /// The outer radius.
    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// The inner radius (0 for a full disc).
    pub fn inner_radius(&self) -> f32 {
        self.inner_radius
    }

    /// The in-plane unit direction of angle 0 (`u = 0`).
    pub fn tangent(&self) -> Vec3 {
        self.tangent
    }

    /// The point at in-plane coordinates `(x, y)`.
    #[inline]
    fn surface(&self, x: f64, y: f64, uv: Vec2) -> SurfacePoint {
        SurfacePoint::rounded(
            self.c64 + self.x64 * x + self.y64 * y,
            self.scale,
            self.normal,
            uv,
        )
    }

    #[inline]
    fn uv_local(&self, x: f64, y: f64) -> Vec2 {
        let v = (x * x + y * y - self.ri2) / (self.r2 - self.ri2);
        Vec2::new(angle_fraction(y, x), (v as f32).clamp(0.0, 1.0))
    }

    /// The ray parameter and in-plane coordinates `(x, y)` of the hit with `t` in
    /// `(tmin, tmax)`, after every accept/reject test: the part [`Disc::intersect`] and
    /// [`Disc::intersect_t`] share.
    #[inline(always)]
    fn hit_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, f64, f64)> {
        let (t32, rel) = plane_hit(ray, self.c64, self.n64, tmin, tmax)?;
        let (x, y) = (self.x64.dot(rel), self.y64.dot(rel));
        let rho2 = x * x + y * y;
        if rho2 > self.r2 * (1.0 + 2.0 * EDGE_EPS) || rho2 < self.ri2 * (1.0 - 2.0 * EDGE_EPS) {
            return None;
        }
        Some((t32, x, y))
    }

    /// Closest intersection with `t` in the open interval `(tmin, tmax)`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let (t32, x, y) = self.hit_t(ray, tmin, tmax)?;
        // The point rebuilt from its in-plane coordinates lies on the plane to f64 precision.
        Some(self.surface(x, y, self.uv_local(x, y)).into_hit(t32))
    }

    /// The `t` of [`Disc::intersect`]'s hit (bit for bit), without building the hit.
    #[inline]
    pub fn intersect_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<f32> {
        self.hit_t(ray, tmin, tmax).map(|h| h.0)
    }

    /// Tight axis-aligned bounds of the outer rim (padded by the rounding error).
    pub fn bounds(&self) -> Aabb {
        let e = circle_extent(self.n64, self.radius as f64);
        padded_bounds(self.c64 - e, self.c64 + e, self.scale)
    }

    /// Surface area `pi (R^2 - ri^2)`.
    pub fn area(&self) -> f32 {
        (0.5 * TAU * (self.r2 - self.ri2)) as f32
    }

    /// The surface point at `uv` (clamped to `[0,1]^2`).
    pub fn at_uv(&self, uv: Vec2) -> SurfacePoint {
        let uv = uv.clamp(Vec2::ZERO, Vec2::ONE);
        let rho = self.rho_of_v(uv.y);
        let (s, c) = (TAU * uv.x as f64).sin_cos();
        self.surface(rho * c, rho * s, uv)
    }

    /// Parameters of the projection of `p` onto the plane, clamped to `[0,1]^2`.
    pub fn uv_of(&self, p: Vec3) -> Vec2 {
        let rel = p.as_dvec3() - self.c64;
        self.uv_local(self.x64.dot(rel), self.y64.dot(rel))
    }

    /// Exact area of the `[u0,u1] x [v0,v1]` part: `area * du * dv` (equal-area map).
    pub fn area_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> f32 {
        (0.5 * TAU * (self.r2 - self.ri2) * clipped_len(u0, u1) * clipped_len(v0, v1)) as f32
    }

    /// Uniform point by area; the map is equal-area, so this is `at_uv(u)`.
    pub fn sample_uniform(&self, u: Vec2) -> SurfacePoint {
        self.at_uv(u)
    }

    /// The radius at area fraction `v`, as [`Disc::at_uv`] computes it.
    #[inline]
    fn rho_of_v(&self, v: f32) -> f64 {
        (self.ri2 + v as f64 * (self.r2 - self.ri2)).sqrt()
    }

    /// Bounds of the ring sector `[u0,u1] x [v0,v1]`: along each world axis the coordinate is
    /// `rho (x_i cos phi + y_i sin phi)`, so the extremes are at the sector's two radii and at
    /// the ends of its angle range or the angles inside it where that axis peaks (exact, padded
    /// by the rounding error).
    pub fn bounds_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> Aabb {
        let r = uv_rect(u0, u1, v0, v1);
        if is_whole(r) {
            return self.bounds();
        }
        let [u0, u1, v0, v1] = r;
        revolved_bounds(
            self.c64,
            (self.x64, self.y64, self.n64),
            (TAU * u0 as f64, TAU * u1 as f64),
            (self.rho_of_v(v0), 0.0),
            (self.rho_of_v(v1), 0.0),
            self.scale,
        )
    }

    /// `(normal, 1.0)`: the front normal is constant.
    pub fn normal_cone_of_uv_rect(&self, _u0: f32, _u1: f32, _v0: f32, _v1: f32) -> (Vec3, f32) {
        (self.normal, 1.0)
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

    fn disc_dist(d: &Disc) -> impl Fn(Vec3) -> f64 + '_ {
        move |p| plane_distance(p, d.center(), d.normal())
    }

    #[test]
    fn known_hits() {
        let d = Disc::new(Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.0, 0.0, 2.0), 2.0, 0.0).unwrap();
        assert_eq!(d.normal(), Vec3::Z);
        let h = d
            .intersect(&Ray::new(Vec3::new(2.0, 2.0, 5.0), -Vec3::Z), 0.0, 10.0)
            .unwrap();
        assert!((h.t - 2.0).abs() < 1e-6);
        assert!(h.point.abs_diff_eq(Vec3::new(2.0, 2.0, 3.0), 1e-6));
        assert_eq!(h.normal, Vec3::Z);
        // r = 1 of R = 2: v = 1/4; the angle of +x in frame(+z) is that of the tangent.
        assert!((h.uv.y - 0.25).abs() < 1e-6);
        let t = d.tangent();
        let phi = (Vec3::X.dot(Vec3::Z.cross(t))).atan2(Vec3::X.dot(t));
        let u = (phi / std::f32::consts::TAU).rem_euclid(1.0);
        assert!((h.uv.x - u).abs() < 1e-5 || (h.uv.x - u).abs() > 1.0 - 1e-5);
        // The tangent is angle 0 on the outer rim.
        let sp = d.at_uv(Vec2::new(0.0, 1.0));
        assert!(sp.point.abs_diff_eq(d.center() + t * 2.0, 1e-6));
        // From below: same front normal.
        let h = d
            .intersect(&Ray::new(Vec3::new(1.0, 2.0, -1.0), Vec3::Z), 0.0, 10.0)
            .unwrap();
        assert!((h.t - 4.0).abs() < 1e-6 && h.normal == Vec3::Z && h.uv.y < 1e-6);
        assert!((d.area() - 4.0 * std::f32::consts::PI).abs() < 1e-5);
        // A ring: the hole misses, the annulus hits.
        let ring = Disc::new(Vec3::ZERO, Vec3::Y, 2.0, 1.0).unwrap();
        assert!(ring
            .intersect(&Ray::new(Vec3::new(0.5, 1.0, 0.5), -Vec3::Y), 0.0, 10.0)
            .is_none());
        let h = ring
            .intersect(&Ray::new(Vec3::new(1.5, 1.0, 0.0), -Vec3::Y), 0.0, 10.0)
            .unwrap();
        assert!((h.uv.y - (2.25 - 1.0) / 3.0).abs() < 1e-6);
        assert!((ring.area() - 3.0 * std::f32::consts::PI).abs() < 1e-5);
    }

    #[test]
    fn misses_grazing_and_interval() {
        let d = Disc::new(Vec3::ZERO, Vec3::Z, 1.0, 0.0).unwrap();
        assert!(d
            .intersect(&Ray::new(Vec3::new(0.8, 0.8, 1.0), -Vec3::Z), 0.0, 10.0)
            .is_none());
        assert!(d
            .intersect(&Ray::new(Vec3::new(0.0, 0.0, 1.0), Vec3::Z), 0.0, 10.0)
            .is_none());
        assert!(d
            .intersect(&Ray::new(Vec3::new(-2.0, 0.0, 0.0), Vec3::X), 0.0, 10.0)
            .is_none());
        assert!(d
            .intersect(&Ray::new(Vec3::new(-2.0, 0.0, 1e-3), Vec3::X), 0.0, 10.0)
            .is_none());
        // Grazing.
        let dir = Vec3::new(1.0, 0.0, -1e-3).normalize();
        let o = Vec3::new(-0.5, 0.25, 0.0) - dir * 10.0;
        let h = d.intersect(&Ray::new(o, dir), 0.0, f32::INFINITY).unwrap();
        let t = -(o.z as f64) / dir.z as f64;
        assert!((h.t as f64 - t).abs() < 1e-5 * t && h.point.z.abs() <= h.error);
        // Open interval.
        let r = Ray::new(Vec3::new(0.0, 0.0, 1.0), -Vec3::Z);
        assert!(d.intersect(&r, 0.0, 1.0).is_none());
        assert!(d.intersect(&r, 1.0, 5.0).is_none());
        assert!(d.intersect(&r, 0.999, 1.001).is_some());
    }

    #[test]
    fn rejects_bad_input() {
        let (c, n) = (Vec3::ZERO, Vec3::Z);
        let nan = Vec3::splat(f32::NAN);
        assert_eq!(
            Disc::new(nan, n, 1.0, 0.0),
            Err(GeometryError::NotFinite("disc center"))
        );
        assert_eq!(
            Disc::new(c, nan, 1.0, 0.0),
            Err(GeometryError::NotFinite("disc normal"))
        );
        assert_eq!(
            Disc::new(c, n, f32::INFINITY, 0.0),
            Err(GeometryError::NotFinite("disc radius"))
        );
        assert!(matches!(
            Disc::new(c, n, 1.0, f32::NAN),
            Err(GeometryError::NotFinite(_))
        ));
        assert!(matches!(
            Disc::new(c, n, 0.0, 0.0),
            Err(GeometryError::NotPositive { .. })
        ));
        assert!(matches!(
            Disc::new(c, n, -1.0, 0.0),
            Err(GeometryError::NotPositive { .. })
        ));
        assert!(matches!(
            Disc::new(c, Vec3::ZERO, 1.0, 0.0),
            Err(GeometryError::NotPositive { .. })
        ));
        assert!(matches!(
            Disc::new(c, n, 1.0, -0.1),
            Err(GeometryError::Invalid(_))
        ));
        assert!(matches!(
            Disc::new(c, n, 1.0, 1.0),
            Err(GeometryError::Invalid(_))
        ));
        assert!(matches!(
            Disc::new(c, n, 1.0, 2.0),
            Err(GeometryError::Invalid(_))
        ));
        assert!(matches!(
            Disc::new(c, n, 1.0, 0.999_999_9),
            Err(GeometryError::Degenerate(_))
        ));
        assert!(matches!(
            Disc::new(Vec3::splat(1e4), n, 1e-5, 0.0),
            Err(GeometryError::Degenerate(_))
        ));
        // A non-unit normal is normalised.
        let d = Disc::new(c, Vec3::new(0.0, 3.0, 4.0), 1.0, 0.0).unwrap();
        assert!((d.normal() - Vec3::new(0.0, 0.6, 0.8)).length() < 1e-7);
    }

    fn random_disc(rng: &mut Rng, size: f32, offset: Vec3, ring: bool) -> Disc {
        let inner = if ring {
            size * (0.1 + 0.5 * rng.next_f32())
        } else {
            0.0
        };
        Disc::new(
            offset + rand_dir(rng) * size * 0.3,
            rand_dir(rng),
            size,
            inner,
        )
        .unwrap()
    }

    #[test]
    fn common_properties() {
        let mut rng = Rng::new(41, 0);
        for (i, ring) in [false, true].into_iter().enumerate() {
            let d = random_disc(&mut rng, 1.0, Vec3::ZERO, ring);
            check_common(&Shape::Disc(d.clone()), 40 + i as u64, &disc_dist(&d));
        }
        for (i, &(size, offset)) in COMMON_SCALES.iter().enumerate() {
            for (j, ring) in [false, true].into_iter().enumerate() {
                let d = random_disc(&mut rng, size, offset, ring);
                let seed = 50 + 2 * i as u64 + j as u64;
                check_common(&Shape::Disc(d.clone()), seed, &disc_dist(&d));
            }
        }
        // Axis-aligned normals (the frame's special cases).
        for n in [Vec3::Z, -Vec3::Z, Vec3::X] {
            let d = Disc::new(Vec3::ZERO, n, 1.0, 0.2).unwrap();
            check_common(&Shape::Disc(d.clone()), 45, &disc_dist(&d));
        }
    }

    #[test]
    fn hit_error_bounds_the_distance_to_the_surface() {
        let mut rng = Rng::new(46, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let n = rand_dir(&mut rng);
            let c = offset + rand_dir(&mut rng) * size;
            let d = Disc::new(c, n, size, 0.2 * size).unwrap();
            // The exact plane of the f32 inputs, in f64.
            let (n, c) = (n.as_dvec3().normalize(), c.as_dvec3());
            let dist = move |p: Vec3| (p.as_dvec3() - c).dot(n).abs();
            check_hit_error(&Shape::Disc(d), 47 + i as u64, size, &dist);
        }
    }

    #[test]
    fn no_self_intersection_at_any_scale() {
        let mut rng = Rng::new(42, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let d = random_disc(&mut rng, size, offset, i % 2 == 1);
            check_self_intersection(&Shape::Disc(d), 50 + i as u64, size, &|_, _, _| {
                Expect::None
            });
        }
    }

    #[test]
    fn enum_dispatch_matches() {
        let mut rng = Rng::new(43, 0);
        let d = random_disc(&mut rng, 1.0, Vec3::ZERO, true);
        check_dispatch(&Shape::Disc(d.clone()), 44, &|r, a, b| d.intersect(r, a, b));
    }

    #[test]
    fn uv_rect_queries() {
        let mut rng = Rng::new(94, 0);
        for (i, &(size, offset)) in RECT_SCALES.iter().enumerate() {
            for ring in [false, true] {
                let d = random_disc(&mut rng, size, offset, ring);
                check_uv_rects(&Shape::Disc(d), 95 + 2 * i as u64 + ring as u64);
            }
        }
        // Axis-aligned normals: the arc extremes fall on the range ends.
        for n in [Vec3::Z, -Vec3::Z, Vec3::X] {
            let d = Disc::new(Vec3::ONE, n, 1.0, 0.2).unwrap();
            check_uv_rects(&Shape::Disc(d), 96);
        }
        // The quarter ring of angles [0, 90] degrees from the tangent x towards y = n x x:
        // from radius 1 to 2 it spans [0, 2] along x and y, and the arc's extreme (at 45
        // degrees, radius 2) reaches sqrt(2) along x + y.
        let d = Disc::new(Vec3::ZERO, Vec3::Z, 2.0, 1.0).unwrap();
        let (x, y) = (d.tangent(), Vec3::Z.cross(d.tangent()));
        let b = d.bounds_of_uv_rect(0.0, 0.25, 0.0, 1.0);
        let want = Aabb::from_points([x, x * 2.0, y, y * 2.0, (x + y) * 2f32.sqrt()]);
        assert!(b.min.abs_diff_eq(want.min, 1e-5) && b.max.abs_diff_eq(want.max, 1e-5));
        assert_eq!(d.normal_cone_of_uv_rect(0.1, 0.2, 0.3, 0.4), (Vec3::Z, 1.0));
    }

    #[test]
    fn intersect_t_matches_intersect() {
        let mut rng = Rng::new(97, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let d = random_disc(&mut rng, size, offset, i % 2 == 1);
            check_intersect_t(&Shape::Disc(d), 98 + i as u64);
        }
    }
}
