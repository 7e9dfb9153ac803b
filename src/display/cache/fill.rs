//! Hole filling: the displayed image.
//!
//! Owns the displayed image and the occupancy bits ([`Occupancy`], rebuilt each frame from
//! the depths, their allocation kept). Reads every plane of the z-buffer and the pixels'
//! sample history (the frame of the last sample, the still view's running sums); writes
//! only the image.
//!
//! Invariants: a pixel shows, in this order of preference, a still view's running mean, its
//! own point, the 3x3 weighted filter (4 centre, 2 edge, 1 corner) over its neighbours'
//! points, the 7x7 mean, else black; both filters take only the neighbours within
//! [`DEPTH_TOLERANCE`] of the nearest one; every colour written is finite when the stored
//! colours are; rows are independent, so the image is the same on any pool.

use super::point::untagged;
use super::shade::History;
use super::{StillView, ZBuffer, DEPTH_TOLERANCE, FRESH_AGE, NEVER, NONE};
use crate::Rgb;
use rayon::prelude::*;

/// The occupancy bits' words ([`Occupancy`]), kept between frames to reuse their
/// allocation.
#[derive(Default)]
pub(super) struct Words(Vec<u64>);

/// Fills holes and writes the displayed image (`image`, `w` wide) in `frame`: a still
/// view's running mean where it has one, else the pixel's point, else the 3x3 weighted
/// filter (4 centre, 2 edge, 1 corner) over the neighbours' points, else, where no 3x3
/// neighbour has a point, the 7x7 mean (the prefilter). Both take only the neighbours
/// within the depth tolerance of the nearest one, so that a hole the depth cull opened in a
/// near surface is filled from that surface, not from what lies behind it. The holes are
/// found from per-row occupancy bits, and the 7x7 windows (and the 3x3 ones on the image's
/// border) visit only their pixels that show a point, found from the same bits: such a
/// window is mostly empty, and scanning every entry of the 7x7 windows made a frame of a
/// nearly empty cache many times slower; an interior 3x3 window reads its nine pixels
/// without a branch ([`Occupancy::mean3`]). Rows run in parallel on the current pool.
/// Returns (pixels filled, pixels left empty, the fraction of pixels fresh: showing a young
/// point, or whose recent sample saw nothing, the background).
pub(super) fn interpolate(
    zb: &ZBuffer,
    history: &History,
    view: &StillView,
    image: &mut [Rgb],
    words: &mut Words,
    w: usize,
    frame: u64,
) -> (usize, usize, f64) {
    let h = image.len() / w;
    let occ = Occupancy::build(&zb.depth, w, h, std::mem::take(&mut words.0));
    let (zbuf, zcolor, depth) = (&zb.point[..], &zb.color[..], &zb.depth[..]);
    let zage = &zb.tag[..];
    let (accum, sampled_at) = (&history.accum[..], &history.sampled_at[..]);
    let (still, view) = (view.still, view.stamp);
    let counts: Vec<(usize, usize, usize)> = image
        .par_chunks_mut(w)
        .enumerate()
        .map_init(Vec::new, |cols, (y, row)| {
            occ.columns(y, cols);
            let at = y * w;
            let (shown, colors) = (&zbuf[at..][..w], &zcolor[at..][..w]);
            // Every pixel takes its point's colour first, and the holes are then
            // visited from the occupancy bits: branching on each pixel's emptiness
            // mispredicted at every edge of the holes, a third of the pixels in a walk
            // forward. A pixel whose recent sample saw nothing (background) is fresh.
            let mut fresh = 0;
            let pixels = shown.iter().zip(&zage[at..][..w]).zip(colors);
            for ((px, ((&s, &tag), c)), &at) in
                row.iter_mut().zip(pixels).zip(&sampled_at[at..][..w])
            {
                *px = *c;
                let seen = at != NEVER && (frame as u32).wrapping_sub(at) < FRESH_AGE;
                let young = u32::from(untagged(tag)) < FRESH_AGE;
                fresh += if s == NONE { seen } else { young } as usize;
            }
            let (mut filled, mut empty) = (0, 0);
            for (i, mut holes) in occ.holes(y).enumerate() {
                while holes != 0 {
                    let x = 64 * i + holes.trailing_zeros() as usize;
                    holes &= holes - 1;
                    debug_assert_eq!(shown[x], NONE);
                    row[x] = match occ.fill(depth, zcolor, cols, (x, y)) {
                        Some(c) => {
                            filled += 1;
                            c
                        }
                        None => {
                            empty += 1;
                            Rgb::ZERO
                        }
                    };
                }
            }
            if still {
                for (px, a) in row.iter_mut().zip(&accum[at..][..w]) {
                    if a.view == view && a.n > 0 {
                        *px = a.sum / a.n as f32;
                    }
                }
            }
            (filled, empty, fresh)
        })
        .collect();
    words.0 = occ.into_words();
    let (filled, empty, fresh) = counts
        .into_iter()
        .fold((0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
    (filled, empty, fresh as f64 / zb.point.len() as f64)
}

/// Which pixels of the z-buffer show a point, as bits: pixel (x, y) is bit `x % 64` of
/// word `y * per_row + x / 64`.
struct Occupancy {
    words: Vec<u64>,
    per_row: usize,
    w: usize,
    h: usize,
    /// Per bit of a [`Occupancy::window`] code: its pixel's index less the window corner's.
    offsets: [usize; 64],
}

/// Per bit of a [`Occupancy::window`] code: the Manhattan distance of its pixel from the
/// window's centre.
const WINDOW_DISTANCE: [u8; 64] = {
    let mut d = [0; 64];
    let mut b = 0;
    while b < 64 {
        d[b] = ((b % 8).abs_diff(3) + (b / 8).abs_diff(3)) as u8;
        b += 1;
    }
    d
};

/// The 3x3 filter's weights by a neighbour's Manhattan distance 0, 1, 2 from the hole.
const WEIGHT3: [f32; 3] = [4.0, 2.0, 1.0];

/// The 3x3 window's bits in a [`Occupancy::window`] code: rows 2..=4 of columns 2..=4.
const WINDOW3: u64 = 0b11100 << 16 | 0b11100 << 24 | 0b11100 << 32;

/// Per byte: a word whose byte i holds bit i of it, in its lowest bit.
const SPREAD: [u64; 256] = {
    let mut t = [0; 256];
    let mut v = 0;
    while v < 256 {
        let mut i = 0;
        while i < 8 {
            t[v] |= ((v as u64 >> i) & 1) << (8 * i);
            i += 1;
        }
        v += 1;
    }
    t
};

impl Occupancy {
    /// The bits of the depth plane `depth` (`w x h`; finite where a point shows), in
    /// parallel over rows, reusing `words`' allocation.
    fn build(depth: &[f32], w: usize, h: usize, mut words: Vec<u64>) -> Self {
        let per_row = w.div_ceil(64);
        words.clear();
        words.resize(per_row * h, 0);
        words
            .par_chunks_mut(per_row)
            .zip(depth.par_chunks(w))
            .for_each(|(out, row)| {
                for (word, px) in out.iter_mut().zip(row.chunks(64)) {
                    *word = px
                        .iter()
                        .enumerate()
                        .fold(0, |m, (i, z)| m | (z.is_finite() as u64) << i);
                }
            });
        Occupancy {
            words,
            per_row,
            w,
            h,
            offsets: std::array::from_fn(|b| b % 8 * w + b / 8),
        }
    }

    /// Row `y`'s words with the bits of the pixels that show no point set (none past the
    /// row's end).
    fn holes(&self, y: usize) -> impl Iterator<Item = u64> + '_ {
        let row = &self.words[y * self.per_row..][..self.per_row];
        let tail = self.w % 64;
        row.iter().enumerate().map(move |(i, &word)| {
            let last = i + 1 == self.per_row && tail != 0;
            !word & if last { (1 << tail) - 1 } else { u64::MAX }
        })
    }

    fn into_words(self) -> Vec<u64> {
        self.words
    }

    /// The columns of the seven rows `y - 3 ..= y + 3` around row `y`, into `cols`: byte
    /// `8 + x` of the words (little-endian) holds bit r set when pixel `(x, y - 3 + r)` lies
    /// on the image and shows a point; a word of zeros pads either side. One pass per row
    /// turns the rows' bits into columns, so that a hole's window is one read
    /// ([`Occupancy::window`]), where reading seven rows' bits per hole cost most of a
    /// sparse frame's hole filling.
    fn columns(&self, y: usize, cols: &mut Vec<u64>) {
        cols.clear();
        cols.resize(8 * self.per_row + 2, 0);
        for r in 0..7 {
            let Some(yy) = (y + r).checked_sub(3).filter(|&yy| yy < self.h) else {
                continue;
            };
            let row = &self.words[yy * self.per_row..][..self.per_row];
            for (word, out) in row.iter().zip(cols[1..].chunks_mut(8)) {
                for (j, o) in out.iter_mut().enumerate() {
                    *o |= SPREAD[(word >> (8 * j)) as u8 as usize] << r;
                }
            }
        }
    }

    /// The 7x7 window around pixel x of the row whose [`Occupancy::columns`] are `cols`, as
    /// a code: bit `8 c + r` is set when pixel `(x - 3 + c, y - 3 + r)` lies on the image
    /// and shows a point (bits `8 c + 7` and those of `c` = 7 are clear). Visiting the bits
    /// in order visits the window in column order, then row order.
    #[inline]
    fn window(cols: &[u64], x: usize) -> u64 {
        // Column x - 3 is byte x + 5 of the padded words.
        let (i, off) = ((x + 5) / 8, (x + 5) % 8);
        let pair = u128::from(cols[i]) | u128::from(cols[i + 1]) << 64;
        (pair >> (8 * off)) as u64 & 0x00ff_ffff_ffff_ffff
    }

    /// The colour that fills the hole at `at` (on the row whose [`Occupancy::columns`] are
    /// `cols`): the 3x3 weighted mean (4 centre, 2 edge, 1 corner) where a 3x3 neighbour
    /// shows a point, else the 7x7 mean; `None` when no 7x7 neighbour shows one.
    #[inline]
    fn fill(&self, depth: &[f32], zcolor: &[Rgb], cols: &[u64], at: (usize, usize)) -> Option<Rgb> {
        let code = Occupancy::window(cols, at.0);
        if code & WINDOW3 != 0 {
            let (x, y) = at;
            if (1..self.w - 1).contains(&x) && (1..self.h - 1).contains(&y) {
                return Some(self.mean3(depth, zcolor, y * self.w + x));
            }
            self.window_mean(depth, zcolor, at, code & WINDOW3, |d| WEIGHT3[d])
        } else {
            self.window_mean(depth, zcolor, at, code, |_| 1.0)
        }
    }

    /// [`Occupancy::window_mean`] of the 3x3 window around the hole at pixel `k`, which
    /// lies inside the image's border and has a neighbour that shows a point, without a
    /// branch: all nine pixels are read (the hole itself and the other empty ones have an
    /// infinite depth, beyond any limit) and those past the limit add zeros, in the same
    /// order, so the colour is the same to the bit. Looping over the window's bits
    /// mispredicted at the end of each loop, and cost several times this along a walk
    /// forward, where a third of the pixels are holes (`docs/performance.md`).
    #[inline]
    fn mean3(&self, depth: &[f32], zcolor: &[Rgb], k: usize) -> Rgb {
        let w = self.w;
        // Column by column, as the bits run.
        let at = [
            k - w - 1,
            k - 1,
            k + w - 1,
            k - w,
            k,
            k + w,
            k - w + 1,
            k + 1,
            k + w + 1,
        ];
        // The window's weights, column by column: [`WEIGHT3`] by distance.
        const WEIGHT: [f32; 9] = {
            let mut w = [0.0; 9];
            let mut b = 0;
            while b < 9 {
                w[b] = WEIGHT3[(b % 3).abs_diff(1) + (b / 3).abs_diff(1)];
                b += 1;
            }
            w
        };
        let near = at.iter().fold(f32::INFINITY, |m, &k| m.min(depth[k]));
        let limit = near * (1.0 + DEPTH_TOLERANCE);
        let (mut sum, mut wsum) = (Rgb::ZERO, 0.0f32);
        for (&k, wt) in at.iter().zip(WEIGHT) {
            // A product with a zero weight, not a selection of the colour, which compiled
            // to a branch around its load. Every colour is finite (an empty pixel's is one
            // left over), so a pixel past the limit adds +0.
            let wt = if depth[k] <= limit { wt } else { 0.0 };
            sum += zcolor[k] * wt;
            wsum += wt;
        }
        sum / wsum
    }

    /// The weighted mean colour of the points in `code` (bits of the window around `at`,
    /// [`Occupancy::window`]) whose depth is within the tolerance of the nearest of them;
    /// `weight` takes the Manhattan distance from `at`. `None` when `code` is empty. The
    /// sum runs in column order, then row order.
    #[inline]
    fn window_mean(
        &self,
        depth: &[f32],
        zcolor: &[Rgb],
        (x, y): (usize, usize),
        code: u64,
        weight: impl Fn(usize) -> f32,
    ) -> Option<Rgb> {
        // The pixel of bit b, on the image whenever the bit is set, and its distance; the
        // window's corner may lie off the image, so its index wraps.
        let corner = (y * self.w + x).wrapping_sub(3 * self.w + 3);
        let pixel = |b: u32| {
            let b = b as usize;
            (
                corner.wrapping_add(self.offsets[b]),
                WINDOW_DISTANCE[b] as usize,
            )
        };
        let mut near = f32::INFINITY;
        let mut bits = code;
        while bits != 0 {
            near = near.min(depth[pixel(bits.trailing_zeros()).0]);
            bits &= bits - 1;
        }
        if !near.is_finite() {
            return None;
        }
        let limit = near * (1.0 + DEPTH_TOLERANCE);
        let (mut sum, mut wsum) = (Rgb::ZERO, 0.0f32);
        let mut bits = code;
        while bits != 0 {
            let (k, d) = pixel(bits.trailing_zeros());
            bits &= bits - 1;
            if depth[k] <= limit {
                let wt = weight(d);
                sum += zcolor[k] * wt;
                wsum += wt;
            }
        }
        (wsum > 0.0).then(|| sum / wsum)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    /// The hole filling's windows of bits give what a scan of every pixel of the window
    /// gives: the 3x3 weighted mean where a 3x3 neighbour shows a point, else the 7x7
    /// mean, each over the points within the depth tolerance of the window's nearest;
    /// on images that cross word boundaries and are narrower or shorter than a window. The
    /// holes visited are the empty pixels, and inside the border the branch-free 3x3 mean
    /// is the mean over the window's bits to the bit.
    #[test]
    fn hole_windows_agree_with_a_scan_of_the_window() {
        let mut rng = Rng::new(11, 2);
        for (w, h, density) in [(70, 9, 0.3), (130, 5, 0.05), (5, 4, 0.4), (64, 64, 0.1)] {
            let n = w * h;
            let mut depth = vec![f32::INFINITY; n];
            let mut zcolor = vec![Rgb::ZERO; n];
            for k in 0..n {
                if rng.next_f32() < density {
                    // Two surfaces, so that the tolerance splits some windows.
                    depth[k] = if rng.next_f32() < 0.5 { 1.0 } else { 3.0 } + rng.next_f32() * 0.05;
                    zcolor[k] = Rgb::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                }
            }
            let scan = |x: usize, y: usize, r: usize, weighted: bool| {
                let mut pts = Vec::new();
                for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
                    for xx in x.saturating_sub(r)..(x + r + 1).min(w) {
                        if depth[yy * w + xx].is_finite() {
                            pts.push((yy * w + xx, xx.abs_diff(x) + yy.abs_diff(y)));
                        }
                    }
                }
                let near = pts
                    .iter()
                    .map(|&(k, _)| depth[k])
                    .fold(f32::INFINITY, f32::min);
                let (mut sum, mut wsum) = (Rgb::ZERO, 0.0);
                for &(k, d) in &pts {
                    if depth[k] <= near * (1.0 + DEPTH_TOLERANCE) {
                        let wt = if weighted { [4.0, 2.0, 1.0][d] } else { 1.0 };
                        sum += zcolor[k] * wt;
                        wsum += wt;
                    }
                }
                (wsum > 0.0).then(|| sum / wsum)
            };
            let occ = Occupancy::build(&depth, w, h, Vec::new());
            let mut cols = Vec::new();
            let (mut by3, mut by7) = (0, 0);
            for y in 0..h {
                occ.columns(y, &mut cols);
                // The holes the filling visits are the empty pixels, none past the row.
                let holes: Vec<usize> = occ
                    .holes(y)
                    .enumerate()
                    .flat_map(|(i, word)| {
                        (0..64)
                            .filter(move |b| word >> b & 1 == 1)
                            .map(move |b| 64 * i + b)
                    })
                    .collect();
                let empties: Vec<usize> =
                    (0..w).filter(|&x| !depth[y * w + x].is_finite()).collect();
                assert_eq!(holes, empties, "{w}x{h}, row {y}");
                for x in 0..w {
                    if depth[y * w + x].is_finite() {
                        continue;
                    }
                    let got = occ.fill(&depth, &zcolor, &cols, (x, y));
                    // Inside the border, the branch-free 3x3 mean is the window's, to the bit.
                    let code = Occupancy::window(&cols, x) & WINDOW3;
                    if code != 0 && (1..w - 1).contains(&x) && (1..h - 1).contains(&y) {
                        let weights = |d: usize| [4.0, 2.0, 1.0][d];
                        let by_bits = occ.window_mean(&depth, &zcolor, (x, y), code, weights);
                        assert_eq!(got, by_bits, "{w}x{h} ({x}, {y})");
                    }
                    let near = scan(x, y, 1, true);
                    if near.is_some() {
                        by3 += 1;
                    } else {
                        by7 += 1;
                    }
                    let want = near.or_else(|| scan(x, y, 3, false));
                    match (got, want) {
                        (Some(a), Some(b)) => assert!(
                            (a - b).abs().max_element() < 1e-5,
                            "{w}x{h} ({x}, {y}): {a} against {b}"
                        ),
                        (a, b) => assert_eq!(a.is_some(), b.is_some(), "{w}x{h} ({x}, {y})"),
                    }
                }
            }
            assert!(by3 > 0 && by7 > 0, "{w}x{h}: {by3} {by7}");
        }
    }
}
