//! What each subcommand does.
use super::args::{Cli, Command, DisplayArgs, ReferenceArgs, SolverArgs};
use anyhow::{bail, Context, Result};
use radcast::accel::Accel;
use radcast::display::{self, DisplayOptions};
use radcast::imaging::{
    check_output_path, compare, compare_where, plot, read_image, write_image, Image,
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
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    if cli.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    // Named, as are the solver and display threads, so that a profile tells them apart
    // (`perf report --sort comm`). Without --threads, rayon's default count (every core).
    rayon::ThreadPoolBuilder::new()
        .num_threads(cli.threads.unwrap_or(0))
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
            stats,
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
        } => {
            positive("--fps", fps)?;
            at_least_one("--frames", frames)?;
            let sc = ld.load(&scene)?;
            let opts = display_options(&sc, &display, deterministic, false)?;
            let params = solver_params(&sc, &solver)?;
            let path = camera_path.as_deref().map(CameraPath::read).transpose()?;
            super::stream::run(
                &sc,
                params,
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
        } => {
            if let Some(f) = frames {
                at_least_one("--frames", f)?;
            }
            let sc = ld.load(&scene)?;
            let opts = display_options(&sc, &display, false, true)?;
            let params = solver_params(&sc, &solver)?;
            view_cmd(&sc, params, opts, &out, record, frames, display.stats)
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
    let display_threads = a.display_threads.unwrap_or(match priority {
        SolverPriority::Low => display::cores(),
        SolverPriority::Normal => 1,
    });
    if display_threads == 0 {
        bail!("--display-threads must be at least 1");
    }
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
    params: SolverParams,
    opts: DisplayOptions,
    out: &Path,
    record: bool,
    frames: Option<u32>,
    stats: Option<PathBuf>,
) -> Result<()> {
    super::view::run(
        scene,
        params,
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
    _: SolverParams,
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
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("scene      {}", path.display());
    println!("objects    {}", scene.objects.len());
    for (k, n) in &by_shape {
        println!("  {k:<9}{n}");
    }
    println!("materials  {}", scene.materials.len());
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
        println!("  {:<20} {}", m.name, lobes.join(" + "));
    }
    println!("emitters   {}", emitters.len());
    println!(
        "non-diffuse {}",
        if non_diffuse.is_empty() {
            "none".to_string()
        } else {
            non_diffuse.join(", ")
        }
    );
    println!("area       {area:.6}");
    println!(
        "bounds     {:?} .. {:?}",
        b.min.to_array(),
        b.max.to_array()
    );
    println!(
        "camera     eye {:?} target {:?} vfov {} {}x{}",
        scene.camera.eye.to_array(),
        scene.camera.target.to_array(),
        scene.camera.vfov,
        scene.camera.width,
        scene.camera.height
    );
    if let Some(m) = mgf_report.as_ref().map(|r| r.stats) {
        println!(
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
        Some(r) if r.warnings.total() > 0 => {
            println!(
                "warnings   {} ({})",
                r.warnings.total(),
                r.warnings.counts()
            )
        }
        Some(_) => println!("warnings   0"),
        None => println!("warnings   {}", scene.warnings.len()),
    }
    if mgf_report.is_some() {
        // The camera radcast chose for the MGF file, to paste into a TOML scene.
        print!("{}", radcast::scene::toml::camera_block(&scene.camera));
    }
    println!("loaded in  {load_s:.3} s");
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
        std::fs::write(sp, serde_json::to_string_pretty(&v)?)
            .with_context(|| format!("writing {}", sp.display()))?;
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
    strata: u32,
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
            strata,
        }
        .render(scene, accel, &rig);
        (img, None)
    } else {
        let params = FullParams {
            strata,
            ..Default::default()
        };
        let (img, st) = Final {
            snapshot: &snapshot,
            params,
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

fn print_solve_stats(st: &SolveStats) {
    let l = &st.links;
    println!("objects      {}", st.objects);
    println!("clusters     {}", st.clusters);
    println!(
        "elements     {} ({} leaves, depth {})",
        st.elements, st.leaves, st.max_depth
    );
    println!(
        "links        {} (cluster-cluster {}, cluster-surface {}, surface-surface {})",
        l.total, l.cluster_cluster, l.cluster_surface, l.surface_surface
    );
    println!(
        "visibility   {} fully visible, {} partial (mean {:.1} blockers); rays cast {}, saved {}",
        l.fully_visible,
        l.partially_visible,
        l.mean_blockers,
        st.visibility_rays,
        st.visibility_rays_saved
    );
    if st.guard_bound > 0 {
        println!(
            "guard floor  bound: {} links' shadows would split their receivers below it",
            st.guard_bound
        );
    }
    println!(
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
        println!(
            "particles    {} emitted (surface-surface {}, cluster-surface {}, cluster-cluster {}) over {} links, {} held",
            p.emitted_surface_surface + p.emitted_cluster_surface + p.emitted_cluster_cluster,
            p.emitted_surface_surface,
            p.emitted_cluster_surface,
            p.emitted_cluster_cluster,
            p.links,
            p.held
        );
        println!(
            "             {} stored, {} absorbed, {} escaped, {} blocked, {} capped; {} elements created",
            p.stored, p.absorbed, p.escaped, p.blocked, p.capped, p.elements_created
        );
        println!(
            "             power arriving {:.4e} W (links {:.4e}), stored {:.4e}, escaped {:.4e}",
            p.power_arriving, p.power_arriving_links, p.power_stored, p.power_escaped
        );
    }
    let t = &st.time;
    println!(
        "time         {:.3} s: build {:.3}, refine {:.3}, form factors {:.3}, gather {:.3}, particles {:.3}, push-pull {:.3}",
        t.total, t.build, t.refine, t.form_factors, t.gather, t.particles, t.push_pull
    );
    let e = &st.energy;
    println!(
        "energy       emitted {:.6e} W, absorbed {:.6e}, escaped {:.6e} (balance error {:.2e})",
        e.emitted, e.absorbed, e.escaped, e.balance_error
    );
    println!("memory       {:.1} MB", st.memory_bytes as f64 / 1e6);
}

fn write_json(path: &Path, v: &serde_json::Value) -> Result<()> {
    std::fs::write(path, serde_json::to_string_pretty(v)?)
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
    let scene = ld.load(path)?;
    let params = solver_params(&scene, args)?;
    let solver = run_solver(&scene, params)?;
    let st = solver.stats();
    print_solve_stats(st);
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
    let scene = ld.load(path)?;
    let (w, h) = image_size(&scene, size.0, size.1)?;
    let exposure = display_exposure(&scene, exposure)?;
    let params = solver_params(&scene, args)?;
    let accel = Accel::build(&scene);
    let r = solve_and_render(&scene, &accel, params, flat_only, strata, (w, h), false)?;
    write_image(&r.image, output, exposure)?;
    let kind = if flat_only { "flat" } else { "final" };
    let traced = r.full.map_or(String::new(), |f| {
        format!(
            ", {:.1}% of pixels traced ({} specular rays)",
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

/// One row of `bench-error`.
#[derive(serde::Serialize)]
struct ErrorRow {
    method: String,
    setting: String,
    seconds: f64,
    rel_mse: f64,
    rmse: f64,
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
    let scene = ld.load(path)?;
    let refimg = read_image(reference)?;
    let size = (refimg.width, refimg.height);
    if let Some(dir) = images {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let accel = Accel::build(&scene);
    let rig = CameraRig::new(&scene.camera, size.0, size.1);
    let diffuse = diffuse_pixels(&scene, &accel, &rig);
    let mut rows = Vec::new();
    println!("| method | setting | seconds | relMSE | RMSE | relMSE, diffuse pixels |");
    println!("|---|---|---|---|---|---|");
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
            diffuse_rel_mse: d,
        };
        println!(
            "| {} | {} | {:.3} | {:.3e} | {:.3e} | {:.3e} |",
            r.method, r.setting, r.seconds, r.rel_mse, r.rmse, r.diffuse_rel_mse
        );
        Ok(r)
    };
    for (name, params) in Quality::ladder(&scene) {
        let t = Instant::now();
        let r = solve_and_render(&scene, &accel, params, flat_only, strata, size, true)?;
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
        let mut out = String::from("method,setting,seconds,rel_mse,rmse,diffuse_rel_mse\n");
        for r in &rows {
            out += &format!(
                "{},\"{}\",{},{},{},{}\n",
                r.method, r.setting, r.seconds, r.rel_mse, r.rmse, r.diffuse_rel_mse
            );
        }
        std::fs::write(p, out).with_context(|| format!("writing {}", p.display()))?;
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
        img.save(p)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

fn compare_cmd(reference: &Path, test: &Path, as_json: bool) -> Result<()> {
    let r = read_image(reference)?;
    let t = read_image(test)?;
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
        println!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        println!("rmse       {:.6}", c.rmse);
        println!("relmse     {:.6}", c.rel_mse);
        println!(
            "mean ratio {:.4} {:.4} {:.4}",
            c.mean_ratio[0], c.mean_ratio[1], c.mean_ratio[2]
        );
    }
    Ok(())
}
