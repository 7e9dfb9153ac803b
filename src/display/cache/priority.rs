//! The priority image and the choice of the frame's samples.
//!
//! Owns the per-pixel priority levels ([`Levels`]). Reads the z-buffer's point indices and
//! tags, the pixels' last-sample frames and the predicted coverage; writes nothing else.
//!
//! Invariants: a pixel's level is [`priority_level`] of its entries as of this frame's
//! cull; the budget is the highest levels, ties at the last level broken by a per-frame
//! hash of the pixel, so the choice is the same on any pool; the pixels chosen come in
//! pixel order, each once.

use super::point::{is_view_dependent, untagged};
use super::predict::Coverage;
use super::{hash, CHUNK, MAX_AGE, NEVER, NONE};
use crate::Rgb;
use rayon::prelude::*;

/// Priorities are ranked in this many levels (they are multiples of 1/[`MAX_AGE`] plus a
/// few constants, so the levels separate them all); pixels of one level are ordered by a
/// per-frame hash.
const PRIORITY_LEVELS: usize = 4096;
/// The priority of a pixel about to open under the moving camera.
const PREDICTED: f32 = 0.9;

/// The level of priority `p` (in [0, 1]).
#[inline]
fn level_of(p: f32) -> u16 {
    (p.clamp(0.0, 1.0) * (PRIORITY_LEVELS - 1) as f32) as u16
}

/// The level of a pixel never sampled and showing no point.
const URGENT: u16 = (PRIORITY_LEVELS - 1) as u16;

/// Priority levels per 16 frames of age.
const LEVELS_PER_16_FRAMES: u32 = 273;
const _: () = assert!(LEVELS_PER_16_FRAMES * MAX_AGE == 16 * (PRIORITY_LEVELS as u32 - 1));

/// Per pixel: its priority's level (of [`PRIORITY_LEVELS`]), as of this frame.
pub(super) struct Levels(Vec<u16>);

impl Levels {
    /// Levels for `n` pixels.
    pub(super) fn new(n: usize) -> Self {
        Levels(vec![0; n])
    }
}

/// The level of a pixel's priority: the age of its point over [`MAX_AGE`] (at most 0.99),
/// a half more for a view-dependent point under a moving camera; for an empty pixel, the
/// frames since its last sample saw nothing (background) on the same scale, or
/// [`URGENT`] if it was never sampled; and at least [`PREDICTED`]'s level for a pixel
/// about to open under the moving camera (`covered` false; a still camera predicts only
/// the background, which would take the whole budget). `point` and `tag` are the pixel's
/// z-buffer entries ([`super::ZBuffer`]), `seen` the frame of its last sample. The cases
/// are computed alike and one kept, with no branch, no table and no float, so that the
/// pass over the pixels vectorises: branching on the pixel's emptiness mispredicted at
/// every hole's edge, and levels looked up from a table kept the pass scalar, at about
/// twice the time (`docs/performance.md`).
#[inline(always)]
fn priority_level(point: u32, tag: u16, seen: u32, covered: bool, frame: u32, moving: bool) -> u16 {
    let empty = point == NONE;
    let unseen = frame.wrapping_sub(seen).min(MAX_AGE);
    let shown = u32::from(untagged(tag)).min(MAX_AGE);
    let age = if empty { unseen } else { shown };
    let vd = moving & !empty & is_view_dependent(tag);
    // `level_of(min(age / MAX_AGE + vd / 2, 0.99))` in integers (the levels per frame of
    // age are 4095 / 240 = 273 / 16): the float's clamp and conversion kept the loop
    // scalar. The test checks every age against [`level_of`].
    let scaled = (age + if vd { MAX_AGE / 2 } else { 0 }) * LEVELS_PER_16_FRAMES / 16;
    let mut l = scaled.min(u32::from(level_of(0.99)));
    if empty & (seen == NEVER) {
        l = u32::from(URGENT);
    }
    if moving & !covered {
        l = l.max(u32::from(level_of(PREDICTED)));
    }
    l as u16
}

/// The priority of every pixel into `levels`, as a level of [`PRIORITY_LEVELS`], in
/// parallel over chunks of pixels, from the z-buffer's `point` and `tag` planes, the frame
/// of each pixel's last sample (`sampled_at`) and, when `moving`, the coverage predicted
/// this frame; returns the pixels per level. The coverage is borrowed exclusively only to
/// read its flags as plain ones; nothing is written to it.
pub(super) fn prioritise(
    point: &[u32],
    tag: &[u16],
    sampled_at: &[u32],
    coverage: &mut Coverage,
    levels: &mut Levels,
    frame: u64,
    moving: bool,
) -> Vec<usize> {
    let frame = frame as u32;
    let (zbuf, zage) = (point, tag);
    // Four interleaved histograms: neighbours often share a level, and increments of
    // one counter in a row wait on each other. Counts of 32 bits (64 KB for the four),
    // one set per split of the pool's work rather than per chunk: a zeroed set of
    // 128 KB per chunk of 16 k pixels had been a tenth of the pass's bytes.
    let hist = levels
        .0
        .par_chunks_mut(CHUNK)
        .zip(coverage.pixels_mut().par_chunks_mut(CHUNK))
        .enumerate()
        .fold(
            || vec![0u32; 4 * PRIORITY_LEVELS],
            move |mut hist, (c, (out, covered))| {
                // The chunk's slices, zipped (indexing the vectors reloaded their
                // pointers at every pixel), and the coverage read as plain flags
                // (atomic loads do not vectorise): the levels first, in a loop of
                // arithmetic, then the histogram.
                let at = c * CHUNK;
                let n = out.len();
                let pixels = zbuf[at..][..n]
                    .iter()
                    .zip(&zage[at..][..n])
                    .zip(&sampled_at[at..][..n])
                    .zip(covered.iter_mut());
                for (level, (((&point, &tag), &seen), covered)) in out.iter_mut().zip(pixels) {
                    *level = priority_level(point, tag, seen, *covered.get_mut(), frame, moving);
                }
                for (j, &l) in out.iter().enumerate() {
                    hist[(j % 4) * PRIORITY_LEVELS + l as usize] += 1;
                }
                hist
            },
        )
        .reduce_with(|mut a, b| {
            a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
            a
        })
        // The four interleaved into one (a count is at most the pixels, 2^28).
        .map(|hist| {
            let (first, rest) = hist.split_at(PRIORITY_LEVELS);
            let mut sum: Vec<usize> = first.iter().map(|&n| n as usize).collect();
            for other in rest.chunks(PRIORITY_LEVELS) {
                sum.iter_mut()
                    .zip(other)
                    .for_each(|(a, &b)| *a += b as usize);
            }
            sum
        });
    hist.unwrap_or_else(|| vec![0; PRIORITY_LEVELS])
}

/// The priority image (grey levels) into `image`, reusing its allocation.
pub(super) fn paint(levels: &Levels, image: &mut Vec<Rgb>) {
    let top = (PRIORITY_LEVELS - 1) as f32;
    image.clear();
    image.extend(levels.0.iter().map(|&l| Rgb::splat(l as f32 / top)));
}

/// The `budget` highest-priority pixels, in pixel order, and whether each is sampled
/// from the predicted camera: a pixel showing a point (the z-buffer's `point` plane) where
/// the camera one frame ahead sees none (a hole about to open; `moving` says the
/// prediction is this frame's). Priorities are ranked by their levels' histogram `hist`;
/// within the level where the budget ends, pixels are taken by a hash salted by `frame`, so
/// that equal priorities spread over the image.
pub(super) fn choose(
    levels: &Levels,
    coverage: &Coverage,
    point: &[u32],
    budget: usize,
    hist: &[usize],
    frame: u64,
    moving: bool,
) -> Vec<(u32, bool)> {
    let budget = budget.min(levels.0.len());
    if budget == 0 {
        return Vec::new();
    }
    let (mut above, mut t) = (0, 0u16);
    for l in (0..PRIORITY_LEVELS).rev() {
        if above + hist[l] >= budget {
            t = l as u16;
            break;
        }
        above += hist[l];
    }
    let salt = frame.wrapping_mul(0x2545_f491_4f6c_dd1d);
    // The tie level often holds several times the pixels still needed (a third of the
    // image are predicted holes in a walk forward). Only those whose hash falls below a
    // bound are kept: the bound expects `need` plus five standard deviations of them,
    // and the smallest `need` hashes of all ties are then among them (if too few are,
    // all ties are taken again).
    let need = budget - above;
    let expect = (need as f64 + 5.0 * (need as f64).sqrt() + 16.0) / hist[t as usize] as f64;
    let bound = if expect >= 1.0 {
        u64::MAX
    } else {
        (expect * u64::MAX as f64) as u64
    };
    let (mut chosen, ties) = collect(levels, t, salt, bound);
    let mut ties = if ties.len() < need {
        collect(levels, t, salt, u64::MAX).1
    } else {
        ties
    };
    if need < ties.len() {
        ties.select_nth_unstable(need);
    }
    chosen.extend(ties[..need].iter().map(|&(_, k)| k));
    chosen.sort_unstable();
    // Read off the prediction itself, not the priority: a point old or view dependent
    // enough to rank with the predicted holes was taken for one, shot from the next
    // camera, and so never replaced; it kept its rank, and along the Cornell walk such
    // points took the budget frame after frame.
    chosen
        .into_iter()
        .map(|k| {
            let k_ = k as usize;
            let opening = moving && !coverage.covered(k_);
            (k, point[k_] != NONE && opening)
        })
        .collect()
}

/// The pixels above level `t`, and those at `t` whose hash (salted) is below `bound`
/// with their hashes, in pixel order; chunks in parallel, joined in chunk order (the
/// same lists on any pool).
fn collect(levels: &Levels, t: u16, salt: u64, bound: u64) -> (Vec<u32>, Vec<(u64, u32)>) {
    levels
        .0
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, ls)| {
            let (mut above, mut ties) = (Vec::new(), Vec::new());
            for (j, &l) in ls.iter().enumerate() {
                let k = (c * CHUNK + j) as u32;
                // Hashed whatever its level, so that the one branch per pixel (kept or
                // not) is rarely taken: branching on the level first mispredicted on
                // every other pixel where half of them tie, and cost twice the time.
                let h = hash(k as u64 ^ salt);
                if (l > t) | ((l == t) & (h <= bound)) {
                    if l > t {
                        above.push(k);
                    } else {
                        ties.push((h, k));
                    }
                }
            }
            (above, ties)
        })
        .reduce(
            || (Vec::new(), Vec::new()),
            |(mut above, mut ties), (more_above, more_ties)| {
                above.extend(more_above);
                ties.extend(more_ties);
                (above, ties)
            },
        )
}

#[cfg(test)]
mod tests {
    use super::super::point::{tag_of, VIEW_DEPENDENT};
    use super::*;

    /// The branch-free priority level is the rule's, written out with branches and floats:
    /// for points and holes, ages, samples never taken, recent and old, and a camera still,
    /// moving over a covered pixel or over one about to open; its integer scale matches the
    /// float one at every age.
    #[test]
    fn priority_levels_follow_the_rule() {
        // The rule, written with branches and divisions as it reads.
        let rule = |point: u32, tag: u16, seen: u32, covered: bool, frame: u32, moving: bool| {
            let scale = |age: u32| (age.min(MAX_AGE) as f32 / MAX_AGE as f32).min(0.99);
            let mut p = if point != NONE {
                let vd = tag & VIEW_DEPENDENT != 0;
                let age = u32::from(tag & !VIEW_DEPENDENT);
                level_of((scale(age) + if moving && vd { 0.5 } else { 0.0 }).min(0.99))
            } else if seen == NEVER {
                URGENT
            } else {
                level_of(scale(frame.wrapping_sub(seen)))
            };
            if moving && !covered {
                p = p.max(level_of(PREDICTED));
            }
            p
        };
        let frame = 1000;
        for age in [0, 1, 29, 30, 120, 200, MAX_AGE - 1] {
            for vd in [false, true] {
                for seen in [
                    NEVER,
                    frame,
                    frame - 5,
                    frame - 239,
                    frame - 240,
                    frame - 900,
                ] {
                    for point in [NONE, 0, 7] {
                        for (covered, moving) in [(false, false), (false, true), (true, true)] {
                            let tag = tag_of(age, vd);
                            assert_eq!(
                                priority_level(point, tag, seen, covered, frame, moving),
                                rule(point, tag, seen, covered, frame, moving),
                                "point {point}, age {age}, vd {vd}, seen {seen}, \
                                 covered {covered}, moving {moving}"
                            );
                        }
                    }
                }
            }
        }
        // The integer scale against the float one, at every age.
        for age in 0..MAX_AGE {
            for vd in [false, true] {
                let p = (age as f32 / MAX_AGE as f32 + if vd { 0.5 } else { 0.0 }).min(0.99);
                let got = priority_level(0, tag_of(age, vd), 0, true, frame, true);
                assert_eq!(got, level_of(p), "age {age}, vd {vd}");
            }
        }
        // The ends of the scale.
        assert_eq!(priority_level(0, tag_of(0, false), 0, true, frame, true), 0);
        assert_eq!(priority_level(NONE, 0, NEVER, true, frame, true), URGENT);
        assert_eq!(
            priority_level(0, tag_of(MAX_AGE - 1, true), 0, true, frame, true),
            level_of(0.99)
        );
    }
}
