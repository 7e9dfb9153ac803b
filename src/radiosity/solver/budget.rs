//! The solver's memory budget (issue 29): limits that coarsen instead of aborting.
//!
//! [`SolverParams::memory_limit`] bounds what the solver holds. Half of it goes to the
//! hierarchy and the links (nodes with every per-node array, and the snapshot's copy of each
//! node; links with their blocker lists), half to the particles (their events, and the
//! per-iteration copies evaluation and placement make). Refinement stops before a round of
//! splits would pass the first share; emission caps every link's particle target in
//! proportion once the second share would be passed. Either writes one `budget reached: ...`
//! warning into [`SolveStats::warnings`](super::SolveStats); the solution is then a coarser
//! (fewer links) or noisier (fewer particles) one of the same scene, never an abort.
//!
//! Invariants: the estimates are per-item sizes of the solver's own types times the counts,
//! so they track the real allocation to within the vectors' spare capacity; a solve never
//! allocates links or particles beyond its shares by more than one round of splits that the
//! estimate admitted.

use super::irradiance::{Directional, Linear};
use super::{Solver, SolverParams};
use crate::radiosity::hierarchy::{Node, NodeId};
use crate::radiosity::links::Link;
use crate::radiosity::particles::{Deposit, Placed};
use crate::Rgb;
use glam::Vec3;

/// The default limit where `/proc/meminfo` cannot be read, and the most the default takes.
pub const DEFAULT_MEMORY_LIMIT: u64 = 1 << 30;

/// The default takes at most this fraction of the machine's memory (shared with renders,
/// display threads and other programs).
const RAM_FRACTION: u64 = 4;

/// The default memory limit: a quarter of the machine's memory (`MemTotal` of
/// `/proc/meminfo`), at most [`DEFAULT_MEMORY_LIMIT`], which is also the fallback.
pub fn default_memory_limit() -> u64 {
    let total = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("MemTotal:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        })
        .map(|kb| kb.saturating_mul(1024));
    match total {
        Some(t) if t > 0 => (t / RAM_FRACTION).min(DEFAULT_MEMORY_LIMIT),
        _ => DEFAULT_MEMORY_LIMIT,
    }
}

/// Bytes one node costs: the hierarchy's node, every per-node array of the solver, and the
/// snapshot's copy with its four corner values per side, counted twice: with direct light at
/// render time a snapshot also holds the reflected light without it (`Snapshot`'s indirect
/// part), and building it takes about as much again in temporaries (`solver::direct`).
pub(super) const NODE_BYTES: usize = std::mem::size_of::<Node>()
    + 4 * std::mem::size_of::<[Rgb; 2]>() // b, leaf_irr, part_irr, part_leaf
    + 2 * std::mem::size_of::<Linear>() // irr, gathered
    + 2 * std::mem::size_of::<Directional>() // dir_irr, dir_gathered
    + 2 * std::mem::size_of::<[Rgb; 3]>() // moment, b1
    + std::mem::size_of::<Vec3>() // normal
    + std::mem::size_of::<[f32; 2]>() // cover_scale
    + 2 // splittable, deposit_mark
    + std::mem::size_of::<u32>() // offsets
    + 2 * (2 * std::mem::size_of::<[Rgb; 2]>() // snapshot node
        + std::mem::size_of::<[[Rgb; 4]; 2]>()); // snapshot corners

/// Bytes one link costs without its blockers (each a `NodeId`).
pub(super) const LINK_BYTES: usize = std::mem::size_of::<Link>();

/// Bytes one particle event costs: its record, its evaluated copy, its placement entry.
pub(super) const DEPOSIT_BYTES: usize = std::mem::size_of::<Deposit>()
    + std::mem::size_of::<Placed>()
    + std::mem::size_of::<(u32, u32, NodeId)>();

/// Events per particle assumed before any were shot (an arrival and a couple of stores).
const DEFAULT_EVENTS_PER_PARTICLE: f64 = 3.0;

impl SolverParams {
    /// The bytes refinement may hold in nodes and links.
    fn link_share(&self) -> u64 {
        self.memory_limit / 2
    }

    /// The bytes the particles may hold.
    fn particle_share(&self) -> u64 {
        self.memory_limit / 2
    }
}

impl Solver<'_> {
    /// True when refinement may run one more round of `splits` splits over the links
    /// `sets` (those kept and those pending) within its share of the memory limit; else
    /// records the warning (once) and returns false. Called by refinement before it
    /// subdivides.
    pub(super) fn refinement_fits(&mut self, sets: &[&[Link]], splits: usize) -> bool {
        let links: usize = sets.iter().map(|s| s.len()).sum();
        let blockers: usize = sets
            .iter()
            .flat_map(|s| s.iter())
            .map(|l| l.blockers.len())
            .sum();
        let per_link = LINK_BYTES + blockers / links.max(1) * std::mem::size_of::<NodeId>();
        let now = self.h.len() * NODE_BYTES + links * per_link;
        // A split gives a node up to four children, and its link up to four (a self-link's
        // sixteen are rare and short-lived).
        let next = splits * 4 * (NODE_BYTES + per_link);
        let share = self.params.link_share();
        if (now + next) as u64 <= share {
            return true;
        }
        self.warn_once(format!(
            "budget reached: refinement stopped at {} nodes and {links} links (about {} MiB of \
             the {} MiB the memory limit leaves them); the solution is coarser than \
             --eps/--min-area ask (raise --memory-limit for a finer one)",
            self.h.len(),
            now >> 20,
            share >> 20
        ));
        false
    }

    /// The most particles the links may hold within their share of the memory limit, from
    /// the events per particle seen so far.
    pub(super) fn particle_budget(&self) -> u64 {
        let per = self
            .particles
            .as_ref()
            .map(|p| p.events_per_particle())
            .filter(|e| e.is_finite() && *e >= 1.0)
            .unwrap_or(DEFAULT_EVENTS_PER_PARTICLE);
        let bytes = per * DEPOSIT_BYTES as f64;
        (self.params.particle_share() as f64 / bytes).max(1.0) as u64
    }

    /// Adds `w` to the statistics' warnings unless a warning with the same first words is
    /// there.
    pub(super) fn warn_once(&mut self, w: String) {
        let key: String = w.split_whitespace().take(3).collect::<Vec<_>>().join(" ");
        let dup = self.stats.warnings.iter().any(|x| x.starts_with(&key));
        if !dup {
            self.stats.warnings.push(w);
        }
    }
}
