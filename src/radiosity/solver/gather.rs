//! Gathering: the irradiance every node receives over its own links from the current
//! radiosities (Jacobi), as a [`Linear`] over an element or a [`Directional`] in a cluster.
//!
//! Invariants: reads only finished links, through `offsets` (the links sorted by receiver);
//! writes nothing but its output, one entry per node, so nodes are gathered in parallel
//! without order effects; a cluster source sends its radiosity towards the receiver, along
//! `-dir`, from side 0 only.

use super::irradiance::{dot3, Directional, Linear};
use super::Solver;
use crate::radiosity::hierarchy::Hierarchy;
use crate::radiosity::links::Link;
use crate::Rgb;
use rayon::prelude::*;

/// The radiosity a link's source sends over it, per source side: a cluster emits towards
/// the receiver, along `-dir` on average (see [`Directional`]).
#[inline]
pub(super) fn source_of(h: &Hierarchy, b: &[[Rgb; 2]], b1: &[[Rgb; 3]], l: &Link) -> [Rgb; 2] {
    let s = l.src.index();
    if h.node(l.src).is_cluster() {
        [(b[s][0] - dot3(&b1[s], l.dir)).max(Rgb::ZERO), Rgb::ZERO]
    } else {
        b[s]
    }
}

impl Solver<'_> {
    /// Gathers irradiance over every link from the current radiosities. Part of
    /// [`Solver::iterate`], public for benchmarks.
    pub fn gather(&mut self) {
        let (lin, dir) = self.gather_from(&self.b, &self.b1);
        self.gathered = lin;
        self.dir_gathered = dir;
    }

    /// Irradiance gathered at every node from radiosities `b` (and cluster exitance slopes
    /// `b1`).
    pub(super) fn gather_from(
        &self,
        b: &[[Rgb; 2]],
        b1: &[[Rgb; 3]],
    ) -> (Vec<Linear>, Vec<Directional>) {
        let (links, offsets, h) = (&self.links, &self.offsets, &self.h);
        (0..self.h.len())
            .into_par_iter()
            .map(|n| {
                crate::sched::yield_point();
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
                if !recv_cluster {
                    acc.limit_to_non_negative();
                }
                (acc, dacc)
            })
            .unzip()
    }
}
