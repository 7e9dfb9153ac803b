//! Links and their blocker lists.
//!
//! A [`Link`] carries light from its source to its receiver. Its blocker list holds the
//! hierarchy nodes (objects, or clusters lying wholly inside the link's shaft) that may hide
//! one end from the other; an empty list means the ends see each other fully, and no ray is
//! ever cast for the link. A child link's list is computed from its parent's only (Haines &
//! Wallace shaft culling, with the list passed down and pruned), so the cost of visibility
//! falls as links are refined.

use super::hierarchy::{Hierarchy, Kind, NodeId};
use super::shaft::{Overlap, Shaft};
use super::transfer::EndPolicy;
use crate::geometry::Aabb;
use crate::scene::ObjectId;
use glam::Vec3;

/// What the hierarchy relation between the two ends is, for the statistics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkKind {
    /// Both ends clusters.
    ClusterCluster,
    /// One end a cluster, the other a surface element.
    ClusterSurface,
    /// Both ends surface elements.
    SurfaceSurface,
}

/// One link `recv <- src`.
#[derive(Clone, Debug)]
pub struct Link {
    /// Receiver (gathers).
    pub recv: NodeId,
    /// Source.
    pub src: NodeId,
    /// The oracle's estimate of `F_RS * A_R`.
    pub fa: f32,
    /// Form factor matrix `[receiver side][source side]`, visibility included; valid once
    /// `finished`.
    pub ff: [[f32; 2]; 2],
    /// Slope of the total form factor over the receiver's normalised (u, v), visibility
    /// included: gathering keeps it so that push-pull hands each child its own share.
    pub grad: [f32; 2],
    /// The receiver area times the largest departure of the point form factor from its
    /// linear fit, visibility included: the second refinement criterion (see the solver).
    pub misfit_a: f32,
    /// Kernel-weighted mean direction from receiver to source (length at most 1): a cluster
    /// receiver spreads the link's irradiance over its contents by their orientation, a
    /// cluster source emits towards `-dir` (see the solver).
    pub dir: Vec3,
    /// Visible fraction (1 for a fully visible link).
    pub visibility: f32,
    /// Standard error of the visible `F A` its visibility rays left (0 without blockers);
    /// refinement casts more where the source's radiosity makes it matter.
    pub vis_err: f32,
    /// The unoccluded `F A` its visibility tolerance was measured against.
    pub vis_fa: f32,
    /// The visibility rays stopped at their most rays a point: more would not be cast.
    pub vis_capped: bool,
    /// Smallest area the receiver may be split to for this link: the preset's minimum area,
    /// or below it, where a blocker's shadow crosses the receiver, a floor set by the
    /// blockers' sizes and distances (see the solver's refinement).
    pub floor: f32,
    /// Nodes that may block the link; empty: fully visible.
    pub blockers: Box<[NodeId]>,
    /// Side policies of the receiver and the source for this link.
    pub policy: [EndPolicy; 2],
    /// True once the accurate form factor (and visibility) has been computed.
    pub finished: bool,
}

impl Link {
    /// A new, unfinished link from `src` to `recv` with estimated transfer `fa`, its
    /// blockers and end policies, and the preset's area floor: no form factor, visibility 1
    /// until [`Link::finished`] is set by the solver's pass that computes them.
    pub fn new(
        recv: NodeId,
        src: NodeId,
        fa: f32,
        floor: f32,
        blockers: Box<[NodeId]>,
        policy: [EndPolicy; 2],
    ) -> Self {
        Link {
            recv,
            src,
            fa,
            ff: [[0.0; 2]; 2],
            grad: [0.0; 2],
            misfit_a: 0.0,
            dir: Vec3::ZERO,
            visibility: 1.0,
            vis_err: 0.0,
            vis_fa: 0.0,
            vis_capped: false,
            floor,
            blockers,
            policy,
            finished: false,
        }
    }

    /// The kind of link, by its ends.
    pub fn kind(&self, h: &Hierarchy) -> LinkKind {
        match (
            h.node(self.recv).is_cluster(),
            h.node(self.src).is_cluster(),
        ) {
            (true, true) => LinkKind::ClusterCluster,
            (false, false) => LinkKind::SurfaceSurface,
            _ => LinkKind::ClusterSurface,
        }
    }
}

/// Collects the blockers of the link `recv <- src` from the candidate list `candidates` (its
/// parent link's blockers, or nodes known to hold every possible blocker), into `out`.
///
/// A candidate is dropped when it is part of an end (except an end's own curved object,
/// kept when the end's policy says it can hide part of itself), opened into its children
/// when it holds an end or straddles the shaft, and kept when it lies wholly in the shaft or
/// is an object that overlaps it. Candidates must be disjoint subtrees (a blocker list
/// always is), so the result is too.
pub fn collect_blockers(
    h: &Hierarchy,
    shaft: &Shaft,
    recv: NodeId,
    src: NodeId,
    policy: [EndPolicy; 2],
    candidates: &[NodeId],
    out: &mut Vec<NodeId>,
) {
    out.clear();
    let ends = [recv, src];
    let mut stack: Vec<NodeId> = candidates.iter().rev().copied().collect();
    while let Some(x) = stack.pop() {
        let mut decided = None;
        for (k, &e) in ends.iter().enumerate() {
            match h.node(e).kind {
                Kind::Element { object, .. } => {
                    if x == h.object_node(object) {
                        decided = Some(policy[k].self_blocker);
                        break;
                    }
                }
                Kind::Cluster => {
                    if h.is_within(x, e) {
                        decided = Some(false);
                        break;
                    }
                }
            }
        }
        if let Some(keep) = decided {
            if keep {
                out.push(x);
            }
            continue;
        }
        let node = h.node(x);
        let holds_end = ends.iter().any(|&e| h.is_within(e, x));
        if holds_end {
            stack.extend(node.children().rev());
            continue;
        }
        if let Kind::Element { object, .. } = node.kind {
            if separates_nothing(h, object, &h.node(recv).bounds, &h.node(src).bounds) {
                continue;
            }
        }
        match shaft.classify(&node.bounds) {
            Overlap::Outside => {}
            Overlap::Inside => out.push(x),
            Overlap::Partial => {
                if node.is_cluster() {
                    stack.extend(node.children().rev());
                } else {
                    out.push(x);
                }
            }
        }
    }
}

/// True when object `obj` is planar and both boxes lie in one closed half-space of its plane:
/// a segment between them cannot cross the plane, so the object hides nothing (the walls of
/// a room never block light between other parts of the room).
fn separates_nothing(h: &Hierarchy, obj: ObjectId, a: &Aabb, b: &Aabb) -> bool {
    let Some(plane) = h.plane(obj) else {
        return false;
    };
    let tol = 1e-5 * plane.scale;
    let (la, ha) = plane.range(a);
    let (lb, hb) = plane.range(b);
    la.min(lb) >= -tol || ha.max(hb) <= tol
}
