//! What `stream` and `view` share: the solver thread, the display's pool and render cache,
//! and the per-frame records with their summary.
//!
//! Two threads and two pools: the solver thread iterates and publishes snapshots into a
//! [`SnapshotSlot`] (latest wins; neither side waits for the other), using the global rayon
//! pool (`--threads`); the display thread runs the render cache frame by frame on a pool of
//! its own (`--display-threads`). With `background_solver` (the window's default) the
//! solver's threads run in the background ([`crate::background`]: the lowest scheduling
//! priority, and a yield every 50 us of work) and the display's pool has every core: the
//! display takes the cores it needs when it needs them and the solver the rest, so a frame
//! never waits for the solver. On this 2-core machine the display's passes run on both
//! cores and the solver gets the sequential parts, the presentation and the pauses between
//! frames. Along the Soda Shoppe's walk at 640x480 (`stream`, the whole budget) a frame
//! takes 31-34 ms, 44-46 with a solver that did not yield, and the solver's 20th snapshot
//! comes after 6.5-7.1 s of frames instead of 5.4-6.5 (measured side by side). Without it
//! (`stream`'s default, one display thread) each side has a core, and the solution
//! advances as much per frame as it can; once the solver has converged the display moves
//! to a pool of all cores. The frames do not depend on the pool's size. With
//! `deterministic` the solver instead takes one step per frame on the display thread, so
//! that fixed seeds and budgets give the same frames every time. The display sees the
//! solver only through the snapshots.

use crate::accel::Accel;
use crate::radiosity::{Snapshot, SnapshotSlot, Solver, SolverParams};
use crate::render::full::{FullParams, Shader};
use crate::render::CameraRig;
use crate::display::cache::{FrameStats, RenderCache, Stage};
use crate::scene::Scene;
use crate::Rgb;
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Settings of a display session.
#[derive(Clone, Debug)]
pub struct DisplayOptions {
    /// Frame size.
    pub size: (u32, u32),
    /// Samples a frame, as a fraction of the pixels.
    pub budget: f32,
    /// Target display time of a frame (ms): the sample count shrinks to fit it, down to
    /// [`MIN_BUDGET_SHARE`] of the budget. `None`: every frame shades the whole budget (and
    /// always with `deterministic`, as timings do not repeat).
    pub frame_ms: Option<f64>,
    /// Solver in lockstep on the display thread (reproducible frames).
    pub deterministic: bool,
    /// Threads of the display's pool while the solver runs (after, at least all cores).
    pub display_threads: usize,
    /// Run the solver's threads at the lowest scheduling priority, so that the display
    /// takes the cores it needs and the solver the rest.
    pub background_solver: bool,
    /// Seed of the render cache.
    pub seed: u64,
}

/// One frame's record.
#[derive(Clone, Debug, Serialize)]
pub struct FrameRecord {
    /// Frame number.
    pub frame: u32,
    /// Time (s) of the camera shown: the virtual clock of `stream`, the wall clock of `view`.
    pub time: f32,
    /// Milliseconds the display spent on the frame: the render cache's work, from the
    /// snapshot in hand to the image (the solver's step in lockstep, and writing or
    /// presenting the image, are not included).
    pub display_ms: f64,
    /// The camera differs from the previous frame's.
    pub camera_changed: bool,
    /// The solver had not converged when the frame took its snapshot: a frame with the
    /// solver running beside it (in lockstep, one whose step did not finish the solve).
    pub solving: bool,
    /// What the render cache did.
    #[serde(flatten)]
    pub cache: FrameStats,
}

/// A running display: the render cache fed by a solver. Made by [`run`].
pub struct Display<'a> {
    scene: &'a Scene,
    accel: &'a Accel,
    slot: &'a SnapshotSlot,
    lockstep: Option<Solver<'a>>,
    solved: bool,
    /// The display's pool while the solver runs, and once it has converged.
    pool: rayon::ThreadPool,
    /// `None` when the first has every core already.
    idle_pool: Option<rayon::ThreadPool>,
    solver_done: &'a AtomicBool,
    cache: RenderCache,
    pacer: Pacer,
    prev: Option<CameraRig>,
    records: Vec<FrameRecord>,
}

/// The machine's cores: the display's pool once the solver has converged, and the default
/// pool of a display whose solver runs in the background.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Builds the accelerator, starts the solver (on its own thread unless `deterministic`),
/// and runs `body` on a [`Display`]; stops the solver when `body` returns.
pub fn run<R>(
    scene: &Scene,
    params: SolverParams,
    opts: &DisplayOptions,
    body: impl FnOnce(&mut Display) -> Result<R>,
) -> Result<R> {
    let (w, h) = opts.size;
    let accel = Accel::build(scene);
    let pool_of = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .thread_name(|i| format!("display-{i}"))
            .build()
            .context("building the display pool")
    };
    let cores = cores();
    let pool = pool_of(opts.display_threads)?;
    let idle_pool = (opts.display_threads < cores)
        .then(|| pool_of(cores))
        .transpose()?;
    let solver_done = AtomicBool::new(false);
    let slot = SnapshotSlot::new();
    let stop = AtomicBool::new(false);
    let mut solver = Solver::new(scene, params).context("the scene has no objects")?;
    std::thread::scope(|sc| {
        let lockstep = if opts.deterministic {
            Some(solver)
        } else {
            let (slot, stop, done) = (&slot, &stop, &solver_done);
            if opts.background_solver {
                // The solver's parallel work runs on the global pool: every one of its
                // threads, and the solver thread below, gives way to the display.
                rayon::broadcast(|_| crate::background::enter());
            }
            let background = opts.background_solver;
            let solver_thread = std::thread::Builder::new().name("solver".into());
            solver_thread
                .spawn_scoped(sc, move || {
                    if background {
                        crate::background::enter();
                    }
                    loop {
                        let finished = solver.step();
                        slot.publish(Arc::new(solver.snapshot()));
                        if finished {
                            done.store(true, Ordering::Relaxed);
                        }
                        if finished || stop.load(Ordering::Relaxed) {
                            break;
                        }
                    }
                })
                .context("starting the solver thread")?;
            None
        };
        let mut d = Display {
            scene,
            accel: &accel,
            slot: &slot,
            lockstep,
            solved: false,
            pool,
            idle_pool,
            solver_done: &solver_done,
            cache: RenderCache::new(w, h, opts.seed),
            pacer: Pacer::of_session(opts),
            prev: None,
            records: Vec::new(),
        };
        let out = body(&mut d);
        stop.store(true, Ordering::Relaxed);
        out
    })
}

impl Display<'_> {
    /// One frame from `rig`, with `next` the camera expected one frame later (equal to `rig`
    /// when it holds still); `time` goes into the record. Returns the frame's record.
    pub fn frame(&mut self, rig: &CameraRig, next: &CameraRig, time: f32) -> &FrameRecord {
        if let Some(s) = self.lockstep.as_mut() {
            if !self.solved {
                self.solved = s.step();
                self.slot.publish(Arc::new(s.snapshot()));
            }
        }
        // The display waits only for the very first snapshot.
        let snapshot: Arc<Snapshot> = loop {
            if let Some(s) = self.slot.latest() {
                break s;
            }
            // The first solver iteration can take seconds (the Soda Shoppe): sleep, not spin.
            std::thread::sleep(std::time::Duration::from_millis(1));
        };
        let solving = match self.lockstep {
            Some(_) => !self.solved,
            None => !self.solver_done.load(Ordering::Relaxed),
        };
        // Timed from here: the solver's work (in lockstep) and the wait for its first
        // snapshot are not the display's.
        let t0 = Instant::now();
        let moving = next != rig;
        let camera_changed = self.prev.is_some_and(|p| p != *rig);
        self.prev = Some(*rig);
        let shader = Shader::new(self.scene, self.accel, &snapshot, FullParams::default());
        let (cache, budget) = (&mut self.cache, self.pacer.budget());
        // In lockstep the solver shares this thread: its cores are never idle.
        let pool = match &self.idle_pool {
            Some(all) if self.lockstep.is_none() && self.solver_done.load(Ordering::Relaxed) => all,
            _ => &self.pool,
        };
        let st = pool.install(|| cache.frame(rig, next, &snapshot, &shader, budget, moving));
        let frame = self.records.len() as u32;
        let display_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.pacer.update(display_ms, st.ms.shade, st.traced);
        self.records.push(FrameRecord {
            frame,
            time,
            display_ms,
            camera_changed,
            solving,
            cache: st,
        });
        &self.records[frame as usize]
    }

    /// Whether a frame can be shown without waiting: the solver has published its first
    /// snapshot (always, in lockstep, where the frame takes the step itself).
    pub fn ready(&self) -> bool {
        self.lockstep.is_some() || self.slot.latest().is_some()
    }

    /// The render cache (its images and stage switches).
    pub fn cache(&mut self) -> &mut RenderCache {
        &mut self.cache
    }

    /// The displayed image of the last frame, row-major.
    pub fn image(&self) -> &[Rgb] {
        self.cache.image()
    }

    /// The last frame's image of `stage`, or the displayed image when the frame did not
    /// keep that stage.
    pub fn shown(&self, stage: Stage) -> &[Rgb] {
        self.cache.stage(stage).unwrap_or(self.cache.image())
    }

    /// The records so far.
    pub fn records(&self) -> &[FrameRecord] {
        &self.records
    }
}

/// The least share of the budget a paced frame shades: the cache must keep filling (and a
/// still view converging) when the passes alone exceed the target.
pub const MIN_BUDGET_SHARE: f64 = 0.2;

/// Fits each frame's sample count to a time target, as the Render Cache's asynchronous
/// tracer delivers what fits between two frames: the count is the time left by the other
/// passes over the cost of a sample, both running means of the frames before.
#[derive(Clone, Debug)]
pub struct Pacer {
    max: usize,
    target_ms: Option<f64>,
    /// Running means (ms): the frame without its shading, and the shading per sample.
    passes: Option<f64>,
    per_sample: Option<f64>,
}

impl Pacer {
    /// Weight of the newest frame in the running means: a few frames' memory, so that a
    /// frame slowed by the machine moves the count a little, and a change of scene content
    /// (caustics coming into view) within about five frames.
    const NEWEST: f64 = 0.3;

    /// A pacer shading at most `max` samples a frame, aiming at `target_ms` if given.
    pub fn new(max: usize, target_ms: Option<f64>) -> Self {
        Pacer {
            max,
            target_ms,
            passes: None,
            per_sample: None,
        }
    }

    /// The pacer of a display session with these settings (none aims with `deterministic`).
    pub fn of_session(opts: &DisplayOptions) -> Self {
        let (w, h) = opts.size;
        Pacer::new(
            ((w * h) as f32 * opts.budget).round().max(1.0) as usize,
            opts.frame_ms.filter(|_| !opts.deterministic),
        )
    }

    /// What the pacer takes as a frame's fixed cost: its time less its shading.
    fn unshaded(display_ms: f64, shade_ms: f64) -> f64 {
        (display_ms - shade_ms).max(0.0)
    }

    /// The fewest samples a paced frame shades ([`MIN_BUDGET_SHARE`] of the budget).
    pub fn floor(&self) -> usize {
        (self.max as f64 * MIN_BUDGET_SHARE).ceil() as usize
    }

    /// The samples for the next frame: the whole budget without a target, or until a frame
    /// with samples has been measured.
    pub fn budget(&self) -> usize {
        let (Some(target), Some(passes), Some(cost)) =
            (self.target_ms, self.passes, self.per_sample)
        else {
            return self.max;
        };
        let fits = (target - passes) / cost.max(1e-9);
        fits.clamp(self.floor() as f64, self.max as f64) as usize
    }

    /// Takes in a frame: its display time, the part spent shading, and the samples shaded.
    pub fn update(&mut self, display_ms: f64, shade_ms: f64, traced: usize) {
        if !(display_ms.is_finite() && shade_ms.is_finite()) {
            return;
        }
        let mean =
            |old: Option<f64>, new: f64| Some(old.map_or(new, |o| o + Self::NEWEST * (new - o)));
        self.passes = mean(self.passes, Self::unshaded(display_ms, shade_ms));
        if traced > 0 {
            self.per_sample = mean(self.per_sample, shade_ms / traced as f64);
        }
    }
}

/// Frame-time quantiles (median, p95, p99) in ms, `None` without frames.
pub fn frame_times<'a>(
    records: impl IntoIterator<Item = &'a FrameRecord>,
) -> Option<(f64, f64, f64)> {
    let mut ms: Vec<f64> = records.into_iter().map(|r| r.display_ms).collect();
    if ms.is_empty() {
        return None;
    }
    ms.sort_by(f64::total_cmp);
    let q = |p: f64| nearest_rank(&ms, p);
    Some((q(0.5), q(0.95), q(0.99)))
}

/// The `p` quantile of `sorted` (ascending, not empty) by nearest rank.
fn nearest_rank(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// The median of `v` (not empty), as [`frame_times`] takes it.
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    nearest_rank(&v, 0.5)
}

/// How a paced session went, for its summary: the samples the frames shaded and the time
/// their other passes took (medians), and, when most frames shaded the floor, that the
/// target was out of reach, and whether the other passes alone were over it. `None`
/// without a target.
pub fn pacing(records: &[FrameRecord], pacer: &Pacer) -> Option<String> {
    let target = pacer.target_ms?;
    if records.is_empty() {
        return None;
    }
    let samples = median(records.iter().map(|r| r.cache.requested as f64).collect());
    let passes = median(
        records
            .iter()
            .map(|r| Pacer::unshaded(r.display_ms, r.cache.ms.shade))
            .collect(),
    );
    let floor = pacer.floor();
    let at_floor = records
        .iter()
        .filter(|r| r.cache.requested <= floor)
        .count();
    let mut line = format!(
        "paced to {} ms: {samples:.0} sample{} a frame (median; {floor} to {}), {passes:.1} ms a frame without its shading",
        // The option is read as an f32: printed as one, 0.1 reads 0.1.
        target as f32,
        if samples == 1.0 { "" } else { "s" },
        pacer.max
    );
    // With a floor at the budget the pacer has no choice, and a frame at it says nothing.
    if floor < pacer.max && 2 * at_floor > records.len() {
        let why = if passes >= target {
            "the other passes alone take longer than the target"
        } else {
            "the other passes and the fewest samples take longer than the target"
        };
        line += &format!(
            "; {at_floor} of {} frames at the fewest samples: {why} at this size on this machine (a smaller image or a longer --frame-ms leaves room for samples)",
            records.len()
        );
    }
    Some(line)
}

/// Latency from each camera change to the frame where 95% of the pixels show fresh points,
/// in frames and ms (the first frame after a change always shows it: every frame
/// reprojects with the current camera); and the count of changes overtaken by the next
/// change, or by the end, before that.
pub fn latencies(records: &[FrameRecord]) -> (Vec<(u32, f64)>, usize) {
    let mut done = Vec::new();
    let mut pending: Option<(u32, f64)> = None;
    let mut overtaken = 0;
    for r in records {
        if r.camera_changed {
            overtaken += pending.is_some() as usize;
            pending = Some((r.frame, 0.0));
        }
        if let Some((f0, ms)) = pending.as_mut() {
            *ms += r.display_ms;
            if r.cache.fresh >= 0.95 {
                done.push((r.frame - *f0 + 1, *ms));
                pending = None;
            }
        }
    }
    (done, overtaken + pending.is_some() as usize)
}

/// Prints the summary of a session (`who` names the command, `opts` its settings) and
/// writes the records to `stats` (.json, else CSV).
pub fn finish(
    who: &str,
    opts: &DisplayOptions,
    records: &[FrameRecord],
    stats: Option<&Path>,
) -> Result<()> {
    let (w, h) = opts.size;
    let report = |frames: Vec<&FrameRecord>, what: &str| {
        if let Some((m, p95, p99)) = frame_times(frames.iter().copied()) {
            eprintln!(
                "{who}: {} {what}, frame time median {m:.1} ms, p95 {p95:.1}, p99 {p99:.1}",
                frames.len()
            );
        }
    };
    report(records.iter().collect(), &format!("frames {w}x{h}"));
    // The frames the solver ran beside, apart: the display's rate while it competes for
    // the cores (and, in a walk that starts with an empty cache, while the cache fills).
    let solving = records.iter().filter(|r| r.solving).collect();
    report(solving, "frames while the solver ran");
    if let Some(line) = pacing(records, &Pacer::of_session(opts)) {
        eprintln!("{who}: {line}");
    }
    let (mut done, unreached) = latencies(records);
    let changes = done.len() + unreached;
    if changes > 0 {
        done.sort_by(|a, b| a.1.total_cmp(&b.1));
        let median = done.get(done.len() / 2).copied();
        eprintln!(
            "{who}: {changes} camera changes: first updated frame after 1 frame; 95% fresh reached after {} of them{}",
            done.len(),
            median.map_or(String::new(), |(f, ms)| format!(
                " (median {f} frame{}, {ms:.0} ms)",
                if f == 1 { "" } else { "s" }
            ))
        );
    }
    if let Some(p) = stats {
        write_stats(records, p)?;
    }
    Ok(())
}

fn write_stats(records: &[FrameRecord], p: &Path) -> Result<()> {
    let text = if p.extension().is_some_and(|e| e == "json") {
        serde_json::to_string_pretty(records)?
    } else {
        let mut s = String::from(
            "frame,time,display_ms,camera_changed,points,projected,culled,filled,empty,requested,traced,fresh,recoloured,epoch,solving,project_ms,cull_ms,priority_ms,shade_ms,insert_ms,fill_ms\n",
        );
        for r in records {
            let c = &r.cache;
            let m = &c.ms;
            s += &format!(
                "{},{},{:.3},{},{},{},{},{},{},{},{},{:.4},{},{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}\n",
                r.frame,
                r.time,
                r.display_ms,
                r.camera_changed as u8,
                c.points,
                c.projected,
                c.culled,
                c.filled,
                c.empty,
                c.requested,
                c.traced,
                c.fresh,
                c.recoloured,
                c.epoch,
                r.solving as u8,
                m.project,
                m.cull,
                m.priority,
                m.shade,
                m.insert,
                m.fill
            );
        }
        s
    };
    std::fs::write(p, text).with_context(|| format!("writing {}", p.display()))
}

/// A path for statistics, checked before any work is spent.
pub fn check_stats_path(p: &Option<PathBuf>) -> Result<()> {
    if let Some(p) = p {
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            anyhow::ensure!(dir.is_dir(), "{}: no such directory", dir.display());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feeds `pacer` frames whose passes take `passes` ms and whose samples `cost` ms each,
    /// as the display would, and returns the budgets it chose.
    fn feed(pacer: &mut Pacer, passes: f64, cost: f64, frames: usize) -> Vec<usize> {
        (0..frames)
            .map(|_| {
                let n = pacer.budget();
                let shade = n as f64 * cost;
                pacer.update(passes + shade, shade, n);
                n
            })
            .collect()
    }

    #[test]
    fn the_pacer_fits_the_samples_to_the_time_left() {
        // 8 ms of passes and 1 us a sample leave 8,000 samples in a 16 ms frame.
        let mut p = Pacer::new(15_000, Some(16.0));
        let budgets = feed(&mut p, 8.0, 0.001, 20);
        assert_eq!(budgets[0], 15_000, "the first frame has nothing to go by");
        let last = *budgets.last().unwrap();
        assert!((7_990..=8_010).contains(&last), "{budgets:?}");
        // Samples turning twice as dear (caustics in view): the count follows, halving
        // within a few frames.
        let budgets = feed(&mut p, 8.0, 0.002, 20);
        assert_eq!(budgets[0], last, "{budgets:?}");
        assert!(budgets[5] < 4_600, "{budgets:?}");
        let last = *budgets.last().unwrap();
        assert!((3_990..=4_030).contains(&last), "{budgets:?}");
    }

    #[test]
    fn the_pacer_keeps_between_its_floor_and_the_budget() {
        // Passes alone over the target: the floor, a fifth of the budget.
        let mut p = Pacer::new(15_000, Some(16.0));
        let budgets = feed(&mut p, 30.0, 0.001, 10);
        assert_eq!(*budgets.last().unwrap(), 3_000);
        // Cheap frames: never above the budget.
        let mut p = Pacer::new(15_000, Some(16.0));
        assert!(feed(&mut p, 1.0, 1e-6, 10).iter().all(|&n| n == 15_000));
        // No target: always the budget, whatever the frames cost.
        let mut p = Pacer::new(15_000, None);
        assert!(feed(&mut p, 30.0, 0.01, 10).iter().all(|&n| n == 15_000));
    }

    /// A frame that shaded `samples` in `shade` of its `display` ms.
    fn paced_frame(display: f64, shade: f64, samples: usize) -> FrameRecord {
        let mut cache = FrameStats {
            requested: samples,
            traced: samples,
            ..Default::default()
        };
        cache.ms.shade = shade;
        FrameRecord {
            frame: 0,
            time: 0.0,
            display_ms: display,
            camera_changed: false,
            solving: true,
            cache,
        }
    }

    #[test]
    fn the_summary_says_when_the_target_leaves_the_samples_no_room() {
        let pacer = Pacer::new(15_000, Some(16.0));
        assert_eq!(pacer.floor(), 3_000);
        // Passes of 18-20 ms: the floor in 3 frames of 4 (the upper median of 18, 19, 20, 20).
        let slow: Vec<_> = [(21.0, 2.0, 3_000), (22.0, 2.0, 3_000), (20.0, 2.0, 3_000)]
            .into_iter()
            .chain([(30.0, 10.0, 15_000)])
            .map(|(d, s, n)| paced_frame(d, s, n))
            .collect();
        let line = pacing(&slow, &pacer).unwrap();
        assert!(
            line.starts_with(
                "paced to 16 ms: 3000 samples a frame (median; 3000 to 15000), 20.0 ms"
            ),
            "{line}"
        );
        assert!(
            line.contains("3 of 4 frames at the fewest samples"),
            "{line}"
        );
        assert!(
            line.contains("the other passes alone take longer"),
            "{line}"
        );
        // Passes of 14 ms and the floor's samples 4 ms more: over the target together.
        let both: Vec<_> = (0..4).map(|_| paced_frame(18.0, 4.0, 3_000)).collect();
        let line = pacing(&both, &pacer).unwrap();
        assert!(
            line.contains("the other passes and the fewest samples take longer"),
            "{line}"
        );
        // A floor at the budget leaves the pacer no choice: nothing to say of it.
        let tiny = Pacer::new(1, Some(16.0));
        let line = pacing(&[paced_frame(30.0, 0.1, 1)], &tiny).unwrap();
        assert!(
            line.contains("1 sample a frame") && !line.contains("fewest"),
            "{line}"
        );
        // Room to spare: no such clause.
        let fast: Vec<_> = (0..4).map(|_| paced_frame(15.0, 7.0, 8_000)).collect();
        let line = pacing(&fast, &pacer).unwrap();
        assert!(
            line.contains("8000 samples a frame") && line.contains("8.0 ms"),
            "{line}"
        );
        assert!(!line.contains("fewest"), "{line}");
        // Without a target, or without frames: nothing to say.
        assert_eq!(pacing(&fast, &Pacer::new(15_000, None)), None);
        assert_eq!(pacing(&[], &pacer), None);
    }

    #[test]
    fn the_pacer_survives_frames_without_samples_or_with_broken_times() {
        let mut p = Pacer::new(1_000, Some(16.0));
        p.update(10.0, 0.0, 0);
        // No sample measured yet: the whole budget.
        assert_eq!(p.budget(), 1_000);
        p.update(f64::NAN, 1.0, 10);
        p.update(f64::INFINITY, 1.0, 10);
        assert_eq!(p.budget(), 1_000);
        p.update(12.0, 2.0, 1_000);
        // 10 ms of passes, 2 us a sample: 3,000 fit, capped at the budget.
        assert_eq!(p.budget(), 1_000);
        p.update(16.5, 0.5, 1_000);
        assert!(p.budget() >= 200 && p.budget() <= 1_000);
    }
}
