//! The final render (issue 5): reconstructed radiosity plus traced specular paths.

use radcast::accel::Accel;
use radcast::radiosity::{Quality, Solver};
use radcast::render::full::{self, Final, FullParams};
use radcast::render::{CameraRig, Renderer};
use radcast::scene::{fixtures, Scene};
use std::path::Path;

fn final_image(
    scene: &Scene,
    q: Quality,
    size: (u32, u32),
) -> (radcast::imaging::Image, full::FullStats) {
    let mut s = Solver::new(scene, q.params(scene)).expect("objects");
    s.solve(|_| {});
    let snap = s.snapshot();
    let accel = Accel::build(scene);
    let rig = CameraRig::new(&scene.camera, size.0, size.1);
    Final {
        snapshot: &snap,
        params: FullParams::default(),
    }
    .render(scene, &accel, &rig)
}

/// Every pixel of `scenes/furnace.toml` (the inside of an emitting sphere, seen from its
/// centre) within 0.5% of le / (1 - rho) = 2.
#[test]
fn furnace_pixels_equal_the_analytic_radiance() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/furnace.toml");
    let scene = Scene::load(&path).expect("bundled scene loads");
    let (img, st) = final_image(&scene, Quality::Default, (64, 64));
    assert_eq!(
        st.pixels_traced, 0,
        "a diffuse scene traces nothing beyond eye rays"
    );
    let mut worst = 0.0f32;
    for y in 0..64 {
        for x in 0..64 {
            let c = img.get(x, y);
            worst = worst.max((c / 2.0 - 1.0).abs().max_element());
        }
    }
    eprintln!("furnace: worst pixel {:.3}%", 100.0 * worst);
    assert!(worst < 0.005, "worst pixel {:.3}% off", 100.0 * worst);
}

/// Lossless smooth glass and a perfect mirror inside the furnace: the eye paths through
/// them (both Fresnel branches of the glass) must still see le / (1 - rho) everywhere.
#[test]
fn lossless_spheres_are_invisible_in_the_furnace() {
    let scene = fixtures::furnace_with_lossless_spheres(1.0, 0.5, 48);
    let (img, st) = final_image(&scene, Quality::Default, (48, 48));
    assert!(st.pixels_traced > 0 && st.secondary_rays > 0);
    let mut worst = 0.0f32;
    for y in 0..48 {
        for x in 0..48 {
            worst = worst.max((img.get(x, y) / 2.0 - 1.0).abs().max_element());
        }
    }
    // The walls' leaves are within 4% at default quality (tests/particles.rs); the paths
    // through the spheres add nothing to that.
    eprintln!("lossless spheres: worst pixel {:.2}%", 100.0 * worst);
    assert!(worst < 0.05, "worst pixel {:.2}% off", 100.0 * worst);
}

/// No NaN or infinity in any bundled scene's final render (draft, small).
#[test]
fn every_bundled_scene_renders_finite() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut files = vec![];
    for e in std::fs::read_dir(&dir).expect("scenes/") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "toml") {
            files.push(p);
        }
    }
    for e in std::fs::read_dir(dir.join("soda")).expect("scenes/soda") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "toml") {
            files.push(p);
        }
    }
    files.sort();
    assert!(files.len() >= 6, "{files:?}");
    for f in files {
        let scene = Scene::load(&f).expect("bundled scene loads");
        let (img, st) = final_image(&scene, Quality::Draft, (40, 30));
        assert!(img.is_finite(), "{}: non-finite pixels", f.display());
        assert_eq!(st.dropped, 0, "{}", f.display());
    }
}

/// The same image whatever the thread count.
#[test]
fn the_final_render_is_deterministic_across_thread_counts() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-glass.toml");
    let scene = Scene::load(&path).expect("bundled scene loads");
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| final_image(&scene, Quality::Draft, (48, 48)).0)
    };
    assert_eq!(run(1), run(2));
}
