//! The render cache (Walter, Drettakis & Parker 1999; Walter, Drettakis & Greenberg 2002):
//! a cloud of shaded points reprojected every frame, so that the display runs at its own
//! rate while new samples trickle in.
//!
//! A frame: recolour diffuse points from a new snapshot (a lookup, no ray) and mark
//! view-dependent ones stale; age every point; project the points into a z-buffer; drop
//! points much farther than their 3x3 neighbourhood (seen through a gap); fill holes, first
//! with a 7x7 prefilter for large ones, then with the 3x3 weighted filter (4 centre, 2 edge,
//! 1 corner); build the priority image (empty pixels, old points, view-dependent points under
//! motion, and pixels that open up under the camera extrapolated one frame ahead); then shade
//! the frame's sample budget at the highest-priority pixels (jittered inside the pixel) and
//! insert the results, replacing the oldest points.
//!
//! Invariants: the cache holds at most `capacity` points; a point's colour is either a lookup
//! of the snapshot it was last recoloured from (diffuse) or a traced sample (view
//! dependent); nothing here knows of the solver beyond the [`Snapshot`]. Given the same
//! frames, cameras, snapshots and seed, the images are identical (the budget is chosen by a
//! deterministic sort, samples use per-pixel streams).

use crate::radiosity::Snapshot;
use crate::render::full::{FirstHit, FullStats, Shader};
use crate::render::CameraRig;
use crate::sampling::Rng;
use crate::Rgb;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use serde::Serialize;

/// A shaded point.
#[derive(Clone, Copy, Debug)]
struct CachePoint {
    pos: Vec3,
    color: Rgb,
    age: u32,
    hit: FirstHit,
}

/// Points older than this (frames) are evicted.
pub const MAX_AGE: u32 = 240;
/// A point farther than the 3x3 neighbourhood's mean depth by this fraction is culled.
const DEPTH_TOLERANCE: f32 = 0.1;
/// Cache capacity relative to the pixel count.
const CAPACITY_FACTOR: f32 = 1.25;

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
}

/// A point this young (frames) counts as fresh.
pub const FRESH_AGE: u32 = 30;

/// Which stage of the pipeline [`RenderCache::image`] shows.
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
pub struct RenderCache {
    width: u32,
    height: u32,
    capacity: usize,
    points: Vec<CachePoint>,
    /// Where the next new point goes when the cache is full (oldest first, by a scan).
    epoch: u64,
    /// Per pixel: the point shown (index) and its depth, after projection and culling.
    zbuf: Vec<(f32, u32)>,
    raw: Vec<Rgb>,
    culled: Vec<Rgb>,
    image: Vec<Rgb>,
    priority: Vec<f32>,
    /// Per pixel: samples taken there so far (picks the next stratum).
    visits: Vec<u32>,
    /// Per pixel: the frame of its last sample ([`NEVER`] if none).
    sampled_at: Vec<u64>,
    /// Per pixel: the sum and count of the samples shaded there since the view and the
    /// snapshot last changed. A still view shows their mean, which converges to the final
    /// render (the same 4 x 4 strata); any change starts it again.
    accum: Vec<(Rgb, u32)>,
    last_view: Option<CameraRig>,
    /// Scratch of the depth cull: the z-buffer before the pass.
    zbuf_before: Vec<(f32, u32)>,
    /// Scratch of the hole filling (kept to reuse their allocations).
    fill_color: Vec<Rgb>,
    fill_depth: Vec<f32>,
    frame: u64,
    seed: u64,
    /// Whether the depth cull runs (off only to show or measure what it removes).
    pub depth_cull: bool,
}

/// Samples per pixel cycle through this many strata per axis (the final render's default).
const STRATA: u32 = 4;

/// The order a pixel's samples visit the 4 x 4 strata: the Bayer dither order, so that any
/// first k samples spread over the pixel (in row order the first four all sat in the top
/// row, and a light's edge there read as a fully lit pixel).
const BAYER: [u32; 16] = [0, 10, 2, 8, 5, 15, 7, 13, 1, 11, 3, 9, 4, 14, 6, 12];

const NONE: u32 = u32::MAX;
const NEVER: u64 = u64::MAX;

impl RenderCache {
    /// An empty cache for `width x height` frames.
    pub fn new(width: u32, height: u32, seed: u64) -> Self {
        let n = (width * height) as usize;
        RenderCache {
            width,
            height,
            capacity: ((n as f32 * CAPACITY_FACTOR) as usize).max(1),
            points: Vec::new(),
            epoch: 0,
            zbuf: vec![(f32::INFINITY, NONE); n],
            raw: vec![Rgb::ZERO; n],
            culled: vec![Rgb::ZERO; n],
            image: vec![Rgb::ZERO; n],
            priority: vec![0.0; n],
            visits: vec![0; n],
            sampled_at: vec![NEVER; n],
            accum: vec![(Rgb::ZERO, 0); n],
            last_view: None,
            zbuf_before: Vec::new(),
            fill_color: Vec::new(),
            fill_depth: Vec::new(),
            frame: 0,
            seed,
            depth_cull: true,
        }
    }

    /// Points held.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the cache holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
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
        let still = self.last_view.as_ref() == Some(rig) && snapshot.epoch() == self.epoch;
        if !still {
            self.accum.fill((Rgb::ZERO, 0));
        }
        self.last_view = Some(*rig);
        if snapshot.epoch() != self.epoch {
            st.recoloured = self.recolour(snapshot);
            self.epoch = snapshot.epoch();
        }
        for p in &mut self.points {
            p.age = p.age.saturating_add(1);
        }
        self.points.retain(|p| p.age < MAX_AGE);
        st.points = self.points.len();
        st.projected = self.project(rig);
        st.culled = self.cull();
        let (filled, empty) = self.interpolate();
        st.filled = filled;
        st.empty = empty;
        let predicted = self.predicted_holes(next);
        self.prioritise(moving, &predicted);
        let pixels = self.choose(budget);
        st.requested = pixels.len();
        let frame = self.frame;
        let (w, seed) = (self.width, self.seed);
        let visits = &self.visits;
        let samples: Vec<(Rgb, Option<FirstHit>)> = pixels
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
            .collect();
        for (&(pix, use_next), (c, _)) in pixels.iter().zip(&samples) {
            self.visits[pix as usize] += 1;
            self.sampled_at[pix as usize] = frame;
            if !use_next {
                let a = &mut self.accum[pix as usize];
                a.0 += *c;
                a.1 += 1;
            }
        }
        st.traced = samples.len();
        let fresh: Vec<CachePoint> = samples
            .into_iter()
            .filter_map(|(c, hit)| {
                hit.map(|h| CachePoint {
                    pos: h.point,
                    color: c,
                    age: 0,
                    hit: h,
                })
            })
            .collect();
        // Show this frame's samples at once (they are the freshest information): the new
        // points are first hits from this camera, visible where they land, so they go
        // straight into the z-buffer; points they replace leave it.
        let slots = self.place(fresh);
        self.splat(rig, &slots);
        let (filled, empty) = self.interpolate();
        st.filled = filled;
        st.empty = empty;
        // Fresh: a young point, or a pixel whose recent sample saw nothing (background).
        let fresh = self
            .zbuf
            .iter()
            .zip(&self.sampled_at)
            .filter(|(z, &at)| {
                if z.1 != NONE {
                    self.points[z.1 as usize].age < FRESH_AGE
                } else {
                    at != NEVER && frame - at < FRESH_AGE as u64
                }
            })
            .count();
        st.fresh = fresh as f64 / (self.width * self.height) as f64;
        for (px, a) in self.image.iter_mut().zip(&self.accum) {
            if a.1 > 0 {
                *px = a.0 / a.1 as f32;
            }
        }
        self.frame += 1;
        st
    }

    /// The image of a stage, row-major.
    pub fn image(&self, stage: Stage) -> Vec<Rgb> {
        match stage {
            Stage::Final => self.image.clone(),
            Stage::Raw => self.raw.clone(),
            Stage::Culled => self.culled.clone(),
            Stage::Priority => self
                .priority
                .iter()
                .map(|&p| Rgb::splat(p.min(1.0)))
                .collect(),
        }
    }

    fn recolour(&mut self, snap: &Snapshot) -> usize {
        let mut n = 0;
        for p in &mut self.points {
            if p.hit.view_dependent {
                // Its colour came from rays through the old solution: sample it again soon.
                p.age = p.age.max(MAX_AGE / 2);
            } else {
                p.color = snap.smooth_radiance(p.hit.object, p.hit.side as usize, p.hit.uv);
                n += 1;
            }
        }
        n
    }

    /// Stores new points, in free capacity first, then over the oldest points (ties: the
    /// lowest index); returns their slots. Replaced points leave the z-buffer.
    fn place(&mut self, fresh: Vec<CachePoint>) -> Vec<usize> {
        let free = self
            .capacity
            .saturating_sub(self.points.len())
            .min(fresh.len());
        let over = fresh.len() - free;
        let mut slots: Vec<usize> = (self.points.len()..self.points.len() + free).collect();
        if over > 0 {
            let mut order: Vec<(u32, usize)> = self
                .points
                .iter()
                .enumerate()
                .map(|(i, p)| (p.age, i))
                .collect();
            let over = over.min(order.len());
            if over > 0 {
                order.select_nth_unstable_by(over - 1, |a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
                let mut old: Vec<usize> = order[..over].iter().map(|&(_, i)| i).collect();
                old.sort_unstable();
                let mut gone = vec![false; self.points.len()];
                for &i in &old {
                    gone[i] = true;
                }
                for z in &mut self.zbuf {
                    if z.1 != NONE && gone[z.1 as usize] {
                        *z = (f32::INFINITY, NONE);
                    }
                }
                slots.extend(old);
            }
        }
        let mut it = fresh.into_iter();
        for &slot in &slots {
            let Some(p) = it.next() else { break };
            if slot < self.points.len() {
                self.points[slot] = p;
            } else {
                self.points.push(p);
            }
        }
        slots.truncate(slots.len().min(self.points.len()));
        slots
    }

    /// Projects every point into the z-buffer; returns the pixels covered.
    fn project(&mut self, rig: &CameraRig) -> usize {
        self.zbuf.fill((f32::INFINITY, NONE));
        let w = self.width as usize;
        for (i, p) in self.points.iter().enumerate() {
            let Some((px, z)) = rig.project(p.pos) else {
                continue;
            };
            if px.x < 0.0 || px.y < 0.0 || px.x >= self.width as f32 || px.y >= self.height as f32 {
                continue;
            }
            let k = px.y as usize * w + px.x as usize;
            // Ties go to the younger point (fresher colour).
            let better = z < self.zbuf[k].0
                || (z == self.zbuf[k].0
                    && self.zbuf[k].1 != NONE
                    && p.age < self.points[self.zbuf[k].1 as usize].age);
            if better {
                self.zbuf[k] = (z, i as u32);
            }
        }
        for (k, z) in self.zbuf.iter().enumerate() {
            self.raw[k] = if z.1 == NONE {
                Rgb::ZERO
            } else {
                self.points[z.1 as usize].color
            };
        }
        self.zbuf.iter().filter(|z| z.1 != NONE).count()
    }

    /// Puts the points in `slots` (new samples) into the z-buffer and the culled image where
    /// they land: each is a first hit from `rig`, so it is what that pixel sees.
    fn splat(&mut self, rig: &CameraRig, slots: &[usize]) {
        let w = self.width as usize;
        for &i in slots {
            let p = &self.points[i];
            let Some((px, z)) = rig.project(p.pos) else {
                continue;
            };
            if px.x < 0.0 || px.y < 0.0 || px.x >= self.width as f32 || px.y >= self.height as f32 {
                continue;
            }
            let k = px.y as usize * w + px.x as usize;
            self.zbuf[k] = (z, i as u32);
            self.culled[k] = p.color;
        }
    }

    /// Removes from the z-buffer points much farther than their neighbours' mean depth (one
    /// pass: on the depth-cull test's scene two passes leaked 4 pixels, four 5, one 2).
    fn cull(&mut self) -> usize {
        let n = if self.depth_cull { self.cull_pass() } else { 0 };
        for (k, z) in self.zbuf.iter().enumerate() {
            self.culled[k] = if z.1 == NONE {
                Rgb::ZERO
            } else {
                self.points[z.1 as usize].color
            };
        }
        n
    }

    fn cull_pass(&mut self) -> usize {
        let (w, h) = (self.width as i32, self.height as i32);
        // The cull reads the z-buffer as it was before this pass (a scratch kept between
        // frames, not a new allocation per frame).
        let mut old = std::mem::take(&mut self.zbuf_before);
        old.clone_from(&self.zbuf);
        let mut culled = 0;
        for y in 0..h {
            for x in 0..w {
                let k = (y * w + x) as usize;
                let (z, i) = old[k];
                if i == NONE {
                    continue;
                }
                let (mut sum, mut n) = (0.0f32, 0);
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let (xx, yy) = (x + dx, y + dy);
                        if (dx, dy) == (0, 0) || xx < 0 || yy < 0 || xx >= w || yy >= h {
                            continue;
                        }
                        let (zz, j) = old[(yy * w + xx) as usize];
                        if j != NONE {
                            sum += zz;
                            n += 1;
                        }
                    }
                }
                if n > 0 && z > (sum / n as f32) * (1.0 + DEPTH_TOLERANCE) {
                    self.zbuf[k] = (f32::INFINITY, NONE);
                    culled += 1;
                }
            }
        }
        self.zbuf_before = old;
        culled
    }

    /// Fills holes: a 7x7 prefilter where no 3x3 neighbour has a point, then the 3x3
    /// weighted filter (4 centre, 2 edge, 1 corner). Both take only the neighbours within the
    /// depth tolerance of the nearest one, so that a hole the depth cull opened in a near
    /// surface is filled from that surface, not from what lies behind it. Rows run in
    /// parallel on the current pool. Returns (pixels filled, pixels left empty).
    fn interpolate(&mut self) -> (usize, usize) {
        let (w, h) = (self.width as i32, self.height as i32);
        let wu = w as usize;
        self.fill_depth.clear();
        self.fill_depth.extend(self.zbuf.iter().map(|z| z.0));
        self.fill_color.clone_from(&self.culled);
        // 7x7 prefilter, for pixels with no 3x3 neighbour at all.
        let (color, depth) = (&self.culled, &self.fill_depth);
        let pre: Vec<(usize, Rgb, f32)> = (0..h)
            .into_par_iter()
            .flat_map_iter(|y| {
                (0..w).filter_map(move |x| {
                    let k = (y * w + x) as usize;
                    if depth[k].is_finite() || window(depth, w, h, x, y, 1).is_some() {
                        return None;
                    }
                    nearest_mean(color, depth, w, h, x, y, 3, |_, _| 1.0).map(|(c, d)| (k, c, d))
                })
            })
            .collect();
        for &(k, c, d) in &pre {
            self.fill_color[k] = c;
            self.fill_depth[k] = d;
        }
        let (color, depth, zbuf) = (&self.fill_color, &self.fill_depth, &self.zbuf);
        let counts: Vec<(usize, usize)> = self
            .image
            .par_chunks_mut(wu)
            .enumerate()
            .map(|(y, row)| {
                let (mut filled, mut empty) = (0, 0);
                for (x, px) in row.iter_mut().enumerate() {
                    let k = y * wu + x;
                    if zbuf[k].1 != NONE {
                        *px = color[k];
                        continue;
                    }
                    let weight = |dx: i32, dy: i32| [4.0, 2.0, 1.0][(dx.abs() + dy.abs()) as usize];
                    match nearest_mean(color, depth, w, h, x as i32, y as i32, 1, weight) {
                        Some((c, _)) => {
                            *px = c;
                            filled += 1;
                        }
                        None => {
                            *px = Rgb::ZERO;
                            empty += 1;
                        }
                    }
                }
                (filled, empty)
            })
            .collect();
        counts
            .into_iter()
            .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
    }

    /// Pixels (under `next`) that no point covers: holes about to open.
    fn predicted_holes(&self, next: &CameraRig) -> Vec<bool> {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut covered = vec![false; w * h];
        for p in &self.points {
            if let Some((px, _)) = next.project(p.pos) {
                if px.x >= 0.0 && px.y >= 0.0 && px.x < w as f32 && px.y < h as f32 {
                    covered[px.y as usize * w + px.x as usize] = true;
                }
            }
        }
        covered.iter().map(|c| !c).collect()
    }

    fn prioritise(&mut self, moving: bool, predicted: &[bool]) {
        let frame = self.frame;
        for (k, z) in self.zbuf.iter().enumerate() {
            self.priority[k] = if z.1 == NONE {
                // An empty pixel is urgent, unless its last sample saw nothing (background):
                // then it ages like a point on the same scale, or it would take the budget
                // from the scene's points.
                let at = self.sampled_at[k];
                if at == NEVER {
                    1.0
                } else {
                    ((frame - at) as f32 / MAX_AGE as f32).min(0.99)
                }
            } else {
                let p = &self.points[z.1 as usize];
                let age = p.age as f32 / MAX_AGE as f32;
                let vd = if moving && p.hit.view_dependent {
                    0.5
                } else {
                    0.0
                };
                (age + vd).min(0.99)
            };
            // Holes about to open under the moving camera (a still one predicts only the
            // background, which would take the whole budget).
            if moving && predicted[k] {
                self.priority[k] = self.priority[k].max(0.9);
            }
        }
    }

    /// The `budget` highest-priority pixels (ties broken by a per-frame hash, so that equal
    /// priorities spread over the image), and whether each is sampled from the predicted
    /// camera (a hole that is about to open).
    fn choose(&self, budget: usize) -> Vec<(u32, bool)> {
        let frame = self.frame;
        let mut order: Vec<(u32, f32, u64)> = self
            .priority
            .iter()
            .enumerate()
            .map(|(k, &p)| {
                (
                    k as u32,
                    p,
                    hash(k as u64 ^ frame.wrapping_mul(0x2545_f491_4f6c_dd1d)),
                )
            })
            .collect();
        let budget = budget.min(order.len());
        if budget == 0 {
            return Vec::new();
        }
        order.select_nth_unstable_by(budget - 1, |a, b| b.1.total_cmp(&a.1).then(a.2.cmp(&b.2)));
        let mut chosen: Vec<(u32, bool)> = order[..budget]
            .iter()
            .map(|&(k, _, _)| {
                (
                    k,
                    self.zbuf[k as usize].1 != NONE && self.priority[k as usize] >= 0.9,
                )
            })
            .collect();
        chosen.sort_unstable();
        chosen
    }
}

/// The weighted mean colour, and the depth, of the pixels in the (2r+1)^2 window around
/// (x, y) whose depth is within the tolerance of the window's nearest; `None` when the
/// window holds no pixel with a depth.
#[allow(clippy::too_many_arguments)]
fn nearest_mean(
    color: &[Rgb],
    depth: &[f32],
    w: i32,
    h: i32,
    x: i32,
    y: i32,
    r: i32,
    weight: impl Fn(i32, i32) -> f32,
) -> Option<(Rgb, f32)> {
    let near = window(depth, w, h, x, y, r)?;
    let (mut sum, mut wsum) = (Rgb::ZERO, 0.0f32);
    for dy in -r..=r {
        for dx in -r..=r {
            let (xx, yy) = (x + dx, y + dy);
            if xx < 0 || yy < 0 || xx >= w || yy >= h {
                continue;
            }
            let k = (yy * w + xx) as usize;
            if depth[k] <= near * (1.0 + DEPTH_TOLERANCE) {
                let wt = weight(dx, dy);
                sum += color[k] * wt;
                wsum += wt;
            }
        }
    }
    (wsum > 0.0).then(|| (sum / wsum, near))
}

/// The nearest finite depth in the (2r+1)^2 window around (x, y), the centre excluded.
fn window(depth: &[f32], w: i32, h: i32, x: i32, y: i32, r: i32) -> Option<f32> {
    let mut near = f32::INFINITY;
    for dy in -r..=r {
        for dx in -r..=r {
            let (xx, yy) = (x + dx, y + dy);
            if (dx, dy) == (0, 0) || xx < 0 || yy < 0 || xx >= w || yy >= h {
                continue;
            }
            near = near.min(depth[(yy * w + xx) as usize]);
        }
    }
    near.is_finite().then_some(near)
}

fn hash(mut x: u64) -> u64 {
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    x ^ (x >> 33)
}
