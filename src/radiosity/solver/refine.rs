//! Refinement: the BFA oracle and the split criteria beyond it (cluster ends too close, partly
//! blocked cluster links, misfit), subdivision, the children's links with their estimates and
//! blocker lists, then the new links' accurate form factors and visibility.
//!
//! Invariants: decisions are taken in parallel but nodes are subdivided serially, in link
//! order, so node ids (and everything downstream) do not depend on the thread count; a link
//! is created unfinished and `finish_links` computes its form factor before any gather, with
//! visibility rays seeded by the link's ends; after `finish_links` the links are sorted by
//! `(recv, src)` and `offsets` has one entry per node plus one.

use super::{Solver, SolverParams};
use crate::radiosity::hierarchy::NodeId;
use crate::radiosity::links::{collect_blockers, Link};
use crate::radiosity::shaft::Shaft;
use crate::radiosity::transfer::{self, area_factor, end_policy, LinkVisibility};
use crate::sampling::Rng;
use glam::Vec3;
use rayon::prelude::*;

/// Rays per receiver quadrature point so that a link casts about `visibility_rays` in all
/// (at least one per point: visibility is resolved point by point, so that the linear push
/// knows where the shadow falls; touching ends, which get twice the points per axis, cast
/// four times as many).
fn rays_per_point(p: SolverParams) -> u32 {
    let points = (p.quadrature.element * p.quadrature.element) as u32;
    (p.visibility_rays / points.max(1)).max(1)
}

/// True when a cluster end is too close to its partner for the cluster approximations: the
/// boxes overlap, or the gap between their bounding spheres is below their radii's sum.
fn too_close(a: &crate::geometry::Aabb, b: &crate::geometry::Aabb) -> bool {
    if boxes_overlap(a, b) {
        return true;
    }
    let d = (a.center() - b.center()).length();
    let r = 0.5 * (a.extent().length() + b.extent().length());
    d < CLUSTER_DISTANCE * r
}

/// How far apart, in bounding-sphere radii, a cluster and its partner must be.
const CLUSTER_DISTANCE: f32 = 2.0;

/// True when two boxes intersect or touch.
#[inline]
fn boxes_overlap(a: &crate::geometry::Aabb, b: &crate::geometry::Aabb) -> bool {
    a.min.cmple(b.max).all() && b.min.cmple(a.max).all()
}

/// What refinement decided for a link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Decision {
    Keep,
    SplitRecv,
    SplitSrc,
    SplitSelf,
}

impl Solver<'_> {
    /// The largest radiosity the link's source sends over it (sides its policy allows).
    fn source_radiosity(&self, l: &Link) -> f32 {
        let b = self.b[l.src.index()];
        let sides = l.policy[1].sides;
        let f = |s: usize| if sides[s] { b[s].max_element() } else { 0.0 };
        f(0).max(f(1))
    }

    fn decide(&self, l: &Link, eps_abs: f32) -> Decision {
        crate::sched::yield_point();
        let splittable = |id: NodeId| self.splittable[id.index()];
        if l.recv == l.src {
            if self.h.node(l.recv).is_cluster() {
                return Decision::SplitSelf;
            }
            if self.source_radiosity(l) * l.fa > eps_abs && splittable(l.recv) {
                return Decision::SplitSelf;
            }
            return Decision::Keep;
        }
        let (rn, sn) = (self.h.node(l.recv), self.h.node(l.src));
        // A cluster is a cloud of surfaces seen from outside: an end inside (or touching) a
        // cluster's box makes its approximations meaningless, whatever the transfer. Split
        // the cluster (the larger one if both are).
        if (rn.is_cluster() || sn.is_cluster()) && too_close(&rn.bounds, &sn.bounds) {
            let recv = rn.is_cluster() && (!sn.is_cluster() || rn.cluster_area >= sn.cluster_area);
            return if recv {
                Decision::SplitRecv
            } else {
                Decision::SplitSrc
            };
        }
        let bs = self.source_radiosity(l);
        // A cluster end's model (isotropic plus a first-order direction) knows nothing of
        // what is hidden inside the cluster: across a partly blocked link only some of its
        // surfaces see the other end (in a furnace, a sphere's pole seeing past its
        // neighbours got 60% of its light). Such links are split at the cluster end down to
        // the misfit threshold.
        if (rn.is_cluster() || sn.is_cluster())
            && !l.blockers.is_empty()
            && bs * l.fa > self.params.misfit * eps_abs
        {
            return if rn.is_cluster() {
                Decision::SplitRecv
            } else {
                Decision::SplitSrc
            };
        }
        if bs * l.fa <= eps_abs {
            // A small transfer, but one a linear push would misplace: split the receiver.
            if bs * l.misfit_a > self.params.misfit * eps_abs && splittable(l.recv) {
                return Decision::SplitRecv;
            }
            return Decision::Keep;
        }
        let recv_first = area_factor(rn) >= area_factor(sn);
        let r_ok = splittable(l.recv);
        let s_ok = splittable(l.src);
        match (recv_first, r_ok, s_ok) {
            (true, true, _) | (false, true, false) => Decision::SplitRecv,
            (false, _, true) | (true, false, true) => Decision::SplitSrc,
            _ => Decision::Keep,
        }
    }

    /// Refines every link against the current radiosities at absolute threshold `eps_abs`
    /// (W), breadth first, and computes the new links' form factors; returns the number of
    /// links created. Part of [`Solver::iterate`], public for benchmarks.
    pub fn refine_pass(&mut self, eps_abs: f32) -> usize {
        let n = self.refine(eps_abs);
        self.finish_links();
        self.update_coverage();
        n
    }

    pub(super) fn refine(&mut self, eps_abs: f32) -> usize {
        let mut pending = std::mem::take(&mut self.links);
        let mut done: Vec<Link> = Vec::with_capacity(pending.len());
        let mut created = 0;
        loop {
            let decisions: Vec<Decision> = pending
                .par_iter()
                .map(|l| self.decide(l, eps_abs))
                .collect();
            if decisions.iter().all(|&d| d == Decision::Keep) {
                done.append(&mut pending);
                break;
            }
            // Issue 29 (solver/budget.rs): stop before a round would pass the memory limit.
            let splits = decisions.iter().filter(|&&d| d != Decision::Keep).count();
            if !self.refinement_fits(&[&done, &pending], splits) {
                done.append(&mut pending);
                break;
            }
            // Subdivide serially, in link order, so that node ids are deterministic.
            let mut split = Vec::new();
            for (l, d) in pending.drain(..).zip(decisions) {
                match d {
                    Decision::Keep => done.push(l),
                    Decision::SplitRecv => {
                        self.subdivide(l.recv);
                        split.push((l, d));
                    }
                    Decision::SplitSrc | Decision::SplitSelf => {
                        self.subdivide(l.src);
                        split.push((l, d));
                    }
                }
            }
            pending = split
                .par_iter()
                .flat_map_iter(|(l, d)| self.children_links(l, *d))
                .collect();
            created += pending.len();
        }
        self.links = done;
        created
    }

    fn children_links(&self, l: &Link, d: Decision) -> Vec<Link> {
        crate::sched::yield_point();
        let mut pairs = Vec::new();
        match d {
            Decision::SplitRecv => pairs.extend(self.h.node(l.recv).children().map(|c| (c, l.src))),
            Decision::SplitSrc => pairs.extend(self.h.node(l.src).children().map(|c| (l.recv, c))),
            Decision::SplitSelf => {
                let kids: Vec<NodeId> = self.h.node(l.src).children().collect();
                for &r in &kids {
                    for &s in &kids {
                        if r != s || self.can_see_itself(r) {
                            pairs.push((r, s));
                        }
                    }
                }
            }
            Decision::Keep => {}
        }
        // A cluster end's contents were no blockers of its link (they were the end); once it
        // is split, its other children may hide the new ends from each other.
        let split = match d {
            Decision::SplitRecv => Some(l.recv),
            Decision::SplitSrc | Decision::SplitSelf => Some(l.src),
            Decision::Keep => None,
        };
        let mut candidates = l.blockers.to_vec();
        if let Some(c) = split.filter(|&c| self.h.node(c).is_cluster()) {
            candidates.push(c);
        }
        let mut scratch = Vec::new();
        pairs
            .into_iter()
            .filter_map(|(r, s)| self.new_link(r, s, &candidates, &mut scratch))
            .collect()
    }

    /// A link `recv <- src` with its estimate and blocker list, or `None` when no light can
    /// pass between the ends.
    fn new_link(
        &self,
        recv: NodeId,
        src: NodeId,
        candidates: &[NodeId],
        scratch: &mut Vec<NodeId>,
    ) -> Option<Link> {
        let fa = if recv == src {
            area_factor(self.h.node(recv))
        } else {
            transfer::estimate(self.scene, &self.h, recv, src)
        };
        if fa.is_nan() || fa <= 0.0 {
            return None;
        }
        let (rb, sb) = (self.h.node(recv).bounds, self.h.node(src).bounds);
        let policy = [
            end_policy(self.scene, &self.h, recv, src),
            end_policy(self.scene, &self.h, src, recv),
        ];
        let shaft = Shaft::new(&rb, &sb);
        collect_blockers(&self.h, &shaft, recv, src, policy, candidates, scratch);
        Some(Link {
            recv,
            src,
            fa,
            ff: [[0.0; 2]; 2],
            grad: [0.0; 2],
            misfit_a: 0.0,
            dir: Vec3::ZERO,
            visibility: 1.0,
            blockers: scratch.as_slice().into(),
            policy,
            finished: false,
        })
    }

    /// Accurate form factors and visibility for links that lack them; sorts the links by
    /// receiver and rebuilds the offsets.
    pub(super) fn finish_links(&mut self) {
        let (scene, h, p) = (self.scene, &self.h, self.params);
        let saved = self
            .links
            .iter()
            .filter(|l| !l.finished && l.blockers.is_empty())
            .count() as u64;
        self.stats.visibility_rays_saved += saved * p.visibility_rays as u64;
        let rays: u64 = self
            .links
            .par_iter_mut()
            .filter(|l| !l.finished)
            .map_init(
                || (Vec::new(), Vec::new()),
                |scratch, l| {
                    crate::sched::yield_point();
                    let [pr, ps] = l.policy;
                    let vis = (!l.blockers.is_empty()).then(|| {
                        LinkVisibility::new(
                            &l.blockers,
                            rays_per_point(p),
                            Rng::new(p.seed, ((l.recv.0 as u64) << 32) | l.src.0 as u64),
                        )
                    });
                    let f = transfer::form_factor(
                        scene,
                        h,
                        l.recv,
                        l.src,
                        pr,
                        ps,
                        p.quadrature,
                        vis,
                        scratch,
                    );
                    let ff = f.ff;
                    let grad = f.grad;
                    let misfit = f.misfit * area_factor(h.node(l.recv));
                    let cast = f.rays as u64;
                    l.visibility = f.visibility;
                    l.ff = ff;
                    l.grad = grad;
                    l.misfit_a = misfit;
                    l.dir = f.mean_dir;
                    l.finished = true;
                    cast
                },
            )
            .sum();
        self.stats.visibility_rays += rays;
        self.links.sort_by_key(|l| (l.recv, l.src));
        let n = self.h.len();
        let mut offsets = vec![0u32; n + 1];
        for l in &self.links {
            offsets[l.recv.index() + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        self.offsets = offsets;
    }
}
