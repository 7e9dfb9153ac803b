//! What each subcommand does.
use super::args::{Cli, Command, DisplayArgs, ReferenceArgs, SolverArgs};
use super::output::{flush_stdout, out, outln, thread_count, Outputs};
use anyhow::{bail, Context, Result};
use radcast::accel::Accel;
use radcast::display::{self, DisplayOptions};
use radcast::imaging::{
    check_output_path, check_reference, compare, compare_where, plot, read_image, write_atomic,
    write_image, write_png8, Image,
};
use radcast::radiosity::{Quality, SolveStats, Solver, SolverParams};
use radcast::render::composite::{diffuse_pixels, Composite};
use radcast::render::flat::Flat;
use radcast::render::full::{Final, FullParams, FullStats};
use radcast::render::lighttrace::LightTraceParams;
use radcast::render::reference::ReferenceParams;
use radcast::render::{CameraRig, Renderer};
use radcast::scene::camera_path::CameraPath;
use radcast::scene::mgf::MgfOptions;
use radcast::scene::Scene;
use radcast::solution::{self, Solution};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    run_command(cli)?;
    flush_stdout()
}

fn run_command(cli: Cli) -> Result<()> {
    let threads = cli
        .threads
        .map(|n| thread_count("--threads", n))
        .transpose()?;
    // Named, as are the solver and display threads, so that a profile tells them apart
    // (`perf report --sort comm`). Without --threads, rayon's default count (every core).
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .thread_name(|i| format!("pool-{i}"))
        .build_global()
        .context("setting up the thread pool")?;
    let ld = Loader {
        mgf: MgfOptions { strict: cli.strict },
        quiet: cli.quiet,
    };
    match cli.command {
        Command::Info { scene, json } => info(&ld, &scene, json),
        Command::Reference(args) => reference_cmd(&ld, &args),
        Command::Solve {
            scene,
            solver,
            stats,
            save: Some(save),
        } => solve_save_cmd(&ld, &scene, &solver, stats.as_deref(), &save),
        Command::Solve {
            scene,
            solver,
            stats,
            save: None,
        } => solve_cmd(&ld, &scene, &solver, stats.as_deref()),
        Command::Render {
            scene,
            output,
            flat,
            solver,
            strata,
            width,
            height,
            exposure,
            stats: _,
            saved,
            camera_path,
            fps,
            frames,
            resume,
        } if saved.solution.is_some() || camera_path.is_some() => render_job(
            &ld,
            RenderJob {
                scene: &scene,
                output: &output,
                flat,
                solver: &solver,
                solution: saved.solution.as_deref(),
                strata,
                size: (width, height),
                exposure,
                path: camera_path.as_deref(),
                fps,
                frames,
                resume,
            },
        ),
        Command::Render {
            scene,
            output,
            flat,
            solver,
            strata,
            width,
            height,
            exposure,
            stats,
            ..
        } => render_cmd(
            &ld,
            &scene,
            &output,
            flat,
            &solver,
            strata,
            (width, height),
            exposure,
            stats.as_deref(),
        ),
        Command::BenchError {
            scene,
            reference,
            csv,
            plot,
            flat,
            strata,
            no_path_tracer,
            images,
        } => bench_error_cmd(
            &ld,
            &scene,
            &reference,
            csv.as_deref(),
            plot.as_deref(),
            flat,
            strata,
            !no_path_tracer,
            images.as_deref(),
        ),
        Command::Stream {
            scene,
            frames,
            out,
            format,
            camera_path,
            fps,
            deterministic,
            display,
            solver,
            saved,
        } => {
            positive("--fps", fps)?;
            at_least_one("--frames", frames)?;
            let sc = ld.load(&scene)?;
            let opts = display_options(&sc, &display, deterministic, false)?;
            let source = display_source(&scene, &sc, &solver, saved.solution.as_deref())?;
            let path = camera_path.as_deref().map(CameraPath::read).transpose()?;
            if let Some(p) = &path {
                p.check_against(&sc.camera)?;
            }
            super::stream::run(
                &sc,
                source,
                super::stream::StreamArgs {
                    frames,
                    out: &out,
                    format,
                    fps,
                    path,
                    display: opts,
                    stats: display.stats,
                },
            )
        }
        Command::View {
            scene,
            out,
            record,
            frames,
            display,
            solver,
            saved,
        } => {
            if let Some(f) = frames {
                at_least_one("--frames", f)?;
            }
            let sc = ld.load(&scene)?;
            let opts = display_options(&sc, &display, false, true)?;
            let source = display_source(&scene, &sc, &solver, saved.solution.as_deref())?;
            view_cmd(&sc, source, opts, &out, record, frames, display.stats)
        }
        Command::Compare {
            reference,
            test,
            json,
        } => compare_cmd(&reference, &test, json),
    }
}

/// The display settings of `stream` and `view`, checked. The defaults differ: the window
/// (`interactive`) puts the solver at low priority and the display on every core, so the
/// frame rate holds while the solver runs (it gets the display's sequential parts and the
/// pauses of the 60 fps cap); `stream`, which runs flat out, gives each a core, as a
/// recording wants the solution to advance per frame (at low priority the solver takes
/// several times as many frames to converge: `docs/performance.md`).
fn display_options(
    scene: &Scene,
    a: &DisplayArgs,
    deterministic: bool,
    interactive: bool,
) -> Result<DisplayOptions> {
    use super::args::SolverPriority;
    if positive("--budget", a.budget)? > 1.0 {
        bail!("--budget must be in (0, 1] (got {})", a.budget);
    }
    let frame_ms = a
        .frame_ms
        .map(|t| positive("--frame-ms", t).map(f64::from))
        .transpose()?;
    let priority = a.solver_priority.unwrap_or(if interactive {
        SolverPriority::Low
    } else {
        SolverPriority::Normal
    });
    let display_threads = match a.display_threads {
        Some(n) => thread_count("--display-threads", n)?,
        None => match priority {
            SolverPriority::Low => display::cores(),
            SolverPriority::Normal => 1,
        },
    };
    Ok(DisplayOptions {
        size: image_size(scene, a.width, a.height)?,
        budget: a.budget,
        frame_ms,
        deterministic,
        display_threads,
        background_solver: priority == SolverPriority::Low,
        seed: a.seed,
    })
}

#[cfg(feature = "window")]
fn view_cmd(
    scene: &Scene,
    source: display::Source,
    opts: DisplayOptions,
    out: &Path,
    record: bool,
    frames: Option<u32>,
    stats: Option<PathBuf>,
) -> Result<()> {
    super::view::run(
        scene,
        source,
        super::view::ViewArgs {
            display: opts,
            out: out.to_path_buf(),
            record,
            frames,
            stats,
        },
    )
}

#[cfg(not(feature = "window"))]
fn view_cmd(
    _: &Scene,
    _: display::Source,
    _: DisplayOptions,
    _: &Path,
    _: bool,
    _: Option<u32>,
    _: Option<PathBuf>,
) -> Result<()> {
    bail!("this radcast was built without its window: build it with `cargo build --release --features window`, or use `radcast stream` for frames without one")
}

/// How scenes are loaded and their warnings shown: `--strict` and `--quiet`.
struct Loader {
    mgf: MgfOptions,
    quiet: bool,
}

impl Loader {
    /// Prints a loader's warnings, unless `--quiet`.
    fn warn(&self, warnings: &[String]) {
        if !self.quiet {
            for w in warnings {
                eprintln!("radcast: warning: {w}");
            }
        }
    }

    /// Loads a scene file and shows its warnings.
    fn load(&self, path: &Path) -> Result<Scene> {
        let scene = Scene::load_with(path, &self.mgf)?;
        self.warn(&scene.warnings);
        Ok(scene)
    }
}

fn image_size(scene: &Scene, width: Option<u32>, height: Option<u32>) -> Result<(u32, u32)> {
    let w = width.unwrap_or(scene.camera.width);
    let h = height.unwrap_or(scene.camera.height);
    radcast::scene::check_image_size(w, h).map_err(anyhow::Error::msg)?;
    Ok((w, h))
}

/// The PNG exposure: `--exposure` if given, else the scene camera's; positive and finite.
fn display_exposure(scene: &Scene, exposure: Option<f32>) -> Result<f32> {
    let exposure = exposure.unwrap_or(scene.camera.exposure);
    if !(exposure.is_finite() && exposure > 0.0) {
        bail!("--exposure must be a positive number (got {exposure})");
    }
    Ok(exposure)
}

fn info(ld: &Loader, path: &Path, as_json: bool) -> Result<()> {
    let t0 = Instant::now();
    // An MGF file also reports the counts of the entities it holds.
    let (scene, mgf_report) = if Scene::is_mgf(path) {
        let (scene, report) = radcast::scene::mgf::load_scene_with(path, &ld.mgf)?;
        let scene = scene.checked(path)?;
        ld.warn(&scene.warnings);
        (scene, Some(report))
    } else {
        (ld.load(path)?, None)
    };
    let load_s = t0.elapsed().as_secs_f64();
    let mut by_shape: BTreeMap<&str, usize> = BTreeMap::new();
    for o in &scene.objects {
        *by_shape.entry(o.shape.kind()).or_default() += 1;
    }
    let emitters = scene.emitters();
    let area: f64 = scene.objects.iter().map(|o| o.shape.area() as f64).sum();
    let b = scene.bounds();
    let non_diffuse: Vec<&str> = scene
        .materials
        .iter()
        .filter(|m| m.is_non_diffuse())
        .map(|m| m.name.as_str())
        .collect();
    if as_json {
        let v = json!({
            "file": path.display().to_string(),
            "objects": scene.objects.len(),
            "by_shape": by_shape,
            "materials": scene.materials.iter().map(|m| &m.name).collect::<Vec<_>>(),
            "non_diffuse_materials": non_diffuse,
            "has_non_diffuse": scene.has_non_diffuse(),
            "emitters": emitters.len(),
            "surface_area": area,
            "bounds": { "min": b.min.to_array(), "max": b.max.to_array() },
            "warnings": mgf_report.as_ref().map_or(scene.warnings.len(), |r| r.warnings.total()),
            "load_seconds": load_s,
            "mgf_entities": mgf_report.as_ref().map(|r| r.stats),
            "mgf_warnings": mgf_report.as_ref().map(|r| &r.warnings),
            "camera_toml": radcast::scene::toml::camera_block(&scene.camera),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    outln!("scene      {}", path.display());
    outln!("objects    {}", scene.objects.len());
    for (k, n) in &by_shape {
        outln!("  {k:<9}{n}");
    }
    outln!("materials  {}", scene.materials.len());
    for m in &scene.materials {
        let mut lobes = Vec::new();
        if m.diffuse.max_element() > 0.0 {
            lobes.push("diffuse".to_string());
        }
        if m.specular.max_element() > 0.0 {
            lobes.push(format!("specular(alpha {})", m.roughness));
        }
        if m.transmission.max_element() > 0.0 {
            lobes.push(format!("dielectric(ior {}, alpha {})", m.ior, m.roughness));
        }
        if m.is_emissive() {
            lobes.push(format!("emits {:?}", m.emission.to_array()));
        }
        outln!("  {:<20} {}", m.name, lobes.join(" + "));
    }
    outln!("emitters   {}", emitters.len());
    outln!(
        "non-diffuse {}",
        if non_diffuse.is_empty() {
            "none".to_string()
        } else {
            non_diffuse.join(", ")
        }
    );
    outln!("area       {area:.6}");
    outln!(
        "bounds     {:?} .. {:?}",
        b.min.to_array(),
        b.max.to_array()
    );
    outln!(
        "camera     eye {:?} target {:?} vfov {} {}x{}",
        scene.camera.eye.to_array(),
        scene.camera.target.to_array(),
        scene.camera.vfov,
        scene.camera.width,
        scene.camera.height
    );
    if let Some(m) = mgf_report.as_ref().map(|r| r.stats) {
        outln!(
            "mgf        f {} fh {} sph {} cyl {} cone {} ring {} torus {} prism {} i {} ies {} \
             unknown {} skipped {}",
            m.faces,
            m.faces_with_holes,
            m.spheres,
            m.cylinders,
            m.cones,
            m.rings,
            m.tori,
            m.prisms,
            m.includes,
            m.ies,
            m.unknown,
            m.skipped
        );
    }
    match &mgf_report {
        // The MGF reader's warnings by kind, and the scene's own (its f32 resolution).
        Some(r) if r.warnings.total() > 0 => {
            outln!(
                "warnings   {} ({})",
                r.warnings.total() + scene.precision_warning().is_some() as usize,
                r.warnings.counts()
            )
        }
        Some(_) => outln!(
            "warnings   {}",
            scene.precision_warning().is_some() as usize
        ),
        None => outln!("warnings   {}", scene.warnings.len()),
    }
    if mgf_report.is_some() {
        // The camera radcast chose for the MGF file, to paste into a TOML scene.
        out!("{}", radcast::scene::toml::camera_block(&scene.camera));
    }
    outln!("loaded in  {load_s:.3} s");
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn reference_cmd(ld: &Loader, a: &ReferenceArgs) -> Result<()> {
    if a.spp == 0 {
        bail!("--spp must be at least 1");
    }
    if a.flat && a.photons == 0 {
        bail!("--photons must be at least 1");
    }
    check_output_path(&a.output)?;
    Outputs::default()
        .file("-o", Some(&a.output))
        .file("--stats", a.stats.as_deref())
        .input(&a.scene)
        .check()?;
    let scene = ld.load(&a.scene)?;
    let (w, h) = image_size(&scene, a.width, a.height)?;
    let exposure = display_exposure(&scene, a.exposure)?;
    let t0 = Instant::now();
    let accel = Accel::build(&scene);
    let build_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    // Throughput, for the path tracer.
    let mut rates = (None, None);
    let rig = CameraRig::new(&scene.camera, w, h);
    let light = LightTraceParams {
        photons: a.photons,
        seed: a.seed,
        ..Default::default()
    };
    let (img, stats, summary) = if a.flat {
        let (img, st) = light.render(&scene, &accel, &rig);
        if st.dropped > 0 {
            eprintln!(
                "radcast: warning: {} non-finite splats were dropped",
                st.dropped
            );
        }
        let s = format!(
            "reference (flat, light tracer): {w}x{h} {} photons in {:.2} s ({} splats, {} rays + {} shadow rays)",
            st.photons,
            t1.elapsed().as_secs_f64(),
            st.splats,
            st.rays,
            st.shadow_rays
        );
        (img, serde_json::to_value(st)?, s)
    } else {
        let params = ReferenceParams {
            spp: a.spp,
            seed: a.seed,
            ..Default::default()
        };
        let (img, st) = if a.composite {
            let c = Composite {
                path: params,
                light,
            };
            let (img, st) = c.render(&scene, &accel, &rig);
            (img, st.path)
        } else {
            params.render(&scene, &accel, &rig)
        };
        let render_s = t1.elapsed().as_secs_f64();
        if st.dropped_samples > 0 {
            eprintln!(
                "radcast: warning: {} non-finite path samples were dropped",
                st.dropped_samples
            );
        }
        rates = (
            Some(st.paths as f64 / render_s),
            Some((st.rays + st.shadow_rays) as f64 / render_s),
        );
        let s = format!(
            "reference: {w}x{h} {} spp in {render_s:.2} s ({:.2} Mpaths/s, {:.2} Mrays/s: {} rays + {} shadow rays)",
            a.spp,
            st.paths as f64 / render_s / 1e6,
            (st.rays + st.shadow_rays) as f64 / render_s / 1e6,
            st.rays,
            st.shadow_rays,
        );
        (img, serde_json::to_value(st)?, s)
    };
    let render_s = t1.elapsed().as_secs_f64();
    write_image(&img, &a.output, exposure)?;
    eprintln!("{summary}, bvh {build_s:.3} s -> {}", a.output.display());
    if let Some(sp) = &a.stats {
        let v = json!({
            "scene": a.scene.display().to_string(),
            "width": w, "height": h, "seed": a.seed,
            "method": if a.flat {
                "light tracer (flat)"
            } else if a.composite {
                "path tracer, light tracer at diffuse pixels"
            } else {
                "path tracer"
            },
            "spp": if a.flat { None } else { Some(a.spp) },
            "photons": if a.flat || a.composite { Some(a.photons) } else { None },
            "threads": rayon::current_num_threads(),
            "bvh_build_seconds": build_s,
            "render_seconds": render_s,
            "paths_per_second": rates.0,
            "rays_per_second": rates.1,
            "stats": stats,
        });
        write_json(sp, &v)?;
    }
    Ok(())
}

/// `v` when it is a finite positive number, else an error naming `flag`.
fn positive(flag: &str, v: f32) -> Result<f32> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        bail!("{flag} must be a positive number (got {v})")
    }
}

/// `n` when it is at least 1, else an error naming `flag`.
fn at_least_one(flag: &str, n: u32) -> Result<u32> {
    if n >= 1 {
        Ok(n)
    } else {
        bail!("{flag} must be at least 1")
    }
}

/// The solver settings from the preset and the overrides, checked.
fn solver_params(scene: &Scene, a: &SolverArgs) -> Result<SolverParams> {
    let mut p = a.quality.params(scene);
    if let Some(e) = a.eps {
        p.eps = positive("--eps", e)?;
    }
    if let Some(m) = a.min_area {
        if !(m.is_finite() && m >= 0.0) {
            bail!("--min-area must be a number >= 0 (got {m})");
        }
        p.min_area = m;
    }
    if let Some(n) = a.max_iterations {
        p.max_iterations = at_least_one("--max-iterations", n)?;
    }
    if let Some(f) = a.phi_ct {
        p.phi_ct = positive("--phi-ct", f)?;
    }
    if let Some(n) = a.particle_passes {
        p.particle_passes = at_least_one("--particle-passes", n)?;
    }
    if let Some(n) = a.smooth {
        if n > 64 {
            bail!("--smooth must be at most 64 (got {n})");
        }
        p.smoothing = n;
    }
    p.direct = a.direct;
    if let Some(m) = a.memory_limit {
        p.memory_limit = m;
    }
    Ok(p)
}

/// Solves `scene` to convergence, reporting progress on stderr.
fn run_solver<'a>(scene: &'a Scene, params: SolverParams) -> Result<Solver<'a>> {
    solve_quietly(scene, params, false)
}

fn solve_quietly<'a>(scene: &'a Scene, params: SolverParams, quiet: bool) -> Result<Solver<'a>> {
    let Some(mut solver) = Solver::new(scene, params) else {
        bail!("the scene has no objects: nothing to solve");
    };
    solver.solve(|s| {
        if quiet {
            return;
        }
        let st = s.stats();
        eprintln!(
            "solve: iteration {:>3}  links {:>8}  change {:.2e}",
            st.iterations,
            s.links().len(),
            st.last_change
        );
    });
    // Issue 29: a failed solve is an error, and what coarsened it is said.
    if let Some(e) = solver.error() {
        bail!("the solve failed: {e}");
    }
    for w in &solver.stats().warnings {
        eprintln!("radcast: warning: {w}");
    }
    Ok(solver)
}

/// What one solve and render produced.
struct Rendered<'a> {
    solver: Solver<'a>,
    image: Image,
    solve_s: f64,
    render_s: f64,
    full: Option<FullStats>,
}

/// The pipeline `render` and `bench-error` share: solve, snapshot (with its display grids),
/// then the final render (or the flat one).
fn solve_and_render<'a>(
    scene: &'a Scene,
    accel: &Accel,
    params: SolverParams,
    flat_only: bool,
    render: FullParams,
    (w, h): (u32, u32),
    quiet: bool,
) -> Result<Rendered<'a>> {
    let t0 = Instant::now();
    let mut solver = solve_quietly(scene, params, quiet)?;
    let snapshot = solver.snapshot();
    let solve_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let rig = CameraRig::new(&scene.camera, w, h);
    let (image, full) = if flat_only {
        let (img, ()) = Flat {
            snapshot: &snapshot,
            strata: render.strata,
        }
        .render(scene, accel, &rig);
        (img, None)
    } else {
        let (img, st) = Final {
            snapshot: &snapshot,
            params: render,
        }
        .render(scene, accel, &rig);
        (img, Some(st))
    };
    Ok(Rendered {
        solver,
        image,
        solve_s,
        render_s: t1.elapsed().as_secs_f64(),
        full,
    })
}

fn print_solve_stats(st: &SolveStats) -> Result<()> {
    let l = &st.links;
    outln!("objects      {}", st.objects);
    outln!("clusters     {}", st.clusters);
    outln!(
        "elements     {} ({} leaves, depth {})",
        st.elements,
        st.leaves,
        st.max_depth
    );
    outln!(
        "links        {} (cluster-cluster {}, cluster-surface {}, surface-surface {})",
        l.total,
        l.cluster_cluster,
        l.cluster_surface,
        l.surface_surface
    );
    outln!(
        "visibility   {} fully visible, {} partial (mean {:.1} blockers); rays cast {}, saved {}",
        l.fully_visible,
        l.partially_visible,
        l.mean_blockers,
        st.visibility_rays,
        st.visibility_rays_saved
    );
    if st.guard_bound > 0 {
        outln!(
            "guard floor  bound: {} links' shadows would split their receivers below it",
            st.guard_bound
        );
    }
    outln!(
        "iterations   {} ({}, last change {:.2e})",
        st.iterations,
        if st.converged {
            "converged"
        } else {
            "not converged"
        },
        st.last_change
    );
    if let Some(p) = &st.particles {
        outln!(
            "particles    {} emitted (surface-surface {}, cluster-surface {}, cluster-cluster {}) over {} links, {} held",
            p.emitted_surface_surface + p.emitted_cluster_surface + p.emitted_cluster_cluster,
            p.emitted_surface_surface,
            p.emitted_cluster_surface,
            p.emitted_cluster_cluster,
            p.links,
            p.held
        );
        outln!(
            "             {} stored, {} absorbed, {} escaped, {} blocked, {} capped; {} elements created",
            p.stored, p.absorbed, p.escaped, p.blocked, p.capped, p.elements_created
        );
        outln!(
            "             power arriving {:.4e} W (links {:.4e}), stored {:.4e}, escaped {:.4e}",
            p.power_arriving,
            p.power_arriving_links,
            p.power_stored,
            p.power_escaped
        );
    }
    let t = &st.time;
    outln!(
        "time         {:.3} s: build {:.3}, refine {:.3}, form factors {:.3}, gather {:.3}, particles {:.3}, push-pull {:.3}",
        t.total, t.build, t.refine, t.form_factors, t.gather, t.particles, t.push_pull
    );
    let e = &st.energy;
    outln!(
        "energy       emitted {:.6e} W, absorbed {:.6e}, escaped {:.6e} (balance error {:.2e})",
        e.emitted,
        e.absorbed,
        e.escaped,
        e.balance_error
    );
    outln!("memory       {:.1} MB", st.memory_bytes as f64 / 1e6);
    Ok(())
}

/// Writes `v` as pretty JSON to `path`, atomically.
fn write_json(path: &Path, v: &serde_json::Value) -> Result<()> {
    let text = serde_json::to_string_pretty(v)?;
    write_atomic(path, |f| {
        use std::io::Write as _;
        f.write_all(text.as_bytes())
    })
    .with_context(|| format!("writing {}", path.display()))
}

/// The `--stats` record of a solve (and of the render that used it, with its timings).
fn solve_json(
    path: &Path,
    args: &SolverArgs,
    params: SolverParams,
    stats: &SolveStats,
    seconds: Option<(f64, f64)>,
) -> serde_json::Value {
    let mut v = json!({
        "scene": path.display().to_string(),
        "quality": args.quality,
        "params": params,
        "threads": rayon::current_num_threads(),
        "stats": stats,
    });
    if let Some((solve_s, render_s)) = seconds {
        v["solve_seconds"] = json!(solve_s);
        v["render_seconds"] = json!(render_s);
    }
    v
}

fn solve_cmd(ld: &Loader, path: &Path, args: &SolverArgs, stats_path: Option<&Path>) -> Result<()> {
    Outputs::default()
        .file("--stats", stats_path)
        .input(path)
        .check()?;
    let scene = ld.load(path)?;
    let params = solver_params(&scene, args)?;
    let solver = run_solver(&scene, params)?;
    let st = solver.stats();
    print_solve_stats(st)?;
    if let Some(sp) = stats_path {
        write_json(sp, &solve_json(path, args, params, st, None))?;
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn render_cmd(
    ld: &Loader,
    path: &Path,
    output: &Path,
    flat_only: bool,
    args: &SolverArgs,
    strata: u32,
    size: (Option<u32>, Option<u32>),
    exposure: Option<f32>,
    stats_path: Option<&Path>,
) -> Result<()> {
    if strata == 0 || strata > 16 {
        bail!("--strata must be between 1 and 16 (got {strata})");
    }
    check_output_path(output)?;
    Outputs::default()
        .file("-o", Some(output))
        .file("--stats", stats_path)
        .input(path)
        .check()?;
    let scene = ld.load(path)?;
    let (w, h) = image_size(&scene, size.0, size.1)?;
    let exposure = display_exposure(&scene, exposure)?;
    let params = solver_params(&scene, args)?;
    let accel = Accel::build(&scene);
    let render = FullParams {
        strata,
        ..FullParams::for_rung(args.quality.rung())
    };
    let r = solve_and_render(&scene, &accel, params, flat_only, render, (w, h), false)?;
    warn_unconverged("render", r.solver.stats());
    write_image(&r.image, output, exposure)?;
    let kind = if flat_only { "flat" } else { "final" };
    let traced = r.full.map_or(String::new(), |f| {
        let shadow = if f.shadow_rays > 0 {
            format!(", {} shadow rays", f.shadow_rays)
        } else {
            String::new()
        };
        format!(
            ", {:.1}% of pixels traced ({} specular rays{shadow})",
            100.0 * f.fraction_traced(),
            f.secondary_rays
        )
    });
    eprintln!(
        "render: {kind} {w}x{h}, solve {:.3} s + render {:.3} s{traced} -> {}",
        r.solve_s,
        r.render_s,
        output.display()
    );
    if let Some(sp) = stats_path {
        let mut v = solve_json(
            path,
            args,
            params,
            r.solver.stats(),
            Some((r.solve_s, r.render_s)),
        );
        if let Some(f) = r.full {
            v["render"] = json!(f);
            v["fraction_traced"] = json!(f.fraction_traced());
        }
        write_json(sp, &v)?;
    }
    Ok(())
}

/// Says on stderr when the solution a command shows did not converge (the solver stopped
/// at its iteration cap): the image is of that solution.
fn warn_unconverged(who: &str, st: &SolveStats) {
    if !st.converged {
        eprintln!(
            "radcast: warning: {who}: the solution did not converge in {} iterations (last change {:.2e}): the image shows it unconverged (raise --max-iterations)",
            st.iterations, st.last_change
        );
    }
}

/// One row of `bench-error`.
#[derive(serde::Serialize)]
struct ErrorRow {
    method: String,
    setting: String,
    seconds: f64,
    rel_mse: f64,
    rmse: f64,
    /// Mean of the image over the reference's, the three channels' ratios averaged.
    mean_ratio: f64,
    /// The same over the pixels whose centre ray first meets a diffuse surface (where a
    /// `--composite` reference is converged; its other pixels carry the path tracer's noise).
    diffuse_rel_mse: f64,
}

#[allow(clippy::too_many_arguments)]
fn bench_error_cmd(
    ld: &Loader,
    path: &Path,
    reference: &Path,
    csv: Option<&Path>,
    plot_path: Option<&Path>,
    flat_only: bool,
    strata: u32,
    with_path_tracer: bool,
    images: Option<&Path>,
) -> Result<()> {
    if strata == 0 || strata > 16 {
        bail!("--strata must be between 1 and 16 (got {strata})");
    }
    if let Some(p) = plot_path {
        check_output_path(p)?;
    }
    Outputs::default()
        .file("--csv", csv)
        .file("--plot", plot_path)
        .dir("--images", images)
        .input(path)
        .input(reference)
        .check()?;
    let scene = ld.load(path)?;
    let refimg = read_image(reference)?;
    check_reference(&refimg).map_err(|e| anyhow::anyhow!("{}: {e}", reference.display()))?;
    let size = (refimg.width, refimg.height);
    let accel = Accel::build(&scene);
    let rig = CameraRig::new(&scene.camera, size.0, size.1);
    let diffuse = diffuse_pixels(&scene, &accel, &rig);
    let mut rows = Vec::new();
    outln!("| method | setting | seconds | relMSE | RMSE | mean ratio | relMSE, diffuse pixels |");
    outln!("|---|---|---|---|---|---|---|");
    // Measures an image against the reference and prints its row.
    let record = |method: &str, setting: String, seconds: f64, img: &Image| -> Result<ErrorRow> {
        let c = compare(&refimg, img).context("image sizes differ")?;
        let d = compare_where(&refimg, img, |i| diffuse[i]).map_or(f64::NAN, |d| d.rel_mse);
        let r = ErrorRow {
            method: method.into(),
            setting,
            seconds,
            rel_mse: c.rel_mse,
            rmse: c.rmse,
            mean_ratio: c.mean_ratio.iter().sum::<f64>() / 3.0,
            diffuse_rel_mse: d,
        };
        outln!(
            "| {} | {} | {:.3} | {:.3e} | {:.3e} | {:.4} | {:.3e} |",
            r.method,
            r.setting,
            r.seconds,
            r.rel_mse,
            r.rmse,
            r.mean_ratio,
            r.diffuse_rel_mse
        );
        Ok(r)
    };
    for (rung, (name, params)) in Quality::ladder(&scene).into_iter().enumerate() {
        let t = Instant::now();
        let render = FullParams {
            strata,
            ..FullParams::for_rung(rung)
        };
        let r = solve_and_render(&scene, &accel, params, flat_only, render, size, true)?;
        let seconds = t.elapsed().as_secs_f64();
        if let Some(dir) = images {
            let file = dir.join(format!("radcast-{}.png", name.replace(' ', "-")));
            write_image(&r.image, &file, scene.camera.exposure)?;
        }
        let setting = format!("{name} (eps {:e}, phi_ct {:e})", params.eps, params.phi_ct);
        rows.push(record("radcast", setting, seconds, &r.image)?);
    }
    if with_path_tracer {
        // Calibrate one sample per pixel, then match each rung's time.
        let t = Instant::now();
        let one = ReferenceParams {
            spp: 1,
            ..Default::default()
        };
        let _ = one.render(&scene, &accel, &rig);
        let per_spp = t.elapsed().as_secs_f64().max(1e-4);
        let times: Vec<f64> = rows.iter().map(|r| r.seconds).collect();
        for target in times {
            let spp = ((target / per_spp).round() as u32).clamp(1, 1 << 16);
            let t = Instant::now();
            let p = ReferenceParams {
                spp,
                seed: 1,
                ..Default::default()
            };
            let (img, _) = p.render(&scene, &accel, &rig);
            let seconds = t.elapsed().as_secs_f64();
            rows.push(record("path tracer", format!("{spp} spp"), seconds, &img)?);
        }
    }
    if let Some(p) = csv {
        let mut out =
            String::from("method,setting,seconds,rel_mse,rmse,mean_ratio,diffuse_rel_mse\n");
        for r in &rows {
            out += &format!(
                "{},\"{}\",{},{},{},{},{}\n",
                r.method, r.setting, r.seconds, r.rel_mse, r.rmse, r.mean_ratio, r.diffuse_rel_mse
            );
        }
        write_atomic(p, |f| {
            use std::io::Write as _;
            f.write_all(out.as_bytes())
        })
        .with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = plot_path {
        let series =
            |m: &str, diffuse_only: bool, name: &'static str, color: [u8; 3]| plot::Series {
                name,
                color,
                points: rows
                    .iter()
                    .filter(|r| r.method == m)
                    .map(|r| {
                        let e = if diffuse_only {
                            r.diffuse_rel_mse
                        } else {
                            r.rel_mse
                        };
                        (r.seconds, e)
                    })
                    .collect(),
            };
        let title = format!(
            "{}: relmse against time",
            path.file_stem()
                .map_or("scene".into(), |s| s.to_string_lossy())
        );
        let img = plot::loglog(
            &[
                series("radcast", false, "radcast", [200, 40, 40]),
                series("path tracer", false, "path tracer", [40, 80, 200]),
                series("radcast", true, "radcast, diffuse px", [240, 150, 150]),
                series(
                    "path tracer",
                    true,
                    "path tracer, diffuse px",
                    [150, 180, 240],
                ),
            ],
            &title,
            "seconds",
            "relmse",
        );
        write_png8(&img, p)?;
    }
    Ok(())
}

fn compare_cmd(reference: &Path, test: &Path, as_json: bool) -> Result<()> {
    let r = read_image(reference)?;
    check_reference(&r).map_err(|e| anyhow::anyhow!("{}: {e}", reference.display()))?;
    let t = read_image(test)?;
    if let Some(i) = t.pixels.iter().position(|p| !p.is_finite()) {
        bail!(
            "{}: pixel ({}, {}) is {}: the comparison would be NaN",
            test.display(),
            i % t.width.max(1) as usize,
            i / t.width.max(1) as usize,
            t.pixels[i]
        );
    }
    let Some(c) = compare(&r, &t) else {
        bail!(
            "image sizes differ: {} is {}x{}, {} is {}x{}",
            reference.display(),
            r.width,
            r.height,
            test.display(),
            t.width,
            t.height
        );
    };
    if as_json {
        outln!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        outln!("rmse       {:.6}", c.rmse);
        outln!("relmse     {:.6}", c.rel_mse);
        outln!(
            "mean ratio {:.4} {:.4} {:.4}",
            c.mean_ratio[0],
            c.mean_ratio[1],
            c.mean_ratio[2]
        );
    }
    Ok(())
}

/// `solve --save`: [`solve_cmd`], then the solution written to `save`.
fn solve_save_cmd(
    ld: &Loader,
    path: &Path,
    args: &SolverArgs,
    stats_path: Option<&Path>,
    save: &Path,
) -> Result<()> {
    Outputs::default()
        .file("--save", Some(save))
        .file("--stats", stats_path)
        .input(path)
        .check()?;
    let scene = ld.load(path)?;
    let params = solver_params(&scene, args)?;
    // Hashed before the solve: a scene file that cannot be read fails in a second, not
    // after the solve.
    let hash = solution::scene_hash(path).map_err(|(p, e)| {
        anyhow::anyhow!("{}: cannot read it to hash the scene: {e}", p.display())
    })?;
    let mut solver = run_solver(&scene, params)?;
    let st = solver.stats().clone();
    print_solve_stats(&st)?;
    if let Some(sp) = stats_path {
        write_json(sp, &solve_json(path, args, params, &st, None))?;
    }
    let t0 = Instant::now();
    let s = Solution::new(solver.snapshot(), hash, serde_json::to_string(&params)?);
    solution::save(&s, save)?;
    let bytes = std::fs::metadata(save).map_or(0, |m| m.len());
    eprintln!(
        "solve: solution saved to {} ({:.1} MB in {:.3} s)",
        save.display(),
        bytes as f64 / 1e6,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The solution of a display session: the saved one, checked against the scene, or a solve
/// with the settings of `args`.
fn display_source(
    scene_path: &Path,
    scene: &Scene,
    args: &SolverArgs,
    solution: Option<&Path>,
) -> Result<display::Source> {
    Ok(match solution {
        Some(file) => {
            display::Source::Saved(Arc::new(load_solution(file, scene_path, scene)?.snapshot))
        }
        None => display::Source::Solve(solver_params(scene, args)?),
    })
}

/// Loads a saved solution of `scene`, saying how long it took.
fn load_solution(file: &Path, scene_path: &Path, scene: &Scene) -> Result<Solution> {
    let t0 = Instant::now();
    let s = solution::load_for(file, scene_path, scene)?;
    eprintln!(
        "solution: {} loaded in {:.3} s ({} nodes, written by radcast {})",
        file.display(),
        t0.elapsed().as_secs_f64(),
        s.snapshot.len(),
        s.radcast_version
    );
    Ok(s)
}

/// A `render` with `--solution` or `--camera-path`.
struct RenderJob<'a> {
    scene: &'a Path,
    /// The image, or with a path the pattern of the frames' files.
    output: &'a Path,
    flat: bool,
    solver: &'a SolverArgs,
    solution: Option<&'a Path>,
    strata: u32,
    size: (Option<u32>, Option<u32>),
    exposure: Option<f32>,
    path: Option<&'a Path>,
    fps: f32,
    frames: Option<(u32, u32)>,
    resume: bool,
}

/// `render --solution` (one image) and `render --camera-path` (a frame range of a path,
/// `{:05}` in the output being the frame's index in the whole path). Every frame is the
/// final (or flat) render of one snapshot from camera `f / fps` of the path: nothing in it
/// depends on the other frames, their order, the thread count or the clock, so shards of a
/// range write the same files as one run.
fn render_job(ld: &Loader, j: RenderJob) -> Result<()> {
    if j.strata == 0 || j.strata > 16 {
        bail!("--strata must be between 1 and 16 (got {})", j.strata);
    }
    let path = j.path.map(CameraPath::read).transpose()?;
    let pattern = match &path {
        Some(_) => Some(FramePattern::parse(j.output)?),
        None => {
            check_output_path(j.output)?;
            None
        }
    };
    positive("--fps", j.fps)?;
    let scene = ld.load(j.scene)?;
    if let Some(p) = &path {
        p.check_against(&scene.camera)?;
    }
    let (w, h) = image_size(&scene, j.size.0, j.size.1)?;
    let exposure = display_exposure(&scene, j.exposure)?;
    let t0 = Instant::now();
    let snapshot = match j.solution {
        Some(file) => load_solution(file, j.scene, &scene)?.snapshot,
        None => {
            let params = solver_params(&scene, j.solver)?;
            let mut solver = solve_quietly(&scene, params, false)?;
            warn_unconverged("render", solver.stats());
            solver.snapshot()
        }
    };
    let solve_s = t0.elapsed().as_secs_f64();
    let accel = Accel::build(&scene);
    let kind = if j.flat { "flat" } else { "final" };
    let render = |cam: &radcast::scene::Camera| -> Image {
        let rig = CameraRig::new(cam, w, h);
        if j.flat {
            let flat = Flat {
                snapshot: &snapshot,
                strata: j.strata,
            };
            flat.render(&scene, &accel, &rig).0
        } else {
            // The preset's light samples, as `render` without a path takes them (with a
            // saved solution, `--quality` sets only these).
            let params = FullParams {
                strata: j.strata,
                ..FullParams::for_rung(j.solver.quality.rung())
            };
            Final {
                snapshot: &snapshot,
                params,
            }
            .render(&scene, &accel, &rig)
            .0
        }
    };
    let (Some(path), Some(pattern)) = (path, pattern) else {
        let t1 = Instant::now();
        let img = render(&scene.camera);
        write_image(&img, j.output, exposure)?;
        eprintln!(
            "render: {kind} {w}x{h}, solution {:.3} s + render {:.3} s -> {}",
            solve_s,
            t1.elapsed().as_secs_f64(),
            j.output.display()
        );
        return Ok(());
    };
    let last_t = path.keys().last().map_or(0.0, |k| k.t);
    // The whole path: every frame whose time is within it.
    let whole = (last_t * j.fps).floor() as u32 + 1;
    let (a, b) = j.frames.unwrap_or((0, whole));
    let mut progress = Progress::new(b - a);
    for f in a..b {
        let file = pattern.file(f);
        if j.resume && complete_image(&file, (w, h)) {
            progress.skipped();
            continue;
        }
        let cam = path.camera_at(&scene.camera, f as f32 / j.fps);
        let img = render(&cam);
        write_image(&img, &file, exposure)?;
        progress.done(f, &file);
    }
    progress.finish(kind, (w, h), (a, b));
    Ok(())
}

/// Whether `file` reads back as a whole image of `size`: a frame of an earlier run that
/// `--resume` may keep. A file cut short does not decode, so it is rendered again.
fn complete_image(file: &Path, (w, h): (u32, u32)) -> bool {
    read_image(file).is_ok_and(|img| img.width == w && img.height == h)
}

/// The frames' file names: a path with one `{}`, `{:N}` or `{:0N}` where the frame index
/// goes (zero-padded to N digits with `0N`).
struct FramePattern {
    head: String,
    tail: String,
    width: usize,
    zeros: bool,
}

impl FramePattern {
    fn parse(p: &Path) -> Result<Self> {
        let s = p
            .to_str()
            .with_context(|| format!("{}: the output pattern is not UTF-8", p.display()))?;
        let bad = |why: &str| {
            anyhow::anyhow!(
                "{s}: {why}: with --camera-path the output names each frame with one `{{:05}}` \
                 (or `{{}}`), as in `out/frame-{{:05}}.png`"
            )
        };
        let open = s
            .find('{')
            .ok_or_else(|| bad("no `{}` for the frame index"))?;
        let close = open
            + s[open..]
                .find('}')
                .ok_or_else(|| bad("a `{` without its `}`"))?;
        let (head, spec, tail) = (&s[..open], &s[open + 1..close], &s[close + 1..]);
        if tail.contains(['{', '}']) || head.contains('}') {
            return Err(bad("more than one `{}`"));
        }
        let (zeros, width) = match spec.strip_prefix(':') {
            None if spec.is_empty() => (false, 0),
            Some(w) if !w.is_empty() && w.bytes().all(|c| c.is_ascii_digit()) => (
                w.starts_with('0'),
                w.parse::<usize>().map_err(|_| bad("a bad width"))?,
            ),
            _ => return Err(bad("only `{}`, `{:N}` and `{:0N}` are understood")),
        };
        let fp = FramePattern {
            head: head.into(),
            tail: tail.into(),
            width: width.min(20),
            zeros,
        };
        check_output_path(&fp.file(0))?;
        Ok(fp)
    }

    fn file(&self, f: u32) -> PathBuf {
        let n = if self.zeros {
            format!("{f:0w$}", w = self.width)
        } else {
            format!("{f:w$}", w = self.width)
        };
        PathBuf::from(format!("{}{n}{}", self.head, self.tail))
    }
}

/// The progress line of a path render on stderr: frames done, frames a second, time left.
/// Wall-clock time goes only here, never into an image.
struct Progress {
    total: u32,
    rendered: u32,
    skipped: u32,
    start: Instant,
}

impl Progress {
    fn new(total: u32) -> Self {
        Progress {
            total,
            rendered: 0,
            skipped: 0,
            start: Instant::now(),
        }
    }

    fn skipped(&mut self) {
        self.skipped += 1;
    }

    fn done(&mut self, f: u32, file: &Path) {
        self.rendered += 1;
        let s = self.start.elapsed().as_secs_f64();
        let rate = self.rendered as f64 / s.max(1e-9);
        let left = (self.total - self.rendered - self.skipped) as f64 / rate;
        eprintln!(
            "render: {}/{} frames ({} skipped)  {rate:.3} frames/s  {} left  frame {f} -> {}",
            self.rendered + self.skipped,
            self.total,
            self.skipped,
            clock(left),
            file.display()
        );
    }

    fn finish(&self, kind: &str, (w, h): (u32, u32), (a, b): (u32, u32)) {
        eprintln!(
            "render: {kind} {w}x{h}, frames {a}..{b}: {} rendered, {} kept from before, in {}",
            self.rendered,
            self.skipped,
            clock(self.start.elapsed().as_secs_f64())
        );
    }
}

/// Seconds as `h:mm:ss`.
fn clock(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}
