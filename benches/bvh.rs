//! Ray throughput of the accelerator: closest hit and occlusion on a random scene of the six
//! analytic shapes and on the Cornell box, with incoherent rays.
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::Vec3;
use radcast::accel::Accel;
use radcast::geometry::{Cone, Cylinder, Disc, Polygon, Quad, Ray, Shape, Sphere};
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

/// 1200 random shapes, 200 of each of the six kinds, of size ~1 to 5 in a 100^3 box.
fn mixed(c: &mut Criterion) {
    let mut r = Rng::new(11, 0);
    let v = |r: &mut Rng, s: f32| Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * s;
    let mut shapes = Vec::new();
    while shapes.len() < 1200 {
        let p = v(&mut r, 100.0);
        let (a, b) = (v(&mut r, 4.0) - 2.0, v(&mut r, 4.0) - 2.0);
        let size = 0.5 + 2.0 * r.next_f32();
        let s = match shapes.len() % 6 {
            0 => Quad::new(p, a, b).map(Shape::Quad),
            1 => Polygon::new(&[p, p + a, p + a + b, p + b * 0.7]).map(Shape::Polygon),
            2 => Sphere::new(p, size).map(Shape::Sphere),
            3 => Cylinder::new(p, p + a, size * 0.5).map(Shape::Cylinder),
            4 => Cone::new(p, size, p + a, size * 0.3 * r.next_f32()).map(Shape::Cone),
            _ => Disc::new(p, a, size, size * 0.5 * r.next_f32()).map(Shape::Disc),
        };
        if let Ok(s) = s {
            shapes.push(s);
        }
    }
    let accel = Accel::from_shapes(shapes);
    let rays = rays_from(|r| Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 100.0);
    bench_accel(c, "mixed_1200", &accel, &rays, 30.0);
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

criterion_group!(benches, spheres, mixed, cornell);
criterion_main!(benches);
