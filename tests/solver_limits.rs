//! The solver's honest failures and limits (issue 29): radiance never negative, budgets that
//! coarsen instead of aborting, overflow and unusable scenes refused before solving.

mod support;

use radcast::accel::Accel;
use radcast::radiosity::{NodeId, Quality, Solver};
use radcast::render::flat::Flat;
use radcast::render::full::{Final, FullParams};
use radcast::render::{CameraRig, Renderer};
use radcast::scene::{Camera, Scene};
use radcast::Rgb;
use std::path::Path;

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(name)
}

/// The smallest channel of any leaf side's radiosity after a draft solve.
fn min_leaf_radiosity(scene: &Scene) -> f32 {
    let mut s = Solver::new(scene, Quality::Draft.params(scene)).expect("objects");
    s.solve(|_| {});
    let h = s.hierarchy();
    let mut lo = f32::INFINITY;
    for (i, n) in h.nodes().iter().enumerate() {
        if !n.is_cluster() && n.is_leaf() {
            for b in s.radiosity(NodeId(i as u32)) {
                lo = lo.min(b.min_element());
            }
        }
    }
    lo
}

/// The glossy emitter 0.01 in front of a wall, with a camera on the wall.
fn glossy_emitter() -> Scene {
    let mut scene = Scene::load(&fixture("tests/fixtures/glossy-emitter.mgf")).expect("fixture");
    scene.camera = Camera {
        eye: glam::Vec3::new(0.5, 0.3, 3.0),
        target: glam::Vec3::ZERO,
        vfov: 70.0,
        width: 32,
        height: 32,
        ..scene.camera
    };
    scene
}

/// A red glossy emitter 0.01 in front of a diffuse wall: before the slope limiter the
/// wall's leaves reached -127 W/m^2 (against 6.6e5 at the emitter) and the flat render -40.
#[test]
fn a_glossy_emitter_against_a_wall_gives_no_negative_radiance() {
    let scene = glossy_emitter();
    let lo = min_leaf_radiosity(&scene);
    assert!(lo >= 0.0, "a leaf's radiosity is {lo}");
    let mut s = Solver::new(&scene, Quality::Draft.params(&scene)).expect("objects");
    s.solve(|_| {});
    let snap = s.snapshot();
    let (accel, rig) = (Accel::build(&scene), CameraRig::new(&scene.camera, 32, 32));
    let flat = Flat {
        snapshot: &snap,
        strata: 1,
    }
    .render(&scene, &accel, &rig)
    .0;
    let fin = Final {
        snapshot: &snap,
        params: FullParams::default(),
    }
    .render(&scene, &accel, &rig)
    .0;
    for (what, img) in [("flat", &flat), ("final", &fin)] {
        let lo = (0..img.height)
            .flat_map(|y| (0..img.width).map(move |x| (x, y)))
            .map(|(x, y)| img.get(x, y).min_element())
            .fold(f32::INFINITY, f32::min);
        assert!(lo >= 0.0, "{what}: a pixel is {lo}");
        assert!(img.mean().x > 1e3, "{what}: the wall is lit");
    }
}

/// The ring with a magenta mirror (`specular = [0.9, 0, 0.9]`): before the slope limiter a
/// table leaf in the caustic was -0.31 green at draft.
#[test]
fn a_coloured_mirror_ring_gives_no_negative_radiance() {
    let mut scene = Scene::load(&fixture("scenes/ring.toml")).expect("ring");
    let metal = scene
        .materials
        .iter_mut()
        .find(|m| m.name == "metal")
        .expect("the ring's material");
    metal.specular = Rgb::new(0.9, 0.0, 0.9);
    let lo = min_leaf_radiosity(&scene);
    assert!(lo >= 0.0, "a leaf's radiosity is {lo}");
}

/// The Cornell box with an emission near f32's largest value: refused at load with the
/// material named, and a solver handed such a scene built in code fails before any work
/// instead of reporting `inf` watts as converged.
#[test]
fn emission_beyond_the_solvers_range_is_an_error_before_solving() {
    let mut scene = Scene::load(&fixture("scenes/cornell.toml")).expect("cornell");
    let light = scene
        .materials
        .iter_mut()
        .find(|m| m.emission.max_element() > 0.0)
        .expect("a light");
    light.emission = Rgb::splat(3e38);
    let e = scene.validate().expect_err("out of range");
    assert!(e.contains("exceeds the solver's range"), "{e}");
    let mut s = Solver::new(&scene, Quality::Draft.params(&scene)).expect("objects");
    let st = s.solve(|_| {}).clone();
    assert!(!st.converged && st.iterations == 0, "{st:?}");
    assert!(
        st.error.as_deref().is_some_and(|e| e.contains("range")),
        "{:?}",
        st.error
    );
    // Just inside the range: solves, finite.
    let mut scene = Scene::load(&fixture("scenes/cornell.toml")).expect("cornell");
    for m in scene
        .materials
        .iter_mut()
        .filter(|m| m.emission.max_element() > 0.0)
    {
        m.emission *= 1e22;
    }
    assert!(scene.validate().is_ok());
    let mut s = Solver::new(&scene, Quality::Draft.params(&scene)).expect("objects");
    let st = s.solve(|_| {}).clone();
    assert!(st.converged && st.error.is_none(), "{st:?}");
    assert!(st.energy.emitted.is_finite() && st.energy.absorbed.is_finite());
    assert!(st.energy.balance_error < 1e-3, "{:?}", st.energy);
}

/// `--eps 1e-30 --min-area 0` on the Cornell box within a 64 MiB limit: refinement stops
/// at the budget with a warning, the solve converges to a finite, balanced solution, and
/// what the solver holds stays within the limit (it grew past 4 GB and aborted before).
#[test]
fn refinement_stops_at_the_memory_budget() {
    let scene = Scene::load(&fixture("scenes/cornell.toml")).expect("cornell");
    let limit = 64 << 20;
    let params = radcast::radiosity::SolverParams {
        eps: 1e-30,
        min_area: 0.0,
        memory_limit: limit,
        ..Quality::Draft.params(&scene)
    };
    let mut s = Solver::new(&scene, params).expect("objects");
    let st = s.solve(|_| {}).clone();
    assert!(
        st.warnings
            .iter()
            .any(|w| w.starts_with("budget reached: refinement")),
        "{:?}",
        st.warnings
    );
    assert!(st.error.is_none() && st.converged, "{st:?}");
    assert!(st.memory_bytes as u64 <= limit, "{} bytes", st.memory_bytes);
    assert!(
        st.links.total > 10_000,
        "coarsened, not stopped: {:?}",
        st.links
    );
    assert!(st.energy.balance_error < 1e-2, "{:?}", st.energy);
}

/// `--phi-ct 1e-30` on the glass Cornell box within a 32 MiB limit: the particles are
/// capped at the budget with a warning (the links asked for 1e29; it tried to allocate
/// 154 GB before), and the caustic's light is still there.
#[test]
fn particles_are_capped_at_the_memory_budget() {
    let scene = Scene::load(&fixture("scenes/cornell-glass.toml")).expect("cornell-glass");
    let limit: u64 = 32 << 20;
    let normal = Quality::Draft.params(&scene);
    let params = radcast::radiosity::SolverParams {
        phi_ct: 1e-30,
        memory_limit: limit,
        ..normal
    };
    let mut s = Solver::new(&scene, params).expect("objects");
    let st = s.solve(|_| {}).clone();
    assert!(
        st.warnings
            .iter()
            .any(|w| w.starts_with("budget reached: particles")),
        "{:?}",
        st.warnings
    );
    let p = st.particles.expect("particles");
    assert!(st.error.is_none(), "{:?}", st.error);
    assert!(st.memory_bytes as u64 <= limit, "{} bytes", st.memory_bytes);
    assert!(p.held > 10_000 && p.power_stored > 0.0, "{p:?}");
    let mut reference = Solver::new(&scene, normal).expect("objects");
    let want = reference
        .solve(|_| {})
        .particles
        .expect("particles")
        .power_stored;
    assert!(
        (p.power_stored / want - 1.0).abs() < 0.05,
        "stored power {} against {want} at the preset",
        p.power_stored
    );
}

/// A closed furnace of albedo 0.999 (answer 1000 times the emission): the solver warns
/// that it cannot settle within the cap; the Cornell box gets no warning. Albedos above
/// one never reach the solver: materials refuse them.
#[test]
fn reflectance_too_high_to_converge_is_warned_about() {
    use radcast::radiosity::SolverParams;
    let furnace = radcast::scene::fixtures::furnace_sphere(1.0, 0.999, 8);
    let quick = |scene: &Scene| SolverParams {
        max_iterations: 3,
        ..Quality::Draft.params(scene)
    };
    let mut s = Solver::new(&furnace, quick(&furnace)).expect("objects");
    let st = s.solve(|_| {}).clone();
    assert!(
        st.warnings.iter().any(|w| w.starts_with("reflectance:")),
        "{:?}",
        st.warnings
    );
    let cornell = Scene::load(&fixture("scenes/cornell.toml")).expect("cornell");
    let mut s = Solver::new(&cornell, Quality::Draft.params(&cornell)).expect("objects");
    assert!(s.solve(|_| {}).warnings.is_empty());
    let e = radcast::material::Material::diffuse("over", Rgb::splat(1.01)).expect_err("rho > 1");
    assert!(e.to_string().contains("outside [0, 1]"), "{e}");
}

/// The command line: `--memory-limit` reaches the solver (a warning, exit 0), a bad size is
/// refused, and an emission out of range is an error (exit 1) naming the material.
#[test]
fn the_command_line_takes_a_memory_limit_and_refuses_overflowing_light() {
    let dir = support::Scratch::new("solver-limits-cli");
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_radcast"))
            .args(args)
            .output()
            .expect("radcast runs")
    };
    let cornell = fixture("scenes/cornell.toml");
    let cornell = cornell.to_str().expect("utf-8 path");
    let out = run(&[
        "--threads",
        "2",
        "solve",
        cornell,
        "--quality",
        "draft",
        "--eps",
        "1e-30",
        "--min-area",
        "0",
        "--memory-limit",
        "16M",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("warning: budget reached: refinement"), "{err}");
    let out = run(&["solve", cornell, "--memory-limit", "12Q"]);
    assert!(!out.status.success());
    let hot = dir.join("hot.toml");
    let text = std::fs::read_to_string(fixture("scenes/cornell.toml")).expect("cornell");
    let text = text.replace(
        "emission = [18.387, 10.9873, 2.75357]",
        "emission = [3e38, 3e38, 3e38]",
    );
    assert!(text.contains("3e38"));
    std::fs::write(&hot, text).expect("scratch");
    let png = dir.join("hot.png");
    let out = run(&[
        "render",
        hot.to_str().expect("utf-8"),
        "--quality",
        "draft",
        "-o",
        png.to_str().expect("utf-8"),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("material \"light\"") && err.contains("range"),
        "{err}"
    );
    assert!(!png.exists());
}

/// The closed glossy room whose glossy, transmissive block emits `ed 1e30`: every link
/// carries particles and they bounce on every wall. Within a 16 MiB limit the particles are
/// capped with a warning and the solve still ends, converged and finite.
#[test]
fn a_glossy_room_with_a_glossy_emitter_ends_within_its_budget() {
    let scene = Scene::load(&fixture("tests/fixtures/glossy-room.mgf")).expect("fixture");
    let limit: u64 = 16 << 20;
    let params = radcast::radiosity::SolverParams {
        memory_limit: limit,
        ..Quality::Draft.params(&scene)
    };
    let mut s = Solver::new(&scene, params).expect("objects");
    let st = s.solve(|_| {}).clone();
    assert!(
        st.warnings
            .iter()
            .any(|w| w.starts_with("budget reached: particles")),
        "{:?}",
        st.warnings
    );
    assert!(st.error.is_none() && st.converged, "{st:?}");
    assert!(st.memory_bytes as u64 <= limit, "{} bytes", st.memory_bytes);
    assert!(st.energy.emitted > 1e30 && st.energy.absorbed.is_finite());
}
