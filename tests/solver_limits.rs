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
