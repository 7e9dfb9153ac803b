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

/// The emitters' direct light at render time, against its analytic value: a small light, a
/// black ball and a large diffuse floor (`tests/fixtures/shadow-analytic.toml`). At the
/// `default` preset the floor's elements are far larger than the ball's shadow, which the
/// radiosity alone therefore does not show at all; with the direct light from shadow rays
/// every fully lit pixel is `rho Le F(x -> light)` (Lambert's formula) and the umbra is black.
#[test]
fn a_small_balls_shadow_and_the_lit_floor_match_their_analytic_values() {
    use glam::{Vec2, Vec3};
    use radcast::radiosity::formfactor::point_polygon;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/shadow-analytic.toml");
    let scene = Scene::load(&path).expect("fixture loads");
    let size = (64, 64);
    let (img, st) = final_image(&scene, Quality::Default, size);
    assert!(
        st.shadow_rays > 0,
        "the default leaves this light to the renderer"
    );
    let (rho, le) = (0.5f32, 40.0f32);
    let light = [
        Vec3::new(-3.25, 4.0, -0.25),
        Vec3::new(-2.75, 4.0, -0.25),
        Vec3::new(-2.75, 4.0, 0.25),
        Vec3::new(-3.25, 4.0, 0.25),
    ];
    let (centre, r) = (Vec3::new(-1.5, 2.0, 0.0), 0.3f32);
    let blocked = |x: Vec3, y: Vec3| {
        // The segment x -> y against the ball.
        let d = y - x;
        let t = ((centre - x).dot(d) / d.length_squared()).clamp(0.0, 1.0);
        (x + d * t - centre).length() < r
    };
    let rig = CameraRig::new(&scene.camera, size.0, size.1);
    let (mut lit, mut lit_err, mut worst, mut umbra) = (0usize, 0.0f64, 0.0f32, Vec::new());
    let (mut lit_mean, mut lit_sq) = (0.0f64, 0.0f64);
    for y in 0..size.1 {
        for x in 0..size.0 {
            let ray = rig.ray(Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            let p = ray.origin + ray.dir * (-ray.origin.y / ray.dir.y);
            // An 8 x 8 grid over the light: a pixel is lit when no probe is hidden.
            let probes: Vec<Vec3> = (0..64)
                .map(|k| {
                    let (i, j) = ((k % 8) as f32 + 0.5, (k / 8) as f32 + 0.5);
                    Vec3::new(-3.25 + 0.5 * i / 8.0, 4.0, -0.25 + 0.5 * j / 8.0)
                })
                .collect();
            let hidden = probes.iter().filter(|&&q| blocked(p, q)).count();
            let v = img.pixels[(y * size.0 + x) as usize].x;
            if hidden == 0 {
                let exact = rho * le * point_polygon(p, Vec3::Y, &light)[0];
                let e = (v - exact) / exact;
                worst = worst.max(e.abs());
                lit_err += e as f64;
                lit_sq += (e * e) as f64;
                lit_mean += v as f64;
                lit += 1;
            } else if hidden == probes.len() {
                umbra.push(v);
            }
        }
    }
    lit_mean /= lit as f64;
    let bias = lit_err / lit as f64;
    assert!(
        lit > 2000 && umbra.len() > 20,
        "{lit} lit, {} umbra",
        umbra.len()
    );
    assert!(bias.abs() <= 0.005, "lit floor off by {bias:.4} on average");
    // Sixteen light samples a pixel: noise of a few percent a pixel, no bias.
    let rms = (lit_sq / lit as f64).sqrt();
    assert!(rms <= 0.03, "lit pixels off by {rms:.4} (rms)");
    assert!(worst <= 0.15, "worst lit pixel off by {worst:.4}");
    // The umbra is black but at its edge, where a pixel's eye rays reach the penumbra.
    let mean = umbra.iter().map(|&v| v as f64).sum::<f64>() / umbra.len() as f64 / lit_mean;
    let black = umbra.iter().filter(|&&v| v == 0.0).count() as f64 / umbra.len() as f64;
    assert!(
        mean <= 0.005 && black >= 0.8,
        "umbra: mean {mean:.4} of the lit mean, {black:.2} of its pixels black"
    );
}
