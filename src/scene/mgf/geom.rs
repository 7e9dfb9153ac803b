//! Mapping MGF geometry to radcast primitives, in f64 world coordinates.
//!
//! - `f`: a planar convex face becomes one polygon (<= 4 vertices; a parallelogram becomes a
//!   [`Quad`]) or a fan of convex quadrilaterals and a triangle. Non-convex, seamed or
//!   non-planar faces are ear-clipped into triangles in their best-fit plane (Newell normal).
//! - `fh`: holes are bridged into the outer contour (a seam to the nearest visible vertex),
//!   then the result is ear-clipped.
//! - `prism`: two caps (as faces) and one parallelogram per edge.
//! - `torus`: [`TORUS_BANDS`] bands of truncated cones around the tube.
//! - `sph`, `cyl`, `cone`, `ring`: the analytic primitives, unchanged.

use crate::geometry::{Cone, Cylinder, Disc, GeometryError, Polygon, Quad, Shape, Sphere};
use glam::{DVec2, DVec3};

/// Cone bands a torus is cut into (around the tube cross-section). A multiple of 4 that is not
/// a multiple of 8 would produce flat bands; 16 never produces a flat or a cylindrical band.
pub(super) const TORUS_BANDS: usize = 16;

/// Relative non-planarity (distance off the best-fit plane / face size) up to which a face is
/// treated as planar and may become a convex polygon rather than triangles.
pub(super) const PLANAR_TOLERANCE: f64 = 1e-5;

/// Relative non-planarity above which the loader warns.
pub(super) const NONPLANAR_WARNING: f64 = 1e-2;

/// A primitive in world coordinates (f64 until the final conversion).
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Prim {
    /// `origin + s u + t v`.
    Quad {
        origin: DVec3,
        u: DVec3,
        v: DVec3,
    },
    /// Convex planar polygon, 3 or 4 vertices, counter-clockwise seen from the front.
    Polygon(Vec<DVec3>),
    Sphere {
        center: DVec3,
        radius: f64,
    },
    Cylinder {
        base: DVec3,
        top: DVec3,
        radius: f64,
    },
    Cone {
        base: DVec3,
        r0: f64,
        top: DVec3,
        r1: f64,
    },
    Disc {
        center: DVec3,
        normal: DVec3,
        radius: f64,
        inner: f64,
    },
}

impl Prim {
    /// True for primitives with a constant front normal.
    pub fn is_planar(&self) -> bool {
        matches!(
            self,
            Prim::Quad { .. } | Prim::Polygon(_) | Prim::Disc { .. }
        )
    }

    /// The radcast shapes for this primitive. A 4-vertex polygon the geometry module rejects
    /// (its planarity or convexity test is stricter than ours) is retried as two triangles.
    pub fn to_shapes(&self) -> Result<Vec<Shape>, GeometryError> {
        let f = |v: DVec3| v.as_vec3();
        Ok(match self {
            Prim::Quad { origin, u, v } => match Quad::new(f(*origin), f(*u), f(*v)) {
                Ok(q) => vec![Shape::Quad(q)],
                Err(_) => {
                    let (a, b, c, d) = (*origin, *origin + *u, *origin + *u + *v, *origin + *v);
                    return Prim::Polygon(vec![a, b, c, d]).to_shapes();
                }
            },
            Prim::Polygon(p) => {
                let v: Vec<_> = p.iter().map(|x| f(*x)).collect();
                match Polygon::new(&v) {
                    Ok(poly) => vec![Shape::Polygon(poly)],
                    Err(e) if v.len() == 4 => {
                        let t1 = Polygon::new(&[v[0], v[1], v[2]]);
                        let t2 = Polygon::new(&[v[0], v[2], v[3]]);
                        match (t1, t2) {
                            (Ok(a), Ok(b)) => vec![Shape::Polygon(a), Shape::Polygon(b)],
                            (Ok(a), Err(_)) | (Err(_), Ok(a)) => vec![Shape::Polygon(a)],
                            _ => return Err(e),
                        }
                    }
                    Err(e) => return Err(e),
                }
            }
            Prim::Sphere { center, radius } => {
                vec![Shape::Sphere(Sphere::new(f(*center), *radius as f32)?)]
            }
            Prim::Cylinder { base, top, radius } => {
                vec![Shape::Cylinder(Cylinder::new(
                    f(*base),
                    f(*top),
                    *radius as f32,
                )?)]
            }
            Prim::Cone { base, r0, top, r1 } => {
                vec![Shape::Cone(Cone::new(
                    f(*base),
                    *r0 as f32,
                    f(*top),
                    *r1 as f32,
                )?)]
            }
            Prim::Disc {
                center,
                normal,
                radius,
                inner,
            } => {
                vec![Shape::Disc(Disc::new(
                    f(*center),
                    f(*normal),
                    *radius as f32,
                    *inner as f32,
                )?)]
            }
        })
    }
}

/// The result of decomposing a face.
#[derive(Debug, Default)]
pub(super) struct FaceOut {
    /// Convex pieces.
    pub pieces: Vec<Prim>,
    /// Largest distance of a vertex from the best-fit plane, relative to the face size.
    pub nonplanarity: f64,
    /// A hole could not be bridged and was dropped.
    pub dropped_holes: usize,
}

/// Splits a face (outer contour counter-clockwise seen from the front, holes clockwise) into
/// convex pieces. `Err` means the face is degenerate (zero area), with the reason.
pub(super) fn decompose_face(outer: &[DVec3], holes: &[Vec<DVec3>]) -> Result<FaceOut, String> {
    let all = outer.iter().chain(holes.iter().flatten());
    let (lo, hi) = all.fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| {
        (lo.min(*p), hi.max(*p))
    });
    let diag = (hi - lo).length();
    if !diag.is_finite() || diag <= 0.0 {
        return Err("all vertices coincide".into());
    }
    let eps = diag * 1e-9;
    let outer = dedup(outer, eps);
    let holes: Vec<Vec<DVec3>> = holes
        .iter()
        .map(|h| dedup(h, eps))
        .filter(|h| h.len() >= 3)
        .collect();
    if outer.len() < 3 {
        return Err("fewer than three distinct vertices".into());
    }
    let normal = newell(&outer);
    let area = normal.length() * 0.5;
    if area.is_nan() || area <= diag * diag * 1e-12 {
        return Err("zero area".into());
    }
    let n = normal / (2.0 * area);
    let centre = outer.iter().copied().sum::<DVec3>() / outer.len() as f64;
    let dev = outer
        .iter()
        .chain(holes.iter().flatten())
        .map(|p| n.dot(*p - centre).abs())
        .fold(0.0, f64::max);
    let nonplanarity = dev / diag;
    // A right-handed basis (u, v, n): counter-clockwise about n is positive area in (u, v).
    let u = n.any_orthonormal_vector();
    let v = n.cross(u);
    let to2 = |p: &DVec3| DVec2::new(u.dot(*p - centre), v.dot(*p - centre));
    let eps2 = diag * diag * 1e-12;

    let mut out = FaceOut {
        nonplanarity,
        ..FaceOut::default()
    };
    if holes.is_empty() && nonplanarity <= PLANAR_TOLERANCE {
        let simplified = drop_collinear(&outer, &outer.iter().map(to2).collect::<Vec<_>>(), eps2);
        let p2: Vec<DVec2> = simplified.iter().map(to2).collect();
        if simplified.len() >= 3 && is_convex(&p2, eps2) && !has_repeats(&simplified, eps) {
            out.pieces = convex_fan(&simplified);
            return Ok(out);
        }
    }
    // General case: bridge holes, then ear-clip.
    let mut poly: Vec<DVec3> = outer;
    let mut holes: Vec<Vec<DVec3>> = holes
        .into_iter()
        .map(|mut h| {
            let h2: Vec<DVec2> = h.iter().map(to2).collect();
            if signed_area(&h2) > 0.0 {
                h.reverse();
            }
            h
        })
        .collect();
    // Rightmost holes first, as each bridge goes to the nearest visible vertex.
    holes.sort_by(|a, b| {
        let mx = |h: &Vec<DVec3>| h.iter().map(|p| to2(p).x).fold(f64::MIN, f64::max);
        mx(b).total_cmp(&mx(a))
    });
    for k in 0..holes.len() {
        let rest: Vec<&Vec<DVec3>> = holes[k + 1..].iter().collect();
        match bridge(&poly, &holes[k], &rest, &to2, eps) {
            Some(p) => poly = p,
            None => out.dropped_holes += 1,
        }
    }
    let p2: Vec<DVec2> = poly.iter().map(to2).collect();
    for [a, b, c] in ear_clip(&p2, eps2) {
        out.pieces
            .push(Prim::Polygon(vec![poly[a], poly[b], poly[c]]));
    }
    if out.pieces.is_empty() {
        return Err("zero area after triangulation".into());
    }
    Ok(out)
}

/// Removes consecutive (cyclic) duplicates.
fn dedup(p: &[DVec3], eps: f64) -> Vec<DVec3> {
    let mut out: Vec<DVec3> = Vec::with_capacity(p.len());
    for q in p {
        if out.last().is_none_or(|l| l.distance(*q) > eps) {
            out.push(*q);
        }
    }
    while out.len() > 1 && out[0].distance(out[out.len() - 1]) <= eps {
        out.pop();
    }
    out
}

/// Newell's area vector: twice the area times the unit normal (right-hand rule).
pub(super) fn newell(p: &[DVec3]) -> DVec3 {
    let mut n = DVec3::ZERO;
    for i in 0..p.len() {
        let a = p[i];
        let b = p[(i + 1) % p.len()];
        n += a.cross(b);
    }
    n
}

fn cross2(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

fn signed_area(p: &[DVec2]) -> f64 {
    (0..p.len())
        .map(|i| cross2(p[i], p[(i + 1) % p.len()]))
        .sum::<f64>()
        * 0.5
}

/// Drops vertices where the contour goes straight on (they add nothing but pieces).
fn drop_collinear(p3: &[DVec3], p2: &[DVec2], eps2: f64) -> Vec<DVec3> {
    let n = p2.len();
    (0..n)
        .filter(|&i| {
            let a = p2[(i + n - 1) % n];
            let b = p2[i];
            let c = p2[(i + 1) % n];
            let straight = cross2(b - a, c - b).abs() <= eps2 && (b - a).dot(c - b) > 0.0;
            !straight
        })
        .map(|i| p3[i])
        .collect()
}

/// Strictly convex, counter-clockwise and winding once.
fn is_convex(p: &[DVec2], eps2: f64) -> bool {
    let n = p.len();
    let mut turning = 0.0;
    for i in 0..n {
        let a = p[(i + n - 1) % n];
        let b = p[i];
        let c = p[(i + 1) % n];
        let (e0, e1) = (b - a, c - b);
        if cross2(e0, e1) <= eps2 {
            return false;
        }
        turning += cross2(e0, e1).atan2(e0.dot(e1));
    }
    (turning - std::f64::consts::TAU).abs() < 1e-6
}

fn has_repeats(p: &[DVec3], eps: f64) -> bool {
    (0..p.len()).any(|i| (i + 1..p.len()).any(|j| p[i].distance(p[j]) <= eps))
}

/// Convex pieces of a convex polygon: quads (v0, vk, vk+1, vk+2) and possibly one triangle.
fn convex_fan(p: &[DVec3]) -> Vec<Prim> {
    let mut pieces = Vec::new();
    let mut k = 1;
    while k + 1 < p.len() {
        if k + 2 < p.len() {
            pieces.push(piece(&[p[0], p[k], p[k + 1], p[k + 2]]));
            k += 2;
        } else {
            pieces.push(piece(&[p[0], p[k], p[k + 1]]));
            k += 1;
        }
    }
    pieces
}

/// A 3- or 4-vertex convex piece; parallelograms become quads.
fn piece(p: &[DVec3]) -> Prim {
    if p.len() == 4 {
        let size = (p[2] - p[0]).length().max((p[3] - p[1]).length());
        if (p[0] + p[2] - p[1] - p[3]).length() <= size * 1e-7 {
            return Prim::Quad {
                origin: p[0],
                u: p[1] - p[0],
                v: p[3] - p[0],
            };
        }
    }
    Prim::Polygon(p.to_vec())
}

/// Proper intersection of segments (a, b) and (c, d) in 2D (touching does not count).
fn segments_cross(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let d1 = cross2(b - a, c - a);
    let d2 = cross2(b - a, d - a);
    let d3 = cross2(d - c, a - c);
    let d4 = cross2(d - c, b - c);
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// Joins `hole` to `poly` with a two-way seam from the hole's rightmost vertex to the nearest
/// polygon vertex that can see it. `None` if there is no such vertex.
fn bridge(
    poly: &[DVec3],
    hole: &[DVec3],
    others: &[&Vec<DVec3>],
    to2: &impl Fn(&DVec3) -> DVec2,
    eps: f64,
) -> Option<Vec<DVec3>> {
    let mi = (0..hole.len()).max_by(|&a, &b| to2(&hole[a]).x.total_cmp(&to2(&hole[b]).x))?;
    let m = to2(&hole[mi]);
    let mut order: Vec<usize> = (0..poly.len()).collect();
    order.sort_by(|&a, &b| {
        to2(&poly[a])
            .distance(m)
            .total_cmp(&to2(&poly[b]).distance(m))
    });
    let edges = |c: &[DVec3]| -> Vec<(DVec3, DVec3)> {
        (0..c.len()).map(|i| (c[i], c[(i + 1) % c.len()])).collect()
    };
    let mut all_edges = edges(poly);
    all_edges.extend(edges(hole));
    for o in others {
        all_edges.extend(edges(o));
    }
    let vi = order.into_iter().find(|&vi| {
        let v = to2(&poly[vi]);
        all_edges.iter().all(|(a, b)| {
            let touches = |q: &DVec3| q.distance(poly[vi]) <= eps || q.distance(hole[mi]) <= eps;
            touches(a) || touches(b) || !segments_cross(m, v, to2(a), to2(b))
        })
    })?;
    let mut out = Vec::with_capacity(poly.len() + hole.len() + 2);
    out.extend_from_slice(&poly[..=vi]);
    out.extend_from_slice(&hole[mi..]);
    out.extend_from_slice(&hole[..=mi]);
    out.extend_from_slice(&poly[vi..]);
    Some(out)
}

/// Ear clipping of a counter-clockwise (possibly seamed, possibly self-intersecting) polygon.
/// Always terminates; self-intersecting input yields some covering set of triangles.
fn ear_clip(p: &[DVec2], eps2: f64) -> Vec<[usize; 3]> {
    let mut idx: Vec<usize> = (0..p.len()).collect();
    if signed_area(p) < 0.0 {
        idx.reverse();
    }
    let mut tris = Vec::new();
    let mut k = 0usize;
    let mut misses = 0usize;
    while idx.len() > 3 {
        let m = idx.len();
        k %= m;
        let (a, b, c) = (idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]);
        let cr = cross2(p[b] - p[a], p[c] - p[b]);
        if cr.abs() <= eps2 {
            // Straight on or a spike of a seam: drop the vertex, no area lost.
            idx.remove(k);
            misses = 0;
            continue;
        }
        let ear = cr > 0.0
            && idx.iter().all(|&j| {
                let same = |q: usize| p[j].distance_squared(p[q]) <= eps2;
                same(a) || same(b) || same(c) || !in_triangle(p[j], p[a], p[b], p[c], eps2)
            });
        if ear {
            tris.push([a, b, c]);
            idx.remove(k);
            misses = 0;
            continue;
        }
        k += 1;
        misses += 1;
        if misses > m {
            // No ear: the polygon intersects itself. Clip the most convex corner to go on.
            let best = (0..m)
                .max_by(|&i, &j| {
                    let c = |i: usize| {
                        let (a, b, c) = (idx[(i + m - 1) % m], idx[i], idx[(i + 1) % m]);
                        cross2(p[b] - p[a], p[c] - p[b])
                    };
                    c(i).total_cmp(&c(j))
                })
                .unwrap_or(0);
            let (a, b, c) = (idx[(best + m - 1) % m], idx[best], idx[(best + 1) % m]);
            if cross2(p[b] - p[a], p[c] - p[b]) > eps2 {
                tris.push([a, b, c]);
            }
            idx.remove(best);
            misses = 0;
        }
    }
    if idx.len() == 3 && cross2(p[idx[1]] - p[idx[0]], p[idx[2]] - p[idx[1]]) > eps2 {
        tris.push([idx[0], idx[1], idx[2]]);
    }
    tris
}

/// Inside or on the boundary of the counter-clockwise triangle (a, b, c).
fn in_triangle(q: DVec2, a: DVec2, b: DVec2, c: DVec2, eps2: f64) -> bool {
    cross2(b - a, q - a) >= -eps2 && cross2(c - b, q - b) >= -eps2 && cross2(a - c, q - c) >= -eps2
}

/// Side parallelograms of a prism whose base `p` (world, counter-clockwise about its normal)
/// is extruded by `d`.
pub(super) fn prism_sides(p: &[DVec3], d: DVec3) -> Vec<Prim> {
    (0..p.len())
        .filter_map(|i| {
            let a = p[i];
            let b = p[(i + 1) % p.len()];
            let e = b - a;
            (e.length_squared() > 0.0).then_some(Prim::Quad {
                origin: a,
                u: d,
                v: e,
            })
        })
        .collect()
}

/// The cone bands of a torus with centre `c`, unit axis `n`, tube-centre radius `big` and tube
/// radius `small` (0 < small <= big).
pub(super) fn torus_bands(c: DVec3, n: DVec3, big: f64, small: f64) -> Vec<Prim> {
    let ring = |k: usize| {
        let t = std::f64::consts::TAU * k as f64 / TORUS_BANDS as f64;
        (big + small * t.cos(), small * t.sin())
    };
    (0..TORUS_BANDS)
        .filter_map(|k| {
            let (r0, h0) = ring(k);
            let (r1, h1) = ring(k + 1);
            let (r0, r1) = (r0.max(0.0), r1.max(0.0));
            if r0 <= 0.0 && r1 <= 0.0 {
                return None;
            }
            Some(Prim::Cone {
                base: c + n * h0,
                r0,
                top: c + n * h1,
                r1,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(p: &Prim) -> f64 {
        match p {
            Prim::Quad { u, v, .. } => u.cross(*v).length(),
            Prim::Polygon(v) => newell(v).length() * 0.5,
            _ => unreachable!(),
        }
    }

    fn normal(p: &Prim) -> DVec3 {
        match p {
            Prim::Quad { u, v, .. } => u.cross(*v).normalize(),
            Prim::Polygon(v) => newell(v).normalize(),
            _ => unreachable!(),
        }
    }

    fn xy(pts: &[(f64, f64)]) -> Vec<DVec3> {
        pts.iter().map(|&(x, y)| DVec3::new(x, y, 0.0)).collect()
    }

    #[test]
    fn square_is_one_quad() {
        let f = decompose_face(&xy(&[(0., 0.), (2., 0.), (2., 1.), (0., 1.)]), &[]).unwrap();
        assert_eq!(f.pieces.len(), 1);
        assert!(matches!(f.pieces[0], Prim::Quad { .. }));
        assert!((area(&f.pieces[0]) - 2.0).abs() < 1e-12);
        assert!((normal(&f.pieces[0]) - DVec3::Z).length() < 1e-12);
    }

    #[test]
    fn convex_octagon_is_fanned() {
        let pts: Vec<(f64, f64)> = (0..8)
            .map(|i| {
                let t = i as f64 * std::f64::consts::TAU / 8.0;
                (t.cos(), t.sin())
            })
            .collect();
        let f = decompose_face(&xy(&pts), &[]).unwrap();
        assert_eq!(f.pieces.len(), 3); // two quads and a triangle
        let total: f64 = f.pieces.iter().map(area).sum();
        assert!((total - 2.0 * 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn l_shape_is_triangulated() {
        let l = xy(&[(0., 0.), (2., 0.), (2., 1.), (1., 1.), (1., 2.), (0., 2.)]);
        let f = decompose_face(&l, &[]).unwrap();
        let total: f64 = f.pieces.iter().map(area).sum();
        assert!((total - 3.0).abs() < 1e-12);
        assert!(f.pieces.iter().all(|p| normal(p).z > 0.99));
    }

    #[test]
    fn seam_and_explicit_hole_agree() {
        // 4x4 square with a 2x2 hole, as a seam (spec Figure 2) and with fh.
        let outer = [(0., 0.), (4., 0.), (4., 4.), (0., 4.)];
        let hole_cw = [(1., 1.), (1., 3.), (3., 3.), (3., 1.)];
        let mut seam: Vec<(f64, f64)> = outer.to_vec();
        seam.extend(hole_cw);
        seam.push(hole_cw[0]);
        seam.push(outer[3]);
        let f = decompose_face(&xy(&seam), &[]).unwrap();
        let a: f64 = f.pieces.iter().map(area).sum();
        assert!((a - 12.0).abs() < 1e-9, "{a}");
        let f = decompose_face(&xy(&outer), &[xy(&hole_cw)]).unwrap();
        let a: f64 = f.pieces.iter().map(area).sum();
        assert!((a - 12.0).abs() < 1e-9, "{a}");
        // A hole given counter-clockwise is reversed, not added.
        let mut ccw = hole_cw;
        ccw.reverse();
        let f = decompose_face(&xy(&outer), &[xy(&ccw)]).unwrap();
        let a: f64 = f.pieces.iter().map(area).sum();
        assert!((a - 12.0).abs() < 1e-9, "{a}");
    }

    #[test]
    fn degenerate_faces() {
        assert!(decompose_face(&xy(&[(0., 0.), (1., 0.), (2., 0.)]), &[]).is_err());
        assert!(decompose_face(&xy(&[(0., 0.), (0., 0.), (0., 0.)]), &[]).is_err());
        assert!(decompose_face(&xy(&[(0., 0.), (1., 0.), (1., 0.), (0., 0.)]), &[]).is_err());
    }

    #[test]
    fn nonplanar_is_triangulated_and_measured() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::new(1., 1., 0.5), DVec3::Y];
        let f = decompose_face(&p, &[]).unwrap();
        assert!(f.nonplanarity > NONPLANAR_WARNING);
        assert_eq!(f.pieces.len(), 2);
    }

    #[test]
    fn self_intersecting_terminates() {
        let star: Vec<(f64, f64)> = (0..5)
            .map(|i| {
                let t = i as f64 * 2.0 * std::f64::consts::TAU / 5.0;
                (t.cos(), t.sin())
            })
            .collect();
        let f = decompose_face(&xy(&star), &[]).unwrap();
        assert!(!f.pieces.is_empty());
    }

    #[test]
    fn torus_has_no_flat_bands() {
        let b = torus_bands(DVec3::ZERO, DVec3::Z, 1.0, 0.5);
        assert_eq!(b.len(), TORUS_BANDS);
        for p in b {
            if let Prim::Cone { base, r0, top, r1 } = p {
                assert!((base.z - top.z).abs() > 1e-3 && (r0 - r1).abs() > 1e-3);
            }
        }
    }
}
