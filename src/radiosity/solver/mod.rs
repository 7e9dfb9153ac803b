//! The HRC solver: the [`Solver`] and the iteration that sequences its phases.
//!
//! One [`Solver`] owns a hierarchy, its links and the radiometric state of every node
//! (radiosity and irradiance per side). An iteration refines the links against the current
//! radiosities (BFA oracle), computes the accurate form factor and visibility of every new
//! link, gathers irradiance over all links (Jacobi: from the previous radiosities), lets the
//! links to non-diffuse receivers carry particles ([`crate::radiosity::particles`]) and places
//! their stored power in the hierarchy by the spread-factor rule (eq. 1, with the departures
//! listed in ARCHITECTURE.md), and push-pulls: a leaf's irradiance is the links' part plus the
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
//! receiver point and side (see [`crate::radiosity::transfer::form_factor`]); a leaf's
//! coverage above `1 + COVERAGE_SLACK` is scaled back to 1.
//!
//! One file per phase, each an `impl Solver` block over the fields below:
//!
//! - `params`: [`SolverParams`], the [`Quality`] presets and the ladder between them;
//! - `refine`: the BFA oracle and the other split criteria, new links and their blocker
//!   lists, the new links' accurate form factors and visibility;
//! - `irradiance`: the two shapes irradiance takes, `Linear` over an element and
//!   `Directional` in a cluster;
//! - `gather`: irradiance over every link from the current radiosities;
//! - `pushpull`: the push (irradiance down to the leaves, the coverage scale), the pull
//!   (radiosities and moments up);
//! - `placement`: the particle pass, placement of the stored power by the spread-factor rule,
//!   its push to the leaves;
//! - `stats`: [`SolveStats`] and its parts, the energy bookkeeping.
//!
//! This file keeps the state, its construction, the accessors, the multigrid schedule
//! ([`Solver::solve`], [`Solver::step`], [`Solver::iterate`]) and node subdivision, the one
//! place the per-node arrays grow. The snapshot a display reads is built in
//! [`crate::radiosity::snapshot`]; [`Solver::snapshot`] only hands it the solution.
//!
//! Invariants: every per-node array has one entry per hierarchy node (nodes are created only
//! by `Solver::subdivide`, which grows them all); after an iteration the links are sorted
//! by receiver and `offsets` indexes them; a link is `finished` (its form factor and
//! visibility computed) before any gather reads it; node indices are assigned in link order,
//! serially, so results do not depend on the thread count.
//!
//! The solver knows nothing of pixels: what leaves it is a [`Snapshot`]. Its long loops
//! (and those of the particles, snapshots and reconstruction) call
//! [`crate::sched::yield_point`], which yields the core now and then when the solver
//! runs behind an interactive display, and does nothing otherwise.

mod budget;
mod direct;
mod gather;
mod irradiance;
mod params;
mod placement;
mod pushpull;
mod refine;
mod stats;

pub use budget::{default_memory_limit, DEFAULT_MEMORY_LIMIT};
pub use params::{DirectLight, Named, Quality, SolverParams, SMALL_EMITTERS};
pub use stats::{Energy, LinkCounts, PhaseTimes, SolveStats};

use self::irradiance::{Directional, Linear};
use super::hierarchy::{cluster_sides, Hierarchy, Kind, NodeId};
use super::links::Link;
use super::particles::Particles;
use super::snapshot::Snapshot;
use super::transfer::{area_factor, end_policy};
use crate::scene::{ObjectId, Scene};
use crate::Rgb;
use glam::Vec3;
use std::f32::consts::PI;
use std::time::Instant;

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
    /// Per node: the area of its smallest child once split (infinite when it has children,
    /// 0 when it cannot be split); refinement compares it with the floors.
    child_area: Vec<f32>,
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
    /// Total emitted power (luminance W), summed in f64 and range-checked at construction.
    total_power: f64,
    stats: SolveStats,
    epoch: u64,
    /// The multigrid level [`Solver::step`] is at (`None` before the first step).
    level: Option<u32>,
    /// True once [`Solver::step`] has converged or hit the cap.
    finished: bool,
    /// The snapshots leave the emitters' direct light to the renderers
    /// ([`DirectLight::at_render`], decided once for the scene).
    direct_at_render: bool,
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
        let total_power = scene.emitted_power();
        let root = h.root();
        let root_link = {
            let p = end_policy(scene, &h, root, root);
            let fa = area_factor(h.node(root));
            Link::new(root, root, fa, params.min_area, vec![root].into(), [p, p])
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
            child_area: Vec::new(),
            cover_scale: vec![[1.0; 2]; n],
            emission,
            rho,
            csides,
            particles,
            part_irr: vec![[Rgb::ZERO; 2]; n],
            part_leaf: vec![[Rgb::ZERO; 2]; n],
            deposit_mark: Vec::new(),
            placed: Vec::new(),
            total_power,
            stats: SolveStats {
                objects: scene.objects.len(),
                ..Default::default()
            },
            epoch: 0,
            level: None,
            finished: false,
            direct_at_render: params.direct.at_render(scene),
            h,
        };
        s.extend_node_caches();
        if let Err(e) = scene.check_emission_range() {
            // Light beyond f32's range overflows the sums: fail before any work.
            s.fail(e);
            return Some(s);
        }
        s.check_reflectance();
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
    pub fn total_power(&self) -> f64 {
        self.total_power
    }

    /// True once the solve has converged (see [`SolveStats::converged`]).
    pub fn converged(&self) -> bool {
        self.stats.converged
    }

    /// The solve's failure, if it failed (see [`SolveStats::error`]).
    pub fn error(&self) -> Option<&str> {
        self.stats.error.as_deref()
    }

    /// Ends the solve as failed with `why`: statistics final, not converged.
    fn fail(&mut self, why: String) {
        self.stats.error = Some(why);
        self.stats.converged = false;
        self.finished = true;
    }

    /// Warns (in the statistics) when the scene reflects so much that the iteration cannot
    /// settle within the cap. In a closed scene the light left after `k` Jacobi iterations is
    /// about `rho^k` of the answer, `rho` the area-weighted mean albedo (diffuse + specular +
    /// transmission, the largest channel), while the stopping rule only sees each
    /// iteration's change, about `rho^k (1 - rho)`: at rho 0.999 a furnace stopped at 6% of
    /// its answer. So the warning fires when `rho^cap` exceeds the tolerance (about rho 0.93
    /// for the presets' cap of 100). Albedos above 1 never get here: materials refuse them.
    fn check_reflectance(&mut self) {
        let (mut area, mut reflected) = (0.0f64, 0.0f64);
        for o in &self.scene.objects {
            let m = &self.scene.materials[o.material.0 as usize];
            let a = o.shape.area() as f64;
            let albedo = (m.diffuse + m.specular + m.transmission).max_element() as f64;
            area += a;
            reflected += a * albedo;
        }
        if !(area > 0.0 && area.is_finite()) {
            return;
        }
        let rho = reflected / area;
        let cap = self.params.max_iterations;
        let left = rho.powi(cap as i32);
        if left > self.params.tolerance as f64 {
            let settle = (self.params.tolerance as f64).ln() / rho.ln();
            self.warn_once(format!(
                "reflectance: the mean albedo is {rho:.4}; in a closed scene the light takes \
                 about {settle:.0} iterations to settle and {:.0}% of it is still bouncing at \
                 the cap of {cap}: the solution may fall short (raise --max-iterations)",
                100.0 * left
            ));
        }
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
        if !change.is_finite() {
            self.stats.time.total += t0.elapsed().as_secs_f64() + self.stats.time.build;
            self.finish_stats();
            self.fail(format!(
                "the solution became {change} at iteration {} (energy emitted {:.3e} W, \
                 absorbed {:.3e} W)",
                self.stats.iterations, self.stats.energy.emitted, self.stats.energy.absorbed
            ));
            return true;
        }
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
            self.check_finite_stats();
        }
        self.finished
    }

    /// One iteration at relative threshold `eps`: refine, form factors, gather, push-pull.
    /// Returns the relative change of the leaf radiosities and the number of links created.
    pub fn iterate(&mut self, eps: f32) -> (f32, usize) {
        let eps_abs = (eps as f64 * self.total_power) as f32;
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
                // `max` would skip a NaN: a non-finite radiosity is the solve's failure.
                if !b.is_finite() {
                    return f32::NAN;
                }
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

    /// Gives a node children (elements are subdivided lazily), inheriting its radiosity.
    fn subdivide(&mut self, id: NodeId) {
        crate::sched::yield_point();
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

    /// Fills the per-node values derived from geometry (normal, smallest child's area) for
    /// nodes created since the last call. Refinement asks "may this end be split?" for every
    /// link in every pass; the answer never changes for a node.
    fn extend_node_caches(&mut self) {
        for i in self.normal.len()..self.h.len() {
            let id = NodeId(i as u32);
            let nn = self.centre_normal(id);
            self.normal.push(nn);
            let a = self.h.child_area(self.scene, id);
            self.child_area.push(a);
        }
    }

    /// An immutable copy of the current solution for display threads; bumps the epoch.
    pub fn snapshot(&mut self) -> Snapshot {
        self.epoch += 1;
        let reflected = self.direct_at_render.then(|| self.reflected_indirect());
        Snapshot::from_solution(
            self.epoch,
            self.scene,
            &self.h,
            &self.b,
            reflected.as_deref(),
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
