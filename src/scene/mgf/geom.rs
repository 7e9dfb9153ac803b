//! Mapping MGF geometry to radcast primitives, in f64 world coordinates.
//!
//! - `f`: a face is first handed to [`Polygon::split_convex`], which validates planarity and
//!   convexity with the geometry module's own (scale-invariant) tolerances and splits it into
//!   convex pieces that share one plane, so the pieces meet without cracks. A face of four
//!   vertices that is exactly a parallelogram in f32 becomes a [`Quad`] instead. Only faces the
//!   geometry module finds non-convex or non-planar (and seamed faces, which are non-convex)
//!   are ear-clipped into triangles in their best-fit plane (Newell normal about the
//!   centroid).
//! - `fh`: holes are bridged into the outer contour (a seam to the nearest visible vertex),
//!   then the result is ear-clipped.
//! - `prism`: two caps (as faces) and one parallelogram per edge.
//! - `torus`: [`TORUS_BANDS`] bands of truncated cones around the tube.
//! - `sph`, `cyl`, `cone`, `ring`: the analytic primitives, unchanged.

use crate::geometry::{Cone, Cylinder, Disc, GeometryError, Polygon, Quad, Shape, Sphere};
use glam::{DVec2, DVec3, Vec3};

/// Cone bands a torus is cut into (around the tube cross-section). A multiple of 4 that is not
/// a multiple of 8 would produce flat bands; 16 never produces a flat or a cylindrical band.
pub(super) const TORUS_BANDS: usize = 16;

/// Relative non-planarity above which the loader warns.
pub(super) const NONPLANAR_WARNING: f64 = 1e-2;

/// Consecutive face vertices closer than this fraction of the face size are merged: twice the
/// geometry module's repeated-vertex tolerance, so that rounding to f32 cannot turn a face the
/// loader keeps into one [`Polygon::split_convex`] rejects as degenerate.
const MERGE_DISTANCE: f64 = 2e-6;

/// A primitive in world coordinates (f64 until the final conversion).
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Prim {
    /// `origin + s u + t v`.
    Quad {
        origin: DVec3,
        u: DVec3,
        v: DVec3,
    },
    /// A triangle of an ear-clipped face, counter-clockwise seen from the front.
    Polygon(Vec<DVec3>),
    /// A convex piece of a face, already validated (and sharing its plane with the face's
    /// other pieces), with its vertices as given.
    Piece {
        polygon: Polygon,
        vertices: Vec<DVec3>,
    },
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
            Prim::Quad { .. } | Prim::Polygon(_) | Prim::Piece { .. } | Prim::Disc { .. }
        )
    }

    /// The radcast shape for this primitive.
    pub fn to_shapes(&self) -> Result<Vec<Shape>, GeometryError> {
        let f = |v: DVec3| v.as_vec3();
        let shape = match self {
            Prim::Quad { origin, u, v } => Shape::Quad(Quad::new(f(*origin), f(*u), f(*v))?),
            Prim::Polygon(p) => {
                let v: Vec<_> = p.iter().map(|x| f(*x)).collect();
                Shape::Polygon(Polygon::new(&v)?)
            }
            Prim::Piece { polygon, .. } => Shape::Polygon(polygon.clone()),
            Prim::Sphere { center, radius } => {
                Shape::Sphere(Sphere::new(f(*center), *radius as f32)?)
            }
            Prim::Cylinder { base, top, radius } => {
                Shape::Cylinder(Cylinder::new(f(*base), f(*top), *radius as f32)?)
            }
            Prim::Cone { base, r0, top, r1 } => {
                Shape::Cone(Cone::new(f(*base), *r0 as f32, f(*top), *r1 as f32)?)
            }
            Prim::Disc {
                center,
                normal,
                radius,
                inner,
            } => Shape::Disc(Disc::new(
                f(*center),
                f(*normal),
                *radius as f32,
                *inner as f32,
            )?),
        };
        Ok(vec![shape])
    }
}

/// The result of decomposing a face.
#[derive(Debug, Default)]
pub(super) struct FaceOut {
    /// Convex pieces.
    pub pieces: Vec<Prim>,
    /// Largest distance of a vertex from the best-fit plane, relative to the face size.
    pub nonplanarity: f64,
    /// The face was ear-clipped into triangles (not convex, not planar, or with holes).
    pub triangulated: bool,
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
    let merge = diag * MERGE_DISTANCE;
    let outer = dedup(outer, merge);
    let holes: Vec<Vec<DVec3>> = holes
        .iter()
        .map(|h| dedup(h, merge))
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
    let centre = centroid(&outer);
    let dev = outer
        .iter()
        .chain(holes.iter().flatten())
        .map(|p| n.dot(*p - centre).abs())
        .fold(0.0, f64::max);
    let mut out = FaceOut {
        nonplanarity: dev / diag,
        ..FaceOut::default()
    };
    if holes.is_empty() {
        let v: Vec<Vec3> = outer.iter().map(|p| p.as_vec3()).collect();
        match Polygon::split_convex_indexed(&v) {
            Ok(pieces) => {
                out.pieces = match parallelogram(&v) {
                    Some(q) if pieces.len() == 1 => vec![q],
                    _ => pieces
                        .into_iter()
                        .map(|(polygon, idx)| Prim::Piece {
                            polygon,
                            vertices: idx.into_iter().map(|i| outer[i]).collect(),
                        })
                        .collect(),
                };
                return Ok(out);
            }
            // Numbers beyond f32 cannot be helped by triangulating.
            Err(e @ GeometryError::NotFinite(_)) => return Err(e.to_string()),
            // Non-convex, non-planar, or degenerate only in f32 (e.g. two vertices that
            // round to one far from the origin): the f64 ear-clipper below still makes
            // valid triangles of what has area.
            Err(_) => {}
        }
    }
    // General case: bridge holes, then ear-clip in the best-fit plane. A right-handed basis
    // (u, v, n): counter-clockwise about n is positive area in (u, v).
    out.triangulated = true;
    let u = n.any_orthonormal_vector();
    let v = n.cross(u);
    let to2 = |p: &DVec3| DVec2::new(u.dot(*p - centre), v.dot(*p - centre));
    let eps2 = diag * diag * 1e-12;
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

/// The face `v` (four f32 vertices) as a quad, if it is one exactly: the quad's corners must
/// round to the very vertices, so it meets the neighbouring faces where they do.
fn parallelogram(v: &[Vec3]) -> Option<Prim> {
    if v.len() != 4 {
        return None;
    }
    (0..4).find_map(|r| {
        let c = [v[r], v[(r + 1) % 4], v[(r + 2) % 4], v[(r + 3) % 4]];
        let (u, w) = (c[1] - c[0], c[3] - c[0]);
        let q = Quad::new(c[0], u, w).ok()?;
        (q.corners() == c).then(|| Prim::Quad {
            origin: c[0].as_dvec3(),
            u: u.as_dvec3(),
            v: w.as_dvec3(),
        })
    })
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

/// The mean of the vertices.
fn centroid(p: &[DVec3]) -> DVec3 {
    p.iter().copied().sum::<DVec3>() / p.len() as f64
}

/// Newell's area vector: twice the area times the unit normal (right-hand rule). Computed
/// about the centroid, so that it keeps its precision far from the origin.
pub(super) fn newell(p: &[DVec3]) -> DVec3 {
    let c = centroid(p);
    (0..p.len())
        .map(|i| (p[i] - c).cross(p[(i + 1) % p.len()] - c))
        .sum()
}

fn signed_area(p: &[DVec2]) -> f64 {
    (0..p.len())
        .map(|i| p[i].perp_dot(p[(i + 1) % p.len()]))
        .sum::<f64>()
        * 0.5
}

/// Proper intersection of segments (a, b) and (c, d) in 2D (touching does not count).
fn segments_cross(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let d1 = (b - a).perp_dot(c - a);
    let d2 = (b - a).perp_dot(d - a);
    let d3 = (d - c).perp_dot(a - c);
    let d4 = (d - c).perp_dot(b - c);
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
        let cr = (p[b] - p[a]).perp_dot(p[c] - p[b]);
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
                        (p[b] - p[a]).perp_dot(p[c] - p[b])
                    };
                    c(i).total_cmp(&c(j))
                })
                .unwrap_or(0);
            let (a, b, c) = (idx[(best + m - 1) % m], idx[best], idx[(best + 1) % m]);
            if (p[b] - p[a]).perp_dot(p[c] - p[b]) > eps2 {
                tris.push([a, b, c]);
            }
            idx.remove(best);
            misses = 0;
        }
    }
    if idx.len() == 3 && (p[idx[1]] - p[idx[0]]).perp_dot(p[idx[2]] - p[idx[1]]) > eps2 {
        tris.push([idx[0], idx[1], idx[2]]);
    }
    tris
}

/// Inside or on the boundary of the counter-clockwise triangle (a, b, c).
fn in_triangle(q: DVec2, a: DVec2, b: DVec2, c: DVec2, eps2: f64) -> bool {
    (b - a).perp_dot(q - a) >= -eps2
        && (c - b).perp_dot(q - b) >= -eps2
        && (a - c).perp_dot(q - c) >= -eps2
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
            Prim::Piece { vertices, .. } => newell(vertices).length() * 0.5,
            _ => unreachable!(),
        }
    }

    fn normal(p: &Prim) -> DVec3 {
        match p {
            Prim::Quad { u, v, .. } => u.cross(*v).normalize(),
            Prim::Polygon(v) => newell(v).normalize(),
            Prim::Piece { vertices, .. } => newell(vertices).normalize(),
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
        assert!(f.triangulated);
        assert_eq!(f.pieces.len(), 2);
    }

    #[test]
    fn planar_faces_far_from_the_origin_are_not_triangulated() {
        // A square of 1/64 m (exact in f32) at (1e4, -1e4, 1e4): Newell about the raw
        // coordinates would measure it non-planar.
        let c = DVec3::new(1e4, -1e4, 1e4);
        let s = 1.0 / 64.0;
        let sq: Vec<DVec3> = [(0., 0.), (s, 0.), (s, s), (0., s)]
            .iter()
            .map(|&(x, y)| c + DVec3::new(x, y, 0.0))
            .collect();
        let f = decompose_face(&sq, &[]).unwrap();
        assert!(
            !f.triangulated && f.nonplanarity < 1e-12,
            "{}",
            f.nonplanarity
        );
        assert_eq!(f.pieces.len(), 1);
        assert!(matches!(f.pieces[0], Prim::Quad { .. }));
        assert!((normal(&f.pieces[0]) - DVec3::Z).length() < 1e-12);
        // A tilted convex hexagon there, 20 m across (its f32 vertices are within 1e-4 of its
        // size of a plane): convex pieces sharing one exact plane.
        let (u, v) = (DVec3::new(0.6, 0.0, 0.8), DVec3::Y);
        let hex: Vec<DVec3> = (0..6)
            .map(|i| {
                let (sn, cs) = (i as f64 * std::f64::consts::TAU / 6.0).sin_cos();
                c + u * (10.0 * cs) + v * (10.0 * sn)
            })
            .collect();
        let f = decompose_face(&hex, &[]).unwrap();
        assert!(!f.triangulated);
        assert_eq!(f.pieces.len(), 2);
        let shapes: Vec<Shape> = f
            .pieces
            .iter()
            .flat_map(|p| p.to_shapes().unwrap())
            .collect();
        let n0 = shapes[0].at_uv(glam::Vec2::splat(0.5)).normal;
        assert!(shapes
            .iter()
            .all(|s| s.at_uv(glam::Vec2::ZERO).normal == n0));
    }

    #[test]
    fn slightly_nonplanar_convex_faces_stay_convex() {
        // A vertex 1e-5 of the size off the plane: within the geometry module's tolerance.
        let mut p = xy(&[(0., 0.), (1., 0.), (1.2, 0.8), (0.5, 1.3), (-0.2, 0.8)]);
        p[2].z = 1e-5;
        let f = decompose_face(&p, &[]).unwrap();
        assert!(!f.triangulated && f.nonplanarity > 1e-6);
        assert_eq!(f.pieces.len(), 2);
        assert!(f.pieces.iter().all(|p| matches!(p, Prim::Piece { .. })));
        // A non-parallelogram quad stays one polygon.
        let trap = xy(&[(0., 0.), (3., 0.), (2., 1.), (1., 1.)]);
        let f = decompose_face(&trap, &[]).unwrap();
        assert_eq!(f.pieces.len(), 1);
        assert!(matches!(f.pieces[0], Prim::Piece { .. }));
        assert!((area(&f.pieces[0]) - 2.0).abs() < 1e-12);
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
