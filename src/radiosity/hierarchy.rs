//! The radiosity hierarchy: clusters of whole objects at the top, (u, v) elements below.
//!
//! Storage is one arena of [`Node`]s addressed by [`NodeId`]. The static part (clusters and
//! one top element per object) is built once, top-down over the objects' bounds (Christensen
//! et al. 1997 style: objects are never split, clusters are); elements below an object's top
//! element are created on demand by regular subdivision of its (u, v) rectangle.
//!
//! Invariants (checked by [`Hierarchy::validate`]):
//! - a node's children are contiguous in the arena and were allocated after it, so every
//!   parent index is smaller than its children's: a forward pass over the arena is top-down,
//!   a backward pass bottom-up;
//! - a cluster's area is the sum of its children's, an element's children tile its (u, v)
//!   rectangle and their areas sum to its area (to f32 rounding);
//! - children's bounds lie inside their parent's;
//! - every node has an object range `[lo, hi)` over [`Hierarchy::object_order`]: a cluster's
//!   is the union of its children's, an element's is its object's single slot. Ranges answer
//!   "is this node part of that one?" in O(1), which the blocker lists need.
//!
//! Every surface has two sides (radcast's opaque lobes reflect on both), each with its own
//! radiosity. Clusters are isotropic (Sillion 1995): one radiosity, the area-weighted mean of
//! the sides of their contents that face outwards ([`cluster_sides`]).

use crate::geometry::{Aabb, Shape};
use crate::scene::{ObjectId, Scene};
use glam::{Vec2, Vec3};

/// Segments of the polylines that measure an element's extent along u and v.
const MID_LINE_SEGMENTS: u32 = 4;

/// Index of a node in the hierarchy's arena.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u32);

impl NodeId {
    /// The index as a `usize`.
    #[inline]
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// How an element's (u, v) rectangle is divided among its children.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Split {
    /// Not divided (a leaf), or a cluster.
    None,
    /// Two children, split at the middle of u.
    U,
    /// Two children, split at the middle of v.
    V,
    /// Four children: (u low, v low), (u high, v low), (u low, v high), (u high, v high).
    Both,
}

/// What a node is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    /// A box of objects.
    Cluster,
    /// The part of one object whose parameters lie in `rect = [u0, u1, v0, v1]`.
    Element {
        /// The object.
        object: ObjectId,
        /// The (u, v) rectangle.
        rect: [f32; 4],
    },
}

/// One node of the hierarchy.
#[derive(Clone, Debug)]
pub struct Node {
    /// Cluster or element.
    pub kind: Kind,
    /// Parent, `None` at the root.
    pub parent: Option<NodeId>,
    /// First child (children are contiguous); meaningless when `child_count == 0`.
    pub first_child: u32,
    /// Number of children.
    pub child_count: u32,
    /// How an element's rectangle is split (always [`Split::None`] for clusters).
    pub split: Split,
    /// Conservative bounds.
    pub bounds: Aabb,
    /// Geometric area of one side (for a cluster: the sum over its objects).
    pub area: f32,
    /// The area a cluster sees its contents with: the sum of its elements' areas times the
    /// number of sides that face outwards ([`cluster_sides`]); `4 k V` in Sillion's
    /// notation. Equal to `2 * area` for an element.
    pub cluster_area: f32,
    /// Object range `[lo, hi)` in [`Hierarchy::object_order`].
    pub range: (u32, u32),
    /// Depth below the root.
    pub depth: u16,
}

impl Node {
    /// True for clusters.
    #[inline]
    pub fn is_cluster(&self) -> bool {
        matches!(self.kind, Kind::Cluster)
    }

    /// The children.
    #[inline]
    pub fn children(&self) -> impl DoubleEndedIterator<Item = NodeId> + ExactSizeIterator + Clone {
        (self.first_child..self.first_child + self.child_count).map(NodeId)
    }

    /// True when the node has no children.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.child_count == 0
    }
}

/// Which sides of an object's surface a cluster sees from outside: both for open surfaces,
/// only the front for a sphere (its inside is closed off).
#[inline]
pub fn cluster_sides(shape: &Shape) -> [bool; 2] {
    match shape {
        Shape::Sphere(_) => [true, false],
        _ => [true, true],
    }
}

/// The plane of a planar object (quad, polygon, disc), computed once per object: blocker
/// lists and the oracle ask which side of it a box lies on, for every new link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit front normal.
    pub normal: Vec3,
    /// A point of the plane (the object's (u, v) centre).
    pub point: Vec3,
    /// Size of the object and of its position, for tolerances: `|point|_max + diagonal`.
    pub scale: f32,
}

impl Plane {
    /// Smallest and largest signed distance of a box's corners from the plane.
    pub fn range(&self, b: &Aabb) -> (f32, f32) {
        b.corners()
            .iter()
            .map(|&c| self.normal.dot(c - self.point))
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), d| {
                (lo.min(d), hi.max(d))
            })
    }
}

/// Largest number of objects a cluster holds directly before it is split.
const LEAF_CLUSTER_OBJECTS: usize = 4;

/// The hierarchy arena.
#[derive(Clone, Debug)]
pub struct Hierarchy {
    nodes: Vec<Node>,
    root: NodeId,
    /// Top element of every object, indexed by object id.
    object_node: Vec<NodeId>,
    /// Objects in cluster order: node ranges index this.
    object_order: Vec<ObjectId>,
    /// Plane of every planar object, indexed by object id.
    planes: Vec<Option<Plane>>,
}

impl Hierarchy {
    /// Builds the clusters over the scene's objects and one top element per object. A scene
    /// with one object has that object's element as its root.
    ///
    /// Returns `None` for a scene without objects.
    pub fn build(scene: &Scene) -> Option<Self> {
        if scene.objects.is_empty() {
            return None;
        }
        let mut h = Hierarchy {
            nodes: Vec::with_capacity(2 * scene.objects.len()),
            root: NodeId(0),
            object_node: vec![NodeId(u32::MAX); scene.objects.len()],
            object_order: (0..scene.objects.len() as u32).map(ObjectId).collect(),
            planes: scene
                .objects
                .iter()
                .map(|o| {
                    o.shape.is_planar().then(|| {
                        let sp = o.shape.at_uv(Vec2::splat(0.5));
                        Plane {
                            normal: sp.normal,
                            point: sp.point,
                            scale: sp.point.abs().max_element()
                                + o.shape.bounds().extent().length(),
                        }
                    })
                })
                .collect(),
        };
        let info: Vec<(Aabb, glam::Vec3)> = scene
            .objects
            .iter()
            .map(|o| {
                let b = o.shape.bounds();
                (b, b.center())
            })
            .collect();
        let n = scene.objects.len();
        h.nodes.push(placeholder(None, 0));
        h.fill(scene, &info, NodeId(0), 0, n, 0);
        h.finish_clusters(scene);
        Some(h)
    }

    /// Fills node `id` with the objects `object_order[lo..hi]`, splitting them into child
    /// clusters by the median of their centres along the longest axis of the centres' box.
    fn fill(
        &mut self,
        scene: &Scene,
        info: &[(Aabb, glam::Vec3)],
        id: NodeId,
        lo: usize,
        hi: usize,
        depth: u16,
    ) {
        if hi - lo == 1 {
            let obj = self.object_order[lo];
            let shape = &scene.objects[obj.0 as usize].shape;
            let area = shape.area();
            let parent = self.nodes[id.index()].parent;
            self.nodes[id.index()] = Node {
                kind: Kind::Element {
                    object: obj,
                    rect: [0.0, 1.0, 0.0, 1.0],
                },
                parent,
                first_child: 0,
                child_count: 0,
                split: Split::None,
                bounds: shape.bounds(),
                area,
                cluster_area: 2.0 * area,
                range: (lo as u32, hi as u32),
                depth,
            };
            self.object_node[obj.0 as usize] = id;
            return;
        }
        // Group the objects: directly as children when few, else two halves by the median.
        let groups: Vec<(usize, usize)> = if hi - lo <= LEAF_CLUSTER_OBJECTS {
            (lo..hi).map(|i| (i, i + 1)).collect()
        } else {
            let cb = Aabb::from_points(
                self.object_order[lo..hi]
                    .iter()
                    .map(|o| info[o.0 as usize].1),
            );
            let e = cb.extent();
            let axis = if e.x >= e.y && e.x >= e.z {
                0
            } else if e.y >= e.z {
                1
            } else {
                2
            };
            let mid = lo + (hi - lo) / 2;
            // Total order (ties broken by id) so that the build is deterministic.
            self.object_order[lo..hi].sort_unstable_by(|a, b| {
                let ca = info[a.0 as usize].1[axis];
                let cb = info[b.0 as usize].1[axis];
                ca.total_cmp(&cb).then(a.cmp(b))
            });
            vec![(lo, mid), (mid, hi)]
        };
        let first = self.nodes.len() as u32;
        for _ in &groups {
            self.nodes.push(placeholder(Some(id), depth + 1));
        }
        {
            let node = &mut self.nodes[id.index()];
            node.kind = Kind::Cluster;
            node.first_child = first;
            node.child_count = groups.len() as u32;
            node.range = (lo as u32, hi as u32);
            node.depth = depth;
        }
        for (k, &(a, b)) in groups.iter().enumerate() {
            self.fill(scene, info, NodeId(first + k as u32), a, b, depth + 1);
        }
    }

    /// Computes clusters' bounds and areas bottom-up (children come after parents).
    fn finish_clusters(&mut self, scene: &Scene) {
        for i in (0..self.nodes.len()).rev() {
            if !self.nodes[i].is_cluster() {
                continue;
            }
            let (mut bounds, mut area, mut carea) = (Aabb::EMPTY, 0.0f64, 0.0f64);
            for c in self.nodes[i].children() {
                let child = &self.nodes[c.index()];
                bounds = bounds.union(child.bounds);
                area += child.area as f64;
                carea += match child.kind {
                    Kind::Cluster => child.cluster_area as f64,
                    Kind::Element { object, .. } => {
                        let sides = cluster_sides(&scene.objects[object.0 as usize].shape);
                        child.area as f64 * sides.iter().filter(|&&s| s).count() as f64
                    }
                };
            }
            let node = &mut self.nodes[i];
            node.bounds = bounds;
            node.area = area as f32;
            node.cluster_area = carea as f32;
        }
    }

    /// The root.
    #[inline]
    pub fn root(&self) -> NodeId {
        self.root
    }

    /// A node.
    #[inline]
    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.index()]
    }

    /// All nodes, in arena order (parents before children).
    #[inline]
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Number of nodes.
    #[inline]
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Never true: a hierarchy has at least its root.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The top element of an object.
    #[inline]
    pub fn object_node(&self, obj: ObjectId) -> NodeId {
        self.object_node[obj.0 as usize]
    }

    /// The plane of an object, `None` unless it is planar.
    #[inline]
    pub fn plane(&self, obj: ObjectId) -> Option<&Plane> {
        self.planes[obj.0 as usize].as_ref()
    }

    /// Objects in cluster order.
    #[inline]
    pub fn object_order(&self) -> &[ObjectId] {
        &self.object_order
    }

    /// The object of an element, `None` for a cluster.
    #[inline]
    pub fn object_of(&self, id: NodeId) -> Option<ObjectId> {
        match self.nodes[id.index()].kind {
            Kind::Element { object, .. } => Some(object),
            Kind::Cluster => None,
        }
    }

    /// True when `inner` lies within `outer` (same node, a descendant, or an element of an
    /// object inside a cluster), by object ranges.
    #[inline]
    pub fn is_within(&self, inner: NodeId, outer: NodeId) -> bool {
        let (a, b) = (
            self.nodes[inner.index()].range,
            self.nodes[outer.index()].range,
        );
        b.0 <= a.0 && a.1 <= b.1
    }

    /// How an element would be split: along the direction whose world length is more than
    /// twice the other's, else both ways (keeps elements near square).
    pub fn split_for(shape: &Shape, rect: [f32; 4]) -> Split {
        let [u0, u1, v0, v1] = rect;
        let (um, vm) = (0.5 * (u0 + u1), 0.5 * (v0 + v1));
        // Lengths along the mid-lines, as polylines: a chord would call a sphere's full turn
        // in u (its ends meet) zero long, and split it into thin rings forever.
        let p = |u: f32, v: f32| shape.at_uv(Vec2::new(u, v)).point;
        let length = |f: &dyn Fn(f32) -> Vec3| {
            (0..MID_LINE_SEGMENTS)
                .map(|i| {
                    let t = |k: u32| k as f32 / MID_LINE_SEGMENTS as f32;
                    (f(t(i + 1)) - f(t(i))).length()
                })
                .sum::<f32>()
        };
        let lu = length(&|t| p(u0 + (u1 - u0) * t, vm));
        let lv = length(&|t| p(um, v0 + (v1 - v0) * t));
        if lu > 2.0 * lv {
            Split::U
        } else if lv > 2.0 * lu {
            Split::V
        } else {
            Split::Both
        }
    }

    /// The rectangles of an element's children for a split.
    pub fn child_rects(rect: [f32; 4], split: Split) -> Vec<[f32; 4]> {
        let [u0, u1, v0, v1] = rect;
        let (um, vm) = (0.5 * (u0 + u1), 0.5 * (v0 + v1));
        match split {
            Split::None => Vec::new(),
            Split::U => vec![[u0, um, v0, v1], [um, u1, v0, v1]],
            Split::V => vec![[u0, u1, v0, vm], [u0, u1, vm, v1]],
            Split::Both => vec![
                [u0, um, v0, vm],
                [um, u1, v0, vm],
                [u0, um, vm, v1],
                [um, u1, vm, v1],
            ],
        }
    }

    /// True when element `id` may be subdivided without any child falling below `min_area`
    /// (and without exhausting f32 resolution in (u, v)).
    pub fn can_subdivide(&self, scene: &Scene, id: NodeId, min_area: f32) -> bool {
        self.child_area(scene, id) >= min_area
    }

    /// The area of the smallest child node `id` would have once subdivided: infinite when
    /// it has children already (a cluster's, or an element split before), 0 when it cannot
    /// be split (a childless cluster, or f32 resolution in (u, v) exhausted).
    pub fn child_area(&self, scene: &Scene, id: NodeId) -> f32 {
        let node = &self.nodes[id.index()];
        if node.child_count > 0 {
            return f32::INFINITY;
        }
        match node.kind {
            Kind::Cluster => 0.0,
            Kind::Element { object, rect } => {
                let shape = &scene.objects[object.0 as usize].shape;
                let split = Self::split_for(shape, rect);
                let rects = Self::child_rects(rect, split);
                if rects.is_empty() {
                    return 0.0;
                }
                rects
                    .iter()
                    .map(|r| {
                        if r[1] > r[0] && r[3] > r[2] {
                            shape.area_of_uv_rect(r[0], r[1], r[2], r[3])
                        } else {
                            0.0
                        }
                    })
                    .fold(f32::INFINITY, f32::min)
            }
        }
    }

    /// Gives element `id` its children (if it has none yet) and returns them. Clusters
    /// already have theirs. The caller checks [`Hierarchy::can_subdivide`] first.
    pub fn subdivide(&mut self, scene: &Scene, id: NodeId) -> std::ops::Range<u32> {
        let node = self.nodes[id.index()].clone();
        if node.child_count > 0 {
            return node.first_child..node.first_child + node.child_count;
        }
        let Kind::Element { object, rect } = node.kind else {
            return 0..0;
        };
        let shape = &scene.objects[object.0 as usize].shape;
        let split = Self::split_for(shape, rect);
        let rects = Self::child_rects(rect, split);
        let first = self.nodes.len() as u32;
        for r in &rects {
            let area = shape.area_of_uv_rect(r[0], r[1], r[2], r[3]);
            self.nodes.push(Node {
                kind: Kind::Element { object, rect: *r },
                parent: Some(id),
                first_child: 0,
                child_count: 0,
                split: Split::None,
                bounds: shape.bounds_of_uv_rect(r[0], r[1], r[2], r[3]),
                area,
                cluster_area: 2.0 * area,
                range: node.range,
                depth: node.depth + 1,
            });
        }
        let n = &mut self.nodes[id.index()];
        n.first_child = first;
        n.child_count = rects.len() as u32;
        n.split = split;
        first..first + rects.len() as u32
    }

    /// The leaf element of object `obj` holding parameters `uv`.
    pub fn leaf_at(&self, obj: ObjectId, uv: Vec2) -> NodeId {
        let mut id = self.object_node(obj);
        while let Some(c) = self.child_at(id, uv) {
            id = c;
        }
        id
    }

    /// The child of element `id` whose rectangle holds parameters `uv`, or `None` for a
    /// leaf or a cluster.
    pub fn child_at(&self, id: NodeId, uv: Vec2) -> Option<NodeId> {
        let node = &self.nodes[id.index()];
        if node.is_leaf() {
            return None;
        }
        let Kind::Element { rect, .. } = node.kind else {
            return None;
        };
        Self::child_index(rect, node.split, uv).map(|k| NodeId(node.first_child + k as u32))
    }

    /// Which of [`Hierarchy::child_rects`]`(rect, split)` holds parameters `uv` (`None` for
    /// [`Split::None`]).
    pub fn child_index(rect: [f32; 4], split: Split, uv: Vec2) -> Option<usize> {
        let (um, vm) = (0.5 * (rect[0] + rect[1]), 0.5 * (rect[2] + rect[3]));
        match split {
            Split::U => Some((uv.x >= um) as usize),
            Split::V => Some((uv.y >= vm) as usize),
            Split::Both => Some((uv.x >= um) as usize + 2 * (uv.y >= vm) as usize),
            Split::None => None,
        }
    }

    /// The leaves of the subtree under `id` (for a cluster: the leaf elements of its objects).
    pub fn leaves_under(&self, id: NodeId) -> Vec<NodeId> {
        let mut out = Vec::new();
        let mut stack = vec![id];
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n.index()];
            if node.is_leaf() {
                out.push(n);
            } else {
                stack.extend(node.children());
            }
        }
        out
    }

    /// Checks every invariant in the module doc; returns the first violation.
    pub fn validate(&self, scene: &Scene) -> Result<(), String> {
        let tol = |a: f64| 1e-4 * a.abs() + 1e-30;
        if self.object_node.len() != scene.objects.len() {
            return Err("object table size differs from the scene's".into());
        }
        for (i, node) in self.nodes.iter().enumerate() {
            let id = NodeId(i as u32);
            if let Some(p) = node.parent {
                if p.0 >= id.0 {
                    return Err(format!("node {i}: parent {} not before it", p.0));
                }
                let parent = &self.nodes[p.index()];
                if !(parent.first_child..parent.first_child + parent.child_count).contains(&id.0) {
                    return Err(format!("node {i}: not among its parent's children"));
                }
                let (pb, b) = (parent.bounds, node.bounds);
                let slack = 1e-5 * pb.max_abs().max(1e-30);
                if (b.min - pb.min).min_element() < -slack
                    || (pb.max - b.max).min_element() < -slack
                {
                    return Err(format!("node {i}: bounds outside its parent's"));
                }
                if !self.is_within(id, p) {
                    return Err(format!("node {i}: object range outside its parent's"));
                }
            } else if id != self.root {
                return Err(format!("node {i}: no parent but not the root"));
            }
            if !(node.area.is_finite() && node.area > 0.0) {
                return Err(format!("node {i}: area {} not positive", node.area));
            }
            if node.child_count == 0 {
                if node.is_cluster() {
                    return Err(format!("cluster {i} has no children"));
                }
                continue;
            }
            if node.first_child <= id.0
                || node.first_child as usize + node.child_count as usize > self.nodes.len()
            {
                return Err(format!("node {i}: children out of order or out of range"));
            }
            let sum: f64 = node
                .children()
                .map(|c| self.nodes[c.index()].area as f64)
                .sum();
            if (sum - node.area as f64).abs() > tol(node.area as f64) {
                return Err(format!(
                    "node {i}: children's areas sum to {sum}, not {}",
                    node.area
                ));
            }
            match node.kind {
                Kind::Cluster => {
                    let lo = node.children().map(|c| self.nodes[c.index()].range.0).min();
                    let hi = node.children().map(|c| self.nodes[c.index()].range.1).max();
                    if (lo, hi) != (Some(node.range.0), Some(node.range.1)) {
                        return Err(format!("cluster {i}: range is not its children's union"));
                    }
                }
                Kind::Element { object, rect } => {
                    let rects = Self::child_rects(rect, node.split);
                    if rects.len() != node.child_count as usize {
                        return Err(format!("element {i}: child count differs from its split"));
                    }
                    for (c, r) in node.children().zip(rects) {
                        match self.nodes[c.index()].kind {
                            Kind::Element {
                                object: o,
                                rect: cr,
                            } if o == object && cr == r => {}
                            _ => {
                                return Err(format!("element {i}: child {} does not tile it", c.0))
                            }
                        }
                    }
                }
            }
        }
        for (o, &id) in self.object_node.iter().enumerate() {
            match self.nodes.get(id.index()).map(|n| n.kind) {
                Some(Kind::Element { object, rect })
                    if object.0 as usize == o && rect == [0.0, 1.0, 0.0, 1.0] => {}
                _ => return Err(format!("object {o}: top element missing or wrong")),
            }
        }
        Ok(())
    }
}

fn placeholder(parent: Option<NodeId>, depth: u16) -> Node {
    Node {
        kind: Kind::Cluster,
        parent,
        first_child: 0,
        child_count: 0,
        split: Split::None,
        bounds: Aabb::EMPTY,
        area: 0.0,
        cluster_area: 0.0,
        range: (0, 0),
        depth,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::fixtures;

    #[test]
    fn build_and_subdivide_keep_the_invariants() {
        let scene = fixtures::furnace_box(1.0, 0.5, true);
        let mut h = Hierarchy::build(&scene).expect("objects");
        h.validate(&scene).expect("valid after build");
        // Subdivide every element three levels down.
        for _ in 0..3 {
            let leaves: Vec<NodeId> = (0..h.len() as u32)
                .map(NodeId)
                .filter(|&id| !h.node(id).is_cluster() && h.node(id).is_leaf())
                .collect();
            for id in leaves {
                if h.can_subdivide(&scene, id, 0.0) {
                    h.subdivide(&scene, id);
                }
            }
        }
        h.validate(&scene).expect("valid after subdivision");
        // Every object's (u, v) lands in a leaf whose rectangle holds it.
        for o in 0..scene.objects.len() as u32 {
            let uv = Vec2::new(0.3, 0.8);
            let leaf = h.leaf_at(ObjectId(o), uv);
            let Kind::Element { object, rect } = h.node(leaf).kind else {
                panic!("leaf_at returned a cluster");
            };
            assert_eq!(object, ObjectId(o));
            assert!(rect[0] <= uv.x && uv.x <= rect[1] && rect[2] <= uv.y && uv.y <= rect[3]);
        }
    }

    #[test]
    fn a_full_turn_in_u_is_measured_round_the_surface() {
        // A chord from u = 0 to u = 1 is zero on a closed turn: the split then went v-only
        // forever, leaving full-turn rings that average a sphere's lit and dark sides.
        let sphere = Shape::Sphere(crate::geometry::Sphere::new(Vec3::ZERO, 1.0).unwrap());
        let mut rect = [0.0, 1.0, 0.0, 1.0];
        let mut splits = Vec::new();
        for _ in 0..6 {
            let split = Hierarchy::split_for(&sphere, rect);
            splits.push(split);
            // Follow the child next to the equator, where the (u, v) map is nearly isometric.
            rect = Hierarchy::child_rects(rect, split)
                .into_iter()
                .find(|r| r[0] <= 0.1 && 0.1 < r[1] && r[2] <= 0.49 && 0.49 < r[3])
                .unwrap();
        }
        assert!(
            splits.iter().any(|s| matches!(s, Split::U | Split::Both)),
            "{splits:?}"
        );
        let [u0, u1, v0, v1] = rect;
        let (lu, lv) = (
            (u1 - u0) * 2.0 * std::f32::consts::PI,
            (v1 - v0) * std::f32::consts::PI,
        );
        assert!(lu < 8.0 * lv, "elements stay near square: {rect:?}");
    }

    #[test]
    fn validate_catches_a_broken_area() {
        let scene = fixtures::furnace_box(1.0, 0.5, true);
        let mut h = Hierarchy::build(&scene).expect("objects");
        let leaf = h.object_node(ObjectId(0));
        h.subdivide(&scene, leaf);
        let c = NodeId(h.node(leaf).first_child);
        h.nodes[c.index()].area *= 1.5;
        assert!(h.validate(&scene).is_err());
    }
}
