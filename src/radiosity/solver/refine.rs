//! Refinement: the BFA oracle and the split criteria beyond it (cluster ends too close, partly
//! blocked cluster links, misfit, unevenly lit sources across blockers, shadows below the
//! minimum area), subdivision, the children's links with their estimates and blocker lists,
//! then the new links' accurate form factors and adaptive visibility.
//!
//! Element size follows the light, not the scene's size: the preset's minimum area holds
//! where light varies smoothly, but a receiver that a partly blocked link's shadow crosses
//! (its points disagree) and whose misplaced light is a good part of what it receives is
//! split further, down to a local floor its blockers set (their sizes and penumbrae: a
//! blocker touching the receiver, a wall standing on a floor, sets none), and never below the
//! guard floor, which only bounds memory; `SolveStats::guard_bound` counts the links it stops.
//! A partly blocked link whose source is lit unevenly is split at the source, so that light
//! does not cross a wall inside an element that runs under it.
//!
//! Invariants: decisions are taken in parallel but nodes are subdivided serially, in link
//! order, so node ids (and everything downstream) do not depend on the thread count; a link
//! is created unfinished and `finish_links` computes its form factor before any gather, with
//! visibility rays seeded by the link's ends (a resampled link is unfinished again, and
//! recomputed with the same seed and more rays); after `finish_links` the links are sorted
//! by `(recv, src)` and `offsets` has one entry per node plus one.

use super::{Solver, SolverParams};
use crate::radiosity::hierarchy::NodeId;
use crate::radiosity::links::{collect_blockers, Link};
use crate::radiosity::shaft::Shaft;
use crate::radiosity::transfer::{self, area_factor, end_policy, LinkVisibility};
use crate::sampling::Rng;
use glam::Vec3;
use rayon::prelude::*;

/// Rays per receiver quadrature point so that a link casts about `rays` in all (at least
/// one per point: visibility is resolved point by point, so that the linear push knows
/// where the shadow falls; touching ends, which get twice the points per axis, cast four
/// times as many).
fn rays_per_point(p: SolverParams, rays: u32) -> u32 {
    let points = (p.quadrature.element * p.quadrature.element) as u32;
    (rays / points.max(1)).max(1)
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
    /// Kept, though a shadow across its receiver asked for a split: the guard floor stopped
    /// it (counted in the statistics).
    KeepAtGuard,
    /// Kept, with more visibility rays: its source's radiosity has grown since its rays were
    /// cast, and their error now matters.
    Resample,
    SplitRecv,
    SplitSrc,
    SplitSelf,
}

/// The largest radiosity the link's source sends over it (sides its policy allows).
fn source_radiosity(b: &[[crate::Rgb; 2]], l: &Link) -> f32 {
    let b = b[l.src.index()];
    let sides = l.policy[1].sides;
    let f = |s: usize| if sides[s] { b[s].max_element() } else { 0.0 };
    f(0).max(f(1))
}

/// The visibility tolerance of a link (see [`crate::radiosity::transfer::LinkVisibility`]):
/// the standard error of its power `B_S sigma` may be `tau sqrt(P_link P_recv)`, where
/// `P_link = B_S F A` and `P_recv = I_R A_R` is the receiver's incident power. Summed over
/// a receiver's links, the variances then add to at most `tau^2 P_recv^2`: a relative error
/// `tau` of the irradiance, however many links share it and however small it is (an
/// absolute tolerance in watts left small elements among clutter 10% off). Infinite
/// (one batch) while the source is dark or the receiver has no light yet; refinement
/// resamples the link once they have.
fn vis_tolerance(
    p: &SolverParams,
    h: &crate::radiosity::hierarchy::Hierarchy,
    l: &Link,
    bs: f32,
    incident: f32,
) -> f32 {
    let tau = p.visibility_tolerance;
    let p_recv = incident * area_factor(h.node(l.recv));
    if bs > 0.0 && p_recv > 0.0 {
        tau * tau * p_recv / bs
    } else {
        f32::INFINITY
    }
}

/// A resampled link's error must exceed its tolerance by this factor (so that a link is
/// not recast for every small change of its source).
const RESAMPLE_SLACK: f32 = 2.0;

/// The local floor's edge as a fraction of the smallest shadow feature its blockers cast
/// (see [`local_floor`]).
const FLOOR_FRACTION: f32 = 0.5;

/// The gap between two boxes (0 when they touch or overlap).
fn box_gap(a: &crate::geometry::Aabb, b: &crate::geometry::Aabb) -> f32 {
    let d = (a.min - b.max).max(b.min - a.max).max(Vec3::ZERO);
    d.length()
}

/// The smallest area a receiver crossed by its link's shadow needs: elements a fraction of
/// the smallest shadow feature the blockers cast on it, each blocker's size or its
/// penumbra's width (the source's size times the blocker's distance from the receiver over
/// its distance from the source), whichever is smaller. A blocker touching the receiver (a
/// wall standing on a floor, a ball on a table) casts a sharp edge: the floor falls to the
/// guard there, while a blocker far from its receiver casts a soft shadow and coarser
/// elements hold it.
fn local_floor(h: &crate::radiosity::hierarchy::Hierarchy, l: &Link, guard: f32) -> f32 {
    let (rb, sb) = (h.node(l.recv).bounds, h.node(l.src).bounds);
    let src_size = sb.extent().length();
    let mut feature = f32::INFINITY;
    for &x in l.blockers.iter() {
        let xb = h.node(x).bounds;
        let size = xb.extent().length();
        let near = box_gap(&xb, &rb);
        let far = box_gap(&xb, &sb);
        let penumbra = if far > 0.0 {
            src_size * near / far
        } else {
            f32::INFINITY
        };
        feature = feature.min(size.min(penumbra));
    }
    let edge = FLOOR_FRACTION * feature;
    (edge * edge).max(guard)
}

impl Solver<'_> {
    /// The largest radiosity the link's source sends over it (sides its policy allows).
    fn source_radiosity(&self, l: &Link) -> f32 {
        source_radiosity(&self.b, l)
    }

    /// The floor no split goes below: the guard, or the minimum area if smaller (a user's
    /// `--min-area` below the preset's guard).
    fn guard(&self) -> f32 {
        self.params.guard_area.min(self.params.min_area)
    }

    fn decide(&self, l: &Link, eps_abs: f32) -> Decision {
        let d = self.decide_split(l, eps_abs);
        if d != Decision::Keep {
            return d;
        }
        // Kept: are its visibility rays still good enough for what its source sends and
        // its receiver gathers now?
        if !l.blockers.is_empty() && !l.vis_capped {
            let k = vis_tolerance(
                &self.params,
                &self.h,
                l,
                self.source_radiosity(l),
                self.incident(l.recv),
            );
            if l.vis_err * l.vis_err > RESAMPLE_SLACK * RESAMPLE_SLACK * k * l.vis_fa {
                return Decision::Resample;
            }
        }
        Decision::Keep
    }

    /// The receiver's incident irradiance after the last push-pull (luminance, brighter
    /// side), from the nearest ancestor that has one: a node just created by a split has
    /// none yet, and its parent's stands in.
    fn incident(&self, id: NodeId) -> f32 {
        let mut at = Some(id);
        while let Some(n) = at {
            let i = n.index();
            let leaf = self
                .leaf_irr
                .get(i)
                .map_or(0.0, |s| crate::luminance(s[0]).max(crate::luminance(s[1])));
            let irr = self.irr.get(i).map_or(0.0, |s| {
                crate::luminance(s.mean[0]).max(crate::luminance(s.mean[1]))
            });
            let v = leaf.max(irr);
            if v > 0.0 {
                return v;
            }
            at = self.h.node(n).parent;
        }
        0.0
    }

    fn decide_split(&self, l: &Link, eps_abs: f32) -> Decision {
        crate::sched::yield_point();
        let min_area = self.params.min_area;
        let splittable = |id: NodeId| self.child_area[id.index()] >= min_area;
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
        // A source's mean radiosity stands for all of it, which is wrong across a partly
        // blocked link when the source is lit unevenly: a ceiling running over a wall into
        // the next room, lit on one side only, sent its mean through the door it cannot see
        // (5% of the lit room's light on the dark room's far wall). Where the source's
        // children (refined for their own light) differ by more light than the misfit
        // threshold and a good part of the receiver's light, the link is split at the
        // source.
        if !l.blockers.is_empty() && !sn.is_cluster() && sn.child_count > 0 {
            let sides = l.policy[1].sides;
            let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
            for c in sn.children() {
                let b = self.b[c.index()];
                let v = |k: usize| if sides[k] { b[k].max_element() } else { 0.0 };
                let v = v(0).max(v(1));
                lo = lo.min(v);
                hi = hi.max(v);
            }
            let p_recv = self.incident(l.recv) * area_factor(rn);
            let spread = (hi - lo) * l.fa;
            if spread > self.params.misfit * eps_abs && spread > self.params.shadow * p_recv {
                return Decision::SplitSrc;
            }
        }
        // Below the minimum area, a receiver is split only where a shadow crosses it (its
        // points disagree), the light the link would misplace is above the misfit threshold
        // and a good part of what the receiver gets (a shadow that other links fill in, as
        // among a furnace's clutter, does not show), down to the link's local floor (its
        // blockers' shadow features), never below the guard.
        let r_ok = splittable(l.recv);
        let mut at_guard = false;
        let r_shadow = !r_ok
            && l.floor < min_area
            && bs * l.misfit_a > self.params.misfit * eps_abs
            && {
                // Nothing known of the receiver's light yet (its first iteration): wait.
                let p_recv = self.incident(l.recv) * area_factor(rn);
                p_recv > 0.0 && bs * l.misfit_a > self.params.shadow * p_recv
            }
            && {
                let ca = self.child_area[l.recv.index()];
                let ok = ca >= l.floor.max(self.guard());
                at_guard = !ok && l.floor <= self.guard();
                ok
            };
        if bs * l.fa <= eps_abs {
            // A small transfer, but one a linear push would misplace: split the receiver.
            if bs * l.misfit_a > self.params.misfit * eps_abs && (r_ok || r_shadow) {
                return Decision::SplitRecv;
            }
            return if at_guard {
                Decision::KeepAtGuard
            } else {
                Decision::Keep
            };
        }
        let recv_first = area_factor(rn) >= area_factor(sn);
        let r_ok = r_ok || r_shadow;
        let s_ok = splittable(l.src);
        match (recv_first, r_ok, s_ok) {
            (true, true, _) | (false, true, false) => Decision::SplitRecv,
            (false, _, true) | (true, false, true) => Decision::SplitSrc,
            _ if at_guard => Decision::KeepAtGuard,
            _ => Decision::Keep,
        }
    }

    /// Refines every link against the current radiosities at absolute threshold `eps_abs`
    /// (W), breadth first, and computes the new links' form factors; returns the number of
    /// links created. Part of [`Solver::iterate`], public for benchmarks.
    pub fn refine_pass(&mut self, eps_abs: f32) -> usize {
        self.stats.eps_abs = eps_abs;
        let n = self.refine(eps_abs);
        self.finish_links();
        self.update_coverage();
        n
    }

    pub(super) fn refine(&mut self, eps_abs: f32) -> usize {
        let mut pending = std::mem::take(&mut self.links);
        let mut done: Vec<Link> = Vec::with_capacity(pending.len());
        let mut created = 0;
        let mut at_guard = 0;
        loop {
            let decisions: Vec<Decision> = pending
                .par_iter()
                .map(|l| self.decide(l, eps_abs))
                .collect();
            // Issue 29 (solver/budget.rs): stop before a round would pass the memory limit.
            let splits = decisions
                .iter()
                .filter(|d| {
                    matches!(
                        d,
                        Decision::SplitRecv | Decision::SplitSrc | Decision::SplitSelf
                    )
                })
                .count();
            if splits > 0 && !self.refinement_fits(&[&done, &pending], splits) {
                done.append(&mut pending);
                break;
            }
            // Subdivide serially, in link order, so that node ids are deterministic.
            let mut split = Vec::new();
            for (mut l, d) in pending.drain(..).zip(decisions) {
                match d {
                    Decision::Keep => done.push(l),
                    Decision::KeepAtGuard => {
                        at_guard += 1;
                        done.push(l);
                    }
                    Decision::Resample => {
                        l.finished = false;
                        done.push(l);
                    }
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
            if split.is_empty() {
                break;
            }
            pending = split
                .par_iter()
                .flat_map_iter(|(l, d)| self.children_links(l, *d))
                .collect();
            created += pending.len();
        }
        self.links = done;
        self.stats.guard_bound = at_guard;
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
            Decision::Keep | Decision::KeepAtGuard | Decision::Resample => {}
        }
        // A cluster end's contents were no blockers of its link (they were the end); once it
        // is split, its other children may hide the new ends from each other.
        let split = match d {
            Decision::SplitRecv => Some(l.recv),
            Decision::SplitSrc | Decision::SplitSelf => Some(l.src),
            Decision::Keep | Decision::KeepAtGuard | Decision::Resample => None,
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
        let floor = self.params.min_area;
        Some(Link::new(
            recv,
            src,
            fa,
            floor,
            scratch.as_slice().into(),
            policy,
        ))
    }

    /// Accurate form factors and visibility for links that lack them, and the local floors
    /// of the links a shadow crosses; sorts the links by receiver and rebuilds the offsets.
    /// Visibility rays are added in batches until their error is below the tolerance (see
    /// `vis_tolerance`).
    pub(super) fn finish_links(&mut self) {
        let (scene, h, p) = (self.scene, &self.h, self.params);
        let guard = self.guard();
        let b = &self.b;
        // The receivers' incident irradiance, before the links are borrowed mutably.
        let incident: Vec<f32> = self
            .links
            .iter()
            .map(|l| {
                if l.finished {
                    0.0
                } else {
                    self.incident(l.recv)
                }
            })
            .collect();
        let saved = self
            .links
            .iter()
            .filter(|l| !l.finished && l.blockers.is_empty())
            .count() as u64;
        self.stats.visibility_rays_saved += saved * p.visibility_rays as u64;
        let rays: u64 = self
            .links
            .par_iter_mut()
            .zip(incident)
            .filter(|(l, _)| !l.finished)
            .map_init(
                || (Vec::new(), Vec::new()),
                |scratch, (l, incident)| {
                    crate::sched::yield_point();
                    let [pr, ps] = l.policy;
                    let first = rays_per_point(p, p.visibility_rays);
                    let most = rays_per_point(p, p.visibility_max_rays);
                    let tol = vis_tolerance(&p, h, l, source_radiosity(b, l), incident);
                    let vis = (!l.blockers.is_empty()).then(|| {
                        LinkVisibility::new(
                            &l.blockers,
                            first,
                            Rng::new(p.seed, ((l.recv.0 as u64) << 32) | l.src.0 as u64),
                        )
                        .adaptive(most, tol)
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
                    l.vis_err = f.vis_err;
                    l.vis_fa = f.vis_fa;
                    l.vis_capped = f.vis_err * f.vis_err > tol * f.vis_fa;
                    l.floor = if f.vis_varies && !h.node(l.recv).is_cluster() {
                        local_floor(h, l, guard).min(p.min_area)
                    } else {
                        p.min_area
                    };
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
