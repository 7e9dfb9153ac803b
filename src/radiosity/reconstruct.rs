//! The smooth reconstruction of a snapshot (the paper's §4).
//!
//! The display grid of an object is at the resolution of its finest leaf (so that caustics
//! placed deep in the hierarchy stay sharp), and it is stored per leaf: every leaf keeps the
//! values at its four corners, each the average of the leaves meeting at that corner point
//! (the cells around a vertex of the finest grid), and a lookup interpolates bilinearly
//! between them over the leaf. A coarse leaf is thereby smoothed at its own scale, which a
//! uniform grid at the finest resolution would not do (it would keep a coarse leaf's block
//! with a one-cell blur at its edges). Optional smoothing passes replace each leaf's value by
//! the mean of its corners and average the corners again.
//!
//! Invariants: corners average leaves of one object only, so no light crosses an object's
//! edge; where the (u, v) square's edges meet on the surface (the seam `u = 0 ~ u = 1` of a
//! full turn, the row that collapses to a sphere's pole or a disc's centre) the corner
//! averages take in the leaves on both sides, so no seam shows; values are finite (a
//! non-finite leaf counts as black).

use super::snapshot::Snapshot;
use crate::geometry::Shape;
use crate::scene::{ObjectId, Scene};
use crate::Rgb;
use glam::Vec2;

/// Which edges of an object's (u, v) square meet on the surface.
#[derive(Clone, Copy, Debug, Default)]
struct Topology {
    /// `u = 0` and `u = 1` are the same points (a full turn).
    periodic_u: bool,
    /// The row `v = 0` (resp. `v = 1`) is a single point.
    pole: [bool; 2],
}

impl Topology {
    fn of(shape: &Shape) -> Self {
        let scale = shape.bounds().extent().length().max(f32::MIN_POSITIVE);
        let same = |a: Vec2, b: Vec2| {
            (shape.at_uv(a).point - shape.at_uv(b).point).length() <= 1e-5 * scale
        };
        Topology {
            periodic_u: same(Vec2::new(0.0, 0.5), Vec2::new(1.0, 0.5))
                && same(Vec2::new(0.0, 0.25), Vec2::new(1.0, 0.25)),
            pole: [0.0f32, 1.0].map(|v| {
                same(Vec2::new(0.0, v), Vec2::new(0.5, v))
                    && same(Vec2::new(0.25, v), Vec2::new(0.75, v))
            }),
        }
    }
}

/// The corner values of every leaf of a snapshot.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Reconstruction {
    /// Per snapshot node (leaves only meaningful): corner values `[side][corner]`, corners
    /// in the order (u0, v0), (u1, v0), (u0, v1), (u1, v1).
    corners: Vec<[[Rgb; 4]; 2]>,
}

impl Reconstruction {
    /// The corner values over the leaves of `snap` (a snapshot of `scene`) of `value` (one
    /// per snapshot node and side) with `passes` extra smoothing passes.
    pub fn build(scene: &Scene, snap: &Snapshot, mut value: Vec<[Rgb; 2]>, passes: u32) -> Self {
        let mut corners = vec![[[Rgb::ZERO; 4]; 2]; snap.node_count()];
        for v in &mut value {
            *v = v.map(|c| if c.is_finite() { c } else { Rgb::ZERO });
        }
        for (o, obj) in scene.objects.iter().enumerate() {
            let id = ObjectId(o as u32);
            let leaves = snap.leaves(id);
            let topo = Topology::of(&obj.shape);
            let (lu, lv) = snap.finest_levels(id);
            // A quarter of the finest leaf: the probes around a corner land in the leaves
            // that meet there.
            let d = Vec2::new(
                0.25 / (1u64 << lu.min(40)) as f32,
                0.25 / (1u64 << lv.min(40)) as f32,
            );
            for pass in 0..=passes {
                if pass > 0 {
                    for &(i, _) in &leaves {
                        value[i] = [0, 1].map(|s| {
                            let c = corners[i][s];
                            (c[0] + c[1] + c[2] + c[3]) * 0.25
                        });
                    }
                }
                for &(i, r) in &leaves {
                    crate::sched::yield_point();
                    let pts = [
                        Vec2::new(r[0], r[2]),
                        Vec2::new(r[1], r[2]),
                        Vec2::new(r[0], r[3]),
                        Vec2::new(r[1], r[3]),
                    ];
                    let mut c = [[Rgb::ZERO; 4]; 2];
                    for (k, p) in pts.iter().enumerate() {
                        let avg = corner_average(snap, id, topo, *p, d, &value);
                        c[0][k] = avg[0];
                        c[1][k] = avg[1];
                    }
                    corners[i] = c;
                }
            }
        }
        Reconstruction { corners }
    }

    /// Leaves' corner sets held (one per snapshot node).
    pub(super) fn len(&self) -> usize {
        self.corners.len()
    }

    /// Bilinear between the corners of leaf `i` (rectangle `r`) at `uv`.
    pub(super) fn at(&self, i: usize, r: [f32; 4], side: usize, uv: Vec2) -> Rgb {
        let Some(c) = self.corners.get(i) else {
            return Rgb::ZERO;
        };
        let c = &c[side & 1];
        let fx = ((uv.x - r[0]) / (r[1] - r[0])).clamp(0.0, 1.0);
        let fy = ((uv.y - r[2]) / (r[3] - r[2])).clamp(0.0, 1.0);
        let bottom = c[0] * (1.0 - fx) + c[1] * fx;
        let top = c[2] * (1.0 - fx) + c[3] * fx;
        bottom * (1.0 - fy) + top * fy
    }
}

/// The mean value of the leaves of object `obj` meeting at corner point `p`: probes a
/// little off `p` in the four diagonal directions (wrapping across a full turn's seam,
/// dropping probes off the object), and around the whole row at a pole.
fn corner_average(
    snap: &Snapshot,
    obj: ObjectId,
    topo: Topology,
    p: Vec2,
    d: Vec2,
    value: &[[Rgb; 2]],
) -> [Rgb; 2] {
    let mut acc = [Rgb::ZERO; 2];
    let mut n = 0.0f32;
    let mut probe = |q: Vec2| {
        let mut q = q;
        if q.x < 0.0 || q.x > 1.0 {
            if !topo.periodic_u {
                return;
            }
            q.x = q.x.rem_euclid(1.0);
        }
        if q.y < 0.0 || q.y > 1.0 {
            return;
        }
        if let Some((i, _)) = snap.leaf_at(obj, q) {
            acc[0] += value[i][0];
            acc[1] += value[i][1];
            n += 1.0;
        }
    };
    let pole = (p.y <= 0.0 && topo.pole[0]) || (p.y >= 1.0 && topo.pole[1]);
    if pole {
        // The whole row is one point: every leaf touching it.
        let v = if p.y <= 0.0 { d.y } else { 1.0 - d.y };
        for k in 0..16 {
            probe(Vec2::new((k as f32 + 0.5) / 16.0, v));
        }
    } else {
        for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
            probe(p + Vec2::new(sx * d.x, sy * d.y));
        }
    }
    acc.map(|a| a / n.max(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::fixtures;

    #[test]
    fn sphere_and_disc_topology_is_detected() {
        let s = fixtures::furnace_sphere(1.0, 0.5, 8);
        let t = Topology::of(&s.objects[0].shape);
        assert!(t.periodic_u && t.pole[0] && t.pole[1]);
        let q = fixtures::two_disc_lights(8);
        let plane = Topology::of(&q.objects[0].shape);
        assert!(!plane.periodic_u && !plane.pole[0] && !plane.pole[1]);
        let disc = Topology::of(&q.objects[1].shape);
        assert!(disc.periodic_u && disc.pole[0] && !disc.pole[1], "{disc:?}");
    }

    /// On a furnace sphere: values stay within the leaves' range (corners are means of
    /// leaves), the seam u = 0 ~ 1 joins, and each pole is one value.
    #[test]
    fn a_sphere_reconstructs_without_seams_or_pole_spikes() {
        use crate::radiosity::{Quality, Solver};
        let scene = fixtures::furnace_sphere(1.0, 0.5, 8);
        let mut s = Solver::new(&scene, Quality::Draft.params(&scene)).expect("objects");
        s.solve(|_| {});
        let snap = s.snapshot();
        let o = ObjectId(0);
        let vals: Vec<f32> = snap
            .leaves(o)
            .iter()
            .map(|&(i, _)| snap.node_radiance(i)[1].x)
            .collect();
        let (lo, hi) = vals
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        assert!(
            hi > lo,
            "a furnace at draft is not exactly uniform: the test needs variation"
        );
        let at = |u: f32, v: f32| snap.smooth_radiance(o, 1, Vec2::new(u, v)).x;
        for j in 0..=32 {
            let v = j as f32 / 32.0;
            assert!(
                (at(0.0, v) - at(1.0, v)).abs() <= 1e-5 * hi,
                "seam at v = {v}"
            );
            for i in 0..=32 {
                let x = at(i as f32 / 32.0, v);
                assert!(
                    x >= lo * (1.0 - 1e-5) && x <= hi * (1.0 + 1e-5),
                    "{x} outside [{lo}, {hi}]"
                );
            }
        }
        for v in [0.0, 1.0] {
            let p0 = at(0.0, v);
            assert!(
                (0..=16).all(|i| (at(i as f32 / 16.0, v) - p0).abs() <= 1e-5 * hi),
                "pole {v}"
            );
        }
    }
}
