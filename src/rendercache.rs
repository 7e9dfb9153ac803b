//! The render cache (Walter, Drettakis & Parker 1999; Walter, Drettakis & Greenberg 2002):
//! a cloud of shaded points reprojected every frame, so that the display runs at its own
//! rate while new samples trickle in.
//!
//! A frame: recolour diffuse points from a new snapshot (a lookup, no ray) and mark
//! view-dependent ones stale; age every point and evict the oldest; project the points into
//! a z-buffer; drop points much farther than their 3x3 neighbourhood (seen through a gap);
//! build the priority image (empty pixels, old points, view-dependent points under motion,
//! and pixels that open up under the camera extrapolated one frame ahead); shade the frame's
//! sample budget at the highest-priority pixels (jittered inside the pixel) and insert the
//! results, replacing the oldest points, straight into the z-buffer; then fill the holes,
//! with the 3x3 weighted filter (4 centre, 2 edge, 1 corner) where a neighbour has a point
//! and the 7x7 prefilter where none has.
//!
//! Invariants: the cache holds at most `capacity` points; a point's colour is either a lookup
//! of the snapshot it was last recoloured from (diffuse) or a traced sample (view
//! dependent); a z-buffer entry's copy of its point's colour and age is that point's as of
//! this frame; nothing here knows of the solver beyond the [`Snapshot`]. Given the same
//! frames, cameras, snapshots and seed, the images are identical whatever the pool's size
//! (the budget is chosen by histograms and a hash, samples use per-pixel streams, and the
//! parallel passes write disjoint pixels).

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
    /// Diffuse points recoloured from a new snapshot.
    pub recoloured: usize,
    /// Epoch of the snapshot the frame used.
    pub epoch: u64,
    /// Where the frame's time went.
    pub ms: Phases,
}

/// Milliseconds per phase of a frame.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Phases {
    /// Recolouring, aging, eviction and projection.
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
/// The points are stored as a structure of arrays: the per-frame passes read positions and
/// a 20-byte record of colour, age and view dependence, not the first hits (36 bytes),
/// which only recolouring needs.
pub struct RenderCache {
    width: u32,
    height: u32,
    capacity: usize,
    pos: Vec<Vec3>,
    /// Per point: colour, age and view dependence, together: the projection's gather reads
    /// them for each pixel's winner, at random, and one cache line serves all three.
    look: Vec<Look>,
    hit: Vec<FirstHit>,
    /// Per point: the pixel it fell on in this frame's projection ([`NONE`]: off screen).
    pix: Vec<u32>,
    /// Epoch of the snapshot the diffuse points were last recoloured from.
    epoch: u64,
    /// Per pixel: the point shown, after projection and culling, with what the later
    /// passes read of it (so that they read the z-buffer in order, not the points at
    /// random).
    zbuf: Vec<Shown>,
    image: Vec<Rgb>,
    priority: Vec<f32>,
    /// Per pixel: samples taken there so far (picks the next stratum).
    visits: Vec<u32>,
    /// Per pixel: the frame of its last sample ([`NEVER`] if none).
    sampled_at: Vec<u64>,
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
    /// Scratch buffers kept between frames to reuse their allocations: the predicted
    /// camera's coverage, the depth cull's row sums, the hole filling's tile counts.
    covered: Vec<AtomicBool>,
    row_sums: Vec<(f32, i32)>,
    tiles: Vec<u32>,
    /// Per point: replaced in place this frame (not a candidate for eviction).
    taken: Vec<bool>,
    /// The projection's per-pixel minimum of (depth bits, point index).
    zkey: Vec<u64>,
    /// The second half's, when the scatter runs on two threads.
    zkey2: Vec<u64>,
    /// Points per age after this frame's aging.
    age_count: [usize; MAX_AGE as usize],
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
/// would otherwise stream through for one byte).
#[derive(Clone, Copy, Debug)]
struct Look {
    color: Rgb,
    age: u32,
    /// The colour depends on the view.
    vd: bool,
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

/// A pixel's entry in the z-buffer.
#[derive(Clone, Copy, Debug)]
struct Shown {
    /// Depth along the view axis (infinite when empty).
    z: f32,
    /// The point's index ([`NONE`] when empty).
    point: u32,
    color: Rgb,
    age: u32,
    view_dependent: bool,
}

impl Shown {
    const EMPTY: Shown = Shown {
        z: f32::INFINITY,
        point: NONE,
        color: Rgb::ZERO,
        age: 0,
        view_dependent: false,
    };
}

/// Side of the square tiles whose point counts let hole filling skip large empty areas.
const TILE: usize = 8;

/// Work unit of the parallel passes over pixels and points.
const CHUNK: usize = 16 * 1024;
const NEVER: u64 = u64::MAX;

/// [`CameraRig::project`] with its constants folded and the pixel index computed: the
/// per-point passes project up to 1.25 points per pixel each frame.
#[derive(Clone, Copy)]
struct Projector {
    eye: Vec3,
    forward: Vec3,
    /// `right` and `up` scaled to pixels at unit depth.
    right: Vec3,
    up: Vec3,
    half: Vec2,
    size: Vec2,
    width: usize,
}

impl Projector {
    fn new(rig: &CameraRig) -> Self {
        let size = Vec2::new(rig.width as f32, rig.height as f32);
        let half = 0.5 * size;
        let aspect = size.x / size.y;
        Projector {
            eye: rig.eye,
            forward: rig.forward,
            right: rig.right * (half.x / (rig.tan_half * aspect)),
            up: rig.up * (half.y / rig.tan_half),
            half,
            size,
            width: rig.width as usize,
        }
    }

    /// The pixel (row-major index) `p` projects to, and its depth along the view axis.
    #[inline]
    fn pixel(&self, p: Vec3) -> Option<(usize, f32)> {
        let d = p - self.eye;
        let z = d.dot(self.forward);
        // Behind the eye, or NaN.
        if z.is_nan() || z <= 0.0 {
            return None;
        }
        let iz = 1.0 / z;
        let x = self.half.x + d.dot(self.right) * iz;
        let y = self.half.y - d.dot(self.up) * iz;
        // NaN fails every comparison, so it lands nowhere.
        (x >= 0.0 && y >= 0.0 && x < self.size.x && y < self.size.y)
            .then(|| (y as usize * self.width + x as usize, z))
    }
}

impl RenderCache {
    /// An empty cache for `width x height` frames.
    pub fn new(width: u32, height: u32, seed: u64) -> Self {
        let n = (width * height) as usize;
        RenderCache {
            width,
            height,
            capacity: ((n as f32 * CAPACITY_FACTOR) as usize).max(1),
            pos: Vec::new(),
            look: Vec::new(),
            hit: Vec::new(),
            pix: Vec::new(),
            epoch: 0,
            zbuf: vec![Shown::EMPTY; n],
            image: vec![Rgb::ZERO; n],
            priority: vec![0.0; n],
            visits: vec![0; n],
            sampled_at: vec![NEVER; n],
            accum: vec![Accum::default(); n],
            view: 0,
            still: false,
            last_view: None,
            raw: Vec::new(),
            culled: Vec::new(),
            priority_image: Vec::new(),
            covered: Vec::new(),
            row_sums: Vec::new(),
            tiles: Vec::new(),
            taken: Vec::new(),
            zkey: Vec::new(),
            zkey2: Vec::new(),
            age_count: [0; MAX_AGE as usize],
            frame: 0,
            seed,
            depth_cull: true,
            stages: false,
        }
    }

    /// Points held.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when the cache holds no point.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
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
            st.recoloured = self.recolour(snapshot);
            self.epoch = snapshot.epoch();
        }
        self.age_and_evict();
        st.projected = self.project(rig);
        st.points = self.pos.len();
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
        self.prioritise(moving);
        let pixels = self.choose(budget);
        st.requested = pixels.len();
        st.ms.priority = lap();
        let samples = self.shade(&pixels, rig, next, shader);
        st.ms.shade = lap();
        st.traced = samples.len();
        let frame = self.frame;
        let mut fresh = Vec::with_capacity(samples.len());
        for (&(pix, use_next), (c, hit)) in pixels.iter().zip(samples) {
            self.visits[pix as usize] += 1;
            self.sampled_at[pix as usize] = frame;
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

    /// Diffuse points take their colour from `snap` (a lookup per point, in parallel over
    /// chunks of points: on a new snapshot this was the slowest pass of a frame);
    /// view-dependent ones are aged to be sampled again soon. Returns the points recoloured.
    fn recolour(&mut self, snap: &Snapshot) -> usize {
        self.hit
            .par_chunks(CHUNK)
            .zip(self.look.par_chunks_mut(CHUNK))
            .map(|(hit, look)| {
                let mut n = 0;
                for (hit, l) in hit.iter().zip(look) {
                    if l.vd {
                        // Its colour came from rays through the old solution.
                        l.age = l.age.max(MAX_AGE / 2);
                    } else {
                        l.color = snap.smooth_radiance(hit.object, hit.side as usize, hit.uv);
                        n += 1;
                    }
                }
                n
            })
            .sum()
    }

    /// Ages every point, drops those reaching [`MAX_AGE`] and counts the others by age
    /// (for [`RenderCache::place`]).
    fn age_and_evict(&mut self) {
        self.age_count = [0; MAX_AGE as usize];
        let mut kept = 0;
        for i in 0..self.pos.len() {
            let age = self.look[i].age + 1;
            if age >= MAX_AGE {
                continue;
            }
            if kept != i {
                self.pos[kept] = self.pos[i];
                self.look[kept] = self.look[i];
                self.hit[kept] = self.hit[i];
                self.pix[kept] = self.pix[i];
            }
            self.look[kept].age = age;
            self.age_count[age as usize] += 1;
            kept += 1;
        }
        self.pos.truncate(kept);
        self.look.truncate(kept);
        self.hit.truncate(kept);
        self.pix.truncate(kept);
    }

    /// Projects every point into the z-buffer (exact depth ties go to the lower index) and
    /// notes the pixel it fell on; returns the pixels covered.
    ///
    /// The scatter is branch-free: each pixel keeps the minimum of (depth bits, index) as
    /// one integer (positive floats order as their bits), so the scattered loads do not wait
    /// on each other behind mispredicted branches (a compare and branch per point spent half
    /// the pass stalled on those loads). On a pool of two or more threads the points are
    /// split in halves, each scattered into a z-buffer of its own; the gather then takes
    /// the smaller key of the two (a minimum: the same whichever half ran first) and the
    /// winner's colour, age and view dependence, in parallel over pixels.
    fn project(&mut self, rig: &CameraRig) -> usize {
        let n = self.zbuf.len();
        let proj = Projector::new(rig);
        let scatter = |keys: &mut Vec<u64>, pos: &[Vec3], pix: &mut [u32], first: usize| {
            keys.clear();
            keys.resize(n, u64::MAX);
            for (i, (p, px)) in pos.iter().zip(pix).enumerate() {
                *px = match proj.pixel(*p) {
                    Some((k, z)) => {
                        let key = (z.to_bits() as u64) << 32 | (first + i) as u64;
                        keys[k] = keys[k].min(key);
                        k as u32
                    }
                    None => NONE,
                };
            }
        };
        let split = rayon::current_num_threads() > 1;
        let half = if split {
            self.pos.len() / 2
        } else {
            self.pos.len()
        };
        let (pos_a, pos_b) = self.pos.split_at(half);
        let (pix_a, pix_b) = self.pix.split_at_mut(half);
        let (zkey, zkey2) = (&mut self.zkey, &mut self.zkey2);
        if split {
            rayon::join(
                || scatter(zkey, pos_a, pix_a, 0),
                || scatter(zkey2, pos_b, pix_b, half),
            );
        } else {
            scatter(zkey, pos_a, pix_a, 0);
            zkey2.clear();
        }
        let look = &self.look;
        let second = &self.zkey2;
        self.zbuf
            .par_chunks_mut(CHUNK)
            .zip(self.zkey.par_chunks(CHUNK))
            .enumerate()
            .map(|(c, (out, keys))| {
                let mut covered = 0;
                for (j, (o, &key)) in out.iter_mut().zip(keys).enumerate() {
                    let key = second.get(c * CHUNK + j).map_or(key, |&b| key.min(b));
                    *o = if key == u64::MAX {
                        Shown::EMPTY
                    } else {
                        covered += 1;
                        let i = key as u32 as usize;
                        let l = look[i];
                        Shown {
                            z: f32::from_bits((key >> 32) as u32),
                            point: i as u32,
                            color: l.color,
                            age: l.age,
                            view_dependent: l.vd,
                        }
                    };
                }
                covered
            })
            .sum()
    }

    /// The colour of the point each pixel shows (black where none).
    fn zbuf_colours(&self) -> Vec<Rgb> {
        self.zbuf.iter().map(|s| s.color).collect()
    }

    /// Stores new points and returns their slots. A sample shot from the current camera at
    /// a pixel that shows a point replaces that point: the sample is what the pixel sees
    /// now, and the point's slot, which projected there, stays near the same pixels as the
    /// camera moves, so the projection's scattered writes stay coherent (replacing the
    /// oldest points everywhere scrambled the slot order, and the projection ran at half
    /// its speed). The other samples take free capacity, then the oldest points (ties: the
    /// lowest index), which leave the z-buffer.
    fn place(&mut self, fresh: Vec<Sample>) -> Vec<usize> {
        let len = self.pos.len();
        let mut slots = vec![usize::MAX; fresh.len()];
        self.taken.clear();
        self.taken.resize(len, false);
        let mut homeless = Vec::new();
        for (j, f) in fresh.iter().enumerate() {
            let shown = self.zbuf[f.pix as usize].point;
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
            // oldest points end, then take every older point and the first ones of age `t`.
            // The counts of this frame's ages, less the points replaced in place.
            let mut count = self.age_count;
            for (&slot, f) in slots.iter().zip(&fresh) {
                if slot != usize::MAX && !f.from_next {
                    count[self.look[slot].age as usize] -= 1;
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
            let mut ties = over.saturating_sub(older);
            for i in 0..len {
                let a = self.look[i].age;
                if self.taken[i] || a < t || (a == t && ties == 0) {
                    continue;
                }
                if a == t {
                    ties -= 1;
                }
                others.push(i);
                let k = self.pix[i];
                if k != NONE && self.zbuf[k as usize].point == i as u32 {
                    self.zbuf[k as usize] = Shown::EMPTY;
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
            if slot < self.pos.len() {
                self.pos[slot] = h.point;
                self.look[slot] = Look {
                    color: f.color,
                    age: 0,
                    vd: h.view_dependent,
                };
                self.hit[slot] = h;
                self.pix[slot] = NONE;
            } else {
                self.pos.push(h.point);
                self.look.push(Look {
                    color: f.color,
                    age: 0,
                    vd: h.view_dependent,
                });
                self.hit.push(h);
                self.pix.push(NONE);
            }
            placed.push(slot);
        }
        placed
    }

    /// Puts the points in `slots` (new samples) into the z-buffer where they land: each is a
    /// first hit from `rig`, so it is what that pixel sees.
    fn splat(&mut self, rig: &CameraRig, slots: &[usize]) {
        let proj = Projector::new(rig);
        for &i in slots {
            let Some((k, z)) = proj.pixel(self.pos[i]) else {
                continue;
            };
            self.zbuf[k] = Shown {
                z,
                point: i as u32,
                color: self.look[i].color,
                age: 0,
                view_dependent: self.look[i].vd,
            };
            self.pix[i] = k as u32;
            if self.stages {
                self.culled[k] = self.look[i].color;
            }
        }
    }

    /// Removes from the z-buffer points much farther than their neighbours' mean depth, the
    /// neighbourhood read as it was before the pass (one pass: on the depth-cull test's scene
    /// two passes leaked 4 pixels, four 5, one 2). The 3x3 sums are separable: row sums
    /// first, then three of them per pixel; rows run in parallel.
    fn cull(&mut self) -> usize {
        let (w, h) = (self.width as usize, self.height as usize);
        self.row_sums.resize(w * h, (0.0, 0));
        self.zbuf
            .par_chunks(w)
            .zip(self.row_sums.par_chunks_mut(w))
            .for_each(|(row, sums)| {
                for (x, s) in sums.iter_mut().enumerate() {
                    *s = (0.0, 0);
                    for p in &row[x.saturating_sub(1)..(x + 2).min(w)] {
                        if p.point != NONE {
                            s.0 += p.z;
                            s.1 += 1;
                        }
                    }
                }
            });
        let sums = &self.row_sums;
        self.zbuf
            .par_chunks_mut(w)
            .enumerate()
            .map(|(y, row)| {
                let mut culled = 0;
                for (x, zi) in row.iter_mut().enumerate() {
                    if zi.point == NONE {
                        continue;
                    }
                    let z = zi.z;
                    // The centre is in its own row's sum: take it out.
                    let (mut sum, mut n) = (-z, -1);
                    for yy in y.saturating_sub(1)..(y + 2).min(h) {
                        let s = sums[yy * w + x];
                        sum += s.0;
                        n += s.1;
                    }
                    if n > 0 && z > (sum / n as f32) * (1.0 + DEPTH_TOLERANCE) {
                        *zi = Shown::EMPTY;
                        culled += 1;
                    }
                }
                culled
            })
            .sum()
    }

    /// Fills holes and writes the displayed image: a still view's running mean where it
    /// has one, else the pixel's point, else the 3x3 weighted filter (4 centre, 2 edge, 1
    /// corner) over the neighbours' points, else, where no 3x3 neighbour has a point, the
    /// 7x7 mean (the prefilter). Both take only the neighbours within the depth tolerance of
    /// the nearest one, so that a hole the depth cull opened in a near surface is filled from
    /// that surface, not from what lies behind it. Point counts per 8x8 tile let a pixel far
    /// inside a hole (the background) skip the 7x7 window. Rows run in parallel on the
    /// current pool. Returns (pixels filled, pixels left empty, the fraction of pixels
    /// fresh: showing a young point, or whose recent sample saw nothing, the background).
    fn interpolate(&mut self) -> (usize, usize, f64) {
        let (w, h) = (self.width as usize, self.height as usize);
        let (tw, th) = (w.div_ceil(TILE), h.div_ceil(TILE));
        self.tiles.clear();
        self.tiles.resize(tw * th, 0);
        for (y, row) in self.zbuf.chunks(w).enumerate() {
            let tiles = &mut self.tiles[(y / TILE) * tw..(y / TILE + 1) * tw];
            for (x, p) in row.iter().enumerate() {
                tiles[x / TILE] += (p.point != NONE) as u32;
            }
        }
        let (zbuf, accum, tiles, sampled_at) =
            (&self.zbuf, &self.accum, &self.tiles, &self.sampled_at);
        let (still, view, frame) = (self.still, self.view, self.frame);
        // Whether any point lies in the tiles the 7x7 window around (x, y) touches.
        let near_points = |x: usize, y: usize| {
            let (x0, x1) = (x.saturating_sub(3) / TILE, (x + 3).min(w - 1) / TILE);
            let (y0, y1) = (y.saturating_sub(3) / TILE, (y + 3).min(h - 1) / TILE);
            (y0..=y1).any(|ty| (x0..=x1).any(|tx| tiles[ty * tw + tx] > 0))
        };
        let counts: Vec<(usize, usize, usize)> = self
            .image
            .par_chunks_mut(w)
            .enumerate()
            .map(|(y, row)| {
                let (mut filled, mut empty, mut fresh) = (0, 0, 0);
                for (x, px) in row.iter_mut().enumerate() {
                    let k = y * w + x;
                    if zbuf[k].point != NONE {
                        *px = zbuf[k].color;
                        fresh += (zbuf[k].age < FRESH_AGE) as usize;
                    } else {
                        // A pixel whose recent sample saw nothing (background) is fresh.
                        let at = sampled_at[k];
                        fresh += (at != NEVER && frame - at < FRESH_AGE as u64) as usize;
                        // Weights 4, 2, 1 by the Manhattan distance 0, 1, 2.
                        let weight = |d: usize| [4.0, 2.0, 1.0][d];
                        let fill = window_mean(zbuf, w, h, (x, y), 1, weight).or_else(|| {
                            near_points(x, y)
                                .then(|| window_mean(zbuf, w, h, (x, y), 3, |_| 1.0))
                                .flatten()
                        });
                        match fill {
                            Some(c) => {
                                *px = c;
                                filled += 1;
                            }
                            None => {
                                *px = Rgb::ZERO;
                                empty += 1;
                            }
                        }
                    }
                    if still {
                        let a = accum[k];
                        if a.view == view && a.n > 0 {
                            *px = a.sum / a.n as f32;
                        }
                    }
                }
                (filled, empty, fresh)
            })
            .collect();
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
        if self.covered.len() != w * h {
            self.covered = (0..w * h).map(|_| AtomicBool::new(false)).collect();
        } else {
            self.covered
                .par_chunks(CHUNK)
                .for_each(|c| c.iter().for_each(|a| a.store(false, Ordering::Relaxed)));
        }
        let ahead = Projector::new(next);
        let aspect = w as f32 / h as f32;
        let (sx, sy) = (
            2.0 * rig.tan_half * aspect / w as f32,
            2.0 * rig.tan_half / h as f32,
        );
        // Rows in parallel: marks from different rows may land on one pixel, so the marks
        // are atomic (plain stores on x86; nothing is read back until the pass is over).
        let covered = &self.covered;
        self.zbuf.par_chunks(w).enumerate().for_each(|(y, row)| {
            let b = rig.tan_half - (y as f32 + 0.5) * sy;
            let base = rig.forward + b * rig.up;
            for (x, p) in row.iter().enumerate() {
                if p.point == NONE {
                    continue;
                }
                let a = (x as f32 + 0.5) * sx - rig.tan_half * aspect;
                let world = rig.eye + p.z * (base + a * rig.right);
                if let Some((k, _)) = ahead.pixel(world) {
                    covered[k].store(true, Ordering::Relaxed);
                }
            }
        });
    }

    /// The priority of every pixel, in parallel over chunks of pixels.
    fn prioritise(&mut self, moving: bool) {
        let frame = self.frame;
        let (zbuf, sampled_at, covered) = (&self.zbuf, &self.sampled_at, &self.covered);
        self.priority
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, out)| {
                for (j, pr) in out.iter_mut().enumerate() {
                    let k = c * CHUNK + j;
                    let p = zbuf[k];
                    *pr = if p.point == NONE {
                        // An empty pixel is urgent, unless its last sample saw nothing
                        // (background): then it ages like a point on the same scale, or it
                        // would take the budget from the scene's points.
                        let at = sampled_at[k];
                        if at == NEVER {
                            1.0
                        } else {
                            ((frame - at) as f32 / MAX_AGE as f32).min(0.99)
                        }
                    } else {
                        let vd = if moving && p.view_dependent { 0.5 } else { 0.0 };
                        (p.age as f32 / MAX_AGE as f32 + vd).min(0.99)
                    };
                    // Holes about to open under the moving camera (a still one predicts
                    // only the background, which would take the whole budget).
                    if moving && !covered[k].load(Ordering::Relaxed) {
                        *pr = pr.max(0.9);
                    }
                }
            });
        if self.stages {
            self.priority_image.clear();
            self.priority_image
                .extend(self.priority.iter().map(|&p| Rgb::splat(p.min(1.0))));
        }
    }

    /// The `budget` highest-priority pixels, in pixel order, and whether each is sampled
    /// from the predicted camera (a hole that is about to open). Priorities are ranked by a
    /// histogram of [`PRIORITY_LEVELS`] levels; within the level where the budget ends,
    /// pixels are taken by a per-frame hash, so that equal priorities spread over the image.
    fn choose(&self, budget: usize) -> Vec<(u32, bool)> {
        let budget = budget.min(self.priority.len());
        if budget == 0 {
            return Vec::new();
        }
        let level = |p: f32| (p.clamp(0.0, 1.0) * (PRIORITY_LEVELS - 1) as f32) as usize;
        let hist = self
            .priority
            .par_chunks(CHUNK)
            .map(|c| {
                let mut hist = vec![0usize; PRIORITY_LEVELS];
                for &p in c {
                    hist[level(p)] += 1;
                }
                hist
            })
            .reduce_with(|mut a, b| {
                a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
                a
            })
            .unwrap_or_default();
        let (mut above, mut t) = (0, 0);
        for l in (0..PRIORITY_LEVELS).rev() {
            if above + hist[l] >= budget {
                t = l;
                break;
            }
            above += hist[l];
        }
        let salt = self.frame.wrapping_mul(0x2545_f491_4f6c_dd1d);
        // Chunks in parallel, joined in chunk order: the same lists on any pool.
        let (mut chosen, mut ties): (Vec<u32>, Vec<(u64, u32)>) = self
            .priority
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, ps)| {
                let (mut above, mut ties) = (Vec::new(), Vec::new());
                for (j, &p) in ps.iter().enumerate() {
                    let k = (c * CHUNK + j) as u32;
                    match level(p).cmp(&t) {
                        std::cmp::Ordering::Greater => above.push(k),
                        std::cmp::Ordering::Equal => ties.push((hash(k as u64 ^ salt), k)),
                        std::cmp::Ordering::Less => {}
                    }
                }
                (above, ties)
            })
            .reduce(
                || (Vec::new(), Vec::new()),
                |mut a, b| {
                    a.0.extend(b.0);
                    a.1.extend(b.1);
                    a
                },
            );
        let need = budget - above;
        if need < ties.len() {
            ties.select_nth_unstable(need);
        }
        chosen.extend(ties[..need].iter().map(|&(_, k)| k));
        chosen.sort_unstable();
        chosen
            .into_iter()
            .map(|k| {
                let k_ = k as usize;
                (k, self.zbuf[k_].point != NONE && self.priority[k_] >= 0.9)
            })
            .collect()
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

/// The weighted mean colour of the points shown in the (2r+1)^2 window around `at`, clipped
/// to the image, whose depth is within the tolerance of the nearest point there; `weight`
/// takes the Manhattan distance. `None` when the window holds no point.
fn window_mean(
    zbuf: &[Shown],
    w: usize,
    h: usize,
    (x, y): (usize, usize),
    r: usize,
    weight: impl Fn(usize) -> f32,
) -> Option<Rgb> {
    let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
    let rows = || {
        (y.saturating_sub(r)..(y + r + 1).min(h)).map(|yy| (yy, &zbuf[yy * w + x0..yy * w + x1]))
    };
    let near = rows()
        .flat_map(|(_, row)| row.iter())
        .fold(f32::INFINITY, |a, p| a.min(p.z));
    if !near.is_finite() {
        return None;
    }
    let limit = near * (1.0 + DEPTH_TOLERANCE);
    let (mut sum, mut wsum) = (Rgb::ZERO, 0.0f32);
    for (yy, row) in rows() {
        for (i, p) in row.iter().enumerate() {
            if p.z <= limit {
                let wt = weight((x0 + i).abs_diff(x) + yy.abs_diff(y));
                sum += p.color * wt;
                wsum += wt;
            }
        }
    }
    (wsum > 0.0).then(|| sum / wsum)
}

fn hash(mut x: u64) -> u64 {
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    x ^ (x >> 33)
}
