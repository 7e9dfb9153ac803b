//! The render cache (Walter, Drettakis & Parker 1999; Walter, Drettakis & Greenberg 2002):
//! a cloud of shaded points reprojected every frame, so that the display runs at its own
//! rate while new samples trickle in.
//!
//! A frame: bring an eighth of the points on the image up to the latest snapshot (diffuse
//! ones by a lookup, no ray; view-dependent ones are marked stale); evict the points that
//! reached the maximum age; project the points into a z-buffer; drop points much farther
//! than their 3x3 neighbourhood (seen through a gap); build the priority image (empty
//! pixels, old points, view-dependent points under motion, and pixels that open up under
//! the camera extrapolated one frame ahead); shade the frame's sample budget at the
//! highest-priority pixels (jittered inside the pixel) and insert the results straight into
//! the z-buffer, each replacing the point its pixel shows, else taking free capacity, else
//! the oldest point's slot; then fill the holes, with the 3x3 weighted filter (4 centre, 2
//! edge, 1 corner) where a neighbour has a point and the 7x7 prefilter where none has.
//!
//! Invariants: the cache holds at most `capacity` points; a point's colour is either a
//! lookup of the snapshot its stamp names (diffuse) or a traced sample (view dependent),
//! and a snapshot reaches every point on the image within `RECOLOUR_FRAMES` frames of its
//! coming or of the point's showing (twice that after an eviction moved it); a z-buffer
//! entry's copy of its point's age (and the colour plane's of its colour) is that point's
//! as of this frame; nothing here knows of the solver beyond the [`Snapshot`]. Given the
//! same frames, cameras, snapshots and seed, the images are identical whatever the pool's
//! size (the budget is chosen by histograms and a hash, samples use per-pixel streams, and
//! the parallel passes write disjoint pixels).

use crate::radiosity::Snapshot;
use crate::render::full::{FirstHit, FullStats, Shader};
use crate::render::CameraRig;
use crate::sampling::Rng;
use crate::Rgb;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};

/// Points older than this (frames) are evicted.
pub const MAX_AGE: u32 = 240;
/// A point farther than the 3x3 neighbourhood's mean depth by this fraction is culled.
const DEPTH_TOLERANCE: f32 = 0.1;
/// Cache capacity relative to the pixel count.
const CAPACITY_FACTOR: f32 = 1.25;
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

/// The level of a pixel's priority: the age of its point over [`MAX_AGE`] (at most 0.99),
/// a half more for a view-dependent point under a moving camera; for an empty pixel, the
/// frames since its last sample saw nothing (background) on the same scale, or
/// [`URGENT`] if it was never sampled; and at least [`PREDICTED`]'s level for a pixel
/// about to open under the moving camera (`covered` false; a still camera predicts only
/// the background, which would take the whole budget). `point` and `tag` are the pixel's
/// [`RenderCache::zbuf`] and [`RenderCache::zage`] entries, `seen` the frame of its last
/// sample. The cases are computed alike and one kept, with no branch, no table and no
/// float, so that the pass over the pixels vectorises: branching on the pixel's emptiness
/// mispredicted at every hole's edge, and levels looked up from a table kept the pass
/// scalar (with the prediction and the choice, the priority took 3.4-4.2 ms of a frame
/// along a walk forward on two threads, and takes 2.0-2.2 with this and the prediction's
/// spare flag).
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

/// Priority levels per 16 frames of age.
const LEVELS_PER_16_FRAMES: u32 = 273;
const _: () = assert!(LEVELS_PER_16_FRAMES * MAX_AGE == 16 * (PRIORITY_LEVELS as u32 - 1));

/// What a frame did.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct FrameStats {
    /// Points in the cache.
    pub points: usize,
    /// Pixels that received a point before culling.
    pub projected: usize,
    /// Points removed by the depth cull.
    pub culled: usize,
    /// Pixels filled by interpolation.
    pub filled: usize,
    /// Pixels left empty (background colour).
    pub empty: usize,
    /// Samples requested (the budget) and traced.
    pub requested: usize,
    /// Samples shaded this frame.
    pub traced: usize,
    /// Fraction of pixels showing a point younger than [`FRESH_AGE`] frames.
    pub fresh: f64,
    /// Diffuse points recoloured from a newer snapshot.
    pub recoloured: usize,
    /// Epoch of the snapshot the frame used.
    pub epoch: u64,
    /// Where the frame's time went.
    pub ms: Phases,
}

/// Milliseconds per phase of a frame.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Phases {
    /// Recolouring, eviction and projection.
    pub project: f64,
    /// The depth cull.
    pub cull: f64,
    /// Predicted holes, the priority image and the choice of the budget.
    pub priority: f64,
    /// Shading the samples.
    pub shade: f64,
    /// Storing the new points and putting them in the z-buffer.
    pub insert: f64,
    /// Hole filling, the displayed image and the fresh count.
    pub fill: f64,
}

/// A point this young (frames) counts as fresh.
pub const FRESH_AGE: u32 = 30;

/// Which stage of the pipeline [`RenderCache::stage`] shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Stage {
    /// The displayed image (after interpolation).
    #[default]
    Final,
    /// The projected points only.
    Raw,
    /// After the depth cull.
    Culled,
    /// The priority image (grey levels).
    Priority,
}

/// The render cache of one view size.
///
/// The points are stored as a structure of arrays: the per-frame passes read positions (one
/// array per axis, so that the projection runs in vector registers) and a 16-byte record of
/// colour, birth, stamp and view dependence, not the first hits (36 bytes), which only
/// recolouring needs. A point's age is the frames since its birth on the cache's clock
/// (`RenderCache::now`), so aging costs no pass; the points born in each of the last
/// [`MAX_AGE`] frames are counted, so eviction scans the points only in a frame where some
/// expire, and `RenderCache::place` finds the oldest without a scan of ages.
pub struct RenderCache {
    width: u32,
    height: u32,
    capacity: usize,
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    /// Per point: colour, birth and view dependence, together: the projection's gather
    /// reads them for each pixel's winner, at random, and one cache line serves all three.
    look: Vec<Look>,
    /// Points born on each clock tick, by tick modulo [`MAX_AGE`].
    born_count: [usize; MAX_AGE as usize],
    /// The slots of the points born on each tick, by tick modulo [`MAX_AGE`], so that
    /// [`RenderCache::place`] finds the oldest points without a pass over all of them. An
    /// entry is stale once its point is reborn or moved back by recolouring (the point's
    /// birth then differs from the tick); a tick's list is emptied as the clock reuses it,
    /// the lists searched for victims drop their stale entries, and all are rebuilt when
    /// eviction moves the points. At most a list entry per sample and per point moved back
    /// in the last [`MAX_AGE`] frames (15 MB at 640x480 and a 5% budget); the scan of all
    /// points they replace cost 25% of the insertion along the Cornell walk.
    births: Vec<Vec<u32>>,
    hit: Vec<FirstHit>,
    /// Per point: the pixel it fell on in this frame's projection ([`NONE`]: off screen).
    pix: Vec<u32>,
    /// Epoch of the latest snapshot.
    epoch: u64,
    /// Frames in a row whose recolouring found no stale point since that snapshot came.
    clean_turns: usize,
    /// Per pixel: the depth of the point shown, after projection and culling (infinite
    /// where none is), apart from the rest of the entry: the depth cull, the predicted
    /// holes and the hole filling's occupancy read only depths.
    depth: Vec<f32>,
    /// Per pixel: the index of the point shown ([`NONE`] where none is, with an infinite
    /// depth).
    zbuf: Vec<u32>,
    /// Per pixel: what the later passes read of the point shown, so that they read the
    /// z-buffer in order, not the points at random: its age (frames, below [`MAX_AGE`]),
    /// with [`VIEW_DEPENDENT`] set for a view-dependent one ([`tag_of`]); anything where
    /// no point is. Apart from the indices, so that the priority's arithmetic vectorises.
    zage: Vec<u16>,
    /// Per pixel: the colour of the point shown (left over where none is), apart from the
    /// rest of the entry: the priority reads the entries of every pixel and no colour, and
    /// along the Cornell walk the 12 bytes of colour in each entry were 3.7 MB of its 6.1 MB
    /// read a frame.
    zcolor: Vec<Rgb>,
    image: Vec<Rgb>,
    /// Per pixel: its priority's level (of [`PRIORITY_LEVELS`]).
    level: Vec<u16>,
    /// Per pixel: samples taken there so far (picks the next stratum).
    visits: Vec<u32>,
    /// Per pixel: the frame of its last sample, modulo 2^32 ([`NEVER`] if none): 4 bytes,
    /// as the priority and the hole filling read it at every pixel (it counts at the empty
    /// ones, half the image along the Cornell walk; a frame sampled at a tick equal to
    /// [`NEVER`], once in 2^32, reads as never sampled).
    sampled_at: Vec<u32>,
    /// Per pixel: the sum and count of the samples shaded there since the view and the
    /// snapshot last changed. A still view shows their mean, which converges to the final
    /// render (the same 4 x 4 strata); any change starts it again.
    accum: Vec<Accum>,
    /// The current still view's stamp: accumulated samples with another stamp are stale
    /// (a change of view costs no clearing pass).
    view: u32,
    /// Whether this frame's view is the previous frame's (camera and snapshot).
    still: bool,
    last_view: Option<CameraRig>,
    /// The stage images, filled only while [`RenderCache::stages`] is set.
    raw: Vec<Rgb>,
    culled: Vec<Rgb>,
    priority_image: Vec<Rgb>,
    /// Per pixel: covered by a point shown now under the predicted camera (set by
    /// [`RenderCache::predict_coverage`]; it counts only in the frame that pass ran, a moving
    /// one, though the priority reads it in every frame), and a spare flag past the last
    /// pixel for the points that land nowhere.
    covered: Vec<AtomicBool>,
    /// Scratch buffers kept between frames to reuse their allocations: the depth cull's
    /// row sums next to its bands, and the hole filling's occupancy bits (bit x of row y
    /// set when pixel (x, y) shows a point; [`Occupancy`]).
    cull_edges: Vec<RowSums>,
    occupied: Vec<u64>,
    /// Per point: replaced in place this frame (not a candidate for eviction).
    taken: Vec<bool>,
    /// The projection's per-pixel minimum of (depth bits, point index).
    zkey: Vec<u64>,
    /// The second half's, when the scatter runs on two threads.
    zkey2: Vec<u64>,
    frame: u64,
    seed: u64,
    /// Whether the depth cull runs (off only to show or measure what it removes).
    pub depth_cull: bool,
    /// Whether frames also keep the raw, culled and priority images ([`RenderCache::stage`]);
    /// off by default, as they cost a pass each.
    pub stages: bool,
}

/// Samples per pixel cycle through this many strata per axis (the final render's default).
const STRATA: u32 = 4;

/// The order a pixel's samples visit the 4 x 4 strata: the Bayer dither order, so that any
/// first k samples spread over the pixel (in row order the first four all sat in the top
/// row, and a light's edge there read as a fully lit pixel).
const BAYER: [u32; 16] = [0, 10, 2, 8, 5, 15, 7, 13, 1, 11, 3, 9, 4, 14, 6, 12];

const NONE: u32 = u32::MAX;
/// What the per-pixel passes need of a point (kept apart from its first hit, which they
/// would otherwise stream through for one byte), in 16 bytes: the projection's gather
/// reads one at random per pixel, and at 20 bytes a quarter of them straddled two cache
/// lines.
#[derive(Clone, Copy, Debug)]
struct Look {
    color: Rgb,
    /// The clock tick of its birth ([`RenderCache::now`]) modulo 2^16, which names it
    /// as ages stay below [`MAX_AGE`]; recolouring may move it back.
    born: u16,
    /// Bit 15: the colour depends on the view; bits 0-14: the low bits of the epoch of
    /// the snapshot its colour is from (looked up or traced; [`stamp_of`]).
    tag: u16,
}

/// The top bit of a 16-bit tag ([`Look`]'s and [`RenderCache::zage`]'s entries): the
/// point's colour depends on the view; the other 15 bits hold a number ([`tagged`]).
const VIEW_DEPENDENT: u16 = 1 << 15;
const _: () = assert!(std::mem::size_of::<Look>() == 16);

/// `bits` (below 2^15) with the view-dependent bit set when `vd`.
#[inline(always)]
fn tagged(bits: u16, vd: bool) -> u16 {
    debug_assert!(bits & VIEW_DEPENDENT == 0);
    bits | if vd { VIEW_DEPENDENT } else { 0 }
}

/// The number a tag holds, without its view-dependent bit.
#[inline(always)]
fn untagged(tag: u16) -> u16 {
    tag & !VIEW_DEPENDENT
}

/// Whether a tag's view-dependent bit is set.
#[inline(always)]
fn is_view_dependent(tag: u16) -> bool {
    tag & VIEW_DEPENDENT != 0
}

/// The stamp of the snapshot of `epoch`, as points keep it.
fn stamp_of(epoch: u64) -> u16 {
    untagged(epoch as u16)
}

impl Look {
    fn new(color: Rgb, born: u32, stamp: u16, vd: bool) -> Self {
        Look {
            color,
            born: born as u16,
            tag: tagged(stamp, vd),
        }
    }

    /// Frames since its birth, on the clock at tick `now`.
    #[inline(always)]
    fn age(&self, now: u32) -> u32 {
        u32::from((now as u16).wrapping_sub(self.born))
    }

    /// The clock tick of its birth, on the clock at tick `now`.
    fn born(&self, now: u32) -> u32 {
        now - self.age(now)
    }

    fn set_born(&mut self, tick: u32) {
        self.born = tick as u16;
    }

    #[inline(always)]
    fn stamp(&self) -> u16 {
        untagged(self.tag)
    }

    fn set_stamp(&mut self, stamp: u16) {
        self.tag = tagged(stamp, self.vd());
    }

    #[inline(always)]
    fn vd(&self) -> bool {
        is_view_dependent(self.tag)
    }
}

/// A shaded sample that hit a surface, on its way into the cache.
struct Sample {
    pix: u32,
    /// Shot from the camera one frame ahead (a predicted hole).
    from_next: bool,
    color: Rgb,
    hit: FirstHit,
}

/// A pixel's running sum of samples since the view last changed.
#[derive(Clone, Copy, Debug, Default)]
struct Accum {
    sum: Rgb,
    n: u32,
    /// The still view the sum belongs to.
    view: u32,
}

/// A shown point's entry in [`RenderCache::zage`]: its age (below [`MAX_AGE`]) and
/// whether it is view dependent.
#[inline(always)]
fn tag_of(age: u32, vd: bool) -> u16 {
    debug_assert!(age < MAX_AGE);
    tagged(age as u16, vd)
}

/// Rows per band of the depth cull ([`RenderCache::cull`]).
const CULL_BAND: usize = 16;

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

/// Work unit of the parallel passes over pixels and points.
const CHUNK: usize = 16 * 1024;
const NEVER: u32 = u32::MAX;

/// [`CameraRig::project`] with its constants folded and the pixel index computed: the
/// per-point passes project up to 1.25 points per pixel each frame. Its arithmetic is
/// scalar and branch-free, so that loops over arrays of coordinates run four points to a
/// vector register.
#[derive(Clone, Copy)]
struct Projector {
    eye: [f32; 3],
    forward: [f32; 3],
    /// `right` and `up` scaled to pixels at unit depth.
    right: [f32; 3],
    up: [f32; 3],
    half: [f32; 2],
    size: [f32; 2],
    width: u32,
}

impl Projector {
    fn new(rig: &CameraRig) -> Self {
        // [`floor_small`] holds to 2^22; the scene loader caps sides at 16,384.
        debug_assert!(rig.width < 1 << 22 && rig.height < 1 << 22);
        let size = Vec2::new(rig.width as f32, rig.height as f32);
        let half = 0.5 * size;
        let aspect = size.x / size.y;
        Projector {
            eye: rig.eye.to_array(),
            forward: rig.forward.to_array(),
            right: (rig.right * (half.x / (rig.tan_half * aspect))).to_array(),
            up: (rig.up * (half.y / rig.tan_half)).to_array(),
            half: half.to_array(),
            size: size.to_array(),
            width: rig.width,
        }
    }

    /// The pixel (row-major index) (x, y, z) projects to, or [`NONE`] (behind the eye, off
    /// the image, or NaN), and its depth along the view axis.
    #[inline(always)]
    fn project(&self, x: f32, y: f32, z: f32) -> (u32, f32) {
        let (e, f, r, u) = (self.eye, self.forward, self.right, self.up);
        let (dx, dy, dz) = (x - e[0], y - e[1], z - e[2]);
        let depth = dx * f[0] + dy * f[1] + dz * f[2];
        let right = dx * r[0] + dy * r[1] + dz * r[2];
        let up = dx * u[0] + dy * u[1] + dz * u[2];
        (self.pixel_at(depth, right, up), depth)
    }

    /// The pixel of the point whose offset from the eye has these dot products with
    /// `forward`, `right` and `up`, or [`NONE`].
    #[inline(always)]
    fn pixel_at(&self, depth: f32, right: f32, up: f32) -> u32 {
        let iz = 1.0 / depth;
        let sx = self.half[0] + right * iz;
        let sy = self.half[1] - up * iz;
        // NaN fails every comparison, so it lands nowhere.
        let inside =
            (depth > 0.0) & (sx >= 0.0) & (sy >= 0.0) & (sx < self.size[0]) & (sy < self.size[1]);
        // Off the image the index is discarded.
        let k = floor_small(sy)
            .wrapping_mul(self.width)
            .wrapping_add(floor_small(sx));
        if inside {
            k
        } else {
            NONE
        }
    }
}

/// Asks the processor to bring the cache line of `items[i]` in, ahead of a read, when `i`
/// is in bounds; nothing else. The projection reads the points and the keys at random, and
/// out-of-order execution alone kept too few of those misses in flight: along the Cornell
/// walk (`walk_phases`, two threads) a hint 24 pixels ahead took the gather from 2.8-3.4 ms
/// to 1.3-1.5 (a safe rewrite, the gather's loads in a loop of their own, to 1.9-2.4).
#[inline(always)]
fn prefetch<T>(items: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(item) = items.get(i) {
        // SAFETY: a prefetch is only a hint: it never faults, changes no memory the program
        // sees, and the pointer is that of an element. It is `unsafe` only as an intrinsic
        // of the SSE feature, which every x86-64 processor has.
        #[allow(unsafe_code)]
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                (item as *const T).cast(),
            );
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (items, i);
}

/// How far ahead (pixels or points) the projection's random reads are hinted ([`prefetch`]).
const AHEAD: usize = 24;

/// `v` rounded down, for `v` in [0, 2^22) (at an integer it may be one less, never below
/// 0; any other `v` gives some number). The sum `(v - 0.5) + 1.5 * 2^23` lies in
/// [2^23, 2^24), where the floats are the integers, so the addition rounds `v - 0.5` to the
/// nearest integer, and the bits past those of 1.5 * 2^23 hold it: two additions, where the
/// saturating casts cost a fifth of the projection.
#[inline(always)]
fn floor_small(v: f32) -> u32 {
    ((v - 0.5) + 12_582_912.0)
        .to_bits()
        .wrapping_sub(0x4b40_0000)
}

/// A new snapshot reaches every point on the image within this many frames
/// ([`RenderCache::recolour`]).
const RECOLOUR_FRAMES: usize = 8;
/// Points recoloured together (neighbours on the image, mostly).
const RUN: usize = 8;

/// Points projected per block: the projection fills a block's pixels and depths in vector
/// registers, then scatters them.
const BLOCK: usize = 256;

impl RenderCache {
    /// An empty cache for `width x height` frames.
    ///
    /// # Panics
    ///
    /// If either side is 0 (the commands refuse such sizes before they get here).
    pub fn new(width: u32, height: u32, seed: u64) -> Self {
        assert!(
            width > 0 && height > 0,
            "a render cache needs at least 1x1 pixels (got {width}x{height})"
        );
        let n = (width * height) as usize;
        let capacity = ((n as f32 * CAPACITY_FACTOR) as usize).max(1);
        RenderCache {
            width,
            height,
            capacity,
            // Allocated at once: growing them one frame would copy 27 MB at 640x480 (a
            // 100 ms frame).
            xs: Vec::with_capacity(capacity),
            ys: Vec::with_capacity(capacity),
            zs: Vec::with_capacity(capacity),
            look: Vec::with_capacity(capacity),
            born_count: [0; MAX_AGE as usize],
            births: vec![Vec::new(); MAX_AGE as usize],
            hit: Vec::with_capacity(capacity),
            pix: Vec::with_capacity(capacity),
            epoch: 0,
            clean_turns: 0,
            depth: vec![f32::INFINITY; n],
            zbuf: vec![NONE; n],
            zage: vec![0; n],
            zcolor: vec![Rgb::ZERO; n],
            image: vec![Rgb::ZERO; n],
            level: vec![0; n],
            visits: vec![0; n],
            sampled_at: vec![NEVER; n],
            accum: vec![Accum::default(); n],
            view: 0,
            still: false,
            last_view: None,
            raw: Vec::new(),
            culled: Vec::new(),
            priority_image: Vec::new(),
            covered: (0..=n).map(|_| AtomicBool::new(false)).collect(),
            cull_edges: Vec::new(),
            occupied: Vec::new(),
            taken: Vec::new(),
            zkey: Vec::new(),
            zkey2: Vec::new(),
            frame: 0,
            seed,
            depth_cull: true,
            stages: false,
        }
    }

    /// Points held.
    pub fn len(&self) -> usize {
        self.xs.len()
    }

    /// True when the cache holds no point.
    pub fn is_empty(&self) -> bool {
        self.xs.is_empty()
    }

    /// The clock points are born on: the frame number, offset by [`MAX_AGE`] so that a
    /// birth moved back by recolouring stays positive (it wraps after 4e9 frames).
    fn now(&self) -> u32 {
        (self.frame + MAX_AGE as u64) as u32
    }

    /// Empties pixel `k` of the z-buffer.
    fn clear_pixel(&mut self, k: usize) {
        self.depth[k] = f32::INFINITY;
        self.zbuf[k] = NONE;
    }

    /// One frame seen from `rig`, with `next` the camera extrapolated one frame ahead;
    /// `budget` samples are shaded with `shader` (built over `snapshot`).
    pub fn frame(
        &mut self,
        rig: &CameraRig,
        next: &CameraRig,
        snapshot: &Snapshot,
        shader: &Shader,
        budget: usize,
        moving: bool,
    ) -> FrameStats {
        let mut st = FrameStats {
            epoch: snapshot.epoch(),
            ..Default::default()
        };
        let mut clock = std::time::Instant::now();
        let mut lap = || {
            let now = std::time::Instant::now();
            let ms = (now - clock).as_secs_f64() * 1e3;
            clock = now;
            ms
        };
        self.still = self.last_view.as_ref() == Some(rig) && snapshot.epoch() == self.epoch;
        if !self.still {
            self.view = self.view.wrapping_add(1);
        }
        self.last_view = Some(*rig);
        if snapshot.epoch() != self.epoch {
            self.epoch = snapshot.epoch();
            self.clean_turns = 0;
        }
        // Two full turns without a stale point since the snapshot came: all are current
        // (new points are stamped with it), so the sweep stops until the next snapshot.
        if self.clean_turns < 2 * RECOLOUR_FRAMES {
            let stale;
            (st.recoloured, stale) = self.recolour(snapshot);
            self.clean_turns = if stale { 0 } else { self.clean_turns + 1 };
        }
        self.evict();
        let stale_shown;
        (st.projected, stale_shown) = self.project(rig);
        if stale_shown {
            // Recolouring skips the points off the image: one that came into view stale
            // starts the sweep again.
            self.clean_turns = 0;
        }
        st.points = self.len();
        if self.stages {
            self.raw = self.zbuf_colours();
        } else {
            // Stage images of an earlier frame would be stale.
            self.raw.clear();
            self.culled.clear();
            self.priority_image.clear();
        }
        st.ms.project = lap();
        if self.depth_cull {
            st.culled = self.cull();
        }
        if self.stages {
            self.culled = self.zbuf_colours();
        }
        st.ms.cull = lap();
        if moving {
            self.predict_coverage(rig, next);
        }
        let histogram = self.prioritise(moving);
        let pixels = self.choose(budget, &histogram, moving);
        st.requested = pixels.len();
        st.ms.priority = lap();
        let samples = self.shade(&pixels, rig, next, shader);
        st.ms.shade = lap();
        st.traced = samples.len();
        let frame = self.frame;
        let mut fresh = Vec::with_capacity(samples.len());
        for (&(pix, use_next), (c, hit)) in pixels.iter().zip(samples) {
            self.visits[pix as usize] += 1;
            self.sampled_at[pix as usize] = frame as u32;
            if self.still && !use_next {
                let a = &mut self.accum[pix as usize];
                if a.view != self.view {
                    *a = Accum {
                        sum: Rgb::ZERO,
                        n: 0,
                        view: self.view,
                    };
                }
                a.sum += c;
                a.n += 1;
            }
            if let Some(hit) = hit {
                fresh.push(Sample {
                    pix,
                    from_next: use_next,
                    color: c,
                    hit,
                });
            }
        }
        // Show this frame's samples at once (they are the freshest information): the new
        // points are first hits from this camera, visible where they land, so they go
        // straight into the z-buffer; points they replace leave it.
        let slots = self.place(fresh);
        self.splat(rig, &slots);
        st.ms.insert = lap();
        (st.filled, st.empty, st.fresh) = self.interpolate();
        st.ms.fill = lap();
        self.frame += 1;
        st
    }

    /// The displayed image, row-major.
    pub fn image(&self) -> &[Rgb] {
        &self.image
    }

    /// The image of a stage, row-major; `None` for the intermediate stages unless
    /// [`RenderCache::stages`] was set during the last frame.
    pub fn stage(&self, stage: Stage) -> Option<&[Rgb]> {
        let n = self.image.len();
        let kept = |v: &'_ Vec<Rgb>| (v.len() == n).then_some(());
        match stage {
            Stage::Final => Some(&self.image),
            Stage::Raw => kept(&self.raw).map(|_| &self.raw[..]),
            Stage::Culled => kept(&self.culled).map(|_| &self.culled[..]),
            Stage::Priority => kept(&self.priority_image).map(|_| &self.priority_image[..]),
        }
    }

    /// One frame's share of bringing the points up to `snap`: the points in every
    /// [`RECOLOUR_FRAMES`]th run of [`RUN`] points, from a phase that turns each frame, whose
    /// colour is from an older snapshot. Diffuse ones take their colour from `snap` (a
    /// lookup); view-dependent ones are aged to be sampled again soon. So a new snapshot
    /// shows in full after [`RECOLOUR_FRAMES`] frames, sprinkled over the image in runs of
    /// a few pixels; while the solver publishes a snapshot a frame, recolouring all points
    /// every frame cost a single-threaded display 10-15 ms of each frame at 640x480. (After
    /// an eviction moved points, some wait one more turn.) Points off the image in the last
    /// frame wait until they show: along the Cornell walk two thirds of the cache are
    /// points left behind, and skipping them took the lookups from 26,000 to 8,000-11,000
    /// a frame while the solver ran. Returns the points recoloured and whether any point
    /// on the image was stale.
    fn recolour(&mut self, snap: &Snapshot) -> (usize, bool) {
        let now = self.now();
        let stale = now - MAX_AGE / 2;
        let stamp = stamp_of(snap.epoch());
        let phase = (self.frame % RECOLOUR_FRAMES as u64) as usize * RUN;
        let turn = RUN * RECOLOUR_FRAMES;
        let (n, touched, moved) = self
            .hit
            .par_chunks(turn)
            .zip(self.look.par_chunks_mut(turn))
            .zip(self.pix.par_chunks(turn))
            .enumerate()
            .with_min_len(CHUNK / turn)
            .map(|(c, ((hit, look), pix))| {
                let (mut n, mut touched, mut moved) = (0, 0, Vec::new());
                let run = phase.min(look.len())..(phase + RUN).min(look.len());
                let first = c * turn + run.start;
                let points = hit[run.clone()].iter().zip(&pix[run.clone()]);
                for (i, ((hit, &k), l)) in points.zip(&mut look[run]).enumerate() {
                    // A point off the image waits: the projection reports it stale once it
                    // shows again ([`RenderCache::project`]).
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
                        // stored colour is finite ([`Occupancy::mean3`] relies on it).
                        let c = snap.smooth_radiance(hit.object, hit.side as usize, hit.uv);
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
            self.born_count[(b % MAX_AGE) as usize] -= 1;
            self.births[back].push(slot);
        }
        self.born_count[back] += moved.len();
        (n, touched > 0)
    }

    /// Drops the points reaching [`MAX_AGE`]: those born on the tick whose slot the clock
    /// now reuses. Points keep their order. A frame where none expires (the counts say so)
    /// costs nothing but emptying the tick's list of births.
    fn evict(&mut self) {
        let now = self.now();
        let slot = (now % MAX_AGE) as usize;
        // The tick's list held the points born `MAX_AGE` ticks ago: they leave now, or
        // were reborn since.
        self.births[slot].clear();
        if self.born_count[slot] == 0 {
            return;
        }
        self.born_count[slot] = 0;
        let mut kept = 0;
        for i in 0..self.len() {
            if self.look[i].age(now) >= MAX_AGE {
                continue;
            }
            if kept != i {
                self.xs[kept] = self.xs[i];
                self.ys[kept] = self.ys[i];
                self.zs[kept] = self.zs[i];
                self.look[kept] = self.look[i];
                self.hit[kept] = self.hit[i];
                self.pix[kept] = self.pix[i];
            }
            kept += 1;
        }
        self.xs.truncate(kept);
        self.ys.truncate(kept);
        self.zs.truncate(kept);
        self.look.truncate(kept);
        self.hit.truncate(kept);
        self.pix.truncate(kept);
        // The points moved: list them again.
        for b in &mut self.births {
            b.clear();
        }
        for (i, l) in self.look.iter().enumerate() {
            self.births[(l.born(now) % MAX_AGE) as usize].push(i as u32);
        }
    }

    /// Projects every point into the z-buffer (exact depth ties go to the lower index) and
    /// notes the pixel it fell on; returns the pixels covered and whether any shows a point
    /// whose colour is from an older snapshot.
    ///
    /// Points are projected in blocks of [`BLOCK`] (vectorised), then scattered. The scatter
    /// is branch-free: each pixel keeps the minimum of (depth bits, index) as one integer
    /// (positive floats order as their bits), and a point off the image goes to a spare
    /// entry past the last pixel, so the scattered loads do not wait on each other behind
    /// mispredicted branches. On a pool of two or more threads the points are split in
    /// halves, each scattered into a z-buffer of its own; the gather then takes the smaller
    /// key of the two (a minimum: the same whichever half ran first) and the winner's
    /// colour, age and view dependence, in parallel over pixels.
    fn project(&mut self, rig: &CameraRig) -> (usize, bool) {
        let n = self.zbuf.len();
        let proj = Projector::new(rig);
        let scatter = |keys: &mut Vec<u64>, first: usize, pix: &mut [u32]| {
            keys.clear();
            keys.resize(n + 1, u64::MAX);
            // A slice, so that the stores leave its pointer and length in registers.
            let keys = &mut keys[..];
            let (xs, ys, zs) = (&self.xs[first..], &self.ys[first..], &self.zs[first..]);
            let (mut ks, mut ds) = ([0u32; BLOCK], [0u32; BLOCK]);
            for (b, px) in pix.chunks_mut(BLOCK).enumerate() {
                let at = b * BLOCK;
                let m = px.len();
                for ((k, d), ((x, y), z)) in ks[..m].iter_mut().zip(&mut ds[..m]).zip(
                    xs[at..at + m]
                        .iter()
                        .zip(&ys[at..at + m])
                        .zip(&zs[at..at + m]),
                ) {
                    let (p, z) = proj.project(*x, *y, *z);
                    *k = p;
                    *d = z.to_bits();
                }
                // A point off the image ([`NONE`], above every pixel) goes to the spare entry.
                let slot_of = |k: u32| (k as usize).min(n);
                for (j, (out, (&k, &d))) in px.iter_mut().zip(ks.iter().zip(&ds)).enumerate() {
                    if j + AHEAD < m {
                        prefetch(keys, slot_of(ks[j + AHEAD]));
                    }
                    *out = k;
                    let slot = slot_of(k);
                    let key = (d as u64) << 32 | (first + at + j) as u64;
                    keys[slot] = keys[slot].min(key);
                }
            }
        };
        let len = self.len();
        let split = rayon::current_num_threads() > 1;
        let half = if split { len / 2 } else { len };
        let (pix_a, pix_b) = self.pix.split_at_mut(half);
        let (mut zkey, mut zkey2) = (
            std::mem::take(&mut self.zkey),
            std::mem::take(&mut self.zkey2),
        );
        if split {
            rayon::join(
                || scatter(&mut zkey, 0, pix_a),
                || scatter(&mut zkey2, half, pix_b),
            );
        } else {
            scatter(&mut zkey, 0, pix_a);
            zkey2.clear();
        }
        let (look, second, now) = (&self.look[..], &zkey2[..], self.now());
        let stamp = stamp_of(self.epoch);
        let (covered, stale) = self
            .zbuf
            .par_chunks_mut(CHUNK)
            .zip(self.zage.par_chunks_mut(CHUNK))
            .zip(self.zcolor.par_chunks_mut(CHUNK))
            .zip(self.depth.par_chunks_mut(CHUNK))
            .zip(zkey[..n].par_chunks(CHUNK))
            .enumerate()
            .map(|(c, ((((out, tags), colors), depth), keys))| {
                let (mut covered, mut stale) = (0, 0);
                // The smaller of pixel j's keys from the two halves.
                let merged = |j: usize| {
                    let a = keys[j];
                    second.get(c * CHUNK + j).map_or(a, |&b| a.min(b))
                };
                let pixels = out.iter_mut().zip(tags).zip(colors).zip(depth);
                for (j, (((o, tag), color), z)) in pixels.enumerate() {
                    if j + AHEAD < keys.len() {
                        // An empty pixel's key names no point, and hints nothing.
                        prefetch(look, merged(j + AHEAD) as u32 as usize);
                    }
                    let key = merged(j);
                    if key == u64::MAX {
                        *o = NONE;
                        *z = f32::INFINITY;
                    } else {
                        covered += 1;
                        let i = key as u32 as usize;
                        let l = look[i];
                        stale += (l.stamp() != stamp) as usize;
                        *o = i as u32;
                        *tag = tag_of(l.age(now), l.vd());
                        *color = l.color;
                        *z = f32::from_bits((key >> 32) as u32);
                    }
                }
                (covered, stale)
            })
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        (self.zkey, self.zkey2) = (zkey, zkey2);
        (covered, stale > 0)
    }

    /// The colour of the point each pixel shows (black where none).
    fn zbuf_colours(&self) -> Vec<Rgb> {
        let shown = self.zbuf.iter().zip(&self.zcolor);
        shown
            .map(|(&s, &c)| if s == NONE { Rgb::ZERO } else { c })
            .collect()
    }

    /// Stores new points and returns their slots. A sample shot from the current camera at
    /// a pixel that shows a point replaces that point: the sample is what the pixel sees
    /// now, and the point's slot, which projected there, stays near the same pixels as the
    /// camera moves, so the projection's scattered writes stay coherent (replacing the
    /// oldest points everywhere scrambled the slot order, and the projection ran at half
    /// its speed). The other samples take free capacity, then the oldest points (among
    /// points of one age, drawn by a per-frame hash), which leave the z-buffer.
    fn place(&mut self, fresh: Vec<Sample>) -> Vec<usize> {
        let (len, now) = (self.len(), self.now());
        let mut slots = vec![usize::MAX; fresh.len()];
        self.taken.clear();
        self.taken.resize(len, false);
        let mut homeless = Vec::new();
        for (j, f) in fresh.iter().enumerate() {
            let shown = self.zbuf[f.pix as usize];
            if !f.from_next && shown != NONE {
                slots[j] = shown as usize;
                self.taken[shown as usize] = true;
            } else {
                homeless.push(j);
            }
        }
        let free = self.capacity.saturating_sub(len).min(homeless.len());
        let mut others: Vec<usize> = (len..len + free).collect();
        let over = homeless.len() - free;
        if over > 0 {
            // Ages are below MAX_AGE: count them to find the age `t` at which the `over`
            // oldest points end, then take every older point and as many of age `t` as wanted.
            // The counts of this frame's ages, less the points replaced in place.
            let mut count: [usize; MAX_AGE as usize] =
                std::array::from_fn(|a| self.born_count[((now - a as u32) % MAX_AGE) as usize]);
            for &slot in &slots {
                if slot != usize::MAX {
                    count[self.look[slot].age(now) as usize] -= 1;
                }
            }
            let (mut older, mut t) = (0, 0);
            for a in (0..MAX_AGE as usize).rev() {
                if older + count[a] >= over {
                    t = a as u32;
                    break;
                }
                older += count[a];
            }
            // The older points and those of age `t`, from the lists of their ticks (entries
            // whose point was reborn or moved back since are stale, and a point reborn, then
            // moved back to its first tick, is listed there twice); then all the older ones
            // and as many ties as are still wanted.
            let ties = over.saturating_sub(older);
            let (mut old, mut tied) = (Vec::new(), Vec::new());
            let (look, taken) = (&self.look, &self.taken);
            for a in t..MAX_AGE {
                let tick = now - a;
                let list = &mut self.births[(tick % MAX_AGE) as usize];
                // Stale entries go for good: a point never returns to a tick but by being
                // moved back, which lists it again.
                list.retain(|&i| look[i as usize].born == tick as u16);
                let out = if a > t { &mut old } else { &mut tied };
                out.extend(list.iter().map(|&i| i as usize).filter(|&i| !taken[i]));
            }
            tied.sort_unstable();
            tied.dedup();
            // Which of the ties go is drawn by a per-frame hash: the slots of one frame's
            // samples run in pixel order, so the first in index order would take the top of
            // the image's points of that age first.
            if ties < tied.len() {
                let salt = self.frame.wrapping_mul(0x9e37_79b9_7f4a_7c15);
                tied.select_nth_unstable_by_key(ties, |&i| hash(i as u64 ^ salt));
                tied.truncate(ties);
            }
            let mut victims = old;
            victims.extend(tied);
            victims.sort_unstable();
            victims.dedup();
            // The lists agree with the birth counts: as many victims as were wanted, each once.
            debug_assert_eq!(victims.len(), over);
            debug_assert!(victims.windows(2).all(|p| p[0] < p[1]));
            for i in victims {
                others.push(i);
                let k = self.pix[i];
                if k != NONE && self.zbuf[k as usize] == i as u32 {
                    self.clear_pixel(k as usize);
                }
            }
        }
        for (&j, slot) in homeless.iter().zip(others) {
            slots[j] = slot;
        }
        // Samples beyond the capacity (more than the cache holds) are dropped.
        let mut placed = Vec::with_capacity(fresh.len());
        for (slot, f) in slots.into_iter().zip(fresh) {
            if slot == usize::MAX {
                continue;
            }
            let h = f.hit;
            let look = Look::new(f.color, now, stamp_of(self.epoch), h.view_dependent);
            if slot < self.len() {
                let old = self.look[slot].born(now);
                self.born_count[(old % MAX_AGE) as usize] -= 1;
                (self.xs[slot], self.ys[slot], self.zs[slot]) = h.point.into();
                self.look[slot] = look;
                self.hit[slot] = h;
                self.pix[slot] = NONE;
            } else {
                self.xs.push(h.point.x);
                self.ys.push(h.point.y);
                self.zs.push(h.point.z);
                self.look.push(look);
                self.hit.push(h);
                self.pix.push(NONE);
            }
            self.born_count[(now % MAX_AGE) as usize] += 1;
            self.births[(now % MAX_AGE) as usize].push(slot as u32);
            placed.push(slot);
        }
        placed
    }

    /// Puts the points in `slots` (new samples) into the z-buffer where they land: each is a
    /// first hit from `rig`, so it is what that pixel sees.
    fn splat(&mut self, rig: &CameraRig, slots: &[usize]) {
        let proj = Projector::new(rig);
        for &i in slots {
            let (k, z) = proj.project(self.xs[i], self.ys[i], self.zs[i]);
            if k == NONE {
                continue;
            }
            let k = k as usize;
            self.depth[k] = z;
            self.zbuf[k] = i as u32;
            self.zage[k] = tag_of(0, self.look[i].vd());
            self.zcolor[k] = self.look[i].color;
            self.pix[i] = k as u32;
            if self.stages {
                self.culled[k] = self.look[i].color;
            }
        }
    }

    /// Removes from the z-buffer points much farther than their neighbours' mean depth, the
    /// neighbourhood read as it was before the pass (one pass: on the depth-cull test's scene
    /// two passes leaked 4 pixels, four 5, one 2). The 3x3 sums are separable: row sums,
    /// then three of them per pixel. Bands of [`CULL_BAND`] rows run in parallel, each
    /// keeping the sums of three rows: a row's sums are taken before the row is culled,
    /// and the rows just outside each band (which another band culls) first. An image of
    /// row sums, written and read again, was 2.4 MB a frame at 640x480. Sums and counts
    /// are kept apart, as floats, and the test is arithmetic alone ([`far_points`]), so
    /// that the compiler vectorises both loops: with (sum, count) pairs and a branch per
    /// pixel the pass took 2.0 ms of a frame along a walk forward, and now takes 0.3-0.5.
    fn cull(&mut self) -> usize {
        let (w, h) = (self.width as usize, self.height as usize);
        let bands = h.div_ceil(CULL_BAND);
        // Per band: the sums of the rows above and below it (zeros off the image).
        let depth = &self.depth;
        let mut edges = std::mem::take(&mut self.cull_edges);
        edges.resize_with(2 * bands, || RowSums::zeros(w));
        edges.par_iter_mut().enumerate().for_each(|(e, sums)| {
            let (b, below) = (e / 2, e % 2 == 1);
            let y = if below {
                (b + 1) * CULL_BAND
            } else {
                (b * CULL_BAND).wrapping_sub(1)
            };
            if y < h {
                sums.of(&depth[y * w..][..w]);
            } else {
                sums.clear();
            }
        });
        let bounds = &edges[..];
        let culled = self
            .depth
            .par_chunks_mut(CULL_BAND * w)
            .zip(self.zbuf.par_chunks_mut(CULL_BAND * w))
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
            .sum();
        self.cull_edges = edges;
        culled
    }

    /// Fills holes and writes the displayed image: a still view's running mean where it
    /// has one, else the pixel's point, else the 3x3 weighted filter (4 centre, 2 edge, 1
    /// corner) over the neighbours' points, else, where no 3x3 neighbour has a point, the
    /// 7x7 mean (the prefilter). Both take only the neighbours within the depth tolerance of
    /// the nearest one, so that a hole the depth cull opened in a near surface is filled from
    /// that surface, not from what lies behind it. The holes are found from per-row
    /// occupancy bits, and the 7x7 windows (and the 3x3 ones on the image's border) visit
    /// only their pixels that show a point, found from the same bits: such a window is
    /// mostly empty (scanning every entry of the 7x7 windows cost 40 ms on a frame of a
    /// nearly empty cache); an interior 3x3 window reads its nine pixels without a branch
    /// ([`Occupancy::mean3`]). Rows run in parallel on the current pool. Returns (pixels
    /// filled, pixels left empty, the fraction of pixels fresh: showing a young point, or
    /// whose recent sample saw nothing, the background).
    fn interpolate(&mut self) -> (usize, usize, f64) {
        let (w, h) = (self.width as usize, self.height as usize);
        let occ = Occupancy::build(&self.depth, w, h, std::mem::take(&mut self.occupied));
        let (zbuf, zcolor, depth) = (&self.zbuf[..], &self.zcolor[..], &self.depth[..]);
        let zage = &self.zage[..];
        let (accum, sampled_at) = (&self.accum[..], &self.sampled_at[..]);
        let (still, view, frame) = (self.still, self.view, self.frame);
        let counts: Vec<(usize, usize, usize)> = self
            .image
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
        self.occupied = occ.into_words();
        let (filled, empty, fresh) = counts
            .into_iter()
            .fold((0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
        (filled, empty, fresh as f64 / self.zbuf.len() as f64)
    }

    /// Marks the pixels that the points shown now cover under `next` (the camera one frame
    /// ahead): the others are holes about to open. Each shown point is taken back to the
    /// world from its pixel's centre and depth, so the pass reads the z-buffer in order
    /// instead of every point (projecting all 384 k points at 640x480 again cost as much
    /// as the projection itself). Points hidden now are left out: where they would show,
    /// a hole is predicted and sampled, which costs a sample but shows nothing wrong.
    fn predict_coverage(&mut self, rig: &CameraRig, next: &CameraRig) {
        let (w, h) = (self.width as usize, self.height as usize);
        // Cleared through the exclusive borrow, as plain flags: a fill of memory.
        self.covered
            .par_chunks_mut(CHUNK)
            .for_each(|c| c.iter_mut().for_each(|a| *a.get_mut() = false));
        let ahead = Projector::new(next);
        let aspect = w as f32 / h as f32;
        let (sx, sy) = (
            2.0 * rig.tan_half * aspect / w as f32,
            2.0 * rig.tan_half / h as f32,
        );
        // Pixel (x, y) at depth z is the point `eye + z (base_y + a_x right)`, so each of
        // its coordinates under `next` (dotted with a vector v of `ahead`) is
        // `e.v + z (base_y.v + a_x right.v)`: three numbers per vector and row.
        let shift = rig.eye - next.eye;
        let v = [
            Vec3::from(ahead.forward),
            Vec3::from(ahead.right),
            Vec3::from(ahead.up),
        ];
        let (e, r) = (v.map(|v| shift.dot(v)), v.map(|v| rig.right.dot(v)));
        // Rows in parallel: marks from different rows may land on one pixel, so the marks
        // are atomic (plain stores on x86; nothing is read back until the pass is over).
        // Empty pixels have an infinite depth and land nowhere (NaN or behind), and the
        // marks that land nowhere go to the spare flag past the last pixel: a branch on
        // them mispredicted at every hole's edge.
        let covered = &self.covered[..];
        let spare = w * h;
        self.depth.par_chunks(w).enumerate().for_each(|(y, row)| {
            let b = rig.tan_half - (y as f32 + 0.5) * sy;
            let base = rig.forward + b * rig.up;
            let base = v.map(|v| base.dot(v));
            let mut ks = [0u32; BLOCK];
            for (c, zs) in row.chunks(BLOCK).enumerate() {
                for (i, (k, &z)) in ks.iter_mut().zip(zs).enumerate() {
                    let a = ((c * BLOCK + i) as f32 + 0.5) * sx - rig.tan_half * aspect;
                    let [d, right, up] = [0, 1, 2].map(|j| e[j] + z * (base[j] + a * r[j]));
                    *k = ahead.pixel_at(d, right, up);
                }
                for &k in &ks[..zs.len()] {
                    covered[(k as usize).min(spare)].store(true, Ordering::Relaxed);
                }
            }
        });
    }

    /// The priority of every pixel, as a level of [`PRIORITY_LEVELS`], in parallel over
    /// chunks of pixels; returns the pixels per level.
    fn prioritise(&mut self, moving: bool) -> Vec<usize> {
        let frame = self.frame as u32;
        let (zbuf, zage, sampled_at) = (&self.zbuf[..], &self.zage[..], &self.sampled_at[..]);
        // Four interleaved histograms: neighbours often share a level, and increments of
        // one counter in a row wait on each other. Counts of 32 bits (64 KB for the four),
        // one set per split of the pool's work rather than per chunk: a zeroed set of
        // 128 KB per chunk of 16 k pixels had been a tenth of the pass's bytes.
        let hist = self
            .level
            .par_chunks_mut(CHUNK)
            .zip(self.covered[..zbuf.len()].par_chunks_mut(CHUNK))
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
                        *level =
                            priority_level(point, tag, seen, *covered.get_mut(), frame, moving);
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
        let hist = hist.unwrap_or_else(|| vec![0; PRIORITY_LEVELS]);
        if self.stages {
            let top = (PRIORITY_LEVELS - 1) as f32;
            self.priority_image.clear();
            self.priority_image
                .extend(self.level.iter().map(|&l| Rgb::splat(l as f32 / top)));
        }
        hist
    }

    /// The `budget` highest-priority pixels, in pixel order, and whether each is sampled
    /// from the predicted camera: a pixel showing a point where the camera one frame ahead
    /// sees none (a hole about to open; `moving` says the prediction is this frame's).
    /// Priorities are ranked by their levels' histogram; within the level where the budget
    /// ends, pixels are taken by a per-frame hash, so that equal priorities spread over the
    /// image.
    fn choose(&self, budget: usize, hist: &[usize], moving: bool) -> Vec<(u32, bool)> {
        let budget = budget.min(self.level.len());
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
        let salt = self.frame.wrapping_mul(0x2545_f491_4f6c_dd1d);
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
        let (mut chosen, ties) = self.collect(t, salt, bound);
        let mut ties = if ties.len() < need {
            self.collect(t, salt, u64::MAX).1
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
        let covered = &self.covered;
        chosen
            .into_iter()
            .map(|k| {
                let k_ = k as usize;
                let opening = moving && !covered[k_].load(Ordering::Relaxed);
                (k, self.zbuf[k_] != NONE && opening)
            })
            .collect()
    }

    /// The pixels above level `t`, and those at `t` whose hash (salted) is below `bound`
    /// with their hashes, in pixel order; chunks in parallel, joined in chunk order (the
    /// same lists on any pool).
    fn collect(&self, t: u16, salt: u64, bound: u64) -> (Vec<u32>, Vec<(u64, u32)>) {
        self.level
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

    /// Shades one sample per chosen pixel, jittered to the pixel's next stratum, on the
    /// current pool; pixel k uses stream k of a per-frame seed.
    fn shade(
        &self,
        pixels: &[(u32, bool)],
        rig: &CameraRig,
        next: &CameraRig,
        shader: &Shader,
    ) -> Vec<(Rgb, Option<FirstHit>)> {
        let (w, frame, seed) = (self.width, self.frame, self.seed);
        let visits = &self.visits;
        pixels
            .par_iter()
            .map(|&(pix, use_next)| {
                let (x, y) = (pix % w, pix / w);
                let mut rng =
                    Rng::new(seed ^ frame.wrapping_mul(0x9e37_79b9_7f4a_7c15), pix as u64);
                let s = BAYER[(visits[pix as usize] % (STRATA * STRATA)) as usize];
                let off = Vec2::new(
                    ((s % STRATA) as f32 + 0.5) / STRATA as f32,
                    ((s / STRATA) as f32 + 0.5) / STRATA as f32,
                );
                let p = Vec2::new(x as f32, y as f32) + off;
                let cam = if use_next { next } else { rig };
                let mut fs = FullStats::default();
                shader.shade(cam.ray(p), &mut rng, &mut fs)
            })
            .collect()
    }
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
    /// mispredicted at the end of each loop, and took 60 ns a hole along a walk forward,
    /// where a third of the pixels are holes.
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

fn hash(mut x: u64) -> u64 {
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    x ^ (x >> 33)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Camera;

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

    /// A point's 16-bit birth gives its age and full tick across the wrap of its low bits,
    /// and its stamp and view dependence share a word without touching each other.
    #[test]
    fn a_points_birth_and_stamp_survive_their_bits_wrapping() {
        for born in [MAX_AGE, 65_530, 65_535, 65_536, 131_071, u32::MAX - MAX_AGE] {
            for age in [0, 1, 7, MAX_AGE / 2, MAX_AGE - 1] {
                let now = born + age;
                let mut l = Look::new(Rgb::ONE, born, stamp_of(0x1_fffe), true);
                assert_eq!(l.age(now), age, "born {born}, now {now}");
                assert_eq!(l.born(now), born);
                l.set_born(now - MAX_AGE / 2);
                assert_eq!(l.age(now), MAX_AGE / 2);
                assert!(l.vd());
                assert_eq!(l.stamp(), 0x7ffe);
                l.set_stamp(stamp_of(3));
                assert_eq!((l.stamp(), l.vd()), (3, true));
            }
        }
        let l = Look::new(Rgb::ONE, 5, stamp_of(u64::MAX), false);
        assert_eq!((l.stamp(), l.vd()), (0x7fff, false));
    }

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

    #[test]
    fn floor_small_rounds_down_over_the_image_range() {
        let mut rng = Rng::new(7, 0);
        for _ in 0..100_000 {
            let v = rng.next_f32() * 4096.0;
            let f = floor_small(v);
            if v.fract() == 0.0 {
                assert!(f == v as u32 || f + 1 == v as u32, "{v} -> {f}");
            } else {
                assert_eq!(f, v as u32, "{v}");
            }
        }
        assert_eq!(floor_small(0.0), 0);
        assert_eq!(floor_small(0.25), 0);
        assert_eq!(floor_small(639.999), 639);
    }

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
            let mut cache = RenderCache::new(w as u32, h as u32, 1);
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
                cache.depth[k] = z;
                if z.is_finite() {
                    cache.zbuf[k] = k as u32;
                }
            }
            let before = cache.depth.clone();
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
            let culled = cache.cull();
            assert_eq!(culled, expect.iter().filter(|&&c| c).count(), "{w}x{h}");
            assert!(
                culled > 0 || w == 1 || h == 1,
                "{w}x{h}: the far points should go"
            );
            for k in 0..n {
                let gone = before[k].is_finite() && !cache.depth[k].is_finite();
                assert_eq!(gone, expect[k], "{w}x{h}, pixel {k}");
                assert_eq!(cache.zbuf[k] == NONE, !cache.depth[k].is_finite());
            }
        }
    }

    /// The branch-free projection lands every point on the pixel of the camera's own
    /// projection, and nothing behind the eye, off the image or NaN lands anywhere.
    #[test]
    fn the_projector_agrees_with_the_camera() {
        let cam = Camera {
            eye: Vec3::new(0.5, 1.0, -3.0),
            target: Vec3::new(0.2, 0.8, 1.0),
            up: Vec3::Y,
            vfov: 50.0,
            width: 64,
            height: 48,
            exposure: 1.0,
        };
        let rig = CameraRig::new(&cam, 64, 48);
        let proj = Projector::new(&rig);
        let mut rng = Rng::new(3, 1);
        let mut landed = 0;
        for _ in 0..20_000 {
            let p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 8.0
                - Vec3::new(4.0, 4.0, 4.0);
            let (k, z) = proj.project(p.x, p.y, p.z);
            let want = rig.project(p).and_then(|(s, z)| {
                let inside = s.x >= 0.0 && s.y >= 0.0 && s.x < 64.0 && s.y < 48.0;
                inside.then_some((s.y as u32 * 64 + s.x as u32, z))
            });
            match want {
                Some((kk, zz)) => {
                    assert_eq!(k, kk, "{p}");
                    assert!((z - zz).abs() <= 1e-5 * zz.abs().max(1.0));
                    landed += 1;
                }
                None => assert_eq!(k, NONE, "{p}"),
            }
        }
        assert!(landed > 1000, "{landed}");
        for p in [
            Vec3::NAN,
            Vec3::INFINITY,
            cam.eye,
            cam.eye - (cam.target - cam.eye),
        ] {
            assert_eq!(proj.project(p.x, p.y, p.z).0, NONE, "{p}");
        }
    }
}
