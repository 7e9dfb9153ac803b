//! Planar convex triangles and quadrilaterals with a bilinear (u, v) map; larger convex
//! polygons are split into them by [`Polygon::split_convex`].
use super::*;

/// A planar convex polygon of 3 or 4 vertices, counter-clockwise seen from the front.
///
/// The front normal is the normalised Newell normal of the vertices, so the vertex order
/// defines the front (right-hand rule): a polygon given clockwise simply faces the other way.
/// The surface is the plane through the vertices' mean with that normal; the vertices are
/// projected onto it (they may be up to `1e-4` of the diameter off it), and [`Polygon::vertices`]
/// returns the projected ones.
///
/// Parameters: the bilinear map `P(u, v) = (1-u)(1-v) p0 + u(1-v) p1 + u v p2 + (1-u) v p3`;
/// for a triangle `p3 = p2`, so the edge `v = 1` collapses onto `p2`. The area density is
/// affine in `(u, v)` (exact integrals by the midpoint rule) but not constant, so uniform
/// `(u, v)` is not uniform by area; [`Polygon::sample_uniform`] samples by area.
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    // Kept small (it sizes the `Shape` enum): everything derivable cheaply is derived.
    /// Projected vertices; `verts[3] == verts[2]` for a triangle.
    verts: [Vec3; 4],
    count: usize,
    /// Plane frame: a point of the plane, in-plane axes, unit normal.
    c64: DVec3,
    x64: DVec3,
    y64: DVec3,
    n64: DVec3,
    /// Vertices in plane coordinates; `q[3] == q[2]` for a triangle.
    q: [DVec2; 4],
    area: f64,
    /// Tolerance of the edge tests (`cross(edge, p - q_i) >= -edge_tol`).
    edge_tol: f64,
    scale: f64,
}

/// A validated planar convex polygon: its plane (origin, in-plane axes, normal) and the
/// vertices in plane coordinates.
struct Planar {
    c: DVec3,
    x: DVec3,
    y: DVec3,
    n: DVec3,
    q: Vec<DVec2>,
    diam: f64,
    pos: f64,
}

/// Checks that `vertices` form a planar convex polygon (any n >= 3) and projects them onto its
/// plane. All tolerances are relative to the polygon's diameter (or to the f32 resolution at
/// its position), so the answer does not depend on the scene's scale.
fn validate(vertices: &[Vec3]) -> Result<Planar, GeometryError> {
    let n = vertices.len();
    if n < 3 {
        return Err(GeometryError::Invalid(format!(
            "a polygon needs at least 3 vertices (got {n})"
        )));
    }
    for v in vertices {
        check_finite(&v.to_array(), "polygon vertex")?;
    }
    let p: Vec<DVec3> = vertices.iter().map(|v| v.as_dvec3()).collect();
    let (lo, hi) = p
        .iter()
        .fold((p[0], p[0]), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let diam = (hi - lo).length();
    let pos = lo.abs().max(hi.abs()).max_element();
    if diam <= min_length_at(pos) {
        return Err(GeometryError::Degenerate("polygon (zero area)"));
    }
    for i in 0..n {
        if (p[(i + 1) % n] - p[i]).length() <= 1e-6 * diam {
            return Err(GeometryError::Degenerate("polygon (repeated vertex)"));
        }
    }
    // Newell's normal about the mean: twice the vector area, robust for any planar polygon and
    // the least-squares-like choice for slightly non-planar ones.
    let mean = p.iter().sum::<DVec3>() / n as f64;
    let newell: DVec3 = (0..n)
        .map(|i| (p[i] - mean).cross(p[(i + 1) % n] - mean))
        .sum();
    let len = newell.length();
    if len <= 2e-7 * diam * diam {
        return Err(GeometryError::Degenerate("polygon (zero area)"));
    }
    let normal = newell / len;
    // Report the vertex farthest from the plane: the one to fix.
    let (vertex, distance) = p
        .iter()
        .map(|v| (*v - mean).dot(normal).abs())
        .enumerate()
        .fold(
            (0, 0.0),
            |best, (i, d)| if d > best.1 { (i, d) } else { best },
        );
    if distance > 1e-4 * diam {
        return Err(GeometryError::NonPlanar {
            vertex,
            distance: distance as f32,
        });
    }
    let (x, y, normal) = frame64(normal);
    let q: Vec<DVec2> = p
        .iter()
        .map(|v| DVec2::new((*v - mean).dot(x), (*v - mean).dot(y)))
        .collect();
    // Convexity: every turn is to the left (the Newell normal makes the polygon positively
    // oriented), up to the rounding of the f32 input (collinear vertices are accepted), and the
    // turns add up to one revolution (a star polygon turns left everywhere but twice round).
    let quantum = 4.0 * f32::EPSILON as f64 * pos;
    let mut turning = 0.0;
    for i in 0..n {
        let a = q[i] - q[(i + n - 1) % n];
        let b = q[(i + 1) % n] - q[i];
        let (la, lb) = (a.length(), b.length());
        let cr = cross2(a, b);
        let tol = 1e-7 * la * lb + quantum * (la + lb);
        if cr < -tol || (cr.abs() <= tol && a.dot(b) < 0.0) {
            return Err(GeometryError::NonConvex(i));
        }
        turning += cr.max(0.0).atan2(a.dot(b));
        if turning > TAU * (1.0 + 1e-6) {
            return Err(GeometryError::NonConvex(i));
        }
    }
    Ok(Planar {
        c: mean,
        x,
        y,
        n: normal,
        q,
        diam,
        pos,
    })
}

impl Polygon {
    /// A triangle or convex quadrilateral (3 or 4 vertices, counter-clockwise seen from the
    /// front).
    ///
    /// Errors: `Invalid` for fewer than 3 or more than 4 vertices (use
    /// [`Polygon::split_convex`] for larger polygons); `NotFinite`; `Degenerate` for zero area
    /// or repeated consecutive vertices, or an area below `f32::MIN_POSITIVE` (`NotFinite`
    /// when the area or bounds overflow f32); `NonPlanar` when a vertex is more than `1e-4` of
    /// the diameter off the plane; `NonConvex(i)` when the outline turns the wrong way at vertex
    /// `i` or winds more than once.
    pub fn new(vertices: &[Vec3]) -> Result<Self, GeometryError> {
        if vertices.len() > 4 {
            return Err(GeometryError::Invalid(format!(
                "a polygon has 3 or 4 vertices (got {}): split larger convex polygons with \
                 Polygon::split_convex",
                vertices.len()
            )));
        }
        let pl = validate(vertices)?;
        let idx: &[usize] = if vertices.len() == 3 {
            &[0, 1, 2]
        } else {
            &[0, 1, 2, 3]
        };
        Self::from_planar(&pl, idx).checked()
    }

    /// Validates a planar convex polygon of any number `n >= 3` of vertices as a whole (same
    /// rules and errors as [`Polygon::new`]) and splits it into a fan from vertex 0 of quads
    /// `(0, k, k+1, k+2)`, plus a final triangle when needed. All pieces share the whole
    /// polygon's plane exactly, so their common edges match. Pieces of zero area (runs of
    /// collinear vertices) are left out.
    pub fn split_convex(vertices: &[Vec3]) -> Result<Vec<Polygon>, GeometryError> {
        let pieces = Self::split_convex_indexed(vertices)?;
        Ok(pieces.into_iter().map(|(p, _)| p).collect())
    }

    /// [`Polygon::split_convex`], returning with each piece the indices into `vertices` of its
    /// vertices (in the piece's order).
    pub fn split_convex_indexed(
        vertices: &[Vec3],
    ) -> Result<Vec<(Polygon, Vec<usize>)>, GeometryError> {
        let pl = validate(vertices)?;
        let n = vertices.len();
        let mut fan = Vec::with_capacity(n / 2);
        let mut k = 1;
        while k + 2 < n {
            fan.push(vec![0, k, k + 1, k + 2]);
            k += 2;
        }
        if k + 1 < n {
            fan.push(vec![0, k, k + 1]);
        }
        let mut out = Vec::with_capacity(fan.len());
        for idx in fan {
            let p = Self::from_planar(&pl, &idx);
            if p.area > 1e-12 * pl.diam * pl.diam {
                out.push((p.checked()?, idx));
            }
        }
        Ok(out)
    }

    /// `self` if its area and bounds are within the f32 range (see [`check_extent`]).
    fn checked(self) -> Result<Self, GeometryError> {
        check_extent(
            self.area(),
            self.bounds(),
            "polygon area or bounds",
            "polygon (area below the f32 range)",
        )?;
        Ok(self)
    }

    /// The piece of the validated polygon `pl` with vertices `idx` (3 or 4 of them, convex).
    fn from_planar(pl: &Planar, idx: &[usize]) -> Self {
        let count = idx.len();
        let q2 = pl.q[idx[2]];
        let q = [
            pl.q[idx[0]],
            pl.q[idx[1]],
            q2,
            if count == 4 { pl.q[idx[3]] } else { q2 },
        ];
        let verts = q.map(|p| (pl.c + pl.x * p.x + pl.y * p.y).as_vec3());
        let mut poly = Polygon {
            verts,
            count,
            c64: pl.c,
            x64: pl.x,
            y64: pl.y,
            n64: pl.n,
            q,
            area: 0.0,
            edge_tol: EDGE_EPS * pl.diam * pl.diam,
            scale: pl.pos + pl.diam,
        };
        let j = poly.jacobian();
        poly.area = j[0] + 0.5 * (j[1] + j[2]);
        poly
    }

    /// The bilinear map `q0 + u e + v f + u v g` as `(e, f, g)`.
    #[inline]
    fn bilinear(&self) -> (DVec2, DVec2, DVec2) {
        let [q0, q1, q2, q3] = self.q;
        (q1 - q0, q3 - q0, q0 - q1 + q2 - q3)
    }

    /// The area density `|dP/du x dP/dv| = cross(e + v g, f + u g)` as `j0 + j1 u + j2 v`
    /// (affine since `cross(g, g) = 0`).
    #[inline]
    fn jacobian(&self) -> [f64; 3] {
        let (e, f, g) = self.bilinear();
        [cross2(e, f), cross2(e, g), cross2(g, f)]
    }

    /// The vertices (3 or 4), projected onto the polygon's plane.
    pub fn vertices(&self) -> &[Vec3] {
        &self.verts[..self.count]
    }

    /// The unit front normal (normalised Newell normal).
    pub fn normal(&self) -> Vec3 {
        self.n64.as_vec3()
    }

    /// True for a triangle (3 vertices).
    pub fn is_triangle(&self) -> bool {
        self.count == 3
    }

    /// The surface point at plane coordinates `p`.
    #[inline]
    fn surface(&self, p: DVec2, uv: Vec2) -> SurfacePoint {
        SurfacePoint::rounded(
            self.c64 + self.x64 * p.x + self.y64 * p.y,
            self.scale,
            self.n64.as_vec3(),
            uv,
        )
    }

    /// Inverse of the bilinear map at plane coordinates `p`, clamped to `[0,1]^2`.
    fn uv_2d(&self, p: DVec2) -> Vec2 {
        let h = p - self.q[0];
        let (e, f, g) = self.bilinear();
        let (u, v) = if self.count == 3 {
            // P = (1-v)((1-u) p0 + u p1) + v p2: barycentric coordinates a (of p1) and b (of
            // p2) give v = b and u = a / (1 - b); u is arbitrary at the apex v = 1.
            let j = cross2(e, f);
            let a = cross2(h, f) / j;
            let b = cross2(e, h) / j;
            let u = if 1.0 - b > 1e-12 { a / (1.0 - b) } else { 0.5 };
            (u, b)
        } else {
            // h - v f = u (e + v g), so cross(h - v f, e + v g) = 0:
            // k2 v^2 + k1 v + k0 = 0, solved without cancellation; of its (up to) two roots
            // keep the one whose (u, v) is in (or nearest to) the unit square.
            let k2 = cross2(g, f);
            let k1 = cross2(e, f) + cross2(h, g);
            let k0 = cross2(h, e);
            let mut cand = [f64::NAN; 2];
            if k2 == 0.0 {
                cand[0] = -k0 / k1;
            } else {
                let disc = (k1 * k1 - 4.0 * k0 * k2).max(0.0);
                let q = -0.5 * (k1 + disc.sqrt().copysign(k1));
                cand = [q / k2, k0 / q];
            }
            let mut best = (0.5, 0.5, f64::INFINITY);
            for v in cand {
                if !v.is_finite() {
                    continue;
                }
                let den = e + g * v;
                let dd = den.length_squared();
                if dd <= 0.0 {
                    continue;
                }
                let u = (h - f * v).dot(den) / dd;
                let out = (u - u.clamp(0.0, 1.0)).abs() + (v - v.clamp(0.0, 1.0)).abs();
                if out < best.2 {
                    best = (u, v, out);
                }
            }
            (best.0, best.1)
        };
        Vec2::new((u as f32).clamp(0.0, 1.0), (v as f32).clamp(0.0, 1.0))
    }

    /// The ray parameter and plane coordinates of the hit with `t` in `(tmin, tmax)`, after
    /// every accept/reject test: the part [`Polygon::intersect`] and [`Polygon::intersect_t`]
    /// share.
    #[inline(always)]
    fn hit_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, DVec2)> {
        let (t32, rel) = plane_hit(ray, self.c64, self.n64, tmin, tmax)?;
        let p = DVec2::new(self.x64.dot(rel), self.y64.dot(rel));
        // Inside every edge; for a triangle the edge q2 -> q3 is zero and always passes.
        for i in 0..4 {
            let a = self.q[i];
            if cross2(self.q[(i + 1) & 3] - a, p - a) < -self.edge_tol {
                return None;
            }
        }
        Some((t32, p))
    }

    /// Closest intersection with `t` in the open interval `(tmin, tmax)`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<Hit> {
        let (t32, p) = self.hit_t(ray, tmin, tmax)?;
        // The point rebuilt from plane coordinates lies on the plane to f64 precision.
        Some(self.surface(p, self.uv_2d(p)).into_hit(t32))
    }

    /// The `t` of [`Polygon::intersect`]'s hit (bit for bit), without building the hit (in
    /// particular without inverting the bilinear map).
    #[inline]
    pub fn intersect_t(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<f32> {
        self.hit_t(ray, tmin, tmax).map(|h| h.0)
    }

    /// Axis-aligned bounds of the vertices (padded by the rounding error).
    pub fn bounds(&self) -> Aabb {
        let v0 = self.c64 + self.x64 * self.q[0].x + self.y64 * self.q[0].y;
        let (lo, hi) = self.q[1..self.count]
            .iter()
            .map(|p| self.c64 + self.x64 * p.x + self.y64 * p.y)
            .fold((v0, v0), |(lo, hi), p| (lo.min(p), hi.max(p)));
        padded_bounds(lo, hi, self.scale)
    }

    /// Surface area.
    pub fn area(&self) -> f32 {
        self.area as f32
    }

    /// The bilinear map at `uv` (clamped to `[0,1]^2`).
    pub fn at_uv(&self, uv: Vec2) -> SurfacePoint {
        let uv = uv.clamp(Vec2::ZERO, Vec2::ONE);
        let (u, v) = (uv.x as f64, uv.y as f64);
        self.surface(self.plane_point(u, v), uv)
    }

    /// The bilinear map at `(u, v)`, in plane coordinates.
    #[inline]
    fn plane_point(&self, u: f64, v: f64) -> DVec2 {
        let (e, f, g) = self.bilinear();
        self.q[0] + e * u + f * v + g * (u * v)
    }

    /// Parameters of the projection of `p` onto the plane (the bilinear map inverted),
    /// clamped to `[0,1]^2`.
    pub fn uv_of(&self, p: Vec3) -> Vec2 {
        let rel = p.as_dvec3() - self.c64;
        self.uv_2d(DVec2::new(self.x64.dot(rel), self.y64.dot(rel)))
    }

    /// Exact area of the `[u0,u1] x [v0,v1]` part: the density is affine, so the midpoint rule
    /// is exact.
    pub fn area_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> f32 {
        let (du, dv) = (clipped_len(u0, u1), clipped_len(v0, v1));
        if du == 0.0 || dv == 0.0 {
            return 0.0;
        }
        let um = u0.clamp(0.0, 1.0) as f64 + 0.5 * du;
        let vm = v0.clamp(0.0, 1.0) as f64 + 0.5 * dv;
        let [j0, j1, j2] = self.jacobian();
        let j = j0 + j1 * um + j2 * vm;
        (du * dv * j.max(0.0)) as f32
    }

    /// A point uniform by area: one of the triangles `(p0, p1, p2)`, `(p0, p2, p3)` chosen by
    /// area, sampled uniformly, with its parameters from [`Polygon::uv_of`]'s inversion.
    pub fn sample_uniform(&self, u: Vec2) -> SurfacePoint {
        let (mut s, t) = (u.x as f64, u.y as f64);
        let [q0, q1, q2, q3] = self.q;
        // Share of the area in the first triangle (1 for a triangle, whose q3 == q2).
        let frac = (0.5 * cross2(q1 - q0, q2 - q0) / self.area).clamp(0.0, 1.0);
        let (a, b, c) = if s < frac || frac >= 1.0 {
            s /= frac;
            (q0, q1, q2)
        } else {
            s = (s - frac) / (1.0 - frac);
            (q0, q2, q3)
        };
        let r = s.clamp(0.0, 1.0).sqrt();
        let p = a * (1.0 - r) + b * (r * (1.0 - t)) + c * (r * t);
        self.surface(p, self.uv_2d(p))
    }

    /// Bounds of the `[u0,u1] x [v0,v1]` part: a bilinear patch lies in the convex hull of its
    /// four corners (each point is a convex combination of them, with the bilinear weights), and
    /// the corners are on it, so the box of the corners is exact (padded by the rounding
    /// error).
    pub fn bounds_of_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32) -> Aabb {
        let r = uv_rect(u0, u1, v0, v1);
        if is_whole(r) {
            return self.bounds();
        }
        let [u0, u1, v0, v1] = r.map(f64::from);
        let c = [(u0, v0), (u1, v0), (u1, v1), (u0, v1)].map(|(u, v)| {
            let p = self.plane_point(u, v);
            self.c64 + self.x64 * p.x + self.y64 * p.y
        });
        let (lo, hi) = c[1..]
            .iter()
            .fold((c[0], c[0]), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        padded_bounds(lo, hi, self.scale)
    }

    /// `(normal, 1.0)`: the front normal is constant.
    pub fn normal_cone_of_uv_rect(&self, _u0: f32, _u1: f32, _v0: f32, _v1: f32) -> (Vec3, f32) {
        (self.n64.as_vec3(), 1.0)
    }

    /// A point uniform by area in the `[u0,u1] x [v0,v1]` part, sampled exactly in `(u, v)`:
    /// the area density `j0 + j1 u + j2 v` is affine, so `v` is drawn from its marginal over
    /// the rectangle (affine in `v`, the density at `u`'s midpoint) with `u.y`, then `u` from
    /// the conditional (affine in `u`) with `u.x`, each by inverting its quadratic CDF
    /// (`sample_linear`). The pdf by area is `1 / area_of_uv_rect`.
    pub fn sample_uv_rect(&self, u0: f32, u1: f32, v0: f32, v1: f32, u: Vec2) -> SurfacePoint {
        let [a0, a1, b0, b1] = uv_rect(u0, u1, v0, v1);
        let [j0, j1, j2] = self.jacobian();
        let density = |u: f64, v: f64| (j0 + j1 * u + j2 * v).max(0.0);
        let (u0, u1, v0, v1) = (a0 as f64, a1 as f64, b0 as f64, b1 as f64);
        let um = 0.5 * (u0 + u1);
        let tv = sample_linear(u.y as f64, density(um, v0), density(um, v1));
        let v = (v0 + (v1 - v0) * tv) as f32;
        let v = v.clamp(b0, b1);
        let tu = sample_linear(u.x as f64, density(u0, v as f64), density(u1, v as f64));
        let uu = ((u0 + (u1 - u0) * tu) as f32).clamp(a0, a1);
        self.at_uv(Vec2::new(uu, v))
    }
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use super::*;

    /// A strong trapezoid (area density ratio ~10 across it) and a quad with a straight angle
    /// at vertex 1 (zero density at that corner), both tilted out of a coordinate plane.
    fn awkward_quads() -> [Polygon; 2] {
        let tilt = |v: Vec3| Vec3::new(v.x, 0.6 * v.y, 0.8 * v.y + 0.1);
        let trap = [
            Vec3::ZERO,
            Vec3::X * 2.0,
            Vec3::new(1.1, 1.0, 0.0),
            Vec3::new(0.9, 1.0, 0.0),
        ];
        let flat = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0, Vec3::new(0.5, 1.0, 0.0)];
        [trap, flat].map(|q| Polygon::new(&q.map(tilt)).unwrap())
    }

    fn poly_dist(p: &Polygon) -> impl Fn(Vec3) -> f64 + '_ {
        move |x| plane_distance(x, p.vertices()[0], p.normal())
    }

    fn square() -> [Vec3; 4] {
        [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y]
    }

    #[test]
    fn known_hits() {
        // A trapezoid in z = 2: (0,0) (4,0) (3,2) (1,2); area (4 + 2) / 2 * 2 = 6.
        let v = [
            Vec3::new(0.0, 0.0, 2.0),
            Vec3::new(4.0, 0.0, 2.0),
            Vec3::new(3.0, 2.0, 2.0),
            Vec3::new(1.0, 2.0, 2.0),
        ];
        let p = Polygon::new(&v).unwrap();
        assert!(p.normal().abs_diff_eq(Vec3::Z, 1e-7));
        assert!((p.area() - 6.0).abs() < 1e-5);
        for (a, b) in p.vertices().iter().zip(&v) {
            assert!(a.abs_diff_eq(*b, 1e-6));
        }
        // The centre of the bilinear map: P(0.5, 0.5) = mean of the corners = (2, 1).
        let h = p
            .intersect(&Ray::new(Vec3::new(2.0, 1.0, 5.0), -Vec3::Z), 0.0, 10.0)
            .unwrap();
        assert!((h.t - 3.0).abs() < 1e-6 && h.point.abs_diff_eq(Vec3::new(2.0, 1.0, 2.0), 1e-6));
        assert!(h.uv.abs_diff_eq(Vec2::splat(0.5), 1e-6) && h.normal == p.normal());
        // P(0.25, 0.5): (1-v)[(1-u) p0 + u p1] + v[(1-u) p3 + u p2] = 0.5 (1,0) + 0.5 (1.5,2).
        let h = p
            .intersect(&Ray::new(Vec3::new(1.25, 1.0, -5.0), Vec3::Z), 0.0, 10.0)
            .unwrap();
        assert!(h.uv.abs_diff_eq(Vec2::new(0.25, 0.5), 1e-6), "{}", h.uv);
        // Outside the slanted edge.
        assert!(p
            .intersect(&Ray::new(Vec3::new(0.4, 1.5, 5.0), -Vec3::Z), 0.0, 10.0)
            .is_none());
        // Area density at the corners (u, v) = (0,0): |e x f| = |(4,0) x (1,2)| = 8; the
        // midpoint rule over the whole square gives the area.
        assert!((p.area_of_uv_rect(0.0, 1.0, 0.0, 1.0) - 6.0).abs() < 1e-5);
        assert!((p.area_of_uv_rect(0.0, 1.0, 0.0, 0.5) - 3.5).abs() < 1e-5);

        // A triangle: uv of the apex region collapses.
        let t = Polygon::new(&[Vec3::ZERO, Vec3::X * 2.0, Vec3::Y * 2.0]).unwrap();
        assert!(t.is_triangle() && (t.area() - 2.0).abs() < 1e-6);
        let h = t
            .intersect(&Ray::new(Vec3::new(0.5, 0.5, 1.0), -Vec3::Z), 0.0, 10.0)
            .unwrap();
        // v = barycentric of p2 = 0.25; u = a / (1 - v) = 0.25 / 0.75.
        assert!(
            h.uv.abs_diff_eq(Vec2::new(1.0 / 3.0, 0.25), 1e-6),
            "{}",
            h.uv
        );
        assert!(t
            .at_uv(Vec2::new(0.3, 1.0))
            .point
            .abs_diff_eq(Vec3::Y * 2.0, 1e-6));
        assert!(t
            .intersect(&Ray::new(Vec3::new(1.1, 1.1, 1.0), -Vec3::Z), 0.0, 10.0)
            .is_none());

        // Clockwise order faces the other way.
        let mut cw = square();
        cw.reverse();
        assert!(Polygon::new(&cw)
            .unwrap()
            .normal()
            .abs_diff_eq(-Vec3::Z, 1e-7));
    }

    #[test]
    fn misses_parallel_grazing_and_interval() {
        let p = Polygon::new(&square()).unwrap();
        assert!(p
            .intersect(&Ray::new(Vec3::new(-1.0, 0.5, 0.0), Vec3::X), 0.0, 9.0)
            .is_none());
        assert!(p
            .intersect(&Ray::new(Vec3::new(-1.0, 0.5, 0.1), Vec3::X), 0.0, 9.0)
            .is_none());
        assert!(p
            .intersect(&Ray::new(Vec3::new(0.5, 0.5, 1.0), Vec3::Z), 0.0, 9.0)
            .is_none());
        let d = Vec3::new(1.0, 0.2, -1e-4).normalize();
        let o = Vec3::new(0.5, 0.5, 0.0) - d * 50.0;
        let h = p.intersect(&Ray::new(o, d), 0.0, f32::INFINITY).unwrap();
        let t = -(o.z as f64) / d.z as f64;
        assert!((h.t as f64 - t).abs() < 1e-5 * t && h.point.z.abs() <= h.error);
        let r = Ray::new(Vec3::new(0.5, 0.5, 1.0), -Vec3::Z);
        assert!(p.intersect(&r, 0.0, 1.0).is_none());
        assert!(p.intersect(&r, 1.0, 2.0).is_none());
        assert!(p.intersect(&r, 0.9, 1.1).is_some());
    }

    #[test]
    fn rejects_bad_input() {
        let s = square();
        assert!(matches!(
            Polygon::new(&s[..2]),
            Err(GeometryError::Invalid(_))
        ));
        let five = [s[0], s[1], s[2], s[3], Vec3::new(-0.5, 0.5, 0.0)];
        match Polygon::new(&five) {
            Err(GeometryError::Invalid(m)) => assert!(m.contains("split_convex"), "{m}"),
            r => panic!("{r:?}"),
        }
        let mut bad = s;
        bad[2].x = f32::NAN;
        assert_eq!(
            Polygon::new(&bad),
            Err(GeometryError::NotFinite("polygon vertex"))
        );
        // Repeated vertex, all collinear, all equal.
        assert!(matches!(
            Polygon::new(&[s[0], s[1], s[1], s[3]]),
            Err(GeometryError::Degenerate(_))
        ));
        let line = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        assert!(matches!(
            Polygon::new(&line),
            Err(GeometryError::Degenerate(_))
        ));
        assert!(matches!(
            Polygon::new(&[Vec3::ONE; 3]),
            Err(GeometryError::Degenerate(_))
        ));
        // Non-planar: vertex 2 lifted by 1% of the size, at any scale.
        for scale in [1e-3f32, 1.0, 1e4] {
            let mut np = s.map(|v| v * scale);
            np[2].z = 0.01 * scale;
            match Polygon::new(&np) {
                Err(GeometryError::NonPlanar { vertex, distance }) => {
                    assert!(distance > 0.001 * scale, "{vertex} {distance}");
                }
                r => panic!("{r:?}"),
            }
            // A lift of 1e-6 of the size is within tolerance.
            let mut ok = s.map(|v| v * scale);
            ok[2].z = 1e-6 * scale;
            assert!(Polygon::new(&ok).is_ok());
        }
        // A dart (non-convex quad): the reflex vertex is 2.
        let dart = [
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.5, 0.5, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
        ];
        assert_eq!(Polygon::new(&dart), Err(GeometryError::NonConvex(2)));
        // A bow-tie (self-intersecting): inconsistent turns.
        let bow = [s[0], s[1], s[3], s[2]];
        assert!(matches!(
            Polygon::new(&bow),
            Err(GeometryError::NonConvex(_)) | Err(GeometryError::Degenerate(_))
        ));
        // A pentagram turns left everywhere but twice round.
        let star: Vec<Vec3> = (0..5)
            .map(|i| {
                let a = std::f32::consts::TAU * (2 * i) as f32 / 5.0;
                Vec3::new(a.cos(), a.sin(), 0.0)
            })
            .collect();
        assert!(matches!(
            Polygon::split_convex(&star),
            Err(GeometryError::NonConvex(_))
        ));
        // Collinear vertices on an edge are convex (a quad with a straight angle).
        let tri_like = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0, Vec3::Y];
        assert!(Polygon::new(&tri_like).is_ok());
    }

    fn random_convex(rng: &mut Rng, n: usize, size: f32, offset: Vec3) -> Vec<Vec3> {
        // Sorted random angles on an ellipse, in a random plane.
        let mut angles: Vec<f32> = (0..n).map(|_| rng.next_f32()).collect();
        angles.sort_by(f32::total_cmp);
        let (ax, ay) = (size * (0.5 + rng.next_f32()), size * (0.5 + rng.next_f32()));
        let nrm = rand_dir(rng);
        let (t, b) = crate::sampling::frame(nrm);
        let c = offset + rand_dir(rng) * size * 0.3;
        let pts: Vec<Vec3> = angles
            .iter()
            .map(|a| {
                let (s, co) = (a * std::f32::consts::TAU).sin_cos();
                c + t * (ax * co) + b * (ay * s)
            })
            .collect();
        pts
    }

    fn good_quad(rng: &mut Rng, size: f32, offset: Vec3) -> Polygon {
        loop {
            let v = random_convex(rng, 4, size, offset);
            if let Ok(p) = Polygon::new(&v) {
                let j = p.jacobian();
                let m = j[0].min(j[0] + j[1]).min(j[0] + j[2]);
                if m > 0.05 * p.area {
                    return p;
                }
            }
        }
    }

    #[test]
    fn common_properties() {
        let mut rng = Rng::new(21, 0);
        for i in 0..3 {
            let p = good_quad(&mut rng, 1.0, Vec3::ZERO);
            check_common(&Shape::Polygon(p.clone()), 30 + i, &poly_dist(&p));
        }
        let t = Polygon::new(&random_convex(&mut rng, 3, 1.0, Vec3::ZERO)).unwrap();
        check_common(&Shape::Polygon(t.clone()), 33, &poly_dist(&t));
        for (i, &(size, offset)) in COMMON_SCALES.iter().enumerate() {
            let p = good_quad(&mut rng, size, offset);
            check_common(&Shape::Polygon(p.clone()), 40 + i as u64, &poly_dist(&p));
            // A well-shaped triangle: near the apex (v -> 1) u is ill-conditioned by 1 / (1 - v)
            // already, and a sliver would multiply that by its aspect ratio.
            let t = loop {
                let t = Polygon::new(&random_convex(&mut rng, 3, size, offset)).unwrap();
                let w = t.vertices();
                let diam = (w[1] - w[0]).length().max((w[2] - w[1]).length());
                if t.area() > 0.2 * diam.max((w[0] - w[2]).length()).powi(2) {
                    break t;
                }
            };
            check_common(&Shape::Polygon(t.clone()), 50 + i as u64, &poly_dist(&t));
        }
        let s = Polygon::new(&square()).unwrap();
        check_common(&Shape::Polygon(s.clone()), 34, &poly_dist(&s));
        for (p, seed) in awkward_quads().into_iter().zip(35..) {
            check_common(&Shape::Polygon(p.clone()), seed, &poly_dist(&p));
        }
    }

    #[test]
    fn area_matches_the_shoelace_formula() {
        let mut rng = Rng::new(22, 0);
        for _ in 0..200 {
            let v = random_convex(&mut rng, 4, 1.0, Vec3::ZERO);
            let Ok(p) = Polygon::new(&v) else { continue };
            let w = p.vertices();
            let vec_area: DVec3 = (0..4)
                .map(|i| w[i].as_dvec3().cross(w[(i + 1) % 4].as_dvec3()))
                .sum::<DVec3>()
                * 0.5;
            assert!((vec_area.length() - p.area() as f64).abs() < 1e-5 * p.area() as f64);
            assert!(vec_area.normalize().dot(p.normal().as_dvec3()) > 0.999_999);
        }
    }

    #[test]
    fn split_convex_covers_the_polygon() {
        let mut rng = Rng::new(23, 0);
        for n in 3..12 {
            let v = random_convex(&mut rng, n, 1.0, Vec3::ZERO);
            let pieces = Polygon::split_convex(&v).unwrap();
            assert_eq!(pieces.len(), (n - 1) / 2);
            let whole: DVec3 = (0..n)
                .map(|i| v[i].as_dvec3().cross(v[(i + 1) % n].as_dvec3()))
                .sum::<DVec3>()
                * 0.5;
            let sum: f64 = pieces.iter().map(|p| p.area() as f64).sum();
            assert!(
                (sum - whole.length()).abs() < 1e-5 * sum,
                "{n}: {sum} vs {}",
                whole.length()
            );
            for p in &pieces {
                assert!(p.normal().dot(pieces[0].normal()) > 0.999_999);
            }
            // Rays through random points hit one piece exactly when the point is inside the
            // whole polygon (points within 1e-6 of an edge of the whole are skipped).
            let nrm = whole.normalize();
            let mean = v.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / n as f64;
            let (mut inside, mut outside) = (0, 0);
            for _ in 0..500 {
                let target = mean + rand_dir(&mut rng).as_dvec3() * 1.5 * rng.next_f32() as f64;
                let target = target - nrm * nrm.dot(target - mean);
                let side = (0..n)
                    .map(|i| {
                        let (a, b) = (v[i].as_dvec3(), v[(i + 1) % n].as_dvec3());
                        (b - a).normalize().cross(target - a).dot(nrm)
                    })
                    .fold(f64::INFINITY, f64::min);
                if side.abs() < 1e-6 {
                    continue;
                }
                let r = Ray::new((target + nrm * 3.0).as_vec3(), -nrm.as_vec3());
                let count = pieces
                    .iter()
                    .filter(|p| p.intersect(&r, 0.0, 10.0).is_some())
                    .count();
                if side > 0.0 {
                    assert_eq!(count, 1, "{n}-gon: a point inside hits {count} pieces");
                    inside += 1;
                } else {
                    assert_eq!(count, 0, "{n}-gon: a point outside hits {count} pieces");
                    outside += 1;
                }
            }
            assert!(inside > 50 && outside > 50);
        }
        // The 5-vertex example from Polygon::new's error.
        let pent = [
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.5, 1.5, 0.0),
            Vec3::Y,
        ];
        let pieces = Polygon::split_convex(&pent).unwrap();
        assert_eq!(pieces.len(), 2);
        assert!(!pieces[0].is_triangle() && pieces[1].is_triangle());
        assert!((pieces.iter().map(|p| p.area()).sum::<f32>() - 1.25).abs() < 1e-6);
        // Invalid whole polygons are rejected as a whole.
        let mut np = pent;
        np[3].z = 0.5;
        assert!(matches!(
            Polygon::split_convex(&np),
            Err(GeometryError::NonPlanar { vertex: 3, .. })
        ));
        let mut nc = pent;
        nc[2] = Vec3::new(0.5, 0.5, 0.0);
        assert_eq!(Polygon::split_convex(&nc), Err(GeometryError::NonConvex(2)));
    }

    #[test]
    fn hit_error_bounds_the_distance_to_the_surface() {
        let mut rng = Rng::new(27, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let p = good_quad(&mut rng, size, offset);
            // The polygon's own f64 plane (the surface its intersector uses).
            let (c, n) = (p.c64, p.n64);
            let dist = move |x: Vec3| (x.as_dvec3() - c).dot(n).abs();
            check_hit_error(&Shape::Polygon(p), 28 + i as u64, size, &dist);
        }
    }

    #[test]
    fn no_self_intersection_at_any_scale() {
        let mut rng = Rng::new(24, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let p = good_quad(&mut rng, size, offset);
            check_self_intersection(&Shape::Polygon(p), 70 + i as u64, size, &|_, _, _| {
                Expect::None
            });
            let t = Polygon::new(&random_convex(&mut rng, 3, size, offset)).unwrap();
            check_self_intersection(&Shape::Polygon(t), 80 + i as u64, size, &|_, _, _| {
                Expect::None
            });
        }
    }

    #[test]
    fn enum_dispatch_matches() {
        let mut rng = Rng::new(25, 0);
        let p = good_quad(&mut rng, 1.0, Vec3::ZERO);
        check_dispatch(&Shape::Polygon(p.clone()), 26, &|r, a, b| {
            p.intersect(r, a, b)
        });
    }

    #[test]
    fn uv_rect_queries() {
        let mut rng = Rng::new(160, 0);
        for (i, &(size, offset)) in RECT_SCALES.iter().enumerate() {
            let p = good_quad(&mut rng, size, offset);
            check_uv_rects(&Shape::Polygon(p), 161 + 2 * i as u64);
            let t = Polygon::new(&random_convex(&mut rng, 3, size, offset)).unwrap();
            check_uv_rects(&Shape::Polygon(t), 162 + 2 * i as u64);
        }
        for (p, seed) in awkward_quads().into_iter().zip(175..) {
            check_uv_rects(&Shape::Polygon(p), seed);
        }
        // The trapezoid (0,0) (4,0) (3,2) (1,2): the half v < 1/2 has area 3.5 and is sampled
        // with its area density, 8 - 4 v in v: the median of v solves 8 v - 2 v^2 = 1.75.
        let v = [
            Vec3::new(0.0, 0.0, 2.0),
            Vec3::new(4.0, 0.0, 2.0),
            Vec3::new(3.0, 2.0, 2.0),
            Vec3::new(1.0, 2.0, 2.0),
        ];
        let p = Polygon::new(&v).unwrap();
        let sp = p.sample_uv_rect(0.0, 1.0, 0.0, 0.5, Vec2::new(0.5, 0.5));
        let median = 2.0 - (4.0f32 - 1.75 / 2.0).sqrt();
        assert!(
            (sp.uv.y - median).abs() < 1e-6 && (sp.uv.x - 0.5).abs() < 1e-6,
            "{}",
            sp.uv
        );
        let b = p.bounds_of_uv_rect(0.0, 1.0, 0.5, 1.0);
        assert!(b.min.abs_diff_eq(Vec3::new(0.5, 1.0, 2.0), 1e-5), "{b:?}");
        assert!(b.max.abs_diff_eq(Vec3::new(3.5, 2.0, 2.0), 1e-5), "{b:?}");
        assert_eq!(
            p.normal_cone_of_uv_rect(0.0, 1.0, 0.0, 1.0),
            (p.normal(), 1.0)
        );
    }

    #[test]
    fn intersect_t_matches_intersect() {
        let mut rng = Rng::new(180, 0);
        for (i, &(size, offset)) in SCALES.iter().enumerate() {
            let p = good_quad(&mut rng, size, offset);
            check_intersect_t(&Shape::Polygon(p), 181 + 2 * i as u64);
            let t = Polygon::new(&random_convex(&mut rng, 3, size, offset)).unwrap();
            check_intersect_t(&Shape::Polygon(t), 182 + 2 * i as u64);
        }
    }
}
