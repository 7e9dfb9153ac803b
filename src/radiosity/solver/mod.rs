//! The HRC solver: refinement, gathering, particles and their placement, push-pull,
//! multigridding; its settings are in `params`, its statistics in `stats`.
//!
//! One [`Solver`] owns a hierarchy, its links and the radiometric state of every node
//! (radiosity and irradiance per side). An iteration refines the links against the current
//! radiosities (BFA oracle), computes the accurate form factor and visibility of every new
//! link, gathers irradiance over all links (Jacobi: from the previous radiosities), lets the
//! links to non-diffuse receivers carry particles ([`super::particles`]) and places their
//! stored power in the hierarchy by the spread-factor rule (eq. 1, with the departures listed
//! in ARCHITECTURE.md), and push-pulls: a leaf's irradiance is the links' part plus the
//! particles' part `sum(phi) / A`, constant over the element it was placed at. Quantities
//! are per unit area of one side: radiosity `B` (W/m^2 leaving), irradiance `I` (W/m^2
//! arriving); leaves have `B = E + rho_d * I`.
//!
//! Beyond the textbook (each measured on the furnace box, see ARCHITECTURE.md): irradiance is
//! pushed as a linear function over each element (`Linear`); clusters receive and emit
//! by direction, not isotropically (`Directional`, the exitance slope `b1`); cluster links
//! are refined while too close for Sillion's approximations, and partly blocked ones down to
//! the misfit threshold; links whose linear push would misplace light (misfit, including at
//! a curved receiver's edges) split their receiver; visibility is resolved per
//! receiver point and side (see [`transfer::form_factor`]); a leaf's coverage above
//! `1 + COVERAGE_SLACK` is scaled back to 1.
//!
//! Invariants: every per-node array has one entry per hierarchy node; after an iteration
//! the links are sorted by receiver and `offsets` indexes them; a link is `finished` (its
//! form factor and visibility computed) before any gather reads it; node indices are
//! assigned in link order, serially, so results do not depend on the thread count.
//!
//! The solver knows nothing of pixels: what leaves it is a [`Snapshot`]. Its long loops
//! (and those of the particles, snapshots and reconstruction) call
//! [`crate::background::yield_point`], which yields the core now and then when the solver
//! runs behind an interactive display, and does nothing otherwise.

mod params;
mod stats;

pub use params::{Quality, SolverParams};
pub use stats::{Energy, LinkCounts, PhaseTimes, SolveStats};

use super::hierarchy::{cluster_sides, Hierarchy, Kind, NodeId, Split};
use super::links::{collect_blockers, Link};
use super::particles::{concentrated, EmitCtx, Particles, Placed, UNPLACED};
use super::shaft::Shaft;
use super::snapshot::Snapshot;
use super::transfer::{self, area_factor, end_policy, LinkVisibility};
use crate::sampling::Rng;
use crate::scene::{ObjectId, Scene};
use crate::{luminance, Rgb};
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;
use std::time::Instant;

/// Irradiance over an element as a linear function of its normalised (u, v) (each in
/// `[-1/2, 1/2]`): mean and slopes, per side. Pushing it down hands every child the part of
/// the function over its own rectangle, so that light gathered at a coarse level still lands
/// where it belongs (a constant push misplaces it near corners and shadow edges, by several
/// percent in a furnace). Clusters use the mean of side 0 only.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Linear {
    mean: [Rgb; 2],
    du: [Rgb; 2],
    dv: [Rgb; 2],
}

impl Linear {
    const ZERO: Linear = Linear {
        mean: [Rgb::ZERO; 2],
        du: [Rgb::ZERO; 2],
        dv: [Rgb::ZERO; 2],
    };

    fn add(&mut self, o: &Linear) {
        for s in 0..2 {
            self.mean[s] += o.mean[s];
            self.du[s] += o.du[s];
            self.dv[s] += o.dv[s];
        }
    }

    /// The part over child `k` of a split (see `Hierarchy::child_rects` for the order).
    fn restrict(&self, split: Split, k: u32) -> Linear {
        let (cu, su, cv, sv) = match split {
            Split::U => (if k == 1 { 0.25 } else { -0.25 }, 0.5, 0.0, 1.0),
            Split::V => (0.0, 1.0, if k == 1 { 0.25 } else { -0.25 }, 0.5),
            Split::Both => (
                if k & 1 == 1 { 0.25 } else { -0.25 },
                0.5,
                if k & 2 == 2 { 0.25 } else { -0.25 },
                0.5,
            ),
            Split::None => (0.0, 1.0, 0.0, 1.0),
        };
        let mut out = Linear::ZERO;
        for s in 0..2 {
            out.mean[s] = self.mean[s] + self.du[s] * cu + self.dv[s] * cv;
            out.du[s] = self.du[s] * su;
            out.dv[s] = self.dv[s] * sv;
        }
        out
    }
}

/// Irradiance a cluster receives, as a function of a surface normal `n` inside it:
/// `max(0, a + b . n)`, the first-order (linear in direction) model of the light arriving from
/// every link of the cluster. A source seen in direction `w` with normal irradiance `E` gives
/// `a = E/4`, `b = E/2 w`: averaged over all orientations a surface receives `E/4`, Sillion's
/// isotropic factor, but the side facing the source gets more than the side facing away.
/// Without it, a sphere inside a cluster gets the same light on its lit and its dark side.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Directional {
    a: Rgb,
    b: [Rgb; 3],
}

impl Directional {
    const ZERO: Directional = Directional {
        a: Rgb::ZERO,
        b: [Rgb::ZERO; 3],
    };

    fn add(&mut self, o: &Directional) {
        self.a += o.a;
        for k in 0..3 {
            self.b[k] += o.b[k];
        }
    }

    /// Irradiance on a surface with unit normal `n`.
    fn at(&self, n: Vec3) -> Rgb {
        (self.a + dot3(&self.b, n)).max(Rgb::ZERO)
    }
}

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

/// Coverage above 1 tolerated as noise before a leaf side is scaled back (see
/// `Solver::update_coverage`).
const COVERAGE_SLACK: f32 = 0.1;

/// True when two boxes intersect or touch.
#[inline]
fn boxes_overlap(a: &crate::geometry::Aabb, b: &crate::geometry::Aabb) -> bool {
    a.min.cmple(b.max).all() && b.min.cmple(a.max).all()
}

/// The radiosity a link's source sends over it, per source side: a cluster emits towards
/// the receiver, along `-dir` on average (see [`Directional`]).
#[inline]
fn source_of(h: &Hierarchy, b: &[[Rgb; 2]], b1: &[[Rgb; 3]], l: &Link) -> [Rgb; 2] {
    let s = l.src.index();
    if h.node(l.src).is_cluster() {
        [(b[s][0] - dot3(&b1[s], l.dir)).max(Rgb::ZERO), Rgb::ZERO]
    } else {
        b[s]
    }
}

/// `v . d` for a vector of colours.
#[inline]
fn dot3(v: &[Rgb; 3], d: Vec3) -> Rgb {
    v[0] * d.x + v[1] * d.y + v[2] * d.z
}

/// The spread-factor rule's threshold (eq. 1).
const ZETA: f32 = 0.5;

/// Placement pushes particles down only while they carry the power of this many particles
/// and count as at least this many (Kish's effective number, so that a few heavy particles
/// count as few): fewer make an element's irradiance mostly noise.
const PLACEMENT_PARTICLES: f32 = 32.0;

/// Placement may subdivide elements down to the minimum area divided by this, four levels
/// of splitting below refinement's finest: caustics are sharper than the diffuse light
/// refinement resolves, and the particle count, not the area, should stop the descent. On
/// `ring.toml` at phi_ct 5e-8 the caustic's relMSE was 0.14 at 16, 0.06 at 64, 0.04 at 256.
const PLACEMENT_AREA_DIVISOR: f32 = 256.0;

/// What refinement decided for a link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Decision {
    Keep,
    SplitRecv,
    SplitSrc,
    SplitSelf,
}

/// The hierarchical radiosity solver of one scene.
pub struct Solver<'a> {
    scene: &'a Scene,
    h: Hierarchy,
    params: SolverParams,
    links: Vec<Link>,
    /// Links of node `n` are `links[offsets[n]..offsets[n + 1]]` (sorted by receiver).
    offsets: Vec<u32>,
    b: Vec<[Rgb; 2]>,
    /// Total irradiance (gathered here plus pushed from above), linear over the element.
    irr: Vec<Linear>,
    /// Irradiance gathered over the node's own links, linear over the element.
    gathered: Vec<Linear>,
    /// Cluster irradiance by orientation: gathered at a cluster, and the total handed down
    /// to everything inside it.
    dir_gathered: Vec<Directional>,
    dir_irr: Vec<Directional>,
    /// Each leaf's total irradiance per side after push-pull.
    leaf_irr: Vec<[Rgb; 2]>,
    /// Per node: `sum A (B_front - B_back) n` over its leaves (sides as clusters see them),
    /// and for clusters the directional part of their exitance, `B(w) = B0 + b1 . w`.
    moment: Vec<[Rgb; 3]>,
    b1: Vec<[Rgb; 3]>,
    /// Normal of every element at its centre (zero for clusters).
    normal: Vec<Vec3>,
    /// Per node: may refinement split it (children exist, or would stay above the minimum
    /// area).
    splittable: Vec<bool>,
    /// Per leaf side: `1 / coverage` where the coverage exceeds 1, else 1.
    cover_scale: Vec<[f32; 2]>,
    /// Per object: emitted radiosity per side, diffuse reflectance, sides seen by clusters.
    emission: Vec<[Rgb; 2]>,
    rho: Vec<Rgb>,
    csides: Vec<[bool; 2]>,
    /// Particle state; `None` when no object is non-diffuse.
    particles: Option<Particles>,
    /// Particle irradiance placed at each node (constant over it), per side.
    part_irr: Vec<[Rgb; 2]>,
    /// Each leaf's particle irradiance (its own plus its ancestors'), per side.
    part_leaf: Vec<[Rgb; 2]>,
    /// Per node: the last full placement deposited particles there.
    deposit_mark: Vec<bool>,
    /// Placement's output, `(link, deposit, node)` (kept to reuse its allocation).
    placed: Vec<(u32, u32, NodeId)>,
    total_power: f32,
    stats: SolveStats,
    epoch: u64,
    /// The multigrid level [`Solver::step`] is at (`None` before the first step).
    level: Option<u32>,
    /// True once [`Solver::step`] has converged or hit the cap.
    finished: bool,
}

impl<'a> Solver<'a> {
    /// A solver over `scene`, with the root self-link and radiosities equal to emission.
    /// Returns `None` for a scene without objects.
    pub fn new(scene: &'a Scene, params: SolverParams) -> Option<Self> {
        let t0 = Instant::now();
        let h = Hierarchy::build(scene)?;
        let emission: Vec<[Rgb; 2]> = scene
            .objects
            .iter()
            .map(|o| {
                let m = &scene.materials[o.material.0 as usize];
                let e = m.emission * PI;
                [e, if m.two_sided_emission { e } else { Rgb::ZERO }]
            })
            .collect();
        let rho = scene
            .objects
            .iter()
            .map(|o| scene.materials[o.material.0 as usize].diffuse)
            .collect();
        let csides = scene
            .objects
            .iter()
            .map(|o| cluster_sides(&o.shape))
            .collect();
        let total_power: f64 = scene
            .objects
            .iter()
            .zip(&emission)
            .map(|(o, e)| (luminance(e[0]) + luminance(e[1])) as f64 * o.shape.area() as f64)
            .sum();
        let root = h.root();
        let root_link = Link {
            recv: root,
            src: root,
            fa: area_factor(h.node(root)),
            ff: [[0.0; 2]; 2],
            grad: [0.0; 2],
            misfit_a: 0.0,
            dir: Vec3::ZERO,
            visibility: 1.0,
            blockers: vec![root].into_boxed_slice(),
            policy: {
                let p = end_policy(scene, &h, root, root);
                [p, p]
            },
            finished: false,
        };
        let n = h.len();
        let particles = Particles::new(scene, &h);
        let mut s = Solver {
            scene,
            params,
            links: Vec::new(),
            offsets: Vec::new(),
            b: vec![[Rgb::ZERO; 2]; n],
            irr: vec![Linear::ZERO; n],
            gathered: vec![Linear::ZERO; n],
            dir_gathered: vec![Directional::ZERO; n],
            dir_irr: vec![Directional::ZERO; n],
            leaf_irr: vec![[Rgb::ZERO; 2]; n],
            moment: vec![[Rgb::ZERO; 3]; n],
            b1: vec![[Rgb::ZERO; 3]; n],
            normal: Vec::new(),
            splittable: Vec::new(),
            cover_scale: vec![[1.0; 2]; n],
            emission,
            rho,
            csides,
            particles,
            part_irr: vec![[Rgb::ZERO; 2]; n],
            part_leaf: vec![[Rgb::ZERO; 2]; n],
            deposit_mark: Vec::new(),
            placed: Vec::new(),
            total_power: total_power as f32,
            stats: SolveStats {
                objects: scene.objects.len(),
                ..Default::default()
            },
            epoch: 0,
            level: None,
            finished: false,
            h,
        };
        s.extend_node_caches();
        // A lone planar object cannot see itself: no self-link at all.
        if s.can_see_itself(root) {
            s.links.push(root_link);
        }
        s.push_pull();
        s.stats.time.build = t0.elapsed().as_secs_f64();
        Some(s)
    }

    /// The hierarchy.
    pub fn hierarchy(&self) -> &Hierarchy {
        &self.h
    }

    /// The current links (sorted by receiver after an iteration).
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// The settings.
    pub fn params(&self) -> &SolverParams {
        &self.params
    }

    /// Radiosity of a node per side (a cluster's isotropic value in side 0).
    pub fn radiosity(&self, id: NodeId) -> [Rgb; 2] {
        self.b[id.index()]
    }

    /// Total irradiance of a node per side after the last push-pull.
    pub fn irradiance(&self, id: NodeId) -> [Rgb; 2] {
        self.leaf_irr[id.index()]
    }

    fn centre_normal(&self, id: NodeId) -> Vec3 {
        match self.h.node(id).kind {
            Kind::Cluster => Vec3::ZERO,
            Kind::Element { object, rect } => {
                let shape = &self.scene.objects[object.0 as usize].shape;
                let uv = glam::Vec2::new(0.5 * (rect[0] + rect[1]), 0.5 * (rect[2] + rect[3]));
                shape.at_uv(uv).normal
            }
        }
    }

    /// Total emitted power (luminance, W).
    pub fn total_power(&self) -> f32 {
        self.total_power
    }

    /// Statistics so far.
    pub fn stats(&self) -> &SolveStats {
        &self.stats
    }

    /// Snapshots published so far.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// Solves to convergence with multigridding, calling `on_iteration` after every
    /// iteration (e.g. to publish a snapshot). Returns the statistics.
    pub fn solve(&mut self, mut on_iteration: impl FnMut(&Self)) -> &SolveStats {
        loop {
            let finished = self.step();
            on_iteration(self);
            if finished {
                break;
            }
        }
        &self.stats
    }

    /// One iteration of [`Solver::solve`]'s schedule (multigridding: each level until it
    /// settles, then the next finer); returns true once the solution has converged or hit
    /// the iteration cap, when the statistics are final. Further calls do nothing. For
    /// callers that interleave other work (a streamer publishing a snapshot per iteration).
    pub fn step(&mut self) -> bool {
        if self.finished {
            return true;
        }
        let t0 = Instant::now();
        let level = *self.level.get_or_insert(self.params.multigrid_levels);
        let eps = self.params.eps * 4f32.powi(level as i32);
        let (change, new_links) = self.iterate(eps);
        let done = level == 0 && new_links == 0 && change < self.params.tolerance;
        // Move to the next level once this one has settled.
        if level > 0 && new_links == 0 && change < self.params.tolerance * 4f32.powi(level as i32) {
            self.level = Some(level - 1);
        }
        self.stats.time.total += t0.elapsed().as_secs_f64();
        if done || self.stats.iterations >= self.params.max_iterations {
            self.stats.converged = done;
            self.stats.time.total += self.stats.time.build;
            self.finished = true;
            self.finish_stats();
        }
        self.finished
    }

    /// One iteration at relative threshold `eps`: refine, form factors, gather, push-pull.
    /// Returns the relative change of the leaf radiosities and the number of links created.
    pub fn iterate(&mut self, eps: f32) -> (f32, usize) {
        let eps_abs = eps * self.total_power;
        self.stats.eps_abs = eps_abs;
        let t = Instant::now();
        let created = self.refine(eps_abs);
        self.stats.time.refine += t.elapsed().as_secs_f64();
        let t = Instant::now();
        self.finish_links();
        if created > 0 || self.cover_scale.len() != self.h.len() {
            self.update_coverage();
        }
        self.stats.time.form_factors += t.elapsed().as_secs_f64();
        let t = Instant::now();
        self.gather();
        self.stats.time.gather += t.elapsed().as_secs_f64();
        // Particles only at the finest multigrid level: coarser links are replaced within a
        // few iterations and their particles with them (on `ring.toml` shooting at every
        // level cost 2.5 times the time for the same error).
        if self.particles.is_some() && eps <= self.params.eps {
            let t = Instant::now();
            self.particle_pass();
            self.stats.time.particles += t.elapsed().as_secs_f64();
        }
        let t = Instant::now();
        let before: Vec<[Rgb; 2]> = self.b.clone();
        self.push_pull();
        let change = self.relative_change(&before);
        self.stats.time.push_pull += t.elapsed().as_secs_f64();
        self.stats.iterations += 1;
        self.stats.last_change = change;
        (change, created)
    }

    fn relative_change(&self, before: &[[Rgb; 2]]) -> f32 {
        let (mut dmax, mut bmax) = (0.0f32, 0.0f32);
        for (i, node) in self.h.nodes().iter().enumerate() {
            if node.is_cluster() || !node.is_leaf() {
                continue;
            }
            for (b, b0) in self.b[i].iter().zip(&before[i]) {
                dmax = dmax.max((*b - *b0).abs().max_element());
                bmax = bmax.max(b.max_element());
            }
        }
        if bmax > 0.0 {
            dmax / bmax
        } else {
            0.0
        }
    }

    /// True when a node can transfer light to itself: clusters, and curved elements.
    fn can_see_itself(&self, id: NodeId) -> bool {
        match self.h.node(id).kind {
            Kind::Cluster => true,
            Kind::Element { object, .. } => {
                !self.scene.objects[object.0 as usize].shape.is_planar()
            }
        }
    }

    /// The largest radiosity the link's source sends over it (sides its policy allows).
    fn source_radiosity(&self, l: &Link) -> f32 {
        let b = self.b[l.src.index()];
        let sides = l.policy[1].sides;
        let f = |s: usize| if sides[s] { b[s].max_element() } else { 0.0 };
        f(0).max(f(1))
    }

    fn decide(&self, l: &Link, eps_abs: f32) -> Decision {
        crate::background::yield_point();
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

    fn refine(&mut self, eps_abs: f32) -> usize {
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

    /// Gives a node children (elements are subdivided lazily), inheriting its radiosity.
    fn subdivide(&mut self, id: NodeId) {
        crate::background::yield_point();
        self.h.subdivide(self.scene, id);
        let n = self.h.len();
        let b = self.b[id.index()];
        self.b.resize(n, b);
        self.irr.resize(n, Linear::ZERO);
        self.gathered.resize(n, Linear::ZERO);
        self.dir_gathered.resize(n, Directional::ZERO);
        self.dir_irr.resize(n, Directional::ZERO);
        self.leaf_irr.resize(n, [Rgb::ZERO; 2]);
        self.moment.resize(n, [Rgb::ZERO; 3]);
        self.b1.resize(n, [Rgb::ZERO; 3]);
        self.part_irr.resize(n, [Rgb::ZERO; 2]);
        self.part_leaf.resize(n, [Rgb::ZERO; 2]);
        if self.particles.is_some() || !self.deposit_mark.is_empty() {
            self.deposit_mark.resize(n, false);
        }
        self.extend_node_caches();
    }

    /// Fills the per-node values derived from geometry (normal, whether it may be split) for
    /// nodes created since the last call. Refinement asks "may this end be split?" for every
    /// link in every pass; the answer never changes for a node.
    fn extend_node_caches(&mut self) {
        for i in self.normal.len()..self.h.len() {
            let id = NodeId(i as u32);
            let nn = self.centre_normal(id);
            self.normal.push(nn);
            let split = self.h.can_subdivide(self.scene, id, self.params.min_area);
            self.splittable.push(split);
        }
    }

    fn children_links(&self, l: &Link, d: Decision) -> Vec<Link> {
        crate::background::yield_point();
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
    fn finish_links(&mut self) {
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
                    crate::background::yield_point();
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

    /// Gathers irradiance over every link from the current radiosities. Part of
    /// [`Solver::iterate`], public for benchmarks.
    pub fn gather(&mut self) {
        let (lin, dir) = self.gather_from(&self.b, &self.b1);
        self.gathered = lin;
        self.dir_gathered = dir;
    }

    /// Irradiance gathered at every node from radiosities `b` (and cluster exitance slopes
    /// `b1`).
    fn gather_from(&self, b: &[[Rgb; 2]], b1: &[[Rgb; 3]]) -> (Vec<Linear>, Vec<Directional>) {
        let (links, offsets, h) = (&self.links, &self.offsets, &self.h);
        (0..self.h.len())
            .into_par_iter()
            .map(|n| {
                crate::background::yield_point();
                let mut acc = Linear::ZERO;
                let mut dacc = Directional::ZERO;
                let recv_cluster = h.nodes()[n].is_cluster();
                for l in &links[offsets[n] as usize..offsets[n + 1] as usize] {
                    let bs = source_of(h, b, b1, l);
                    if recv_cluster {
                        let m = bs[0] * l.ff[0][0] + bs[1] * l.ff[0][1];
                        dacc.a += m;
                        for k in 0..3 {
                            dacc.b[k] += m * (2.0 * l.dir[k]);
                        }
                        continue;
                    }
                    let total: f32 = l.ff.iter().flatten().sum();
                    for rs in 0..2 {
                        let m = bs[0] * l.ff[rs][0] + bs[1] * l.ff[rs][1];
                        acc.mean[rs] += m;
                        if total > 0.0 {
                            // The slope belongs to the total; each side takes its share.
                            acc.du[rs] += m * (l.grad[0] / total);
                            acc.dv[rs] += m * (l.grad[1] / total);
                        }
                    }
                }
                (acc, dacc)
            })
            .unzip()
    }

    /// The push: every node's total irradiance (its own plus its ancestors', restricted to
    /// it) from the gathered parts, and each leaf's total per side, before the coverage
    /// scale.
    fn push_down(
        &self,
        gathered: &[Linear],
        dir_gathered: &[Directional],
        irr: &mut [Linear],
        dir_irr: &mut [Directional],
        leaf: &mut [[Rgb; 2]],
    ) {
        for i in 0..self.h.len() {
            crate::background::yield_point();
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
    fn update_coverage(&mut self) {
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
        for i in (0..n).rev() {
            let node = &self.h.nodes()[i];
            let (b, m) = match node.kind {
                Kind::Element { object, .. } if node.is_leaf() => {
                    let (e, rho) = (
                        self.emission[object.0 as usize],
                        self.rho[object.0 as usize],
                    );
                    let irr = self.leaf_irr[i];
                    let b = [e[0] + rho * irr[0], e[1] + rho * irr[1]];
                    let cs = self.csides[object.0 as usize];
                    let net =
                        if cs[0] { b[0] } else { Rgb::ZERO } - if cs[1] { b[1] } else { Rgb::ZERO };
                    let an = self.normal[i] * node.area;
                    (b, [net * an.x, net * an.y, net * an.z])
                }
                Kind::Element { .. } => {
                    let mut acc = [Rgb::ZERO; 2];
                    let mut m = [Rgb::ZERO; 3];
                    for c in node.children() {
                        let (a, bc) = (self.h.node(c).area, self.b[c.index()]);
                        acc[0] += bc[0] * a;
                        acc[1] += bc[1] * a;
                        for (mk, ck) in m.iter_mut().zip(&self.moment[c.index()]) {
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
                        let bc = self.b[c.index()];
                        acc += match child.kind {
                            Kind::Cluster => bc[0] * child.cluster_area,
                            Kind::Element { object, .. } => {
                                let cs = self.csides[object.0 as usize];
                                (if cs[0] { bc[0] } else { Rgb::ZERO }
                                    + if cs[1] { bc[1] } else { Rgb::ZERO })
                                    * child.area
                            }
                        };
                        for (mk, ck) in m.iter_mut().zip(&self.moment[c.index()]) {
                            *mk += *ck;
                        }
                    }
                    // First-order exitance by direction (see `Directional`): each surface
                    // sends A (B_f - B_b) n / 2 more towards its front than on average.
                    let ca = node.cluster_area;
                    self.b1[i] = m.map(|v| v * (2.0 / ca));
                    ([acc / ca, Rgb::ZERO], m)
                }
            };
            self.b[i] = b;
            self.moment[i] = m;
        }
    }

    /// One particle iteration: every link to a non-diffuse receiver shoots what it lacks
    /// (see [`super::particles`]), the stored power is evaluated at the current radiosities
    /// and placed in the hierarchy by the spread-factor rule.
    fn particle_pass(&mut self) {
        let Some(mut parts) = self.particles.take() else {
            return;
        };
        let flux: Vec<f32> = self
            .links
            .par_iter()
            .map(|l| self.link_flux(&parts, l))
            .collect();
        let t_shoot = Instant::now();
        let phi_ct = (self.params.phi_ct * self.total_power).max(f32::MIN_POSITIVE);
        let ctx = EmitCtx {
            scene: self.scene,
            h: &self.h,
            seed: self.params.seed,
        };
        parts.emit(
            &ctx,
            &self.links,
            &flux,
            phi_ct,
            self.params.particle_passes.max(1),
        );
        parts.stats.time_shoot += t_shoot.elapsed().as_secs_f64();
        let t_place = Instant::now();
        let buckets = parts.evaluate(&self.links, &self.b, self.scene.objects.len());
        // Placement's power threshold (eq. 1's eps): what PLACEMENT_PARTICLES particles carry
        // once every link holds its passes.
        let eps_place = PLACEMENT_PARTICLES * phi_ct / self.params.particle_passes.max(1) as f32;
        let full = parts.needs_full_placement();
        if full {
            parts.stats.full_placements += 1;
        }
        let before = self.h.len();
        self.part_irr = vec![[Rgb::ZERO; 2]; before];
        self.placed.clear();
        if full {
            self.deposit_mark = vec![false; before];
            for (o, mut list) in buckets.into_iter().enumerate() {
                if !list.is_empty() {
                    let top = self.h.object_node(ObjectId(o as u32));
                    self.place(top, &mut list, eps_place);
                }
            }
        } else {
            self.deposit_mark.resize(before, false);
            for (o, p) in buckets
                .iter()
                .enumerate()
                .flat_map(|(o, list)| list.iter().map(move |p| (o, p)))
            {
                crate::background::yield_point();
                let id = if p.node != UNPLACED {
                    NodeId(p.node)
                } else {
                    // New: down the elements to where the last placement deposited.
                    let mut id = self.h.object_node(ObjectId(o as u32));
                    while !self.deposit_mark[id.index()] {
                        match self.h.child_at(id, p.uv) {
                            Some(c) => id = c,
                            None => break,
                        }
                    }
                    self.placed.push((p.link, p.deposit, id));
                    id
                };
                self.part_irr[id.index()][p.side as usize] += p.power / self.h.node(id).area;
            }
        }
        let mut placed = std::mem::take(&mut self.placed);
        placed.sort_unstable();
        parts.set_nodes(&self.links, &placed);
        self.placed = placed;
        self.particles = Some(parts);
        let created = self.h.len() - before;
        if created > 0 {
            // The new elements hold no links.
            let last = self.offsets.last().copied().unwrap_or(0);
            self.offsets.resize(self.h.len() + 1, last);
            self.update_coverage();
        }
        if let Some(p) = self.particles.as_mut() {
            p.stats.elements_created += created;
            p.stats.time_place += t_place.elapsed().as_secs_f64();
        }
    }

    /// A link's flux onto its receiver's non-diffuse surfaces by the gather (luminance W): the
    /// irradiance its form factors give, times the non-diffuse area. 0 for other receivers.
    fn link_flux(&self, parts: &Particles, l: &Link) -> f32 {
        crate::background::yield_point();
        let area = parts.nd_area(&self.h, l.recv);
        if area <= 0.0 {
            return 0.0;
        }
        let bs = source_of(&self.h, &self.b, &self.b1, l);
        let rs = if self.h.node(l.recv).is_cluster() {
            1
        } else {
            2
        };
        let m: Rgb = (0..rs)
            .map(|r| bs[0] * l.ff[r][0] + bs[1] * l.ff[r][1])
            .sum();
        luminance(m) * area
    }

    /// Places particles stored on the object of element `id` (at or below it): pushes them
    /// to the children while the spread-factor rule says they are concentrated and they
    /// carry at least `eps` (W), subdividing where needed; else deposits them here.
    fn place(&mut self, id: NodeId, parts: &mut [Placed], eps: f32) {
        let node = self.h.node(id);
        let area = node.area;
        let (mut total, mut sq) = (0.0f64, 0.0f64);
        for p in parts.iter() {
            let l = luminance(p.power) as f64;
            total += l;
            sq += l * l;
        }
        // Kish's effective number of particles: a few heavy particles count as few.
        let n_eff = if sq > 0.0 { total * total / sq } else { 0.0 };
        let min_area = self.params.min_area / PLACEMENT_AREA_DIVISOR;
        let push = total >= eps as f64
            && n_eff >= PLACEMENT_PARTICLES as f64
            && (node.child_count > 0 || self.h.can_subdivide(self.scene, id, min_area))
            && (concentrated(parts, area, ZETA)
                || (self.params.uneven_split && self.uneven(id, parts)));
        if !push {
            let acc = &mut self.part_irr[id.index()];
            for p in parts.iter() {
                acc[p.side as usize] += p.power / area;
                self.placed.push((p.link, p.deposit, id));
            }
            self.deposit_mark[id.index()] = true;
            return;
        }
        if self.h.node(id).is_leaf() {
            self.subdivide(id);
        }
        // Group the particles by child (a counting sort: at most 4 children).
        let node = self.h.node(id);
        let (first, count) = (node.first_child, node.child_count as usize);
        let key = |p: &Placed| {
            self.h
                .child_at(id, p.uv)
                .map_or(0, |c| (c.0 - first) as usize)
                .min(count - 1)
        };
        let mut starts = [0usize; 5];
        for p in parts.iter() {
            starts[key(p) + 1] += 1;
        }
        for k in 0..4 {
            starts[k + 1] += starts[k];
        }
        let mut sorted = parts.to_vec();
        let mut next = starts;
        for p in parts.iter() {
            // In the costliest of the loops over the particles (a descent to the child).
            crate::background::yield_point();
            let k = key(p);
            sorted[next[k]] = *p;
            next[k] += 1;
        }
        parts.copy_from_slice(&sorted);
        drop(sorted);
        for k in 0..count {
            let group = &mut parts[starts[k]..starts[k + 1]];
            if !group.is_empty() {
                self.place(NodeId(first + k as u32), group, eps);
            }
        }
    }

    /// True when the particles on element `id` land on its (existing or prospective)
    /// children unevenly beyond noise: a uniform deposit here would misplace more power,
    /// `sum |Phi_c - a_c Phi|` over children of area fraction `a_c`, than three times what
    /// the particles' own scatter explains. The spread-factor rule alone keeps a caustic
    /// at the level of whatever wider light shares its element (a ring's caustic on a table
    /// that the ring's outside also lights).
    fn uneven(&self, id: NodeId, parts: &[Placed]) -> bool {
        let node = self.h.node(id);
        let Kind::Element { object, rect } = node.kind else {
            return false;
        };
        let shape = &self.scene.objects[object.0 as usize].shape;
        let split = if node.child_count > 0 {
            node.split
        } else {
            Hierarchy::split_for(shape, rect)
        };
        let rects = Hierarchy::child_rects(rect, split);
        if rects.len() < 2 {
            return false;
        }
        let areas: Vec<f64> = rects
            .iter()
            .map(|r| shape.area_of_uv_rect(r[0], r[1], r[2], r[3]) as f64)
            .collect();
        let whole: f64 = areas.iter().sum();
        let mut power = [0.0f64; 4];
        let (mut total, mut sq) = (0.0f64, 0.0f64);
        for p in parts {
            let l = luminance(p.power) as f64;
            if let Some(k) = Hierarchy::child_index(rect, split, p.uv) {
                power[k] += l;
            }
            total += l;
            sq += l * l;
        }
        let (mut misplaced, mut noise) = (0.0f64, 0.0f64);
        for (k, a) in areas.iter().enumerate() {
            let f = a / whole;
            misplaced += (power[k] - f * total).abs();
            noise += (f * (1.0 - f)).sqrt();
        }
        misplaced > 3.0 * noise * sq.sqrt()
    }

    /// Hands the placed particle irradiance down to the leaves (constant over the element
    /// it was placed at) and adds it to their totals, after the coverage scale: coverage is a
    /// property of the links.
    fn push_particles(&mut self, leaf: &mut [[Rgb; 2]]) {
        let n = self.h.len();
        self.part_irr.resize(n, [Rgb::ZERO; 2]);
        self.part_leaf.resize(n, [Rgb::ZERO; 2]);
        for (i, (node, total)) in self.h.nodes().iter().zip(leaf.iter_mut()).enumerate() {
            let base = match node.parent {
                Some(p) if !self.h.node(p).is_cluster() => self.part_leaf[p.index()],
                _ => [Rgb::ZERO; 2],
            };
            let own = self.part_irr[i];
            let t = [base[0] + own[0], base[1] + own[1]];
            self.part_leaf[i] = t;
            if node.is_leaf() && !node.is_cluster() {
                total[0] += t[0];
                total[1] += t[1];
            }
        }
    }

    /// The particle irradiance of a node per side after the last push-pull (its own plus its
    /// ancestors'; a leaf's total irradiance includes it).
    pub fn particle_irradiance(&self, id: NodeId) -> [Rgb; 2] {
        self.part_leaf
            .get(id.index())
            .copied()
            .unwrap_or([Rgb::ZERO; 2])
    }

    /// An immutable copy of the current solution for display threads; bumps the epoch.
    pub fn snapshot(&mut self) -> Snapshot {
        self.epoch += 1;
        Snapshot::from_solution(
            self.epoch,
            self.scene,
            &self.h,
            &self.b,
            self.params.smoothing,
        )
    }

    /// Area-weighted mean irradiance of an object's leaves, per side.
    pub fn mean_irradiance(&self, obj: ObjectId) -> [Rgb; 2] {
        let top = self.h.object_node(obj);
        let mut acc = [Rgb::ZERO; 2];
        for l in self.h.leaves_under(top) {
            let a = self.h.node(l).area;
            acc[0] += self.leaf_irr[l.index()][0] * a;
            acc[1] += self.leaf_irr[l.index()][1] * a;
        }
        let a = self.h.node(top).area;
        [acc[0] / a, acc[1] / a]
    }

    /// The leaf radiosity of object `obj` at `uv`, per side.
    pub fn leaf_radiosity(&self, obj: ObjectId, uv: glam::Vec2) -> [Rgb; 2] {
        self.b[self.h.leaf_at(obj, uv).index()]
    }
}
