//! The depth cull: points seen through a gap in a nearer surface leave the z-buffer.
//!
//! Owns the cull's row sums at the bands' edges ([`Edges`], scratch kept between frames).
//! Reads and writes the z-buffer's depths and point indices only: the tags and colours of
//! a culled pixel are left over, as everywhere a pixel shows no point.
//!
//! Invariants: a point is culled exactly when it lies farther than the mean depth of its
//! 3x3 neighbours that show a point by more than [`DEPTH_TOLERANCE`], the neighbourhood
//! read as it was before the pass; a culled pixel has index [`NONE`] and an infinite depth;
//! the result does not depend on the pool's size (bands write disjoint rows).

use super::{DEPTH_TOLERANCE, NONE};
use rayon::prelude::*;

/// Rows per band of the depth cull ([`cull`]).
const CULL_BAND: usize = 16;

/// The sums of the rows just above and below each band (zeros off the image), kept between
/// frames to reuse their allocations.
#[derive(Default)]
pub(super) struct Edges(Vec<RowSums>);

/// The sums of each pixel's depth with its left and right neighbours' in `row`, into
/// `sums`, and the counts of those that show a point, into `counts` (empty pixels, of
/// infinite depth, add nothing). Counts are small integers, exact as floats, so that the
/// cull's arithmetic runs in one type and its loops vectorise.
fn row_sums(row: &[f32], sums: &mut [f32], counts: &mut [f32]) {
    let term = |z: f32| if z.is_finite() { (z, 1.0) } else { (0.0, 0.0) };
    let w = row.len();
    // (left + centre) + right, the left and right of the ends being zeros.
    let three =
        |l: (f32, f32), c: (f32, f32), r: (f32, f32)| ((l.0 + c.0) + r.0, (l.1 + c.1) + r.1);
    let zero = (0.0, 0.0);
    if w == 1 {
        (sums[0], counts[0]) = three(zero, term(row[0]), zero);
        return;
    }
    (sums[0], counts[0]) = three(zero, term(row[0]), term(row[1]));
    (sums[w - 1], counts[w - 1]) = three(term(row[w - 2]), term(row[w - 1]), zero);
    let inner = sums[1..w - 1].iter_mut().zip(&mut counts[1..w - 1]);
    let taps = row[..w - 2].iter().zip(&row[1..w - 1]).zip(&row[2..]);
    for ((s, n), ((&l, &c), &r)) in inner.zip(taps) {
        (*s, *n) = three(term(l), term(c), term(r));
    }
}

/// One row's depth sums and counts ([`row_sums`]), or zeros for a row off the image.
struct RowSums {
    sums: Vec<f32>,
    counts: Vec<f32>,
}

impl RowSums {
    fn zeros(w: usize) -> Self {
        RowSums {
            sums: vec![0.0; w],
            counts: vec![0.0; w],
        }
    }

    fn of(&mut self, row: &[f32]) {
        row_sums(row, &mut self.sums, &mut self.counts);
    }

    /// Zeros, for a row off the image.
    fn clear(&mut self) {
        self.sums.fill(0.0);
        self.counts.fill(0.0);
    }

    /// `other`'s sums, of a row of the same width, in place (a derived `clone_from`
    /// allocates).
    fn copy(&mut self, other: &RowSums) {
        self.sums.copy_from_slice(&other.sums);
        self.counts.copy_from_slice(&other.counts);
    }
}

/// Marks in `far` the pixels of `row` that show a point much farther than the mean depth
/// of the neighbours that show one, from the sums of the rows above, at and below it
/// (taken before the row's cull; the centre is in its own row's sum and is taken out).
fn far_points(row: &[f32], [above, mid, below]: [&RowSums; 3], far: &mut [bool]) {
    let sums = mid.sums.iter().zip(&above.sums).zip(&below.sums);
    let counts = mid.counts.iter().zip(&above.counts).zip(&below.counts);
    for ((f, &z), (((m, a), b), ((mn, an), bn))) in far.iter_mut().zip(row).zip(sums.zip(counts)) {
        let sum = ((m - z) + a) + b;
        let n = ((mn - 1.0) + an) + bn;
        *f = z.is_finite() & (n > 0.0) & (z > (sum / n) * (1.0 + DEPTH_TOLERANCE));
    }
}

/// Removes from the z-buffer (the `w`-wide planes `depth` and `point`) points much farther
/// than their neighbours' mean depth, the neighbourhood read as it was before the pass (one
/// pass: on the depth-cull test's scene two passes leaked 4 pixels, four 5, one 2); returns
/// the points removed. The 3x3 sums are separable: row sums, then three of them per pixel.
/// Bands of [`CULL_BAND`] rows run in parallel, each keeping the sums of three rows: a row's
/// sums are taken before the row is culled, and the rows just outside each band (which
/// another band culls) first; an image of row sums, written and read again, would double
/// the pass's memory traffic. Sums and counts are kept apart, as floats, and the test is
/// arithmetic alone ([`far_points`]), so that the compiler vectorises both loops: (sum,
/// count) pairs and a branch per pixel made the pass several times slower
/// (`docs/performance.md`).
pub(super) fn cull(depth: &mut [f32], point: &mut [u32], w: usize, edges: &mut Edges) -> usize {
    let h = depth.len() / w;
    let bands = h.div_ceil(CULL_BAND);
    // Per band: the sums of the rows above and below it (zeros off the image).
    let edges = &mut edges.0;
    edges.resize_with(2 * bands, || RowSums::zeros(w));
    let whole = &*depth;
    edges.par_iter_mut().enumerate().for_each(|(e, sums)| {
        let (b, below) = (e / 2, e % 2 == 1);
        let y = if below {
            (b + 1) * CULL_BAND
        } else {
            (b * CULL_BAND).wrapping_sub(1)
        };
        if y < h {
            sums.of(&whole[y * w..][..w]);
        } else {
            sums.clear();
        }
    });
    let bounds = &edges[..];
    depth
        .par_chunks_mut(CULL_BAND * w)
        .zip(point.par_chunks_mut(CULL_BAND * w))
        .enumerate()
        .map_init(
            || ([(); 3].map(|_| RowSums::zeros(w)), vec![false; w]),
            |([above, mid, below], far), (b, (depth, zbuf))| {
                let rows = depth.len() / w;
                above.copy(&bounds[2 * b]);
                mid.of(&depth[..w]);
                let mut culled = 0;
                for r in 0..rows {
                    if r + 1 < rows {
                        below.of(&depth[(r + 1) * w..][..w]);
                    } else {
                        below.copy(&bounds[2 * b + 1]);
                    }
                    let row = &mut depth[r * w..][..w];
                    far_points(row, [&*above, &*mid, &*below], far);
                    // The few points found are removed after the arithmetic, which
                    // then runs without a branch and vectorises.
                    let shown = &mut zbuf[r * w..][..w];
                    for ((z, s), _) in row.iter_mut().zip(shown).zip(&*far).filter(|p| *p.1) {
                        *z = f32::INFINITY;
                        *s = NONE;
                        culled += 1;
                    }
                    // Rotate: the next row's above is this row's sums, taken before its cull.
                    std::mem::swap(above, mid);
                    std::mem::swap(mid, below);
                }
                culled
            },
        )
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    /// The banded depth cull removes what a scan of each pixel's 3x3 neighbourhood, as it
    /// was before the pass, removes: on images whose heights are and are not multiples of
    /// the band, one row or one column high or wide.
    #[test]
    fn the_depth_cull_agrees_with_a_scan_of_the_neighbourhood() {
        let mut rng = Rng::new(5, 3);
        let sizes = [(37, 50), (5, 16), (8, 17), (1, 33), (40, 1), (64, 48)];
        // Two surfaces, and depths spread over [1, 3]: there a point's fate often turns on
        // a neighbour the pass culls, so only the neighbourhood as it was before the pass
        // gives the scan's answer.
        for (continuous, (w, h)) in [false, true]
            .into_iter()
            .flat_map(|c| sizes.map(|s| (c, s)))
        {
            let n = w * h;
            let mut depth = vec![f32::INFINITY; n];
            let mut point = vec![NONE; n];
            for k in 0..n {
                let r = rng.next_f32();
                let z = if r < 0.3 {
                    f32::INFINITY
                } else if continuous {
                    1.0 + 2.0 * rng.next_f32()
                } else if r < 0.8 {
                    1.0 + 0.05 * rng.next_f32()
                } else {
                    3.0 + 0.05 * rng.next_f32()
                };
                depth[k] = z;
                if z.is_finite() {
                    point[k] = k as u32;
                }
            }
            let before = depth.clone();
            let expect: Vec<bool> = (0..n)
                .map(|k| {
                    let (x, y) = (k % w, k / w);
                    let (mut sum, mut m) = (0.0, 0);
                    for yy in y.saturating_sub(1)..(y + 2).min(h) {
                        for xx in x.saturating_sub(1)..(x + 2).min(w) {
                            let z = before[yy * w + xx];
                            if (xx, yy) != (x, y) && z.is_finite() {
                                sum += z;
                                m += 1;
                            }
                        }
                    }
                    let z = before[k];
                    z.is_finite() && m > 0 && z > sum / m as f32 * (1.0 + DEPTH_TOLERANCE)
                })
                .collect();
            let culled = cull(&mut depth, &mut point, w, &mut Edges::default());
            assert_eq!(culled, expect.iter().filter(|&&c| c).count(), "{w}x{h}");
            assert!(
                culled > 0 || w == 1 || h == 1,
                "{w}x{h}: the far points should go"
            );
            for k in 0..n {
                let gone = before[k].is_finite() && !depth[k].is_finite();
                assert_eq!(gone, expect[k], "{w}x{h}, pixel {k}");
                assert_eq!(point[k] == NONE, !depth[k].is_finite());
            }
        }
    }
}
