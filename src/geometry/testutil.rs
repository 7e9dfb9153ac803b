//! Property checks shared by the shape tests. Everything is seeded; nothing is random between
//! runs.
use super::*;
pub use crate::sampling::Rng;

/// `(size, offset)` pairs for scale tests: sizes from 1e-3 to 1e4, centres up to ~1.7e4 away.
pub const SCALES: [(f32, Vec3); 6] = [
    (1e-3, Vec3::ZERO),
    (1.0, Vec3::ZERO),
    (1e4, Vec3::ZERO),
    (1.0, Vec3::new(1e4, -1e4, 1e4)),
    (1e-3, Vec3::new(1.0, 2.0, -3.0)),
    (10.0, Vec3::new(-1e4, 5e3, 2e3)),
];

/// `(size, offset)` pairs [`check_common`] runs at besides size ~1 at the origin: tiny, huge,
/// and off-centre by several times the size.
pub const COMMON_SCALES: [(f32, Vec3); 3] = [
    (1e-3, Vec3::ZERO),
    (1e4, Vec3::ZERO),
    (0.5, Vec3::new(4.0, -3.0, 2.0)),
];

/// Uniform random unit vector.
pub fn rand_dir(rng: &mut Rng) -> Vec3 {
    crate::sampling::uniform_sphere(rng.next_vec2()).normalize()
}

/// Distance of `p` from the plane through `o` with unit normal `n` (in f64).
pub fn plane_distance(p: Vec3, o: Vec3, n: Vec3) -> f64 {
    (p.as_dvec3() - o.as_dvec3())
        .dot(n.as_dvec3().normalize())
        .abs()
}

/// What a ray spawned from a surface point may legitimately hit on the same surface.
#[derive(Clone, Copy, Debug)]
pub enum Expect {
    /// Nothing: any hit is self-intersection.
    None,
    /// The far side of the surface at about this `t`.
    Hit(f32),
    /// Too close to a boundary or to tangent to say (any outcome accepted).
    Unsure,
}

/// The circular distance between two values of a periodic `u`.
fn du_circ(a: f32, b: f32, periodic: bool) -> f32 {
    let d = (a - b).abs();
    if periodic {
        d.min(1.0 - d)
    } else {
        d
    }
}

/// Area density `|dP/du x dP/dv|` by central differences of `at_uv`, with steps kept inside
/// `[0,1]` and shrunk near the borders (the sphere's density is singular in `dP/dv` at poles).
fn jacobian(shape: &Shape, uv: Vec2) -> f64 {
    let d = |axis: usize| {
        let x = uv[axis] as f64;
        let h = (x.min(1.0 - x) / 4.0).clamp(1e-6, 1e-3);
        let (a, b) = ((x - h).max(0.0), (x + h).min(1.0));
        let (mut ua, mut ub) = (uv, uv);
        ua[axis] = a as f32;
        ub[axis] = b as f32;
        let (pa, pb) = (
            shape.at_uv(ua).point.as_dvec3(),
            shape.at_uv(ub).point.as_dvec3(),
        );
        (pb - pa) / (ub[axis] as f64 - ua[axis] as f64)
    };
    d(0).cross(d(1)).length()
}

/// Checks (u, v) round trips, points on the surface and in bounds, area bookkeeping,
/// `area_of_uv_rect` against a Monte-Carlo integral of the area density, and uniformity of
/// `sample_uniform` by a chi-square test over an 8x8 (u, v) grid. `dist` is the analytic distance
/// of a point from the (unbounded) surface. Tolerances are relative to the shape's size, plus
/// a few ulps of its position (see [`COMMON_SCALES`]).
pub fn check_common(shape: &Shape, seed: u64, dist: &dyn Fn(Vec3) -> f64) {
    let mut rng = Rng::new(seed, 1);
    let kind = shape.kind();
    let area = shape.area() as f64;
    let b = shape.bounds();
    assert!(b.is_valid());
    let size = b.extent().max_element();
    let periodic = !matches!(shape, Shape::Quad(_) | Shape::Polygon(_));
    let on_tol = 1e-6 * size.max(b.max_abs()) as f64;
    // The f32 resolution at the shape's position, relative to its size: what rounding the
    // points to f32 costs in (u, v), on top of the inversions' own error.
    let res = 64.0 * f32::EPSILON * b.max_abs() / size;
    let (uv_tol, p_tol) = (1e-4 + res, (1e-4 + res) * size);

    // uv -> point -> uv in the interior.
    for _ in 0..2000 {
        let uv = Vec2::new(0.02 + 0.96 * rng.next_f32(), 0.02 + 0.96 * rng.next_f32());
        let sp = shape.at_uv(uv);
        assert!(
            dist(sp.point) <= on_tol,
            "{kind}: at_uv({uv}) off the surface"
        );
        assert!(
            b.contains(sp.point),
            "{kind}: at_uv({uv}) = {} outside bounds",
            sp.point
        );
        assert!((sp.normal.length() - 1.0).abs() < 1e-5);
        assert!(sp.error > 0.0 && sp.error < 1e-5 * size.max(b.max_abs()));
        let back = shape.uv_of(sp.point);
        assert!(
            du_circ(back.x, uv.x, periodic) < uv_tol && (back.y - uv.y).abs() < uv_tol,
            "{kind}: uv_of(at_uv({uv})) = {back} (size {size}, bounds {b:?})"
        );
    }

    // point -> uv -> point for points anywhere on the surface.
    for _ in 0..2000 {
        let p = shape.sample_uniform(rng.next_vec2()).point;
        let q = shape.at_uv(shape.uv_of(p)).point;
        assert!(p.distance(q) <= p_tol, "{kind}: at_uv(uv_of({p})) = {q}");
    }

    // The grid of rectangles covers the whole area exactly.
    let mut sum = 0.0f64;
    let mut cells = [[0.0f64; 8]; 8];
    for (i, row) in cells.iter_mut().enumerate() {
        for (j, c) in row.iter_mut().enumerate() {
            let (u0, v0) = (i as f32 / 8.0, j as f32 / 8.0);
            *c = shape.area_of_uv_rect(u0, u0 + 0.125, v0, v0 + 0.125) as f64;
            assert!(*c >= 0.0);
            sum += *c;
        }
    }
    assert!(
        (sum - area).abs() <= 1e-5 * area,
        "{kind}: grid sums to {sum}, area {area}"
    );
    let whole = shape.area_of_uv_rect(0.0, 1.0, 0.0, 1.0) as f64;
    assert!((whole - area).abs() <= 1e-6 * area);
    assert_eq!(shape.area_of_uv_rect(0.5, 0.4, 0.0, 1.0), 0.0);

    // area_of_uv_rect against a Monte-Carlo integral of the area density over random rects.
    for _ in 0..16 {
        let (mut u0, mut u1) = (rng.next_f32(), rng.next_f32());
        let (mut v0, mut v1) = (rng.next_f32(), rng.next_f32());
        if u0 > u1 {
            std::mem::swap(&mut u0, &mut u1);
        }
        if v0 > v1 {
            std::mem::swap(&mut v0, &mut v1);
        }
        if u1 - u0 < 0.02 || v1 - v0 < 0.02 {
            continue;
        }
        let n = 256;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let uv = Vec2::new(
                u0 + (u1 - u0) * rng.next_f32(),
                v0 + (v1 - v0) * rng.next_f32(),
            );
            let j = jacobian(shape, uv);
            s += j;
            s2 += j * j;
        }
        let mean = s / n as f64;
        let sigma = ((s2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt();
        let box_area = (u1 - u0) as f64 * (v1 - v0) as f64;
        let est = mean * box_area;
        let exact = shape.area_of_uv_rect(u0, u1, v0, v1) as f64;
        let tol = 4.0 * sigma * box_area + 3e-3 * exact + 1e-7 * area;
        assert!(
            (est - exact).abs() <= tol,
            "{kind}: area of [{u0},{u1}]x[{v0},{v1}] = {exact}, Monte-Carlo {est} +- {tol}"
        );
    }

    // sample_uniform: on the surface, in bounds, consistent with at_uv, uniform by area.
    let n = 100_000;
    let mut counts = [[0u32; 8]; 8];
    for _ in 0..n {
        let sp = shape.sample_uniform(rng.next_vec2());
        assert!(dist(sp.point) <= on_tol, "{kind}: sample off the surface");
        assert!(
            b.contains(sp.point),
            "{kind}: sample {} outside bounds",
            sp.point
        );
        assert!((0.0..=1.0).contains(&sp.uv.x) && (0.0..=1.0).contains(&sp.uv.y));
        let at = shape.at_uv(sp.uv);
        assert!(
            at.point.distance(sp.point) <= p_tol,
            "{kind}: sample uv inconsistent"
        );
        assert!(at.normal.dot(sp.normal) > 0.999);
        let i = ((sp.uv.x * 8.0) as usize).min(7);
        let j = ((sp.uv.y * 8.0) as usize).min(7);
        counts[i][j] += 1;
    }
    // 5 sd is far beyond chance yet catches any real bias at 1e5 samples.
    let observed = counts.iter().flatten().map(|&c| c as f64);
    let expected = cells.iter().flatten().map(|&c| n as f64 * c / area);
    assert_chi_square(kind, observed.zip(expected), 5.0);
}

/// Chi-square goodness of fit of `(observed, expected)` cell counts: cells expected to hold at
/// least 5 samples are tested one by one, the rest pooled (and, if the pool expects fewer
/// than 5, it may hold at most 20 samples). Fails above `sigmas` standard deviations
/// (`sqrt(2 dof)`) beyond the mean `dof`.
pub(crate) fn assert_chi_square(what: &str, cells: impl Iterator<Item = (f64, f64)>, sigmas: f64) {
    let (mut chi2, mut dof) = (0.0f64, 0i32);
    let (mut rest_e, mut rest_o) = (0.0f64, 0.0f64);
    for (o, e) in cells {
        if e >= 5.0 {
            chi2 += (o - e) * (o - e) / e;
            dof += 1;
        } else {
            rest_e += e;
            rest_o += o;
        }
    }
    if rest_e >= 5.0 {
        chi2 += (rest_o - rest_e) * (rest_o - rest_e) / rest_e;
        dof += 1;
    } else {
        assert!(
            rest_o <= 20.0,
            "{what}: {rest_o} samples in cells of ~zero area"
        );
    }
    dof -= 1;
    let limit = dof as f64 + sigmas * (2.0 * dof as f64).sqrt();
    assert!(
        chi2 < limit,
        "{what}: chi-square {chi2} with {dof} dof (limit {limit})"
    );
}

/// Spawns rays in random directions from hit points and sampled points (moved by
/// [`offset_origin`]) and checks that none re-hits its own surface except where `expect` says
/// the far side is legitimately in the way, at the expected distance. `expect` gets the spawned
/// origin, the start point's normal and the direction.
pub fn check_self_intersection(
    shape: &Shape,
    seed: u64,
    size: f32,
    expect: &dyn Fn(Vec3, Vec3, Vec3) -> Expect,
) {
    let mut rng = Rng::new(seed, 2);
    let kind = shape.kind();
    let mut starts = Vec::new();
    for _ in 0..300 {
        let sp = shape.sample_uniform(rng.next_vec2());
        starts.push((sp.point, sp.error, sp.normal));
    }
    let mut hits = 0;
    for _ in 0..300 {
        let target = shape.sample_uniform(rng.next_vec2()).point;
        let o = target + rand_dir(&mut rng) * size * 3.0;
        let w = (target - o).normalize();
        if let Some(h) = shape.intersect(&Ray::new(o, w), 0.0, f32::INFINITY) {
            starts.push((h.point, h.error, h.normal));
            hits += 1;
        }
    }
    assert!(
        hits > 250,
        "{kind}: only {hits} of 300 rays aimed at the surface hit it"
    );
    let mut none = 0;
    for (p, err, n) in starts {
        let max_off = 1e-5 * size.max(p.abs().max_element());
        for _ in 0..16 {
            let w = rand_dir(&mut rng);
            let o = offset_origin(p, err, n, w);
            let moved = o.distance(p);
            assert!(
                moved > 0.0 && moved <= max_off,
                "{kind}: offset {moved} at {p}"
            );
            let h = shape.intersect(&Ray::new(o, w), 0.0, f32::INFINITY);
            match (expect(o, n, w), h) {
                (Expect::None, None) => none += 1,
                (Expect::None, Some(h)) => panic!(
                    "{kind} (size {size}): self-intersection at t = {} from {p} (n {n}, w {w}, \
                     error {err})",
                    h.t
                ),
                (Expect::Hit(t), Some(h)) => {
                    let tol = 1e-4 * size + 1e-5 * t;
                    assert!(
                        (h.t - t).abs() <= tol,
                        "{kind} (size {size}): far hit at t = {}, expected {t} from {p} (n {n}, \
                         w {w}, moved {moved}, hit {h:?}, shape {shape:?})",
                        h.t
                    );
                }
                (Expect::Hit(t), None) => {
                    panic!(
                        "{kind} (size {size}): lost the far-side hit at t = {t} from {p} (w {w}, \
                         moved {moved})"
                    )
                }
                (Expect::Unsure, _) => {}
            }
        }
    }
    assert!(none > 1000, "{kind}: too few rays checked");
}

/// Random rays around the shape: the enum dispatch returns exactly what `direct` returns.
pub fn check_dispatch(shape: &Shape, seed: u64, direct: &dyn Fn(&Ray, f32, f32) -> Option<Hit>) {
    let mut rng = Rng::new(seed, 3);
    let b = shape.bounds();
    let size = b.extent().max_element();
    let mut hits = 0;
    for _ in 0..4000 {
        let target = b.min + b.extent() * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        let o = target + rand_dir(&mut rng) * size * 2.0 * rng.next_f32();
        let d = (target - o).normalize_or(Vec3::X);
        let r = Ray::new(o, d);
        let (tmin, tmax) = if rng.next_f32() < 0.5 {
            (0.0, f32::INFINITY)
        } else {
            (size * rng.next_f32(), size * 4.0 * rng.next_f32())
        };
        let a = shape.intersect(&r, tmin, tmax);
        assert_eq!(a, direct(&r, tmin, tmax));
        if let Some(h) = a {
            assert!(h.t > tmin && h.t < tmax);
            hits += 1;
        }
    }
    assert!(hits > 100, "{}: only {hits} hits", shape.kind());
}

/// Roots of `a t^2 + b t + c = 0` (textbook coefficients, stable form), either possibly
/// non-finite.
pub fn roots(a: f64, b: f64, c: f64) -> Option<[f64; 2]> {
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return None;
    }
    let q = -0.5 * (b + disc.sqrt().copysign(b));
    Some([q / a, c / q])
}

/// The legitimate far-side hit of a ray spawned at `o` (moved off the surface point with
/// normal `n`) in direction `w`, given the roots of the surface's equation along the ray and a
/// predicate on their position (`Some(true)` inside the surface's bounds, `Some(false)`
/// outside, `None` too close to a boundary to say). `side` is the surface's implicit function
/// at `o` (positive outside): it must have the sign of `n . w`, i.e. the origin was moved to
/// the side the ray leaves to; then the root of the surface the ray starts on is negative and
/// any hit near 0 is self-intersection.
pub fn expect_from_roots(
    n: Vec3,
    w: Vec3,
    side: f64,
    roots: Option<[f64; 2]>,
    inside: &dyn Fn(f64) -> Option<bool>,
) -> Expect {
    // The same test as offset_origin's, in f32.
    let cos = n.dot(w);
    assert!(
        if cos >= 0.0 { side > 0.0 } else { side < 0.0 },
        "offset origin on the wrong side: implicit value {side}, n . w = {cos}"
    );
    if cos.abs() < 1e-3 {
        return Expect::Unsure;
    }
    if cos > 0.0 {
        // Outward from a convex solid's boundary: nothing can be in the way.
        return Expect::None;
    }
    let mut best = f64::INFINITY;
    for t in roots.into_iter().flatten() {
        if t <= 0.0 || !t.is_finite() {
            continue;
        }
        match inside(t) {
            None => return Expect::Unsure,
            Some(true) => best = best.min(t),
            Some(false) => {}
        }
    }
    if best.is_finite() {
        Expect::Hit(best as f32)
    } else {
        Expect::None
    }
}

/// [`expect_from_roots`] for the cone (or cylinder, `r0 == r1`) from `base` to `top`, solving
/// `|x_perp|^2 = (r0 + k z)^2` directly in f64.
pub fn expect_quadric(
    base: Vec3,
    top: Vec3,
    r0: f32,
    r1: f32,
    o: Vec3,
    n: Vec3,
    w: Vec3,
) -> Expect {
    let (b, t) = (base.as_dvec3(), top.as_dvec3());
    let h = (t - b).length();
    let ax = (t - b) / h;
    let k = (r1 as f64 - r0 as f64) / h;
    let (p, wd) = (o.as_dvec3() - b, w.as_dvec3());
    let (pz, wz) = (p.dot(ax), wd.dot(ax));
    let (pp, wp) = (p - ax * pz, wd - ax * wz);
    let rp = r0 as f64 + k * pz;
    let qa = wp.length_squared() - k * k * wz * wz;
    let qb = 2.0 * (pp.dot(wp) - rp * k * wz);
    let qc = pp.length_squared() - rp * rp;
    let margin = 1e-5 * h;
    // The implicit function, scaled to a distance: (rho - r(z)) cos(half-angle).
    let side = (pp.length() - rp) * h / h.hypot(r1 as f64 - r0 as f64);
    expect_from_roots(n, w, side, roots(qa, qb, qc), &|t| {
        let z = pz + t * wz;
        if z.abs() < margin || (z - h).abs() < margin {
            None
        } else {
            Some(z > 0.0 && z < h)
        }
    })
}

/// Rays aimed at random surface points from all around: every hit point is within its error
/// bound of the surface (`dist` must be the exact distance, computed in f64).
pub fn check_hit_error(shape: &Shape, seed: u64, size: f32, dist: &dyn Fn(Vec3) -> f64) {
    let mut rng = Rng::new(seed, 4);
    for _ in 0..500 {
        let target = shape.sample_uniform(rng.next_vec2());
        assert!(dist(target.point) <= target.error as f64 * 3f64.sqrt());
        let o = target.point + rand_dir(&mut rng) * size * 3.0;
        let r = Ray::new(o, (target.point - o).normalize());
        if let Some(h) = shape.intersect(&r, 0.0, f32::INFINITY) {
            let d = dist(h.point);
            assert!(
                d <= h.error as f64 * 3f64.sqrt(),
                "{}: hit {} is {d} off the surface, error bound {}",
                shape.kind(),
                h.point,
                h.error
            );
        }
    }
}

/// `(size, offset)` pairs the (u, v) rectangle queries are checked at: size 1 at the origin,
/// [`COMMON_SCALES`], and a small shape far from the origin.
pub const RECT_SCALES: [(f32, Vec3); 5] = [
    (1.0, Vec3::ZERO),
    COMMON_SCALES[0],
    COMMON_SCALES[1],
    COMMON_SCALES[2],
    (10.0, Vec3::new(-1e4, 5e3, 2e3)),
];

/// Rectangles `[u0, u1, v0, v1]` every shape is checked on: the whole domain, slivers in `u`,
/// in `v` and in both, rectangles touching each side of the domain and a corner, bands all the
/// way round, and most of a turn.
pub const RECTS: [[f32; 4]; 14] = [
    [0.0, 1.0, 0.0, 1.0],
    [0.3, 0.3001, 0.0, 1.0],
    [0.0, 1.0, 0.5, 0.50001],
    [0.7, 0.7001, 0.2, 0.2001],
    [0.0, 0.2, 0.1, 0.4],
    [0.85, 1.0, 0.6, 1.0],
    [0.2, 0.7, 0.0, 0.05],
    [0.0, 0.1, 0.0, 0.1],
    [0.1, 0.6, 0.2, 0.8],
    [0.05, 0.9, 0.3, 0.35],
    [0.0, 1.0, 0.0, 0.3],
    [0.0, 1.0, 0.9, 1.0],
    [0.45, 0.55, 0.45, 0.55],
    [0.2, 0.45, 0.0, 1.0],
];

/// Checks the (u, v) rectangle queries on [`RECTS`] and a few random rectangles:
/// - `bounds_of_uv_rect` contains `at_uv` on a dense grid (edges and corners included) and at
///   random points of the rectangle, is within a few percent of the sampled extent on every
///   side (tight), ignores the order of the ends, and is `bounds()` for the whole domain;
/// - `normal_cone_of_uv_rect` has a unit axis and contains every sampled normal (planar shapes:
///   exactly their normal, cosine 1), and its half-angle is within a small margin of the
///   largest sampled angle from the axis (tight for that axis);
/// - `sample_uv_rect` stays in the rectangle and in its box, is `at_uv` of its `uv`, maps back
///   through `uv_of` into the rectangle (up to the inversion's conditioning), and is uniform by
///   area: a chi-square test over a 4x4 sub-grid of the rectangle against `area_of_uv_rect`.
pub fn check_uv_rects(shape: &Shape, seed: u64) {
    let mut rng = Rng::new(seed, 5);
    let kind = shape.kind();
    let whole = shape.bounds();
    let size = whole.extent().max_element();
    let periodic = !matches!(shape, Shape::Quad(_) | Shape::Polygon(_));
    let res = 64.0 * f32::EPSILON * whole.max_abs() / size;
    let uv_tol = 2e-5 + res;
    assert_eq!(shape.bounds_of_uv_rect(0.0, 1.0, 0.0, 1.0), whole, "{kind}");
    let mut rects = RECTS.to_vec();
    for _ in 0..4 {
        let (a, b, c, d) = (
            rng.next_f32(),
            rng.next_f32(),
            rng.next_f32(),
            rng.next_f32(),
        );
        rects.push([a.min(b), a.max(b), c.min(d), c.max(d)]);
    }
    for [u0, u1, v0, v1] in rects {
        let what = format!("{kind} [{u0},{u1}]x[{v0},{v1}] (size {size})");
        let b = shape.bounds_of_uv_rect(u0, u1, v0, v1);
        assert!(
            b.is_valid() && b.min.is_finite() && b.max.is_finite(),
            "{what}"
        );
        assert_eq!(shape.bounds_of_uv_rect(u1, u0, v1, v0), b, "{what}");
        let (axis, cos) = shape.normal_cone_of_uv_rect(u0, u1, v0, v1);
        assert!((axis.length() - 1.0).abs() < 1e-6, "{what}: axis {axis}");
        assert!((-1.0..=1.0).contains(&cos), "{what}: cos {cos}");
        if shape.is_planar() {
            assert_eq!(cos, 1.0, "{what}");
        }

        // Dense grid and random points of the rectangle.
        let n = 24;
        let mut uvs = Vec::with_capacity((n + 1) * (n + 1) + 300);
        for i in 0..=n {
            for j in 0..=n {
                let (s, t) = (i as f32 / n as f32, j as f32 / n as f32);
                let u = if i == n { u1 } else { lerp_in(u0, u1, s) };
                let v = if j == n { v1 } else { lerp_in(v0, v1, t) };
                uvs.push(Vec2::new(u, v));
            }
        }
        for _ in 0..300 {
            uvs.push(lerp_rect([u0, u1, v0, v1], rng.next_vec2()));
        }
        let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        let mut max_angle = 0.0f64;
        for &uv in &uvs {
            let sp = shape.at_uv(uv);
            assert!(
                b.contains(sp.point),
                "{what}: at_uv({uv}) = {} outside {b:?}",
                sp.point
            );
            lo = lo.min(sp.point);
            hi = hi.max(sp.point);
            if shape.is_planar() {
                assert_eq!(sp.normal, axis, "{what}");
            } else {
                let d = axis.dot(sp.normal);
                assert!(
                    d >= cos,
                    "{what}: normal {} at {uv} outside the cone ({axis}, {cos}): {d}",
                    sp.normal
                );
                max_angle = max_angle.max((d as f64).clamp(-1.0, 1.0).acos());
            }
        }
        let tol = 0.02 * (hi - lo).max_element() + 1e-6 * b.max_abs() + 1e-30;
        assert!(
            (b.min - lo).min_element() >= -tol && (hi - b.max).min_element() >= -tol,
            "{what}: box {b:?} not tight around the samples [{lo}, {hi}] (tolerance {tol})"
        );
        if !shape.is_planar() {
            let half = (cos as f64).acos();
            assert!(
                half <= max_angle + 0.01,
                "{what}: cone half-angle {half} far above the largest sampled {max_angle}"
            );
        }

        // Uniform sampling by area.
        let area = shape.area_of_uv_rect(u0, u1, v0, v1) as f64;
        assert!(area > 0.0, "{what}: area {area}");
        let cell = |k: usize, a: f32, b: f32| {
            if k == 4 {
                b
            } else {
                lerp_in(a, b, k as f32 / 4.0)
            }
        };
        let mut cells = [[0.0f64; 4]; 4];
        for (i, row) in cells.iter_mut().enumerate() {
            for (j, c) in row.iter_mut().enumerate() {
                *c = shape.area_of_uv_rect(
                    cell(i, u0, u1),
                    cell(i + 1, u0, u1),
                    cell(j, v0, v1),
                    cell(j + 1, v0, v1),
                ) as f64;
            }
        }
        let sum: f64 = cells.iter().flatten().sum();
        assert!((sum - area).abs() <= 1e-4 * area, "{what}: {sum} vs {area}");
        let count = 16_000;
        let mut counts = [[0u32; 4]; 4];
        for _ in 0..count {
            let sp = shape.sample_uv_rect(u0, u1, v0, v1, rng.next_vec2());
            let uv = sp.uv;
            assert!(
                (u0..=u1).contains(&uv.x) && (v0..=v1).contains(&uv.y),
                "{what}: sample uv {uv} outside"
            );
            assert!(b.contains(sp.point), "{what}: sample outside the box");
            assert_eq!(shape.at_uv(uv), sp, "{what}: sample is not at_uv of its uv");
            // uv_of inverts within its conditioning: u is ill-conditioned where the map
            // pinches (sphere poles, disc centre, triangle and cone apexes).
            let back = shape.uv_of(sp.point);
            let h = 1e-3;
            let (ua, ub) = ((uv.x - h).max(0.0), (uv.x + h).min(1.0));
            let speed = shape
                .at_uv(Vec2::new(ua, uv.y))
                .point
                .distance(shape.at_uv(Vec2::new(ub, uv.y)).point)
                / ((ub - ua) * size);
            let tol_u = uv_tol / speed.max(1e-3);
            let out_u = if back.x < u0 {
                u0 - back.x
            } else {
                (back.x - u1).max(0.0)
            };
            let out_u = if periodic {
                out_u.min(u0 + 1.0 - back.x).min(back.x + 1.0 - u1).max(0.0)
            } else {
                out_u
            };
            let out_v = (v0 - back.y).max(back.y - v1).max(0.0);
            assert!(
                out_u <= tol_u && out_v <= uv_tol,
                "{what}: uv_of(sample at {uv}) = {back} (tolerances {tol_u}, {uv_tol})"
            );
            let f = |x: f32, a: f32, b: f32| {
                (((x as f64 - a as f64) / (b as f64 - a as f64) * 4.0) as usize).min(3)
            };
            counts[f(uv.x, u0, u1)][f(uv.y, v0, v1)] += 1;
        }
        let observed = counts.iter().flatten().map(|&c| c as f64);
        let expected = cells.iter().flatten().map(|&c| count as f64 * c / sum);
        assert_chi_square(&format!("{what} {counts:?}"), observed.zip(expected), 6.0);
    }
}

/// Random rays against the shape (aimed at its box, at its rims and from spawned origins on
/// it, with random intervals): `intersect_t` returns exactly `intersect`'s `t`, bit for bit,
/// and misses exactly when it misses.
pub fn check_intersect_t(shape: &Shape, seed: u64) {
    let mut rng = Rng::new(seed, 6);
    let kind = shape.kind();
    let b = shape.bounds();
    let size = b.extent().max_element();
    let (mut hits, mut total) = (0, 0);
    let mut check = |r: &Ray, tmin: f32, tmax: f32| {
        let full = shape.intersect(r, tmin, tmax).map(|h| h.t.to_bits());
        let t = shape.intersect_t(r, tmin, tmax).map(f32::to_bits);
        assert_eq!(t, full, "{kind}: ray {r:?} in ({tmin}, {tmax})");
        hits += full.is_some() as u32;
        total += 1;
    };
    for i in 0..6000 {
        let interval = |rng: &mut Rng| {
            if rng.next_f32() < 0.5 {
                (0.0, f32::INFINITY)
            } else {
                (size * rng.next_f32(), size * 4.0 * rng.next_f32())
            }
        };
        match i % 3 {
            0 => {
                // At the box, from around it.
                let target =
                    b.min + b.extent() * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                let o = target + rand_dir(&mut rng) * size * 2.0 * rng.next_f32();
                let d = (target - o).normalize_or(Vec3::X);
                let (tmin, tmax) = interval(&mut rng);
                check(&Ray::new(o, d), tmin, tmax);
            }
            1 => {
                // At the rims (v = 0, v = 1, u = 0), where the boundary tests decide.
                let w = rng.next_f32();
                let uv = match rng.next_u32() % 3 {
                    0 => Vec2::new(w, 0.0),
                    1 => Vec2::new(w, 1.0),
                    _ => Vec2::new(0.0, w),
                };
                let target = shape.at_uv(uv).point;
                let o = target + rand_dir(&mut rng) * size * 3.0;
                let (tmin, tmax) = interval(&mut rng);
                check(&Ray::new(o, (target - o).normalize()), tmin, tmax);
            }
            _ => {
                // Spawned from the surface, where the near root's sign decides.
                let sp = shape.sample_uniform(rng.next_vec2());
                let w = rand_dir(&mut rng);
                let o = offset_origin(sp.point, sp.error, sp.normal, w);
                check(&Ray::new(o, w), 0.0, f32::INFINITY);
            }
        }
    }
    assert!(
        hits > total / 20,
        "{kind}: only {hits} hits of {total} rays"
    );
}
