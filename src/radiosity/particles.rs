//! Particles along links (the paper's §3.2): the light that non-diffuse receivers send on.
//!
//! Every link `S -> R` whose receiver holds a specular, glossy or transmissive surface emits
//! `n_RS = Phi_RS / phi_ct` particles (eq. 5), from points `s` on `S` to points `r` on `R`
//! with the power of eq. 7, `B(s)/pi cos_s cos_r A_S A_R V / (|s - r|^2 n_RS)`. At `r` only the
//! non-diffuse lobes continue (the link's gather carries the diffuse part); at every later hit
//! the particle's power is stored on the object hit as incident power, and it goes on through
//! non-diffuse lobes until it is absorbed, scattered diffusely, or leaves the scene.
//!
//! Where this departs from the paper's letter, for correctness measured on the known answers:
//! - points on a cluster end are drawn on the surfaces inside it (by area; on a receiver, its
//!   non-diffuse surfaces only), not in its volume, and their rays are always tested for
//!   visibility (the cluster's own contents may hide them). A volume point carries the
//!   cluster model's power, which is the intercepted power only on average over orientations;
//!   a surface point carries the exact transport. Element ends of a fully visible link cast
//!   no visibility ray.
//! - a particle remembers the power it would carry per unit radiosity of the leaf it left
//!   (its *unit* power) and that leaf. Its power in any iteration is that leaf's current
//!   radiosity times the unit power, divided by the link's particle count so far. So
//!   particles shot in earlier iterations stay exact as the solution converges (nothing to
//!   re-shoot when radiosities change), and each link's particles accumulate over
//!   iterations until it holds `passes` times its current `n_RS`: less noise in a static
//!   scene, and a fixed linear operator once every link is full, so the Jacobi iteration
//!   still converges. A link that refinement replaces takes its particles with it; its
//!   children shoot their own.
//!
//! Invariants: a link's record is keyed by its (receiver, source) pair and is dropped with
//! the link; power is only ever stored on objects the particle hit, so placement (in the
//! solver) conserves it; a particle's random numbers depend only on the seed, its link and
//! its index on the link, so results do not depend on the thread count.

use super::hierarchy::{Hierarchy, Kind, NodeId};
use super::links::{Link, LinkKind};
use crate::accel::Accel;
use crate::geometry::{offset_origin, Ray};
use crate::material::TransportMode;
use crate::sampling::{cosine_hemisphere, frame, Rng};
use crate::scene::{ObjectId, Scene};
use crate::{luminance, Rgb};
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::f32::consts::PI;

/// Hard cap on the scattering events of one particle (a lossless glass sphere keeps a few
/// per cent of its light inside for many bounces).
const MAX_DEPTH: u32 = 64;
/// Bounces before Russian roulette.
const RR_DEPTH: u32 = 8;
/// Placement starts again from the top when more than this fraction of the held particles
/// were shot or dropped since it last did; otherwise particles stay where it put them and
/// new ones descend the existing elements (the spread-factor and evenness tests are
/// scale-invariant, so converging radiosities change them little). Placing everything every
/// iteration was 80% of the particle time on `cornell-glass.toml`.
const REPLACE_FRACTION: f64 = 0.25;

/// Stream offset separating particle streams from visibility-ray streams.
const PARTICLE_SEED: u64 = 0x5ee0_9a57_1c1e_0001;

/// Particle counters, summed over iterations (counts) or for the last iteration (powers,
/// luminance W at the current radiosities).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct ParticleStats {
    /// Particles shot over surface-surface links.
    pub emitted_surface_surface: u64,
    /// Particles shot over links with one cluster end.
    pub emitted_cluster_surface: u64,
    /// Particles shot over cluster-cluster links.
    pub emitted_cluster_cluster: u64,
    /// Particles whose first segment was blocked (their share of the link's flux is on
    /// another surface).
    pub blocked: u64,
    /// Visibility rays cast for first segments.
    pub visibility_rays: u64,
    /// Particles whose first segment needed no visibility ray (fully visible element link).
    pub visibility_rays_saved: u64,
    /// Hits where power was stored.
    pub stored: u64,
    /// Particles that ended absorbed or scattered diffusely.
    pub absorbed: u64,
    /// Particles that left the scene.
    pub escaped: u64,
    /// Particles stopped by the depth cap.
    pub capped: u64,
    /// Links whose receiver is non-diffuse (last iteration).
    pub links: usize,
    /// Particles held by the current links (what the last iteration's powers come from).
    pub held: u64,
    /// Power arriving at non-diffuse receivers, as the particles estimate it.
    pub power_arriving: f64,
    /// The same power as the links' gather computes it (at the receivers' non-diffuse
    /// surfaces).
    pub power_arriving_links: f64,
    /// Power stored on surfaces.
    pub power_stored: f64,
    /// Power that left the scene.
    pub power_escaped: f64,
    /// Power stopped by the depth cap.
    pub power_capped: f64,
    /// Power of the particles' last events (stored where they ended, escaped or capped):
    /// what leaves the particles. At most the arriving power times the largest
    /// non-diffuse albedo.
    pub power_ended: f64,
    /// Elements created by placement.
    pub elements_created: usize,
    /// Iterations whose placement started from the top (the others reused it).
    pub full_placements: u32,
    /// Seconds in particle work (emission, propagation, placement).
    pub time: f64,
    /// Of which shooting (emission and propagation).
    pub time_shoot: f64,
    /// Of which evaluating the held particles at the current radiosities and placing them.
    pub time_place: f64,
}

/// What happened to a particle at one event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Event {
    /// Arrival at the receiver, before the non-diffuse scattering (for bookkeeping).
    Arrive,
    /// Stored as incident power on `object`, side `side`.
    Store,
    /// Left the scene.
    Escape,
    /// Still carrying power when the depth cap stopped it.
    Capped,
}

/// One event of one particle, with its unit power.
#[derive(Clone, Copy, Debug)]
pub(super) struct Deposit {
    /// The leaf the particle left (its radiosity scales the power).
    pub src: NodeId,
    /// The side of `src` it left from.
    pub src_side: u8,
    /// What happened.
    pub event: Event,
    /// Side of the surface hit (`Store`).
    pub side: u8,
    /// Object hit (`Store`).
    pub object: ObjectId,
    /// Parameters of the hit (`Store`).
    pub uv: Vec2,
    /// Position of the hit (`Store`).
    pub pos: Vec3,
    /// Power per unit radiosity of `src`, for one particle of a link that shot one.
    pub unit: Rgb,
    /// True on the particle's last event (where its power leaves the particles: stored on
    /// a surface that ends it, escaped, or capped).
    pub last: bool,
    /// Where placement put it (`Store`), [`UNPLACED`] before.
    pub node: u32,
}

/// [`Deposit::node`] of a deposit not placed yet.
pub(super) const UNPLACED: u32 = u32::MAX;

/// A link's particles.
#[derive(Clone, Debug, Default)]
pub(super) struct Record {
    /// Particles shot so far.
    pub shot: u32,
    /// Their events.
    pub deposits: Vec<Deposit>,
}

/// Counters of one link's shooting.
#[derive(Clone, Copy, Debug, Default)]
struct Counts {
    blocked: u64,
    rays: u64,
    saved: u64,
    stored: u64,
    absorbed: u64,
    escaped: u64,
    capped: u64,
}

/// A point on an end of a link.
struct End {
    p: Vec3,
    n: Vec3,
    err: f32,
    uv: Vec2,
    object: ObjectId,
}

impl End {
    /// The end point at surface point `sp` of `object`.
    fn on(sp: crate::geometry::SurfacePoint, object: ObjectId) -> Self {
        End {
            p: sp.point,
            n: sp.normal,
            err: sp.error,
            uv: sp.uv,
            object,
        }
    }
}

/// The particle state of a solver.
pub(super) struct Particles {
    accel: Accel,
    /// Per object: has a non-diffuse lobe.
    pub nd: Vec<bool>,
    /// Prefix sums of object areas (all, and non-diffuse only) in cluster object order.
    prefix_all: Vec<f64>,
    prefix_nd: Vec<f64>,
    /// Per object: its position in cluster object order.
    order_pos: Vec<u32>,
    /// Records by (receiver, source).
    records: HashMap<(NodeId, NodeId), Record>,
    /// Particles shot or dropped since the last full placement, and the particles held then.
    churn: u64,
    held_at_full: u64,
    pub stats: ParticleStats,
}

/// What emission needs from the solver, read-only.
pub(super) struct EmitCtx<'a> {
    pub scene: &'a Scene,
    pub h: &'a Hierarchy,
    pub seed: u64,
}

impl Particles {
    /// The particle state of a scene, or `None` when no object has a non-diffuse lobe (the
    /// feature then costs nothing).
    pub fn new(scene: &Scene, h: &Hierarchy) -> Option<Self> {
        let nd: Vec<bool> = scene
            .objects
            .iter()
            .map(|o| scene.materials[o.material.0 as usize].is_non_diffuse())
            .collect();
        if !nd.iter().any(|&x| x) {
            return None;
        }
        let mut prefix_all = vec![0.0f64];
        let mut prefix_nd = vec![0.0f64];
        for &o in h.object_order() {
            let a = scene.objects[o.0 as usize].shape.area() as f64;
            prefix_all.push(prefix_all.last().copied().unwrap_or(0.0) + a);
            let an = if nd[o.0 as usize] { a } else { 0.0 };
            prefix_nd.push(prefix_nd.last().copied().unwrap_or(0.0) + an);
        }
        let mut order_pos = vec![0u32; scene.objects.len()];
        for (k, &o) in h.object_order().iter().enumerate() {
            order_pos[o.0 as usize] = k as u32;
        }
        Some(Particles {
            accel: Accel::build(scene),
            order_pos,
            nd,
            prefix_all,
            prefix_nd,
            records: HashMap::new(),
            churn: 0,
            held_at_full: 0,
            stats: ParticleStats::default(),
        })
    }

    /// True when the held particles changed enough since the last full placement (by more
    /// than [`REPLACE_FRACTION`] of them) to place them all again; resets the count when so.
    pub fn needs_full_placement(&mut self) -> bool {
        let full = self.held_at_full == 0
            || self.churn as f64 > REPLACE_FRACTION * self.held_at_full as f64;
        if full {
            self.churn = 0;
            self.held_at_full = self.stats.held;
        }
        full
    }

    /// Records where placement put stored particles: `(link index, deposit index, node)`.
    pub fn set_nodes(&mut self, links: &[Link], placed: &[(u32, u32, NodeId)]) {
        let mut last: Option<(u32, &mut Record)> = None;
        for &(li, di, node) in placed {
            crate::sched::yield_point();
            if last.as_ref().is_none_or(|(l, _)| *l != li) {
                let l = &links[li as usize];
                last = self.records.get_mut(&(l.recv, l.src)).map(|r| (li, r));
            }
            if let Some((_, rec)) = last.as_mut() {
                if let Some(d) = rec.deposits.get_mut(di as usize) {
                    d.node = node.0;
                }
            }
        }
    }

    /// Approximate memory of the records, bytes.
    pub fn memory_bytes(&self) -> usize {
        self.records
            .values()
            .map(|r| r.deposits.capacity() * std::mem::size_of::<Deposit>())
            .sum::<usize>()
            + self.records.len() * std::mem::size_of::<((NodeId, NodeId), Record)>()
    }

    /// The non-diffuse surface area under a node (0 for a diffuse receiver).
    pub fn nd_area(&self, h: &Hierarchy, id: NodeId) -> f32 {
        let node = h.node(id);
        match node.kind {
            Kind::Element { object, .. } => {
                if self.nd[object.0 as usize] {
                    node.area
                } else {
                    0.0
                }
            }
            Kind::Cluster => {
                let (lo, hi) = node.range;
                (self.prefix_nd[hi as usize] - self.prefix_nd[lo as usize]) as f32
            }
        }
    }

    /// Shoots `count` particles over `link`, the first with index `start` on it, and returns
    /// their events.
    pub fn shoot(
        &self,
        ctx: &EmitCtx,
        link: &Link,
        start: u32,
        count: u32,
    ) -> (Vec<Deposit>, LinkKind, [u64; 7]) {
        let key = ((link.recv.0 as u64) << 32 | link.src.0 as u64)
            .wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ start as u64;
        let mut rng = Rng::new(ctx.seed ^ PARTICLE_SEED, key);
        let mut out = Vec::with_capacity(count as usize * 3);
        let mut c = Counts::default();
        let test_all = link.kind(ctx.h) != LinkKind::SurfaceSurface;
        let test = test_all || !link.blockers.is_empty();
        let (a_s, a_r) = (
            self.measure(ctx.h, link.src, false),
            self.measure(ctx.h, link.recv, true),
        );
        let (sn, rn) = (ctx.h.node(link.src), ctx.h.node(link.recv));
        // Ends that touch or nearly do (a sphere on the floor) make area sampling's 1/d^2
        // weights heavy-tailed: there, half the particles find their source point by
        // cosine-sampling a direction at the receiver point, combined by the balance
        // heuristic (weights then stay below 2 B / pi).
        let mis = near(&sn.bounds, &rn.bounds);
        let towards = sn.bounds.center();
        for _ in 0..count {
            crate::sched::yield_point();
            let Some(r) = self.sample_end(ctx, link.recv, true, &mut rng) else {
                continue;
            };
            // The side of r a direction-sampled ray leaves from: the one facing the source.
            let side_n = if r.n.dot(towards - r.p) >= 0.0 {
                r.n
            } else {
                -r.n
            };
            let s = if mis && rng.next_f32() < 0.5 {
                let l = cosine_hemisphere(rng.next_vec2());
                let (t, b) = frame(side_n);
                let dir = t * l.x + b * l.y + side_n * l.z;
                c.rays += 1;
                let ray = Ray::new(offset_origin(r.p, r.err, r.n, dir), dir);
                let Some(hit) = self.accel.intersect(&ray, f32::INFINITY) else {
                    continue;
                };
                if !self.within(ctx.h, link.src, hit.object, hit.hit.uv) {
                    continue;
                }
                End {
                    p: hit.hit.point,
                    n: hit.hit.normal,
                    err: hit.hit.error,
                    uv: hit.hit.uv,
                    object: hit.object,
                }
            } else {
                let Some(s) = self.sample_end(ctx, link.src, false, &mut rng) else {
                    continue;
                };
                if test {
                    c.rays += 1;
                    if self.accel.occluded(s.p, s.err, s.n, r.p, r.err, r.n) {
                        c.blocked += 1;
                        continue;
                    }
                } else {
                    c.saved += 1;
                }
                s
            };
            let d = r.p - s.p;
            let d2 = d.length_squared();
            if !d2.is_finite() || d2 <= 0.0 {
                continue;
            }
            let w = d / d2.sqrt();
            let (cs, cr) = (s.n.dot(w), r.n.dot(-w));
            if cs == 0.0 || cr == 0.0 {
                continue;
            }
            // Sides the link's policies mask off cannot exchange light (the inside of a
            // closed solid seen from outside): a fully visible link casts no ray to tell.
            let (src_side, recv_side) = ((cs < 0.0) as usize, (cr < 0.0) as usize);
            if !link.policy[1].sides[src_side] || !link.policy[0].sides[recv_side] {
                continue;
            }
            // Densities of the direction from r to s, per unit solid angle.
            let p_area = d2 / (a_s * cs.abs());
            let unit = if mis {
                let p_dir = if side_n.dot(-w) > 0.0 {
                    cr.abs() / PI
                } else {
                    0.0
                };
                a_r * cr.abs() / (PI * (0.5 * p_area + 0.5 * p_dir))
            } else {
                a_r * cr.abs() / (PI * p_area)
            };
            if !unit.is_finite() {
                continue;
            }
            let src = ctx.h.leaf_at(s.object, s.uv);
            let mut dep = Deposit {
                src,
                src_side: src_side as u8,
                event: Event::Arrive,
                side: recv_side as u8,
                object: r.object,
                uv: r.uv,
                pos: r.p,
                unit: Rgb::splat(unit),
                last: false,
                node: UNPLACED,
            };
            out.push(dep);
            self.propagate(ctx.scene, &r, -w, &mut dep, &mut rng, &mut out, &mut c);
        }
        let counts = [
            c.blocked, c.rays, c.saved, c.stored, c.absorbed, c.escaped, c.capped,
        ];
        (out, link.kind(ctx.h), counts)
    }

    /// Follows a particle from the receiver point `r`, which it reached travelling against
    /// `wo`, through non-diffuse scattering; pushes every event.
    #[allow(clippy::too_many_arguments)]
    fn propagate(
        &self,
        scene: &Scene,
        r: &End,
        wo: Vec3,
        dep: &mut Deposit,
        rng: &mut Rng,
        out: &mut Vec<Deposit>,
        c: &mut Counts,
    ) {
        let (mut p, mut err, mut n, mut wo, mut object) = (r.p, r.err, r.n, wo, r.object);
        let mut thr = dep.unit;
        let start = dep.unit.max_element();
        for depth in 0..MAX_DEPTH {
            let mat = scene.material_of(object);
            let Some(bs) = mat.sample_non_diffuse(
                n,
                wo,
                rng.next_f32(),
                rng.next_vec2(),
                TransportMode::Importance,
            ) else {
                c.absorbed += 1;
                return;
            };
            thr *= bs.weight;
            if depth + 1 >= RR_DEPTH {
                // Survivors carry at most their starting power again, so a particle never
                // carries more than it set out with.
                let q = (thr.max_element() / start).min(1.0);
                if q.is_nan() || q <= 0.0 || rng.next_f32() >= q {
                    c.absorbed += 1;
                    return;
                }
                thr /= q;
            }
            if !thr.is_finite() || thr.max_element() <= 0.0 {
                c.absorbed += 1;
                return;
            }
            let ray = Ray::new(offset_origin(p, err, n, bs.wi), bs.wi);
            let Some(hit) = self.accel.intersect(&ray, f32::INFINITY) else {
                dep.event = Event::Escape;
                dep.unit = thr;
                dep.last = true;
                out.push(*dep);
                c.escaped += 1;
                return;
            };
            let h = hit.hit;
            wo = -bs.wi;
            dep.event = Event::Store;
            dep.object = hit.object;
            dep.side = (h.normal.dot(wo) < 0.0) as u8;
            dep.uv = h.uv;
            dep.pos = h.point;
            dep.unit = thr;
            dep.last = !self.nd[hit.object.0 as usize];
            out.push(*dep);
            c.stored += 1;
            if dep.last {
                c.absorbed += 1;
                return;
            }
            (p, err, n, object) = (h.point, h.error, h.normal, hit.object);
        }
        dep.event = Event::Capped;
        dep.unit = thr;
        dep.last = true;
        out.push(*dep);
        c.capped += 1;
    }

    /// True when a hit on `object` at `uv` lies on node `id`.
    fn within(&self, h: &Hierarchy, id: NodeId, object: ObjectId, uv: Vec2) -> bool {
        let node = h.node(id);
        match node.kind {
            Kind::Element { object: o, rect } => {
                o == object
                    && uv.x >= rect[0]
                    && uv.x <= rect[1]
                    && uv.y >= rect[2]
                    && uv.y <= rect[3]
            }
            Kind::Cluster => {
                let k = self.order_pos[object.0 as usize];
                k >= node.range.0 && k < node.range.1
            }
        }
    }

    /// The prefix sums a cluster end draws its points by: non-diffuse areas on a receiver,
    /// all areas on a source.
    fn prefix(&self, receiver: bool) -> &[f64] {
        if receiver {
            &self.prefix_nd
        } else {
            &self.prefix_all
        }
    }

    /// The measure points on a node are drawn from: an element's area, a cluster's surface
    /// area (non-diffuse only on a receiver).
    fn measure(&self, h: &Hierarchy, id: NodeId, receiver: bool) -> f32 {
        let node = h.node(id);
        match node.kind {
            Kind::Element { .. } => node.area,
            Kind::Cluster => {
                let (lo, hi) = (node.range.0 as usize, node.range.1 as usize);
                let p = self.prefix(receiver);
                (p[hi] - p[lo]) as f32
            }
        }
    }

    /// A uniform point by area on a node: on an element's rectangle, or on a surface inside
    /// a cluster (non-diffuse surfaces only on a receiver).
    fn sample_end(&self, ctx: &EmitCtx, id: NodeId, receiver: bool, rng: &mut Rng) -> Option<End> {
        let node = ctx.h.node(id);
        let u = rng.next_vec2();
        let pick = rng.next_f32();
        match node.kind {
            Kind::Element { object, rect } => {
                let shape = &ctx.scene.objects[object.0 as usize].shape;
                let sp = shape.sample_uv_rect(rect[0], rect[1], rect[2], rect[3], u);
                Some(End::on(sp, object))
            }
            Kind::Cluster => {
                let (lo, hi) = (node.range.0 as usize, node.range.1 as usize);
                let p = self.prefix(receiver);
                let total = p[hi] - p[lo];
                if total.is_nan() || total <= 0.0 {
                    return None;
                }
                let x = p[lo] + pick as f64 * total;
                // The last object whose prefix is at most x, skipping zero-area entries.
                let k = (p[lo..=hi].partition_point(|&v| v <= x) + lo)
                    .saturating_sub(1)
                    .clamp(lo, hi - 1);
                let object = ctx.h.object_order()[k];
                if receiver && !self.nd[object.0 as usize] {
                    return None;
                }
                let sp = ctx.scene.objects[object.0 as usize].shape.sample_uniform(u);
                Some(End::on(sp, object))
            }
        }
    }

    /// Events recorded per particle shot so far (NaN before any were shot).
    pub fn events_per_particle(&self) -> f64 {
        let (mut events, mut shot) = (0u64, 0u64);
        for r in self.records.values() {
            events += r.deposits.len() as u64;
            shot += r.shot as u64;
        }
        events as f64 / shot as f64
    }

    /// Shoots what every link to a non-diffuse receiver still lacks and drops the records
    /// of links that no longer exist. `flux[i]` is link `i`'s flux onto its receiver's
    /// non-diffuse surfaces by the gather (luminance W), `phi_ct` the power per particle.
    /// When the links' targets add up to more than `max_particles`, every target is scaled
    /// down alike (at least one particle a link): each particle's power is its link's flux
    /// over the link's count, so fewer particles add noise, not bias. Returns the scale
    /// applied (1 when the budget was not reached).
    pub fn emit(
        &mut self,
        ctx: &EmitCtx,
        links: &[Link],
        flux: &[f32],
        phi_ct: f32,
        passes: u32,
        max_particles: u64,
    ) -> f64 {
        let mut old = std::mem::take(&mut self.records);
        let mut work: Vec<(usize, Record, u32)> = Vec::new();
        // In f64: flux / phi_ct may pass f32's range at an absurdly small phi_ct.
        let per_pass = |i: usize| flux[i] as f64 / phi_ct as f64;
        let wanted: f64 = (0..links.len())
            .filter(|&i| flux[i] > 0.0)
            .map(|i| (passes as f64 * per_pass(i)).ceil().max(1.0))
            .sum();
        let scale = if wanted > max_particles as f64 {
            max_particles as f64 / wanted
        } else {
            1.0
        };
        for (i, l) in links.iter().enumerate() {
            crate::sched::yield_point();
            if flux[i] <= 0.0 {
                continue;
            }
            let rec = old.remove(&(l.recv, l.src)).unwrap_or_default();
            let per_pass = per_pass(i) * scale;
            let target = (passes as f64 * per_pass)
                .ceil()
                .clamp(1.0, u32::MAX as f64 / 4.0) as u32;
            let want = if rec.shot == 0 || (rec.shot as f32) < 0.9 * target as f32 {
                (target - rec.shot.min(target))
                    .min(per_pass.ceil().clamp(1.0, u32::MAX as f64) as u32)
            } else {
                0
            };
            work.push((i, rec, want));
        }
        let shot: Vec<(Vec<Deposit>, LinkKind, [u64; 7])> = work
            .par_iter()
            .map(|(i, rec, want)| {
                if *want == 0 {
                    (Vec::new(), LinkKind::SurfaceSurface, [0; 7])
                } else {
                    self.shoot(ctx, &links[*i], rec.shot, *want)
                }
            })
            .collect();
        self.churn += old.values().map(|r| r.shot as u64).sum::<u64>()
            + work.iter().map(|w| w.2 as u64).sum::<u64>();
        let st = &mut self.stats;
        st.links = work.len();
        for ((i, mut rec, want), (deps, kind, c)) in work.into_iter().zip(shot) {
            crate::sched::yield_point();
            if want > 0 {
                match kind {
                    LinkKind::SurfaceSurface => st.emitted_surface_surface += want as u64,
                    LinkKind::ClusterSurface => st.emitted_cluster_surface += want as u64,
                    LinkKind::ClusterCluster => st.emitted_cluster_cluster += want as u64,
                }
                st.blocked += c[0];
                st.visibility_rays += c[1];
                st.visibility_rays_saved += c[2];
                st.stored += c[3];
                st.absorbed += c[4];
                st.escaped += c[5];
                st.capped += c[6];
                rec.shot += want;
                rec.deposits.extend(deps);
            }
            let l = &links[i];
            self.records.insert((l.recv, l.src), rec);
        }
        scale
    }

    /// The stored power of every particle at radiosities `b`, grouped by object (in link
    /// order, so deterministic), and the power totals into the statistics.
    pub fn evaluate(&mut self, links: &[Link], b: &[[Rgb; 2]], objects: usize) -> Vec<Vec<Placed>> {
        let mut out: Vec<Vec<Placed>> = vec![Vec::new(); objects];
        let (mut arr, mut stored, mut esc, mut cap, mut ended) =
            (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let mut held = 0u64;
        for (li, l) in links.iter().enumerate() {
            // Per link, not per deposit (a few nanoseconds each): a link holds tens of
            // them, a few thousand at most.
            crate::sched::yield_point();
            let Some(rec) = self.records.get(&(l.recv, l.src)) else {
                continue;
            };
            if rec.shot == 0 {
                continue;
            }
            held += rec.shot as u64;
            let inv = 1.0 / rec.shot as f32;
            for (di, d) in rec.deposits.iter().enumerate() {
                let power = b[d.src.index()][d.src_side as usize] * d.unit * inv;
                let lum = luminance(power) as f64;
                if d.last {
                    ended += lum;
                }
                match d.event {
                    Event::Arrive => arr += lum,
                    Event::Escape => esc += lum,
                    Event::Capped => cap += lum,
                    Event::Store => {
                        stored += lum;
                        out[d.object.0 as usize].push(Placed {
                            link: li as u32,
                            deposit: di as u32,
                            node: d.node,
                            side: d.side,
                            uv: d.uv,
                            pos: d.pos,
                            power,
                        });
                    }
                }
            }
        }
        let st = &mut self.stats;
        st.held = held;
        st.power_arriving = arr;
        st.power_stored = stored;
        st.power_escaped = esc;
        st.power_capped = cap;
        st.power_ended = ended;
        out
    }
}

/// True when two boxes are closer than half the smaller one's diagonal.
fn near(a: &crate::geometry::Aabb, b: &crate::geometry::Aabb) -> bool {
    let gap = (a.min - b.max).max(b.min - a.max).max(Vec3::ZERO).length();
    gap < 0.5 * a.extent().length().min(b.extent().length())
}

/// A stored particle at the current radiosities, ready for placement.
#[derive(Clone, Copy, Debug)]
pub(super) struct Placed {
    /// Its link (index in the link list) and deposit (index in the link's record).
    pub link: u32,
    pub deposit: u32,
    /// Where the last placement put it ([`UNPLACED`] if none).
    pub node: u32,
    pub side: u8,
    pub uv: Vec2,
    pub pos: Vec3,
    pub power: Rgb,
}

/// The spread-factor rule (eq. 1): true when the particles are concentrated enough in an
/// element of area `area` to be pushed down to its children, `pi SF <= zeta A`, with
/// `SF = sum(phi |c - x|^2) / sum(phi)` about the power-weighted centre `c`.
pub(super) fn concentrated(parts: &[Placed], area: f32, zeta: f32) -> bool {
    let (mut w, mut c) = (0.0f64, glam::DVec3::ZERO);
    for p in parts {
        let l = luminance(p.power) as f64;
        w += l;
        c += p.pos.as_dvec3() * l;
    }
    if w.is_nan() || w <= 0.0 {
        return false;
    }
    c /= w;
    let sf: f64 = parts
        .iter()
        .map(|p| luminance(p.power) as f64 * (p.pos.as_dvec3() - c).length_squared())
        .sum::<f64>()
        / w;
    std::f64::consts::PI * sf <= zeta as f64 * area as f64
}
