//! The final render's parts on `cornell-glass.toml` at default quality: building the
//! snapshot with its reconstruction, the final render (smooth lookups plus specular paths),
//! and the flat render for comparison.
use criterion::{criterion_group, criterion_main, Criterion};
use radcast::accel::Accel;
use radcast::radiosity::{Quality, Solver};
use radcast::render::flat::Flat;
use radcast::render::full::{Final, FullParams};
use radcast::render::{CameraRig, Renderer};
use radcast::scene::Scene;
use std::path::Path;

fn final_render(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-glass.toml");
    let scene = Scene::load(&path).expect("bundled scene loads");
    let mut solver = Solver::new(&scene, Quality::Default.params(&scene)).expect("objects");
    solver.solve(|_| {});
    let accel = Accel::build(&scene);
    let rig = CameraRig::new(&scene.camera, 256, 256);
    let snap = solver.snapshot();
    let mut g = c.benchmark_group("final_cornell_glass_default_256");
    g.sample_size(20);
    g.bench_function("snapshot_with_reconstruction", |b| {
        b.iter(|| solver.snapshot().len())
    });
    g.bench_function("final_render_4x4", |b| {
        b.iter(|| {
            Final {
                snapshot: &snap,
                params: FullParams::default(),
            }
            .render(&scene, &accel, &rig)
            .1
        })
    });
    g.bench_function("flat_render_4x4", |b| {
        b.iter(|| {
            Flat {
                snapshot: &snap,
                strata: 4,
            }
            .render(&scene, &accel, &rig)
            .0
            .width
        })
    });
    // What recolouring a point and shading a diffuse hit cost: 4,096 lookups on every
    // object, at the points of a 64 x 64 grid over (u, v).
    g.bench_function("smooth_radiance_lookups", |b| {
        let points: Vec<_> = (0..snap.objects() as u32)
            .flat_map(|o| {
                (0..64 * 64).map(move |k| {
                    let uv = glam::Vec2::new((k % 64) as f32 + 0.5, (k / 64) as f32 + 0.5) / 64.0;
                    (radcast::scene::ObjectId(o), uv)
                })
            })
            .collect();
        b.iter(|| {
            points
                .iter()
                .map(|&(o, uv)| snap.smooth_radiance(o, 0, uv).x)
                .sum::<f32>()
        })
    });
    g.finish();
}

/// One render-cache frame at 640x480 on one thread (the display's share of a 2-core
/// machine), the camera swinging 9 degrees either way, 5% of the pixels sampled: what `stream` and `view`
/// spend per frame besides writing it out.
fn render_cache_frame(c: &mut Criterion) {
    use radcast::display::cache::RenderCache;
    use radcast::display::Converged;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-glass.toml");
    let scene = Scene::load(&path).expect("bundled scene loads");
    let solved = Converged::solve(&scene, Quality::Default.params(&scene)).expect("objects");
    let (snap, shader) = (
        &solved.snapshot,
        solved.shader(&scene, radcast::display::session::shader_params()),
    );
    let (w, h) = (640, 480);
    let rig_at = |f: u32| {
        let mut cam = scene.camera.clone();
        // Swinging back and forth, so that every iteration sees the same kind of view.
        let a = 0.15 * (0.02 * f as f32).sin();
        let d = cam.target - cam.eye;
        cam.target = cam.eye
            + glam::Vec3::new(
                d.x * a.cos() - d.z * a.sin(),
                d.y,
                d.x * a.sin() + d.z * a.cos(),
            );
        CameraRig::new(&cam, w, h)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let budget = (w * h / 20) as usize;
    let mut cache = RenderCache::new(w, h, 1);
    let mut f = 0;
    pool.install(|| {
        for _ in 0..60 {
            cache.frame(&rig_at(f), &rig_at(f + 1), snap, &shader, budget, true);
            f += 1;
        }
    });
    let mut g = c.benchmark_group("render_cache_cornell_glass_640x480");
    g.sample_size(30);
    let pool2 = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("pool");
    for (name, pool) in [
        ("frame_moving_budget_5pct_1_thread", &pool),
        ("frame_moving_budget_5pct_2_threads", &pool2),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                f += 1;
                pool.install(|| {
                    cache
                        .frame(&rig_at(f), &rig_at(f + 1), snap, &shader, budget, true)
                        .traced
                })
            })
        });
    }
    // The scene's own view (the swing's centre), held still.
    let still = rig_at(0);
    g.bench_function("frame_still_budget_5pct_1_thread", |b| {
        b.iter(|| {
            pool.install(|| {
                cache
                    .frame(&still, &still, snap, &shader, budget, false)
                    .traced
            })
        })
    });
    g.finish();
}

criterion_group!(benches, final_render, render_cache_frame);
criterion_main!(benches);
