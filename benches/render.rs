//! The final render's parts on `cornell-glass.toml` at default quality: building the
//! snapshot with its reconstruction, the final render (smooth lookups plus specular paths),
//! and the flat render for comparison.
use criterion::{criterion_group, criterion_main, Criterion};
use radcast::accel::Accel;
use radcast::radiosity::{Quality, Solver};
use radcast::render::full::{self, FullParams};
use radcast::render::{flat, CameraRig};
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
        b.iter(|| full::render(&scene, &accel, &snap, &rig, FullParams::default()).1)
    });
    g.bench_function("flat_render_4x4", |b| {
        b.iter(|| flat::render(&accel, &snap, &rig, 4).width)
    });
    g.finish();
}

criterion_group!(benches, final_render);
criterion_main!(benches);
