//! The reference path tracer against known answers.
use radcast::accel::Accel;
use radcast::render::reference::{ReferenceParams, ReferenceStats};
use radcast::render::{CameraRig, Renderer};

/// The path tracer's image of `scene` from its camera at `w x h`.
fn render(
    scene: &radcast::scene::Scene,
    accel: &Accel,
    w: u32,
    h: u32,
    p: ReferenceParams,
) -> (radcast::imaging::Image, ReferenceStats) {
    p.render(scene, accel, &CameraRig::new(&scene.camera, w, h))
}
use radcast::scene::fixtures;

fn params(spp: u32, seed: u64) -> ReferenceParams {
    ReferenceParams {
        spp,
        seed,
        ..Default::default()
    }
}

#[test]
fn furnace_sphere_every_pixel_is_le_over_one_minus_rho() {
    for &rho in &[0.5f32, 0.8] {
        let scene = fixtures::furnace_sphere(1.0, rho, 16);
        let accel = Accel::build(&scene);
        let (img, stats) = render(&scene, &accel, 16, 16, params(256, 1));
        let expect = 1.0 / (1.0 - rho);
        assert_eq!(stats.dropped_samples, 0);
        let mean = img.mean();
        for c in 0..3 {
            assert!(
                (mean[c] / expect - 1.0).abs() < 0.01,
                "rho {rho}: mean {mean} vs {expect}"
            );
        }
        // Each pixel: 256 paths. The spread comes only from the random path length; at
        // rho = 0.8 one path's standard deviation is about 1.8, so 12% is over 5 sigma.
        for p in &img.pixels {
            assert!(
                (p.x / expect - 1.0).abs() < 0.12,
                "rho {rho}: pixel {p} vs {expect}"
            );
        }
    }
}

#[test]
fn furnace_with_glass_and_mirror_stays_uniform() {
    let scene = fixtures::furnace_with_lossless_spheres(1.0, 0.5, 24);
    let accel = Accel::build(&scene);
    let (img, _) = render(&scene, &accel, 24, 24, params(256, 2));
    let mean = img.mean();
    assert!((mean.x / 2.0 - 1.0).abs() < 0.01, "mean {mean}");
    // Pixels looking through the glass or at the mirror too. Fresnel choices and internal
    // reflections widen the spread (at 1024 spp the worst of 576 pixels was 5% off), so
    // 256 spp gets 20%.
    for p in &img.pixels {
        assert!((p.x / 2.0 - 1.0).abs() < 0.2, "pixel {p}");
    }
}

#[test]
fn same_seed_same_image_whatever_the_thread_count() {
    let scene = fixtures::furnace_with_lossless_spheres(1.0, 0.5, 12);
    let accel = Accel::build(&scene);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let three = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let (a, _) = one.install(|| render(&scene, &accel, 12, 12, params(4, 9)));
    let (b, _) = three.install(|| render(&scene, &accel, 12, 12, params(4, 9)));
    assert_eq!(a, b);
    let (c, _) = three.install(|| render(&scene, &accel, 12, 12, params(4, 10)));
    assert_ne!(a, c);
}

/// Radiance of the plane of `fixtures::two_disc_lights` at `x`, by quadrature over the discs.
fn plane_radiance(x: glam::Vec3) -> f64 {
    let mut sum = 0.0f64;
    for (i, &(c, r, le)) in fixtures::TWO_DISC_LIGHTS.iter().enumerate() {
        let n_light = if i < 2 { -1.0f64 } else { 1.0 }; // y component of the disc normal
        let (nr, nphi) = (200, 200);
        for a in 0..nr {
            // Midpoint rule in r^2 (equal-area rings).
            let rr = r as f64 * ((a as f64 + 0.5) / nr as f64).sqrt();
            for b in 0..nphi {
                let phi = 2.0 * std::f64::consts::PI * (b as f64 + 0.5) / nphi as f64;
                let y = glam::DVec3::new(
                    c.x as f64 + rr * phi.cos(),
                    c.y as f64,
                    c.z as f64 + rr * phi.sin(),
                );
                let d = y - x.as_dvec3();
                let dist2 = d.length_squared();
                let w = d / dist2.sqrt();
                let cos_x = w.y.max(0.0);
                let cos_l = (-w.y * n_light).max(0.0);
                let da = std::f64::consts::PI * (r as f64).powi(2) / (nr * nphi) as f64;
                sum += le as f64 * cos_x * cos_l / dist2 * da;
            }
        }
    }
    0.5 / std::f64::consts::PI * sum
}

#[test]
fn disc_lights_of_different_power_one_facing_away_match_quadrature() {
    let scene = fixtures::two_disc_lights(24);
    let accel = Accel::build(&scene);
    let (img, stats) = render(&scene, &accel, 24, 24, params(1024, 5));
    assert_eq!(stats.dropped_samples, 0);
    check_plane_pixels(&scene, &accel, &img);
}

/// The light tracer (the flat ground truth) on the same plane: a purely diffuse scene, so
/// its image is the path tracer's.
#[test]
fn light_tracer_matches_quadrature_on_the_disc_lit_plane() {
    use radcast::render::lighttrace::LightTraceParams;
    let scene = fixtures::two_disc_lights(24);
    let accel = Accel::build(&scene);
    let rig = CameraRig::new(&scene.camera, 24, 24);
    let p = LightTraceParams {
        photons: 2_000_000,
        seed: 3,
        ..Default::default()
    };
    let (img, stats) = p.render(&scene, &accel, &rig);
    assert_eq!(stats.dropped, 0);
    assert!(stats.splats > 0);
    check_plane_pixels(&scene, &accel, &img);
    // Batches have their own streams: the thread count does not change the image.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let (img1, _) = one.install(|| p.render(&scene, &accel, &rig));
    assert_eq!(img, img1);
}

/// Every pixel well inside the plane within 15% of the quadrature at its centre, and the
/// mean within 1%.
fn check_plane_pixels(scene: &radcast::scene::Scene, accel: &Accel, img: &radcast::imaging::Image) {
    let rig = CameraRig::new(&scene.camera, 24, 24);
    let (mut sum_r, mut sum_e, mut n) = (0.0f64, 0.0f64, 0);
    for y in 0..24 {
        for x in 0..24 {
            // Only pixels whose centre sees the plane; the jittered samples of edge pixels may
            // see a light, so keep pixels well inside the plane region.
            let ray = rig.ray(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            let Some(h) = accel.intersect(&ray, f32::INFINITY) else {
                continue;
            };
            if h.object.0 != 0 {
                continue;
            }
            let neighbours_on_plane = [(-0.5f32, -0.5f32), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)]
                .iter()
                .all(|&(dx, dy)| {
                    let r = rig.ray(glam::Vec2::new(x as f32 + 0.5 + dx, y as f32 + 0.5 + dy));
                    accel
                        .intersect(&r, f32::INFINITY)
                        .is_some_and(|h| h.object.0 == 0)
                });
            if !neighbours_on_plane {
                continue;
            }
            let expect = plane_radiance(h.hit.point);
            let got = img.get(x, y).x as f64;
            // The pixel averages the plane over its footprint; the centre value is close.
            assert!(
                (got / expect - 1.0).abs() < 0.15,
                "pixel ({x},{y}): {got} vs {expect}"
            );
            sum_r += got;
            sum_e += expect;
            n += 1;
        }
    }
    assert!(n > 300, "too few plane pixels: {n}");
    assert!(
        (sum_r / sum_e - 1.0).abs() < 0.01,
        "mean ratio {}",
        sum_r / sum_e
    );
}
