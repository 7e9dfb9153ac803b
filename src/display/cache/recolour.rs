//! Recolouring: bringing the points up to the latest snapshot, a share each frame.
//!
//! Owns the sweep's state ([`Sweep`]: whether the points may still hold colours from an
//! older snapshot). Reads the points' first hits and pixels; writes their looks (colour,
//! stamp, birth) and, for the view-dependent points it ages, the birth index.
//!
//! When the snapshots leave the emitters' direct light to the renderer, a diffuse point
//! keeps the part it was shaded with ([`FirstHit::direct`]) and takes the rest from each new
//! snapshot: the light sample's noise stays the point's own, and no ray is cast.
//!
//! Invariants: a snapshot reaches every point on the image within [`RECOLOUR_FRAMES`] frames
//! of its coming or of the point's showing (twice that after an eviction moved it); a
//! recoloured diffuse point's colour is the snapshot's lookup at its first hit (plus its own
//! direct part), black where
//! that is not finite, so every stored colour is finite; a view-dependent point is never
//! recoloured by lookup, only aged (moved back to half of [`MAX_AGE`]) to be sampled again
//! soon, and the birth index follows it.

use super::point::{stamp_of, Ages, Look};
use super::{Tick, CHUNK, MAX_AGE, NONE};
use crate::radiosity::Snapshot;
use crate::render::full::FirstHit;
use crate::Rgb;
use rayon::prelude::*;

/// A new snapshot reaches every point on the image within this many frames ([`recolour`]).
pub(super) const RECOLOUR_FRAMES: usize = 8;
/// Points recoloured together (neighbours on the image, mostly).
const RUN: usize = 8;

/// Whether the sweep still runs: frames in a row whose recolouring found no stale point
/// since the latest snapshot came.
#[derive(Default)]
pub(super) struct Sweep {
    clean_turns: usize,
}

impl Sweep {
    /// Starts the sweep again: a new snapshot came, or a stale point came into view.
    pub(super) fn restart(&mut self) {
        self.clean_turns = 0;
    }

    /// Whether this frame recolours: not after two full turns without a stale point since
    /// the snapshot came (all are current then, and new points are stamped with it).
    pub(super) fn due(&self) -> bool {
        self.clean_turns < 2 * RECOLOUR_FRAMES
    }

    /// Notes a frame's recolouring, which found a stale point on the image or not.
    pub(super) fn turned(&mut self, stale: bool) {
        self.clean_turns = if stale { 0 } else { self.clean_turns + 1 };
    }
}

/// One frame's share of bringing the points up to `snap`: the points in every
/// [`RECOLOUR_FRAMES`]th run of [`RUN`] points, from a phase that turns each frame, whose
/// colour is from an older snapshot. Diffuse ones take their colour from `snap` (a
/// lookup); view-dependent ones are aged to be sampled again soon. So a new snapshot
/// shows in full after [`RECOLOUR_FRAMES`] frames, sprinkled over the image in runs of
/// a few pixels, where recolouring all points every frame, while the solver publishes a
/// snapshot a frame, took much of a single-threaded display's frame. (After an eviction
/// moved points, some wait one more turn.) Points off the image in the last frame (`pix`
/// [`NONE`]) wait until they show: along the Cornell walk two thirds of the cache are
/// points left behind, and skipping them cut the lookups by more than half while the
/// solver ran (`docs/performance.md`). Returns the points recoloured and whether any point
/// on the image was stale.
pub(super) fn recolour(
    hit: &[FirstHit],
    look: &mut [Look],
    pix: &[u32],
    ages: &mut Ages,
    snap: &Snapshot,
    tick: Tick,
) -> (usize, bool) {
    let now = tick.now;
    let stale = now - MAX_AGE / 2;
    let stamp = stamp_of(snap.epoch());
    let phase = (tick.frame % RECOLOUR_FRAMES as u64) as usize * RUN;
    let turn = RUN * RECOLOUR_FRAMES;
    let (n, touched, moved) = hit
        .par_chunks(turn)
        .zip(look.par_chunks_mut(turn))
        .zip(pix.par_chunks(turn))
        .enumerate()
        .with_min_len(CHUNK / turn)
        .map(|(c, ((hit, look), pix))| {
            let (mut n, mut touched, mut moved) = (0, 0, Vec::new());
            let run = phase.min(look.len())..(phase + RUN).min(look.len());
            let first = c * turn + run.start;
            let points = hit[run.clone()].iter().zip(&pix[run.clone()]);
            for (i, ((hit, &k), l)) in points.zip(&mut look[run]).enumerate() {
                // A point off the image waits: the projection reports it stale once it
                // shows again ([`super::project::project`]).
                if l.stamp() == stamp || k == NONE {
                    continue;
                }
                l.set_stamp(stamp);
                touched += 1;
                if l.vd() {
                    // Its colour came from rays through the old solution.
                    let born = l.born(now);
                    if born > stale {
                        moved.push((born, (first + i) as u32));
                        l.set_born(stale);
                    }
                } else {
                    // Black where the lookup is not finite, as the shader does: every
                    // stored colour is finite (the hole filling's 3x3 mean relies on it).
                    let (o, side, uv) = (hit.object, hit.side as usize, hit.uv);
                    let c = if snap.direct_at_render() {
                        hit.direct + snap.smooth_indirect(o, side, uv)
                    } else {
                        snap.smooth_radiance(o, side, uv)
                    };
                    l.color = if c.is_finite() { c } else { Rgb::ZERO };
                    n += 1;
                }
            }
            (n, touched, moved)
        })
        .reduce(
            || (0, 0, Vec::new()),
            |mut a, b| {
                a.2.extend(b.2);
                (a.0 + b.0, a.1 + b.1, a.2)
            },
        );
    let back = (stale % MAX_AGE) as usize;
    for &(b, slot) in &moved {
        ages.born_count[(b % MAX_AGE) as usize] -= 1;
        ages.births[back].push(slot);
    }
    ages.born_count[back] += moved.len();
    (n, touched > 0)
}
