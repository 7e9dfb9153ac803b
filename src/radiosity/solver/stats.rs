//! What the solver reports: [`SolveStats`] (counts, link kinds, time per phase, memory,
//! coverage, particles) and the power bookkeeping [`Energy`].
//!
//! Invariants: the phases add their times and ray counts as they run; everything else
//! (counts, energy, memory) is filled once, by `finish_stats`, when [`Solver::step`] ends the
//! solve, so the statistics are final exactly when `step` returns true. The energy balance
//! counts the power non-diffuse surfaces send on as particles as leaving, not absorbed.

use super::irradiance::{Directional, Linear};
use super::Solver;
use crate::radiosity::hierarchy::{Kind, NodeId};
use crate::radiosity::links::{Link, LinkKind};
use crate::radiosity::particles::{ParticleStats, Particles};
use crate::{luminance, Rgb};
use glam::Vec3;
use serde::Serialize;

/// Link counts by kind.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct LinkCounts {
    /// All links.
    pub total: usize,
    /// Both ends clusters.
    pub cluster_cluster: usize,
    /// One end a cluster.
    pub cluster_surface: usize,
    /// Both ends surfaces.
    pub surface_surface: usize,
    /// Links with an empty blocker list.
    pub fully_visible: usize,
    /// Links with a blocker list (visibility estimated by rays).
    pub partially_visible: usize,
    /// Mean blocker list length over the partially visible links.
    pub mean_blockers: f64,
}

/// Seconds spent per phase, summed over iterations.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct PhaseTimes {
    /// Building the clusters.
    pub build: f64,
    /// Oracle, subdivision, new links and their blocker lists.
    pub refine: f64,
    /// Accurate form factors and visibility of new links.
    pub form_factors: f64,
    /// Gathering.
    pub gather: f64,
    /// Particles: emission, propagation, placement.
    pub particles: f64,
    /// Push-pull.
    pub push_pull: f64,
    /// Everything.
    pub total: f64,
}

/// Power bookkeeping over the leaves (luminance of RGB watts).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Energy {
    /// Emitted power, sum of `E A` over sides.
    pub emitted: f64,
    /// Absorbed power, sum of `(1 - rho) I A`.
    pub absorbed: f64,
    /// Power leaving surfaces, sum of `B A`.
    pub leaving: f64,
    /// Power arriving at surfaces, sum of `I A`.
    pub arriving: f64,
    /// `leaving - arriving`: what the links send nowhere (light escaping an open scene; in a
    /// closed scene, form factors that do not sum to one).
    pub escaped: f64,
    /// `|emitted - absorbed - escaped| / emitted`: zero at convergence.
    pub balance_error: f64,
}

/// Everything the solver reports.
#[derive(Clone, Debug, Default, Serialize)]
pub struct SolveStats {
    /// Objects in the scene.
    pub objects: usize,
    /// Cluster nodes.
    pub clusters: usize,
    /// Element nodes (objects' top elements included).
    pub elements: usize,
    /// Leaf elements.
    pub leaves: usize,
    /// Deepest node.
    pub max_depth: u32,
    /// Links.
    pub links: LinkCounts,
    /// Visibility rays cast.
    pub visibility_rays: u64,
    /// Rays not cast because the link was fully visible (the rays a partially visible link
    /// of the same settings would have used).
    pub visibility_rays_saved: u64,
    /// Iterations run.
    pub iterations: u32,
    /// Whether the tolerance was reached before the iteration cap (false also when the
    /// solve failed, see `error`). A caller showing an unconverged solution should say so.
    pub converged: bool,
    /// Why the solve failed, when it did: the scene's light out of the solver's range, or a
    /// statistic that came out NaN or infinite. The solution is then not to be shown.
    pub error: Option<String>,
    /// What the user should know about the solution: budgets reached (`budget reached:
    /// ...`, the solution coarsened), reflectances too high to converge within the cap.
    pub warnings: Vec<String>,
    /// The last iteration's relative change.
    pub last_change: f32,
    /// Time per phase.
    pub time: PhaseTimes,
    /// Power bookkeeping.
    pub energy: Energy,
    /// Approximate memory of nodes, links and blocker lists, bytes.
    pub memory_bytes: usize,
    /// Absolute BFA threshold used last (W).
    pub eps_abs: f32,
    /// Links whose receiver a shadow would have split further but the guard floor
    /// ([`super::SolverParams::guard_area`]) stopped, at the last refinement: when nonzero,
    /// the guard and not the light set those elements' size.
    pub guard_bound: usize,
    /// Leaf sides whose coverage (row sum of the transport) exceeded 1 and was scaled back.
    pub coverage_clamped: usize,
    /// Largest leaf coverage before scaling (1 for a closed scene with exact form factors).
    pub max_coverage: f32,
    /// Particles along links to non-diffuse receivers (`None`: the scene has none).
    pub particles: Option<ParticleStats>,
}

impl Solver<'_> {
    /// Power the links bring to non-diffuse surfaces (luminance W): the leaves' irradiance
    /// without the particles' part, times their area, both sides.
    fn nd_link_power(&self, parts: &Particles) -> f64 {
        let mut sum = 0.0f64;
        for (i, node) in self.h.nodes().iter().enumerate() {
            let Kind::Element { object, .. } = node.kind else {
                continue;
            };
            if !node.is_leaf() || !parts.nd[object.0 as usize] {
                continue;
            }
            for s in 0..2 {
                let link = self.leaf_irr[i][s] - self.part_leaf[i][s];
                sum += luminance(link) as f64 * node.area as f64;
            }
        }
        sum
    }

    /// Power bookkeeping over the leaves.
    pub fn energy(&self) -> Energy {
        let mut e = Energy::default();
        for (i, node) in self.h.nodes().iter().enumerate() {
            let Kind::Element { object, .. } = node.kind else {
                continue;
            };
            if !node.is_leaf() {
                continue;
            }
            let (em, rho) = (
                self.emission[object.0 as usize],
                self.rho[object.0 as usize],
            );
            let a = node.area as f64;
            for ((irr, em), b) in self.leaf_irr[i].iter().zip(&em).zip(&self.b[i]) {
                e.emitted += luminance(*em) as f64 * a;
                e.absorbed += luminance((Rgb::ONE - rho) * *irr) as f64 * a;
                e.leaving += luminance(*b) as f64 * a;
                e.arriving += luminance(*irr) as f64 * a;
            }
        }
        if let Some(p) = &self.particles {
            // Light that non-diffuse surfaces send on is not absorbed there: it leaves as
            // particles, lands (already in `arriving`) or escapes.
            let scattered = p.stats.power_stored + p.stats.power_escaped;
            e.absorbed -= scattered;
            e.leaving += scattered;
        }
        e.escaped = e.leaving - e.arriving;
        e.balance_error = if e.emitted > 0.0 {
            (e.emitted - e.absorbed - e.escaped).abs() / e.emitted
        } else {
            0.0
        };
        e
    }

    /// Fails the solve when a final statistic is NaN or infinite: such a solution is not
    /// to be reported as converged.
    pub(super) fn check_finite_stats(&mut self) {
        let e = &self.stats.energy;
        let mut values = vec![
            ("energy emitted", e.emitted),
            ("energy absorbed", e.absorbed),
            ("energy leaving", e.leaving),
            ("energy arriving", e.arriving),
            ("balance error", e.balance_error),
            ("last change", self.stats.last_change as f64),
            ("eps_abs", self.stats.eps_abs as f64),
        ];
        if let Some(p) = &self.stats.particles {
            values.extend([
                ("particle power arriving", p.power_arriving),
                ("particle power stored", p.power_stored),
                ("particle power escaped", p.power_escaped),
            ]);
        }
        if let Some((name, v)) = values.into_iter().find(|(_, v)| !v.is_finite()) {
            self.fail(format!(
                "the solver's {name} is {v} after {} iterations: the scene's numbers overflow \
                 the solver's range",
                self.stats.iterations
            ));
        }
    }

    pub(super) fn finish_stats(&mut self) {
        let mut s = std::mem::take(&mut self.stats);
        s.clusters = self.h.nodes().iter().filter(|n| n.is_cluster()).count();
        s.elements = self.h.len() - s.clusters;
        s.leaves = self
            .h
            .nodes()
            .iter()
            .filter(|n| !n.is_cluster() && n.is_leaf())
            .count();
        s.max_depth = self
            .h
            .nodes()
            .iter()
            .map(|n| n.depth as u32)
            .max()
            .unwrap_or(0);
        let mut lc = LinkCounts::default();
        let mut blockers = 0usize;
        for l in &self.links {
            lc.total += 1;
            match l.kind(&self.h) {
                LinkKind::ClusterCluster => lc.cluster_cluster += 1,
                LinkKind::ClusterSurface => lc.cluster_surface += 1,
                LinkKind::SurfaceSurface => lc.surface_surface += 1,
            }
            if l.blockers.is_empty() {
                lc.fully_visible += 1;
            } else {
                lc.partially_visible += 1;
                blockers += l.blockers.len();
            }
        }
        lc.mean_blockers = if lc.partially_visible > 0 {
            blockers as f64 / lc.partially_visible as f64
        } else {
            0.0
        };
        s.links = lc;
        s.energy = self.energy();
        s.particles = self.particles.as_ref().map(|p| {
            let mut ps = p.stats;
            ps.power_arriving_links = self.nd_link_power(p);
            ps.time = s.time.particles;
            ps
        });
        s.memory_bytes = self.h.len()
            * (std::mem::size_of::<crate::radiosity::hierarchy::Node>()
                + 2 * std::mem::size_of::<[Rgb; 2]>()
                + 2 * std::mem::size_of::<Linear>()
                + 2 * std::mem::size_of::<Directional>()
                + 2 * std::mem::size_of::<[Rgb; 3]>()
                + std::mem::size_of::<Vec3>())
            + self.links.len() * std::mem::size_of::<Link>()
            + blockers * std::mem::size_of::<NodeId>()
            + self.particles.as_ref().map_or(0, |p| p.memory_bytes());
        self.stats = s;
    }
}

#[cfg(test)]
mod tests {
    use crate::radiosity::{Quality, Solver};
    use crate::Rgb;

    /// A radiosity that turns NaN mid-solve (what an overflow would leave) ends the solve as
    /// failed, with the iteration named, never as converged.
    #[test]
    fn a_non_finite_radiosity_fails_the_solve() {
        let scene = crate::scene::fixtures::furnace_sphere(1.0, 0.5, 8);
        let mut s = Solver::new(&scene, Quality::Draft.params(&scene)).expect("objects");
        assert!(!s.step());
        let leaf = s.b.len() - 1;
        s.b[leaf] = [Rgb::splat(f32::NAN); 2];
        s.emission[0] = [Rgb::splat(f32::INFINITY); 2];
        assert!(s.step(), "a failed solve is finished");
        assert!(!s.converged());
        let e = s.error().expect("an error");
        assert!(e.contains("iteration"), "{e}");
        assert!(s.step() && s.error().is_some());
    }
}
