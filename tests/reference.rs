//! The reference path tracer against known answers.
use radcast::accel::Accel;
use radcast::render::reference::{render, ReferenceParams};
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
