//! Immutable radiosity snapshots, and the slot that hands the latest one to readers.
//!
//! A [`Snapshot`] is a compact copy of every object's element tree with each leaf's
//! radiance per side: all a display thread needs to colour a diffuse point, and nothing of
//! the solver's links or clusters. It is shared as `Arc<Snapshot>`; the solver publishes a
//! new one into a [`SnapshotSlot`] (latest wins) without waiting for readers, and readers
//! take the latest without waiting for the solver. It also holds the display grids
//! ([`Reconstruction`]) that smooth those leaves for the final render.

use super::hierarchy::{Hierarchy, Kind, NodeId, Split};
use super::reconstruct::Reconstruction;
use crate::scene::{ObjectId, Scene};
use crate::Rgb;
use glam::Vec2;
use serde::{Deserialize, Serialize};
use std::f32::consts::PI;
use std::sync::{Arc, Mutex};

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct SnapNode {
    split: Split,
    first: u32,
    radiance: [Rgb; 2],
}

/// The reflected light without the emitters' direct part, for renderers that compute the
/// direct light themselves: per snapshot node and side (radiance, no emission) and its
/// display grids.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Indirect {
    radiance: Vec<[Rgb; 2]>,
    recon: Reconstruction,
}

/// The solution at one moment: leaf radiances per object, side and (u, v).
// Serde: a saved solution (`crate::solution`) holds one; a loaded one passes
// `Snapshot::check` before any lookup walks it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Snapshot {
    epoch: u64,
    /// Index of every object's top node in `nodes`.
    roots: Vec<u32>,
    nodes: Vec<SnapNode>,
    recon: Reconstruction,
    /// Present when the renderers are to sample the emitters' direct light
    /// ([`crate::radiosity::DirectLight`]).
    indirect: Option<Indirect>,
}

impl Snapshot {
    /// Copies the element trees of `h` (over `scene`) with radiosities `b` (per node and
    /// side), and builds the display grids with `passes` extra smoothing passes. With
    /// `reflected` (per node and side: the reflected radiosity without the emitters' direct
    /// light), the snapshot also carries that part for renderers that sample the emitters.
    pub fn from_solution(
        epoch: u64,
        scene: &Scene,
        h: &Hierarchy,
        b: &[[Rgb; 2]],
        reflected: Option<&[[Rgb; 2]]>,
        passes: u32,
    ) -> Self {
        let objects = scene.objects.len();
        let mut nodes = Vec::with_capacity(h.len());
        let mut order = Vec::with_capacity(h.len());
        let mut roots = Vec::with_capacity(objects);
        for o in 0..objects as u32 {
            let top = h.object_node(ObjectId(o));
            roots.push(nodes.len() as u32);
            // Breadth first so that siblings stay contiguous.
            let mut queue = std::collections::VecDeque::from([top]);
            nodes.push(snap(h, b, top));
            order.push(top);
            let mut next_slot = 0usize;
            while let Some(id) = queue.pop_front() {
                crate::sched::yield_point();
                let slot = roots[o as usize] as usize + next_slot;
                next_slot += 1;
                let node = h.node(id);
                if node.child_count > 0 && matches!(node.kind, Kind::Element { .. }) {
                    nodes[slot].first = nodes.len() as u32;
                    for c in node.children() {
                        nodes.push(snap(h, b, c));
                        order.push(c);
                        queue.push_back(c);
                    }
                }
            }
        }
        let mut snap = Snapshot {
            epoch,
            roots,
            nodes,
            recon: Reconstruction::default(),
            indirect: None,
        };
        let values = (0..snap.nodes.len())
            .map(|i| snap.node_radiance(i))
            .collect();
        snap.recon = Reconstruction::build(scene, &snap, values, passes);
        if let Some(r) = reflected {
            let radiance: Vec<[Rgb; 2]> = order
                .iter()
                .map(|id| r[id.index()].map(|c| c / PI))
                .collect();
            let recon = Reconstruction::build(scene, &snap, radiance.clone(), passes);
            snap.indirect = Some(Indirect { radiance, recon });
        }
        snap
    }

    /// True when the renderers are to compute the emitters' direct light themselves: then
    /// [`Snapshot::smooth_indirect`] holds the rest of the reflected light.
    pub fn direct_at_render(&self) -> bool {
        self.indirect.is_some()
    }

    /// The reconstructed reflected radiance leaving side `side` of object `obj` at `uv`
    /// without emission and, when [`Snapshot::direct_at_render`], without the emitters'
    /// direct light. Zero when the snapshot does not carry that part.
    pub fn smooth_indirect(&self, obj: ObjectId, side: usize, uv: Vec2) -> Rgb {
        match (&self.indirect, self.leaf_at(obj, uv)) {
            (Some(ind), Some((i, r))) => ind.recon.at(i, r, side, uv),
            _ => Rgb::ZERO,
        }
    }

    /// The reconstructed (smooth) radiance leaving side `side` of object `obj` at `uv`:
    /// bilinear over the leaf holding `uv`, between its corners' values.
    pub fn smooth_radiance(&self, obj: ObjectId, side: usize, uv: Vec2) -> Rgb {
        match self.leaf_at(obj, uv) {
            Some((i, r)) => self.recon.at(i, r, side, uv),
            None => Rgb::ZERO,
        }
    }

    /// The display grids.
    pub fn reconstruction(&self) -> &Reconstruction {
        &self.recon
    }

    /// How many times the finest leaf of object `obj` was split in u and in v: its display
    /// grid has `2^u x 2^v` cells at most.
    pub fn finest_levels(&self, obj: ObjectId) -> (u32, u32) {
        let Some(&root) = self.roots.get(obj.0 as usize) else {
            return (0, 0);
        };
        let (mut lu, mut lv) = (0u32, 0u32);
        let mut stack = vec![(root as usize, 0u32, 0u32)];
        while let Some((i, du, dv)) = stack.pop() {
            let n = &self.nodes[i];
            let (cu, cv, k) = match n.split {
                Split::None => {
                    lu = lu.max(du);
                    lv = lv.max(dv);
                    continue;
                }
                Split::U => (1, 0, 2),
                Split::V => (0, 1, 2),
                Split::Both => (1, 1, 4),
            };
            for c in 0..k {
                stack.push((n.first as usize + c, du + cu, dv + cv));
            }
        }
        (lu, lv)
    }

    /// Checks the invariants every lookup relies on, for a snapshot read from a file: each
    /// object's root and each child range lie inside the node array, children come after
    /// their parent (so every descent ends), and the display grids have one entry a node.
    /// The error is a sentence naming the first fault.
    pub fn check(&self) -> Result<(), String> {
        let n = self.nodes.len();
        if let Some((o, r)) = self
            .roots
            .iter()
            .enumerate()
            .find(|(_, &r)| r as usize >= n)
        {
            return Err(format!("object {o}'s root {r} is past the {n} nodes"));
        }
        for (i, node) in self.nodes.iter().enumerate() {
            let k = match node.split {
                Split::None => continue,
                Split::U | Split::V => 2,
                Split::Both => 4,
            };
            let first = node.first as usize;
            if first <= i || first + k > n {
                return Err(format!(
                    "node {i}'s children {first}..{} are not after it inside the {n} nodes",
                    first + k
                ));
            }
        }
        if self.recon.len() != n {
            return Err(format!(
                "the display grids hold {} nodes, the snapshot {n}",
                self.recon.len()
            ));
        }
        if let Some(ind) = &self.indirect {
            if ind.radiance.len() != n || ind.recon.len() != n {
                return Err(format!(
                    "the indirect part holds {} nodes and {} grids, the snapshot {n}",
                    ind.radiance.len(),
                    ind.recon.len()
                ));
            }
        }
        Ok(())
    }

    /// The epoch: 1 for the solver's first snapshot, increasing by one per snapshot.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// Number of objects.
    pub fn objects(&self) -> usize {
        self.roots.len()
    }

    /// Leaf elements stored.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when no object is stored.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Radiance leaving side `side` (0 front, 1 back) of object `obj` at `uv`: the constant
    /// value of the leaf element holding `uv` (radiosity / pi). Zero for an unknown object.
    pub fn radiance(&self, obj: ObjectId, side: usize, uv: Vec2) -> Rgb {
        self.leaf_at(obj, uv)
            .map_or(Rgb::ZERO, |(i, _)| self.nodes[i].radiance[side & 1])
    }

    /// The leaf of object `obj` holding `uv`: its index and (u, v) rectangle
    /// `[u0, u1, v0, v1]`.
    pub(super) fn leaf_at(&self, obj: ObjectId, uv: Vec2) -> Option<(usize, [f32; 4])> {
        let &root = self.roots.get(obj.0 as usize)?;
        let mut i = root as usize;
        let [mut u0, mut u1, mut v0, mut v1] = [0.0f32, 1.0, 0.0, 1.0];
        loop {
            let n = &self.nodes[i];
            let (um, vm) = (0.5 * (u0 + u1), 0.5 * (v0 + v1));
            let (hi_u, hi_v) = (uv.x >= um, uv.y >= vm);
            let k = match n.split {
                Split::None => return Some((i, [u0, u1, v0, v1])),
                Split::U => hi_u as u32,
                Split::V => hi_v as u32,
                Split::Both => hi_u as u32 + 2 * hi_v as u32,
            };
            if matches!(n.split, Split::U | Split::Both) {
                (u0, u1) = if hi_u { (um, u1) } else { (u0, um) };
            }
            if matches!(n.split, Split::V | Split::Both) {
                (v0, v1) = if hi_v { (vm, v1) } else { (v0, vm) };
            }
            i = (n.first + k) as usize;
        }
    }

    /// Every leaf of object `obj`: index and (u, v) rectangle.
    pub(super) fn leaves(&self, obj: ObjectId) -> Vec<(usize, [f32; 4])> {
        let mut out = Vec::new();
        let Some(&root) = self.roots.get(obj.0 as usize) else {
            return out;
        };
        let mut stack = vec![(root as usize, [0.0f32, 1.0, 0.0, 1.0])];
        while let Some((i, r)) = stack.pop() {
            let n = &self.nodes[i];
            let (um, vm) = (0.5 * (r[0] + r[1]), 0.5 * (r[2] + r[3]));
            let kids: Vec<[f32; 4]> = match n.split {
                Split::None => {
                    out.push((i, r));
                    continue;
                }
                Split::U => vec![[r[0], um, r[2], r[3]], [um, r[1], r[2], r[3]]],
                Split::V => vec![[r[0], r[1], r[2], vm], [r[0], r[1], vm, r[3]]],
                Split::Both => vec![
                    [r[0], um, r[2], vm],
                    [um, r[1], r[2], vm],
                    [r[0], um, vm, r[3]],
                    [um, r[1], vm, r[3]],
                ],
            };
            for (k, kr) in kids.into_iter().enumerate() {
                stack.push((n.first as usize + k, kr));
            }
        }
        out
    }

    /// The flat radiance of node `i` (a leaf index from [`Snapshot::leaf_at`]).
    pub(super) fn node_radiance(&self, i: usize) -> [Rgb; 2] {
        self.nodes[i].radiance
    }

    /// Nodes stored (the size of per-node arrays).
    pub(super) fn node_count(&self) -> usize {
        self.nodes.len()
    }
}

fn snap(h: &Hierarchy, b: &[[Rgb; 2]], id: NodeId) -> SnapNode {
    let node = h.node(id);
    let bb = b[id.index()];
    SnapNode {
        split: if node.child_count > 0 {
            node.split
        } else {
            Split::None
        },
        first: 0,
        radiance: [bb[0] / PI, bb[1] / PI],
    }
}

/// Hands the latest snapshot from the solver thread to any number of readers. Publishing
/// replaces the previous snapshot (readers holding it keep their `Arc`); neither side ever
/// waits for the other beyond swapping one pointer.
#[derive(Debug, Default)]
pub struct SnapshotSlot {
    latest: Mutex<Option<Arc<Snapshot>>>,
}

impl SnapshotSlot {
    /// An empty slot.
    pub fn new() -> Self {
        Self::default()
    }

    /// Makes `s` the latest snapshot.
    pub fn publish(&self, s: Arc<Snapshot>) {
        // A poisoned lock only means a reader panicked while holding the pointer; the
        // Option inside is always whole, so carry on with it.
        let mut g = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        *g = Some(s);
    }

    /// The latest snapshot, if any has been published.
    pub fn latest(&self) -> Option<Arc<Snapshot>> {
        let g = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        g.clone()
    }
}
