//! The render cache (issue 6, in progress): reprojection, culling, filling, convergence.

use radcast::accel::Accel;
use radcast::imaging::{compare, Image};
use radcast::radiosity::{Quality, Solver};
use radcast::render::full::{self, FullParams, Shader};
use radcast::render::CameraRig;
use radcast::display::cache::{RenderCache, Stage};
use radcast::scene::Scene;
use std::path::Path;

/// A bundled scene, by name (`scenes/NAME.toml`).
fn bundled(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/{name}.toml"));
    Scene::load(&path).expect("bundled scene loads")
}

/// A draft solution of `scene`, its snapshot and accelerator: what every test here shades
/// its samples from.
fn prepared(scene: &Scene) -> (radcast::radiosity::Snapshot, Accel) {
    let mut s = Solver::new(scene, Quality::Draft.params(scene)).expect("objects");
    s.solve(|_| {});
    (s.snapshot(), Accel::build(scene))
}

/// The first snapshot of a draft solution of `scene` and its last, once solved, with the
/// accelerator: a new snapshot arriving under a cache.
fn first_and_last(
    scene: &Scene,
) -> (
    radcast::radiosity::Snapshot,
    radcast::radiosity::Snapshot,
    Accel,
) {
    let mut solver = Solver::new(scene, Quality::Draft.params(scene)).expect("objects");
    solver.step();
    let first = solver.snapshot();
    solver.solve(|_| {});
    let last = solver.snapshot();
    assert_ne!(first.epoch(), last.epoch());
    (first, last, Accel::build(scene))
}

/// Pixels that differ between two images by more than rounding.
fn changed(a: &[radcast::Rgb], b: &[radcast::Rgb]) -> usize {
    a.iter()
        .zip(b)
        .filter(|(a, b)| (**a - **b).abs().max_element() > 1e-6)
        .count()
}

fn to_image(w: u32, px: &[radcast::Rgb]) -> Image {
    let rows = px.chunks(w as usize).map(|r| r.to_vec()).collect();
    Image::from_rows(w, rows)
}

/// A static camera over a converged solution: once every pixel holds fresh samples, the
/// cache shows the final render.
#[test]
fn a_static_camera_converges_to_the_final_render() {
    let scene = bundled("cornell");
    let (snap, accel) = prepared(&scene);
    let (w, h) = (64, 64);
    let rig = CameraRig::new(&scene.camera, w, h);
    let shader = Shader::new(&scene, &accel, &snap, FullParams::default());
    let mut cache = RenderCache::new(w, h, 3);
    let mut last = None;
    for _ in 0..200 {
        let st = cache.frame(&rig, &rig, &snap, &shader, (w * h / 8) as usize, false);
        last = Some(st);
    }
    let img = to_image(w, cache.image());
    let (want, _) = full::render(&scene, &accel, &snap, &rig, FullParams::default());
    let c = compare(&want, &img).expect("same size");
    // Measured 5.8e-5 after 200 frames at a budget of 1/8 of the pixels.
    assert!(c.rel_mse < 1e-3, "relMSE {:.2e}", c.rel_mse);
    let last = last.expect("frames ran");
    assert!(last.fresh > 0.9, "{last:?}");
}

/// A dark near wall in front of a bright far wall, the camera moving towards them: points of
/// the far wall must not show through the gaps opening between the near wall's points (the
/// depth cull; without it this scene leaks), and the same inputs give the same frames.
#[test]
fn the_depth_cull_stops_a_far_wall_leaking_through_a_near_one() {
    use glam::Vec3;
    use radcast::geometry::{Quad, Shape};
    use radcast::material::Material;
    use radcast::scene::{Camera, MaterialId, Object};
    use radcast::Rgb;
    let quad = |o: Vec3, u: Vec3, v: Vec3| Shape::Quad(Quad::new(o, u, v).expect("quad"));
    let scene = Scene {
        camera: Camera {
            eye: Vec3::new(-1.0, 0.0, 0.0),
            target: Vec3::new(-1.0, 0.0, 1.0),
            up: Vec3::Y,
            vfov: 60.0,
            width: 48,
            height: 48,
            exposure: 1.0,
        },
        materials: vec![
            Material::emitter("bright", Rgb::splat(10.0)).expect("valid"),
            Material::diffuse("dark", Rgb::ZERO).expect("valid"),
        ],
        objects: vec![
            // Far wall facing the camera (u x v = -z), near wall in front of its left half.
            Object {
                shape: quad(
                    Vec3::new(-20.0, -20.0, 10.0),
                    Vec3::Y * 40.0,
                    Vec3::X * 40.0,
                ),
                material: MaterialId(0),
                name: None,
            },
            Object {
                shape: quad(Vec3::new(-6.0, -6.0, 5.0), Vec3::Y * 12.0, Vec3::X * 6.5),
                material: MaterialId(1),
                name: None,
            },
        ],
        warnings: vec![],
    };
    let (snap, accel) = prepared(&scene);
    let shader = Shader::new(&scene, &accel, &snap, FullParams::default());
    let (w, h) = (48, 48);
    let run = |cull: bool| {
        let mut cache = RenderCache::new(w, h, 5);
        cache.depth_cull = cull;
        let mut worst_leak = 0usize;
        let mut frames = Vec::new();
        // 30 still frames fill the cache, then the camera moves towards the walls: the near
        // wall's points spread apart faster than the far wall's, which show through the gaps
        // unless the depth cull removes them. A small budget keeps the gaps open.
        for f in 0..50 {
            let mut cam = scene.camera.clone();
            let z = 0.12 * (f as f32 - 30.0).max(0.0);
            cam.eye.z = z;
            cam.target.z = z + 1.0;
            let rig = CameraRig::new(&cam, w, h);
            let mut next_cam = cam.clone();
            next_cam.eye.z += 0.12;
            next_cam.target.z += 0.12;
            let next = CameraRig::new(&next_cam, w, h);
            let budget = if f < 30 { w * h / 4 } else { w * h / 50 };
            cache.frame(&rig, &next, &snap, &shader, budget as usize, f >= 30);
            let img = cache.image().to_vec();
            let (truth, _) = full::render(&scene, &accel, &snap, &rig, FullParams::default());
            let leak = (0..h)
                .flat_map(|y| (0..w).map(move |x| (x, y)))
                .filter(|&(x, y)| {
                    // Pixels that are entirely near wall in the truth (and their neighbours).
                    let dark = (-1i32..=1).all(|dy| {
                        (-1i32..=1).all(|dx| {
                            let (xx, yy) = (x as i32 + dx, y as i32 + dy);
                            xx < 0
                                || yy < 0
                                || xx >= w as i32
                                || yy >= h as i32
                                || truth.get(xx as u32, yy as u32).x < 0.01
                        })
                    });
                    dark && img[(y * w + x) as usize].x > 1.0
                })
                .count();
            if f >= 30 {
                worst_leak = worst_leak.max(leak);
            }
            frames.push(img);
        }
        (worst_leak, frames)
    };
    let (leak, a) = run(true);
    let (without, _) = run(false);
    // Measured: no pixel leaks with the cull, 100 without it.
    assert!(
        without > 50,
        "the scene must exercise the cull ({without} without it)"
    );
    assert!(
        leak * 20 <= without,
        "{leak} pixels leak with the cull, {without} without"
    );
    let (_, b) = run(true);
    assert!(a == b, "same inputs, different frames");
}

/// Pixels that see the background (no surface) must not take the budget again and again:
/// on `ring.toml`, whose camera sees past the table, a still view ends up all fresh. (Empty
/// pixels ranked first every frame, and predicted holes did under a still camera, so the
/// points of the scene aged: 18% fresh.)
#[test]
fn background_pixels_do_not_starve_the_scene() {
    let mut scene = bundled("ring");
    // Look up past the back wall: about half the view is background, more pixels than the
    // budget.
    scene.camera.target = glam::Vec3::new(0.0, 3.5, 4.0);
    let (snap, accel) = prepared(&scene);
    let (w, h) = (80, 60);
    let rig = CameraRig::new(&scene.camera, w, h);
    let shader = Shader::new(&scene, &accel, &snap, FullParams::default());
    let mut cache = RenderCache::new(w, h, 9);
    let mut last = None;
    for _ in 0..60 {
        last = Some(cache.frame(&rig, &rig, &snap, &shader, (w * h / 10) as usize, false));
    }
    let last = last.expect("frames ran");
    assert!(
        last.empty > 0,
        "the view must see some background: {last:?}"
    );
    assert!(last.fresh > 0.95, "{last:?}");
}

/// The parallel passes write disjoint pixels and the budget is picked by histograms: the
/// frames of a moving camera do not depend on the display pool's size.
#[test]
fn frames_do_not_depend_on_the_pool_size() {
    let scene = bundled("cornell-glass");
    let (snap, accel) = prepared(&scene);
    let shader = Shader::new(&scene, &accel, &snap, FullParams::default());
    let (w, h) = (96, 72);
    let rig_at = |f: u32| {
        let mut cam = scene.camera.clone();
        cam.eye.x += 6.0 * f as f32;
        cam.eye.z += 10.0 * f as f32;
        CameraRig::new(&cam, w, h)
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        let mut cache = RenderCache::new(w, h, 4);
        cache.stages = true;
        let mut frames = Vec::new();
        for f in 0..24 {
            let budget = (w * h / 6) as usize;
            pool.install(|| cache.frame(&rig_at(f), &rig_at(f + 1), &snap, &shader, budget, true));
            let culled = cache.stage(Stage::Culled).expect("stages kept").to_vec();
            frames.push((cache.image().to_vec(), culled));
        }
        frames
    };
    let (one, two) = (run(1), run(2));
    assert!(one == two, "frames differ between 1 and 2 display threads");
}

/// Pure camera motion over a converged diffuse scene: every frame's reprojected points,
/// culled and filled, against a direct render of the same pose (the eye moves 2.5 units a
/// frame into the 550-unit box while it turns; a tenth of the pixels sampled a frame).
#[test]
fn a_moving_camera_tracks_direct_renders() {
    let scene = bundled("cornell");
    let (snap, accel) = prepared(&scene);
    let shader = Shader::new(&scene, &accel, &snap, FullParams::default());
    let (w, h) = (80, 60);
    let pose = |f: u32| {
        let mut cam = scene.camera.clone();
        let u = f.saturating_sub(40) as f32;
        cam.eye.x += 1.5 * u;
        cam.eye.z += 2.0 * u;
        cam.target.x -= 2.0 * u;
        CameraRig::new(&cam, w, h)
    };
    let mut cache = RenderCache::new(w, h, 7);
    let (mut errors, mut rmse) = (Vec::new(), Vec::new());
    for f in 0..70 {
        let (rig, next) = (pose(f), pose(f + 1));
        let budget = if f < 40 { w * h / 4 } else { w * h / 10 };
        cache.frame(&rig, &next, &snap, &shader, budget as usize, next != rig);
        if f >= 40 {
            let (want, _) = full::render(&scene, &accel, &snap, &rig, FullParams::default());
            let got = to_image(w, cache.image());
            let c = compare(&want, &got).expect("same size");
            errors.push(c.rel_mse);
            rmse.push(c.rmse);
            // Reprojection neither brightens nor darkens the view.
            for r in c.mean_ratio {
                assert!(
                    (r - 1.0).abs() < 0.15,
                    "frame {f}: mean ratio {:?}",
                    c.mean_ratio
                );
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let p95 = errors[(errors.len() - 1) * 95 / 100];
    let rmse = rmse.iter().sum::<f64>() / rmse.len() as f64;
    // Measured: relMSE mean 0.15, p95 0.26; RMSE mean 0.34. Most of it is at silhouettes
    // against the black outside of the box, where the hole filling spreads a lit neighbour
    // a pixel into the background and the reference's 0 makes the relative error
    // (d^2 / 0.01) large. At three times this speed and half the budget the cache falls
    // behind: the strip the turn reveals stays black for frames (mean ratio down to 0.84,
    // relMSE mean 0.41).
    assert!(
        mean < 0.3 && p95 < 0.5 && rmse < 0.6,
        "relMSE mean {mean:.4}, p95 {p95:.4}; RMSE mean {rmse:.4}"
    );
}

/// A new snapshot reaches the points a share at a time: with no new samples (budget 0) and
/// a still camera, the image has changed but not yet settled a few frames after the switch,
/// and has settled (every point recoloured) after eight.
#[test]
fn a_new_snapshot_reaches_every_point_within_eight_frames() {
    let scene = bundled("cornell");
    let (first, last, accel) = first_and_last(&scene);
    let (w, h) = (64, 64);
    let rig = CameraRig::new(&scene.camera, w, h);
    let mut cache = RenderCache::new(w, h, 5);
    let shader = Shader::new(&scene, &accel, &first, FullParams::default());
    for _ in 0..60 {
        cache.frame(&rig, &rig, &first, &shader, (w * h / 8) as usize, false);
    }
    let before = cache.image().to_vec();
    let shader = Shader::new(&scene, &accel, &last, FullParams::default());
    let mut images = Vec::new();
    for _ in 0..24 {
        let st = cache.frame(&rig, &rig, &last, &shader, 0, false);
        assert_eq!(st.traced, 0);
        images.push(cache.image().to_vec());
    }
    let n = (w * h) as usize;
    // The final solution is brighter nearly everywhere (interreflections).
    assert!(changed(&before, &images[23]) > n / 2);
    // Half way through the turn, part of the image is still the old one.
    assert!(changed(&images[3], &images[23]) > n / 10);
    // After the turn of eight frames, nothing changes any more.
    assert_eq!(changed(&images[7], &images[23]), 0);
}

/// Recolouring skips the points off the image, and catches up once they show again: a
/// cache that looked away while a new snapshot came shows, within a turn of its return,
/// the image of a cache that watched (same samples, same ages; no new samples either way).
#[test]
fn points_out_of_view_take_a_new_snapshot_when_they_return() {
    let scene = bundled("cornell");
    let (first, last, accel) = first_and_last(&scene);
    let (w, h) = (64, 64);
    let rig = CameraRig::new(&scene.camera, w, h);
    let mut away = scene.camera.clone();
    away.target = away.eye - (away.target - away.eye);
    let away = CameraRig::new(&away, w, h);
    let shader = Shader::new(&scene, &accel, &first, FullParams::default());
    let mut watched = RenderCache::new(w, h, 5);
    let mut looked_away = RenderCache::new(w, h, 5);
    for _ in 0..60 {
        for c in [&mut watched, &mut looked_away] {
            c.frame(&rig, &rig, &first, &shader, (w * h / 8) as usize, false);
        }
    }
    let shader = Shader::new(&scene, &accel, &last, FullParams::default());
    // Long enough for the sweep to find nothing to do and stop.
    for _ in 0..40 {
        watched.frame(&rig, &rig, &last, &shader, 0, false);
        let st = looked_away.frame(&away, &away, &last, &shader, 0, false);
        assert_eq!(st.projected, 0, "the points are all behind the camera");
    }
    let settled = watched.image().to_vec();
    let mut differ = Vec::new();
    for _ in 0..12 {
        watched.frame(&rig, &rig, &last, &shader, 0, false);
        looked_away.frame(&rig, &rig, &last, &shader, 0, false);
        assert_eq!(
            watched.image(),
            &settled[..],
            "the watching cache has settled"
        );
        differ.push(changed(looked_away.image(), &settled));
    }
    let n = (w * h) as usize;
    // Back in view the points show the old solution, then the turn recolours them.
    assert!(differ[0] > n / 2, "pixels differing per frame: {differ:?}");
    assert!(
        differ[8..].iter().all(|&d| d == 0),
        "pixels differing per frame: {differ:?}"
    );
}

/// A point old enough to rank with the holes about to open is still sampled from the
/// current camera, and replaced where it is: with the camera moving but nothing opening (the
/// next camera is this one), every sample at a pixel that shows a point takes that point's
/// slot, so the cache grows only by what the samples at empty pixels find. (Ranked as a
/// predicted hole, each was shot from the next camera, taken for a new point, and left the
/// old one showing, at its rank.)
#[test]
fn old_points_are_replaced_in_place_under_a_moving_camera() {
    use radcast::display::cache::MAX_AGE;
    let scene = bundled("cornell");
    let (snap, accel) = prepared(&scene);
    let shader = Shader::new(&scene, &accel, &snap, FullParams::default());
    let (w, h) = (32, 32);
    let rig = CameraRig::new(&scene.camera, w, h);
    let mut cache = RenderCache::new(w, h, 3);
    cache.frame(&rig, &rig, &snap, &shader, (w * h) as usize, false);
    let full = cache.len();
    assert!(full > (w * h) as usize * 9 / 10, "{full}");
    // Ages past nine tenths of the maximum: the predicted holes' priority.
    for _ in 0..MAX_AGE * 92 / 100 {
        cache.frame(&rig, &rig, &snap, &shader, 0, false);
    }
    assert_eq!(cache.len(), full, "no point expired yet");
    let st = cache.frame(&rig, &rig, &snap, &shader, 200, true);
    assert_eq!(st.traced, 200);
    let grown = cache.len() - full;
    let empty = (w * h) as usize - st.projected;
    assert!(grown <= empty, "{grown} new points, {empty} empty pixels");
}

/// Points that nothing replaces leave at the maximum age: with a budget far below the
/// pixel count, the cache fills, then its first points expire together, and the counts of
/// births that eviction and placement keep stay consistent (the debug build checks every
/// decrement).
#[test]
fn points_expire_at_the_maximum_age() {
    use radcast::display::cache::MAX_AGE;
    let scene = bundled("cornell");
    let (snap, accel) = prepared(&scene);
    let (w, h) = (32, 32);
    let rig = CameraRig::new(&scene.camera, w, h);
    let shader = Shader::new(&scene, &accel, &snap, FullParams::default());
    let mut cache = RenderCache::new(w, h, 11);
    let mut counts = Vec::new();
    for _ in 0..MAX_AGE + 60 {
        counts.push(cache.frame(&rig, &rig, &snap, &shader, 2, false).points);
    }
    let m = MAX_AGE as usize;
    // Measured: 2 points a frame but for samples that saw the background, 437 at frame
    // 230, then 451-457 from frame 240 on (without eviction it goes on growing).
    assert!(counts[m - 1] > counts[m / 2] + 150, "{counts:?}");
    // Never more points than two a frame of the last MAX_AGE frames...
    assert!(counts.iter().all(|&n| n <= 2 * m), "{counts:?}");
    // ... and, once the first expire, as many leave as come.
    let settled = counts[m];
    assert!(
        counts[m..].iter().all(|&n| n.abs_diff(settled) <= 10),
        "{:?}",
        &counts[m..]
    );
}
