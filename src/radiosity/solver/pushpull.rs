//! Push-pull: the push hands each node's gathered irradiance down to its descendants (forward
//! over the arena, parents first), scales each leaf side by its coverage and adds the
//! particles' part; the pull computes radiosities and moments from the leaves up (backward,
//! children first). Also the coverage scale itself, the row sums of the transport.
//!
//! Invariants: the arena stores parents before children, so one forward and one backward
//! sweep suffice; coverage is a property of the links, so its scale applies to the links'
//! irradiance before the particles' part is added; after `push_pull` every leaf has
//! `B = E + rho_d * I` and every inner node the area-weighted mean of its children.

use super::irradiance::{Directional, Linear};
use super::Solver;
use crate::radiosity::hierarchy::Kind;
use crate::Rgb;

/// Coverage above 1 tolerated as noise before a leaf side is scaled back (see
/// `Solver::update_coverage`).
const COVERAGE_SLACK: f32 = 0.1;

impl Solver<'_> {
    /// The push: every node's total irradiance (its own plus its ancestors', restricted to
    /// it) from the gathered parts, and each leaf's total per side, before the coverage
    /// scale.
    pub(super) fn push_down(
        &self,
        gathered: &[Linear],
        dir_gathered: &[Directional],
        irr: &mut [Linear],
        dir_irr: &mut [Directional],
        leaf: &mut [[Rgb; 2]],
    ) {
        for i in 0..self.h.len() {
            crate::sched::yield_point();
            let node = &self.h.nodes()[i];
            let (mut lin, mut dir) = match node.parent {
                None => (Linear::ZERO, Directional::ZERO),
                Some(p) => {
                    let parent = self.h.node(p);
                    let dir = dir_irr[p.index()];
                    if parent.is_cluster() {
                        (Linear::ZERO, dir)
                    } else {
                        let k = i as u32 - parent.first_child;
                        (irr[p.index()].restrict(parent.split, k), dir)
                    }
                }
            };
            lin.add(&gathered[i]);
            dir.add(&dir_gathered[i]);
            irr[i] = lin;
            dir_irr[i] = dir;
            if let Kind::Element { object, .. } = node.kind {
                if node.is_leaf() {
                    let cs = self.csides[object.0 as usize];
                    let nn = self.normal[i];
                    let mut t = lin.mean;
                    if cs[0] {
                        t[0] += dir.at(nn);
                    }
                    if cs[1] {
                        t[1] += dir.at(-nn);
                    }
                    leaf[i] = t;
                }
            }
        }
    }

    /// Each leaf side's coverage, the irradiance it would receive if every radiosity were 1:
    /// the row sum of the discrete transport operator, 1 at most for a real surface (it
    /// cannot see more than its hemisphere). Approximate form factors of touching or
    /// interpenetrating parts (common in MGF models) can exceed it, and a row above `1/rho`
    /// makes the iteration diverge; sides above `1 + COVERAGE_SLACK` are scaled back to 1
    /// (the slack leaves alone the few percent of visibility noise, which scaling would
    /// bias downwards).
    pub(super) fn update_coverage(&mut self) {
        let n = self.h.len();
        let unit: Vec<[Rgb; 2]> = self
            .h
            .nodes()
            .iter()
            .map(|nd| {
                if nd.is_cluster() {
                    [Rgb::ONE, Rgb::ZERO]
                } else {
                    [Rgb::ONE; 2]
                }
            })
            .collect();
        let (g, dg) = self.gather_from(&unit, &vec![[Rgb::ZERO; 3]; n]);
        let (mut irr, mut dirr, mut leaf) = (
            vec![Linear::ZERO; n],
            vec![Directional::ZERO; n],
            vec![[Rgb::ZERO; 2]; n],
        );
        self.push_down(&g, &dg, &mut irr, &mut dirr, &mut leaf);
        let mut clamped = 0;
        let mut worst = 0.0f32;
        self.cover_scale = leaf
            .iter()
            .map(|t| {
                t.map(|c| {
                    let c = c.x;
                    worst = worst.max(c);
                    if c > 1.0 + COVERAGE_SLACK {
                        clamped += 1;
                        1.0 / c
                    } else {
                        1.0
                    }
                })
            })
            .collect();
        self.stats.coverage_clamped = clamped;
        self.stats.max_coverage = worst;
    }

    /// Push (forward over the arena: parents first) then pull (backward: children first).
    /// Part of [`Solver::iterate`], public for benchmarks.
    pub fn push_pull(&mut self) {
        let n = self.h.len();
        self.gathered.resize(n, Linear::ZERO);
        self.dir_gathered.resize(n, Directional::ZERO);
        let (mut irr, mut dir_irr, mut leaf) = (
            std::mem::take(&mut self.irr),
            std::mem::take(&mut self.dir_irr),
            std::mem::take(&mut self.leaf_irr),
        );
        self.push_down(
            &self.gathered,
            &self.dir_gathered,
            &mut irr,
            &mut dir_irr,
            &mut leaf,
        );
        for (t, sc) in leaf.iter_mut().zip(&self.cover_scale) {
            t[0] *= sc[0];
            t[1] *= sc[1];
        }
        if self.particles.is_some() {
            self.push_particles(&mut leaf);
        }
        (self.irr, self.dir_irr, self.leaf_irr) = (irr, dir_irr, leaf);
        let (mut b, mut moment, mut b1) = (
            std::mem::take(&mut self.b),
            std::mem::take(&mut self.moment),
            std::mem::take(&mut self.b1),
        );
        let leaf_b = |i: usize, o: usize| {
            let (e, rho, irr) = (self.emission[o], self.rho[o], self.leaf_irr[i]);
            [e[0] + rho * irr[0], e[1] + rho * irr[1]]
        };
        self.pull(leaf_b, &mut b, &mut moment, &mut b1);
        (self.b, self.moment, self.b1) = (b, moment, b1);
    }

    /// The pull (backward over the arena: children first): every leaf's radiosity per side
    /// from `leaf_b(node, object)`, every inner element's the area-weighted mean of its
    /// children's, every cluster's isotropic value and directional slope (`b1`) from its
    /// children's moments. Writes `b` and `moment` in full, `b1` at the clusters (the only
    /// nodes whose slope the gather reads).
    pub(super) fn pull(
        &self,
        leaf_b: impl Fn(usize, usize) -> [Rgb; 2],
        b: &mut [[Rgb; 2]],
        moment: &mut [[Rgb; 3]],
        b1: &mut [[Rgb; 3]],
    ) {
        for i in (0..self.h.len()).rev() {
            let node = &self.h.nodes()[i];
            let (bi, m) = match node.kind {
                Kind::Element { object, .. } if node.is_leaf() => {
                    let bl = leaf_b(i, object.0 as usize);
                    let cs = self.csides[object.0 as usize];
                    let net = if cs[0] { bl[0] } else { Rgb::ZERO }
                        - if cs[1] { bl[1] } else { Rgb::ZERO };
                    let an = self.normal[i] * node.area;
                    (bl, [net * an.x, net * an.y, net * an.z])
                }
                Kind::Element { .. } => {
                    let mut acc = [Rgb::ZERO; 2];
                    let mut m = [Rgb::ZERO; 3];
                    for c in node.children() {
                        let (a, bc) = (self.h.node(c).area, b[c.index()]);
                        acc[0] += bc[0] * a;
                        acc[1] += bc[1] * a;
                        for (mk, ck) in m.iter_mut().zip(&moment[c.index()]) {
                            *mk += *ck;
                        }
                    }
                    ([acc[0] / node.area, acc[1] / node.area], m)
                }
                Kind::Cluster => {
                    let mut acc = Rgb::ZERO;
                    let mut m = [Rgb::ZERO; 3];
                    for c in node.children() {
                        let child = self.h.node(c);
                        let bc = b[c.index()];
                        acc += match child.kind {
                            Kind::Cluster => bc[0] * child.cluster_area,
                            Kind::Element { object, .. } => {
                                let cs = self.csides[object.0 as usize];
                                (if cs[0] { bc[0] } else { Rgb::ZERO }
                                    + if cs[1] { bc[1] } else { Rgb::ZERO })
                                    * child.area
                            }
                        };
                        for (mk, ck) in m.iter_mut().zip(&moment[c.index()]) {
                            *mk += *ck;
                        }
                    }
                    // First-order exitance by direction (see `Directional`): each surface
                    // sends A (B_f - B_b) n / 2 more towards its front than on average.
                    let ca = node.cluster_area;
                    b1[i] = m.map(|v| v * (2.0 / ca));
                    ([acc / ca, Rgb::ZERO], m)
                }
            };
            b[i] = bi;
            moment[i] = m;
        }
    }
}
