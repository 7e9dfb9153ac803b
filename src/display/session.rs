//! The display session `stream` and `view` share: the solver thread, the display's pool and
//! render cache, and the per-frame records.
//!
//! Two threads and two pools: the solver thread iterates and publishes snapshots into a
//! [`SnapshotSlot`] (latest wins; neither side waits for the other), using the global rayon
//! pool (`--threads`), and tells the display of each one on a channel; the display thread
//! runs the render cache frame by frame on a pool of its own (`--display-threads`). With
//! `background_solver` (the window's default) the solver's threads run in the background
//! ([`crate::sched`]: the lowest scheduling priority, and frequent yields) and the display's
//! pool has every core: the display takes the cores it needs when it needs them and the
//! solver the rest, so a frame never waits for the solver (the measured cost and gain are in
//! `docs/performance.md`). Without it (`stream`'s default, one display thread) each side has a
//! core, and the solution advances as much per frame as it can; once the solver has
//! converged the display moves to a pool of all cores. The frames do not depend on the pool's
//! size. With `deterministic` the solver instead takes one step per frame on the display
//! thread, so that fixed seeds and budgets give the same frames every time.
//!
//! Invariants: the display sees the solver only through the snapshots and the channel's
//! news of them; it waits only for the very first snapshot; the solver thread is stopped and
//! joined before [`run`] returns.

use super::cache::{FrameStats, RenderCache, Stage};
use super::pacer::Pacer;
use super::stats::SessionStats;
use crate::accel::Accel;
use crate::lights::Lights;
use crate::radiosity::{Snapshot, SnapshotSlot, Solver, SolverParams};
use crate::render::full::{FullParams, Shader};
use crate::render::CameraRig;
use crate::scene::Scene;
use crate::Rgb;
use crossbeam::channel::{Receiver, TryRecvError};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Light samples per diffuse point the display shades, when the snapshots leave the direct
/// light to the renderer: a point is shaded once and then kept (a new snapshot changes only
/// its indirect part), so its light samples' noise stays on the image while the camera moves.
const DISPLAY_LIGHT_SAMPLES: u32 = 4;

/// The settings of the samples the display shades (the final render's, with
/// [`DISPLAY_LIGHT_SAMPLES`]); probes and benches of the render cache use the same.
pub fn shader_params() -> FullParams {
    FullParams {
        light_samples: DISPLAY_LIGHT_SAMPLES,
        ..FullParams::default()
    }
}

/// Settings of a display session.
#[derive(Clone, Debug)]
pub struct DisplayOptions {
    /// Frame size.
    pub size: (u32, u32),
    /// Samples a frame, as a fraction of the pixels.
    pub budget: f32,
    /// Target display time of a frame (ms): the sample count shrinks to fit it, down to
    /// [`super::pacer::MIN_BUDGET_SHARE`] of the budget. `None`: every frame shades the whole
    /// budget (and always with `deterministic`, as timings do not repeat).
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

/// Why a display session could not start.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The scene has nothing to solve.
    #[error("the scene has no objects: nothing to solve")]
    NoObjects,
    /// A thread pool could not be built.
    #[error("building the display pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
    /// The solver thread could not be started.
    #[error("starting the solver thread: {0}")]
    SolverThread(#[source] std::io::Error),
    /// The solver thread ended (it panicked) before its first snapshot.
    #[error("the solver stopped before its first snapshot")]
    SolverStopped,
    /// The solver failed (a statistic or a radiosity turned non-finite): its snapshots
    /// cannot be shown.
    #[error("the solver failed: {0}")]
    SolverFailed(String),
}

/// What the solver thread tells the display after each snapshot it publishes.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Published {
    /// The snapshot is of the converged solution: the last one.
    converged: bool,
    /// The solver met its convergence test (false when it stopped at its iteration cap).
    met: bool,
    /// With the last snapshot: why the solver failed, if it did, and its warnings (a budget
    /// reached).
    end: Option<(Option<String>, Vec<String>)>,
}

impl Published {
    /// The news of `solver`'s latest step.
    fn of(solver: &Solver, converged: bool) -> Self {
        let failed = solver.error().map(str::to_string);
        Published {
            converged: converged || failed.is_some(),
            met: solver.stats().converged,
            end: (converged || failed.is_some()).then(|| (failed, solver.stats().warnings.clone())),
        }
    }
}

/// A running display: the render cache fed by a solver. Made by [`run`].
pub struct Display<'a> {
    scene: &'a Scene,
    accel: &'a Accel,
    slot: &'a SnapshotSlot,
    lockstep: Option<Solver<'a>>,
    /// The solver thread's news (`None` in lockstep).
    news: Option<Receiver<Published>>,
    /// The solver has converged (in lockstep, or as its news said).
    converged: bool,
    /// Whether the solver, once it has stopped, met its convergence test.
    met: bool,
    /// Why the solver failed, once it has.
    failed: Option<String>,
    /// The scene's emitters, gathered once for every frame's shader.
    lights: Lights,
    /// The solver's warnings, once it has stopped.
    warnings: Vec<String>,
    /// The display's pool while the solver runs, and once it has converged.
    pool: rayon::ThreadPool,
    /// `None` when the first has every core already.
    idle_pool: Option<rayon::ThreadPool>,
    cache: RenderCache,
    pacer: Pacer,
    prev: Option<CameraRig>,
    /// The session's statistics so far, in constant memory (the records are not kept).
    stats: SessionStats,
    /// The last [`RECENT`] records, newest last.
    recent: std::collections::VecDeque<FrameRecord>,
}

/// Records a [`Display`] keeps (the window's title averages them).
pub const RECENT: usize = 32;

/// The machine's cores: the display's pool once the solver has converged, and the default
/// pool of a display whose solver runs in the background.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Where a display session's solution comes from.
#[derive(Clone, Debug)]
pub enum Source {
    /// Solve the scene with these settings while the display runs.
    Solve(SolverParams),
    /// A converged solution (a saved one, `crate::solution`): no solver runs, and every
    /// frame shows this snapshot.
    Saved(Arc<Snapshot>),
}

/// Builds the accelerator, starts the solver (on its own thread unless `deterministic`),
/// and runs `body` on a [`Display`]; stops the solver when `body` returns.
pub fn run<R, E: From<SessionError>>(
    scene: &Scene,
    params: SolverParams,
    opts: &DisplayOptions,
    body: impl FnOnce(&mut Display) -> Result<R, E>,
) -> Result<R, E> {
    run_from(scene, Source::Solve(params), opts, body)
}

/// [`run`] with the solution from `source`: with [`Source::Saved`] the display starts
/// converged, on the pool of every core, and no solver thread is started.
pub fn run_from<R, E: From<SessionError>>(
    scene: &Scene,
    source: Source,
    opts: &DisplayOptions,
    body: impl FnOnce(&mut Display) -> Result<R, E>,
) -> Result<R, E> {
    let (w, h) = opts.size;
    let accel = Accel::build(scene);
    let pool_of = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .thread_name(|i| format!("display-{i}"))
            .build()
            .map_err(SessionError::from)
    };
    let cores = cores();
    let pool = pool_of(opts.display_threads)?;
    let idle_pool = (opts.display_threads < cores)
        .then(|| pool_of(cores))
        .transpose()?;
    let slot = SnapshotSlot::new();
    let stop = AtomicBool::new(false);
    let solver = match source {
        Source::Solve(params) => Some(Solver::new(scene, params).ok_or(SessionError::NoObjects)?),
        Source::Saved(snapshot) => {
            slot.publish(snapshot);
            None
        }
    };
    let saved = solver.is_none();
    std::thread::scope(|sc| {
        let (lockstep, news) = match solver {
            None => (None, None),
            Some(solver) if opts.deterministic => (Some(solver), None),
            Some(mut solver) => {
                // Unbounded: the solver never waits for the display, and the display drains the
                // news every frame (a few bytes a snapshot).
                let (tell, news) = crossbeam::channel::unbounded();
                let (slot, stop) = (&slot, &stop);
                if opts.background_solver {
                    // The solver's parallel work runs on the global pool: every one of its
                    // threads, and the solver thread below, gives way to the display.
                    rayon::broadcast(|_| crate::sched::enter());
                }
                let background = opts.background_solver;
                let solver_thread = std::thread::Builder::new().name("solver".into());
                solver_thread
                    .spawn_scoped(sc, move || {
                        if background {
                            crate::sched::enter();
                        }
                        loop {
                            let converged = solver.step();
                            slot.publish(Arc::new(solver.snapshot()));
                            // The display may have gone (its body returned): nothing to tell.
                            let news = Published::of(&solver, converged);
                            let last = news.converged;
                            let _ = tell.send(news);
                            if last || stop.load(Ordering::Relaxed) {
                                break;
                            }
                        }
                    })
                    .map_err(SessionError::SolverThread)?;
                (None, Some(news))
            }
        };
        let mut d = Display {
            scene,
            accel: &accel,
            slot: &slot,
            lockstep,
            news,
            converged: saved,
            // A saved solution was checked when it was solved (`solve --save` says so).
            met: saved,
            failed: None,
            warnings: Vec::new(),
            pool,
            idle_pool,
            cache: RenderCache::new(w, h, opts.seed),
            lights: Lights::new(scene),
            pacer: Pacer::of_session(opts),
            prev: None,
            stats: SessionStats::new(opts),
            recent: std::collections::VecDeque::with_capacity(RECENT),
        };
        let out = body(&mut d);
        stop.store(true, Ordering::Relaxed);
        out
    })
}

impl Display<'_> {
    /// Takes in the solver thread's news; with `wait`, blocks until there is some. Returns
    /// false when the solver thread has ended.
    fn hear(&mut self, wait: bool) -> bool {
        let Some(news) = &self.news else {
            return true;
        };
        let mut got = |p: Published| {
            self.converged |= p.converged;
            self.met |= p.met;
            if let Some((failed, warnings)) = p.end {
                self.failed = failed;
                self.warnings = warnings;
            }
        };
        if wait {
            match news.recv() {
                Ok(p) => got(p),
                Err(_) => return false,
            }
        }
        loop {
            match news.try_recv() {
                Ok(p) => got(p),
                Err(TryRecvError::Empty) => return true,
                Err(TryRecvError::Disconnected) => return false,
            }
        }
    }

    /// One frame from `rig`, with `next` the camera expected one frame later (equal to `rig`
    /// when it holds still); `time` goes into the record. Returns the frame's record, or
    /// [`SessionError::SolverStopped`] if the solver thread ended (it panicked) before
    /// publishing its first snapshot.
    pub fn frame(
        &mut self,
        rig: &CameraRig,
        next: &CameraRig,
        time: f32,
    ) -> Result<&FrameRecord, SessionError> {
        if let Some(s) = self.lockstep.as_mut() {
            if !self.converged {
                let converged = s.step();
                let news = Published::of(s, converged);
                self.converged = news.converged;
                self.met = news.met;
                if let Some((failed, warnings)) = news.end {
                    self.failed = failed;
                    self.warnings = warnings;
                }
                self.slot.publish(Arc::new(s.snapshot()));
            }
        }
        self.hear(false);
        // The display waits only for the very first snapshot, which can take seconds (the
        // Soda Shoppe): on the channel, not spinning.
        let snapshot: Arc<Snapshot> = loop {
            if let Some(s) = self.slot.latest() {
                break s;
            }
            if !self.hear(true) && self.slot.latest().is_none() {
                return Err(SessionError::SolverStopped);
            }
        };
        // After the wait: the news of a failure can come with the very first snapshot.
        if let Some(why) = &self.failed {
            return Err(SessionError::SolverFailed(why.clone()));
        }
        let solving = !self.converged;
        // Timed from here: the solver's work (in lockstep) and the wait for its first
        // snapshot are not the display's.
        let t0 = Instant::now();
        let moving = next != rig;
        let camera_changed = self.prev.is_some_and(|p| p != *rig);
        self.prev = Some(*rig);
        let shader = Shader::with_lights(
            self.scene,
            self.accel,
            &snapshot,
            shader_params(),
            &self.lights,
        );
        let (cache, budget) = (&mut self.cache, self.pacer.budget());
        // In lockstep the solver shares this thread: its cores are never idle.
        let pool = match &self.idle_pool {
            Some(all) if self.lockstep.is_none() && self.converged => all,
            _ => &self.pool,
        };
        let st = pool.install(|| cache.frame(rig, next, &snapshot, &shader, budget, moving));
        let frame = self.stats.frames() as u32;
        let display_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.pacer.update(display_ms, st.ms.shade, st.traced);
        let r = FrameRecord {
            frame,
            time,
            display_ms,
            camera_changed,
            solving,
            cache: st,
        };
        self.stats.push(&r);
        if self.recent.len() == RECENT {
            self.recent.pop_front();
        }
        self.recent.push_back(r);
        Ok(&self.recent[self.recent.len() - 1])
    }

    /// Whether a frame can be shown without waiting: the solver has published its first
    /// snapshot (always, in lockstep, where the frame takes the step itself);
    /// [`SessionError::SolverStopped`] if it never will.
    pub fn ready(&mut self) -> Result<bool, SessionError> {
        if self.lockstep.is_some() || self.slot.latest().is_some() {
            return Ok(true);
        }
        // The solver publishes before it tells: gone without a snapshot, it never will.
        if !self.hear(false) && self.slot.latest().is_none() {
            return Err(SessionError::SolverStopped);
        }
        Ok(self.slot.latest().is_some())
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

    /// How the solver ended, as far as the display has heard: `None` while it runs,
    /// `Some(true)` once it converged, `Some(false)` when it stopped at its iteration cap
    /// without converging (the frames show that unconverged solution).
    pub fn solver_outcome(&self) -> Option<bool> {
        self.converged.then_some(self.met)
    }

    /// The solver's warnings (a memory budget reached), once it has stopped.
    pub fn solver_warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The statistics of the frames so far (their records are not kept: a caller that
    /// wants them all writes each [`Display::frame`] returns).
    pub fn stats(&self) -> &SessionStats {
        &self.stats
    }

    /// The last [`RECENT`] frames' records, oldest first.
    pub fn recent(&self) -> impl ExactSizeIterator<Item = &FrameRecord> {
        self.recent.iter()
    }
}

/// A converged solution ready to shade: what a render cache without a solver beside it
/// needs (the probes, the benches and the tests that measure the cache's own work).
pub struct Converged {
    /// The scene's accelerator.
    pub accel: Accel,
    /// The converged solution.
    pub snapshot: Snapshot,
}

impl Converged {
    /// Solves `scene` with `params` to convergence and builds its accelerator.
    pub fn solve(scene: &Scene, params: SolverParams) -> Result<Self, SessionError> {
        let mut solver = Solver::new(scene, params).ok_or(SessionError::NoObjects)?;
        solver.solve(|_| {});
        Ok(Converged {
            accel: Accel::build(scene),
            snapshot: solver.snapshot(),
        })
    }

    /// The shader of the render cache's samples over this solution.
    pub fn shader<'a>(&'a self, scene: &'a Scene, params: FullParams) -> Shader<'a> {
        Shader::new(scene, &self.accel, &self.snapshot, params)
    }
}
