//! Ray throughput of the accelerator: closest hit and occlusion on a random scene of the six
//! analytic shapes and on the Cornell box, with incoherent rays.
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::Vec3;
use radcast::accel::Accel;
use radcast::geometry::{Ray, Shape, Sphere};
use radcast::sampling::{uniform_sphere, Rng};
use radcast::scene::Scene;
use std::path::Path;

const RAYS: usize = 10_000;

fn rays_from(origins: impl Fn(&mut Rng) -> Vec3) -> Vec<Ray> {
    let mut r = Rng::new(42, 0);
    (0..RAYS)
        .map(|_| Ray::new(origins(&mut r), uniform_sphere(r.next_vec2())))
        .collect()
}

fn bench_accel(c: &mut Criterion, name: &str, accel: &Accel, rays: &[Ray], tmax: f32) {
    let mut g = c.benchmark_group(name);
    g.throughput(Throughput::Elements(rays.len() as u64));
    g.bench_function("closest_hit", |b| {
        b.iter(|| {
            rays.iter()
                .filter(|r| accel.intersect(r, f32::INFINITY).is_some())
                .count()
        })
    });
    g.bench_function("occlusion", |b| {
        b.iter(|| rays.iter().filter(|r| accel.occluded_ray(r, tmax)).count())
    });
    g.finish();
}

fn spheres(c: &mut Criterion) {
    let mut r = Rng::new(7, 0);
    let shapes: Vec<Shape> = (0..1000)
        .map(|_| {
            let p = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 100.0;
            Shape::Sphere(Sphere::new(p, 0.5 + 2.0 * r.next_f32()).expect("valid sphere"))
        })
        .collect();
    let accel = Accel::from_shapes(shapes);
    let rays = rays_from(|r| Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 100.0);
    bench_accel(c, "spheres_1000", &accel, &rays, 30.0);
}

fn cornell(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell.toml");
    let scene = Scene::load(&path).expect("bundled cornell.toml loads");
    let accel = Accel::build(&scene);
    let rays = rays_from(|r| {
        Vec3::new(278.0, 274.0, 280.0) + Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 100.0
    });
    bench_accel(c, "cornell", &accel, &rays, 200.0);
}

criterion_group!(benches, spheres, cornell);
criterion_main!(benches);
