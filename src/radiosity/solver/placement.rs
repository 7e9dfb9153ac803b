//! The particle phase: every link to a non-diffuse receiver shoots what it lacks
//! ([`crate::radiosity::particles`] emits and propagates them), the stored power is
//! evaluated at the current radiosities and placed in the hierarchy by the spread-factor
//! rule (eq. 1) and the unevenness test, subdividing elements where it descends; the push of
//! the placed irradiance to the leaves.
//!
//! Invariants: placement runs only at the finest multigrid level; particles are grouped by
//! child with a stable counting sort and placement recurses in child order, so node ids are
//! deterministic; a full placement rebuilds `deposit_mark`, an incremental one drops new
//! particles down to the last full placement's deposits; elements created here hold no
//! links (their `offsets` are padded) and the coverage is recomputed for them; placed
//! irradiance is constant over the element it was deposited at.

use super::gather::source_of;
use super::Solver;
use crate::radiosity::hierarchy::{Hierarchy, Kind, NodeId};
use crate::radiosity::links::Link;
use crate::radiosity::particles::{concentrated, EmitCtx, Particles, Placed, UNPLACED};
use crate::scene::ObjectId;
use crate::{luminance, Rgb};
use rayon::prelude::*;
use std::time::Instant;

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

impl Solver<'_> {
    /// One particle iteration: every link to a non-diffuse receiver shoots what it lacks
    /// (see [`super::particles`]), the stored power is evaluated at the current radiosities
    /// and placed in the hierarchy by the spread-factor rule.
    pub(super) fn particle_pass(&mut self) {
        let budget = self.particle_budget();
        let Some(mut parts) = self.particles.take() else {
            return;
        };
        let flux: Vec<f32> = self
            .links
            .par_iter()
            .map(|l| self.link_flux(&parts, l))
            .collect();
        let t_shoot = Instant::now();
        let phi_ct = ((self.params.phi_ct as f64 * self.total_power) as f32).max(f32::MIN_POSITIVE);
        let ctx = EmitCtx {
            scene: self.scene,
            h: &self.h,
            seed: self.params.seed,
        };
        let scale = parts.emit(
            &ctx,
            &self.links,
            &flux,
            phi_ct,
            self.params.particle_passes.max(1),
            budget,
        );
        if scale < 1.0 {
            self.warn_once(format!(
                "budget reached: particles capped at {budget} held (the links asked for {:.3e}; \
                 the memory limit's share is {} MiB); caustics are noisier than --phi-ct asks \
                 (raise --memory-limit or --phi-ct)",
                budget as f64 / scale,
                (self.params.memory_limit / 2) >> 20
            ));
        }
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
                crate::sched::yield_point();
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
        crate::sched::yield_point();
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
            crate::sched::yield_point();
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
    pub(super) fn push_particles(&mut self, leaf: &mut [[Rgb; 2]]) {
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
}
