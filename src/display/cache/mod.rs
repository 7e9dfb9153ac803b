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
//! The state is split into planes, and each pass is a function of the planes it reads
//! (`&`) and writes (`&mut`); [`RenderCache::frame`] only sequences them, in this order:
//!
//! | file: pass             | reads                                   | writes                   |
//! |------------------------|-----------------------------------------|--------------------------|
//! | `recolour`: recolour   | snapshot; points' hits, `pix`           | looks, births; sweep     |
//! | `evict`: evict         | -                                       | the point store          |
//! | `project`: project     | points' positions, looks                | `pix`; z-buffer; keys    |
//! | `cull`: cull           | z depths                                | z depths, indices        |
//! | `predict`: predict     | z depths                                | coverage flags           |
//! | `priority`: prioritise | z indices, tags; last samples; coverage | priority levels          |
//! | `priority`: choose     | levels; coverage; z indices             | -                        |
//! | `shade`: shade, record | samples taken; still view               | pixels' sample history   |
//! | `insert`: place        | z indices                               | store; z depths, indices |
//! | `insert`: splat        | new points' positions, looks            | their `pix`; z-buffer    |
//! | `fill`: fill           | z-buffer; sample history; still view    | the displayed image      |
//!
//! ("z" is the z-buffer, "births" the point store's birth index, `pix` its points' pixels.)
//! `point.rs` holds the point store and its birth index; this file the z-buffer, the still
//! view, the frame's clock and the stage images. Each file's own documentation says what it
//! owns and the invariants it keeps.
//!
//! Invariants: the cache holds at most `capacity` points; a point's colour is either a
//! lookup of the snapshot its stamp names (diffuse) or a traced sample (view dependent),
//! and a snapshot reaches every point on the image within `RECOLOUR_FRAMES` frames of its
//! coming or of the point's showing (twice that after an eviction moved it); a z-buffer
//! entry's copy of its point's age (and the colour plane's of its colour) is that point's
//! as of this frame; nothing here knows of the solver beyond the [`Snapshot`]. Given the
//! same frames, cameras, snapshots and seed, the images are identical whatever the pool's
//! size (the budget is chosen by histograms and a hash, samples use per-pixel streams, and
//! the parallel passes write disjoint pixels). Why each pass is shaped as it is, with the
//! figures measured, is in `docs/performance.md`.

mod cull;
mod evict;
mod fill;
mod insert;
mod point;
mod predict;
mod priority;
mod project;
mod recolour;
mod shade;

use crate::radiosity::Snapshot;
use crate::render::full::Shader;
use crate::render::CameraRig;
use crate::Rgb;
use serde::Serialize;

/// Points older than this (frames) are evicted.
pub const MAX_AGE: u32 = 240;
/// A point farther than the 3x3 neighbourhood's mean depth by this fraction is culled, and
/// the hole filling takes only neighbours within it of the nearest.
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

/// A point index naming no point (an empty pixel, a point off the image).
const NONE: u32 = u32::MAX;
/// A pixel's last-sample frame when it was never sampled.
const NEVER: u32 = u32::MAX;
/// Work unit of the parallel passes over pixels and points.
const CHUNK: usize = 16 * 1024;
/// Points (or pixels) projected per block: the projection and the coverage prediction fill
/// a block's pixels in vector registers, then scatter them.
const BLOCK: usize = 256;

/// A 64-bit mix: the per-frame hash that breaks ties among equal priorities and ages.
#[inline]
fn hash(mut x: u64) -> u64 {
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    x ^ (x >> 33)
}

/// The frame's clock, which every pass may read and none changes.
#[derive(Clone, Copy)]
struct Tick {
    /// Frames shown before this one.
    frame: u64,
    /// The clock points are born on ([`RenderCache::now`]).
    now: u32,
    /// The stamp of the latest snapshot, as points keep it.
    stamp: u16,
}

/// The z-buffer, a plane per field: per pixel, the point shown after projection, culling
/// and insertion. The planes are kept apart so that each pass streams only those it reads:
/// the depth cull, the coverage prediction and the hole filling's occupancy read only
/// depths, the priority reads indices and tags and no colour.
///
/// Invariants: `point[k]` is [`NONE`] exactly where `depth[k]` is infinite; where a point is
/// shown, `depth` is its depth, `tag` its age (below [`MAX_AGE`]) with its view-dependent
/// bit ([`point::tag_of`]) and `color` its colour, as of this frame; elsewhere `tag` and
/// `color` hold anything left over (finite colours).
struct ZBuffer {
    depth: Vec<f32>,
    point: Vec<u32>,
    tag: Vec<u16>,
    color: Vec<Rgb>,
}

impl ZBuffer {
    /// `n` empty pixels.
    fn new(n: usize) -> Self {
        ZBuffer {
            depth: vec![f32::INFINITY; n],
            point: vec![NONE; n],
            tag: vec![0; n],
            color: vec![Rgb::ZERO; n],
        }
    }

    /// The colour of the point each pixel shows (black where none).
    fn colours(&self) -> Vec<Rgb> {
        let shown = self.point.iter().zip(&self.color);
        shown
            .map(|(&s, &c)| if s == NONE { Rgb::ZERO } else { c })
            .collect()
    }
}

/// Whether the view holds still: the still view's stamp, which the pixels' running sums
/// name ([`shade::Accum`]), and whether this frame's camera and snapshot are the previous
/// frame's.
#[derive(Default)]
struct StillView {
    /// The current still view's stamp: running sums with another stamp are stale.
    stamp: u32,
    /// Whether this frame's view is the previous frame's (camera and snapshot).
    still: bool,
    last: Option<CameraRig>,
}

impl StillView {
    /// Moves on to a frame seen from `rig`, from the same snapshot as the last or not.
    fn advance(&mut self, rig: &CameraRig, same_snapshot: bool) {
        self.still = self.last.as_ref() == Some(rig) && same_snapshot;
        if !self.still {
            self.stamp = self.stamp.wrapping_add(1);
        }
        self.last = Some(*rig);
    }
}

/// The stage images, filled only while [`RenderCache::stages`] is set (empty otherwise).
#[derive(Default)]
struct StageImages {
    raw: Vec<Rgb>,
    culled: Vec<Rgb>,
    priority: Vec<Rgb>,
}

impl StageImages {
    /// Empties them all, keeping their allocations.
    fn clear(&mut self) {
        self.raw.clear();
        self.culled.clear();
        self.priority.clear();
    }
}

/// The render cache of one view size: the planes the passes work on (see the module's
/// table), the scratch each pass keeps between frames, and the clock.
pub struct RenderCache {
    width: u32,
    capacity: usize,
    /// The points and their birth index.
    points: point::Points,
    /// Epoch of the latest snapshot.
    epoch: u64,
    sweep: recolour::Sweep,
    zb: ZBuffer,
    coverage: predict::Coverage,
    levels: priority::Levels,
    history: shade::History,
    view: StillView,
    image: Vec<Rgb>,
    kept: StageImages,
    /// The passes' scratch, kept between frames to reuse its allocations.
    keys: project::Keys,
    edges: cull::Edges,
    taken: insert::Taken,
    occupied: fill::Words,
    frame: u64,
    seed: u64,
    /// Whether the depth cull runs (off only to show or measure what it removes).
    pub depth_cull: bool,
    /// Whether frames also keep the raw, culled and priority images ([`RenderCache::stage`]);
    /// off by default, as they cost a pass each.
    pub stages: bool,
}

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
            capacity,
            points: point::Points::with_capacity(capacity),
            epoch: 0,
            sweep: recolour::Sweep::default(),
            zb: ZBuffer::new(n),
            coverage: predict::Coverage::new(n),
            levels: priority::Levels::new(n),
            history: shade::History::new(n),
            view: StillView::default(),
            image: vec![Rgb::ZERO; n],
            kept: StageImages::default(),
            keys: project::Keys::default(),
            edges: cull::Edges::default(),
            taken: insert::Taken::default(),
            occupied: fill::Words::default(),
            frame: 0,
            seed,
            depth_cull: true,
            stages: false,
        }
    }

    /// Points held.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the cache holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.len() == 0
    }

    /// The clock points are born on: the frame number, offset by [`MAX_AGE`] so that a
    /// birth moved back by recolouring stays positive (it wraps after 4e9 frames).
    fn now(&self) -> u32 {
        (self.frame + MAX_AGE as u64) as u32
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
        let w = self.width as usize;
        self.view.advance(rig, snapshot.epoch() == self.epoch);
        if snapshot.epoch() != self.epoch {
            self.epoch = snapshot.epoch();
            self.sweep.restart();
        }
        let tick = Tick {
            frame: self.frame,
            now: self.now(),
            stamp: point::stamp_of(self.epoch),
        };
        let points = &mut self.points;
        if self.sweep.due() {
            let stale;
            (st.recoloured, stale) = recolour::recolour(
                &points.hit,
                &mut points.look,
                &points.pix,
                &mut points.ages,
                snapshot,
                tick,
            );
            self.sweep.turned(stale);
        }
        evict::evict(points, tick.now);
        let stale_shown;
        (st.projected, stale_shown) = project::project(
            &points.pos,
            &points.look,
            &mut points.pix,
            &mut self.zb,
            &mut self.keys,
            rig,
            tick,
        );
        if stale_shown {
            // Recolouring skips the points off the image: one that came into view stale
            // starts the sweep again.
            self.sweep.restart();
        }
        st.points = self.points.len();
        if self.stages {
            self.kept.raw = self.zb.colours();
        } else {
            // Stage images of an earlier frame would be stale.
            self.kept.clear();
        }
        st.ms.project = lap();
        if self.depth_cull {
            st.culled = cull::cull(&mut self.zb.depth, &mut self.zb.point, w, &mut self.edges);
        }
        if self.stages {
            self.kept.culled = self.zb.colours();
        }
        st.ms.cull = lap();
        if moving {
            predict::predict(&self.zb.depth, &mut self.coverage, w, rig, next);
        }
        let histogram = priority::prioritise(
            &self.zb.point,
            &self.zb.tag,
            &self.history.sampled_at,
            &mut self.coverage,
            &mut self.levels,
            self.frame,
            moving,
        );
        if self.stages {
            priority::paint(&self.levels, &mut self.kept.priority);
        }
        let pixels = priority::choose(
            &self.levels,
            &self.coverage,
            &self.zb.point,
            budget,
            &histogram,
            self.frame,
            moving,
        );
        st.requested = pixels.len();
        st.ms.priority = lap();
        let samples = shade::shade(
            &pixels,
            self.history.visits(),
            self.width,
            (self.seed, self.frame),
            (rig, next),
            shader,
        );
        st.ms.shade = lap();
        st.traced = samples.len();
        let fresh = self
            .history
            .record(&pixels, samples, &self.view, self.frame);
        // Show this frame's samples at once (they are the freshest information): the new
        // points are first hits from this camera, visible where they land, so they go
        // straight into the z-buffer; points they replace leave it.
        let slots = insert::place(
            &mut self.points,
            &mut self.zb.depth,
            &mut self.zb.point,
            &mut self.taken,
            fresh,
            self.capacity,
            tick,
        );
        let culled_stage = self.stages.then_some(&mut self.kept.culled[..]);
        let points = &mut self.points;
        insert::splat(
            &points.pos,
            &points.look,
            &mut points.pix,
            &mut self.zb,
            culled_stage,
            rig,
            &slots,
        );
        st.ms.insert = lap();
        (st.filled, st.empty, st.fresh) = fill::interpolate(
            &self.zb,
            &self.history,
            &self.view,
            &mut self.image,
            &mut self.occupied,
            w,
            self.frame,
        );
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
        let k = &self.kept;
        match stage {
            Stage::Final => Some(&self.image),
            Stage::Raw => kept(&k.raw).map(|_| &k.raw[..]),
            Stage::Culled => kept(&k.culled).map(|_| &k.culled[..]),
            Stage::Priority => kept(&k.priority).map(|_| &k.priority[..]),
        }
    }
}
