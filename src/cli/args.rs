//! Command-line syntax.
use super::stream::Format;
use clap::{Args, Parser, Subcommand};
use radcast::radiosity::{DirectLight, Named, Quality};
use std::path::PathBuf;

/// radcast: global illumination including caustics, shown while you walk through a scene.
#[derive(Parser, Debug)]
#[command(name = "radcast", version, about)]
pub struct Cli {
    /// Worker threads for parallel work (default: all cores).
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    /// MGF: unknown entities and the cases the reader tolerates are errors (as `strict = true`
    /// in every `[[import]]`).
    #[arg(long, global = true)]
    pub strict: bool,
    /// Do not print the warnings of loading a scene (`info` still counts them).
    #[arg(long, global = true)]
    pub quiet: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Print what a scene holds: primitives by shape, materials, emitters, bounds.
    Info {
        /// Scene file (.toml or .mgf).
        scene: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Render the ground truth with the reference path tracer (or, with --flat, the
    /// ground truth of a flat render with the light tracer).
    Reference(ReferenceArgs),
    /// Solve the diffuse light transport (hierarchical radiosity with clustering) and print
    /// the statistics.
    Solve {
        /// Scene file (.toml or .mgf).
        scene: PathBuf,
        /// Solver settings.
        #[command(flatten)]
        solver: SolverArgs,
        /// Write the statistics as JSON.
        #[arg(long)]
        stats: Option<PathBuf>,
        /// Save the solution to this file, for `render`, `stream` and `view --solution`
        /// (the snapshot and its display grids, with the scene's hash: see
        /// `radcast::solution`).
        #[arg(long, value_name = "SOLUTION")]
        save: Option<PathBuf>,
    },
    /// Render the final image: the reconstructed radiosity plus ray-traced specular paths
    /// (or, with --flat, the per-element radiosity alone).
    Render {
        /// Scene file (.toml or .mgf).
        scene: PathBuf,
        /// Output image (.exr linear, .png sRGB).
        #[arg(short, long)]
        output: PathBuf,
        /// Eye rays look up the radiosity snapshot only: each element's constant radiance, no
        /// reconstruction, no specular paths (for debugging the solver).
        #[arg(long)]
        flat: bool,
        /// Solver settings.
        #[command(flatten)]
        solver: SolverArgs,
        /// Eye rays per pixel along each axis (k x k per pixel; 4 x 4 keeps the edges of bright
        /// lights from dominating the RMSE: on the Cornell box 0.062 at 2 x 2, 0.039 at 4 x 4).
        #[arg(long, default_value_t = 4)]
        strata: u32,
        /// Image width (default: the scene camera's).
        #[arg(long)]
        width: Option<u32>,
        /// Image height (default: the scene camera's).
        #[arg(long)]
        height: Option<u32>,
        /// Exposure multiplier for PNG output (default: the scene camera's `exposure`).
        #[arg(long)]
        exposure: Option<f32>,
        /// Write the solver statistics and render time as JSON.
        #[arg(long, conflicts_with_all = ["solution", "camera_path"])]
        stats: Option<PathBuf>,
        /// Render a saved solution (`solve --save`) instead of solving; the solver settings
        /// are then the solution's.
        #[command(flatten)]
        saved: SolutionArg,
        /// Render every frame of a camera path (lines `t ex ey ez tx ty tz`) at final
        /// quality; --output is then a pattern such as `out/frame-{:05}.png`, `{:05}` being
        /// the frame's index in the whole path.
        #[arg(long, value_name = "PATH")]
        camera_path: Option<PathBuf>,
        /// Frames per second of the clock the camera path is read with (frame f is at time
        /// f / fps).
        #[arg(long, default_value_t = 30.0, requires = "camera_path")]
        fps: f32,
        /// The frames to render, `A..B`: A included, B excluded, counted in the whole path
        /// (default: the whole path). Shards render the same frames as one run.
        #[arg(long, value_name = "A..B", value_parser = frame_range, requires = "camera_path")]
        frames: Option<(u32, u32)>,
        /// Skip the frames already on disk (those that read back as whole images of the
        /// right size), so that a preempted task restarts where it stopped.
        #[arg(long, requires = "camera_path")]
        resume: bool,
    },
    /// Run time against error: a ladder of quality settings, each solved and rendered and
    /// compared with a reference image, and the reference path tracer at matched times.
    BenchError {
        /// Scene file (.toml or .mgf).
        scene: PathBuf,
        /// Reference image (.exr); the renders take its size.
        #[arg(long = "ref")]
        reference: PathBuf,
        /// Write the table as CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Draw the time/error curves (log-log) as a PNG.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Compare flat renders (against a `reference --flat` image) instead of final ones.
        #[arg(long)]
        flat: bool,
        /// Eye rays per pixel along each axis.
        #[arg(long, default_value_t = 4)]
        strata: u32,
        /// Skip the path tracer at matched times.
        #[arg(long)]
        no_path_tracer: bool,
        /// Write each rung's image into this directory.
        #[arg(long)]
        images: Option<PathBuf>,
    },
    /// Stream frames from the render cache without a window: the solver on its own thread,
    /// the display shading its samples on a pool of its own.
    Stream {
        /// Scene file (.toml or .mgf).
        scene: PathBuf,
        /// Frames to render.
        #[arg(long, default_value_t = 100)]
        frames: u32,
        /// Output directory for a PNG sequence, or `-` for frames on stdout (see --format).
        #[arg(long)]
        out: PathBuf,
        /// Encoding of frames on stdout.
        #[arg(long, value_enum, default_value_t = Format::Rgb24)]
        format: Format,
        /// Camera path: lines `t ex ey ez tx ty tz` (default: the scene's camera, still).
        #[arg(long)]
        camera_path: Option<PathBuf>,
        /// Frames per second of the virtual clock the camera path is read with.
        #[arg(long, default_value_t = 30.0)]
        fps: f32,
        /// One solver step per frame on the display thread: the same frames every run.
        #[arg(long)]
        deterministic: bool,
        /// Display settings.
        #[command(flatten)]
        display: DisplayArgs,
        /// Solver settings.
        #[command(flatten)]
        solver: SolverArgs,
        /// A saved solution to show (`solve --save`): no solver runs.
        #[command(flatten)]
        saved: SolutionArg,
    },
    /// Walk through a scene in a window (built with `--features window`): W/S/A/D move,
    /// arrows turn, R/F rise and sink, Shift is faster; H prints every key.
    View {
        /// Scene file (.toml or .mgf).
        scene: PathBuf,
        /// Directory for screenshots (P), recorded camera paths (Space) and, with --record,
        /// the frames shown while recording.
        #[arg(long, default_value = ".")]
        out: PathBuf,
        /// While recording (Space), also save every displayed frame as a PNG.
        #[arg(long)]
        record: bool,
        /// Quit after this many frames (for scripts; default: when the window closes).
        #[arg(long)]
        frames: Option<u32>,
        /// Display settings.
        #[command(flatten)]
        display: DisplayArgs,
        /// Solver settings.
        #[command(flatten)]
        solver: SolverArgs,
        /// A saved solution to show (`solve --save`): no solver runs.
        #[command(flatten)]
        saved: SolutionArg,
    },
    /// Compare a test image against a reference: RMSE, relMSE, mean ratio per channel.
    Compare {
        /// Reference image (.exr or .png).
        reference: PathBuf,
        /// Test image (.exr or .png).
        test: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// The scheduling priority of the solver's threads in `stream` and `view`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverPriority {
    /// The lowest (`SCHED_IDLE` on Linux, else nice 19), yielding the core every 50 us of
    /// work: the solver takes what the display leaves.
    Low,
    /// The display's.
    Normal,
}

/// The render cache's display settings, shared by `stream` and `view`.
#[derive(Args, Debug, Clone)]
pub struct DisplayArgs {
    /// Samples shaded per frame, as a fraction of the pixels.
    #[arg(long, default_value_t = 0.05)]
    pub budget: f32,
    /// Target display time per frame (ms): fewer samples are shaded when a frame would take
    /// longer, down to a fifth of --budget (default: off, the whole budget every frame:
    /// along a camera path a fifth of the budget made the error five times larger).
    /// Ignored with --deterministic (timings do not repeat).
    #[arg(long)]
    pub frame_ms: Option<f32>,
    /// Threads of the display's pool while the solver runs (the solver uses --threads;
    /// once it has converged the display uses every core). Default: every core when the
    /// solver's priority is low, else 1.
    #[arg(long)]
    pub display_threads: Option<usize>,
    /// Scheduling priority of the solver's threads: `low` gives the display the cores it
    /// needs and the solver the rest (the default of `view`); `normal` shares them (the
    /// default of `stream`, with one display thread: a core each).
    #[arg(long, value_enum)]
    pub solver_priority: Option<SolverPriority>,
    /// Image width (default: the scene camera's).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height (default: the scene camera's).
    #[arg(long)]
    pub height: Option<u32>,
    /// Per-frame statistics (.csv, or .json).
    #[arg(long)]
    pub stats: Option<PathBuf>,
    /// Seed of the render cache's samples.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// The reference renderers' settings.
#[derive(Args, Debug, Clone)]
pub struct ReferenceArgs {
    /// Scene file (.toml or .mgf).
    pub scene: PathBuf,
    /// Samples per pixel (path tracer).
    #[arg(long, default_value_t = 64)]
    pub spp: u32,
    /// Output image (.exr linear, .png sRGB).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Image width (default: the scene camera's).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height (default: the scene camera's).
    #[arg(long)]
    pub height: Option<u32>,
    /// Exposure multiplier for PNG output (default: the scene camera's `exposure`).
    #[arg(long)]
    pub exposure: Option<f32>,
    /// Write the render statistics (paths, rays, throughput) as JSON.
    #[arg(long)]
    pub stats: Option<PathBuf>,
    /// Render what `render --flat` should show if the radiosity were exact: emission and
    /// diffuse reflection at the first hit, caustics included, by light tracing.
    #[arg(long)]
    pub flat: bool,
    /// Photons for --flat and --composite.
    #[arg(long, default_value_t = 20_000_000)]
    pub photons: u64,
    /// The final render's ground truth for caustic scenes: pixels whose centre ray first
    /// meets a purely diffuse surface take the light tracer's value (what a path tracer
    /// finds only by chance there), the others the path tracer's.
    #[arg(long, conflicts_with = "flat")]
    pub composite: bool,
}

/// Settings of the radiosity solver shared by the commands that solve.
#[derive(Args, Debug, Clone)]
pub struct SolverArgs {
    /// Preset: eps, minimum element area, quadrature, visibility rays and phi_ct.
    #[arg(long, default_value_t = Quality::Default, value_parser = named::<Quality>())]
    pub quality: Quality,
    /// BFA threshold as a fraction of the total emitted power (overrides the preset).
    #[arg(long)]
    pub eps: Option<f32>,
    /// Minimum element area in square scene units (overrides the preset).
    #[arg(long)]
    pub min_area: Option<f32>,
    /// Iteration cap.
    #[arg(long)]
    pub max_iterations: Option<u32>,
    /// Power per particle (phi_ct) as a fraction of the total emitted power (overrides the
    /// preset: smaller means more particles, sharper caustics, a slower solve).
    #[arg(long)]
    pub phi_ct: Option<f32>,
    /// Particles a link accumulates over iterations, in units of its current n_RS
    /// (overrides the preset).
    #[arg(long)]
    pub particle_passes: Option<u32>,
    /// Extra smoothing passes of the display grids (default 0: on the Cornell box each pass
    /// raised the relMSE, 3.0e-3 to 4.1e-3 to 5.1e-3).
    #[arg(long)]
    pub smooth: Option<u32>,
    /// Where the emitters' direct light is computed: `render` (shadow rays from every
    /// diffuse point the final render and the display shade: sharp shadows, no leaks),
    /// `radiosity` (the solution carries it, as in the paper), or `auto` (`render` when the
    /// emitters cover at most 5% of the scene's surface).
    #[arg(long, default_value_t = DirectLight::Auto, value_parser = named::<DirectLight>())]
    pub direct: DirectLight,
    /// Memory the solver may hold in elements, links and particles, as bytes or with a
    /// K/M/G suffix (binary: 512M, 2G). Past it refinement stops and particles are capped,
    /// with a "budget reached" warning, instead of running out of memory. Default: a
    /// quarter of the machine's memory, at most 1G.
    #[arg(long, value_parser = memory_size)]
    pub memory_limit: Option<u64>,
}

/// `--memory-limit`: bytes, or a number with a binary K, M or G suffix.
fn memory_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (num, unit) = match t.char_indices().last() {
        Some((i, c)) if c.is_ascii_alphabetic() => (&t[..i], c.to_ascii_uppercase()),
        _ => (t, 'B'),
    };
    let shift = match unit {
        'B' => 0,
        'K' => 10,
        'M' => 20,
        'G' => 30,
        _ => return Err(format!("unknown unit {unit:?}: use K, M or G")),
    };
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a size (bytes, or a number with K, M or G)"))?;
    let bytes = v * (1u64 << shift) as f64;
    if !(bytes.is_finite() && bytes >= (1u64 << 20) as f64 && bytes <= u64::MAX as f64) {
        return Err(format!("{s:?}: the limit must be at least 1M"));
    }
    Ok(bytes as u64)
}

/// A [`Named`] setting's parser, with its names as clap's possible values (for `--help`
/// and its error messages): `--quality`, `--direct`.
fn named<T: Named + Send + Sync>() -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(T::CHOICES.iter().map(|q| q.name()))
        .try_map(|name| T::from_name(&name))
}

/// `--solution`, shared by `render`, `stream` and `view`.
#[derive(Args, Debug, Clone)]
pub struct SolutionArg {
    /// A saved solution (`radcast solve SCENE --save FILE`) of this scene: the solve is
    /// skipped, and the solver settings are the solution's.
    #[arg(long, value_name = "FILE")]
    pub solution: Option<PathBuf>,
}

/// `--frames A..B`: the frames A (included) to B (excluded).
fn frame_range(s: &str) -> Result<(u32, u32), String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("expected A..B (got {s:?})"))?;
    let n = |x: &str| {
        x.trim()
            .parse::<u32>()
            .map_err(|e| format!("{x:?} in {s:?}: {e}"))
    };
    let (a, b) = (n(a)?, n(b)?);
    if a >= b {
        return Err(format!("{s:?} holds no frame: A must be less than B"));
    }
    Ok((a, b))
}
