//! The HRC solver's phases on the Cornell box (refine, gather, push-pull, a whole solve), its
//! growth with the number of objects (random spheres in a room), and what particles along
//! links cost (the glass-sphere Cornell box and the ring, with and without particles).
use criterion::{criterion_group, criterion_main, Criterion};
use radcast::radiosity::{Quality, Solver};
use radcast::scene::{fixtures, Scene};
use std::path::Path;

fn cornell() -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell.toml"))
        .expect("the bundled Cornell box loads")
}

fn phases(c: &mut Criterion) {
    let scene = cornell();
    let params = Quality::Default.params(&scene);
    let mut g = c.benchmark_group("hrc_cornell_default");
    g.sample_size(20);
    g.bench_function("solve", |b| {
        b.iter(|| {
            let mut s = Solver::new(&scene, params).expect("objects");
            s.solve(|_| {});
            s.links().len()
        })
    });
    // From scratch to the links of the first multigrid level: the refinement phase alone
    // (oracle, subdivision, shafts and blocker lists, form factors, visibility).
    let eps_abs = {
        let s = Solver::new(&scene, params).expect("objects");
        (params.eps as f64 * s.total_power()) as f32
    };
    g.bench_function("refine_from_scratch", |b| {
        b.iter(|| {
            let mut s = Solver::new(&scene, params).expect("objects");
            s.refine_pass(eps_abs * 16.0)
        })
    });
    let mut solved = Solver::new(&scene, params).expect("objects");
    solved.solve(|_| {});
    g.bench_function("gather", |b| b.iter(|| solved.gather()));
    g.bench_function("push_pull", |b| b.iter(|| solved.push_pull()));
    g.finish();
}

fn scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("hrc_scaling_draft");
    g.sample_size(10);
    for n in [100usize, 1000] {
        let scene = fixtures::spheres_in_room(n, 1);
        let params = Quality::Draft.params(&scene);
        g.bench_function(format!("solve_{n}_spheres"), |b| {
            b.iter(|| {
                let mut s = Solver::new(&scene, params).expect("objects");
                s.solve(|_| {});
                s.links().len()
            })
        });
    }
    g.finish();
}

/// Whole solves with particles at default quality, against the same scene with the
/// specular objects made diffuse (no particles), so the ratio is the particles' cost.
fn particles(c: &mut Criterion) {
    let mut g = c.benchmark_group("particles_default");
    g.sample_size(10);
    for name in ["cornell-glass", "ring"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/{name}.toml"));
        let scene = Scene::load(&path).expect("bundled scene loads");
        let mut diffuse = scene.clone();
        for m in &mut diffuse.materials {
            m.specular = radcast::Rgb::ZERO;
            m.transmission = radcast::Rgb::ZERO;
        }
        for (tag, sc) in [
            ("with_particles", &scene),
            ("specular_made_black", &diffuse),
        ] {
            let params = Quality::Default.params(sc);
            g.bench_function(format!("{name}_{tag}"), |b| {
                b.iter(|| {
                    let mut s = Solver::new(sc, params).expect("objects");
                    s.solve(|_| {});
                    s.links().len()
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, phases, scaling, particles);
criterion_main!(benches);
