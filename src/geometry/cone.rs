//! Open (truncated) cone with outward normal and an equal-area parameterisation.
use super::*;

/// An open truncated cone (no caps) from a circle of `base_radius` around `base` to one of
/// `top_radius` around `top`; one radius may be 0 (an apex). Front normal outward.
///
/// Parameters (equal-area): `u = phi / 2 pi` with `phi` measured in the frame
/// [`crate::sampling::frame`]`(axis) = (x, y)`, `axis = normalize(top - base)`, from `x`
/// (see [`Cone::tangent`]) towards `y`; `v` is the fraction of the lateral area between the
/// base and the point's height: with `h` the height fraction, `v = h (2 r0 + (r1 - r0) h) /
/// (r0 + r1)`, equivalently the radius there is `sqrt(r0^2 (1 - v) + r1^2 v)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Cone {
    base: Vec3,
    top: Vec3,
    base_radius: f32,
    top_radius: f32,
    axis: Vec3,
    tangent: Vec3,
    b64: DVec3,
    x64: DVec3,
    y64: DVec3,
    a64: DVec3,
    h64: f64,
    r0: f64,
    r1: f64,
    /// Radius slope `dr/dz`.
    k: f64,
    /// Radial and axial components of the unit outward normal.
    n_rad: f64,
    n_ax: f64,
    /// Slant length of the lateral surface.
    slant: f64,
    /// Size of the cone, for deciding when a ray origin is far away.
    size: f64,
    scale: f64,
}

impl Cone {
    /// The truncated cone from (`base`, `base_radius`) to (`top`, `top_radius`).
    ///
    /// Rejects non-finite input, negative radii (`NotPositive`), both radii 0, `base == top`
    /// (or an axis below the f32 resolution at its position, or below `1e-30`), cones flat to
    /// `1e-6` of their radius (use a disc), radii below the f32 resolution at the position, and
    /// cones whose area or bounds are not finite f32 numbers or whose area is below
    /// `f32::MIN_POSITIVE`.
    pub fn new(
        base: Vec3,
        base_radius: f32,
        top: Vec3,
        top_radius: f32,
    ) -> Result<Self, GeometryError> {
        check_finite(&base.to_array(), "cone base")?;
        check_finite(&top.to_array(), "cone top")?;
        check_finite(&[base_radius], "cone base_radius")?;
        check_finite(&[top_radius], "cone top_radius")?;
        if base_radius < 0.0 {
            return Err(GeometryError::NotPositive {
                what: "cone base_radius",
                value: base_radius,
            });
        }
        if top_radius < 0.0 {
            return Err(GeometryError::NotPositive {
                what: "cone top_radius",
                value: top_radius,
            });
        }
        let (r0, r1) = (base_radius as f64, top_radius as f64);
        let rmax = r0.max(r1);
        if rmax == 0.0 {
            return Err(GeometryError::Degenerate("cone (both radii are 0)"));
        }
        let (b64, t64) = (base.as_dvec3(), top.as_dvec3());
        let pos = b64.abs().max(t64.abs()).max_element();
        let h = (t64 - b64).length();
        if h <= min_length_at(pos) {
            return Err(GeometryError::Degenerate("cone (base == top)"));
        }
        if h <= 1e-6 * rmax {
            return Err(GeometryError::Degenerate("cone (flat: use a disc)"));
        }
        if rmax <= min_length_at(pos) {
            return Err(GeometryError::Degenerate(
                "cone (radius below f32 resolution)",
            ));
        }
        let (x64, y64, a64) = frame64(t64 - b64);
        let slant = h.hypot(r1 - r0);
        let c = Cone {
            base,
            top,
            base_radius,
            top_radius,
            axis: a64.as_vec3(),
            tangent: x64.as_vec3(),
            b64,
            x64,
            y64,
            a64,
            h64: h,
            r0,
            r1,
            k: (r1 - r0) / h,
            // Outward normal of x^2 + y^2 = (r0 + k z)^2: (cos, sin, -k) / sqrt(1 + k^2).
            n_rad: h / slant,
            n_ax: -(r1 - r0) / slant,
            slant,
            size: h + rmax,
            scale: pos + h + rmax,
        };
        check_extent(
            c.area(),
            c.bounds(),
            "cone area or bounds",
            "cone (area below the f32 range)",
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

    /// Radius at the base.
    pub fn base_radius(&self) -> f32 {
        self.base_radius
    }

    /// Radius at the top.
    pub fn top_radius(&self) -> f32 {
        self.top_radius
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

    /// Slant length (along the surface from base rim to top rim).
    pub fn slant_height(&self) -> f32 {
        self.slant as f32
    }

    /// Area fraction `v` of the height fraction `zeta`.
    #[inline]
    fn v_of_zeta(&self, zeta: f64) -> f32 {
        let v = zeta * (2.0 * self.r0 + (self.r1 - self.r0) * zeta) / (self.r0 + self.r1);
        (v as f32).clamp(0.0, 1.0)
    }

    /// The surface point at angle `(cos, sin)` and height `z` in `[0, h]`.
    #[inline]
    fn surface(&self, c: f64, s: f64, z: f64, uv: Vec2) -> SurfacePoint {
        let radial = self.x64 * c + self.y64 * s;
        let r = (self.r0 + self.k * z).max(0.0);
        SurfacePoint::rounded(
            self.b64 + radial * r + self.a64 * z,
            self.scale,
            (radial * self.n_rad + self.a64 * self.n_ax).as_vec3(),
            uv,
        )
    }

    /// The hit with `t` in `(tmin, tmax)` after every accept/reject test: its ray parameter and
    /// the point of the ray in the local frame; the part [`Cone::intersect`] and
    /// [`Cone::intersect_t`] share.
    #[inline(always)]
    fn hit_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, DVec3)> {
        let mut o = ray.origin.as_dvec3() - self.b64;
        let d = ray.dir.as_dvec3();
        // From far away, first move the origin along the ray to its closest approach to the
        // cone's middle, so the quadratic's coefficients are of the cone's size and b^2 - a c
        // does not cancel; t is shifted back at the end. Near origins (spawned rays) are left
        // alone, where c as a product below is most accurate.
        let to_mid = o - self.a64 * (0.5 * self.h64);
        let mut shift = 0.0;
        if to_mid.length_squared() > 4.0 * self.size * self.size {
            shift = -to_mid.dot(d) / d.length_squared();
            o += d * shift;
        }
        let o = in_frame(o, self.x64, self.y64, self.a64);
        let d = in_frame(d, self.x64, self.y64, self.a64);
        let (ox, oy, oz, dx, dy, dz) = (o.x, o.y, o.z, d.x, d.y, d.z);
        // x^2 + y^2 = (r0 + k z)^2 along the ray: a t^2 + 2 b t + c = 0.
        let k = self.k;
        let ro = self.r0 + k * oz;
        let a = dx * dx + dy * dy - k * k * dz * dz;
        let b = ox * dx + oy * dy - k * ro * dz;
        let rho = ox.hypot(oy);
        let c = (rho - ro) * (rho + ro);
        let roots = quadratic_roots(a, b, c, b * b - a * c)?;
        // Within the height range the radius r0 + k z is >= 0: only the right nappe is hit.
        first_axial_t(roots, shift, o, d, self.h64, tmin, tmax)
    }

    /// Closest intersection with `t` in the open interval `(tmin, tmax)`; from inside, the far
    /// side.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let (t32, p) = self.hit_t(ray, tmin, tmax)?;
        // Project onto the surface: radially onto the circle at that height.
        let (c, s, z) = axial_projection(p, self.h64);
        let uv = Vec2::new(angle_fraction(s, c), self.v_of_zeta(z / self.h64));
        Some(self.surface(c, s, z, uv).into_hit(t32))
    }

    /// The `t` of [`Cone::intersect`]'s hit (bit for bit), without building the hit.
    #[inline]
    pub fn intersect_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<f32> {
        self.hit_t(ray, tmin, tmax).map(|h| h.0)
    }

    /// Tight axis-aligned bounds of the two end circles (padded by the rounding error).
    pub fn bounds(&self) -> Aabb {
        let t64 = self.b64 + self.a64 * self.h64;
        let (e0, e1) = (
            circle_extent(self.a64, self.r0),
            circle_extent(self.a64, self.r1),
        );
        let lo = (self.b64 - e0).min(t64 - e1);
        let hi = (self.b64 + e0).max(t64 + e1);
        padded_bounds(lo, hi, self.scale)
    }

    /// Lateral area `pi (r0 + r1) slant`.
    pub fn area(&self) -> f32 {
        (0.5 * TAU * (self.r0 + self.r1) * self.slant) as f32
    }

    /// The surface point at `uv` (clamped to `[0,1]^2`).
    pub fn at_uv(&self, uv: Vec2) -> SurfacePoint {
        let uv = uv.clamp(Vec2::ZERO, Vec2::ONE);
        let zeta = self.zeta_of_v(uv.y as f64);
        let (s, c) = (TAU * uv.x as f64).sin_cos();
        self.surface(c, s, zeta * self.h64, uv)
    }

    /// The height fraction at area fraction `v` in `[0, 1]`.
    #[inline]
    fn zeta_of_v(&self, v: f64) -> f64 {
        // Invert v(zeta) without cancellation: the radius is sqrt(r0^2 (1-v) + r1^2 v) and
        // zeta = (r0 + r1) v / (r0 + r(v)), the rationalised root of the quadratic (finite for
        // equal radii, and for r0 = 0 it is sqrt(v)).
        let r = (self.r0 * self.r0 * (1.0 - v) + self.r1 * self.r1 * v).sqrt();
        let den = self.r0 + r;
        if den > 0.0 {
            ((self.r0 + self.r1) * v / den).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// Parameters of `p`: its angle around the axis and the area fraction at its clamped height.
    pub fn uv_of(&self, p: Vec3) -> Vec2 {
        let o = in_frame(p.as_dvec3() - self.b64, self.x64, self.y64, self.a64);
        Vec2::new(
            angle_fraction(o.y, o.x),
            self.v_of_zeta((o.z / self.h64).clamp(0.0, 1.0)),
        )
    }

    /// Exact area of the `[u0,u1] x [v0,v1]` part: `area * du * dv` (equal-area map).
    pub fn area_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> f32 {
        let area = 0.5 * TAU * (self.r0 + self.r1) * self.slant;
        (area * clipped_len(u0, u1) * clipped_len(v0, v1)) as f32
    }

    /// Uniform point by area; the map is equal-area, so this is `at_uv(u)`.
    pub fn sample_uniform(&self, u: Vec2) -> SurfacePoint {
        self.at_uv(u)
    }

    /// The point `(radius, height)` of the generator at area fraction `v`, as [`Cone::at_uv`]
    /// places it.
    #[inline]
    fn generator(&self, v: f32) -> (f64, f64) {
        let z = self.zeta_of_v(v as f64) * self.h64;
        ((self.r0 + self.k * z).max(0.0), z)
    }

    /// Bounds of the `[u0,u1] x [v0,v1]` band: along each world axis the coordinate is
    /// `base_i + rho (x_i cos phi + y_i sin phi) + axis_i z` with `(rho, z)` on a straight
    /// generator segment; for a fixed angle it is affine along the segment, for a fixed height
    /// affine in the angular term, so the extremes are at the segment's ends combined with the
    /// angular term's extremes (at the ends of the angle range or where that axis peaks inside
    /// it). Exact, padded by the rounding error.
    pub fn bounds_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> Aabb {
        let r = uv_rect(u0, u1, v0, v1);
        if is_whole(r) {
            return self.bounds();
        }
        let [u0, u1, v0, v1] = r;
        revolved_bounds(
            self.b64,
            (self.x64, self.y64, self.a64),
            (TAU * u0 as f64, TAU * u1 as f64),
            self.generator(v0),
            self.generator(v1),
            self.scale,
        )
    }

    /// The cone of the outward normals of the `[u0,u1] x [v0,v1]` band (they depend on the
    /// angle only and make a constant angle with the axis): for less than half a turn, the
    /// smallest cone, through the normals at both ends of the angle range; otherwise the cone
    /// about the axis (or its opposite, on the side the normals lean to) through all of them.
    pub fn normal_cone_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> (Vec3, f32) {
        let [u0, u1, _, _] = uv_rect(u0, u1, v0, v1).map(f64::from);
        revolved_normal_cone(
            (self.x64, self.y64, self.a64),
            self.n_rad,
            self.n_ax,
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

    /// Distance from the cone's (infinite) quadric along the radial direction, scaled to a
    /// true distance by the normal's radial component.
    fn cone_dist(c: &Cone) -> impl Fn(Vec3) -> f64 + '_ {
        move |p| {
            let b = c.base().as_dvec3();
            let h = (c.top().as_dvec3() - b).length();
            let a = (c.top().as_dvec3() - b) / h;
            let o = p.as_dvec3() - b;
            let z = a.dot(o);
            let (r0, r1) = (c.base_radius() as f64, c.top_radius() as f64);
            let r = r0 + (r1 - r0) * z / h;
            ((o - a * z).length() - r).abs() * h / h.hypot(r1 - r0)
        }
    }

    #[test]
    fn known_hits() {
        // Base radius 2 at z = 0 to apex at z = 2 (45 degrees).
        let c = Cone::new(Vec3::ZERO, 2.0, Vec3::Z * 2.0, 0.0).unwrap();
        let s2 = std::f32::consts::FRAC_1_SQRT_2;
        // Horizontal ray at z = 1 from +x: radius 1 there.
        let h = c
            .intersect(&Ray::new(Vec3::new(5.0, 0.0, 1.0), -Vec3::X), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 4.0).abs() < 1e-6);
        assert!(h.point.abs_diff_eq(Vec3::new(1.0, 0.0, 1.0), 1e-6));
        assert!(
            h.normal.abs_diff_eq(Vec3::new(s2, 0.0, s2), 1e-6),
            "{}",
            h.normal
        );
        // Area fraction at half height: h (2 r0 + (r1 - r0) h) / (r0 + r1) = 0.5 * 3 / 2.
        assert!((h.uv.y - 0.75).abs() < 1e-6);
        // Down the axis from above: through the apex, then nothing (inside the cone there is
        // no far wall along the axis... it exits through the open base).
        let h = c
            .intersect(&Ray::new(Vec3::new(0.0, 0.0, 3.0), -Vec3::Z), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 1.0).abs() < 1e-5 && (h.uv.y - 1.0).abs() < 1e-6);
        assert!(c
            .intersect(&Ray::new(Vec3::new(0.0, 0.0, 1.0), -Vec3::Z), 0.0, 100.0)
            .is_none());
        // From inside, upward horizontal: wall at the radius of that height.
        let h = c
            .intersect(&Ray::new(Vec3::new(0.0, 0.0, 0.5), Vec3::Y), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 1.5).abs() < 1e-6 && h.normal.abs_diff_eq(Vec3::new(0.0, s2, s2), 1e-6));
        // Along a generator line direction from inside (a == 0: the linear case).
        let d = Vec3::new(-1.0, 0.0, 1.0).normalize();
        let h = c.intersect(&Ray::new(Vec3::new(0.5, 0.0, 0.0), d), 0.0, 100.0);
        let h = h.expect("hits the wall on the far side");
        assert!(h.point.x < 0.0 && cone_dist(&c)(h.point) < 1e-6);
        // Area: pi (r0 + r1) slant.
        let slant = 8f32.sqrt();
        assert!((c.area() - std::f32::consts::PI * 2.0 * slant).abs() < 1e-5);
        // Truncated, widening upward: normal points down-and-out.
        let t = Cone::new(Vec3::ZERO, 1.0, Vec3::Z, 2.0).unwrap();
        let h = t
            .intersect(&Ray::new(Vec3::new(5.0, 0.0, 0.5), -Vec3::X), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 3.5).abs() < 1e-6 && h.normal.abs_diff_eq(Vec3::new(s2, 0.0, -s2), 1e-6));
        // Equal radii behave as a cylinder.
        let e = Cone::new(Vec3::ZERO, 1.0, Vec3::Z, 1.0).unwrap();
        let h = e
            .intersect(&Ray::new(Vec3::new(5.0, 0.0, 0.3), -Vec3::X), 0.0, 100.0)
            .unwrap();
        assert!((h.t - 4.0).abs() < 1e-6 && (h.uv.y - 0.3).abs() < 1e-6);
        assert!(h.normal.abs_diff_eq(Vec3::X, 1e-6));
        // The tangent is angle 0 at the base rim.
        let sp = t.at_uv(Vec2::ZERO);
        assert!(sp.point.abs_diff_eq(t.tangent(), 1e-6));
    }

    #[test]
    fn misses_grazing_and_interval() {
        let c = Cone::new(Vec3::ZERO, 1.0, Vec3::Z, 0.5).unwrap();
        // Beside, above and below.
        assert!(c
            .intersect(&Ray::new(Vec3::new(-5.0, 1.01, 0.0), Vec3::X), 0.0, 99.0)
            .is_none());
        assert!(c
            .intersect(&Ray::new(Vec3::new(-5.0, 0.0, 1.01), Vec3::X), 0.0, 99.0)
            .is_none());
        assert!(c
            .intersect(&Ray::new(Vec3::new(-5.0, 0.0, -0.01), Vec3::X), 0.0, 99.0)
            .is_none());
        // The other nappe of the quadric (above the apex at z = 2) is not part of the cone.
        assert!(c
            .intersect(&Ray::new(Vec3::new(-5.0, 0.0, 3.0), Vec3::X), 0.0, 99.0)
            .is_none());
        // Grazing at z = 0.5 (radius 0.75) just inside the silhouette.
        let y = 0.7499f32;
        let h = c
            .intersect(&Ray::new(Vec3::new(-5.0, y, 0.5), Vec3::X), 0.0, 99.0)
            .unwrap();
        let half = (0.75f64 * 0.75 - (y as f64).powi(2)).sqrt() as f32;
        assert!((h.t - (5.0 - half)).abs() < 1e-5);
        // Open interval.
        let r = Ray::new(Vec3::new(-5.0, 0.0, 0.5), Vec3::X);
        assert!((c.intersect(&r, 0.0, 99.0).unwrap().t - 4.25).abs() < 1e-6);
        assert!((c.intersect(&r, 4.25, 99.0).unwrap().t - 5.75).abs() < 1e-6);
        assert!(c.intersect(&r, 0.0, 4.25).is_none());
        assert!(c.intersect(&r, 4.3, 5.75).is_none());
        // A far-away origin hits a small cone precisely.
        let small = Cone::new(
            Vec3::new(0.0, 0.0, 1e3),
            0.01,
            Vec3::new(0.0, 0.01, 1e3),
            0.0,
        )
        .unwrap();
        // At height 0.005 along the axis (+y) the radius is 0.005.
        let r = Ray::new(Vec3::new(0.0, 0.005, 0.0), Vec3::Z);
        let h = small.intersect(&r, 0.0, f32::INFINITY).unwrap();
        assert!((h.t - (1e3 - 0.005)).abs() < 1e-4, "{}", h.t);
        assert!(cone_dist(&small)(h.point) <= 1e-4);
    }

    #[test]
    fn rejects_bad_input() {
        let (b, t) = (Vec3::ZERO, Vec3::Z);
        let nan = Vec3::splat(f32::NAN);
        assert_eq!(
            Cone::new(nan, 1.0, t, 0.0),
            Err(GeometryError::NotFinite("cone base"))
        );
        assert_eq!(
            Cone::new(b, 1.0, nan, 0.0),
            Err(GeometryError::NotFinite("cone top"))
        );
        assert!(matches!(
            Cone::new(b, f32::NAN, t, 0.0),
            Err(GeometryError::NotFinite(_))
        ));
        assert!(matches!(
            Cone::new(b, 1.0, t, f32::INFINITY),
            Err(GeometryError::NotFinite(_))
        ));
        assert!(matches!(
            Cone::new(b, -1.0, t, 0.0),
            Err(GeometryError::NotPositive { .. })
        ));
        assert!(matches!(
            Cone::new(b, 1.0, t, -0.5),
            Err(GeometryError::NotPositive { .. })
        ));
        assert!(matches!(
            Cone::new(b, 0.0, t, 0.0),
            Err(GeometryError::Degenerate(_))
        ));
        assert!(matches!(
            Cone::new(t, 1.0, t, 0.0),
            Err(GeometryError::Degenerate(_))
        ));
        assert!(matches!(
            Cone::new(b, 1.0, t * 1e-7, 0.0),
            Err(GeometryError::Degenerate(_))
        ));
        let far = Vec3::splat(1e4);
        assert!(matches!(
            Cone::new(far, 1e-6, far + t, 0.0),
            Err(GeometryError::Degenerate(_))
        ));
        assert!(Cone::new(b, 0.0, t, 1.0).is_ok());
        assert!(Cone::new(b, 1e-3, t * 1e-3, 0.0).is_ok());
    }

    fn random_cone(rng: &mut Rng, size: f32, offset: Vec3, kind: u32) -> Cone {
        let b = offset + rand_dir(rng) * size * 0.3;
        let t = b + rand_dir(rng) * size * (0.5 + 1.5 * rng.next_f32());
        let (r0, r1) = match kind % 4 {
            0 => (size * (0.2 + rng.next_f32()), 0.0),
            1 => (0.0, size * (0.2 + rng.next_f32())),
            2 => (size * (0.2 + rng.next_f32()), size * (0.2 + rng.next_f32())),
            _ => (size * 0.5, size * 0.5),
        };
        Cone::new(b, r0, t, r1).unwrap()
    }

    #[test]
    fn common_properties() {
        let mut rng = Rng::new(81, 0);
        for kind in 0..4 {
            let c = random_cone(&mut rng, 1.0, Vec3::ZERO, kind);
            check_common(&Shape::Cone(c.clone()), 80 + kind as u64, &cone_dist(&c));
        }
        for (i, &(size, offset)) in COMMON_SCALES.iter().enumerate() {
            for kind in 0..4 {
                let c = random_cone(&mut rng, size, offset, kind);
                let seed = 90 + 4 * i as u64 + kind as u64;
                check_common(&Shape::Cone(c.clone()), seed, &cone_dist(&c));
            }
        }
    }

    #[test]
    fn at_uv_inverts_the_area_fraction() {
        let mut rng = Rng::new(82, 0);
        for kind in 0..4 {
            let c = random_cone(&mut rng, 1.0, Vec3::ZERO, kind);
            for i in 0..=100 {
                let v = i as f32 / 100.0;
                let p = c.at_uv(Vec2::new(0.3, v)).point;
                let z = (p - c.base()).dot(c.axis()) / c.height();
                let (r0, r1) = (c.base_radius(), c.top_radius());
                let back = z * (2.0 * r0 + (r1 - r0) * z) / (r0 + r1);
                assert!((back - v).abs() < 1e-5, "v {v} -> zeta {z} -> {back}");
            }
        }
    }

    #[test]
    fn hit_error_bounds_the_distance_to_the_surface() {
        let mut rng = Rng::new(86, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            for kind in 0..4 {
                let c = random_cone(&mut rng, size, offset, kind);
                let seed = 87 + 4 * i as u64 + kind as u64;
                check_hit_error(&Shape::Cone(c.clone()), seed, size, &cone_dist(&c));
            }
        }
    }

    #[test]
    fn no_self_intersection_at_any_scale() {
        let mut rng = Rng::new(83, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            for kind in 0..4 {
                let c = random_cone(&mut rng, size, offset, kind);
                let shape = Shape::Cone(c.clone());
                check_self_intersection(&shape, 90 + i as u64, size * 2.0, &|o, n, w| {
                    let (b, t) = (c.base(), c.top());
                    expect_quadric(b, t, c.base_radius(), c.top_radius(), o, n, w)
                });
            }
        }
    }

    #[test]
    fn enum_dispatch_matches() {
        let mut rng = Rng::new(84, 0);
        let c = random_cone(&mut rng, 1.0, Vec3::ZERO, 2);
        check_dispatch(&Shape::Cone(c.clone()), 85, &|r, a, b| c.intersect(r, a, b));
    }

    #[test]
    fn uv_rect_queries() {
        let mut rng = Rng::new(130, 0);
        for (i, &(size, offset)) in RECT_SCALES.iter().enumerate() {
            for kind in 0..4 {
                let c = random_cone(&mut rng, size, offset, kind);
                check_uv_rects(&Shape::Cone(c), 131 + 4 * i as u64 + kind as u64);
            }
        }
        // 45 degrees, apex up: the normals lean up by 45 degrees. All the way round: the cone
        // about +z of 45 degrees; a quarter: through the two end normals.
        let c = Cone::new(Vec3::ZERO, 2.0, Vec3::Z * 2.0, 0.0).unwrap();
        let (axis, cos) = c.normal_cone_of_uv_rect(0.0, 1.0, 0.0, 1.0);
        assert!(axis.abs_diff_eq(Vec3::Z, 1e-6), "{axis}");
        assert!(
            (cos - std::f32::consts::FRAC_1_SQRT_2).abs() < 2e-6,
            "{cos}"
        );
        let (x, y) = (c.tangent(), Vec3::Z.cross(c.tangent()));
        let (n0, n1) = ((x + Vec3::Z).normalize(), (y + Vec3::Z).normalize());
        let (axis, cos) = c.normal_cone_of_uv_rect(0.0, 0.25, 0.3, 0.6);
        assert!(axis.abs_diff_eq((n0 + n1).normalize(), 1e-6), "{axis}");
        assert!((cos - axis.dot(n0)).abs() < 2e-6, "{cos}");
        // The lower half by area, v <= 1/2 (radius from 2 down to sqrt(2)), all round.
        let b = c.bounds_of_uv_rect(0.0, 1.0, 0.0, 0.5);
        let h = 2.0 - 2f32.sqrt();
        assert!(b.min.abs_diff_eq(Vec3::new(-2.0, -2.0, 0.0), 1e-5), "{b:?}");
        assert!(b.max.abs_diff_eq(Vec3::new(2.0, 2.0, h), 1e-5), "{b:?}");
    }

    #[test]
    fn intersect_t_matches_intersect() {
        let mut rng = Rng::new(150, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let c = random_cone(&mut rng, size, offset, i as u32);
            check_intersect_t(&Shape::Cone(c), 151 + i as u64);
        }
    }
}
